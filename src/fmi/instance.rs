//! One FMU instance: the FMI 2.0 co-simulation state machine, the argument
//! checks, and get/set by value reference. Safe Rust: the ABI (abi.rs) turns
//! pointers into slices and calls these methods; every refusal is logged here,
//! once, with the variable, the value and what is allowed.

use nalgebra::Vector3;

use crate::bearing::dynamics::{shaft_angle, velocity};
use crate::bearing::{Evaluation, Inputs, State};
use crate::simulation::{outputs_at, Outputs, Simulation, DEFAULT_TOLERANCE};

use super::core::SavedState;
use super::core::{
    check_experiment, check_input_derivative, check_output_derivative, check_settable, check_step, guarded,
    guarded_with, physics_refuses, refuse, variable as table_variable, Core, FmuInstance, HasCore, Outcome, Refusal,
    Variables,
};
pub use super::core::{mask, Logger, Phase, Status, StatusKind};
pub use super::sabb_state::Config;
use super::sabb_state::FmuState;
use super::variables::{lookup, vr, Causality, Kind, VariableInfo};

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

    /// Builds the simulation (static equilibrium) if the configuration changed.
    fn ensure_simulation(&mut self) -> Result<(), Refusal> {
        if self.sim.is_some() {
            return Ok(());
        }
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

    // ------------------------------------------------------------ get and set

    fn variable(vr: u32, kind: Kind) -> Result<&'static VariableInfo, Refusal> {
        table_variable(lookup, vr, kind)
    }

    /// The simulation the outputs are read from, or the refusal when there is none.
    fn output_simulation(&self) -> Result<&Simulation, Refusal> {
        self.sim.as_ref().ok_or_else(|| refuse("outputs are not available: the FMU was not initialized"))
    }

    /// The simulation the outputs are read from, rebuilt first if the configuration
    /// changed after instantiation.
    fn current_simulation(&mut self) -> Result<&Simulation, Refusal> {
        if self.core.phase != Phase::Instantiated {
            self.ensure_simulation()?;
        }
        self.output_simulation()
    }

    /// The equations of motion at the current state with the inputs the master set.
    fn current_evaluation(&mut self) -> Result<Evaluation, Refusal> {
        let inputs = self.inputs;
        Ok(self.current_simulation()?.evaluation(&inputs))
    }

    /// Every output at the current state with the inputs the master set.
    fn current_outputs(&mut self) -> Result<Outputs, Refusal> {
        let inputs = self.inputs;
        Ok(self.current_simulation()?.outputs_for(&inputs))
    }

    /// The outputs that need only the state and the evaluated equations of motion;
    /// `None` for the others. The state's own components (δ, v, θ_s) need no evaluation.
    fn evaluated_output(&mut self, vr: u32) -> Result<Option<f64>, Refusal> {
        if let vr::DELTA_X..=vr::DELTA_Z | vr::V_X..=vr::V_Z | vr::THETA_S = vr {
            let y = self.current_simulation()?.state();
            return Ok(Some(match vr {
                vr::DELTA_X..=vr::DELTA_Z => y[(vr - vr::DELTA_X) as usize],
                vr::V_X..=vr::V_Z => y[3 + (vr - vr::V_X) as usize],
                _ => shaft_angle(y),
            }));
        }
        // Which quantity (from the evaluation e and the state y) and the first value
        // reference of its components.
        let (quantity, first): (fn(&Evaluation, &State) -> Vector3<f64>, u32) = match vr {
            vr::A_X..=vr::A_Z => (|e, _| e.acceleration, vr::A_X),
            vr::FB_X..=vr::FB_Z => (|e, _| e.restoring_force, vr::FB_X),
            vr::KT_X..=vr::KT_Z => (|e, _| e.tangent_diagonal, vr::KT_X),
            vr::FT_X..=vr::FT_Z => (|e, y| e.transmitted_force(&velocity(y)), vr::FT_X),
            _ => return Ok(None),
        };
        let e = self.current_evaluation()?;
        let sim = self.output_simulation()?;
        Ok(Some(quantity(&e, sim.state())[(vr - first) as usize]))
    }

    fn output_value(o: &Outputs, stats: crate::solver::Stats, vr: u32) -> Option<f64> {
        let v3 = |v: &Vector3<f64>, i: u32, base: u32| v[(i - base) as usize];
        Some(match vr {
            vr::DELTA_X..=vr::DELTA_Z => v3(&o.displacement, vr, vr::DELTA_X),
            vr::V_X..=vr::V_Z => v3(&o.velocity, vr, vr::V_X),
            vr::A_X..=vr::A_Z => v3(&o.acceleration, vr, vr::A_X),
            vr::FB_X..=vr::FB_Z => v3(&o.restoring_force, vr, vr::FB_X),
            vr::K_X..=vr::K_Z => v3(&o.secant_stiffness, vr, vr::K_X),
            vr::THETA_S => o.shaft_angle,
            vr::OMEGA_C => o.cage_speed,
            vr::KT_X..=vr::KT_Z => v3(&o.tangent_stiffness, vr, vr::KT_X),
            vr::FT_X..=vr::FT_Z => v3(&o.transmitted_force, vr, vr::FT_X),
            vr::Q_MAX => o.max_contact_load,
            vr::SOLVER_RHS_EVALUATIONS => stats.rhs_evaluations as f64,
            vr::SOLVER_STEPS => stats.accepted_steps as f64,
            _ => return None,
        })
    }

    /// Sets input or parameter `v`, already checked, to `value`.
    fn apply(config: &mut Config, inputs: &mut Inputs, rates: &mut Inputs, v: &VariableInfo, value: f64) {
        if v.causality == Causality::Parameter && config.params.set(v.name, value) {
            return;
        }
        match v.vr {
            vr::F_X => (inputs.force.x, rates.force.x) = (value, 0.0),
            vr::F_Y => (inputs.force.y, rates.force.y) = (value, 0.0),
            vr::F_Z => (inputs.force.z, rates.force.z) = (value, 0.0),
            vr::OMEGA_S => (inputs.omega_s, rates.omega_s) = (value, 0.0),
            vr::RK4_STEP => config.rk4_step = value,
            vr::MAX_STEP => config.max_step = value,
            vr::TOLERANCE => config.default_tolerance = value,
            vr::SOLVER => config.solver_kind = value as i32,
            _ => unreachable!("every input and parameter is listed"),
        }
    }

    // ------------------------------------------------------ input and output derivatives

    fn output_derivative(&mut self, r: u32) -> Result<f64, Refusal> {
        let o = self.current_outputs()?;
        let sim = self.sim.as_ref().ok_or_else(|| refuse("the FMU was not initialized"))?;
        let exact = match r {
            vr::DELTA_X..=vr::DELTA_Z => Some(o.velocity[(r - vr::DELTA_X) as usize]),
            vr::V_X..=vr::V_Z => Some(o.acceleration[(r - vr::V_X) as usize]),
            vr::THETA_S => Some(self.inputs.omega_s),
            vr::OMEGA_C => Some(sim.bearing().cage_speed(self.rates.omega_s)),
            vr::SOLVER_RHS_EVALUATIONS | vr::SOLVER_STEPS => Some(0.0),
            _ => None,
        };
        if let Some(d) = exact {
            return Ok(d);
        }
        // Central difference along the trajectory: y ± ε·f(y), inputs at t ± ε.
        let b = sim.bearing();
        let y = *sim.state();
        let ramp = crate::bearing::InputRamp { t0: 0.0, value: self.inputs, rate: self.rates };
        let f = b.state_derivative(&y, &ramp.at(0.0), &b.angles(shaft_angle(&y)));
        let at = |dt: f64| {
            let yy: State = y + f * dt;
            outputs_at(b, &yy, &ramp.at(dt))
        };
        let (plus, minus) = (at(DERIVATIVE_STEP), at(-DERIVATIVE_STEP));
        let stats = sim.stats();
        let value = |o: &Outputs| Self::output_value(o, stats, r).unwrap_or(f64::NAN);
        Ok((value(&plus) - value(&minus)) / (2.0 * DERIVATIVE_STEP))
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
        if !(0..=2).contains(&c.solver_kind) {
            return bad("unknown solver");
        }
        if !(1e-12..=0.1).contains(&c.default_tolerance) {
            return bad("tolerance out of range");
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

impl Variables for Instance {
    fn table() -> fn(u32) -> Option<&'static VariableInfo> {
        lookup
    }

    fn real_value(&mut self, v: &VariableInfo) -> Result<f64, Refusal> {
        let c = &self.config;
        // Only a parameter is looked up by name: an exchange's outputs go straight on.
        if let Some(value) = (v.causality == Causality::Parameter).then(|| c.params.get(v.name)).flatten() {
            return Ok(value);
        }
        Ok(match v.vr {
            vr::F_X => self.inputs.force.x,
            vr::F_Y => self.inputs.force.y,
            vr::F_Z => self.inputs.force.z,
            vr::OMEGA_S => self.inputs.omega_s,
            vr::RK4_STEP => c.rk4_step,
            vr::MAX_STEP => c.max_step,
            vr::TOLERANCE => c.default_tolerance,
            other => {
                if let Some(value) = self.evaluated_output(other)? {
                    return Ok(value);
                }
                let o = self.current_outputs()?;
                let stats = self.sim.as_ref().map(|s| s.stats()).unwrap_or_default();
                Self::output_value(&o, stats, other)
                    .ok_or_else(|| refuse(format!("value reference {other} ({}) has no Real value", v.name)))?
            }
        })
    }

    fn integer_value(&mut self, v: &VariableInfo) -> Result<i32, Refusal> {
        if let Some(value) = (v.causality == Causality::Parameter).then(|| self.config.params.get(v.name)).flatten() {
            return Ok(value as i32);
        }
        Ok(match v.vr {
            vr::SOLVER => self.config.solver_kind,
            vr::N_LOADED_1 => self.current_outputs()?.loaded_balls[0] as i32,
            vr::N_LOADED_2 => self.current_outputs()?.loaded_balls[1] as i32,
            other => return Err(refuse(format!("value reference {other} ({}) has no Integer value", v.name))),
        })
    }

    /// Sets inputs and parameters; all or nothing.
    fn set_values(&mut self, pairs: &mut dyn Iterator<Item = (u32, f64)>, kind: Kind) -> Outcome {
        let mut config = self.config.clone();
        let mut inputs = self.inputs;
        let mut rates = self.rates;
        let mut parameters_changed = false;
        for (r, value) in pairs {
            let v = Self::variable(r, kind)?;
            check_settable(self.core.phase, v, value)?;
            Self::apply(&mut config, &mut inputs, &mut rates, v, value);
            if v.causality == Causality::Parameter {
                parameters_changed = true;
                physics_refuses(&config.params, v.name)?;
            }
        }
        let inputs_changed = inputs != self.inputs || rates != self.rates;
        // Until the first step the state is the static equilibrium of the load: a master
        // that breaks an algebraic loop at this FMU delivers the partner's load only
        // after initialization (docs/model.md, "Initialization in a loop").
        let load_changed_before_first_step = inputs.force != self.inputs.force && self.at_initial_equilibrium();
        self.config = config;
        self.inputs = inputs;
        self.rates = rates;
        if parameters_changed
            || (inputs_changed && self.core.phase == Phase::InitializationMode)
            || load_changed_before_first_step
        {
            self.sim = None;
        }
        Ok(Status::Ok)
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
                values[i] = s.output_derivative(v.vr)?;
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
            let before = sim.snapshot().clone();
            sim.set_inputs(inputs, rates);
            let result = sim.advance_to(t_end);
            let failure = match result {
                Err(e) => Some(e.to_string()),
                Ok(()) => {
                    // Every output is finite when the state, the ball forces and the
                    // acceleration are (one contact evaluation, kept for the outputs);
                    // the rest is computed when a master asks for it.
                    let after = sim.inputs().value;
                    let e = sim.evaluation(&after);
                    let finite = sim.state().iter().all(|x| x.is_finite())
                        && [e.restoring_force, e.acceleration, e.tangent_diagonal]
                            .iter()
                            .all(|v| v.iter().all(|x| x.is_finite()));
                    if finite {
                        s.inputs = after;
                        None
                    } else {
                        Some(format!("the outputs at t = {t_end} are not finite"))
                    }
                }
            };
            match failure {
                None => {
                    s.core.last_successful_time = t_end;
                    s.core.last_step_status = Status::Ok;
                    Ok(Status::Ok)
                }
                Some(reason) => {
                    if let Some(sim) = s.sim.as_mut() {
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
