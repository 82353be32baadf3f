//! A running simulation of the bearing: the physics plus an integrator plus
//! time. The FMU wraps exactly this, so a Rust user gets the FMU's numbers.

use std::cell::Cell;
use std::fmt;

use nalgebra::Vector3;

use crate::bearing::contact::Angles;
use crate::bearing::dynamics::{displacement, shaft_angle, state, velocity, N_STATES};
use crate::bearing::{Bearing, BearingError, BearingParams, Evaluation, InputRamp, Inputs, SpallProfile, State};
use crate::solver::{Bdf, Integrator, OdeProblem, Rk4, Rosenbrock, SolverError, Stats, StepSpan};

mod problem;

pub use problem::{BearingProblem, ProblemCache};

/// The integrators, on the bearing's state.
pub type Solver = crate::solver::Solver<N_STATES>;

/// Default relative tolerance of the adaptive integrator.
pub const DEFAULT_TOLERANCE: f64 = 1e-7;

/// Component scales for the absolute tolerance: 1 µm for q, 1 rad for θ_s, and for q'
/// 1 µm times min(1/σ, 2π·1 kHz).
///
/// The velocity scale balances the two ways an error reaches the acceleration output,
/// K·δq/M and c·δq'/M with c = σ·K: δq' = δq/σ weighs as much as δq. In the stiff
/// regime (σ = 0.0025 s) that asks for q' to 0.4 mm/s × tolerance; without damping the
/// oscillator's own scale, ω·δq with ω at 1 kHz, takes over.
pub fn nominal_state(params: &BearingParams) -> State {
    let q = 1e-6;
    let omega = 2.0 * std::f64::consts::PI * 1000.0;
    let v = q * if params.sigma > 0.0 { (1.0 / params.sigma).min(omega) } else { omega };
    State::from_column_slice(&[q, q, q, v, v, v, 1.0])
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

impl Default for SolverSettings {
    fn default() -> Self {
        SolverSettings::Adaptive { tolerance: DEFAULT_TOLERANCE, max_step: f64::INFINITY }
    }
}

impl SolverSettings {
    pub fn build(self, params: &BearingParams) -> Solver {
        match self {
            SolverSettings::Adaptive { tolerance, max_step } => {
                Solver::Rosenbrock(Rosenbrock::new(tolerance, nominal_state(params)).with_max_step(max_step))
            }
            SolverSettings::FixedRk4 { step } => Solver::Rk4(Rk4 { step }),
            SolverSettings::Bdf { tolerance, max_step } => {
                Solver::Bdf(Bdf::new(tolerance, nominal_state(params)).with_max_step(max_step))
            }
        }
    }
}

/// Why a simulation could not start or go on.
#[derive(Clone, Debug, PartialEq)]
pub enum SimulationError {
    Bearing(BearingError),
    Solver(SolverError),
    /// A step ended where an output is not finite.
    NonFiniteOutputs {
        t: f64,
    },
}

impl fmt::Display for SimulationError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SimulationError::Bearing(e) => e.fmt(f),
            SimulationError::Solver(e) => e.fmt(f),
            SimulationError::NonFiniteOutputs { t } => write!(f, "the outputs at t = {t} are not finite"),
        }
    }
}

impl std::error::Error for SimulationError {}

impl From<BearingError> for SimulationError {
    fn from(e: BearingError) -> Self {
        SimulationError::Bearing(e)
    }
}

impl From<SolverError> for SimulationError {
    fn from(e: SolverError) -> Self {
        SimulationError::Solver(e)
    }
}

/// Everything observable at the current time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Outputs {
    pub displacement: Vector3<f64>,
    pub velocity: Vector3<f64>,
    pub acceleration: Vector3<f64>,
    pub restoring_force: Vector3<f64>,
    /// Secant stiffness k_x, k_y, k_z (eq. 16–19, regularised).
    pub secant_stiffness: Vector3<f64>,
    /// Diagonal of the tangent stiffness ∂F_b/∂q.
    pub tangent_stiffness: Vector3<f64>,
    /// Force transmitted to the housing, F_b + C·q'.
    pub transmitted_force: Vector3<f64>,
    pub shaft_angle: f64,
    pub cage_speed: f64,
    pub loaded_balls: [usize; 2],
    pub max_contact_load: f64,
}

/// The part of a simulation that changes with time; cheap to copy (no heap).
#[derive(Clone, Debug, PartialEq)]
pub struct Snapshot {
    pub time: f64,
    pub state: State,
    pub inputs: InputRamp,
    pub solver: Solver,
    pub stats: Stats,
    /// The step taken past `time` with the inputs of now, if any (see [`Ahead`]).
    pub ahead: Option<Ahead>,
    /// The longest step to take ahead (s), set by how well the last ones interpolated.
    pub span_limit: f64,
    /// Whether the inputs changed at `time`: where they change at every communication
    /// point (a coupled rotor's forces), a step taken ahead would be dropped at the next.
    pub inputs_changed: bool,
}

/// A step the integrator took past the current time, with the current inputs, because the
/// master's communication step is shorter than the step the error control allows: the
/// communication points inside it are read from its interpolant ([`StepSpan`]) instead of
/// being stepped to one by one. `solver` is the integrator as the step left it; the
/// snapshot's own integrator is as it was at the step's start, for when the inputs
/// change before the step's end and the step is dropped.
#[derive(Clone, Debug, PartialEq)]
pub struct Ahead {
    pub span: StepSpan<N_STATES>,
    pub solver: Rosenbrock<N_STATES>,
}

/// A bearing being simulated.
#[derive(Clone, Debug)]
pub struct Simulation {
    bearing: Bearing,
    pub(crate) now: Snapshot,
    /// Contact functions and angles of the states last visited, for every step to come.
    cache: ProblemCache,
    /// What the outputs are made of, for the last state and inputs asked about.
    derived: Derived,
}

/// The evaluation and the outputs at one state with one set of inputs, each computed
/// when first asked for. They depend on the bearing, the state and the inputs alone: a
/// key that differs is a miss, so nothing has to be forgotten by hand.
#[derive(Clone, Debug, Default)]
struct Derived {
    evaluation: Cell<Option<(Key, Evaluation)>>,
    outputs: Cell<Option<(Key, Outputs)>>,
}

/// A state and inputs, bit for bit (−0 is not 0, and a NaN may match itself).
type Key = [u64; 11];

fn key(y: &State, u: &Inputs) -> Key {
    crate::bits::key(y.iter().chain(u.force.iter()).chain([&u.omega_s]))
}

/// The value cached in `cell` for (y, u), or `compute`'s, which it then holds.
fn cached<T: Copy>(cell: &Cell<Option<(Key, T)>>, y: &State, u: &Inputs, compute: impl FnOnce() -> T) -> T {
    let k = key(y, u);
    match cell.get() {
        Some((held, value)) if crate::bits::same(&held, &k) => value,
        _ => {
            let value = compute();
            cell.set(Some((k, value)));
            value
        }
    }
}

impl Simulation {
    /// Validates the parameters and starts at the static equilibrium for `inputs`
    /// at time `t0`, with zero velocity (docs/model.md §5).
    pub fn at_equilibrium(
        params: BearingParams,
        inputs: Inputs,
        settings: SolverSettings,
        t0: f64,
    ) -> Result<Self, SimulationError> {
        params.validate()?;
        let bearing = Bearing::new(params);
        let theta0 = bearing.params().theta0_s;
        let q0 = bearing.static_equilibrium(theta0, &inputs)?.displacement;
        let ramp = InputRamp { t0, value: inputs, rate: Inputs::default() };
        let now = Snapshot {
            time: t0,
            state: state(q0, Vector3::zeros(), theta0),
            inputs: ramp,
            solver: settings.build(bearing.params()),
            stats: Stats::default(),
            ahead: None,
            span_limit: f64::INFINITY,
            inputs_changed: false,
        };
        Ok(Self { bearing, now, cache: ProblemCache::default(), derived: Derived::default() })
    }

    /// Rebuilds a simulation from its parameters and a snapshot of its time-varying part.
    pub fn from_snapshot(params: BearingParams, snapshot: Snapshot) -> Result<Self, SimulationError> {
        params.validate()?;
        Ok(Self {
            bearing: Bearing::new(params),
            now: snapshot,
            cache: ProblemCache::default(),
            derived: Derived::default(),
        })
    }

    pub fn bearing(&self) -> &Bearing {
        &self.bearing
    }

    pub fn time(&self) -> f64 {
        self.now.time
    }

    pub fn state(&self) -> &State {
        &self.now.state
    }

    pub fn stats(&self) -> Stats {
        self.now.stats
    }

    /// The inputs now, and how fast they change.
    pub fn inputs(&self) -> &InputRamp {
        &self.now.inputs
    }

    /// Whether [`Simulation::set_inputs`] with these would change the inputs (and so drop
    /// what the integrator carries across them).
    pub fn inputs_would_change(&self, value: &Inputs, rate: &Inputs) -> bool {
        let current = &self.now.inputs;
        value != &current.at(self.now.time) || rate != &current.rate
    }

    /// Sets the inputs at the current time and their rates over the coming steps.
    pub fn set_inputs(&mut self, value: Inputs, rate: Inputs) {
        self.now.inputs_changed = self.inputs_would_change(&value, &rate);
        if self.now.inputs_changed {
            self.now.solver.inputs_jumped();
            // Taken with the inputs of before.
            self.now.ahead = None;
        }
        self.now.inputs = InputRamp { t0: self.now.time, value, rate };
    }

    /// The time-varying part, to save and restore.
    pub fn snapshot(&self) -> &Snapshot {
        &self.now
    }

    /// Restores a snapshot taken from a simulation of the same bearing.
    pub fn restore(&mut self, snapshot: &Snapshot) {
        self.now.clone_from(snapshot);
    }

    /// Advances by h: inputs follow their ramp, and are left at their value at the new time.
    /// On error (the integrator's, or an output that is not finite at the new time) the
    /// simulation is left as it was.
    pub fn advance(&mut self, h: f64) -> Result<(), SimulationError> {
        self.advance_to(self.now.time + h)
    }

    /// Advances to `t_end` (see [`Simulation::advance`]).
    pub fn advance_to(&mut self, t_end: f64) -> Result<(), SimulationError> {
        self.advance_observed(t_end, None)
    }

    /// [`Simulation::advance_to`], telling `observer` the time and state at the end of
    /// every step the integrator takes.
    pub fn advance_observed(
        &mut self,
        t_end: f64,
        observer: Option<&dyn Fn(f64, &State)>,
    ) -> Result<(), SimulationError> {
        let ramp = self.now.inputs;
        let inputs_after = InputRamp { t0: t_end, value: ramp.at(t_end), rate: ramp.rate };
        // Inside the step taken ahead: its interpolant, and nothing to copy.
        if let Some(a) = self.now.ahead.as_ref().filter(|a| observer.is_none() && t_end < a.span.t1) {
            if t_end > self.now.time {
                let y = a.span.at(t_end);
                if !y.iter().all(|x| x.is_finite()) {
                    return Err(SimulationError::NonFiniteOutputs { t: t_end });
                }
                self.now.time = t_end;
                self.now.state = y;
                self.now.inputs = inputs_after;
                self.now.inputs_changed = false;
                return Ok(());
            }
        }
        let mut t = self.now.time;
        let mut y = self.now.state;
        let mut solver = self.now.solver.clone();
        let mut stats = self.now.stats;
        let mut ahead = self.now.ahead.clone();
        let mut span_limit = self.now.span_limit;
        match &mut solver {
            _ if self.bearing.has_spall() => {
                self.integrate_past_spalls(&mut solver, &mut t, &mut y, t_end, &mut stats, observer)?
            }
            Solver::Rosenbrock(r) if observer.is_none() => {
                self.advance_ahead(r, &mut t, &mut y, t_end, &mut stats, &mut ahead, &mut span_limit)?
            }
            _ => {
                let problem = BearingProblem::new(&self.bearing, ramp, &self.cache).observed_by(observer);
                solver.integrate(&problem, &mut t, &mut y, t_end, &mut stats)?
            }
        }
        // Every output is finite when the state, the ball forces and the acceleration
        // are: one contact evaluation, kept for the outputs and for the next step's first
        // stage. Inside a step taken ahead, whose ends were checked when it was taken,
        // the state's being finite: it lies on a cubic between two finite states.
        let inside = ahead.as_ref().is_some_and(|a| a.span.holds(t_end));
        let u = inputs_after.value;
        let finite = y.iter().all(|x| x.is_finite()) && (inside || self.evaluation_at(&y, &u).finite());
        if !finite {
            return Err(SimulationError::NonFiniteOutputs { t: t_end });
        }
        self.now.time = t_end;
        self.now.state = y;
        self.now.solver = solver;
        self.now.stats = stats;
        self.now.ahead = ahead;
        self.now.span_limit = span_limit;
        self.now.inputs = inputs_after;
        self.now.inputs_changed = false;
        Ok(())
    }

    /// Advances to `t_end` with RODAS4P, through a step taken ahead ([`Ahead`]) wherever
    /// the communication step is at most [`LOOK_AHEAD_FRACTION`] of the step the
    /// controller proposes and the inputs did not change at this communication point: the
    /// state at `t_end` is then the step's interpolant, and the step is kept for the
    /// communication points to come. The step also ends where a ball comes into or out
    /// of contact, so no interpolant spans a kink. A step whose interpolant errs by more
    /// than the tolerance at its midpoint, where a cubic Hermite interpolant errs most
    /// ([`StepSpan::midpoint_defect`]), is not used, and `span_limit` shortens the next
    /// ones; a step ahead that fails, or whose end is not finite, is dropped. Where no
    /// step is taken ahead, `t_end` is stepped to as usual.
    #[allow(clippy::too_many_arguments)]
    fn advance_ahead(
        &self,
        solver: &mut Rosenbrock<N_STATES>,
        t: &mut f64,
        y: &mut State,
        t_end: f64,
        stats: &mut Stats,
        ahead: &mut Option<Ahead>,
        span_limit: &mut f64,
    ) -> Result<(), SolverError> {
        let problem = BearingProblem::new(&self.bearing, self.now.inputs, &self.cache);
        // f at the end of the step just passed: the start of the next.
        let mut f_start = None;
        let communication_step = t_end - *t;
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
            // midpoint; the end's shares its contact sweep with the next step's
            // linearization): it pays where it holds more than one communication point, and not
            // where the inputs change at every point (a coupled rotor's forces) and each
            // step ahead would be dropped at the next.
            // Held inputs that jumped here, after the first step (a coupled master's load):
            // the first step may take the jump's transient in one exponential step.
            if self.now.inputs_changed && self.now.inputs.rate == Inputs::default() && solver.proposed_step() > 0.0 {
                return solver.integrate_after_jump(&problem, t, y, t_end, stats);
            }
            if self.now.inputs_changed || communication_step > LOOK_AHEAD_FRACTION * solver.proposed_step() {
                return solver.integrate(&problem, t, y, t_end, stats);
            }
            if t_end - *t >= *span_limit {
                // The limit was set where the solution was hard to interpolate; it eases
                // off while it keeps steps from being taken ahead.
                *span_limit *= SPAN_LIMIT_EASING;
                return solver.integrate(&problem, t, y, t_end, stats);
            }
            let f0 = f_start.take().unwrap_or_else(|| {
                stats.rhs_evaluations += 1;
                problem.rhs(*t, y)
            });
            let (mut after, mut t1, mut y1) = (solver.clone(), *t, *y);
            let end = after.step(&problem, &mut t1, &mut y1, *t + *span_limit, stats).ok().and_then(|()| {
                stats.rhs_evaluations += 1;
                let u = problem.inputs.at(t1);
                let e = problem.evaluation_to_linearize(&y1, &u);
                e.finite().then(|| e.state_derivative(&y1, &u))
            });
            let Some(f1) = end else {
                return solver.integrate(&problem, t, y, t_end, stats);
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
                return solver.integrate(&problem, t, y, t_end, stats);
            }
            // A step the limit did not cut short says nothing against the limit.
            *span_limit = if h < 0.99 * *span_limit { span_limit.max(h * factor) } else { h * factor };
            *ahead = Some(Ahead { span, solver: after });
        }
    }

    /// Integrates to `t_end` one stretch at a time, each ending where a ball reaches an edge
    /// of a spall's window (docs/model.md §3, Spalls): the rectangular profile's jumps and the
    /// half-sine's kinks fall on step boundaries, never inside a step. Within a stretch
    /// the balls over a spall are those at its midpoint, so a stage evaluated at either
    /// end, where θ_s is on the edge itself, sees the stretch's own side.
    fn integrate_past_spalls(
        &self,
        solver: &mut Solver,
        t: &mut f64,
        y: &mut State,
        t_end: f64,
        stats: &mut Stats,
        observer: Option<&dyn Fn(f64, &State)>,
    ) -> Result<(), SolverError> {
        let ramp = self.now.inputs;
        let jumps = self.bearing.params().spall_profile == SpallProfile::Rectangular;
        while *t < t_end {
            let theta = shaft_angle(y);
            let (omega, alpha) = (ramp.at(*t).omega_s, ramp.rate.omega_s);
            let end = stretch_end(&self.bearing, *t, theta, omega, alpha, t_end);
            let half = 0.5 * (end - *t);
            let window = self.bearing.angles(theta + omega * half + 0.5 * alpha * half * half);
            let problem =
                BearingProblem::new(&self.bearing, ramp, &self.cache).with_spall_window(window).observed_by(observer);
            solver.integrate(&problem, t, y, end, stats)?;
            *t = end;
            if jumps && end < t_end {
                // f jumps here: a multistep method must not extrapolate across it.
                solver.inputs_jumped();
            }
        }
        // What the stretches cached holds for their windows, not for the outputs.
        self.cache.forget_spall_window();
        Ok(())
    }

    /// The equations of motion at the current time and state with inputs `u`: what the
    /// outputs are made of, bit for bit [`Bearing::evaluate`]. Its contact sweep is kept
    /// for the first stage of the next step.
    pub fn evaluation(&self, u: &Inputs) -> Evaluation {
        self.evaluation_at(&self.now.state, u)
    }

    /// [`Simulation::evaluation`] at state y, kept for when y becomes the current state.
    fn evaluation_at(&self, y: &State, u: &Inputs) -> Evaluation {
        cached(&self.derived.evaluation, y, u, || {
            BearingProblem::new(&self.bearing, self.now.inputs, &self.cache).evaluation(y, u)
        })
    }

    /// Every output at the current state with inputs `u` (those a master has set, which
    /// may differ from the ones of the last step).
    pub fn outputs_for(&self, u: &Inputs) -> Outputs {
        let y = &self.now.state;
        cached(&self.derived.outputs, y, u, || {
            outputs_from(&self.bearing, y, u, &self.bearing.angles(shaft_angle(y)), &self.evaluation(u))
        })
    }

    /// The outputs at the current time and inputs.
    pub fn outputs(&self) -> Outputs {
        self.outputs_for(&self.now.inputs.at(self.now.time))
    }
}

/// How far off at its midpoint, in the error control's norm, the interpolant of a step
/// taken ahead may be (1: the tolerance; docs/tuning.md).
const INTERPOLATION_TOLERANCE: f64 = 1.0;
/// Steps are taken ahead for communication steps up to this fraction of the step the
/// controller proposes (docs/tuning.md).
const LOOK_AHEAD_FRACTION: f64 = 0.75;
/// How fast the limit on steps taken ahead eases off, per communication step it blocks.
const SPAN_LIMIT_EASING: f64 = 2.0;
/// The step-size controller's safety factor, for the limit on steps taken ahead.
const SAFETY: f64 = 0.9;

/// The shortest stretch of time [`Simulation::integrate_past_spalls`] integrates (s): an
/// edge closer than that to where a stretch starts is the start itself.
const MIN_STRETCH: f64 = 1e-12;

/// Where the stretch that starts at time t (shaft angle θ_s = `theta`, turning at ω_s =
/// `omega` with ω_s' = `alpha`) ends: at the next spall window edge, where ω_s changes
/// sign, or at `t_end`, whichever is first; never closer than [`MIN_STRETCH`] to t or to
/// `t_end`.
fn stretch_end(bearing: &Bearing, t: f64, theta: f64, omega: f64, alpha: f64, t_end: f64) -> f64 {
    if omega == 0.0 && alpha == 0.0 {
        return t_end;
    }
    let forward = if omega != 0.0 { omega > 0.0 } else { alpha > 0.0 };
    // The angle turned after τ, in the direction of turning: b·τ + a·τ².
    let b = omega.abs();
    let a = 0.5 * if forward { alpha } else { -alpha };
    let shortest = MIN_STRETCH.max(4.0 * f64::EPSILON * t.abs());
    let mut end = t_end;
    if a < 0.0 {
        end = end.min(t + b / (-2.0 * a));
    }
    let beyond = b * shortest + a.abs() * shortest * shortest;
    let turn = bearing.next_spall_edge(theta, forward, beyond);
    let discriminant = b * b + 4.0 * a * turn;
    if turn.is_finite() && discriminant >= 0.0 {
        end = end.min(t + 2.0 * turn / (b + discriminant.sqrt()));
    }
    let end = end.max(t + shortest);
    if t_end - end < shortest {
        t_end
    } else {
        end
    }
}

/// The outputs of `bearing` at state y with inputs u.
pub fn outputs_at(bearing: &Bearing, y: &State, u: &Inputs) -> Outputs {
    let angles = bearing.angles(shaft_angle(y));
    outputs_from(bearing, y, u, &angles, &bearing.evaluate(y, u, &angles))
}

/// [`outputs_at`] with the angles of y's θ_s taken and the equations of motion at (y, u)
/// evaluated.
fn outputs_from(bearing: &Bearing, y: &State, u: &Inputs, angles: &Angles, e: &Evaluation) -> Outputs {
    let q = displacement(y);
    let v = velocity(y);
    let theta = shaft_angle(y);
    let summary = bearing.contact_summary(&q, angles);
    Outputs {
        displacement: q,
        velocity: v,
        acceleration: e.acceleration,
        restoring_force: e.restoring_force,
        secant_stiffness: bearing.secant_from(&q, angles, &e.restoring_force, &e.tangent_diagonal),
        tangent_stiffness: e.tangent_diagonal,
        transmitted_force: e.transmitted_force(&v),
        shaft_angle: theta,
        cage_speed: bearing.cage_speed(u.omega_s),
        loaded_balls: summary.loaded_balls,
        max_contact_load: summary.max_load,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// At communication steps of 1e-5 s under a held load, most communication points are
    /// read from steps taken ahead; under a load that changes at every point, none is
    /// taken, and each point is stepped to. Measured: 96 steps for 1000 points held; 6008
    /// changing by 1 N at every point, each change a transient of the fast root.
    #[test]
    fn steps_are_taken_ahead_only_while_the_inputs_are_held() {
        let params = BearingParams { e: 0.02, ..Default::default() };
        let held = Inputs { force: Vector3::new(0.0, 2000.0, 40.0), omega_s: 50.0 };
        let mut sim = Simulation::at_equilibrium(params, held, SolverSettings::default(), 0.0).unwrap();
        let mut run = |from: usize, load: &dyn Fn(usize) -> Inputs| {
            let before = sim.stats().accepted_steps;
            for i in from..from + 1000 {
                sim.set_inputs(load(i), Inputs::default());
                sim.advance_to(i as f64 * 1e-5).unwrap();
            }
            (sim.stats().accepted_steps - before, sim.snapshot().ahead.is_some())
        };
        run(1, &|_| held);
        let (steps_held, _) = run(1001, &|_| held);
        let changing = |i: usize| Inputs { force: Vector3::new(0.0, 2000.0 + (i % 2) as f64, 40.0), ..held };
        let (steps_changing, ahead) = run(2001, &changing);
        println!("{steps_held} steps held, {steps_changing} changing");
        assert!(steps_held < 200, "{steps_held} steps for 1000 points under a held load");
        assert!(steps_changing >= 1000 && !ahead, "{steps_changing} steps for 1000 points, a step ahead kept: {ahead}");
    }
}
