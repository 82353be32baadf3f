//! What sabb's FMU state holds besides the driver's part: the configuration set before
//! initialization ([`Config`]) and the simulation's snapshot, with their serialized
//! form (the driver writes its part and the frame around it).

use crate::bearing::{BearingParams, InputRamp};
use crate::simulation::{Snapshot, SolverSettings, Stepper};

use crate::fmi::state::{decode_params, encode_params, DecodeError, Decoder, Encoder};
use crate::fmi::variables::{lookup, start, vr, VARIABLES};

/// Everything set before initialization that the run depends on.
#[derive(Clone, Debug, PartialEq)]
pub struct Config {
    pub params: BearingParams,
    /// 0: RODAS4P (adaptive), 1: RK4 (fixed step), 2: BDF (adaptive).
    pub solver_kind: i32,
    pub rk4_step: f64,
    pub max_step: f64,
    /// The parameter `tolerance`: used when fmi2SetupExperiment defines none.
    pub default_tolerance: f64,
}

impl Default for Config {
    fn default() -> Self {
        Self {
            params: BearingParams::default(),
            solver_kind: start::SOLVER as i32,
            rk4_step: start::RK4_STEP,
            max_step: start::MAX_STEP,
            default_tolerance: start::TOLERANCE,
        }
    }
}

impl Config {
    /// The integrator's settings, each with its value reference, as numbers.
    pub(crate) fn integrator_settings(&self) -> [(u32, f64); 4] {
        [
            (vr::SOLVER, self.solver_kind as f64),
            (vr::RK4_STEP, self.rk4_step),
            (vr::MAX_STEP, self.max_step),
            (vr::TOLERANCE, self.default_tolerance),
        ]
    }

    /// The first integrator setting outside its range in the variable table, with its name.
    pub(crate) fn integrator_setting_out_of_range(&self) -> Option<&'static str> {
        self.integrator_settings().into_iter().find_map(|(r, value)| {
            let v = lookup(r)?;
            let (min, max) = (v.min.unwrap_or(f64::NEG_INFINITY), v.max.unwrap_or(f64::INFINITY));
            (!(min..=max).contains(&value)).then_some(v.name)
        })
    }

    /// The integrator's settings, with the experiment's `tolerance` if it defines one.
    pub(crate) fn solver_settings(&self, tolerance: Option<f64>) -> SolverSettings {
        match self.solver_kind {
            1 => SolverSettings::FixedRk4 { step: self.rk4_step },
            2 => {
                SolverSettings::Bdf { tolerance: tolerance.unwrap_or(self.default_tolerance), max_step: self.max_step }
            }
            _ => SolverSettings::Adaptive {
                tolerance: tolerance.unwrap_or(self.default_tolerance),
                max_step: self.max_step,
            },
        }
    }
}

/// The payload of sabb's FMU state besides its [`Config`]: the simulation, if one is
/// built, and in model exchange the shaft angle at which the balls over a rectangular
/// spall were frozen at the last event.
#[derive(Clone, Debug, PartialEq)]
pub struct Payload {
    pub simulation: Option<Snapshot>,
    pub window: Option<f64>,
}

/// Writes the configuration and the simulation (see [`decode`]).
pub(crate) fn encode(c: &Config, payload: &Payload, e: &mut Encoder) {
    let simulation = &payload.simulation;
    encode_params(e, &c.params, VARIABLES);
    e.i64(c.solver_kind as i64);
    e.f64(c.rk4_step);
    e.f64(c.max_step);
    e.f64(c.default_tolerance);
    e.flag(simulation.is_some());
    if let Some(s) = simulation {
        e.f64(s.time);
        e.state(&s.state);
        e.f64(s.inputs.t0);
        e.inputs(&s.inputs.value);
        e.inputs(&s.inputs.rate);
        s.stepper.save(e);
    }
    e.optional(payload.window);
}

/// Reads what [`encode`] wrote.
pub(crate) fn decode(d: &mut Decoder) -> Result<(Config, Payload), DecodeError> {
    let params = decode_params(d, VARIABLES)?;
    let solver_kind = i32::try_from(d.i64()?).map_err(|_| "the serialized solver kind is out of range")?;
    let config = Config { params, solver_kind, rk4_step: d.f64()?, max_step: d.f64()?, default_tolerance: d.f64()? };
    let simulation = match d.flag()? {
        false => None,
        true => {
            let time = d.f64()?;
            let state = d.state()?;
            let inputs = InputRamp { t0: d.f64()?, value: d.inputs()?, rate: d.inputs()? };
            let stepper = Stepper::restore(d, time)?;
            Some(Snapshot { time, state, inputs, stepper })
        }
    };
    let window = d.optional()?;
    Ok((config, Payload { simulation, window }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_defaults_are_the_table_starts_and_a_setting_outside_its_range_is_named() {
        let c = Config::default();
        assert_eq!(c.integrator_setting_out_of_range(), None);
        for (r, value) in c.integrator_settings() {
            assert_eq!(lookup(r).and_then(|v| v.start), Some(value));
        }
        let cases: [(&str, Config); 5] = [
            ("solver", Config { solver_kind: 3, ..Config::default() }),
            ("rk4_step", Config { rk4_step: 0.0, ..Config::default() }),
            ("max_step", Config { max_step: -1.0, ..Config::default() }),
            ("tolerance", Config { default_tolerance: 1.0, ..Config::default() }),
            ("tolerance", Config { default_tolerance: f64::NAN, ..Config::default() }),
        ];
        for (name, c) in cases {
            assert_eq!(c.integrator_setting_out_of_range(), Some(name));
        }
    }
}
