//! One FMU instance: the FMI 2.0 co-simulation state machine, the argument
//! checks, and get/set by value reference. Safe Rust: the ABI (abi.rs) turns
//! pointers into slices and calls these methods; every refusal is logged here,
//! once, with the variable, the value and what is allowed.

use nalgebra::Vector3;

use crate::bearing::dynamics::{displacement, shaft_angle, velocity};
use crate::bearing::{BearingParams, DampingLaw, Evaluation, Inputs, State};
use crate::simulation::{outputs_at, outputs_from, Outputs, Simulation, SolverSettings, DEFAULT_TOLERANCE};

use super::state::FmuState;
use super::variables::{lookup, vr, Causality, Kind, VariableInfo};

/// The states of the FMI 2.0 co-simulation state machine (standard §4.2.4).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum Phase {
    Instantiated = 0,
    InitializationMode = 1,
    StepComplete = 2,
    StepFailed = 3,
    Terminated = 4,
    Error = 5,
    Fatal = 6,
}

impl Phase {
    const fn bit(self) -> u32 {
        1 << self as u8
    }

    pub fn from_code(code: u8) -> Option<Self> {
        use Phase::*;
        [Instantiated, InitializationMode, StepComplete, StepFailed, Terminated, Error, Fatal]
            .get(code as usize)
            .copied()
    }
}

/// Where each function may be called (the standard's table in §4.2.4).
pub mod mask {
    use super::Phase::*;
    pub const ANY_BUT_FATAL: u32 = Instantiated.bit()
        | InitializationMode.bit()
        | StepComplete.bit()
        | StepFailed.bit()
        | Terminated.bit()
        | Error.bit();
    pub const SETUP_EXPERIMENT: u32 = Instantiated.bit();
    pub const ENTER_INITIALIZATION_MODE: u32 = Instantiated.bit();
    pub const EXIT_INITIALIZATION_MODE: u32 = InitializationMode.bit();
    pub const TERMINATE: u32 = StepComplete.bit() | StepFailed.bit();
    pub const RESET: u32 = ANY_BUT_FATAL;
    pub const GET: u32 =
        InitializationMode.bit() | StepComplete.bit() | StepFailed.bit() | Terminated.bit() | Error.bit();
    pub const SET_REAL: u32 = Instantiated.bit() | InitializationMode.bit() | StepComplete.bit();
    pub const SET_OTHER: u32 = SET_REAL;
    pub const FMU_STATE: u32 = ANY_BUT_FATAL;
    pub const SET_INPUT_DERIVATIVES: u32 = Instantiated.bit() | InitializationMode.bit() | StepComplete.bit();
    pub const GET_OUTPUT_DERIVATIVES: u32 = StepComplete.bit() | StepFailed.bit() | Terminated.bit() | Error.bit();
    pub const DO_STEP: u32 = StepComplete.bit();
    /// fmi2CancelStep is allowed only while a step is pending; this FMU never returns fmi2Pending.
    pub const CANCEL_STEP: u32 = 0;
    pub const GET_STATUS: u32 = StepComplete.bit() | StepFailed.bit() | Terminated.bit();
}

/// An fmi2Status, as the safe layer sees it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Status {
    Ok,
    Warning,
    Discard,
    Error,
    Fatal,
}

/// The log categories of modelDescription.xml, in order.
pub const LOG_CATEGORIES: [&str; 6] =
    ["logEvents", "logStatusWarning", "logStatusDiscard", "logStatusError", "logStatusFatal", "logAll"];

/// Where log messages go: (status, category, message).
pub type Logger = Box<dyn Fn(Status, &str, &str)>;

/// What `fmi2GetStatus`-family calls may ask for (fmi2StatusKind).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StatusKind {
    DoStepStatus,
    PendingStatus,
    LastSuccessfulTime,
    Terminated,
}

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
    pub start_time: f64,
    pub stop_time: Option<f64>,
}

impl Default for Config {
    fn default() -> Self {
        Self {
            params: BearingParams::default(),
            solver_kind: 0,
            rk4_step: 1e-6,
            max_step: 1.0,
            tolerance: None,
            start_time: 0.0,
            stop_time: None,
        }
    }
}

impl Config {
    fn solver_settings(&self) -> SolverSettings {
        match self.solver_kind {
            1 => SolverSettings::FixedRk4 { step: self.rk4_step },
            2 => {
                SolverSettings::Bdf { tolerance: self.tolerance.unwrap_or(DEFAULT_TOLERANCE), max_step: self.max_step }
            }
            _ => SolverSettings::Adaptive {
                tolerance: self.tolerance.unwrap_or(DEFAULT_TOLERANCE),
                max_step: self.max_step,
            },
        }
    }
}

/// A refusal: the status to return and what to tell the user.
struct Refusal {
    status: Status,
    message: String,
}

fn refuse(message: impl Into<String>) -> Refusal {
    Refusal { status: Status::Error, message: message.into() }
}

type Outcome = Result<Status, Refusal>;

/// Relative tolerance on communication points: masters accumulate time differently.
const TIME_EPSILON: f64 = 1e-9;
/// Step of the central difference along the trajectory for output derivatives (s).
const DERIVATIVE_STEP: f64 = 1e-7;

/// One instance of the FMU.
pub struct Instance {
    name: String,
    logger: Logger,
    logging_on: bool,
    categories: [bool; 6],
    phase: Phase,
    config: Config,
    inputs: Inputs,
    rates: Inputs,
    sim: Option<Simulation>,
    /// The simulation no longer reflects the configuration (initialization mode).
    stale: bool,
    /// Caches for the current state and inputs, dropped together by `forget_outputs`:
    /// the equations of motion evaluated there (fmi2DoStep has them from its finiteness
    /// check; most outputs need nothing else), and all outputs (the secant stiffness and
    /// the contact summary cost four more sweeps over the balls).
    evaluation: Option<Evaluation>,
    outputs: Option<Outputs>,
    last_successful_time: f64,
    last_step_status: Status,
    #[cfg(feature = "panic-injection")]
    pub panic_in_next_step: bool,
}

impl Instance {
    pub fn new(name: &str, logger: Logger, logging_on: bool) -> Self {
        let instance = Self {
            name: name.to_owned(),
            logger,
            logging_on,
            // Warnings and worse are reported unless switched off; events only with logging on.
            categories: [logging_on, true, true, true, true, logging_on],
            phase: Phase::Instantiated,
            config: Config::default(),
            inputs: Inputs::default(),
            rates: Inputs::default(),
            sim: None,
            stale: true,
            evaluation: None,
            outputs: None,
            last_successful_time: 0.0,
            last_step_status: Status::Ok,
            #[cfg(feature = "panic-injection")]
            panic_in_next_step: false,
        };
        instance.log_event("fmi2Instantiate: instance created (co-simulation)");
        instance
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    pub fn phase(&self) -> Phase {
        self.phase
    }

    // ------------------------------------------------------------------ logging

    fn enabled(&self, category: usize) -> bool {
        self.categories[category] || (self.logging_on && self.categories[5])
    }

    fn log(&self, status: Status, message: &str) {
        let category = match status {
            Status::Ok => 0,
            Status::Warning => 1,
            Status::Discard => 2,
            Status::Error => 3,
            Status::Fatal => 4,
        };
        if self.enabled(category) {
            (self.logger)(status, LOG_CATEGORIES[category], message);
        }
    }

    fn log_event(&self, message: &str) {
        if self.logging_on && self.enabled(0) {
            (self.logger)(Status::Ok, LOG_CATEGORIES[0], message);
        }
    }

    /// Logs an error from outside the state machine (the ABI's own checks, a caught panic)
    /// and puts the instance into the error state.
    pub fn fail(&mut self, function: &str, message: &str) -> Status {
        self.log(Status::Error, &format!("{function}: {message}"));
        if self.phase != Phase::Fatal {
            self.phase = Phase::Error;
        }
        Status::Error
    }

    /// Runs `body` if `function` is allowed now, and turns a refusal into a logged status.
    fn call(&mut self, function: &str, allowed: u32, body: impl FnOnce(&mut Self) -> Outcome) -> Status {
        if self.phase.bit() & allowed == 0 {
            let phase = self.phase;
            return self.fail(function, &format!("not allowed in the {phase:?} state (illegal call sequence)"));
        }
        match body(self) {
            Ok(status) => status,
            Err(Refusal { status, message }) => {
                match status {
                    Status::Error => return self.fail(function, &message),
                    Status::Fatal => self.phase = Phase::Fatal,
                    _ => {}
                }
                self.log(status, &format!("{function}: {message}"));
                status
            }
        }
    }

    pub fn set_debug_logging(&mut self, on: bool, categories: &[&str]) -> Status {
        self.call("fmi2SetDebugLogging", mask::ANY_BUT_FATAL, |s| {
            if categories.is_empty() {
                // All debug messages on, or off. The messages that explain a non-OK status
                // (warning, discard, error, fatal) are not debug output: they stay on unless
                // a master switches their category off by name.
                s.logging_on = on;
                if on {
                    s.categories = [true; 6];
                } else {
                    s.categories[0] = false;
                    s.categories[5] = false;
                }
                return Ok(Status::Ok);
            }
            let mut indices = [false; 6];
            for name in categories {
                match LOG_CATEGORIES.iter().position(|c| c == name) {
                    Some(i) => indices[i] = true,
                    None => {
                        return Err(refuse(format!(
                            "unknown log category \"{name}\"; the categories are {}",
                            LOG_CATEGORIES.join(", ")
                        )))
                    }
                }
            }
            s.logging_on = on || s.logging_on;
            for (i, chosen) in indices.iter().enumerate() {
                if *chosen {
                    s.categories[i] = on;
                }
            }
            Ok(Status::Ok)
        })
    }

    // ---------------------------------------------------------------- life cycle

    /// A tolerance outside [1e-12, 0.1] (or ≤ 0) is replaced, with fmi2Warning.
    pub fn setup_experiment(&mut self, tolerance: Option<f64>, start: f64, stop: Option<f64>) -> Status {
        self.call("fmi2SetupExperiment", mask::SETUP_EXPERIMENT, |s| {
            let mut status = Status::Ok;
            let mut tolerance = tolerance;
            if let Some(tol) = tolerance {
                if tol.is_nan() {
                    return Err(refuse("tolerance = NaN is not allowed: it must be a number in (0, 0.1]"));
                }
                // A tolerance the integrator cannot use is adjusted, not fatal to the run.
                let usable = if tol > 0.0 { tol.clamp(1e-12, 0.1) } else { DEFAULT_TOLERANCE };
                if usable != tol {
                    s.log(
                        Status::Warning,
                        &format!("fmi2SetupExperiment: tolerance = {tol:e} is outside [1e-12, 0.1]; using {usable:e}"),
                    );
                    status = Status::Warning;
                    tolerance = Some(usable);
                }
            }
            if !start.is_finite() {
                return Err(refuse(format!("startTime = {start} is not allowed: it must be finite")));
            }
            if let Some(stop) = stop {
                if !(stop.is_finite() && stop >= start) {
                    return Err(refuse(format!(
                        "stopTime = {stop} is not allowed: it must be finite and >= startTime = {start}"
                    )));
                }
            }
            s.config.tolerance = tolerance;
            s.config.start_time = start;
            s.config.stop_time = stop;
            s.stale = true;
            Ok(status)
        })
    }

    pub fn enter_initialization_mode(&mut self) -> Status {
        self.call("fmi2EnterInitializationMode", mask::ENTER_INITIALIZATION_MODE, |s| {
            s.phase = Phase::InitializationMode;
            s.stale = true;
            Ok(Status::Ok)
        })
    }

    pub fn exit_initialization_mode(&mut self) -> Status {
        self.call("fmi2ExitInitializationMode", mask::EXIT_INITIALIZATION_MODE, |s| {
            s.ensure_simulation()?;
            s.phase = Phase::StepComplete;
            s.last_successful_time = s.config.start_time;
            s.last_step_status = Status::Ok;
            Ok(Status::Ok)
        })
    }

    pub fn terminate(&mut self) -> Status {
        self.call("fmi2Terminate", mask::TERMINATE, |s| {
            s.phase = Phase::Terminated;
            Ok(Status::Ok)
        })
    }

    pub fn reset(&mut self) -> Status {
        self.call("fmi2Reset", mask::RESET, |s| {
            s.phase = Phase::Instantiated;
            s.config = Config::default();
            s.inputs = Inputs::default();
            s.rates = Inputs::default();
            s.sim = None;
            s.stale = true;
            s.forget_outputs();
            s.last_successful_time = 0.0;
            s.last_step_status = Status::Ok;
            s.log_event("fmi2Reset: back to the instantiated state with start values");
            Ok(Status::Ok)
        })
    }

    /// Builds the simulation (static equilibrium) if the configuration changed.
    fn ensure_simulation(&mut self) -> Result<(), Refusal> {
        if !self.stale && self.sim.is_some() {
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
                self.stale = false;
                self.forget_outputs();
                self.log_event(&message);
                Ok(())
            }
            Err(e) => Err(refuse(format!("cannot initialize: {e}"))),
        }
    }

    pub fn time(&self) -> f64 {
        match &self.sim {
            Some(sim) if !self.stale => sim.time(),
            _ => self.config.start_time,
        }
    }

    // ------------------------------------------------------------ get and set

    fn variable(vr: u32, kind: Kind) -> Result<&'static VariableInfo, Refusal> {
        let v = lookup(vr).ok_or_else(|| refuse(format!("unknown value reference {vr}")))?;
        if v.kind != kind {
            return Err(refuse(format!("value reference {vr} ({}) is of type {:?}, not {kind:?}", v.name, v.kind)));
        }
        Ok(v)
    }

    fn forget_outputs(&mut self) {
        self.evaluation = None;
        self.outputs = None;
    }

    /// The simulation the outputs are read from, or the refusal when there is none.
    fn output_simulation(&self) -> Result<&Simulation, Refusal> {
        self.sim.as_ref().ok_or_else(|| refuse("outputs are not available: the FMU was not initialized"))
    }

    fn current_evaluation(&mut self) -> Result<Evaluation, Refusal> {
        if let Some(e) = self.evaluation {
            return Ok(e);
        }
        if self.phase == Phase::InitializationMode {
            self.ensure_simulation()?;
        }
        let sim = self.output_simulation()?;
        let e = sim.bearing().evaluate(sim.state(), &self.inputs);
        self.evaluation = Some(e);
        Ok(e)
    }

    fn current_outputs(&mut self) -> Result<Outputs, Refusal> {
        if let Some(o) = self.outputs {
            return Ok(o);
        }
        let e = self.current_evaluation()?;
        let sim = self.output_simulation()?;
        let o = outputs_from(sim.bearing(), sim.state(), &self.inputs, &e);
        self.outputs = Some(o);
        Ok(o)
    }

    /// The outputs that need only the state and the evaluated equations of motion;
    /// `None` for the others.
    fn evaluated_output(&mut self, vr: u32) -> Result<Option<f64>, Refusal> {
        // Which quantity (from the evaluation e and the state y) and the first value
        // reference of its components.
        let (quantity, first): (fn(&Evaluation, &State) -> Vector3<f64>, u32) = match vr {
            vr::DELTA_X..=vr::DELTA_Z => (|_, y| displacement(y), vr::DELTA_X),
            vr::V_X..=vr::V_Z => (|_, y| velocity(y), vr::V_X),
            vr::A_X..=vr::A_Z => (|e, _| e.acceleration, vr::A_X),
            vr::FB_X..=vr::FB_Z => (|e, _| e.restoring_force, vr::FB_X),
            vr::KT_X..=vr::KT_Z => (|e, _| e.tangent_diagonal, vr::KT_X),
            vr::FT_X..=vr::FT_Z => (|e, y| e.transmitted_force(&velocity(y)), vr::FT_X),
            vr::THETA_S => (|_, y| Vector3::repeat(shaft_angle(y)), vr::THETA_S),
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

    fn real_value(&mut self, v: &VariableInfo) -> Result<f64, Refusal> {
        let c = &self.config;
        let p = &c.params;
        Ok(match v.vr {
            vr::F_X => self.inputs.force.x,
            vr::F_Y => self.inputs.force.y,
            vr::F_Z => self.inputs.force.z,
            vr::OMEGA_S => self.inputs.omega_s,
            vr::D_B => p.d_b,
            vr::F_IR => p.f_ir,
            vr::F_OR => p.f_or,
            vr::ALPHA_0 => p.alpha_0,
            vr::M => p.mass,
            vr::K => p.k_contact,
            vr::SIGMA => p.sigma,
            vr::E => p.e,
            vr::G => p.g,
            vr::P_N => p.p_n,
            vr::P_IRW => p.p_irw,
            vr::THETA0_IRW => p.theta0_irw,
            vr::P_ORW => p.p_orw,
            vr::THETA0_ORW => p.theta0_orw,
            vr::PSI_0 => p.psi_0,
            vr::THETA0_S => p.theta0_s,
            vr::RK4_STEP => c.rk4_step,
            vr::MAX_STEP => c.max_step,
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
        let p = &self.config.params;
        Ok(match v.vr {
            vr::N_B => p.n_b as i32,
            vr::N_IRW => p.n_irw as i32,
            vr::N_ORW => p.n_orw as i32,
            vr::DAMPING_LAW => p.damping_law.code(),
            vr::SOLVER => self.config.solver_kind,
            vr::N_LOADED_1 => self.current_outputs()?.loaded_balls[0] as i32,
            vr::N_LOADED_2 => self.current_outputs()?.loaded_balls[1] as i32,
            other => return Err(refuse(format!("value reference {other} ({}) has no Integer value", v.name))),
        })
    }

    pub fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> Status {
        self.call("fmi2GetReal", mask::GET, |s| {
            for (i, &r) in vrs.iter().enumerate() {
                let v = Self::variable(r, Kind::Real)?;
                values[i] = s.real_value(v)?;
            }
            Ok(Status::Ok)
        })
    }

    pub fn get_integer(&mut self, vrs: &[u32], values: &mut [i32]) -> Status {
        self.call("fmi2GetInteger", mask::GET, |s| {
            for (i, &r) in vrs.iter().enumerate() {
                let v = Self::variable(r, Kind::Integer)?;
                values[i] = s.integer_value(v)?;
            }
            Ok(Status::Ok)
        })
    }

    /// This FMU has no Boolean or String variables: any value reference is refused.
    pub fn get_or_set_other(&mut self, function: &str, allowed: u32, kind: &str, vrs: &[u32]) -> Status {
        self.call(function, allowed, |_| match vrs.first() {
            None => Ok(Status::Ok),
            Some(&r) => Err(match lookup(r) {
                Some(v) => refuse(format!("value reference {r} ({}) is of type {:?}, not {kind}", v.name, v.kind)),
                None => refuse(format!("unknown value reference {r}; this FMU has no {kind} variables")),
            }),
        })
    }

    /// Checks that `v` may be set now to `value`.
    fn check_settable(&self, v: &VariableInfo, value: f64) -> Result<(), Refusal> {
        match v.causality {
            Causality::Output => return Err(refuse(format!("{} is an output and cannot be set", v.name))),
            Causality::Parameter
                if self.phase.bit() & (Phase::Instantiated.bit() | Phase::InitializationMode.bit()) == 0 =>
            {
                return Err(refuse(format!(
                    "{} is a fixed parameter: it can be set only before fmi2ExitInitializationMode",
                    v.name
                )))
            }
            _ => {}
        }
        let (min, max) = (v.min.unwrap_or(f64::NEG_INFINITY), v.max.unwrap_or(f64::INFINITY));
        if !value.is_finite() || value < min || value > max {
            let unit = if v.unit.is_empty() { String::new() } else { format!(" {}", v.unit) };
            return Err(refuse(format!(
                "{} = {value} is not allowed: {} must be finite and in [{min}, {max}]{unit}",
                v.name, v.name
            )));
        }
        Ok(())
    }

    fn apply_real(config: &mut Config, inputs: &mut Inputs, rates: &mut Inputs, vr: u32, value: f64) {
        let p = &mut config.params;
        match vr {
            vr::F_X => (inputs.force.x, rates.force.x) = (value, 0.0),
            vr::F_Y => (inputs.force.y, rates.force.y) = (value, 0.0),
            vr::F_Z => (inputs.force.z, rates.force.z) = (value, 0.0),
            vr::OMEGA_S => (inputs.omega_s, rates.omega_s) = (value, 0.0),
            vr::D_B => p.d_b = value,
            vr::F_IR => p.f_ir = value,
            vr::F_OR => p.f_or = value,
            vr::ALPHA_0 => p.alpha_0 = value,
            vr::M => p.mass = value,
            vr::K => p.k_contact = value,
            vr::SIGMA => p.sigma = value,
            vr::E => p.e = value,
            vr::G => p.g = value,
            vr::P_N => p.p_n = value,
            vr::P_IRW => p.p_irw = value,
            vr::THETA0_IRW => p.theta0_irw = value,
            vr::P_ORW => p.p_orw = value,
            vr::THETA0_ORW => p.theta0_orw = value,
            vr::PSI_0 => p.psi_0 = value,
            vr::THETA0_S => p.theta0_s = value,
            vr::RK4_STEP => config.rk4_step = value,
            vr::MAX_STEP => config.max_step = value,
            _ => unreachable!("every settable Real is listed"),
        }
    }

    /// Whether `params` fails validation because of the variable `name`.
    fn physics_refuses(params: &BearingParams, name: &str) -> Option<String> {
        match params.validate() {
            Err(e @ crate::bearing::BearingError::InvalidValue { name: n, .. }) if n == name => Some(e.to_string()),
            _ => None,
        }
    }

    /// Sets inputs and parameters; all or nothing.
    fn set_values(&mut self, pairs: impl Iterator<Item = (u32, f64)>, kind: Kind) -> Outcome {
        let mut config = self.config.clone();
        let mut inputs = self.inputs;
        let mut rates = self.rates;
        let mut parameters_changed = false;
        for (r, value) in pairs {
            let v = Self::variable(r, kind)?;
            self.check_settable(v, value)?;
            match kind {
                Kind::Real => Self::apply_real(&mut config, &mut inputs, &mut rates, r, value),
                Kind::Integer => {
                    let n = value as i32;
                    match r {
                        vr::N_B => config.params.n_b = n as usize,
                        vr::N_IRW => config.params.n_irw = n as usize,
                        vr::N_ORW => config.params.n_orw = n as usize,
                        vr::DAMPING_LAW => {
                            config.params.damping_law = DampingLaw::from_code(n).unwrap_or(DampingLaw::Tangent)
                        }
                        vr::SOLVER => config.solver_kind = n,
                        _ => unreachable!("every settable Integer is listed"),
                    }
                }
            }
            if v.causality == Causality::Parameter {
                parameters_changed = true;
                if let Some(message) = Self::physics_refuses(&config.params, v.name) {
                    return Err(refuse(message));
                }
            }
        }
        let inputs_changed = inputs != self.inputs || rates != self.rates;
        self.config = config;
        self.inputs = inputs;
        self.rates = rates;
        if parameters_changed || (inputs_changed && self.phase == Phase::InitializationMode) {
            self.stale = true;
        }
        if inputs_changed || parameters_changed {
            self.forget_outputs();
        }
        Ok(Status::Ok)
    }

    pub fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Status {
        self.call("fmi2SetReal", mask::SET_REAL, |s| {
            s.set_values(vrs.iter().copied().zip(values.iter().copied()), Kind::Real)
        })
    }

    pub fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> Status {
        self.call("fmi2SetInteger", mask::SET_OTHER, |s| {
            s.set_values(vrs.iter().copied().zip(values.iter().map(|&n| n as f64)), Kind::Integer)
        })
    }

    // ------------------------------------------------------ input and output derivatives

    pub fn set_real_input_derivatives(&mut self, vrs: &[u32], orders: &[i32], values: &[f64]) -> Status {
        self.call("fmi2SetRealInputDerivatives", mask::SET_INPUT_DERIVATIVES, |s| {
            let mut rates = s.rates;
            for i in 0..vrs.len() {
                let v = Self::variable(vrs[i], Kind::Real)?;
                if v.causality != Causality::Input {
                    return Err(refuse(format!("{} is not an input: only inputs have input derivatives", v.name)));
                }
                if orders[i] != 1 {
                    return Err(refuse(format!(
                        "order = {} for {} is not allowed: this FMU interpolates inputs linearly (order 1 only)",
                        orders[i], v.name
                    )));
                }
                let value = values[i];
                if !value.is_finite() || value.abs() > 1e12 {
                    return Err(refuse(format!(
                        "d{}/dt = {value} is not allowed: it must be finite and in [-1e12, 1e12]",
                        v.name
                    )));
                }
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

    pub fn get_real_output_derivatives(&mut self, vrs: &[u32], orders: &[i32], values: &mut [f64]) -> Status {
        self.call("fmi2GetRealOutputDerivatives", mask::GET_OUTPUT_DERIVATIVES, |s| {
            for i in 0..vrs.len() {
                let v = Self::variable(vrs[i], Kind::Real)?;
                if v.causality != Causality::Output {
                    return Err(refuse(format!("{} is not an output", v.name)));
                }
                if orders[i] != 1 {
                    return Err(refuse(format!(
                        "order = {} for {} is not allowed: maxOutputDerivativeOrder is 1",
                        orders[i], v.name
                    )));
                }
                values[i] = s.output_derivative(v.vr)?;
            }
            Ok(Status::Ok)
        })
    }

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
        let f = b.state_derivative(&y, &ramp.at(0.0));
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

    pub fn do_step(&mut self, tc: f64, h: f64) -> Status {
        self.call("fmi2DoStep", mask::DO_STEP, |s| {
            #[cfg(feature = "panic-injection")]
            if std::mem::take(&mut s.panic_in_next_step) {
                panic!("panic injected by the test suite");
            }
            let t = s.time();
            if !tc.is_finite() {
                return Err(refuse(format!("currentCommunicationPoint = {tc} is not allowed: it must be finite")));
            }
            if !(h.is_finite() && h > 0.0) {
                return Err(refuse(format!("communicationStepSize = {h} is not allowed: it must be finite and > 0")));
            }
            if (tc - t).abs() > TIME_EPSILON * t.abs().max(h) {
                return Err(refuse(format!(
                    "currentCommunicationPoint = {tc} is not the FMU's time {t}: steps must follow one another"
                )));
            }
            let t_end = tc + h;
            if let Some(stop) = s.config.stop_time {
                if t_end > stop + TIME_EPSILON * stop.abs().max(h) {
                    return Err(refuse(format!("the step to t = {t_end} goes past stopTime = {stop}")));
                }
            }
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
                    let e = sim.bearing().evaluate(sim.state(), &after);
                    let finite = sim.state().iter().all(|x| x.is_finite())
                        && [e.restoring_force, e.acceleration, e.tangent_diagonal]
                            .iter()
                            .all(|v| v.iter().all(|x| x.is_finite()));
                    if finite {
                        s.inputs = after;
                        s.forget_outputs();
                        s.evaluation = Some(e);
                        None
                    } else {
                        Some(format!("the outputs at t = {t_end} are not finite"))
                    }
                }
            };
            match failure {
                None => {
                    s.last_successful_time = t_end;
                    s.last_step_status = Status::Ok;
                    Ok(Status::Ok)
                }
                Some(reason) => {
                    if let Some(sim) = s.sim.as_mut() {
                        sim.restore(&before);
                    }
                    s.forget_outputs();
                    s.phase = Phase::StepFailed;
                    s.last_successful_time = tc;
                    s.last_step_status = Status::Discard;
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

    pub fn cancel_step(&mut self) -> Status {
        self.call("fmi2CancelStep", mask::CANCEL_STEP, |_| Ok(Status::Ok))
    }

    pub fn get_status(&mut self, kind: StatusKind) -> (Status, Status) {
        let mut value = Status::Ok;
        let status = self.call("fmi2GetStatus", mask::GET_STATUS, |s| match kind {
            StatusKind::DoStepStatus => {
                value = s.last_step_status;
                Ok(Status::Ok)
            }
            _ => Err(Refusal {
                status: Status::Discard,
                message: format!("status kind {kind:?} has no fmi2Status value"),
            }),
        });
        (status, value)
    }

    pub fn get_real_status(&mut self, kind: StatusKind) -> (Status, f64) {
        let mut value = 0.0;
        let status = self.call("fmi2GetRealStatus", mask::GET_STATUS, |s| match kind {
            StatusKind::LastSuccessfulTime => {
                value = s.last_successful_time;
                Ok(Status::Ok)
            }
            _ => Err(Refusal { status: Status::Discard, message: format!("status kind {kind:?} has no Real value") }),
        });
        (status, value)
    }

    pub fn get_boolean_status(&mut self, kind: StatusKind) -> (Status, bool) {
        let status = self.call("fmi2GetBooleanStatus", mask::GET_STATUS, |_| match kind {
            StatusKind::Terminated => Ok(Status::Ok),
            _ => {
                Err(Refusal { status: Status::Discard, message: format!("status kind {kind:?} has no Boolean value") })
            }
        });
        (status, false)
    }

    /// For status kinds with no value of the asked type (fmi2GetIntegerStatus, fmi2GetStringStatus).
    pub fn get_unavailable_status(&mut self, function: &str, kind: StatusKind) -> Status {
        self.call(function, mask::GET_STATUS, |_| {
            Err(Refusal { status: Status::Discard, message: format!("status kind {kind:?} has no value of this type") })
        })
    }

    // -------------------------------------------------------------- FMU state

    /// Captures the whole state (fmi2GetFMUstate); no heap allocation.
    pub fn get_fmu_state(&mut self) -> Result<FmuState, Status> {
        let mut out = None;
        let status = self.call("fmi2GetFMUstate", mask::FMU_STATE, |s| {
            let simulation = if s.stale { None } else { s.sim.as_ref().map(|sim| sim.snapshot().clone()) };
            out = Some(FmuState {
                phase: s.phase,
                config: s.config.clone(),
                inputs: s.inputs,
                rates: s.rates,
                last_successful_time: s.last_successful_time,
                simulation,
            });
            Ok(Status::Ok)
        });
        out.ok_or(status)
    }

    /// Restores a captured state (fmi2SetFMUstate); also leads out of the error state.
    pub fn set_fmu_state(&mut self, state: &FmuState) -> Status {
        self.call("fmi2SetFMUstate", mask::FMU_STATE, |s| {
            Self::check_restorable(state)?;
            match (&state.simulation, s.sim.as_mut()) {
                (None, _) => s.stale = true,
                (Some(snapshot), Some(sim)) if sim.bearing().params() == &state.config.params => {
                    sim.restore(snapshot);
                    s.stale = false;
                }
                (Some(snapshot), _) => {
                    let sim = Simulation::from_snapshot(state.config.params.clone(), snapshot.clone())
                        .map_err(|e| refuse(format!("cannot restore the FMU state: {e}")))?;
                    s.sim = Some(sim);
                    s.stale = false;
                }
            }
            s.phase = state.phase;
            s.config = state.config.clone();
            s.inputs = state.inputs;
            s.rates = state.rates;
            s.last_successful_time = state.last_successful_time;
            s.last_step_status = Status::Ok;
            s.forget_outputs();
            Ok(Status::Ok)
        })
    }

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

    /// Serializes a captured state; `function` names the caller for messages.
    pub fn serialize_check(&mut self, function: &str) -> Status {
        self.call(function, mask::FMU_STATE, |_| Ok(Status::Ok))
    }

    /// Reads a serialized state (fmi2DeSerializeFMUstate).
    pub fn deserialize(&mut self, bytes: &[u8]) -> Result<FmuState, Status> {
        let mut out = None;
        let status = self.call("fmi2DeSerializeFMUstate", mask::FMU_STATE, |_| {
            let state = FmuState::deserialize(bytes).map_err(refuse)?;
            Self::check_restorable(&state)?;
            out = Some(state);
            Ok(Status::Ok)
        });
        out.ok_or(status)
    }
}
