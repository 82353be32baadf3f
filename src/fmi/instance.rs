//! One sabb.fmu instance: its life cycle, its steps and its FMU state; get and set by
//! value reference are in `access.rs`, the map from value reference to output in
//! `outputs.rs` (the state machine, the statuses and the argument checks both FMUs
//! share are core.rs's). Safe Rust: the ABI (abi.rs) turns pointers into slices and
//! calls these methods; every refusal is logged once, with the variable, the value and
//! what is allowed.

use crate::bearing::Inputs;
use crate::simulation::{Simulation, DEFAULT_TOLERANCE};

use super::core::SavedState;
use super::core::{
    check_experiment, check_input_derivative, check_output_derivative, check_step, guarded, guarded_with, refuse, Core,
    FmuInstance, HasCore, Outcome, Refusal,
};
pub use super::core::{mask, Logger, Phase, Status, StatusKind};
pub use super::sabb_state::Config;
use super::sabb_state::FmuState;
use super::variables::{vr, Kind};

mod access;
mod outputs;

use outputs::output;

/// Step of the central difference along the trajectory for output derivatives (s).
const DERIVATIVE_STEP: f64 = 1e-7;

/// One instance of the FMU.
pub struct Instance {
    core: Core,
    config: Config,
    inputs: Inputs,
    rates: Inputs,
    /// The simulation of the current configuration; `None` until it is needed after a
    /// change that invalidates it (a parameter, the experiment, the load before the
    /// first step). It holds the outputs derived from its state, computed when asked for.
    sim: Option<Simulation>,
    #[cfg(feature = "panic-injection")]
    pub panic_in_next_step: bool,
}

impl Instance {
    pub fn new(name: &str, logger: Logger, logging_on: bool) -> Self {
        let instance = Self {
            core: Core::new(name, logger, logging_on),
            config: Config::default(),
            inputs: Inputs::default(),
            rates: Inputs::default(),
            sim: None,
            #[cfg(feature = "panic-injection")]
            panic_in_next_step: false,
        };
        instance.log_event("fmi2Instantiate: instance created (co-simulation)");
        instance
    }

    pub fn name(&self) -> &str {
        self.core.name()
    }

    pub fn phase(&self) -> Phase {
        self.core.phase
    }

    fn log(&self, status: Status, message: &str) {
        self.core.log(status, message)
    }

    fn log_event(&self, message: &str) {
        self.core.log_event(message)
    }

    /// Runs `body` if `function` is allowed now, and turns a refusal into a logged status.
    fn call(&mut self, function: &str, allowed: u32, body: impl FnOnce(&mut Self) -> Outcome) -> Status {
        guarded(self, function, allowed, body)
    }

    // ---------------------------------------------------------------- life cycle

    /// Builds the simulation (static equilibrium) if the configuration changed. Inlined:
    /// every output read passes here, and the common case is a simulation already built.
    #[inline]
    fn ensure_simulation(&mut self) -> Result<(), Refusal> {
        match self.sim {
            Some(_) => Ok(()),
            None => self.build_simulation(),
        }
    }

    /// The static equilibrium of the current configuration and inputs, as the simulation.
    #[cold]
    fn build_simulation(&mut self) -> Result<(), Refusal> {
        let settings = self.config.solver_settings();
        match Simulation::at_equilibrium(self.config.params.clone(), self.inputs, settings, self.config.start_time) {
            Ok(sim) => {
                let q = sim.state();
                let message = format!(
                    "static equilibrium: delta = ({:e}, {:e}, {:e}) m for F = ({}, {}, {}) N, omega_s = {} rad/s",
                    q[0],
                    q[1],
                    q[2],
                    self.inputs.force.x,
                    self.inputs.force.y,
                    self.inputs.force.z,
                    self.inputs.omega_s
                );
                self.sim = Some(sim);
                self.log_event(&message);
                Ok(())
            }
            Err(e) => Err(refuse(format!("cannot initialize: {e}"))),
        }
    }

    /// Whether the instance has finished initialization and taken no step yet.
    fn at_initial_equilibrium(&self) -> bool {
        self.core.phase == Phase::StepComplete
            && self.sim.as_ref().is_some_and(|sim| sim.time() == self.config.start_time)
    }

    pub fn time(&self) -> f64 {
        self.sim.as_ref().map_or(self.config.start_time, Simulation::time)
    }

    // ----------------------------------------------------------------- stepping

    // -------------------------------------------------------------- FMU state

    /// A state that came from bytes must be one this FMU could have produced.
    fn check_restorable(state: &FmuState) -> Result<(), Refusal> {
        let bad = |what: &str| Err(refuse(format!("the FMU state is not valid: {what}")));
        if matches!(state.phase, Phase::Fatal) {
            return bad("it was captured in the fatal state");
        }
        let c = &state.config;
        if let Some(name) = c.integrator_setting_out_of_range() {
            return Err(refuse(format!("the FMU state is not valid: {name} is out of its range")));
        }
        let finite_inputs = |u: &Inputs| u.force.iter().all(|x| x.is_finite()) && u.omega_s.is_finite();
        if !(finite_inputs(&state.inputs) && finite_inputs(&state.rates) && state.last_successful_time.is_finite()) {
            return bad("non-finite inputs or time");
        }
        if let Some(snapshot) = &state.simulation {
            if let Err(e) = c.params.validate() {
                return Err(refuse(format!("the FMU state is not valid: {e}")));
            }
            if !(snapshot.time.is_finite() && snapshot.state.iter().all(|x| x.is_finite())) {
                return bad("non-finite simulation state");
            }
        }
        Ok(())
    }
}

impl HasCore for Instance {
    fn core(&mut self) -> &mut Core {
        &mut self.core
    }
}

impl FmuInstance for Instance {
    #[cfg(feature = "panic-injection")]
    fn inject_panic(&mut self) {
        self.panic_in_next_step = true;
    }

    fn get_directional_derivative(&mut self, _: &[u32], _: &[u32], _: &[f64], _: &mut [f64]) -> Status {
        self.core.fail("fmi2GetDirectionalDerivative", "not provided (providesDirectionalDerivative = false)")
    }

    /// A tolerance outside [1e-12, 0.1] (or ≤ 0) is replaced, with fmi2Warning.
    fn setup_experiment(&mut self, tolerance: Option<f64>, start: f64, stop: Option<f64>) -> Status {
        self.call("fmi2SetupExperiment", mask::SETUP_EXPERIMENT, |s| {
            let (tolerance, warning) = check_experiment(tolerance, start, stop, DEFAULT_TOLERANCE)?;
            s.config.tolerance = tolerance;
            s.config.start_time = start;
            s.config.stop_time = stop;
            s.sim = None;
            match warning {
                Some(message) => {
                    s.log(Status::Warning, &message);
                    Ok(Status::Warning)
                }
                None => Ok(Status::Ok),
            }
        })
    }

    fn enter_initialization_mode(&mut self) -> Status {
        self.call("fmi2EnterInitializationMode", mask::ENTER_INITIALIZATION_MODE, |s| {
            s.core.phase = Phase::InitializationMode;
            s.sim = None;
            Ok(Status::Ok)
        })
    }

    fn exit_initialization_mode(&mut self) -> Status {
        self.call("fmi2ExitInitializationMode", mask::EXIT_INITIALIZATION_MODE, |s| {
            s.ensure_simulation()?;
            s.core.phase = Phase::StepComplete;
            s.core.last_successful_time = s.config.start_time;
            s.core.last_step_status = Status::Ok;
            Ok(Status::Ok)
        })
    }

    fn reset(&mut self) -> Status {
        self.call("fmi2Reset", mask::RESET, |s| {
            s.core.phase = Phase::Instantiated;
            s.config = Config::default();
            s.inputs = Inputs::default();
            s.rates = Inputs::default();
            s.sim = None;
            s.core.last_successful_time = 0.0;
            s.core.last_step_status = Status::Ok;
            s.log_event("fmi2Reset: back to the instantiated state with start values");
            Ok(Status::Ok)
        })
    }

    fn set_real_input_derivatives(&mut self, vrs: &[u32], orders: &[i32], values: &[f64]) -> Status {
        self.call("fmi2SetRealInputDerivatives", mask::SET_INPUT_DERIVATIVES, |s| {
            let mut rates = s.rates;
            for i in 0..vrs.len() {
                let v = Self::variable(vrs[i], Kind::Real)?;
                let value = values[i];
                check_input_derivative(v, orders[i], value)?;
                match v.vr {
                    vr::F_X => rates.force.x = value,
                    vr::F_Y => rates.force.y = value,
                    vr::F_Z => rates.force.z = value,
                    _ => rates.omega_s = value,
                }
            }
            s.rates = rates;
            Ok(Status::Ok)
        })
    }

    fn get_real_output_derivatives(&mut self, vrs: &[u32], orders: &[i32], values: &mut [f64]) -> Status {
        self.call("fmi2GetRealOutputDerivatives", mask::GET_OUTPUT_DERIVATIVES, |s| {
            for i in 0..vrs.len() {
                let v = Self::variable(vrs[i], Kind::Real)?;
                check_output_derivative(v, orders[i])?;
                let out = output(v.vr).ok_or_else(|| refuse(format!("{} is not an output", v.name)))?;
                values[i] = s.output_derivative(out)?;
            }
            Ok(Status::Ok)
        })
    }

    fn do_step(&mut self, tc: f64, h: f64) -> Status {
        self.call("fmi2DoStep", mask::DO_STEP, |s| {
            #[cfg(feature = "panic-injection")]
            if std::mem::take(&mut s.panic_in_next_step) {
                panic!("panic injected by the test suite");
            }
            let t_end = check_step(s.time(), tc, h, s.config.stop_time)?;
            // Rebuilt if the load changed after initialization (at_initial_equilibrium).
            s.ensure_simulation()?;
            let (inputs, rates) = (s.inputs, s.rates);
            let sim = s.sim.as_mut().ok_or_else(|| refuse("the FMU was not initialized"))?;
            // A failed step leaves the simulation as it was; only new inputs need undoing.
            let before = sim.inputs_would_change(&inputs, &rates).then(|| sim.snapshot().clone());
            sim.set_inputs(inputs, rates);
            let failure = match sim.advance_to(t_end) {
                Err(e) => Some(e.to_string()),
                Ok(()) => {
                    s.inputs = sim.inputs().value;
                    None
                }
            };
            match failure {
                None => {
                    s.core.last_successful_time = t_end;
                    s.core.last_step_status = Status::Ok;
                    Ok(Status::Ok)
                }
                Some(reason) => {
                    if let (Some(sim), Some(before)) = (s.sim.as_mut(), before) {
                        sim.restore(&before);
                    }
                    s.core.phase = Phase::StepFailed;
                    s.core.last_successful_time = tc;
                    s.core.last_step_status = Status::Discard;
                    Err(Refusal {
                        status: Status::Discard,
                        message: format!(
                            "step from t = {tc} to {t_end} failed: {reason}; the FMU stays at t = {tc} \
                             (restore a saved FMU state, or reset)"
                        ),
                    })
                }
            }
        })
    }

    /// Captures the whole state (fmi2GetFMUstate); no heap allocation.
    fn get_fmu_state(&mut self) -> Result<SavedState, Status> {
        guarded_with(self, "fmi2GetFMUstate", mask::FMU_STATE, |s| {
            let simulation = s.sim.as_ref().map(|sim| sim.snapshot().clone());
            let state = FmuState {
                phase: s.core.phase,
                config: s.config.clone(),
                inputs: s.inputs,
                rates: s.rates,
                last_successful_time: s.core.last_successful_time,
                simulation,
            };
            Ok(Box::new(state) as SavedState)
        })
    }

    /// Restores a captured state (fmi2SetFMUstate); also leads out of the error state.
    fn set_fmu_state(&mut self, state: &SavedState) -> Status {
        self.call("fmi2SetFMUstate", mask::FMU_STATE, |s| {
            let Some(state) = state.as_any().downcast_ref::<FmuState>() else {
                return Err(refuse("the FMU state is not one of sabb's"));
            };
            Self::check_restorable(state)?;
            match (&state.simulation, s.sim.as_mut()) {
                (None, _) => s.sim = None,
                (Some(snapshot), Some(sim)) if sim.bearing().params() == &state.config.params => {
                    sim.restore(snapshot);
                }
                (Some(snapshot), _) => {
                    let sim = Simulation::from_snapshot(state.config.params.clone(), snapshot.clone())
                        .map_err(|e| refuse(format!("cannot restore the FMU state: {e}")))?;
                    s.sim = Some(sim);
                }
            }
            s.core.phase = state.phase;
            s.config = state.config.clone();
            s.inputs = state.inputs;
            s.rates = state.rates;
            s.core.last_successful_time = state.last_successful_time;
            s.core.last_step_status = Status::Ok;
            Ok(Status::Ok)
        })
    }

    /// Reads a serialized state (fmi2DeSerializeFMUstate).
    fn deserialize(&mut self, bytes: &[u8]) -> Result<SavedState, Status> {
        guarded_with(self, "fmi2DeSerializeFMUstate", mask::FMU_STATE, |_| {
            let state = FmuState::deserialize(bytes).map_err(refuse)?;
            Self::check_restorable(&state)?;
            Ok(Box::new(state) as SavedState)
        })
    }
}
