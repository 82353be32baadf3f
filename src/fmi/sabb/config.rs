//! What sabb's FMU state holds besides the driver's part: the configuration set before
//! initialization ([`Config`]) and the simulation's snapshot, with their serialized
//! form (the driver writes its part and the frame around it).

use crate::bearing::{BearingParams, InputRamp};
use crate::simulation::{Snapshot, SolverSettings, Stepper};

use crate::fmi::state::{decode_params, encode_params, DecodeError, Decoder, Encoder};
use crate::fmi::variables::VARIABLES;

include!(concat!(env!("OUT_DIR"), "/integrator_settings.rs"));

/// Everything set before initialization that the run depends on: the bearing's
/// parameters and the integrator's settings, both generated from the variable table.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Config {
    pub params: BearingParams,
    pub integrator: IntegratorSettings,
}

impl Config {
    /// The parameter or setting called `name`, as a number.
    pub(crate) fn get(&self, name: &str) -> Option<f64> {
        self.params.get(name).or_else(|| self.integrator.get(name))
    }

    /// Sets the parameter or setting called `name`; `false` for another name.
    pub(crate) fn set(&mut self, name: &str, value: f64) -> bool {
        self.params.set(name, value) || self.integrator.set(name, value)
    }

    /// The integrator's settings, with the experiment's `tolerance` if it defines one
    /// (`solver`: 0 RODAS4P, adaptive; 1 RK4, fixed step; 2 BDF, adaptive).
    pub(crate) fn solver_settings(&self, tolerance: Option<f64>) -> SolverSettings {
        let s = &self.integrator;
        let tolerance = tolerance.unwrap_or(s.tolerance);
        match s.solver {
            1 => SolverSettings::FixedRk4 { step: s.rk4_step },
            2 => SolverSettings::Bdf { tolerance, max_step: s.max_step },
            _ => SolverSettings::Adaptive { tolerance, max_step: s.max_step },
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
    for name in IntegratorSettings::NAMES {
        e.f64(c.integrator.get(name).unwrap_or(f64::NAN));
    }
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
    let mut integrator = IntegratorSettings::default();
    for name in IntegratorSettings::NAMES {
        let x = d.f64()?;
        integrator.set(name, x);
        if integrator.get(name) != Some(x) {
            return Err("a setting in the serialized state holds a value it cannot take");
        }
    }
    let config = Config { params, integrator };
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
    use crate::fmi::variables::lookup;

    #[test]
    fn the_defaults_are_the_table_starts_and_a_setting_outside_its_range_is_named() {
        let c = Config::default();
        assert_eq!(c.integrator.out_of_range(), None);
        for name in IntegratorSettings::NAMES {
            let v = crate::fmi::variables::VARIABLES.iter().find(|v| v.name == name).unwrap();
            assert_eq!(lookup(v.vr).and_then(|v| v.start), c.get(name));
        }
        let with = |name: &str, value: f64| {
            let mut c = Config::default();
            assert!(c.set(name, value));
            c.integrator
        };
        for (name, value) in
            [("solver", 3.0), ("rk4_step", 0.0), ("max_step", -1.0), ("tolerance", 1.0), ("tolerance", f64::NAN)]
        {
            assert_eq!(with(name, value).out_of_range(), Some(name));
        }
    }
}
