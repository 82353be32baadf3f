//! Time integrators behind one trait. A new method is a new file here; nothing
//! else changes. The bearing's equations reach a solver only through
//! [`OdeProblem`], so the solvers know nothing of bearings.

mod bdf;
mod linear;
mod rk4;
mod rosenbrock;

pub use bdf::{Bdf, MAX_ORDER as BDF_MAX_ORDER};
pub use linear::{JacobianShape, ShiftedJacobian};
pub use rk4::Rk4;
pub use rosenbrock::{KeptLinearization, Rosenbrock};

use std::cell::{Cell, RefCell};
use std::fmt;

use crate::bearing::contact::Angles;
use nalgebra::Vector3;

use crate::bearing::dynamics::{displacement, shaft_angle, ContactResponse, Linearization, State};
use crate::bearing::{Bearing, Evaluation, InputRamp, Inputs};

/// y' = f(t, y) with its linearization.
pub trait OdeProblem {
    fn rhs(&self, t: f64, y: &State) -> State;
    /// f, ∂f/∂y and ∂f/∂t at (t, y).
    fn linearize(&self, t: f64, y: &State) -> Linearization;
    /// What ∂f/∂y always looks like, so that linear solves can use it.
    fn jacobian_shape(&self) -> JacobianShape {
        JacobianShape::General
    }
    /// Where on the straight line from y0 (at t0) to y1 (at t1) f first stops being
    /// smooth (a switching function changes sign); `None` if nowhere. Adaptive solvers
    /// end their steps just past such points, so that no step carries a kink inside,
    /// where its error estimate would not hold.
    fn first_switch(&self, _t0: f64, _y0: &State, _t1: f64, _y1: &State) -> Option<Switch> {
        None
    }
    /// Told of every accepted step: the time and state it ended at. For observers (tests
    /// that check where steps end); the default does nothing.
    #[inline]
    fn step_accepted(&self, _t: f64, _y: &State) {}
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
    cache: &'a ProblemCache,
    /// The angles that decide which balls are over a spall (see
    /// [`Angles::with_spall_window`]); `None`: the shaft angle of each evaluation.
    spall_window: Option<Angles>,
    /// Told of every accepted step (see [`OdeProblem::step_accepted`]).
    observer: Option<&'a dyn Fn(f64, &State)>,
}

/// What a [`BearingProblem`] remembers of the states it was asked about. Every entry is
/// keyed by the exact state or shaft angle and depends on the bearing alone, so a cache
/// may serve every problem of one bearing, across steps, inputs and restored states,
/// and the results are always the ones computed afresh.
#[derive(Clone, Debug)]
pub struct ProblemCache {
    /// The contact functions at the two states last asked about: the end of one step
    /// is usually the start of the next, so a step costs one contact sweep, not two.
    switch: RefCell<[(State, [f64; MAX_BALLS]); 2]>,
    /// The angles of the last two shaft angles asked about: the stages at t + h, the
    /// end state's contact test and the next step's linearization share one θ_s.
    angles: Cell<[(f64, Angles); 2]>,
    /// The contact response at the last (δ, θ_s) evaluated: the end of a communication
    /// step, evaluated for its outputs, is the first stage of the next step.
    response: Cell<(Vector3<f64>, f64, ContactResponse)>,
}

/// Two empty contact-function slots: NaN never equals a state.
fn no_contact_functions() -> [(State, [f64; MAX_BALLS]); 2] {
    let empty = (State::repeat(f64::NAN), [0.0; MAX_BALLS]);
    [empty, empty]
}

impl Default for ProblemCache {
    fn default() -> Self {
        // NaN never equals a state or an angle, so the cache starts empty.
        Self {
            switch: RefCell::new(no_contact_functions()),
            angles: Cell::new([(f64::NAN, Angles::default()); 2]),
            response: Cell::new(no_response()),
        }
    }
}

/// An empty contact-response slot: NaN never equals an angle.
fn no_response() -> (Vector3<f64>, f64, ContactResponse) {
    let zero = Vector3::zeros();
    (zero, f64::NAN, ContactResponse { restoring_force: zero, tangent_diagonal: zero, damping: zero })
}

impl ProblemCache {
    /// Forgets what depends on a spall window: the contact functions and the contact
    /// response (the angles stay: they depend on θ_s alone).
    pub(crate) fn forget_spall_window(&self) {
        *self.switch.borrow_mut() = no_contact_functions();
        self.response.set(no_response());
    }
}

impl<'a> BearingProblem<'a> {
    /// `cache` must only ever have served problems of this same `bearing`.
    pub fn new(bearing: &'a Bearing, inputs: InputRamp, cache: &'a ProblemCache) -> Self {
        Self { bearing, inputs, cache, spall_window: None, observer: None }
    }

    /// The same problem, telling `observer` the time and state of every accepted step.
    pub fn observed_by(mut self, observer: Option<&'a dyn Fn(f64, &State)>) -> Self {
        self.observer = observer;
        self
    }

    /// The same problem with the balls over a spall those at `window`, all along: for a
    /// stretch of time between two edges of a spall's window. The contact functions the
    /// cache holds were taken with other balls over the spall, and are forgotten.
    pub fn with_spall_window(mut self, window: Angles) -> Self {
        self.cache.forget_spall_window();
        self.spall_window = Some(window);
        self
    }

    /// `bearing.angles(theta_s)`, from the cache when it holds that very θ_s.
    fn cached_angles(&self, theta_s: f64) -> Angles {
        let cache = self.cache.angles.get();
        for (key, angles) in cache {
            if key == theta_s {
                return angles;
            }
        }
        let angles = self.bearing.angles(theta_s);
        self.cache.angles.set([(theta_s, angles), cache[0]]);
        angles
    }

    /// [`BearingProblem::cached_angles`] with the spall window applied.
    fn angles(&self, theta_s: f64) -> Angles {
        let angles = self.cached_angles(theta_s);
        match &self.spall_window {
            Some(window) => angles.with_spall_window(window),
            None => angles,
        }
    }
}

impl BearingProblem<'_> {
    /// The equations of motion at state y with inputs u, bit for bit [`Bearing::evaluate`]
    /// (with the spall window, if any).
    pub fn evaluation(&self, y: &State, u: &Inputs) -> Evaluation {
        let (q, theta) = (displacement(y), shaft_angle(y));
        let angles = self.angles(theta);
        let (key_q, key_theta, cached) = self.cache.response.get();
        let response = if key_q == q && key_theta == theta {
            cached
        } else {
            let r = self.bearing.contact_response_at(&q, &angles);
            self.cache.response.set((q, theta, r));
            r
        };
        self.bearing.evaluate_from(y, u, &angles, &response)
    }
}

impl OdeProblem for BearingProblem<'_> {
    #[inline]
    fn rhs(&self, t: f64, y: &State) -> State {
        let u = self.inputs.at(t);
        self.evaluation(y, &u).state_derivative(y, &u)
    }

    fn linearize(&self, t: f64, y: &State) -> Linearization {
        self.bearing.linearize_at(t, y, &self.inputs, &self.angles(shaft_angle(y)))
    }

    fn jacobian_shape(&self) -> JacobianShape {
        JacobianShape::SecondOrderWithClock
    }

    #[inline]
    fn step_accepted(&self, t: f64, y: &State) {
        if let Some(observe) = self.observer {
            observe(t, y);
        }
    }

    /// A ball coming into or out of contact (Q ∝ δ^1.5 and the tangent damping ∝ δ^0.5).
    fn first_switch(&self, _t0: f64, y0: &State, _t1: f64, y1: &State) -> Option<Switch> {
        let n = self.bearing.ball_count();
        let mut cache = self.cache.switch.borrow_mut();
        // The slot that holds y0, if one does; the other one takes y1.
        let start = if cache[0].0 == *y0 { 0 } else { 1 };
        if cache[start].0 != *y0 {
            let (key, g) = &mut cache[start];
            self.bearing.contact_functions_at(&displacement(y0), &self.angles(shaft_angle(y0)), &mut g[..n]);
            *key = *y0;
        }
        let [a, b] = &mut *cache;
        let ((_, g0), (key1, g1)) = if start == 0 { (&*a, b) } else { (&*b, a) };
        self.bearing.contact_functions_at(&displacement(y1), &self.angles(shaft_angle(y1)), &mut g1[..n]);
        *key1 = *y1;
        let (mut first, mut starts) = (None::<f64>, false);
        for (&a, &b) in g0[..n].iter().zip(&g1[..n]) {
            if (a > 0.0) != (b > 0.0) {
                // Linear in between: the contact function moves smoothly with the state.
                let at = (a / (a - b)).clamp(0.0, 1.0);
                first = Some(first.map_or(at, |f| f.min(at)));
                starts |= b > 0.0;
            }
        }
        first.map(|at| Switch { at, starts })
    }
}

/// Most balls a bearing may have, both rows.
const MAX_BALLS: usize = 2 * crate::bearing::params::MAX_BALLS_PER_ROW;

/// The integrators the FMU offers, chosen by its `solver` parameter.
#[derive(Clone, Debug, PartialEq)]
pub enum Solver {
    Rosenbrock(Rosenbrock),
    Rk4(Rk4),
    Bdf(Bdf),
}

impl Solver {
    /// The inputs jumped: a multistep method must not extrapolate across that.
    pub fn inputs_jumped(&mut self) {
        if let Solver::Bdf(b) = self {
            b.forget_history();
        }
    }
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
/// to end just past it.
///
/// 2 % was too wide: a ball that comes into contact in the last 2 % of a step ending on a
/// communication point leaves its onset inside the step, unresolved, and the acceleration
/// reported there was off by 7.1e-3 of its standard deviation (B2 of BENCHMARKS.md, a
/// grid point 62 ns after an onset). At 0.5 % B2's worst falls to 1.3e-3 on the 1e-3 s
/// grid (7.7e-3 to 2.8e-3 on the 1e-4 s grid) for the same work.
///
/// 0.5 % was still too wide at a communication step of 3e-5 s: on B1, a_x was off by
/// 2.3e-2 of its spread where one ball came into contact and another left 0.6 µs apart,
/// 2.2 µs before a communication point. At 0.05 % that worst is 5.1e-3, and over B1–B5 at
/// communication steps of 1e-3, 1e-4, 3e-5 and 1e-5 s the worst acceleration error is
/// 5.1e-3 (it was 2.3e-2), for −0.9 % to +1.6 % work (B1 at 1e-3 s: 1.3e-3 → 2.1e-3).
pub(crate) const SWITCH_TAIL: f64 = 0.0005;
/// The start of a step where a switch counts as its starting point: 0.5 %. Narrower, a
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

    /// Integrates `o` from y0 = 1 over 100 communication points of 1 ms, as an FMU
    /// would; returns the position error at 0.1 s and the work.
    pub fn run_oscillator(mut solver: impl Integrator, o: &Oscillator) -> (f64, Stats) {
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
    pub fn check_stiff_integrator<I: Integrator>(with_tolerance: impl Fn(f64) -> I) {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bearing::dynamics::state;
    use crate::bearing::{BearingParams, InputRamp, Inputs};
    use nalgebra::Vector3;

    #[test]
    fn the_bearing_reports_balls_coming_into_contact() {
        // No clearance: at q = 0 every ball just touches; moving down 0.1 µm frees the
        // lower half, moving up 1 µm loads it, a tenth of the way through.
        let bearing = Bearing::new(BearingParams { n_b: 12, ..Default::default() });
        let cache = ProblemCache::default();
        let problem = BearingProblem::new(&bearing, InputRamp::constant(Inputs::default()), &cache);
        let below = state(Vector3::new(0.0, -1e-7, 0.0), Vector3::zeros(), 0.3);
        let above = state(Vector3::new(0.0, 1e-6, 0.0), Vector3::zeros(), 0.3);
        let on = problem.first_switch(0.0, &below, 1e-4, &above).expect("balls come into contact");
        assert!((on.at - 1.0 / 11.0).abs() < 1e-3, "{on:?}");
        assert!(on.starts, "{on:?}");
        // And back, at the mirrored point (where the lower balls come into contact again).
        let back = problem.first_switch(0.0, &above, 1e-4, &below).expect("balls leave contact");
        assert!((back.at - 10.0 / 11.0).abs() < 1e-3, "{back:?}");
        // Moving within the loaded region switches nothing.
        let further = state(Vector3::new(0.0, 2e-6, 0.0), Vector3::zeros(), 0.3);
        assert_eq!(problem.first_switch(0.0, &above, 1e-4, &further), None);
        // Only leaving, with clearance: from 3 µm down to 0.5 µm every loaded ball comes free.
        let clearance = BearingParams { n_b: 12, p_n: 2e-6, ..Default::default() };
        let bearing = Bearing::new(clearance);
        let cache = ProblemCache::default();
        let problem = BearingProblem::new(&bearing, InputRamp::constant(Inputs::default()), &cache);
        let loaded = state(Vector3::new(0.0, 3e-6, 0.0), Vector3::zeros(), 0.3);
        let free = state(Vector3::new(0.0, 0.5e-6, 0.0), Vector3::zeros(), 0.3);
        let off = problem.first_switch(0.0, &loaded, 1e-4, &free).expect("balls leave contact");
        assert!(!off.starts, "{off:?}");
    }

    #[test]
    fn cached_angles_give_the_bearing_own_results() {
        let bearing = Bearing::new(BearingParams { p_irw: 2e-6, n_irw: 7, e: 0.02, ..Default::default() });
        let ramp = InputRamp::constant(Inputs { force: Vector3::new(0.0, 2000.0, 40.0), omega_s: 50.0 });
        let cache = ProblemCache::default();
        let problem = BearingProblem::new(&bearing, ramp, &cache);
        let u = ramp.at(0.0);
        let q = Vector3::new(1e-6, 17e-6, 3e-6);
        // Three shaft angles, asked about in an order that hits and misses the cache.
        let ys = [0.3, 0.31, 0.3, 5.0, 0.31, 0.3].map(|theta| state(q, Vector3::new(1e-3, -2e-3, 3e-4), theta));
        for y in &ys {
            assert_eq!(problem.rhs(0.0, y), bearing.state_derivative(y, &u));
            assert_eq!(problem.linearize(0.0, y), bearing.linearize(0.0, y, &ramp));
        }
    }
}
