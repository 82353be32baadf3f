//! One instance of the force element, sabb_element.fmu: the journal's motion in, the
//! bearing force and its exact partial derivatives out ([`crate::bearing::element`]).
//! Its only state is the shaft angle θ_s = θ0_s + ∫ω_s dt, advanced exactly over a
//! step, also along a speed ramp given by the input derivative of ω_s.

use nalgebra::Vector3;

use crate::bearing::contact::Angles;
use crate::bearing::{Bearing, BearingParams, ContactSummary, ElementForce, ElementForces, Equilibrium};

use super::core::{
    check_experiment, check_input_derivative, check_output_derivative, check_settable, check_step, guarded,
    guarded_with, inputs_only, mask, physics_refuses, refuse, variable, Core, FmuInstance, HasCore, Logger, Outcome,
    Phase, Refusal, Status, Variables,
};
use super::core::{SavedState, Snapshot};
use super::state::{decode_params, encode_params, frame, unframe, DecodeError, Decoder, Encoder};
use super::variables::element::{lookup, start, vr, GUID, VARIABLES};
use super::variables::{Causality, Kind, VariableInfo};

/// The element's seven inputs, in the order of their value references.
pub const INPUTS: usize = 7;
// The inputs are held in arrays indexed by their value references, 0 to 6.
const _: () = assert!(vr::DELTA_X == 0 && vr::V_X == 3 && vr::OMEGA_S == INPUTS as u32 - 1);

/// Step of the central difference for output derivatives and for the directional
/// derivatives of the stiffness outputs, relative to the input scales below.
const DIFFERENCE_STEP: f64 = 1e-4;
/// Scales of δ (m), v (m/s) and ω_s (rad/s) for those differences.
const INPUT_SCALES: [f64; INPUTS] = [1e-6, 1e-6, 1e-6, 1e-3, 1e-3, 1e-3, 1.0];

/// Everything that makes up an element instance's state (fmi2GetFMUstate).
#[derive(Clone, Debug, PartialEq)]
pub struct ElementState {
    pub phase: Phase,
    pub params: BearingParams,
    /// The parameters F_static_x, _y, _z (N).
    pub static_load: [f64; 3],
    pub start_time: f64,
    pub stop_time: Option<f64>,
    /// (δx, δy, δz, vx, vy, vz, ω_s) and their rates.
    pub inputs: [f64; INPUTS],
    pub rates: [f64; INPUTS],
    pub time: f64,
    pub theta_s: f64,
    pub last_successful_time: f64,
}

/// The bearing of the current parameters, what it computed at the last journal
/// position, velocity and shaft angle asked about, and the static equilibrium of the
/// parameters once asked for.
struct Model {
    bearing: Bearing,
    evaluated: Option<(Key, Evaluated)>,
    equilibrium: Option<Equilibrium>,
    /// The ball angles at the last θ_s asked about: θ_s changes only at a step, the
    /// journal's position and velocity at every exchange and every column of a Jacobian.
    angles: Option<(u64, Angles)>,
}

/// `bearing.angles(theta)`, from `held` when it holds that very θ_s.
fn angles_at<'a>(bearing: &Bearing, held: &'a mut Option<(u64, Angles)>, theta: f64) -> &'a Angles {
    if held.as_ref().is_some_and(|(bits, _)| *bits != theta.to_bits()) {
        *held = None;
    }
    &held.get_or_insert_with(|| (theta.to_bits(), bearing.angles(theta))).1
}

/// (δ, v, θ_s) bit for bit: what an evaluation depends on besides the parameters.
type Key = [u64; 7];

fn key(q: &Vector3<f64>, v: &Vector3<f64>, theta: f64) -> Key {
    crate::bits::key(q.iter().chain(v.iter()).chain([&theta]))
}

/// What the element computes at one (δ, v, θ_s): the forces always, the derivatives and
/// the contact summary when an output needs them. A new key is a new evaluation, so
/// nothing has to be forgotten by hand.
#[derive(Clone, Copy, Debug)]
struct Evaluated {
    force: ElementForce,
    derivatives: Option<ElementForces>,
    summary: Option<ContactSummary>,
}

/// One instance of sabb_element.fmu.
pub struct ElementInstance {
    core: Core,
    params: BearingParams,
    static_load: [f64; 3],
    start_time: f64,
    stop_time: Option<f64>,
    inputs: [f64; INPUTS],
    rates: [f64; INPUTS],
    time: f64,
    theta_s: f64,
    /// Built from the parameters when first needed after they change.
    model: Option<Model>,
    #[cfg(feature = "panic-injection")]
    panic_in_next_step: bool,
}

fn displacement(u: &[f64; INPUTS]) -> Vector3<f64> {
    Vector3::new(u[0], u[1], u[2])
}

fn velocity(u: &[f64; INPUTS]) -> Vector3<f64> {
    Vector3::new(u[3], u[4], u[5])
}

impl HasCore for ElementInstance {
    fn core(&mut self) -> &mut Core {
        &mut self.core
    }
}

impl ElementInstance {
    pub fn new(name: &str, logger: Logger, logging_on: bool) -> Self {
        let params = BearingParams::default();
        let instance = Self {
            core: Core::new(name, logger, logging_on),
            theta_s: params.theta0_s,
            params,
            static_load: Self::start_static_load(),
            start_time: 0.0,
            stop_time: None,
            inputs: Self::start_inputs(),
            rates: [0.0; INPUTS],
            time: 0.0,
            model: None,
            #[cfg(feature = "panic-injection")]
            panic_in_next_step: false,
        };
        instance.core.log_event("fmi2Instantiate: force element created (co-simulation)");
        instance
    }

    fn start_static_load() -> [f64; 3] {
        [start::F_STATIC_X, start::F_STATIC_Y, start::F_STATIC_Z]
    }

    fn start_inputs() -> [f64; INPUTS] {
        let mut u = [0.0; INPUTS];
        for (i, v) in lookup_inputs().enumerate() {
            u[i] = v.start.unwrap_or(0.0);
        }
        u
    }

    fn call(&mut self, function: &str, allowed: u32, body: impl FnOnce(&mut Self) -> Outcome) -> Status {
        guarded(self, function, allowed, body)
    }

    fn model(&mut self) -> &mut Model {
        self.model.get_or_insert_with(|| Model {
            bearing: Bearing::new(self.params.clone()),
            evaluated: None,
            equilibrium: None,
            angles: None,
        })
    }

    fn bearing(&mut self) -> &Bearing {
        &self.model().bearing
    }

    /// The model and the key of the current (δ, v, θ_s), with the model's evaluation
    /// dropped if it was made at another.
    fn model_at_current_key(&mut self) -> (&mut Model, Key, Vector3<f64>, Vector3<f64>, f64) {
        let (q, v, theta) = (displacement(&self.inputs), velocity(&self.inputs), self.shaft_angle());
        let k = key(&q, &v, theta);
        let model = self.model();
        if model.evaluated.as_ref().is_some_and(|(held, _)| !crate::bits::same(held, &k)) {
            model.evaluated = None;
        }
        (model, k, q, v, theta)
    }

    /// θ_s now: θ0_s until initialization ends.
    fn shaft_angle(&self) -> f64 {
        match self.core.phase {
            Phase::Instantiated | Phase::InitializationMode => self.params.theta0_s,
            _ => self.theta_s,
        }
    }

    fn evaluated(&mut self) -> &mut Evaluated {
        let (model, k, q, v, theta) = self.model_at_current_key();
        if model.evaluated.is_none() {
            let force = model.bearing.element_force(&q, &v, angles_at(&model.bearing, &mut model.angles, theta));
            model.evaluated = Some((k, Evaluated { force, derivatives: None, summary: None }));
        }
        &mut model.evaluated.as_mut().expect("just evaluated").1
    }

    /// The forces with their derivatives. When the forces were not evaluated yet, they are
    /// taken from these: `element_forces` computes them bit for bit as `element_force` does
    /// (a unit test of bearing::element holds it to that), so no output depends on the
    /// order of the calls.
    fn derivatives(&mut self) -> &ElementForces {
        let (model, k, q, v, theta) = self.model_at_current_key();
        if model.evaluated.as_ref().is_some_and(|(_, e)| e.derivatives.is_some()) {
            return model.evaluated.as_ref().and_then(|(_, e)| e.derivatives.as_ref()).expect("just checked");
        }
        let d = model.bearing.element_forces(&q, &v, angles_at(&model.bearing, &mut model.angles, theta));
        let fresh = Evaluated { force: d.force(), derivatives: None, summary: None };
        let (_, e) = model.evaluated.get_or_insert((k, fresh));
        e.derivatives.insert(d)
    }

    /// The journal displacement at which the balls carry F_static at θ0_s
    /// ([`Bearing::equilibrium_under`]), solved once per set of parameters.
    fn static_equilibrium(&mut self) -> Result<Equilibrium, Refusal> {
        let (load, theta0) = (Vector3::from(self.static_load), self.params.theta0_s);
        let model = self.model();
        if let Some(e) = model.equilibrium {
            return Ok(e);
        }
        let e = model.bearing.equilibrium_under(theta0, &load).map_err(|e| no_static_equilibrium(&load, e))?;
        Ok(*model.equilibrium.insert(e))
    }

    fn summary(&mut self) -> ContactSummary {
        if let Some(s) = self.evaluated().summary {
            return s;
        }
        let (q, theta) = (displacement(&self.inputs), self.shaft_angle());
        let model = self.model();
        let s = model.bearing.contact_summary(&q, angles_at(&model.bearing, &mut model.angles, theta));
        self.evaluated().summary = Some(s);
        s
    }

    /// The Real output `r` at inputs `u` and shaft angle θ_s, from scratch: what the
    /// central differences evaluate.
    fn output_at(bearing: &Bearing, u: &[f64; INPUTS], theta: f64, r: u32) -> f64 {
        let (q, v, angles) = (displacement(u), velocity(u), bearing.angles(theta));
        let e = bearing.element_forces(&q, &v, &angles);
        Self::force_output(&e.force(), r)
            .or_else(|| Self::stiffness_output(&e, r))
            .or_else(|| match r {
                vr::THETA_S => Some(theta),
                vr::OMEGA_C => Some(bearing.cage_speed(u[6])),
                vr::Q_MAX => Some(bearing.contact_summary(&q, &angles).max_load),
                _ => None,
            })
            .unwrap_or(f64::NAN)
    }

    /// The outputs that come from the forces alone.
    fn force_output(e: &ElementForce, r: u32) -> Option<f64> {
        let i = |first: u32| (r - first) as usize;
        Some(match r {
            vr::FB_X..=vr::FB_Z => e.restoring_force[i(vr::FB_X)],
            vr::FT_X..=vr::FT_Z => e.transmitted_force[i(vr::FT_X)],
            vr::CT_XX..=vr::CT_ZZ => {
                let (row, column) = (i(vr::CT_XX) / 3, i(vr::CT_XX) % 3);
                if row == column {
                    e.damping[row]
                } else {
                    0.0
                }
            }
            _ => return None,
        })
    }

    /// The stiffness outputs kt_ij = ∂Ft_i/∂δ_j.
    fn stiffness_output(e: &ElementForces, r: u32) -> Option<f64> {
        match r {
            vr::KT_XX..=vr::KT_ZZ => {
                let i = (r - vr::KT_XX) as usize;
                Some(e.stiffness[(i / 3, i % 3)])
            }
            _ => None,
        }
    }

    fn variable(vr: u32, kind: Kind) -> Result<&'static VariableInfo, Refusal> {
        variable(lookup, vr, kind)
    }

    /// dy/dt of output `r` along the inputs' rates and θ_s' = ω_s, exactly where it is
    /// known, else by a central difference along that trajectory.
    fn output_derivative(&mut self, r: u32) -> f64 {
        let omega = self.inputs[vr::OMEGA_S as usize];
        match r {
            vr::THETA_S => return omega,
            vr::OMEGA_C => {
                let rate = self.rates[vr::OMEGA_S as usize];
                return self.bearing().cage_speed(rate);
            }
            _ => {}
        }
        let (u, rates, theta) = (self.inputs, self.rates, self.shaft_angle());
        let at = |bearing: &Bearing, dt: f64| {
            let mut shifted = u;
            for i in 0..INPUTS {
                shifted[i] += rates[i] * dt;
            }
            Self::output_at(bearing, &shifted, theta + omega * dt, r)
        };
        let dt = 1e-7;
        let bearing = self.bearing();
        (at(bearing, dt) - at(bearing, -dt)) / (2.0 * dt)
    }

    /// Σ_k ∂y/∂u_k·s_k for the Real output `r` and the seed `s` over the inputs: exact for
    /// the forces, ω_c and θ_s; a central difference along `s` for the stiffness and
    /// damping outputs and Q_max.
    fn directional_derivative(&mut self, r: u32, seed: &[f64; INPUTS]) -> f64 {
        let dw = seed[vr::OMEGA_S as usize];
        match r {
            vr::FB_X..=vr::FT_Z => self.force_derivatives(seed)[(r - vr::FB_X) as usize],
            vr::THETA_S => 0.0,
            vr::OMEGA_C => self.bearing().cage_speed(dw),
            _ => self.difference_derivative(r, seed),
        }
    }

    /// ∂F_b and ∂F_t along the seed, exact: K_t·dq, and K·dq + C·dv, in the order of their
    /// value references (F_b,x … F_t,z).
    fn force_derivatives(&mut self, seed: &[f64; INPUTS]) -> [f64; 6] {
        let (dq, dv) = (displacement(seed), velocity(seed));
        let e = self.derivatives();
        let (restoring, transmitted) = (e.restoring_stiffness * dq, e.stiffness * dq + e.damping.component_mul(&dv));
        [restoring.x, restoring.y, restoring.z, transmitted.x, transmitted.y, transmitted.z]
    }

    /// A central difference along the seed, for the outputs whose derivative is not
    /// closed-form (the stiffness and damping outputs, Q_max).
    fn difference_derivative(&mut self, r: u32, seed: &[f64; INPUTS]) -> f64 {
        let size = (0..INPUTS).map(|i| seed[i].abs() / INPUT_SCALES[i]).fold(0.0, f64::max);
        if size == 0.0 {
            return 0.0;
        }
        let eps = DIFFERENCE_STEP / size;
        let (u, theta) = (self.inputs, self.shaft_angle());
        let at = |bearing: &Bearing, sign: f64| {
            let mut shifted = u;
            for i in 0..INPUTS {
                shifted[i] += sign * eps * seed[i];
            }
            Self::output_at(bearing, &shifted, theta, r)
        };
        let bearing = self.bearing();
        (at(bearing, 1.0) - at(bearing, -1.0)) / (2.0 * eps)
    }

    fn state(&self) -> ElementState {
        ElementState {
            phase: self.core.phase,
            params: self.params.clone(),
            static_load: self.static_load,
            start_time: self.start_time,
            stop_time: self.stop_time,
            inputs: self.inputs,
            rates: self.rates,
            time: self.time,
            theta_s: self.theta_s,
            last_successful_time: self.core.last_successful_time,
        }
    }

    /// A state that came from bytes must be one this FMU could have produced.
    fn check_restorable(state: &ElementState) -> Result<(), Refusal> {
        let bad = |what: &str| Err(refuse(format!("the FMU state is not valid: {what}")));
        if state.phase == Phase::Fatal {
            return bad("it was captured in the fatal state");
        }
        if let Err(e) = state.params.validate() {
            return Err(refuse(format!("the FMU state is not valid: {e}")));
        }
        for (i, &x) in state.static_load.iter().enumerate() {
            let v = lookup(vr::F_STATIC_X + i as u32).expect("F_static is in the table");
            check_settable(Phase::Instantiated, v, x)
                .map_err(|e| refuse(format!("the FMU state is not valid: {}", e.message)))?;
        }
        let finite = state.inputs.iter().chain(&state.rates).all(|x| x.is_finite())
            && [state.start_time, state.time, state.theta_s, state.last_successful_time].iter().all(|x| x.is_finite());
        if !finite {
            return bad("non-finite inputs, time or angle");
        }
        Ok(())
    }
}

/// The inputs of the element's table, in value-reference order.
fn lookup_inputs() -> impl Iterator<Item = &'static VariableInfo> {
    (0..INPUTS as u32).filter_map(lookup).filter(|v| v.causality == Causality::Input)
}

impl Variables for ElementInstance {
    fn table() -> fn(u32) -> Option<&'static VariableInfo> {
        lookup
    }

    fn real_value(&mut self, v: &VariableInfo) -> Result<f64, Refusal> {
        // Only a parameter is looked up by name: an exchange's outputs go straight on.
        if let Some(value) = (v.causality == Causality::Parameter).then(|| self.params.get(v.name)).flatten() {
            return Ok(value);
        }
        let r = v.vr;
        if (r as usize) < INPUTS {
            return Ok(self.inputs[r as usize]);
        }
        if let Some(value) = Self::force_output(&self.evaluated().force, r) {
            return Ok(value);
        }
        if (vr::KT_XX..=vr::KT_ZZ).contains(&r) {
            let d = self.derivatives();
            return Ok(Self::stiffness_output(d, r).expect("a stiffness output"));
        }
        Ok(match r {
            vr::F_STATIC_X..=vr::F_STATIC_Z => self.static_load[(r - vr::F_STATIC_X) as usize],
            vr::DELTA_STATIC_X..=vr::DELTA_STATIC_Z => {
                self.static_equilibrium()?.displacement[(r - vr::DELTA_STATIC_X) as usize]
            }
            vr::THETA_S => self.shaft_angle(),
            vr::OMEGA_C => {
                let omega = self.inputs[vr::OMEGA_S as usize];
                self.bearing().cage_speed(omega)
            }
            vr::Q_MAX => self.summary().max_load,
            other => return Err(refuse(format!("value reference {other} ({}) has no Real value", v.name))),
        })
    }

    fn integer_value(&mut self, v: &VariableInfo) -> Result<i32, Refusal> {
        if let Some(value) = (v.causality == Causality::Parameter).then(|| self.params.get(v.name)).flatten() {
            return Ok(value as i32);
        }
        Ok(match v.vr {
            vr::N_LOADED_1 => self.summary().loaded_balls[0] as i32,
            vr::N_LOADED_2 => self.summary().loaded_balls[1] as i32,
            other => return Err(refuse(format!("value reference {other} ({}) has no Integer value", v.name))),
        })
    }

    /// Sets inputs and parameters; all or nothing.
    fn set_values(&mut self, pairs: impl Iterator<Item = (u32, f64)> + Clone, kind: Kind) -> Outcome {
        let (mut inputs, mut rates) = (self.inputs, self.rates);
        // Setting an input's value resets its derivative.
        let apply = |r: u32, value| (inputs[r as usize], rates[r as usize]) = (value, 0.0);
        if inputs_only(lookup, self.core.phase, kind, pairs.clone(), apply)? {
            (self.inputs, self.rates) = (inputs, rates);
            Ok(Status::Ok)
        } else {
            self.set_with_parameters(pairs, kind)
        }
    }
}

impl ElementInstance {
    /// [`Variables::set_values`] of a batch that sets parameters.
    #[cold]
    fn set_with_parameters(&mut self, pairs: impl Iterator<Item = (u32, f64)>, kind: Kind) -> Outcome {
        let (mut inputs, mut rates) = (self.inputs, self.rates);
        let (mut params, mut static_load) = (self.params.clone(), self.static_load);
        for (r, value) in pairs {
            let v = Self::variable(r, kind)?;
            check_settable(self.core.phase, v, value)?;
            if v.causality == Causality::Input {
                (inputs[r as usize], rates[r as usize]) = (value, 0.0);
            } else if (vr::F_STATIC_X..=vr::F_STATIC_Z).contains(&r) {
                static_load[(r - vr::F_STATIC_X) as usize] = value;
            } else {
                let known = params.set(v.name, value);
                debug_assert!(known, "every parameter of the element is a bearing parameter");
                physics_refuses(&params, v.name)?;
            }
        }
        self.model = None;
        (self.params, self.static_load) = (params, static_load);
        (self.inputs, self.rates) = (inputs, rates);
        Ok(Status::Ok)
    }
}

/// The refusal when no journal displacement carries the static load.
#[cold]
fn no_static_equilibrium(load: &Vector3<f64>, e: crate::bearing::BearingError) -> Refusal {
    refuse(format!(
        "delta_static: no journal displacement found that carries F_static = ({}, {}, {}) N: {e}",
        load.x, load.y, load.z
    ))
}

/// The refusal of a known of fmi2GetDirectionalDerivative: not an input, or a seed that
/// is not finite.
#[cold]
fn not_a_known(v: &VariableInfo, ds: f64) -> Refusal {
    if v.causality != Causality::Input {
        refuse(format!("vKnown_ref {} ({}) is not an input: the knowns are the inputs delta_x … omega_s", v.vr, v.name))
    } else {
        refuse(format!("dvKnown = {ds} for {} is not allowed: it must be finite", v.name))
    }
}

/// The refusal of an unknown of fmi2GetDirectionalDerivative that is not an output.
#[cold]
fn not_an_unknown(v: &VariableInfo) -> Refusal {
    refuse(format!("vUnknown_ref {} ({}) is not an output: the unknowns are the Real outputs", v.vr, v.name))
}

impl FmuInstance for ElementInstance {
    #[cfg(feature = "panic-injection")]
    fn inject_panic(&mut self) {
        self.panic_in_next_step = true;
    }

    /// The element has no integrator: a tolerance is accepted and has no effect.
    fn setup_experiment(&mut self, tolerance: Option<f64>, start: f64, stop: Option<f64>) -> Status {
        self.call("fmi2SetupExperiment", mask::SETUP_EXPERIMENT, |s| {
            check_experiment(tolerance, start, stop, 1e-7)?;
            (s.start_time, s.stop_time, s.time) = (start, stop, start);
            Ok(Status::Ok)
        })
    }

    fn enter_initialization_mode(&mut self) -> Status {
        self.call("fmi2EnterInitializationMode", mask::ENTER_INITIALIZATION_MODE, |s| {
            s.core.phase = Phase::InitializationMode;
            Ok(Status::Ok)
        })
    }

    fn exit_initialization_mode(&mut self) -> Status {
        self.call("fmi2ExitInitializationMode", mask::EXIT_INITIALIZATION_MODE, |s| {
            s.params.validate().map_err(|e| refuse(format!("cannot initialize: {e}")))?;
            // Built now, so that no exchange allocates.
            s.bearing();
            // A static load asked for is solved now, and refused now if it has no equilibrium
            // (with none, delta_static is solved when read: 0 without clearance or waviness).
            if s.static_load != [0.0; 3] {
                s.static_equilibrium().map_err(|e| refuse(format!("cannot initialize: {}", e.message)))?;
            }
            s.theta_s = s.params.theta0_s;
            s.time = s.start_time;
            s.core.phase = Phase::StepComplete;
            s.core.last_successful_time = s.start_time;
            s.core.last_step_status = Status::Ok;
            Ok(Status::Ok)
        })
    }

    fn reset(&mut self) -> Status {
        self.call("fmi2Reset", mask::RESET, |s| {
            s.core.phase = Phase::Instantiated;
            s.params = BearingParams::default();
            s.static_load = Self::start_static_load();
            s.theta_s = s.params.theta0_s;
            (s.start_time, s.stop_time, s.time) = (0.0, None, 0.0);
            (s.inputs, s.rates) = (Self::start_inputs(), [0.0; INPUTS]);
            s.model = None;
            s.core.last_successful_time = 0.0;
            s.core.last_step_status = Status::Ok;
            s.core.log_event("fmi2Reset: back to the instantiated state with start values");
            Ok(Status::Ok)
        })
    }

    fn set_real_input_derivatives(&mut self, vrs: &[u32], orders: &[i32], values: &[f64]) -> Status {
        self.call("fmi2SetRealInputDerivatives", mask::SET_INPUT_DERIVATIVES, |s| {
            let mut rates = s.rates;
            for i in 0..vrs.len() {
                let v = Self::variable(vrs[i], Kind::Real)?;
                check_input_derivative(v, orders[i], values[i])?;
                rates[v.vr as usize] = values[i];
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
                values[i] = s.output_derivative(v.vr);
            }
            Ok(Status::Ok)
        })
    }

    fn get_directional_derivative(&mut self, unknown: &[u32], known: &[u32], seed: &[f64], out: &mut [f64]) -> Status {
        self.call("fmi2GetDirectionalDerivative", mask::GET_DIRECTIONAL_DERIVATIVE, |s| {
            let mut direction = [0.0; INPUTS];
            for (&r, &ds) in known.iter().zip(seed) {
                let v = Self::variable(r, Kind::Real)?;
                if v.causality != Causality::Input || !ds.is_finite() {
                    return Err(not_a_known(v, ds));
                }
                direction[r as usize] += ds;
            }
            for &r in unknown {
                let v = Self::variable(r, Kind::Real)?;
                if v.causality != Causality::Output {
                    return Err(not_an_unknown(v));
                }
            }
            // The forces' derivatives from one product of the derivatives with the seed,
            // for every force asked for.
            let mut forces = None;
            for (i, &r) in unknown.iter().enumerate() {
                out[i] = match r {
                    vr::FB_X..=vr::FT_Z => {
                        forces.get_or_insert_with(|| s.force_derivatives(&direction))[(r - vr::FB_X) as usize]
                    }
                    _ => s.directional_derivative(r, &direction),
                };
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
            let t_end = check_step(s.time, tc, h, s.stop_time)?;
            // θ_s' = ω_s(t), linear over the step: exact.
            let (omega, rate) = (s.inputs[vr::OMEGA_S as usize], s.rates[vr::OMEGA_S as usize]);
            let theta = s.theta_s + h * (omega + 0.5 * rate * h);
            let mut inputs = s.inputs;
            for i in 0..INPUTS {
                inputs[i] += s.rates[i] * h;
            }
            if !(theta.is_finite() && inputs.iter().all(|x| x.is_finite())) {
                return Err(refuse(format!("the step to t = {t_end} makes theta_s or an input non-finite")));
            }
            (s.theta_s, s.inputs, s.time) = (theta, inputs, t_end);
            s.core.last_successful_time = t_end;
            s.core.last_step_status = Status::Ok;
            Ok(Status::Ok)
        })
    }

    fn get_fmu_state(&mut self) -> Result<SavedState, Status> {
        guarded_with(self, "fmi2GetFMUstate", mask::FMU_STATE, |s| Ok(Box::new(s.state()) as SavedState))
    }

    fn set_fmu_state(&mut self, state: &SavedState) -> Status {
        self.call("fmi2SetFMUstate", mask::FMU_STATE, |s| {
            let Some(state) = state.as_any().downcast_ref::<ElementState>() else {
                return Err(refuse("the FMU state is not one of sabb_element's"));
            };
            Self::check_restorable(state)?;
            if s.params != state.params || s.static_load != state.static_load {
                s.model = None;
            }
            s.core.phase = state.phase;
            (s.params, s.static_load) = (state.params.clone(), state.static_load);
            (s.start_time, s.stop_time) = (state.start_time, state.stop_time);
            (s.inputs, s.rates) = (state.inputs, state.rates);
            (s.time, s.theta_s) = (state.time, state.theta_s);
            s.core.last_successful_time = state.last_successful_time;
            s.core.last_step_status = Status::Ok;
            Ok(Status::Ok)
        })
    }

    fn deserialize(&mut self, bytes: &[u8]) -> Result<SavedState, Status> {
        guarded_with(self, "fmi2DeSerializeFMUstate", mask::FMU_STATE, |_| {
            let state = ElementState::deserialize(bytes).map_err(refuse)?;
            Self::check_restorable(&state)?;
            Ok(Box::new(state) as SavedState)
        })
    }
}

impl Snapshot for ElementState {
    fn serialize(&self) -> Vec<u8> {
        ElementState::serialize(self)
    }

    fn as_any(&self) -> &dyn std::any::Any {
        self
    }
}

impl ElementState {
    /// The serialized form: the payload below inside the common frame (state.rs).
    pub fn serialize(&self) -> Vec<u8> {
        let mut e = Encoder(Vec::with_capacity(512));
        e.u8(self.phase as u8);
        encode_params(&mut e, &self.params, VARIABLES);
        self.static_load.iter().for_each(|x| e.f64(*x));
        e.f64(self.start_time);
        e.optional(self.stop_time);
        self.inputs.iter().chain(&self.rates).for_each(|x| e.f64(*x));
        for x in [self.time, self.theta_s, self.last_successful_time] {
            e.f64(x);
        }
        frame(GUID, &e.0)
    }

    pub fn deserialize(bytes: &[u8]) -> Result<Self, DecodeError> {
        let mut d = Decoder { bytes: unframe(GUID, bytes)? };
        let phase = Phase::from_code(d.u8()?).ok_or("the serialized state has an unknown phase")?;
        let params = decode_params(&mut d, VARIABLES)?;
        let static_load = [d.f64()?, d.f64()?, d.f64()?];
        let (start_time, stop_time) = (d.f64()?, d.optional()?);
        let (mut inputs, mut rates) = ([0.0; INPUTS], [0.0; INPUTS]);
        for x in inputs.iter_mut().chain(rates.iter_mut()) {
            *x = d.f64()?;
        }
        let (time, theta_s, last_successful_time) = (d.f64()?, d.f64()?, d.f64()?);
        if !d.bytes.is_empty() {
            return Err("the serialized state has trailing bytes");
        }
        Ok(Self {
            phase,
            params,
            static_load,
            start_time,
            stop_time,
            inputs,
            rates,
            time,
            theta_s,
            last_successful_time,
        })
    }
}
