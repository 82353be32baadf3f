//! sabb.fmu's variables: get and set by value reference, and the outputs' derivatives.

use crate::bearing::dynamics::shaft_angle;
use crate::bearing::{Evaluation, Inputs, State};
use crate::simulation::{outputs_at, Outputs, Simulation};

use super::super::core::{
    check_settable, inputs_only, physics_refuses, refuse, variable as table_variable, Outcome, Refusal, Variables,
};
use super::outputs::{output, Output, Quantity};
use super::{Config, Instance, Phase, Status, DERIVATIVE_STEP};
use crate::fmi::variables::{lookup, vr, Causality, Kind, VariableInfo};

impl Instance {
    pub(super) fn variable(vr: u32, kind: Kind) -> Result<&'static VariableInfo, Refusal> {
        table_variable(lookup, vr, kind)
    }

    /// The simulation the outputs are read from, or the refusal when there is none.
    #[inline]
    pub(super) fn output_simulation(&self) -> Result<&Simulation, Refusal> {
        self.sim.as_ref().ok_or_else(not_initialized)
    }

    /// The simulation the outputs are read from, rebuilt first if the configuration
    /// changed after instantiation.
    #[inline]
    pub(super) fn current_simulation(&mut self) -> Result<&Simulation, Refusal> {
        if self.core.phase != Phase::Instantiated {
            self.ensure_simulation()?;
        }
        self.output_simulation()
    }

    /// The equations of motion at the current state with the inputs the master set.
    pub(super) fn current_evaluation(&mut self) -> Result<Evaluation, Refusal> {
        let inputs = self.inputs;
        Ok(self.current_simulation()?.evaluation(&inputs))
    }

    /// Every output at the current state with the inputs the master set.
    pub(super) fn current_outputs(&mut self) -> Result<Outputs, Refusal> {
        let inputs = self.inputs;
        Ok(self.current_simulation()?.outputs_for(&inputs))
    }

    /// The value of output `out` now: from the state, or the evaluated equations of
    /// motion, or all outputs, whichever is the least that gives it.
    #[inline(always)]
    pub(super) fn output_value(&mut self, out: Output) -> Result<f64, Refusal> {
        match out.in_state(self.current_simulation()?.state()) {
            Some(value) => Ok(value),
            None => self.computed_output_value(out),
        }
    }

    /// [`Instance::output_value`] of an output the state alone does not give.
    #[inline(never)]
    fn computed_output_value(&mut self, out: Output) -> Result<f64, Refusal> {
        let e = self.current_evaluation()?;
        let sim = self.output_simulation()?;
        if let Some(value) = out.in_evaluation(&e, sim.state()) {
            return Ok(value);
        }
        let stats = sim.stats();
        Ok(out.in_outputs(&self.current_outputs()?, stats))
    }

    /// Sets input or parameter `v`, already checked, to `value`.
    /// Sets input `r`, already checked, to `value`; setting its value resets its derivative.
    fn apply_input(inputs: &mut Inputs, rates: &mut Inputs, r: u32, value: f64) {
        match r {
            vr::F_X => (inputs.force.x, rates.force.x) = (value, 0.0),
            vr::F_Y => (inputs.force.y, rates.force.y) = (value, 0.0),
            vr::F_Z => (inputs.force.z, rates.force.z) = (value, 0.0),
            _ => (inputs.omega_s, rates.omega_s) = (value, 0.0),
        }
    }

    /// Sets parameter `v`, already checked, to `value`: a bearing parameter by its name
    /// (the table's `field`), an integrator's setting by its value reference.
    fn apply_parameter(config: &mut Config, v: &VariableInfo, value: f64) {
        if config.params.set(v.name, value) {
            return;
        }
        match v.vr {
            vr::RK4_STEP => config.rk4_step = value,
            vr::MAX_STEP => config.max_step = value,
            vr::TOLERANCE => config.default_tolerance = value,
            _ => config.solver_kind = value as i32,
        }
    }

    // ------------------------------------------------------ input and output derivatives

    pub(super) fn output_derivative(&mut self, out: Output) -> Result<f64, Refusal> {
        let o = self.current_outputs()?;
        let sim = self.sim.as_ref().ok_or_else(|| refuse("the FMU was not initialized"))?;
        let c = out.component;
        let exact = match out.quantity {
            Quantity::Displacement => Some(o.velocity[c]),
            Quantity::Velocity => Some(o.acceleration[c]),
            Quantity::ShaftAngle => Some(self.inputs.omega_s),
            Quantity::CageSpeed => Some(sim.bearing().cage_speed(self.rates.omega_s)),
            Quantity::RhsEvaluations | Quantity::Steps => Some(0.0),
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
        Ok((out.in_outputs(&plus, stats) - out.in_outputs(&minus, stats)) / (2.0 * DERIVATIVE_STEP))
    }
}

impl Variables for Instance {
    fn table() -> fn(u32) -> Option<&'static VariableInfo> {
        lookup
    }

    #[inline]
    fn real_value(&mut self, v: &VariableInfo) -> Result<f64, Refusal> {
        let c = &self.config;
        // Only a parameter is looked up by name: an exchange's outputs go straight on.
        if v.causality == Causality::Parameter {
            if let Some(value) = c.params.get(v.name) {
                return Ok(value);
            }
        }
        Ok(match v.vr {
            vr::F_X => self.inputs.force.x,
            vr::F_Y => self.inputs.force.y,
            vr::F_Z => self.inputs.force.z,
            vr::OMEGA_S => self.inputs.omega_s,
            vr::RK4_STEP => c.rk4_step,
            vr::MAX_STEP => c.max_step,
            vr::TOLERANCE => c.default_tolerance,
            other => match output(other) {
                Some(out) if v.kind == Kind::Real => self.output_value(out)?,
                _ => return Err(no_value_of_type(v, Kind::Real)),
            },
        })
    }

    fn integer_value(&mut self, v: &VariableInfo) -> Result<i32, Refusal> {
        if let Some(value) = (v.causality == Causality::Parameter).then(|| self.config.params.get(v.name)).flatten() {
            return Ok(value as i32);
        }
        Ok(match v.vr {
            vr::SOLVER => self.config.solver_kind,
            other => match output(other) {
                Some(out) if v.kind == Kind::Integer => self.output_value(out)? as i32,
                _ => return Err(no_value_of_type(v, Kind::Integer)),
            },
        })
    }

    /// Sets inputs and parameters; all or nothing.
    fn set_values(&mut self, pairs: impl Iterator<Item = (u32, f64)> + Clone, kind: Kind) -> Outcome {
        let (mut inputs, mut rates) = (self.inputs, self.rates);
        let apply = |r, value| Self::apply_input(&mut inputs, &mut rates, r, value);
        if inputs_only(lookup, self.core.phase, kind, pairs.clone(), apply)? {
            self.take(inputs, rates, None);
            Ok(Status::Ok)
        } else {
            self.set_with_parameters(pairs, kind)
        }
    }
}

impl Instance {
    /// [`Variables::set_values`] of a batch that sets parameters.
    #[cold]
    fn set_with_parameters(&mut self, pairs: impl Iterator<Item = (u32, f64)>, kind: Kind) -> Outcome {
        let (mut inputs, mut rates) = (self.inputs, self.rates);
        let mut config = self.config.clone();
        for (r, value) in pairs {
            let v = Self::variable(r, kind)?;
            check_settable(self.core.phase, v, value)?;
            if v.causality == Causality::Input {
                Self::apply_input(&mut inputs, &mut rates, r, value);
            } else {
                Self::apply_parameter(&mut config, v, value);
                physics_refuses(&config.params, v.name)?;
            }
        }
        self.take(inputs, rates, Some(config));
        Ok(Status::Ok)
    }

    /// Takes the inputs and, if any was set, the configuration of a checked batch.
    #[inline]
    fn take(&mut self, inputs: Inputs, rates: Inputs, config: Option<Config>) {
        let parameters_changed = config.is_some();
        let inputs_changed = inputs != self.inputs || rates != self.rates;
        // Until the first step the state is the static equilibrium of the load: a master
        // that breaks an algebraic loop at this FMU delivers the partner's load only
        // after initialization (docs/model.md, "Initialization in a loop").
        let load_changed_before_first_step = inputs.force != self.inputs.force && self.at_initial_equilibrium();
        if let Some(c) = config {
            self.config = c;
        }
        self.inputs = inputs;
        self.rates = rates;
        if parameters_changed
            || (inputs_changed && self.core.phase == Phase::InitializationMode)
            || load_changed_before_first_step
        {
            self.sim = None;
        }
    }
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
