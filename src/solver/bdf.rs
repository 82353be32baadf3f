//! Variable-order (1–5), variable-step BDF in the NDF form of Shampine & Reichelt
//! (MATLAB's ode15s, SciPy's `BDF`): the history is a table of backward
//! differences, each step solves its implicit equation by a simplified Newton
//! iteration with a Jacobian kept over many steps, and order and step follow the
//! error estimates of the neighbouring orders.
//!
//! Why a second stiff method: a BDF step costs one or two right-hand sides and
//! reuses its Jacobian over many steps, where a step of the default Rosenbrock
//! method costs six right-hand sides and a fresh Jacobian. Against the classical
//! RODAS4 that made it about twice as fast on the overdamped benchmark cases;
//! against RODAS4P, which keeps its order on the stiff components, it is slower on
//! every case for the same acceleration error (it needs a tighter tolerance;
//! docs/tuning.md). It stays as an independent second method, with its history in
//! the FMU state. Its higher orders are not A-stable near the imaginary axis.
//!
//! Everything is fixed-size: no allocation in a step.

use nalgebra::Const;

use super::{
    Factorizable, Integrator, Matrix, OdeProblem, RestoreError, ShiftedJacobian, Sink, SolverError, Source, Stats,
    SwitchLanding, Vector, MAX_STEPS_PER_CALL, MIN_STEP,
};

pub const MAX_ORDER: usize = 5;
const NEWTON_MAXITER: usize = 4;
const MIN_FACTOR: f64 = 0.2;
const MAX_FACTOR: f64 = 10.0;
/// NDF coefficients κ_k (Shampine & Reichelt 1997, Table 1); κ_1..κ_4, 0 at order 5.
const KAPPA: [f64; MAX_ORDER + 1] = [0.0, -0.1850, -1.0 / 9.0, -0.0823, -0.0415, 0.0];
/// Rows of the difference table: orders 0..=MAX_ORDER and two for the update.
const ROWS: usize = MAX_ORDER + 3;

/// γ_k = Σ_{j ≤ k} 1/j.
fn gamma(k: usize) -> f64 {
    (1..=k).map(|j| 1.0 / j as f64).sum()
}

fn alpha(k: usize) -> f64 {
    (1.0 - KAPPA[k]) * gamma(k)
}

/// Error constant of order k: κ_k·γ_k + 1/(k + 1).
fn error_constant(k: usize) -> f64 {
    let kappa = if k <= MAX_ORDER { KAPPA[k] } else { 0.0 };
    kappa * gamma(k) + 1.0 / (k + 1) as f64
}

/// BDF/NDF with error-per-step control in a weighted RMS norm.
#[derive(Clone, Debug, PartialEq)]
pub struct Bdf<const N: usize> {
    rtol: f64,
    atol: Vector<N>,
    max_step: f64,
    /// Backward differences of the solution, scaled to the step `h`; row 0 is the
    /// current state. Empty (order 0) before the first step.
    differences: [Vector<N>; ROWS],
    order: usize,
    h: f64,
    equal_steps: usize,
    /// The Jacobian the Newton iteration uses, and whether it was evaluated at the
    /// current step (a failing iteration then cannot be blamed on an old one).
    jacobian: Matrix<N>,
    jacobian_is_current: bool,
}

impl<const N: usize> Bdf<N> {
    pub fn new(rtol: f64, nominal: Vector<N>) -> Self {
        Self {
            rtol,
            atol: nominal * rtol,
            max_step: f64::INFINITY,
            differences: [Vector::<N>::zeros(); ROWS],
            order: 0,
            h: 0.0,
            equal_steps: 0,
            jacobian: Matrix::<N>::zeros(),
            jacobian_is_current: false,
        }
    }

    /// The order of the next step; 0 when the history was dropped (it starts again).
    pub fn order(&self) -> usize {
        self.order
    }

    /// The same integrator, with steps no longer than `max_step` (s).
    pub fn with_max_step(self, max_step: f64) -> Self {
        Self { max_step, ..self }
    }

    /// Writes everything the integrator carries from one call to the next.
    pub fn save(&self, out: &mut dyn Sink) {
        out.number(self.rtol);
        out.numbers(self.atol.as_slice());
        out.number(self.max_step);
        for row in &self.differences {
            out.numbers(row.as_slice());
        }
        out.count(self.order as u64);
        out.number(self.h);
        out.count(self.equal_steps as u64);
        out.numbers(self.jacobian.as_slice());
        out.count(self.jacobian_is_current as u64);
    }

    /// Reads what [`Bdf::save`] wrote, refusing an order it cannot have.
    pub fn restore(from: &mut dyn Source) -> Result<Self, RestoreError> {
        let rtol = from.number()?;
        let atol = super::read_vector(from)?;
        let max_step = from.number()?;
        let mut differences = [Vector::<N>::zeros(); ROWS];
        for row in differences.iter_mut() {
            *row = super::read_vector(from)?;
        }
        let order = usize::try_from(from.count()?).ok().filter(|&k| k <= MAX_ORDER);
        let order = order.ok_or("the saved BDF order is out of range")?;
        let h = from.number()?;
        let equal_steps = usize::try_from(from.count()?).map_err(|_| "the saved BDF step count is out of range")?;
        let jacobian = super::read_matrix(from)?;
        let jacobian_is_current = super::read_flag(from)?;
        Ok(Self { rtol, atol, max_step, differences, order, h, equal_steps, jacobian, jacobian_is_current })
    }

    /// Drops the history: the next step starts again at order one (with the step it
    /// had). For inputs that jump, where the past no longer predicts the future.
    pub fn forget_history(&mut self) {
        self.order = 0;
    }

    fn norm(v: &Vector<N>, scale: &Vector<N>) -> f64 {
        (v.component_div(scale).norm_squared() / N as f64).sqrt()
    }

    /// Rescales the difference table from step h to factor·h (SciPy's `change_D`).
    fn change_step(&mut self, factor: f64) {
        let order = self.order;
        let r = step_change_matrix(order, factor);
        let u = step_change_matrix(order, 1.0);
        let mut ru = [[0.0; MAX_ORDER + 1]; MAX_ORDER + 1];
        for i in 0..=order {
            for j in 0..=order {
                ru[i][j] = (0..=order).map(|k| r[i][k] * u[k][j]).sum();
            }
        }
        let old = self.differences;
        for j in 0..=order {
            self.differences[j] = (0..=order).fold(Vector::<N>::zeros(), |acc, i| acc + ru[i][j] * old[i]);
        }
        self.h *= factor;
    }

    fn start<P: OdeProblem<N>>(&mut self, problem: &P, t: f64, y: &Vector<N>, t_end: f64, stats: &mut Stats) {
        let lin = problem.linearize(t, y);
        stats.jacobian_evaluations += 1;
        stats.rhs_evaluations += 1;
        let f = lin.f;
        // The step it had, after a restart; else Hairer & Wanner's starting step for a
        // first-order method.
        let h0 = if self.h > 0.0 && self.h.is_finite() {
            self.h
        } else {
            let scale = self.atol + y.abs() * self.rtol;
            let d0 = Self::norm(y, &scale);
            let d1 = Self::norm(&f, &scale);
            if d0 < 1e-5 || d1 < 1e-5 {
                1e-6
            } else {
                0.01 * d0 / d1
            }
        };
        let h = h0.min(self.max_step).min(t_end - t).max(MIN_STEP);
        self.differences = [Vector::<N>::zeros(); ROWS];
        self.differences[0] = *y;
        self.differences[1] = f * h;
        self.order = 1;
        self.h = h;
        self.equal_steps = 0;
        self.jacobian = lin.dfdy;
        self.jacobian_is_current = true;
    }
}

/// SciPy's `compute_R`: the (order+1)² matrix that changes the step by `factor`.
fn step_change_matrix(order: usize, factor: f64) -> [[f64; MAX_ORDER + 1]; MAX_ORDER + 1] {
    let mut m = [[0.0; MAX_ORDER + 1]; MAX_ORDER + 1];
    for j in 0..=order {
        m[0][j] = 1.0;
    }
    for i in 1..=order {
        for j in 1..=order {
            m[i][j] = (i as f64 - 1.0 - factor * j as f64) / i as f64;
        }
    }
    // Cumulative product down the columns.
    for i in 1..=order {
        for j in 0..=order {
            m[i][j] *= m[i - 1][j];
        }
    }
    m
}

impl<const N: usize> Bdf<N> {
    /// The backward differences after an accepted step with Newton correction
    /// `correction` to `y_new`.
    fn update_differences(&mut self, correction: &Vector<N>, y_new: &Vector<N>) {
        let order = self.order;
        let d = &mut self.differences;
        d[order + 2] = correction - d[order + 1];
        d[order + 1] = *correction;
        for i in (0..=order).rev() {
            let next = d[i + 1];
            d[i] += next;
        }
        // d[0] is now y_new up to rounding; make it exact, it identifies the history.
        d[0] = *y_new;
    }

    /// After order + 1 equal steps: the order (one down, the same, one up) whose error
    /// estimate allows the largest next step, and that step (Shampine & Reichelt's NDF
    /// rule, as in SciPy's BDF).
    fn choose_order_and_step(&mut self, error_norm: f64, safety: f64, y_new: &Vector<N>) {
        let order = self.order;
        let d = &self.differences;
        let scale = self.atol + y_new.abs() * self.rtol;
        let error_m =
            if order > 1 { Self::norm(&(d[order] * error_constant(order - 1)), &scale) } else { f64::INFINITY };
        let error_p = if order < MAX_ORDER {
            Self::norm(&(d[order + 2] * error_constant(order + 1)), &scale)
        } else {
            f64::INFINITY
        };
        let norms = [error_m, error_norm, error_p];
        let mut best = (1usize, 0.0f64);
        for (i, &e) in norms.iter().enumerate() {
            let exponent = -1.0 / (order as f64 + i as f64);
            let f = if e > 0.0 {
                libm::pow(e, exponent)
            } else if e == 0.0 {
                f64::INFINITY
            } else {
                0.0
            };
            if f > best.1 {
                best = (i, f);
            }
        }
        self.order = order + best.0 - 1;
        let factor = MAX_FACTOR.min(safety * best.1);
        self.change_step(factor);
        self.equal_steps = 0;
    }
}

impl<const N: usize> Integrator<N> for Bdf<N>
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
        if *t >= t_end {
            return Ok(());
        }
        // A history that does not belong to this state (a state set from outside) is
        // dropped like one the inputs made obsolete.
        if self.differences[0] != *y {
            self.forget_history();
        }
        let newton_tol = (10.0 * f64::EPSILON / self.rtol).max(0.03f64.min(self.rtol.sqrt()));
        let mut steps = 0u64;
        // The factorization of I − c·J for the current c, kept while neither changes.
        let mut lu: Option<(f64, ShiftedJacobian<N>)> = None;
        let mut landing = SwitchLanding::default();
        while *t < t_end {
            if steps >= MAX_STEPS_PER_CALL {
                return Err(SolverError::TooManySteps { t: *t, steps });
            }
            steps += 1;
            // No history (first step, inputs that jumped, a switch just passed): start
            // again at order 1 with a fresh Jacobian.
            if self.order == 0 {
                self.start(problem, *t, y, t_end, stats);
                lu = None;
            }
            if self.h > self.max_step {
                self.change_step(self.max_step / self.h);
                self.equal_steps = 0;
            }
            let mut accepted = false;
            let mut retrying = false;
            while !accepted {
                if self.h < MIN_STEP {
                    return Err(SolverError::StepSizeUnderflow { t: *t, h: self.h });
                }
                // Land on t_end (stretching by up to 10 % rather than leaving a sliver; not
                // a step just shortened on purpose, which would be tried again as it was).
                let remaining = t_end - *t;
                let stretch = if retrying { 1.0 } else { 1.1 };
                retrying = true;
                if self.h * stretch >= remaining {
                    self.change_step(remaining / self.h);
                    self.h = remaining;
                    self.equal_steps = 0;
                }
                let t_new = if self.h == remaining { t_end } else { *t + self.h };
                let order = self.order;
                let Some((iterations, y_new, correction)) = self.correct(problem, t_new, newton_tol, &mut lu, stats)
                else {
                    self.retry_with(0.5, stats);
                    lu = None;
                    continue;
                };
                // A ball coming into or out of contact inside the step: end it just past, whatever
                // the error estimate says (across a kink it means nothing).
                let switch = problem.first_switch(*t, y, t_new, &y_new);
                if let Some(factor) = landing.shorten(switch) {
                    self.retry_with(factor, stats);
                    continue;
                }
                let safety = 0.9 * (2 * NEWTON_MAXITER + 1) as f64 / (2 * NEWTON_MAXITER + iterations) as f64;
                let scale = self.atol + y_new.abs() * self.rtol;
                let error_norm = Self::norm(&(correction * error_constant(order)), &scale);
                if error_norm.is_nan() || error_norm > 1.0 {
                    let factor = if error_norm.is_finite() {
                        MIN_FACTOR.max(safety * libm::pow(error_norm, -1.0 / (order as f64 + 1.0)))
                    } else {
                        MIN_FACTOR
                    };
                    self.retry_with(factor, stats);
                    continue;
                }
                accepted = true;
                stats.accepted_steps += 1;
                self.equal_steps = self.equal_steps.saturating_add(1);
                self.jacobian_is_current = false;
                *t = t_new;
                *y = y_new;
                problem.step_accepted(*t, y);
                self.update_differences(&correction, &y_new);
                // Past a switch the differences describe a solution that no longer holds.
                if switch.is_some() {
                    self.forget_history();
                    continue;
                }
                if self.equal_steps < order + 1 {
                    continue;
                }
                self.choose_order_and_step(error_norm, safety, &y_new);
                lu = None;
            }
        }
        if y.iter().all(|v| v.is_finite()) {
            Ok(())
        } else {
            Err(SolverError::NonFinite { t: *t })
        }
    }
}

impl<const N: usize> Bdf<N>
where
    Const<N>: Factorizable,
{
    /// The corrector of the step to `t_new` of size `self.h`: the simplified Newton
    /// iteration from the prediction of the difference table, with the factorization in
    /// `lu` (made anew when c = h/α changed), and once more with the Jacobian evaluated at
    /// the prediction when it fails with an older one. The iterations, the new state and
    /// its correction d when it converges.
    fn correct<P: OdeProblem<N>>(
        &mut self,
        problem: &P,
        t_new: f64,
        newton_tol: f64,
        lu: &mut Option<(f64, ShiftedJacobian<N>)>,
        stats: &mut Stats,
    ) -> Option<(usize, Vector<N>, Vector<N>)> {
        let order = self.order;
        let d = &self.differences;
        let y_predict = (0..=order).fold(Vector::<N>::zeros(), |acc, i| acc + d[i]);
        let scale = self.atol + y_predict.abs() * self.rtol;
        let psi = (1..=order).fold(Vector::<N>::zeros(), |acc, i| acc + gamma(i) * d[i]) / alpha(order);
        let c = self.h / alpha(order);
        loop {
            let w = match lu {
                Some((lu_c, w)) if *lu_c == c => w,
                _ => &lu.insert((c, ShiftedJacobian::new(1.0 / c, &self.jacobian, problem.jacobian_shape()))).1,
            };
            if let Some(result) = newton(problem, t_new, &y_predict, c, &psi, w, &scale, newton_tol, stats) {
                return Some(result);
            }
            if self.jacobian_is_current {
                return None;
            }
            self.jacobian = problem.linearize(t_new, &y_predict).dfdy;
            stats.jacobian_evaluations += 1;
            stats.rhs_evaluations += 1;
            self.jacobian_is_current = true;
            *lu = None;
        }
    }

    /// A rejected attempt: the next one is `factor` times as long, and the run of equal
    /// steps starts again.
    fn retry_with(&mut self, factor: f64, stats: &mut Stats) {
        stats.rejected_steps += 1;
        self.change_step(factor);
        self.equal_steps = 0;
    }
}

/// Simplified Newton iteration for y = y_predict + d with (I − c·J)·Δ = c·f(y) − ψ − d.
/// Returns the iterations, y and d when it converges.
#[allow(clippy::too_many_arguments)]
fn newton<const N: usize, P: OdeProblem<N>>(
    problem: &P,
    t: f64,
    y_predict: &Vector<N>,
    c: f64,
    psi: &Vector<N>,
    w: &ShiftedJacobian<N>,
    scale: &Vector<N>,
    tol: f64,
    stats: &mut Stats,
) -> Option<(usize, Vector<N>, Vector<N>)>
where
    Const<N>: Factorizable,
{
    let mut y = *y_predict;
    let mut d = Vector::<N>::zeros();
    let mut previous: Option<f64> = None;
    for k in 0..NEWTON_MAXITER {
        let f = problem.rhs(t, &y);
        stats.rhs_evaluations += 1;
        if !f.iter().all(|v| v.is_finite()) {
            return None;
        }
        // (I − cJ)⁻¹ b = (I/c − J)⁻¹ b / c.
        let dy = w.solve(&(f * c - psi - d))? / c;
        let dy_norm = Bdf::norm(&dy, scale);
        let rate = previous.map(|p| dy_norm / p);
        if let Some(rate) = rate {
            if rate >= 1.0 || rate.powi((NEWTON_MAXITER - k) as i32) / (1.0 - rate) * dy_norm > tol {
                return None;
            }
        }
        y += dy;
        d += dy;
        if dy_norm == 0.0 || rate.is_some_and(|rate| rate / (1.0 - rate) * dy_norm < tol) {
            return Some((k + 1, y, d));
        }
        previous = Some(dy_norm);
    }
    None
}

#[cfg(test)]
mod tests {
    use super::super::test_problems::*;
    use super::*;

    #[test]
    fn error_falls_with_tolerance_on_a_stiff_problem() {
        check_stiff_integrator(|tol| Bdf::new(tol, State::repeat(1.0)));
    }

    #[test]
    fn the_step_change_matrix_is_the_identity_at_factor_one() {
        for order in 1..=MAX_ORDER {
            let r = step_change_matrix(order, 1.0);
            let mut ru = [[0.0; MAX_ORDER + 1]; MAX_ORDER + 1];
            for i in 0..=order {
                for j in 0..=order {
                    ru[i][j] = (0..=order).map(|k| r[i][k] * r[k][j]).sum();
                }
            }
            for i in 0..=order {
                for j in 0..=order {
                    assert!((ru[i][j] - if i == j { 1.0 } else { 0.0 }).abs() < 1e-12, "order {order}: {ru:?}");
                }
            }
        }
    }

    #[test]
    fn it_reaches_a_tight_tolerance_with_few_steps_on_a_smooth_problem() {
        // Only the higher orders get to 1e-8 in under 5000 steps: order one would need
        // about 1/sqrt(1e-10) of them.
        let o = Oscillator { omega: 2.0 * std::f64::consts::PI * 20.0, zeta: 0.05, stiff_rate: 10.0 };
        let (e, s) = run_oscillator(Bdf::new(1e-10, State::repeat(1.0)), &o);
        assert!(e < 1e-8, "{e}");
        assert!(s.accepted_steps < 5000, "{s:?}");
    }
}
