//! The stepping a simulation asks of its integrator: "advance to t", with everything the
//! integrator carries from one request to the next. A caller (the bearing's simulation,
//! the FMU) says where it wants to be and whether f jumped where it is; the [`Stepper`]
//! chooses the steps, counts the work and keeps its own saved state.
//!
//! With RODAS4P, where the requests are closer together than the step the error control
//! proposes (a master's communication step of 1e-5 s), the stepper takes the proposed step
//! ahead of the request and answers the requests inside it from its interpolant
//! ([`StepSpan`]); after a jump of held inputs it may take the jump's transient in one
//! exponential step ([`Rosenbrock::integrate_after_jump`]). Requests that must end on a
//! step boundary (a spall window's edge) are stops ([`Stepper::advance_to_stop`]).

use nalgebra::Const;

use super::{
    Factorizable, Integrator, OdeProblem, RestoreError, Rosenbrock, Sink, Solver, Source, Stats, StepSpan, Vector,
};

/// What f does after it jumped at the current time.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Jump {
    /// It stays put until the next request: the problem's inputs are held over it (a
    /// coupled master's load), so its transient is the problem's own.
    ThenHeld,
    /// Anything else: inputs that ramp on, a spall window's edge.
    ThenMoving,
}

/// A step the integrator took past the time last asked for, because the requests are
/// closer together than the step the error control allows: the requests inside it are
/// read from its interpolant instead of being stepped to one by one. `solver` is the
/// integrator as the step left it; the stepper's own is as it was at the step's start,
/// for when f jumps before the step's end and the step is dropped.
#[derive(Clone, Debug, PartialEq)]
pub struct Ahead<const N: usize> {
    pub span: StepSpan<N>,
    pub solver: Rosenbrock<N>,
}

/// An integrator with what it carries between requests: the step taken ahead, how long
/// such steps may be, whether f jumped at the current time, and the work counters.
#[derive(Clone, Debug, PartialEq)]
pub struct Stepper<const N: usize> {
    solver: Solver<N>,
    stats: Stats,
    ahead: Option<Ahead<N>>,
    /// The longest step to take ahead, set by how well the last ones interpolated.
    span_limit: f64,
    /// Whether f jumped at the current time, and how it goes on: a step taken ahead across
    /// points where f jumps at every one (a coupled rotor's forces) would be dropped at
    /// the next.
    jump: Option<Jump>,
}

/// How far off at its midpoint, in the error control's norm, the interpolant of a step
/// taken ahead may be (1: the tolerance; docs/tuning.md).
const INTERPOLATION_TOLERANCE: f64 = 1.0;
/// Steps are taken ahead for requests up to this fraction of the step the controller
/// proposes apart (docs/tuning.md).
const LOOK_AHEAD_FRACTION: f64 = 0.75;
/// How fast the limit on steps taken ahead eases off, per request it blocks.
const SPAN_LIMIT_EASING: f64 = 2.0;
/// The step-size controller's safety factor, for the limit on steps taken ahead.
const SAFETY: f64 = 0.9;

impl<const N: usize> Stepper<N> {
    pub fn new(solver: Solver<N>) -> Self {
        Self { solver, stats: Stats::default(), ahead: None, span_limit: f64::INFINITY, jump: None }
    }

    /// The integrator, as the last accepted step left it.
    pub fn solver(&self) -> &Solver<N> {
        &self.solver
    }

    /// The work done since the stepper was made.
    pub fn stats(&self) -> Stats {
        self.stats
    }

    /// The step taken ahead, if one is kept.
    pub fn ahead(&self) -> Option<&Ahead<N>> {
        self.ahead.as_ref()
    }

    /// Says whether f jumps at the current time (`None`: it does not), before the request
    /// that starts there. A jump drops the step taken ahead, taken with the f of before,
    /// and what a multistep method remembers.
    pub fn set_jump(&mut self, jump: Option<Jump>) {
        self.jump = jump;
        if jump.is_some() {
            self.forget_the_past();
        }
    }

    /// The state was set from outside (a host integrator's, in model exchange): nothing
    /// the stepper carries still holds.
    pub fn restart(&mut self) {
        self.jump = None;
        self.forget_the_past();
    }

    /// f jumps at the current time, which ends a stretch of [`Stepper::advance_to_stop`]:
    /// nothing is carried across it.
    fn forget_the_past(&mut self) {
        self.solver.inputs_jumped();
        self.ahead = None;
    }

    /// The solution at t from the step taken ahead, where it holds t before its end.
    pub fn read_ahead(&self, t: f64) -> Option<Vector<N>> {
        self.ahead.as_ref().filter(|a| t < a.span.t1).map(|a| a.span.at(t))
    }

    /// Whether the step taken ahead holds t, its ends included: a state read from it
    /// lies on a cubic between two finite states that were checked when it was taken.
    pub fn ahead_holds(&self, t: f64) -> bool {
        self.ahead.as_ref().is_some_and(|a| a.span.holds(t))
    }

    /// Writes what the stepper carries (see [`Stepper::restore`]).
    pub fn save(&self, out: &mut dyn Sink) {
        self.solver.save(out);
        let s = &self.stats;
        for n in [s.accepted_steps, s.rejected_steps, s.rhs_evaluations, s.jacobian_evaluations] {
            out.count(n);
        }
        match &self.ahead {
            None => out.count(0),
            Some(a) => {
                out.count(1);
                let span = &a.span;
                out.number(span.t0);
                out.numbers(span.y0.as_slice());
                out.numbers(span.f0.as_slice());
                out.number(span.t1);
                out.numbers(span.y1.as_slice());
                out.numbers(span.f1.as_slice());
                a.solver.save(out);
            }
        }
        out.number(self.span_limit);
        out.count(match self.jump {
            None => 0,
            Some(Jump::ThenHeld) => 1,
            Some(Jump::ThenMoving) => 2,
        });
    }

    /// Reads what [`Stepper::save`] wrote, refusing what no stepper could have written
    /// at time `now`.
    pub fn restore(from: &mut dyn Source, now: f64) -> Result<Self, RestoreError> {
        let solver = Solver::restore(from)?;
        let stats = Stats {
            accepted_steps: from.count()?,
            rejected_steps: from.count()?,
            rhs_evaluations: from.count()?,
            jacobian_evaluations: from.count()?,
        };
        let ahead = match super::read_flag(from)? {
            false => None,
            true => {
                let span = StepSpan {
                    t0: from.number()?,
                    y0: super::read_vector(from)?,
                    f0: super::read_vector(from)?,
                    t1: from.number()?,
                    y1: super::read_vector(from)?,
                    f1: super::read_vector(from)?,
                };
                if !(span.t0 < span.t1 && span.holds(now)) {
                    return Err("the saved step taken ahead does not hold the saved time");
                }
                Some(Ahead { span, solver: Rosenbrock::restore(from)? })
            }
        };
        let span_limit = from.number()?;
        if span_limit.is_nan() || span_limit <= 0.0 {
            return Err("the saved longest step ahead is not positive");
        }
        let jump = match from.count()? {
            0 => None,
            1 => Some(Jump::ThenHeld),
            2 => Some(Jump::ThenMoving),
            _ => return Err("the saved jump is of no known kind"),
        };
        Ok(Self { solver, stats, ahead, span_limit, jump })
    }
}

impl<const N: usize> Stepper<N>
where
    Const<N>: Factorizable,
{
    /// Advances (t, y) to `t_end`. With RODAS4P, through a step taken ahead ([`Ahead`])
    /// wherever the request is at most [`LOOK_AHEAD_FRACTION`] of the step the controller
    /// proposes away and f did not jump at t: the state at `t_end` is then the step's
    /// interpolant, and the step is kept for the requests to come. A step whose
    /// interpolant errs by more than the tolerance at its midpoint, where a cubic Hermite
    /// interpolant errs most ([`StepSpan::midpoint_defect`]), is not used, and the limit
    /// on steps ahead shortens the next ones; a step ahead that fails, or whose end is not
    /// finite, is dropped. Where no step is taken ahead, `t_end` is stepped to as usual.
    ///
    /// On error, the stepper, t and y are left at the last accepted step, which callers
    /// may discard (the FMU restores its state).
    pub fn advance_to<P: OdeProblem<N>>(
        &mut self,
        problem: &P,
        t: &mut f64,
        y: &mut Vector<N>,
        t_end: f64,
    ) -> Result<(), super::SolverError> {
        let jump = self.jump.take();
        let Solver::Rosenbrock(solver) = &mut self.solver else {
            return self.solver.integrate(problem, t, y, t_end, &mut self.stats);
        };
        let stats = &mut self.stats;
        let (ahead, span_limit) = (&mut self.ahead, &mut self.span_limit);
        // f at the end of the step just passed: the start of the next.
        let mut f_start = None;
        let request = t_end - *t;
        loop {
            if let Some(a) = ahead.take() {
                if t_end < a.span.t1 {
                    *y = a.span.at(t_end);
                    *t = t_end;
                    *ahead = Some(a);
                    return Ok(());
                }
                (*t, *y, f_start) = (a.span.t1, a.span.y1, Some(a.span.f1));
                *solver = a.solver;
                if *t == t_end {
                    return Ok(());
                }
            }
            // A step ahead costs more than a step (two more evaluations, for its end and its
            // midpoint; the end's may share its work with the next step's linearization):
            // it pays where it holds more than one request, and not where f jumps at every
            // one (a coupled rotor's forces) and each step ahead would be dropped at the next.
            // Held inputs that jumped here, after the first step (a coupled master's load):
            // the first step may take the jump's transient in one exponential step.
            if jump == Some(Jump::ThenHeld) && solver.proposed_step() > 0.0 {
                return solver.integrate_after_jump(problem, t, y, t_end, stats);
            }
            if jump.is_some() || request > LOOK_AHEAD_FRACTION * solver.proposed_step() {
                return solver.integrate(problem, t, y, t_end, stats);
            }
            if t_end - *t >= *span_limit {
                // The limit was set where the solution was hard to interpolate; it eases
                // off while it keeps steps from being taken ahead.
                *span_limit *= SPAN_LIMIT_EASING;
                return solver.integrate(problem, t, y, t_end, stats);
            }
            let f0 = f_start.take().unwrap_or_else(|| {
                stats.rhs_evaluations += 1;
                problem.rhs(*t, y)
            });
            let (mut after, mut t1, mut y1) = (solver.clone(), *t, *y);
            let end = after.step(problem, &mut t1, &mut y1, *t + *span_limit, stats).ok().and_then(|()| {
                stats.rhs_evaluations += 1;
                let f1 = problem.rhs_at_step_start(t1, &y1);
                f1.iter().all(|x| x.is_finite()).then_some(f1)
            });
            let Some(f1) = end else {
                return solver.integrate(problem, t, y, t_end, stats);
            };
            let span = StepSpan { t0: *t, y0: *y, f0, t1, y1, f1 };
            let mid = span.midpoint();
            stats.rhs_evaluations += 1;
            let defect = span.midpoint_defect(&problem.rhs(mid, &span.at(mid)));
            let ratio = after.error_norm(&span.y0, &span.y1, &defect) / INTERPOLATION_TOLERANCE;
            let h = t1 - *t;
            let factor = (SAFETY / ratio.max(1e-10).sqrt().sqrt()).clamp(0.2, 2.0);
            if ratio > 1.0 {
                *span_limit = h * factor.min(SAFETY);
                return solver.integrate(problem, t, y, t_end, stats);
            }
            // A step the limit did not cut short says nothing against the limit.
            *span_limit = if h < 0.99 * *span_limit { span_limit.max(h * factor) } else { h * factor };
            *ahead = Some(Ahead { span, solver: after });
        }
    }

    /// Advances (t, y) to `t_end` with a step boundary there, nothing taken ahead: for a
    /// caller that changes the problem at `t_end` (a spall window's edge), or that
    /// watches every step. A step kept from [`Stepper::advance_to`] is dropped. With
    /// `then_jumps`, f jumps at `t_end`, and nothing is carried across it.
    pub fn advance_to_stop<P: OdeProblem<N>>(
        &mut self,
        problem: &P,
        t: &mut f64,
        y: &mut Vector<N>,
        t_end: f64,
        then_jumps: bool,
    ) -> Result<(), super::SolverError> {
        self.jump = None;
        self.ahead = None;
        self.solver.integrate(problem, t, y, t_end, &mut self.stats)?;
        if then_jumps {
            self.forget_the_past();
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_problems::*;
    use super::*;

    /// y' = −λ(y − u) in component 0 (the other components still), with u a held input:
    /// the solution relaxes to u with rate λ.
    struct Relaxation {
        lambda: f64,
        u: f64,
    }

    impl OdeProblem<7> for Relaxation {
        fn rhs(&self, _t: f64, y: &State) -> State {
            let mut d = State::zeros();
            d[0] = -self.lambda * (y[0] - self.u);
            d[3] = -y[3];
            d
        }
        fn linearize(&self, t: f64, y: &State) -> super::super::Linearization<7> {
            let mut j = Jacobian::zeros();
            j[(0, 0)] = -self.lambda;
            j[(3, 3)] = -1.0;
            super::super::Linearization { f: self.rhs(t, y), dfdy: j, dfdt: State::zeros() }
        }
    }

    /// The damped oscillator from y0 = 1 at t = 0, and a RODAS4P stepper at tolerance 1e-6.
    fn oscillator() -> (Oscillator, Stepper<7>, f64, State) {
        let o = Oscillator { omega: 2.0 * std::f64::consts::PI * 50.0, zeta: 0.1, stiff_rate: 2e3 };
        let mut y = State::zeros();
        y[0] = 1.0;
        (o, Stepper::new(Solver::Rosenbrock(Rosenbrock::new(1e-6, State::repeat(1.0)))), 0.0, y)
    }

    /// Requests every 1e-5 s on the damped oscillator, whose steps at tolerance 1e-6 are
    /// far longer: most requests are read from steps taken ahead, and they end exactly
    /// where asked, within the tolerance of the solution. Where f jumps at every request,
    /// no step is taken ahead, and each request is stepped to. Measured: 38 steps for 1000
    /// requests held, 1002 jumping.
    #[test]
    fn steps_are_taken_ahead_only_between_jumps() {
        let (o, mut stepper, mut t, mut y) = oscillator();
        let mut worst = 0.0f64;
        for n in 1..=1000 {
            stepper.advance_to(&o, &mut t, &mut y, n as f64 * 1e-5).unwrap();
            assert_eq!(t, n as f64 * 1e-5);
            worst = worst.max((y[0] - exact_position(&o, t)).abs());
        }
        let held = stepper.stats().accepted_steps;
        println!("{held} steps held, worst error {worst:e}");
        assert!(held < 100, "{held} steps for 1000 requests");
        assert!(stepper.ahead().is_some() && worst < 1e-4, "{worst:e}");
        // The same requests with f jumping at each: u alternates between 0 and 1.
        let (_, mut stepper, mut t, mut y) = oscillator();
        for n in 1..=1000 {
            stepper.set_jump((n > 1).then_some(Jump::ThenMoving));
            let problem = Relaxation { lambda: 10.0, u: (n % 2) as f64 };
            stepper.advance_to(&problem, &mut t, &mut y, n as f64 * 1e-5).unwrap();
            assert!(stepper.ahead().is_none(), "a step taken ahead at request {n}");
        }
        let jumping = stepper.stats().accepted_steps;
        println!("{jumping} steps jumping");
        assert!(jumping >= 1000, "{jumping} steps for 1000 requests");
    }

    /// A stop ends on a step boundary and drops the step taken ahead; a saved stepper reads
    /// back equal, and what no stepper writes is refused.
    #[test]
    fn stops_end_on_a_boundary_and_a_saved_stepper_reads_back() {
        let (o, mut stepper, mut t, mut y) = oscillator();
        for n in 1..=20 {
            stepper.advance_to(&o, &mut t, &mut y, n as f64 * 1e-5).unwrap();
        }
        assert!(stepper.ahead().is_some());
        let mut saved = Numbers::default();
        stepper.save(&mut saved);
        let back = Stepper::<7>::restore(&mut saved.reader(), t).unwrap();
        assert_eq!(back, stepper);
        // Not inside the step taken ahead: refused.
        assert!(Stepper::<7>::restore(&mut saved.reader(), t + 1.0).is_err());
        stepper.advance_to_stop(&o, &mut t, &mut y, 3e-4, true).unwrap();
        assert!(stepper.ahead().is_none() && t == 3e-4);
        assert!((y[0] - exact_position(&o, t)).abs() < 1e-4);
    }

    /// A [`Sink`] and [`Source`] over a list of numbers, counts as numbers.
    #[derive(Default)]
    struct Numbers(Vec<f64>);

    struct Reader<'a>(std::slice::Iter<'a, f64>);

    impl Numbers {
        fn reader(&self) -> Reader<'_> {
            Reader(self.0.iter())
        }
    }

    impl Sink for Numbers {
        fn number(&mut self, x: f64) {
            self.0.push(x);
        }
        fn count(&mut self, n: u64) {
            self.0.push(n as f64);
        }
    }

    impl Source for Reader<'_> {
        fn number(&mut self) -> Result<f64, RestoreError> {
            self.0.next().copied().ok_or("too few numbers")
        }
        fn count(&mut self) -> Result<u64, RestoreError> {
            self.0.next().map(|&x| x as u64).ok_or("too few numbers")
        }
    }
}
