//! The classical fourth-order Runge–Kutta method at a fixed step (the paper's choice).

use super::{Integrator, OdeProblem, RestoreError, Sink, SolverError, Source, Stats, Vector, MAX_STEPS_PER_CALL};

/// Classical RK4. Each call splits [t, t_end] into the fewest equal steps no longer than `step`.
#[derive(Clone, Debug, PartialEq)]
pub struct Rk4 {
    /// Largest step (s).
    pub step: f64,
}

impl Rk4 {
    /// Writes its step (it carries nothing else).
    pub fn save(&self, out: &mut dyn Sink) {
        out.number(self.step);
    }

    /// Reads what [`Rk4::save`] wrote.
    pub fn restore(from: &mut dyn Source) -> Result<Self, RestoreError> {
        Ok(Self { step: from.number()? })
    }
}

impl<const N: usize> Integrator<N> for Rk4 {
    fn integrate<P: OdeProblem<N>>(
        &mut self,
        problem: &P,
        t: &mut f64,
        y: &mut Vector<N>,
        t_end: f64,
        stats: &mut Stats,
    ) -> Result<(), SolverError> {
        let span = t_end - *t;
        if span <= 0.0 {
            return Ok(());
        }
        let n = (span / self.step * (1.0 - 1e-12)).ceil().max(1.0);
        if n > MAX_STEPS_PER_CALL as f64 {
            return Err(SolverError::TooManySteps { t: *t, steps: MAX_STEPS_PER_CALL });
        }
        let n = n as u64;
        let h = span / n as f64;
        let t0 = *t;
        for i in 0..n {
            let ti = t0 + i as f64 * h;
            let k1 = problem.rhs(ti, y);
            let k2 = problem.rhs(ti + 0.5 * h, &(*y + 0.5 * h * k1));
            let k3 = problem.rhs(ti + 0.5 * h, &(*y + 0.5 * h * k2));
            let k4 = problem.rhs(ti + h, &(*y + h * k3));
            let next = *y + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4);
            stats.rhs_evaluations += 4;
            if !next.iter().all(|v| v.is_finite()) {
                return Err(SolverError::NonFinite { t: ti });
            }
            *y = next;
            *t = if i + 1 == n { t_end } else { t0 + (i + 1) as f64 * h };
            stats.accepted_steps += 1;
            problem.step_accepted(*t, y);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_problems::*;
    use super::*;

    #[test]
    fn fourth_order_on_an_oscillator() {
        let o = Oscillator { omega: 2.0 * std::f64::consts::PI * 50.0, zeta: 0.05, stiff_rate: 0.0 };
        let mut errors = Vec::new();
        for h in [1e-4, 5e-5, 2.5e-5] {
            let mut y = State::zeros();
            y[0] = 1.0;
            let mut t = 0.0;
            Rk4 { step: h }.integrate(&o, &mut t, &mut y, 0.1, &mut Stats::default()).unwrap();
            errors.push((y[0] - exact_position(&o, 0.1)).abs());
        }
        for w in errors.windows(2) {
            let rate = (w[0] / w[1]).log2();
            assert!((rate - 4.0).abs() < 0.2, "observed order {rate} from {errors:?}");
        }
    }
}
