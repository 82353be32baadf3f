//! Time integrators behind one trait. A new method is a new file here; nothing
//! else changes. A problem reaches a solver only through [`OdeProblem`], generic over
//! its dimension N, so the solvers know nothing of bearings. Each solver keeps its own
//! state private and writes and reads it itself ([`Sink`], [`Source`]).

mod bdf;
mod exponential;
mod linear;
mod rk4;
mod rosenbrock;
mod span;
mod stepper;

pub use bdf::{Bdf, MAX_ORDER as BDF_MAX_ORDER};
pub use exponential::{exprb43_step, ExponentialStep};
pub use linear::{JacobianShape, ShiftedJacobian};
pub use rk4::Rk4;
pub use rosenbrock::Rosenbrock;
pub use span::StepSpan;
pub use stepper::{Ahead, Jump, Stepper};

use std::fmt;

use nalgebra::{Const, DimMin, SMatrix, SVector};

/// The dimensions whose matrices nalgebra's LU factorizes: `Const<N>` with min(N, N) = N
/// (every N, spelt out for the type checker).
pub trait Factorizable: DimMin<Self, Output = Self> {}
impl<D: DimMin<D, Output = D>> Factorizable for D {}

/// A state of an N-dimensional problem.
pub type Vector<const N: usize> = SVector<f64, N>;
/// ∂f/∂y of an N-dimensional problem.
pub type Matrix<const N: usize> = SMatrix<f64, N, N>;

/// y' = f(t, y) to first order about one point: what a linearly implicit step needs.
#[derive(Clone, Debug, PartialEq)]
pub struct Linearization<const N: usize> {
    /// f(t, y).
    pub f: Vector<N>,
    /// ∂f/∂y at (t, y).
    pub dfdy: Matrix<N>,
    /// ∂f/∂t at (t, y).
    pub dfdt: Vector<N>,
}

/// y' = f(t, y), y ∈ ℝᴺ, with its linearization.
pub trait OdeProblem<const N: usize> {
    fn rhs(&self, t: f64, y: &Vector<N>) -> Vector<N>;
    /// f, ∂f/∂y and ∂f/∂t at (t, y).
    fn linearize(&self, t: f64, y: &Vector<N>) -> Linearization<N>;
    /// f(t, y) where the next step is to start: a problem may prepare that step's
    /// linearization as it evaluates, and report f as not finite where what the step
    /// needs is not. The default is [`OdeProblem::rhs`].
    fn rhs_at_step_start(&self, t: f64, y: &Vector<N>) -> Vector<N> {
        self.rhs(t, y)
    }
    /// What ∂f/∂y always looks like, so that linear solves can use it.
    fn jacobian_shape(&self) -> JacobianShape {
        JacobianShape::General
    }
    /// Where on the straight line from y0 (at t0) to y1 (at t1) f first stops being
    /// smooth (a switching function changes sign); `None` if nowhere. Adaptive solvers
    /// end their steps just past such points, so that no step carries a kink inside,
    /// where its error estimate would not hold.
    fn first_switch(&self, _t0: f64, _y0: &Vector<N>, _t1: f64, _y1: &Vector<N>) -> Option<Switch> {
        None
    }
    /// Told of every accepted step: the time and state it ended at. For observers (tests
    /// that check where steps end); the default does nothing.
    #[inline]
    fn step_accepted(&self, _t: f64, _y: &Vector<N>) {}
}

/// A point where f stops being smooth, as [`OdeProblem::first_switch`] reports it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Switch {
    /// Where the first one is, as a fraction of the way from y0 to y1, in [0, 1].
    pub at: f64,
    /// Somewhere on the way a term of f that was identically zero starts (a ball comes
    /// into contact), rather than only terms ending (balls leaving it). A term starts
    /// like (t − t_s)^k with k < 1, so f just past it is rougher than anything before.
    pub starts: bool,
}

/// Work counters, accumulated over calls.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Stats {
    pub accepted_steps: u64,
    /// Steps tried again: too large an error, or a switch inside (see
    /// [`OdeProblem::first_switch`]).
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
pub trait Integrator<const N: usize> {
    fn integrate<P: OdeProblem<N>>(
        &mut self,
        problem: &P,
        t: &mut f64,
        y: &mut Vector<N>,
        t_end: f64,
        stats: &mut Stats,
    ) -> Result<(), SolverError>;
}

/// Where an integrator writes what it carries from one call to the next, in order: its
/// numbers and its counts (the FMU's state codec is one).
pub trait Sink {
    fn number(&mut self, x: f64);
    fn count(&mut self, n: u64);
    fn numbers(&mut self, xs: &[f64]) {
        for &x in xs {
            self.number(x);
        }
    }
}

/// Where an integrator reads back what it wrote to a [`Sink`].
pub trait Source {
    fn number(&mut self) -> Result<f64, RestoreError>;
    fn count(&mut self) -> Result<u64, RestoreError>;
}

/// Why a saved integrator could not be read back.
pub type RestoreError = &'static str;

fn read_vector<const N: usize>(from: &mut dyn Source) -> Result<Vector<N>, RestoreError> {
    let mut v = Vector::<N>::zeros();
    for x in v.iter_mut() {
        *x = from.number()?;
    }
    Ok(v)
}

fn read_matrix<const N: usize>(from: &mut dyn Source) -> Result<Matrix<N>, RestoreError> {
    let mut m = Matrix::<N>::zeros();
    for x in m.iter_mut() {
        *x = from.number()?;
    }
    Ok(m)
}

fn read_flag(from: &mut dyn Source) -> Result<bool, RestoreError> {
    match from.count()? {
        0 => Ok(false),
        1 => Ok(true),
        _ => Err("a flag of the saved integrator is neither 0 nor 1"),
    }
}

/// Which integrator, with its settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SolverSettings {
    /// RODAS4P, adaptive, relative tolerance and largest step (s).
    Adaptive { tolerance: f64, max_step: f64 },
    /// Classical RK4 at a fixed largest step (s).
    FixedRk4 { step: f64 },
    /// Variable-order BDF (NDF), adaptive, relative tolerance and largest step (s).
    Bdf { tolerance: f64, max_step: f64 },
}

/// Default relative tolerance of the adaptive integrators.
pub const DEFAULT_TOLERANCE: f64 = 1e-7;

impl Default for SolverSettings {
    fn default() -> Self {
        SolverSettings::Adaptive { tolerance: DEFAULT_TOLERANCE, max_step: f64::INFINITY }
    }
}

impl SolverSettings {
    /// The integrator, with absolute tolerances `nominal` × the relative tolerance.
    pub fn build<const N: usize>(self, nominal: Vector<N>) -> Solver<N> {
        match self {
            SolverSettings::Adaptive { tolerance, max_step } => {
                Solver::Rosenbrock(Rosenbrock::new(tolerance, nominal).with_max_step(max_step))
            }
            SolverSettings::FixedRk4 { step } => Solver::Rk4(Rk4 { step }),
            SolverSettings::Bdf { tolerance, max_step } => {
                Solver::Bdf(Bdf::new(tolerance, nominal).with_max_step(max_step))
            }
        }
    }
}

/// The integrators the FMU offers, chosen by its `solver` parameter.
#[derive(Clone, Debug, PartialEq)]
pub enum Solver<const N: usize> {
    Rosenbrock(Rosenbrock<N>),
    Rk4(Rk4),
    Bdf(Bdf<N>),
}

impl<const N: usize> Solver<N> {
    /// Writes which integrator this is, then its own state (see [`Solver::restore`]).
    pub fn save(&self, out: &mut dyn Sink) {
        match self {
            Solver::Rosenbrock(s) => {
                out.count(0);
                s.save(out);
            }
            Solver::Rk4(s) => {
                out.count(1);
                s.save(out);
            }
            Solver::Bdf(s) => {
                out.count(2);
                s.save(out);
            }
        }
    }

    /// Reads what [`Solver::save`] wrote, refusing what no integrator could have written.
    pub fn restore(from: &mut dyn Source) -> Result<Self, RestoreError> {
        Ok(match from.count()? {
            0 => Solver::Rosenbrock(Rosenbrock::restore(from)?),
            1 => Solver::Rk4(Rk4::restore(from)?),
            2 => Solver::Bdf(Bdf::restore(from)?),
            _ => return Err("the saved state names no integrator"),
        })
    }

    /// The inputs jumped: a multistep method must not extrapolate across that.
    pub fn inputs_jumped(&mut self) {
        if let Solver::Bdf(b) = self {
            b.forget_history();
        }
    }
}

impl<const N: usize> Integrator<N> for Solver<N>
where
    Const<N>: Factorizable,
{
    fn integrate<P: OdeProblem<N>>(
        &mut self,
        problem: &P,
        t: &mut f64,
        y: &mut Vector<N>,
        t_end: f64,
        stats: &mut Stats,
    ) -> Result<(), SolverError> {
        match self {
            Solver::Rosenbrock(s) => s.integrate(problem, t, y, t_end, stats),
            Solver::Rk4(s) => s.integrate(problem, t, y, t_end, stats),
            Solver::Bdf(s) => s.integrate(problem, t, y, t_end, stats),
        }
    }
}

/// Largest number of steps one `integrate` call may take.
pub const MAX_STEPS_PER_CALL: u64 = 20_000_000;

/// Smallest step (s) before an adaptive integration is declared a failure.
pub const MIN_STEP: f64 = 1e-13;

/// A step that crosses a switch (see [`OdeProblem::first_switch`]) is accepted when the
/// switch lies in its first [`SWITCH_HEAD`] or its last `SWITCH_TAIL` fraction (at the
/// very start it is the step's starting point in all but name); otherwise it is retried
/// to end just past it. Wider, a ball's onset just before a communication point is left
/// unresolved inside the step, and the acceleration reported there errs (the
/// measurements: docs/tuning.md).
pub(crate) const SWITCH_TAIL: f64 = 0.0005;
/// The start of a step where a switch counts as its starting point. Narrower, a
/// rectangular spall's edge, where a stretch of integration starts with a ball coming
/// into contact, is retried to ever shorter steps until the step size underflows.
pub(crate) const SWITCH_HEAD: f64 = 0.005;
/// Retries in a row before a switch that keeps moving (a grazing ball) is given up.
pub(crate) const MAX_SWITCH_RETRIES: u32 = 3;

/// The adaptive integrators' rule for a switch inside a step, with its retry count.
#[derive(Default)]
pub(crate) struct SwitchLanding {
    retries: u32,
}

impl SwitchLanding {
    /// The factor by which to shorten the step so that it ends just past `switch` (as
    /// [`OdeProblem::first_switch`] found it), or `None` to accept the step as it is.
    pub(crate) fn shorten(&mut self, switch: Option<Switch>) -> Option<f64> {
        match switch.map(|s| s.at) {
            Some(at) if self.retries < MAX_SWITCH_RETRIES && at > SWITCH_HEAD && at < 1.0 - SWITCH_TAIL => {
                self.retries += 1;
                Some(at * (1.0 + 0.5 * SWITCH_TAIL))
            }
            _ => {
                self.retries = 0;
                None
            }
        }
    }
}

#[cfg(test)]
pub(crate) mod test_problems {
    //! Small problems with known solutions, for the solvers' own tests.
    use super::*;

    /// The test problems' state: seven components, the bearing's number, so that the
    /// structured stage solve of [`JacobianShape::SecondOrderWithClock`] is exercised.
    pub type State = Vector<7>;
    pub type Jacobian = Matrix<7>;

    /// y'' = −ω² y − 2ζω y', in components 0 (position) and 3 (velocity); others decay.
    pub struct Oscillator {
        pub omega: f64,
        pub zeta: f64,
        pub stiff_rate: f64,
    }

    impl OdeProblem<7> for Oscillator {
        fn rhs(&self, _t: f64, y: &State) -> State {
            let mut d = State::zeros();
            d[0] = y[3];
            d[3] = -self.omega * self.omega * y[0] - 2.0 * self.zeta * self.omega * y[3];
            d[1] = -self.stiff_rate * (y[1] - y[6].cos());
            d[6] = 1.0;
            d
        }
        fn linearize(&self, t: f64, y: &State) -> Linearization<7> {
            let mut j = Jacobian::zeros();
            j[(0, 3)] = 1.0;
            j[(3, 0)] = -self.omega * self.omega;
            j[(3, 3)] = -2.0 * self.zeta * self.omega;
            j[(1, 1)] = -self.stiff_rate;
            j[(1, 6)] = -self.stiff_rate * y[6].sin();
            Linearization { f: self.rhs(t, y), dfdy: j, dfdt: State::zeros() }
        }
    }

    /// Integrates `o` from y0 = 1 over 100 communication points of 1 ms, as an FMU
    /// would; returns the position error at 0.1 s and the work.
    pub fn run_oscillator(mut solver: impl Integrator<7>, o: &Oscillator) -> (f64, Stats) {
        let mut y = State::zeros();
        y[0] = 1.0;
        let mut t = 0.0;
        let mut stats = Stats::default();
        for n in 1..=100 {
            solver.integrate(o, &mut t, &mut y, n as f64 * 1e-3, &mut stats).unwrap();
            assert_eq!(t, n as f64 * 1e-3, "the step must end on the communication point");
        }
        ((y[0] - exact_position(o, 0.1)).abs(), stats)
    }

    /// What every adaptive stiff integrator must show on a stiff oscillator: the error
    /// falls with the tolerance, the work rises, and the 2e5 1/s root does not hold
    /// the step.
    pub fn check_stiff_integrator<I: Integrator<7>>(with_tolerance: impl Fn(f64) -> I) {
        let o = Oscillator { omega: 2.0 * std::f64::consts::PI * 50.0, zeta: 0.1, stiff_rate: 2e5 };
        let (e1, s1) = run_oscillator(with_tolerance(1e-4), &o);
        let (e2, s2) = run_oscillator(with_tolerance(1e-6), &o);
        let (e3, s3) = run_oscillator(with_tolerance(1e-8), &o);
        assert!(e2 < e1 && e3 < e2, "{e1} {e2} {e3}");
        assert!(e3 < 1e-6, "{e3}");
        assert!(s1.accepted_steps < 2000, "{s1:?}");
        assert!(s2.rhs_evaluations < s3.rhs_evaluations, "{s2:?} {s3:?}");
    }

    pub fn exact_position(o: &Oscillator, t: f64) -> f64 {
        // y(0) = 1, y'(0) = 0.
        let wd = o.omega * (1.0 - o.zeta * o.zeta).sqrt();
        (-o.zeta * o.omega * t).exp() * ((wd * t).cos() + o.zeta * o.omega / wd * (wd * t).sin())
    }
}
