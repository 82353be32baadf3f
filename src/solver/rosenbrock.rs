//! RODAS4: Hairer & Wanner's stiffly accurate, L-stable Rosenbrock method of
//! order 4 with an embedded order-3 estimate (Solving ODEs II, §IV.7), with
//! step-size control.
//!
//! Why this method: the default bearing (σ = 0.0025 s) has a fast root near
//! −2·10^5 1/s, so any explicit method is held to h ≈ 1e-5 s by stability,
//! while the response it must follow (ball passage, waviness lines) is slow.
//! An L-stable linearly implicit method steps over the fast root at the cost of
//! one 7×7 LU per step and no Newton iteration; stiff accuracy keeps the error
//! estimate honest when the fast modes are excited (contact onset). In the
//! lightly damped regime the same method runs accuracy-limited at order 4.
//! Each step is formed as (J, ∂f/∂t and f(t, y) from one linearization)
//!   (I/(hγ) − J)·k_i = f(t + α_i h, y + Σ a_ij k_j) + Σ (c_ij/h)·k_j + h·γ_i·∂f/∂t,
//!   y_new = y + Σ m_i k_i, error = k_6.
//! A step the problem reports a switch inside (a ball coming into or out of
//! contact) is retried to end just past it: an embedded error estimate assumes a
//! smooth solution over the step, and across a contact it can miss the error by
//! orders of magnitude (measured over seven cage phases of the stiff benchmark
//! cases: the worst acceleration error fell from 1.0e-2 to 2.6e-3 of its
//! standard deviation).

use super::{Integrator, OdeProblem, ShiftedJacobian, SolverError, Stats, SwitchLanding, MAX_STEPS_PER_CALL, MIN_STEP};
use crate::bearing::dynamics::{Linearization, State, N_STATES};

const STAGES: usize = 6;
const GAMMA: f64 = 0.25;
const ALPHA: [f64; STAGES] = [0.0, 0.386, 0.21, 0.63, 1.0, 1.0];
const GAMMA_I: [f64; STAGES] = [0.25, -0.1043, 0.1035, -0.3620000000000023e-01, 0.0, 0.0];
/// Strictly lower triangular a_ij, row-wise.
const A: [[f64; 5]; STAGES] = [
    [0.0; 5],
    [1.544, 0.0, 0.0, 0.0, 0.0],
    [0.9466785280815826, 0.2557011698983284, 0.0, 0.0, 0.0],
    [3.314825187068521, 2.896124015972201, 0.9986419139977817, 0.0, 0.0],
    [1.221224509226641, 6.019134481288629, 12.53708332932087, -0.6878860361058950, 0.0],
    [1.221224509226641, 6.019134481288629, 12.53708332932087, -0.6878860361058950, 1.0],
];
/// Strictly lower triangular c_ij, row-wise.
const C: [[f64; 5]; STAGES] = [
    [0.0; 5],
    [-5.6688, 0.0, 0.0, 0.0, 0.0],
    [-2.430093356833875, -0.2063599157091915, 0.0, 0.0, 0.0],
    [-0.1073529058151375, -9.594562251023355, -20.47028614809616, 0.0, 0.0],
    [7.496443313967647, -10.24680431464352, -33.99990352819905, 11.70890893206160, 0.0],
    [8.083246795921522, -7.981132988064893, -31.52159432874371, 16.31930543123136, -6.058818238834054],
];
const M: [f64; STAGES] = [1.221224509226641, 6.019134481288629, 12.53708332932087, -0.6878860361058950, 1.0, 1.0];

const SAFETY: f64 = 0.9;
const MIN_FACTOR: f64 = 0.2;
const MAX_FACTOR: f64 = 6.0;

/// RODAS4 with error-per-step control in a weighted RMS norm.
#[derive(Clone, Debug, PartialEq)]
pub struct Rodas4 {
    /// Relative tolerance.
    pub rtol: f64,
    /// Absolute tolerance per state component.
    pub atol: State,
    /// Largest step (s).
    pub max_step: f64,
    /// The step the controller proposes next; 0 before the first step.
    pub next_step: f64,
    /// Size and error norm of the last accepted step (Gustafsson's predictive controller);
    /// 0 before the first one.
    pub accepted_step: f64,
    pub accepted_error: f64,
}

impl Rodas4 {
    /// Tolerance `rtol`, and absolute tolerance `rtol·nominal` per component.
    pub fn new(rtol: f64, nominal: State) -> Self {
        Self { rtol, atol: nominal * rtol, max_step: f64::INFINITY, next_step: 0.0, accepted_step: 0.0, accepted_error: 0.0 }
    }

    fn error_norm(&self, y: &State, y_new: &State, err: &State) -> f64 {
        let mut sum = 0.0;
        for i in 0..N_STATES {
            let w = self.atol[i] + self.rtol * y[i].abs().max(y_new[i].abs());
            let e = err[i] / w;
            sum += e * e;
        }
        (sum / N_STATES as f64).sqrt()
    }

    /// One attempted step of size h from (t, y), linearized at (t, y).
    fn attempt<P: OdeProblem>(
        problem: &P,
        t: f64,
        y: &State,
        h: f64,
        lin: &Linearization,
        stats: &mut Stats,
    ) -> Option<(State, State)> {
        let w = ShiftedJacobian::new(1.0 / (h * GAMMA), &lin.dfdy, problem.jacobian_shape());
        let mut k = [State::zeros(); STAGES];
        for i in 0..STAGES {
            let mut yi = *y;
            let mut rhs_extra = State::zeros();
            for jdx in 0..i {
                yi += A[i][jdx] * k[jdx];
                rhs_extra += (C[i][jdx] / h) * k[jdx];
            }
            // The first stage is at (t, y) itself, which the linearization has evaluated.
            let fi = if i == 0 {
                lin.f
            } else {
                stats.rhs_evaluations += 1;
                problem.rhs(t + ALPHA[i] * h, &yi)
            };
            let rhs = fi + rhs_extra + (h * GAMMA_I[i]) * lin.dfdt;
            k[i] = w.solve(&rhs)?;
        }
        let mut y_new = *y;
        for i in 0..STAGES {
            y_new += M[i] * k[i];
        }
        Some((y_new, k[STAGES - 1]))
    }
}

impl Integrator for Rodas4 {
    fn integrate<P: OdeProblem>(
        &mut self,
        problem: &P,
        t: &mut f64,
        y: &mut State,
        t_end: f64,
        stats: &mut Stats,
    ) -> Result<(), SolverError> {
        if self.next_step <= 0.0 || !self.next_step.is_finite() {
            self.next_step = 1e-6;
        }
        let mut steps = 0u64;
        let mut rejected_before = false;
        let mut landing = SwitchLanding::default();
        let mut linearization: Option<Linearization> = None;
        while *t < t_end {
            let remaining = t_end - *t;
            let planned = self.next_step.min(self.max_step);
            // Stretch by up to 10 % to land on t_end instead of leaving a sliver.
            let h = if planned * 1.1 >= remaining { remaining } else { planned };
            if h < MIN_STEP {
                return Err(SolverError::StepSizeUnderflow { t: *t, h });
            }
            if steps >= MAX_STEPS_PER_CALL {
                return Err(SolverError::TooManySteps { t: *t, steps });
            }
            steps += 1;
            // One linearization per step, kept for the retries of a rejected one; it
            // includes f(t, y), counted as a right-hand-side evaluation.
            let lin = linearization.get_or_insert_with(|| {
                stats.jacobian_evaluations += 1;
                stats.rhs_evaluations += 1;
                problem.linearize(*t, y)
            });
            let outcome = Self::attempt(problem, *t, y, h, lin, stats);
            let (y_new, err) = match outcome {
                Some((y_new, err)) if y_new.iter().all(|v| v.is_finite()) => (y_new, err),
                _ => {
                    stats.rejected_steps += 1;
                    self.next_step = 0.1 * h;
                    continue;
                }
            };
            let norm = self.error_norm(y, &y_new, &err);
            if !norm.is_finite() {
                stats.rejected_steps += 1;
                self.next_step = 0.1 * h;
                continue;
            }
            // Step-size control of Hairer & Wanner's RODAS: the classical factor, and after
            // an accepted step Gustafsson's predictive factor when that is smaller; no
            // growth right after a rejection.
            let classical = SAFETY * norm.max(1e-10).powf(-0.25);
            if norm <= 1.0 {
                // A kink inside the step: end the step just past it instead.
                if let Some(factor) = landing.shorten(problem.first_switch(*t, y, *t + h, &y_new)) {
                    stats.rejected_steps += 1;
                    self.next_step = factor * h;
                    continue;
                }
                let mut factor = classical;
                if self.accepted_step > 0.0 {
                    let predictive = SAFETY * (h / self.accepted_step)
                        * (self.accepted_error / norm.max(1e-10) / norm.max(1e-10)).powf(0.25);
                    factor = factor.min(predictive);
                }
                factor = factor.clamp(MIN_FACTOR, MAX_FACTOR);
                if rejected_before {
                    factor = factor.min(1.0);
                }
                self.accepted_step = h;
                self.accepted_error = norm.max(1e-2);
                rejected_before = false;
                *y = y_new;
                *t = if h == remaining { t_end } else { *t + h };
                stats.accepted_steps += 1;
                linearization = None;
                // A step cut short to land on t_end says nothing against the planned size.
                self.next_step = if h < planned { planned.max(h * factor) } else { h * factor };
            } else {
                stats.rejected_steps += 1;
                rejected_before = true;
                self.next_step = h * classical.clamp(MIN_FACTOR, 1.0);
            }
        }
        if y.iter().all(|v| v.is_finite()) {
            Ok(())
        } else {
            Err(SolverError::NonFinite { t: *t })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_problems::*;
    use super::super::SWITCH_TAIL;
    use super::*;

    #[test]
    fn error_falls_with_tolerance_on_a_stiff_problem() {
        check_stiff_integrator(|tol| Rodas4::new(tol, State::repeat(1.0)));
    }

    /// y0' = √(max(t − t_k, 0)): a kink at t_k like a ball coming into contact. Records
    /// where each step starts.
    struct Kink {
        t_k: f64,
        report: bool,
        starts: std::cell::RefCell<Vec<f64>>,
    }

    impl OdeProblem for Kink {
        fn rhs(&self, _t: f64, y: &State) -> State {
            let mut d = State::zeros();
            d[0] = (y[6] - self.t_k).max(0.0).sqrt();
            d[6] = 1.0;
            d
        }
        fn linearize(&self, t: f64, y: &State) -> Linearization {
            self.starts.borrow_mut().push(t);
            let mut j = crate::bearing::dynamics::Jacobian::zeros();
            if y[6] > self.t_k {
                j[(0, 6)] = 0.5 / (y[6] - self.t_k).sqrt();
            }
            Linearization { f: self.rhs(t, y), dfdy: j, dfdt: State::zeros() }
        }
        fn first_switch(&self, _t0: f64, y0: &State, _t1: f64, y1: &State) -> Option<f64> {
            let (g0, g1) = (y0[6] - self.t_k, y1[6] - self.t_k);
            (self.report && (g0 > 0.0) != (g1 > 0.0)).then(|| g0 / (g0 - g1))
        }
    }

    #[test]
    fn steps_end_just_past_a_reported_kink() {
        for report in [true, false] {
            let p = Kink { t_k: 0.3718, report, starts: Default::default() };
            let mut y = State::zeros();
            let mut t = 0.0;
            let mut stats = Stats::default();
            let mut s = Rodas4::new(1e-6, State::repeat(1.0));
            s.integrate(&p, &mut t, &mut y, 1.0, &mut stats).unwrap();
            let exact = 2.0 / 3.0 * (1.0 - p.t_k).powf(1.5);
            assert!((y[0] - exact).abs() <= 1e-5 * exact, "{} vs {exact}", y[0]);
            // The step over the kink holds it only in its last SWITCH_TAIL.
            let starts = p.starts.borrow();
            let over = starts.windows(2).find(|w| w[0] <= p.t_k && w[1] > p.t_k).expect("a step over the kink");
            let at = (p.t_k - over[0]) / (over[1] - over[0]);
            assert_eq!(report, at >= 1.0 - SWITCH_TAIL, "kink at {at} of the step {over:?}");
        }
    }
}
