//! Time integrators behind one trait. A new method is a new file here; nothing
//! else changes. The bearing's equations reach a solver only through
//! [`OdeProblem`], so the solvers know nothing of bearings.

mod linear;
mod rk4;
mod rosenbrock;

pub use linear::{JacobianShape, ShiftedJacobian};
pub use rk4::Rk4;
pub use rosenbrock::Rodas4;

use std::fmt;

use crate::bearing::dynamics::{Linearization, State};
use crate::bearing::{Bearing, InputRamp};

/// y' = f(t, y) with its linearization.
pub trait OdeProblem {
    fn rhs(&self, t: f64, y: &State) -> State;
    /// f, ∂f/∂y and ∂f/∂t at (t, y).
    fn linearize(&self, t: f64, y: &State) -> Linearization;
    /// What ∂f/∂y always looks like, so that linear solves can use it.
    fn jacobian_shape(&self) -> JacobianShape {
        JacobianShape::General
    }
}

/// Work counters, accumulated over calls.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Stats {
    pub accepted_steps: u64,
    pub rejected_steps: u64,
    pub rhs_evaluations: u64,
    pub jacobian_evaluations: u64,
}

/// Why an integration stopped early.
#[derive(Clone, Debug, PartialEq)]
pub enum SolverError {
    /// The error control asked for a step below the smallest allowed.
    StepSizeUnderflow { t: f64, h: f64 },
    /// The state or its derivative stopped being finite.
    NonFinite { t: f64 },
    /// More steps than one call may take.
    TooManySteps { t: f64, steps: u64 },
}

impl fmt::Display for SolverError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SolverError::StepSizeUnderflow { t, h } => {
                write!(f, "step size underflow at t = {t} s (h = {h:e} s): the solution is not smooth enough to follow")
            }
            SolverError::NonFinite { t } => write!(f, "the state became non-finite at t = {t} s"),
            SolverError::TooManySteps { t, steps } => {
                write!(f, "gave up at t = {t} s after {steps} steps in one call; use a shorter communication step")
            }
        }
    }
}

impl std::error::Error for SolverError {}

/// A time integrator: advances y from t to t_end.
///
/// On error, `y` and `t` are left at the last accepted step, which callers may
/// discard (the FMU restores its state).
pub trait Integrator {
    fn integrate<P: OdeProblem>(
        &mut self,
        problem: &P,
        t: &mut f64,
        y: &mut State,
        t_end: f64,
        stats: &mut Stats,
    ) -> Result<(), SolverError>;
}

/// The bearing's equations of motion with inputs ramping over the step.
pub struct BearingProblem<'a> {
    pub bearing: &'a Bearing,
    pub inputs: InputRamp,
}

impl OdeProblem for BearingProblem<'_> {
    #[inline]
    fn rhs(&self, t: f64, y: &State) -> State {
        self.bearing.state_derivative(y, &self.inputs.at(t))
    }

    fn linearize(&self, t: f64, y: &State) -> Linearization {
        self.bearing.linearize(t, y, &self.inputs)
    }

    fn jacobian_shape(&self) -> JacobianShape {
        JacobianShape::SecondOrderWithClock
    }
}

/// The integrators the FMU offers, chosen by its `solver` parameter.
#[derive(Clone, Debug, PartialEq)]
pub enum Solver {
    Rodas4(Rodas4),
    Rk4(Rk4),
}

impl Integrator for Solver {
    fn integrate<P: OdeProblem>(
        &mut self,
        problem: &P,
        t: &mut f64,
        y: &mut State,
        t_end: f64,
        stats: &mut Stats,
    ) -> Result<(), SolverError> {
        match self {
            Solver::Rodas4(s) => s.integrate(problem, t, y, t_end, stats),
            Solver::Rk4(s) => s.integrate(problem, t, y, t_end, stats),
        }
    }
}

/// Largest number of steps one `integrate` call may take.
pub const MAX_STEPS_PER_CALL: u64 = 20_000_000;

#[cfg(test)]
pub(crate) mod test_problems {
    //! Small problems with known solutions, for the solvers' own tests.
    use super::*;
    use crate::bearing::dynamics::Jacobian;

    /// y'' = −ω² y − 2ζω y', in components 0 (position) and 3 (velocity); others decay.
    pub struct Oscillator {
        pub omega: f64,
        pub zeta: f64,
        pub stiff_rate: f64,
    }

    impl OdeProblem for Oscillator {
        fn rhs(&self, _t: f64, y: &State) -> State {
            let mut d = State::zeros();
            d[0] = y[3];
            d[3] = -self.omega * self.omega * y[0] - 2.0 * self.zeta * self.omega * y[3];
            d[1] = -self.stiff_rate * (y[1] - y[6].cos());
            d[6] = 1.0;
            d
        }
        fn linearize(&self, t: f64, y: &State) -> Linearization {
            let mut j = Jacobian::zeros();
            j[(0, 3)] = 1.0;
            j[(3, 0)] = -self.omega * self.omega;
            j[(3, 3)] = -2.0 * self.zeta * self.omega;
            j[(1, 1)] = -self.stiff_rate;
            j[(1, 6)] = -self.stiff_rate * y[6].sin();
            Linearization { f: self.rhs(t, y), dfdy: j, dfdt: State::zeros() }
        }
    }

    pub fn exact_position(o: &Oscillator, t: f64) -> f64 {
        // y(0) = 1, y'(0) = 0.
        let wd = o.omega * (1.0 - o.zeta * o.zeta).sqrt();
        (-o.zeta * o.omega * t).exp() * ((wd * t).cos() + o.zeta * o.omega / wd * (wd * t).sin())
    }
}
