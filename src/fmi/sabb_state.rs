//! What makes up a sabb instance's state: the configuration set before initialization
//! ([`Config`]) and the snapshot `fmi2GetFMUstate` captures ([`FmuState`]), with its
//! serialized payload (the frame around it is state.rs's).

use std::any::Any;

use crate::bearing::{BearingParams, InputRamp, Inputs};
use crate::simulation::{Snapshot, SolverSettings, Stepper};

use super::core::{Phase, Snapshot as SavedSnapshot};
use super::state::{decode_params, encode_params, frame, unframe, DecodeError, Decoder, Encoder};
use super::variables::{lookup, start, vr, GUID, VARIABLES};

/// Everything set before initialization that the run depends on.
#[derive(Clone, Debug, PartialEq)]
pub struct Config {
    pub params: BearingParams,
    /// 0: RODAS4P (adaptive), 1: RK4 (fixed step), 2: BDF (adaptive).
    pub solver_kind: i32,
    pub rk4_step: f64,
    pub max_step: f64,
    /// From fmi2SetupExperiment, when defined.
    pub tolerance: Option<f64>,
    /// The parameter `tolerance`: used when fmi2SetupExperiment defines none.
    pub default_tolerance: f64,
    pub start_time: f64,
    pub stop_time: Option<f64>,
}

impl Default for Config {
    fn default() -> Self {
        Self {
            params: BearingParams::default(),
            solver_kind: start::SOLVER as i32,
            rk4_step: start::RK4_STEP,
            max_step: start::MAX_STEP,
            tolerance: None,
            default_tolerance: start::TOLERANCE,
            start_time: 0.0,
            stop_time: None,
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

    pub(crate) fn solver_settings(&self) -> SolverSettings {
        match self.solver_kind {
            1 => SolverSettings::FixedRk4 { step: self.rk4_step },
            2 => SolverSettings::Bdf {
                tolerance: self.tolerance.unwrap_or(self.default_tolerance),
                max_step: self.max_step,
            },
            _ => SolverSettings::Adaptive {
                tolerance: self.tolerance.unwrap_or(self.default_tolerance),
                max_step: self.max_step,
            },
        }
    }
}

/// Everything that makes up a sabb instance's state, as `fmi2GetFMUstate` captures it.
#[derive(Clone, Debug, PartialEq)]
pub struct FmuState {
    pub phase: Phase,
    pub config: Config,
    pub inputs: Inputs,
    pub rates: Inputs,
    pub last_successful_time: f64,
    pub simulation: Option<Snapshot>,
}

impl SavedSnapshot for FmuState {
    fn serialize(&self) -> Vec<u8> {
        FmuState::serialize(self)
    }

    fn as_any(&self) -> &dyn Any {
        self
    }
}

impl FmuState {
    /// The serialized form, with header and checksum.
    pub fn serialize(&self) -> Vec<u8> {
        let mut payload = Encoder(Vec::with_capacity(512));
        self.encode(&mut payload);
        frame(GUID, &payload.0)
    }

    /// Reads a serialized state, refusing anything that is not exactly one of ours.
    pub fn deserialize(bytes: &[u8]) -> Result<Self, DecodeError> {
        let mut payload = Decoder { bytes: unframe(GUID, bytes)? };
        let state = Self::decode(&mut payload)?;
        if !payload.bytes.is_empty() {
            return Err("the serialized state has trailing bytes");
        }
        Ok(state)
    }

    fn encode(&self, e: &mut Encoder) {
        e.u8(self.phase as u8);
        let c = &self.config;
        encode_params(e, &c.params, VARIABLES);
        e.i64(c.solver_kind as i64);
        e.f64(c.rk4_step);
        e.f64(c.max_step);
        e.optional(c.tolerance);
        e.f64(c.default_tolerance);
        e.f64(c.start_time);
        e.optional(c.stop_time);
        e.inputs(&self.inputs);
        e.inputs(&self.rates);
        e.f64(self.last_successful_time);
        e.flag(self.simulation.is_some());
        if let Some(s) = &self.simulation {
            e.f64(s.time);
            e.state(&s.state);
            e.f64(s.inputs.t0);
            e.inputs(&s.inputs.value);
            e.inputs(&s.inputs.rate);
            s.stepper.save(e);
        }
    }

    fn decode(d: &mut Decoder) -> Result<Self, DecodeError> {
        let phase = Phase::from_code(d.u8()?).ok_or("the serialized state has an unknown phase")?;
        let params = decode_params(d, VARIABLES)?;
        let solver_kind = i32::try_from(d.i64()?).map_err(|_| "the serialized solver kind is out of range")?;
        let config = Config {
            params,
            solver_kind,
            rk4_step: d.f64()?,
            max_step: d.f64()?,
            tolerance: d.optional()?,
            default_tolerance: d.f64()?,
            start_time: d.f64()?,
            stop_time: d.optional()?,
        };
        let inputs = d.inputs()?;
        let rates = d.inputs()?;
        let last_successful_time = d.f64()?;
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
        Ok(Self { phase, config, inputs, rates, last_successful_time, simulation })
    }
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
