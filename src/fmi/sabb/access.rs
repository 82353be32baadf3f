//! sabb.fmu's variables: the values of parameters and outputs, and the outputs'
//! derivatives (the inputs are the driver's).

use crate::bearing::dynamics::shaft_angle;
use crate::bearing::{Evaluation, State};
use crate::simulation::{outputs_at, Outputs, Simulation};

use super::super::core::{refuse, Interface, Refusal};
use super::outputs::{output, Output};
use super::{bearing_inputs, Config, Cx, Sabb, DERIVATIVE_STEP};
use crate::fmi::core::variable as table_variable;
use crate::fmi::core::Phase;
use crate::fmi::variables::{self, lookup, vr, Causality, Kind, Quantity, VariableInfo};

impl Sabb {
    /// The simulation the outputs are read from, or the refusal when there is none.
    #[inline]
    fn output_simulation(&self) -> Result<&Simulation, Refusal> {
        self.sim.as_ref().ok_or_else(not_initialized)
    }

    /// The simulation the outputs are read from, rebuilt first if the configuration
    /// changed after instantiation.
    #[inline]
    fn current_simulation(&mut self, x: &Cx) -> Result<&Simulation, Refusal> {
        if x.phase != Phase::Instantiated {
            self.ensure_simulation(x)?;
        }
        self.output_simulation()
    }

    /// The equations of motion at the current state with the inputs the master set.
    fn current_evaluation(&mut self, x: &Cx) -> Result<Evaluation, Refusal> {
        let inputs = bearing_inputs(&x.io.value);
        Ok(self.current_simulation(x)?.evaluation(&inputs))
    }

    /// Every output at the current state with the inputs the master set.
    fn current_outputs(&mut self, x: &Cx) -> Result<Outputs, Refusal> {
        let inputs = bearing_inputs(&x.io.value);
        Ok(self.current_simulation(x)?.outputs_for(&inputs))
    }

    /// The value of output `out` now: from the state, or the evaluated equations of
    /// motion, or all outputs, whichever is the least that gives it.
    #[inline(always)]
    fn output_value(&mut self, x: &Cx, out: Output) -> Result<f64, Refusal> {
        match out.in_state(self.current_simulation(x)?.state()) {
            Some(value) => Ok(value),
            None => self.computed_output_value(x, out),
        }
    }

    /// [`Sabb::output_value`] of an output the state alone does not give.
    #[inline(never)]
    fn computed_output_value(&mut self, x: &Cx, out: Output) -> Result<f64, Refusal> {
        let e = self.current_evaluation(x)?;
        let sim = self.output_simulation()?;
        if let Some(value) = out.in_evaluation(&e, sim.state()) {
            return Ok(value);
        }
        let stats = sim.stats();
        Ok(out.in_outputs(&self.current_outputs(x)?, stats))
    }

    /// Sets parameter `v`, already checked, to `value`: a bearing parameter (the table's
    /// `field`) or an integrator's setting (its `setting`), by its name.
    pub(super) fn apply_parameter(config: &mut Config, v: &VariableInfo, value: f64) {
        let known = config.set(v.name, value);
        debug_assert!(known, "every parameter of sabb is a bearing parameter or a setting");
    }

    // ------------------------------------------------------ input and output derivatives

    /// dy/dt of output `v`: exactly the variable the table declares its derivative
    /// (`derivative_of`: δ' = v, v' = a, θ_s' = ω_s), or exactly where the physics gives it,
    /// else by a central difference along the trajectory.
    pub(super) fn derivative_of(&mut self, x: &Cx, v: &VariableInfo, out: Output) -> Result<f64, Refusal> {
        if let Some(d) = variables::derivative_of(v.vr).and_then(lookup) {
            return self.real(x, d);
        }
        let sim = self.current_simulation(x)?;
        let (inputs, rates) = (bearing_inputs(&x.io.value), bearing_inputs(&x.io.rate));
        let exact = match out.quantity {
            Quantity::CageSpeed => Some(sim.bearing().cage_speed(rates.omega_s)),
            Quantity::RhsEvaluations | Quantity::Steps => Some(0.0),
            _ => None,
        };
        if let Some(d) = exact {
            return Ok(d);
        }
        // Central difference along the trajectory: y ± ε·f(y), inputs at t ± ε.
        let b = sim.bearing();
        let y = *sim.state();
        let ramp = crate::bearing::InputRamp { t0: 0.0, value: inputs, rate: rates };
        let f = b.state_derivative(&y, &ramp.at(0.0), &b.angles(shaft_angle(&y)));
        let at = |dt: f64| {
            let yy: State = y + f * dt;
            outputs_at(b, &yy, &ramp.at(dt))
        };
        let (plus, minus) = (at(DERIVATIVE_STEP), at(-DERIVATIVE_STEP));
        let stats = sim.stats();
        Ok((out.in_outputs(&plus, stats) - out.in_outputs(&minus, stats)) / (2.0 * DERIVATIVE_STEP))
    }

    /// The value of a Real variable that is not an input. Inlined into the driver's loop
    /// over a GetReal batch: every exchange reads its outputs here.
    #[inline(always)]
    pub(super) fn real(&mut self, x: &Cx, v: &VariableInfo) -> Result<f64, Refusal> {
        // Only a parameter is looked up by name: an exchange's outputs go straight on.
        if v.causality == Causality::Parameter {
            if let Some(value) = self.config.get(v.name) {
                return Ok(value);
            }
        }
        Ok(match v.vr {
            vr::DER_THETA_S => x.io.value[vr::OMEGA_S as usize],
            other => match output(other) {
                Some(out) if v.kind == Kind::Real => self.output_value(x, out)?,
                _ => return Err(no_value_of_type(v, Kind::Real)),
            },
        })
    }

    pub(super) fn integer(&mut self, x: &Cx, v: &VariableInfo) -> Result<i32, Refusal> {
        if let Some(value) = (v.causality == Causality::Parameter).then(|| self.config.get(v.name)).flatten() {
            return Ok(value as i32);
        }
        match output(v.vr) {
            Some(out) if v.kind == Kind::Integer => Ok(self.output_value(x, out)? as i32),
            _ => Err(no_value_of_type(v, Kind::Integer)),
        }
    }
}

/// Relative step of the central differences of directional derivatives, against the
/// scales of the states (the integrator's) and of the inputs (1 N, 1 rad/s).
const DIFFERENCE_STEP: f64 = 1e-4;

impl Sabb {
    /// fmi2GetDirectionalDerivative. The knowns are the inputs, and in model exchange the
    /// continuous states; the unknowns the outputs and the state derivatives. The state
    /// derivatives (v, a, der(theta_s)) come from the integrator's exact Jacobian, the
    /// states themselves are the seed, ω_c is exact; the other outputs are a central
    /// difference along the seed.
    pub(super) fn directional(
        &mut self,
        x: &Cx,
        unknown: &[u32],
        known: &[u32],
        seed: &[f64],
        out: &mut [f64],
    ) -> Result<(), Refusal> {
        let me = x.interface == Interface::ModelExchange;
        let (mut dy, mut du) = (State::zeros(), [0.0; 4]);
        for (&r, &ds) in known.iter().zip(seed) {
            let v = table_variable(lookup, r, Kind::Real)?;
            let state = variables::STATES.iter().position(|&s| s == r).filter(|_| me);
            match (v.causality, state) {
                _ if !ds.is_finite() => {
                    return Err(refuse(format!("dvKnown = {ds} for {} is not allowed: it must be finite", v.name)))
                }
                (Causality::Input, _) => du[r as usize] += ds,
                (_, Some(i)) => dy[i] += ds,
                _ => return Err(not_a_known(v, me)),
            }
        }
        for &r in unknown {
            let v = table_variable(lookup, r, Kind::Real)?;
            if !(v.causality == Causality::Output || variables::DERIVATIVES.contains(&r)) {
                return Err(refuse(format!(
                    "vUnknown_ref {r} ({}) is not an output or a state derivative: it has no directional derivative",
                    v.name
                )));
            }
        }
        let window = self.window;
        let sim = self.model_exchange_simulation(x)?;
        let (u, d_u) = (bearing_inputs(&x.io.value), bearing_inputs(&du));
        let mut along = None;
        for (i, &r) in unknown.iter().enumerate() {
            let derivative = variables::DERIVATIVES.iter().position(|&d| d == r);
            out[i] = match (derivative, output(r)) {
                (Some(k), _) => along.get_or_insert_with(|| sim.state_derivative_along(&u, window, &dy, &d_u))[k],
                (None, Some(o)) => match o.quantity {
                    Quantity::Displacement => dy[o.component],
                    Quantity::ShaftAngle => dy[6],
                    Quantity::CageSpeed => sim.bearing().cage_speed(du[3]),
                    Quantity::RhsEvaluations | Quantity::Steps => 0.0,
                    _ => difference(sim, o, &dy, &du, &u),
                },
                (None, None) => unreachable!("checked above"),
            };
        }
        Ok(())
    }
}

/// The central difference of output `o` along (dy, du), from the state and inputs `u`.
fn difference(sim: &Simulation, o: Output, dy: &State, du: &[f64; 4], u: &crate::bearing::Inputs) -> f64 {
    let nominal = crate::simulation::nominal_state(sim.bearing().params());
    let size =
        dy.iter().zip(nominal.iter()).map(|(d, n)| d.abs() / n).chain(du.iter().map(|d| d.abs())).fold(0.0, f64::max);
    if size == 0.0 {
        return 0.0;
    }
    let eps = DIFFERENCE_STEP / size;
    let du = bearing_inputs(du);
    let at = |sign: f64| {
        let y = sim.state() + dy * (sign * eps);
        let inputs = crate::bearing::Inputs {
            force: u.force + du.force * (sign * eps),
            omega_s: u.omega_s + du.omega_s * (sign * eps),
        };
        o.in_outputs(&outputs_at(sim.bearing(), &y, &inputs), sim.stats())
    };
    (at(1.0) - at(-1.0)) / (2.0 * eps)
}

/// The refusal of a known of fmi2GetDirectionalDerivative that is neither an input nor,
/// in model exchange, a state.
#[cold]
fn not_a_known(v: &VariableInfo, model_exchange: bool) -> Refusal {
    let knowns = if model_exchange { "the inputs and the continuous states" } else { "the inputs F_x … omega_s" };
    refuse(format!("vKnown_ref {} ({}) is not a known: the knowns are {knowns}", v.vr, v.name))
}

/// The refusal of a variable that has no value of type `kind`.
#[cold]
fn no_value_of_type(v: &VariableInfo, kind: Kind) -> Refusal {
    refuse(format!("value reference {} ({}) has no {kind:?} value", v.vr, v.name))
}

/// The refusal of an output asked for before there is a simulation to read it from.
#[cold]
fn not_initialized() -> Refusal {
    refuse("outputs are not available: the FMU was not initialized")
}
