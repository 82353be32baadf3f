//! Stiffly accurate, L-stable Rosenbrock methods with an embedded estimate and
//! step-size control; the FMU's default integrator is RODAS4P (Steinebach 1995:
//! order 4, embedded order 3, six stages).
//!
//! Why this family: the default bearing (σ = 0.0025 s) has a fast root near
//! −2·10^5 1/s, so any explicit method is held to h ≈ 1e-5 s by stability,
//! while the response it must follow (ball passage, waviness lines) is slow.
//! An L-stable linearly implicit method steps over the fast root at the cost of
//! one 7×7 LU per step and no Newton iteration; stiff accuracy keeps the error
//! estimate honest when the fast modes are excited (contact onset). In the
//! lightly damped regime the same method runs accuracy-limited at order 4.
//!
//! Why RODAS4P rather than Hairer & Wanner's RODAS4 (same stages, same cost per
//! step): in the overdamped bearing the acceleration output is a small residual
//! of large forces, M·a = F − F_b − C·q', so it sees the error of the fast
//! components, C/M times over. That is the error of the Prothero–Robinson problem
//! y' = λ(y − φ(t)) + φ'(t) with hλ → −∞, where RODAS4 drops to order 1 and
//! RODAS4P keeps order 3 (the test `rodas4p_keeps_its_order_on_the_prothero_robinson_problem`
//! shows both). On the stiff benchmark cases RODAS4P needs fewer steps for the same
//! worst acceleration error (docs/tuning.md).
//!
//! Each step is formed as (J, ∂f/∂t and f(t, y) from one linearization)
//!   (I/(hγ) − J)·k_i = f(t + α_i h, y + Σ a_ij k_j) + Σ (c_ij/h)·k_j + h·γ_i·∂f/∂t,
//!   y_new = y + Σ m_i k_i, error = k_s (Hairer & Wanner's transformed form, in
//! which the last two stages of a RODAS-type method are y_new itself).
//! A step the problem reports a switch inside (a ball coming into or out of
//! contact) is retried to end just past it: an embedded error estimate assumes a
//! smooth solution over the step, and across a contact it can miss the error by
//! orders of magnitude (docs/tuning.md).

use nalgebra::Const;

use super::exponential::{balanced, exprb43_step, row_norm};
use super::{
    Factorizable, Integrator, Linearization, Matrix, OdeProblem, RestoreError, ShiftedJacobian, Sink, SolverError,
    Source, Stats, SwitchLanding, Vector, MAX_STEPS_PER_CALL, MIN_STEP,
};

/// The coefficients of an s-stage Rosenbrock method in transformed form.
pub struct Tableau<const S: usize> {
    /// γ_ii, the same on every stage.
    pub gamma: f64,
    /// Where stage i evaluates f: t + α_i·h.
    pub alpha: [f64; S],
    /// γ_i = Σ_j γ_ij, the weight of ∂f/∂t in stage i.
    pub gamma_i: [f64; S],
    /// a_ij and c_ij, strictly lower triangular.
    pub a: [[f64; S]; S],
    pub c: [[f64; S]; S],
    /// y_new = y + Σ m_i·k_i; the error estimate is k_s.
    pub m: [f64; S],
}

/// A six-stage RODAS-type tableau from its free coefficients: a_ij for stages 2–5,
/// c_ij for stages 2–6, α_2..α_4 and γ_1..γ_4. Stage 6 is stage 5 plus k_5 (stiff
/// accuracy), both at t + h, and y_new is stage 6 plus k_6.
const fn rodas_type(gamma: f64, a: [[f64; 4]; 4], c: [[f64; 5]; 5], alpha: [f64; 3], gamma_i: [f64; 4]) -> Tableau<6> {
    let mut aa = [[0.0; 6]; 6];
    let mut cc = [[0.0; 6]; 6];
    let mut i = 0;
    while i < 5 {
        let mut j = 0;
        while j < 5 {
            if i < 4 && j < 4 {
                aa[i + 1][j] = a[i][j];
            }
            cc[i + 1][j] = c[i][j];
            j += 1;
        }
        i += 1;
    }
    let last = a[3];
    let mut j = 0;
    while j < 4 {
        aa[5][j] = last[j];
        j += 1;
    }
    aa[5][4] = 1.0;
    Tableau {
        gamma,
        alpha: [0.0, alpha[0], alpha[1], alpha[2], 1.0, 1.0],
        gamma_i: [gamma_i[0], gamma_i[1], gamma_i[2], gamma_i[3], 0.0, 0.0],
        a: aa,
        c: cc,
        m: [last[0], last[1], last[2], last[3], 1.0, 1.0],
    }
}

/// RODAS4P: G. Steinebach, "Order-reduction of ROW-methods for DAEs and method of
/// lines applications", Preprint 1741, TH Darmstadt (1995); coefficients in the
/// transformed form as published with Hairer & Wanner's RODAS conventions.
pub const RODAS4P: Tableau<6> = rodas_type(
    0.25,
    [
        [3.0, 0.0, 0.0, 0.0],
        [1.831036793486759, 0.4955183967433795, 0.0, 0.0],
        [2.304376582692669, -0.05249275245743001, -1.176798761832782, 0.0],
        [-7.170454962423024, -4.741636671481785, -16.31002631330971, -1.062004044111401],
    ],
    [
        [-12.0, 0.0, 0.0, 0.0, 0.0],
        [-8.791795173947035, -2.207865586973518, 0.0, 0.0, 0.0],
        [10.81793056857153, 6.780270611428266, 19.53485944642410, 0.0, 0.0],
        [34.19095006749676, 15.49671153725963, 54.74760875964130, 14.16005392148534, 0.0],
        [34.62605830930532, 15.30084976114473, 56.99955578662667, 18.40807009793095, -5.714285714285717],
    ],
    [0.75, 0.21, 0.63],
    [0.25, -0.5, -0.023504, -0.0362],
);

/// RODAS4 (Hairer & Wanner, Solving ODEs II, §IV.7), the method this crate used
/// before RODAS4P; kept for the test that shows why it was replaced.
#[cfg(test)]
pub const RODAS4: Tableau<6> = rodas_type(
    0.25,
    [
        [1.544, 0.0, 0.0, 0.0],
        [0.9466785280815826, 0.2557011698983284, 0.0, 0.0],
        [3.314825187068521, 2.896124015972201, 0.9986419139977817, 0.0],
        [1.221224509226641, 6.019134481288629, 12.53708332932087, -0.6878860361058950],
    ],
    [
        [-5.6688, 0.0, 0.0, 0.0, 0.0],
        [-2.430093356833875, -0.2063599157091915, 0.0, 0.0, 0.0],
        [-0.1073529058151375, -9.594562251023355, -20.47028614809616, 0.0, 0.0],
        [7.496443313967647, -10.24680431464352, -33.99990352819905, 11.70890893206160, 0.0],
        [8.083246795921522, -7.981132988064893, -31.52159432874371, 16.31930543123136, -6.058818238834054],
    ],
    [0.386, 0.21, 0.63],
    [0.25, -0.1043, 0.1035, -0.3620000000000023e-01],
);

/// A Rosenbrock-W method as published, in untransformed form:
///   (I − h·γ·J)·k_i = h·f(t + α_i·h, y + Σ_j α_ij·k_j) + h·J·Σ_{j<i} γ_ij·k_j + h²·γ_i·∂f/∂t,
///   y_new = y + Σ b_i·k_i, embedded ŷ = y + Σ b̂_i·k_i,
/// with α_i = Σ_j α_ij and γ_i = γ + Σ_j γ_ij.
pub struct WMethod<const S: usize> {
    pub gamma: f64,
    /// α_ij and γ_ij, strictly lower triangular.
    pub alpha: [[f64; S]; S],
    pub gamma_ij: [[f64; S]; S],
    pub b: [f64; S],
    pub b_hat: [f64; S],
}

/// A W-method in the transformed form [`Rosenbrock::attempt`] steps with, and the
/// weights of its error estimate y_new − ŷ = Σ error_i·k_i.
pub struct Transformed<const S: usize> {
    pub tableau: Tableau<S>,
    pub error: [f64; S],
}

impl<const S: usize> WMethod<S> {
    /// Hairer & Wanner's transformation (Solving ODEs II, §IV.7): with Γ = (γ_ij) + γ·I
    /// and G = Γ⁻¹, a = (α_ij)·G, c = I/γ − G, m = b·G, error = (b − b̂)·G.
    pub const fn transformed(&self) -> Transformed<S> {
        // G by forward substitution: Γ is lower triangular with γ on its diagonal.
        let mut g = [[0.0; S]; S];
        let mut i = 0;
        while i < S {
            g[i][i] = 1.0 / self.gamma;
            let mut j = 0;
            while j < i {
                let mut sum = 0.0;
                let mut k = j;
                while k < i {
                    sum += self.gamma_ij[i][k] * g[k][j];
                    k += 1;
                }
                g[i][j] = -sum / self.gamma;
                j += 1;
            }
            i += 1;
        }
        let mut t = Tableau {
            gamma: self.gamma,
            alpha: [0.0; S],
            gamma_i: [0.0; S],
            a: [[0.0; S]; S],
            c: [[0.0; S]; S],
            m: [0.0; S],
        };
        let mut error = [0.0; S];
        let mut i = 0;
        while i < S {
            t.gamma_i[i] = self.gamma;
            let mut j = 0;
            while j < S {
                t.alpha[i] += self.alpha[i][j];
                t.gamma_i[i] += self.gamma_ij[i][j];
                let mut k = 0;
                while k < S {
                    t.a[i][j] += self.alpha[i][k] * g[k][j];
                    k += 1;
                }
                t.c[i][j] = if i == j { 1.0 / self.gamma } else { 0.0 } - g[i][j];
                t.m[i] += self.b[j] * g[j][i];
                error[i] += (self.b[j] - self.b_hat[j]) * g[j][i];
                j += 1;
            }
            i += 1;
        }
        Transformed { tableau: t, error }
    }
}

/// ROS34PW2: J. Rang and L. Angermann, "New Rosenbrock W-methods of order 3 for partial
/// differential algebraic equations of index 1", BIT 45 (2005) 761–787. Four stages,
/// order 3 (embedded 2) for any matrix in place of J, stiffly accurate, L-stable.
///
/// Why a W-method beside RODAS4P: at a communication step shorter than the step the
/// controller wants, the step is bounded by the master, not by accuracy. There a W-step
/// reuses the linearization of the last RODAS4P step (a W-method keeps its order with
/// any Jacobian), and its first stage is the contact sweep that evaluated the outputs of
/// the last communication point: three new sweeps instead of five and a Jacobian. It is
/// accepted only within the same tolerance; otherwise the RODAS4P step is taken.
pub const ROS34PW2: Transformed<4> = ROS34PW2_PUBLISHED.transformed();

/// ROS34PW2's coefficients as Rang & Angermann publish them (see [`ROS34PW2`]).
pub const ROS34PW2_PUBLISHED: WMethod<4> = WMethod {
    gamma: 4.3586652150845900e-1,
    alpha: [
        [0.0, 0.0, 0.0, 0.0],
        [8.7173304301691801e-1, 0.0, 0.0, 0.0],
        [8.4457060015369423e-1, -1.1299064236484185e-1, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0],
    ],
    gamma_ij: [
        [0.0, 0.0, 0.0, 0.0],
        [-8.7173304301691801e-1, 0.0, 0.0, 0.0],
        [-9.0338057013044082e-1, 5.4180672388095326e-2, 0.0, 0.0],
        [2.4212380706095346e-1, -1.2232505839045147, 5.4526025533510214e-1, 0.0],
    ],
    b: [2.4212380706095346e-1, -1.2232505839045147, 1.5452602553351020, 4.3586652150845900e-1],
    b_hat: [3.7810903145819369e-1, -9.6042292212423178e-2, 0.5, 2.1793326075422950e-1],
};

/// The error norm a W-step must stay within, as a fraction of the tolerance. Its own
/// estimate is of order 2 and the acceleration output, a small residual of large forces
/// in the stiff regime, sees more of its error than the estimate does (docs/tuning.md).
const W_STEP_MAX_ERROR: f64 = 0.2;
/// The largest error an EXPRB43 step over a jump of the inputs may leave one step later
/// ([`Rosenbrock::integrate_after_jump`]), as a fraction of the tolerance (docs/tuning.md).
const JUMP_STEP_MAX_ERROR: f64 = 1.0;
/// The largest ∞-norm of h·J (in the error weights' units) at which that step is tried:
/// beyond, the interval is too long for the linearization to hold across it, and the
/// step's matrix functions cost as much as the Rosenbrock steps it would save.
const JUMP_STEP_MAX_NORM: f64 = 100.0;

/// The most W-step chances passed up after a run of rejected ones.
const MAX_W_BACKOFF: u32 = 64;

const SAFETY: f64 = 0.9;

/// How much larger than its embedded estimate the error of a step holding the start of a
/// term is taken to be. On such a step the stages at t + h see the new term while the
/// Jacobian and the first stages do not, and both embedded solutions err alike, so the
/// estimate understates the error (docs/tuning.md).
const ONSET_ERROR_FACTOR: f64 = 4.0;

/// x^(1/4) for the step-size factors: two square roots, cheaper than `powf`.
fn quartic_root(x: f64) -> f64 {
    x.sqrt().sqrt()
}
const MIN_FACTOR: f64 = 0.2;
const MAX_FACTOR: f64 = 6.0;

/// RODAS4P with error-per-step control in a weighted RMS norm.
#[derive(Clone, Debug, PartialEq)]
pub struct Rosenbrock<const N: usize> {
    /// Relative tolerance.
    rtol: f64,
    /// Absolute tolerance per state component.
    atol: Vector<N>,
    /// Largest step (s).
    max_step: f64,
    /// The step the controller proposes next; 0 before the first step.
    next_step: f64,
    /// Size and error norm of the last accepted step (Gustafsson's predictive controller);
    /// 0 before the first one.
    accepted_step: f64,
    accepted_error: f64,
    /// ∂f/∂y and ∂f/∂t of the last RODAS4P step, for the W-steps; `None` before the first.
    kept: Option<KeptLinearization<N>>,
    /// W-step chances still to pass up, and how many to pass up after the next rejection.
    w_wait: u32,
    w_backoff: u32,
}

/// The part of a linearization a W-step reuses.
#[derive(Clone, Copy, Debug, PartialEq)]
struct KeptLinearization<const N: usize> {
    dfdy: Matrix<N>,
    dfdt: Vector<N>,
}

impl<const N: usize> Rosenbrock<N> {
    /// Tolerance `rtol`, and absolute tolerance `rtol·nominal` per component.
    pub fn new(rtol: f64, nominal: Vector<N>) -> Self {
        Self {
            rtol,
            atol: nominal * rtol,
            max_step: f64::INFINITY,
            next_step: 0.0,
            accepted_step: 0.0,
            accepted_error: 0.0,
            kept: None,
            w_wait: 0,
            w_backoff: 0,
        }
    }

    /// The same integrator, with steps no longer than `max_step` (s).
    pub fn with_max_step(self, max_step: f64) -> Self {
        Self { max_step, ..self }
    }

    /// Writes everything the integrator carries from one call to the next.
    pub fn save(&self, out: &mut dyn Sink) {
        out.number(self.rtol);
        out.numbers(self.atol.as_slice());
        for x in [self.max_step, self.next_step, self.accepted_step, self.accepted_error] {
            out.number(x);
        }
        match &self.kept {
            None => out.count(0),
            Some(kept) => {
                out.count(1);
                out.numbers(kept.dfdy.as_slice());
                out.numbers(kept.dfdt.as_slice());
            }
        }
        out.count(self.w_wait as u64);
        out.count(self.w_backoff as u64);
    }

    /// Reads what [`Rosenbrock::save`] wrote.
    pub fn restore(from: &mut dyn Source) -> Result<Self, RestoreError> {
        let count = |from: &mut dyn Source| {
            u32::try_from(from.count()?).map_err(|_| "a W-step count of the saved integrator is out of range")
        };
        Ok(Self {
            rtol: from.number()?,
            atol: super::read_vector(from)?,
            max_step: from.number()?,
            next_step: from.number()?,
            accepted_step: from.number()?,
            accepted_error: from.number()?,
            kept: match super::read_flag(from)? {
                false => None,
                true => Some(KeptLinearization { dfdy: super::read_matrix(from)?, dfdt: super::read_vector(from)? }),
            },
            w_wait: count(from)?,
            w_backoff: count(from)?,
        })
    }

    /// The error `err` of a step from y to y_new in the weighted RMS norm of the error
    /// control: 1 is the tolerance.
    pub fn error_norm(&self, y: &Vector<N>, y_new: &Vector<N>, err: &Vector<N>) -> f64 {
        let mut sum = 0.0;
        for i in 0..N {
            let w = self.atol[i] + self.rtol * y[i].abs().max(y_new[i].abs());
            let e = err[i] / w;
            sum += e * e;
        }
        (sum / N as f64).sqrt()
    }

    /// One attempted step of size h from (t, y), linearized at (t, y): the new state
    /// and the error estimate.
    fn attempt<P: OdeProblem<N>, const S: usize>(
        tableau: &Tableau<S>,
        problem: &P,
        t: f64,
        y: &Vector<N>,
        h: f64,
        lin: &Linearization<N>,
        stats: &mut Stats,
    ) -> Option<(Vector<N>, [Vector<N>; S])>
    where
        Const<N>: Factorizable,
    {
        let w = ShiftedJacobian::new(1.0 / (h * tableau.gamma), &lin.dfdy, problem.jacobian_shape());
        let mut k = [Vector::<N>::zeros(); S];
        let inv_h = 1.0 / h;
        for i in 0..S {
            let mut yi = *y;
            let mut rhs_extra = Vector::<N>::zeros();
            for j in 0..i {
                yi += tableau.a[i][j] * k[j];
                rhs_extra += (tableau.c[i][j] * inv_h) * k[j];
            }
            // The first stage is at (t, y) itself, which the linearization has evaluated.
            let fi = if i == 0 {
                lin.f
            } else {
                stats.rhs_evaluations += 1;
                problem.rhs(t + tableau.alpha[i] * h, &yi)
            };
            let rhs = fi + rhs_extra + (h * tableau.gamma_i[i]) * lin.dfdt;
            k[i] = w.solve(&rhs)?;
        }
        let mut y_new = *y;
        for i in 0..S {
            y_new += tableau.m[i] * k[i];
        }
        Some((y_new, k))
    }

    /// A W-step (see [`ROS34PW2`]) of size h from (t, y) with the kept linearization:
    /// the new state and its error norm as a fraction of [`W_STEP_MAX_ERROR`] if the step
    /// is finite, within the tolerance and free of switches, `None` (counted as rejected)
    /// if not.
    fn w_step<P: OdeProblem<N>>(
        &self,
        problem: &P,
        t: f64,
        y: &Vector<N>,
        h: f64,
        stats: &mut Stats,
    ) -> Option<(Vector<N>, f64)>
    where
        Const<N>: Factorizable,
    {
        let kept = self.kept.as_ref()?;
        stats.rhs_evaluations += 1;
        let lin = Linearization { f: problem.rhs(t, y), dfdy: kept.dfdy, dfdt: kept.dfdt };
        let accepted = Self::attempt(&ROS34PW2.tableau, problem, t, y, h, &lin, stats).and_then(|(y_new, k)| {
            let mut err = Vector::<N>::zeros();
            for (e, k) in ROS34PW2.error.iter().zip(k) {
                err += *e * k;
            }
            let norm = self.error_norm(y, &y_new, &err) / W_STEP_MAX_ERROR;
            (norm <= 1.0 && y_new.iter().all(|v| v.is_finite()) && problem.first_switch(t, y, t + h, &y_new).is_none())
                .then_some((y_new, norm))
        });
        if accepted.is_none() {
            stats.rejected_steps += 1;
        }
        accepted
    }
}

impl<const N: usize> Rosenbrock<N>
where
    Const<N>: Factorizable,
{
    /// [`Integrator::integrate`] over an interval that starts with a jump of the inputs
    /// (a coupled master's held load). Where no W-step is taken, the interval is stiff and
    /// the controller plans two steps or more to `t_end`, the first step is tried as one
    /// EXPRB43 step to `t_end` ([`super::exponential`]), which takes the jump's stiff
    /// transient exactly where the problem is nearly linear; RODAS4P resolves it in many
    /// short steps. It is taken where the error it leaves one step later, e^(hJ)·e, is
    /// within [`JUMP_STEP_MAX_ERROR`] of the tolerance, it crosses no switch and it is
    /// finite; otherwise RODAS4P starts from its linearization. The plan is left as it was.
    pub fn integrate_after_jump<P: OdeProblem<N>>(
        &mut self,
        problem: &P,
        t: &mut f64,
        y: &mut Vector<N>,
        t_end: f64,
        stats: &mut Stats,
    ) -> Result<(), SolverError> {
        self.advance(problem, t, y, t_end, stats, false, true)
    }

    /// The state at `t_end` after the EXPRB43 step of [`Rosenbrock::integrate_after_jump`],
    /// if it is taken; one tried and not taken counts as rejected.
    #[allow(clippy::too_many_arguments)]
    fn jump_step<P: OdeProblem<N>>(
        &self,
        problem: &P,
        t: f64,
        y: &Vector<N>,
        t_end: f64,
        planned: f64,
        lin: &Linearization<N>,
        stats: &mut Stats,
    ) -> Option<Vector<N>> {
        // Tried where the controller plans two steps or more to t_end (one RODAS4P step is
        // cheaper), where the interval is stiff, longer than the fastest decay time 1/|J_ii|
        // (there the jump's transient costs RODAS4P many steps), and not so long that the
        // linearization cannot hold across it.
        let h = t_end - t;
        let fastest = (0..N).map(|i| lin.dfdy[(i, i)].abs()).fold(0.0, f64::max);
        if 2.0 * planned > h || h * fastest < 1.0 {
            return None;
        }
        let b = balanced(&lin.dfdy, h, &self.atol);
        if row_norm(&b) > JUMP_STEP_MAX_NORM {
            return None;
        }
        let taken = exprb43_step(problem, t, y, h, lin, b, &self.atol, stats).filter(|s| {
            self.error_norm(y, &s.y, &s.error_one_step_later) <= JUMP_STEP_MAX_ERROR
                && problem.first_switch(t, y, t_end, &s.y).is_none()
        });
        if taken.is_none() {
            stats.rejected_steps += 1;
        }
        taken.map(|s| s.y)
    }

    /// The step the controller would take next (s), within the largest step; 0 before
    /// the first step, when it has no estimate yet.
    pub fn proposed_step(&self) -> f64 {
        self.next_step.min(self.max_step)
    }

    /// One accepted step from t of the size the controller chooses, never past `t_max`
    /// (retries of rejected attempts included): where the caller, not a communication
    /// point, decides how far to go (see [`crate::solver::StepSpan`]).
    pub fn step<P: OdeProblem<N>>(
        &mut self,
        problem: &P,
        t: &mut f64,
        y: &mut Vector<N>,
        t_max: f64,
        stats: &mut Stats,
    ) -> Result<(), SolverError> {
        self.advance(problem, t, y, t_max, stats, true, false)
    }

    /// Steps to `t_end`, or, with `one_step`, until the first accepted step; with
    /// `after_jump`, the first step as [`Rosenbrock::integrate_after_jump`] says.
    #[allow(clippy::too_many_arguments)]
    fn advance<P: OdeProblem<N>>(
        &mut self,
        problem: &P,
        t: &mut f64,
        y: &mut Vector<N>,
        t_end: f64,
        stats: &mut Stats,
        one_step: bool,
        after_jump: bool,
    ) -> Result<(), SolverError> {
        let mut jump_pending = after_jump;
        if self.next_step <= 0.0 || !self.next_step.is_finite() {
            self.next_step = 1e-6;
        }
        let mut steps = 0u64;
        let mut rejected_before = false;
        // A retry of a rejected step (error, switch inside, not finite): its shorter step
        // must not be stretched back to t_end, or the same step is tried again.
        let mut retrying = false;
        let mut landing = SwitchLanding::default();
        let mut linearization: Option<Linearization<N>> = None;
        while *t < t_end {
            let remaining = t_end - *t;
            let planned = self.next_step.min(self.max_step);
            // Stretch by up to 10 % to land on t_end instead of leaving a sliver, unless
            // the step was just shortened on purpose.
            let stretch = if retrying { 1.0 } else { 1.1 };
            let h = if planned * stretch >= remaining { remaining } else { planned };
            if h < MIN_STEP {
                return Err(SolverError::StepSizeUnderflow { t: *t, h });
            }
            if steps >= MAX_STEPS_PER_CALL {
                return Err(SolverError::TooManySteps { t: *t, steps });
            }
            steps += 1;
            // A step cut short by t_end, not by the controller: try the cheaper W-step first.
            // Each rejection doubles the chances passed up before the next try (up to
            // MAX_W_BACKOFF), so that where W-steps fail they cost little.
            if h == remaining && !retrying && linearization.is_none() && self.kept.is_some() {
                if self.w_wait > 0 {
                    self.w_wait -= 1;
                } else if let Some((y_new, norm)) = self.w_step(problem, *t, y, h, stats) {
                    self.w_backoff = 0;
                    // Cut short by t_end, it says nothing against the planned size; its
                    // error may say that a larger one will do (after a step that landed on
                    // a switch, the plan is that short step's).
                    let factor = (SAFETY / quartic_root(norm.max(1e-10))).min(MAX_FACTOR);
                    self.next_step = self.next_step.max(h * factor);
                    *y = y_new;
                    *t = t_end;
                    stats.accepted_steps += 1;
                    problem.step_accepted(*t, y);
                    if one_step {
                        break;
                    }
                    continue;
                } else {
                    self.w_backoff = (2 * self.w_backoff).clamp(1, MAX_W_BACKOFF);
                    self.w_wait = self.w_backoff;
                }
            }
            // One linearization per step, kept for the retries of a rejected one; it
            // includes f(t, y), counted as a right-hand-side evaluation.
            let lin = linearization.get_or_insert_with(|| {
                stats.jacobian_evaluations += 1;
                stats.rhs_evaluations += 1;
                problem.linearize(*t, y)
            });
            self.kept = Some(KeptLinearization { dfdy: lin.dfdy, dfdt: lin.dfdt });
            // Here no W-step was taken (where one is, it is the cheaper step).
            if std::mem::take(&mut jump_pending) {
                if let Some(y_new) = self.jump_step(problem, *t, y, t_end, planned, lin, stats) {
                    (*t, *y) = (t_end, y_new);
                    stats.accepted_steps += 1;
                    problem.step_accepted(*t, y);
                    if one_step {
                        break;
                    }
                    continue;
                }
            }
            let outcome = Self::attempt(&RODAS4P, problem, *t, y, h, lin, stats)
                .map(|(y_new, k)| (y_new, self.error_norm(y, &y_new, &k[5])));
            let (y_new, norm) = match outcome {
                Some((y_new, norm)) if norm.is_finite() && y_new.iter().all(|v| v.is_finite()) => (y_new, norm),
                // A singular matrix or a state that is not finite: try a much shorter step.
                _ => {
                    stats.rejected_steps += 1;
                    retrying = true;
                    self.next_step = 0.1 * h;
                    continue;
                }
            };
            // A kink inside the step: end the step just past it instead, whatever the error
            // estimate says (across a kink it means nothing, and a step shrunk by the
            // controller would fall short of the kink and approach it in many steps).
            let switch = problem.first_switch(*t, y, *t + h, &y_new);
            if let Some(factor) = landing.shorten(switch) {
                stats.rejected_steps += 1;
                retrying = true;
                self.next_step = factor * h;
                continue;
            }
            // A step that holds the start of a term (it ends just past a ball coming into
            // contact) is judged on a larger error than its estimate: see ONSET_ERROR_FACTOR.
            let norm = if switch.is_some_and(|s| s.starts) { norm * ONSET_ERROR_FACTOR } else { norm };
            // Step-size control of Hairer & Wanner's RODAS: the classical factor, and after
            // an accepted step Gustafsson's predictive factor when that is smaller; no
            // growth right after a rejection.
            let classical = SAFETY / quartic_root(norm.max(1e-10));
            if norm <= 1.0 {
                let mut factor = classical;
                if self.accepted_step > 0.0 {
                    let predictive = SAFETY
                        * (h / self.accepted_step)
                        * quartic_root(self.accepted_error / norm.max(1e-10) / norm.max(1e-10));
                    factor = factor.min(predictive);
                }
                factor = factor.clamp(MIN_FACTOR, MAX_FACTOR);
                if rejected_before {
                    factor = factor.min(1.0);
                }
                self.accepted_step = h;
                self.accepted_error = norm.max(1e-2);
                rejected_before = false;
                retrying = false;
                *y = y_new;
                *t = if h == remaining { t_end } else { *t + h };
                stats.accepted_steps += 1;
                problem.step_accepted(*t, y);
                linearization = None;
                // A step cut short to land on t_end says nothing against the planned size.
                self.next_step = if h < planned { planned.max(h * factor) } else { h * factor };
                if one_step {
                    break;
                }
            } else {
                stats.rejected_steps += 1;
                retrying = true;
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

impl<const N: usize> Integrator<N> for Rosenbrock<N>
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
        self.advance(problem, t, y, t_end, stats, false, false)
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_problems::*;
    use super::super::{Switch, SWITCH_TAIL};
    use super::*;

    #[test]
    fn error_falls_with_tolerance_on_a_stiff_problem() {
        check_stiff_integrator(|tol| Rosenbrock::new(tol, State::repeat(1.0)));
    }

    /// Error at t = 0.4 of `tableau` in fixed steps h on `problem`, component 0,
    /// against `exact`.
    fn fixed_step_error<P: OdeProblem<7>, const S: usize>(
        tableau: &Tableau<S>,
        problem: &P,
        y0: State,
        h: f64,
        exact: f64,
    ) -> f64 {
        let mut y = y0;
        let mut stats = Stats::default();
        let n = (0.4 / h).round() as usize;
        for i in 0..n {
            let t = i as f64 * h;
            let lin = problem.linearize(t, &y);
            y = Rosenbrock::attempt(tableau, problem, t, &y, h, &lin, &mut stats).unwrap().0;
        }
        (y[0] - exact).abs()
    }

    /// Observed order from the errors at h and h/2.
    fn observed_order(e_h: f64, e_half: f64) -> f64 {
        (e_h / e_half).log2()
    }

    #[test]
    fn rodas4p_has_order_four_on_a_smooth_problem() {
        let o = Oscillator { omega: 20.0, zeta: 0.1, stiff_rate: 5.0 };
        let mut y0 = State::zeros();
        y0[0] = 1.0;
        let exact = exact_position(&o, 0.4);
        let e1 = fixed_step_error(&RODAS4P, &o, y0, 0.02, exact);
        let e2 = fixed_step_error(&RODAS4P, &o, y0, 0.01, exact);
        let e3 = fixed_step_error(&RODAS4P, &o, y0, 0.005, exact);
        for p in [observed_order(e1, e2), observed_order(e2, e3)] {
            assert!((3.6..4.6).contains(&p), "order {p} ({e1:e}, {e2:e}, {e3:e})");
        }
    }

    /// A problem whose linearization reports ∂f/∂y scaled by `scale`: the inexact
    /// Jacobian a W-step steps with.
    struct WrongJacobian<'a, P> {
        problem: &'a P,
        scale: f64,
    }

    impl<P: OdeProblem<7>> OdeProblem<7> for WrongJacobian<'_, P> {
        fn rhs(&self, t: f64, y: &State) -> State {
            self.problem.rhs(t, y)
        }
        fn linearize(&self, t: f64, y: &State) -> Linearization<7> {
            let lin = self.problem.linearize(t, y);
            Linearization { dfdy: lin.dfdy * self.scale, ..lin }
        }
    }

    #[test]
    fn ros34pw2_has_order_three_with_the_exact_jacobian_and_with_a_wrong_one() {
        // Measured orders: 3.17 and 3.13 with the exact Jacobian, 3.15 and 3.10 with 0.7 of it.
        let o = Oscillator { omega: 20.0, zeta: 0.1, stiff_rate: 5.0 };
        let mut y0 = State::zeros();
        y0[0] = 1.0;
        let exact = exact_position(&o, 0.4);
        for scale in [1.0, 0.7] {
            let p = WrongJacobian { problem: &o, scale };
            let e: Vec<f64> =
                [0.02, 0.01, 0.005].iter().map(|&h| fixed_step_error(&ROS34PW2.tableau, &p, y0, h, exact)).collect();
            for order in [observed_order(e[0], e[1]), observed_order(e[1], e[2])] {
                println!("scale {scale}: order {order:.2}");
                assert!((2.7..3.5).contains(&order), "scale {scale}: order {order} ({e:?})");
            }
        }
    }

    #[test]
    fn the_transformation_keeps_the_published_method() {
        // The transformed stages reproduce the published y_new = y + Σ b_i·k_i and the
        // embedded one on y' = λy, where each stage is a number: with z = hλ,
        // (1 − γz)·k_i = z·(1 + Σ α_ij k_j) + z·Σ γ_ij k_j.
        let w = &ROS34PW2_PUBLISHED;
        for z in [-0.3, -7.0, 0.2] {
            let mut k = [0.0; 4];
            for i in 0..4 {
                let (mut a, mut g) = (1.0, 0.0);
                for j in 0..i {
                    a += w.alpha[i][j] * k[j];
                    g += w.gamma_ij[i][j] * k[j];
                }
                k[i] = z * (a + g) / (1.0 - w.gamma * z);
            }
            let published: f64 = 1.0 + (0..4).map(|i| w.b[i] * k[i]).sum::<f64>();
            let published_error: f64 = (0..4).map(|i| (w.b[i] - w.b_hat[i]) * k[i]).sum();
            let (transformed, transformed_error) = transformed_step(&ROS34PW2, z);
            assert!((published - transformed).abs() < 1e-14, "z = {z}: {published} vs {transformed}");
            assert!((published_error - transformed_error).abs() < 1e-14, "z = {z}");
        }
        // Stiffly accurate and L-stable: R(z) → 0 as z → −∞.
        assert!(transformed_step(&ROS34PW2, -1e12).0.abs() < 1e-9);
    }

    /// One step of a transformed method on y' = λy from y = 1 with hλ = z: y_new (the
    /// stability function R(z)) and the error estimate.
    fn transformed_step(t: &Transformed<4>, z: f64) -> (f64, f64) {
        let mut u = [0.0; 4];
        for i in 0..4 {
            let (mut a, mut c) = (1.0, 0.0);
            for j in 0..i {
                a += t.tableau.a[i][j] * u[j];
                c += t.tableau.c[i][j] * u[j];
            }
            u[i] = (z * a + c) / (1.0 / t.tableau.gamma - z);
        }
        (1.0 + (0..4).map(|i| t.tableau.m[i] * u[i]).sum::<f64>(), (0..4).map(|i| t.error[i] * u[i]).sum())
    }

    /// An overdamped oscillator, x'' = F − c·x' − k·x, under a held force that jumps at every
    /// communication point (components 0 and 3; 6 is the clock), as a coupled bearing is.
    struct HeldForce {
        k: f64,
        c: f64,
        force: std::cell::Cell<f64>,
    }

    impl OdeProblem<7> for HeldForce {
        fn rhs(&self, _t: f64, y: &State) -> State {
            let mut d = State::zeros();
            d[0] = y[3];
            d[3] = self.force.get() - self.c * y[3] - self.k * y[0];
            d[6] = 1.0;
            d
        }
        fn linearize(&self, t: f64, y: &State) -> Linearization<7> {
            let mut j = Matrix::<7>::zeros();
            j[(0, 3)] = 1.0;
            j[(3, 0)] = -self.k;
            j[(3, 3)] = -self.c;
            Linearization { f: self.rhs(t, y), dfdy: j, dfdt: State::zeros() }
        }
    }

    /// 20 ms of that at 1e-5 s communication steps, the force 100·sin(2π·100 Hz·t) held
    /// over each; every step after the first through `integrate_after_jump` if `jumps`.
    /// The final state and the accepted steps.
    fn held_force_run(tolerance: f64, jumps: bool) -> (State, u64) {
        // The bearing's stiff regime: k = (2π·1.5 kHz)², c/k = σ = 2.5 ms.
        let k = (2.0 * std::f64::consts::PI * 1500.0f64).powi(2);
        let p = HeldForce { k, c: 0.0025 * k, force: std::cell::Cell::new(0.0) };
        let mut nominal = State::from_element(1.0);
        (nominal[0], nominal[3]) = (1e-6, 4e-4);
        let mut solver = Rosenbrock::new(tolerance, nominal);
        let (mut t, mut y, mut stats) = (0.0, State::zeros(), Stats::default());
        for n in 0..2000 {
            p.force.set(100.0 * (2.0 * std::f64::consts::PI * 100.0 * t).sin());
            let t_end = (n + 1) as f64 * 1e-5;
            if jumps && n > 0 {
                solver.integrate_after_jump(&p, &mut t, &mut y, t_end, &mut stats).unwrap();
            } else {
                solver.integrate(&p, &mut t, &mut y, t_end, &mut stats).unwrap();
            }
        }
        (y, stats.accepted_steps)
    }

    #[test]
    fn a_held_jump_of_a_stiff_problem_is_one_exponential_step() {
        let (reference, _) = held_force_run(1e-12, false);
        let (rodas, rodas_steps) = held_force_run(1e-7, false);
        let (jumps, jump_steps) = held_force_run(1e-7, true);
        // RODAS4P resolves each jump's transient in several steps; one exponential step,
        // exact on this linear problem, takes it whole.
        assert!(rodas_steps > 3 * 2000, "{rodas_steps}");
        assert!(jump_steps < 2000 + 100, "{jump_steps}");
        for (y, what) in [(rodas, "RODAS4P"), (jumps, "jump steps")] {
            for c in [0, 3] {
                assert!(
                    (y[c] - reference[c]).abs() <= 1e-6 * reference[c].abs(),
                    "{what}: {} against {}",
                    y[c],
                    reference[c]
                );
            }
        }
        // Exact on a linear problem, it stays so at any tolerance.
        let (tight, tight_steps) = held_force_run(1e-11, true);
        assert!(tight_steps < 2000 + 100, "{tight_steps}");
        for c in [0, 3] {
            assert!(
                (tight[c] - reference[c]).abs() <= 1e-9 * reference[c].abs(),
                "{} against {}",
                tight[c],
                reference[c]
            );
        }
    }

    #[test]
    fn a_jump_on_an_interval_that_is_not_stiff_is_stepped_as_before() {
        // The oscillator's fastest rate is 2ζω ≈ 63 1/s: 1 ms is far from stiff there.
        let o = Oscillator { omega: 2.0 * std::f64::consts::PI * 50.0, zeta: 0.1, stiff_rate: 0.0 };
        let (mut a, mut b) =
            (Rosenbrock::new(1e-8, State::from_element(1.0)), Rosenbrock::new(1e-8, State::from_element(1.0)));
        let (mut ya, mut yb) = (State::from_element(0.5), State::from_element(0.5));
        let (mut ta, mut tb, mut sa, mut sb) = (0.0, 0.0, Stats::default(), Stats::default());
        for n in 1..=50 {
            a.integrate(&o, &mut ta, &mut ya, n as f64 * 1e-3, &mut sa).unwrap();
            b.integrate_after_jump(&o, &mut tb, &mut yb, n as f64 * 1e-3, &mut sb).unwrap();
        }
        assert_eq!((ya, sa), (yb, sb));
    }

    #[test]
    fn communication_steps_shorter_than_the_controllers_are_w_steps() {
        // The stiff oscillator at communication steps of 1e-5 s, far below the step the
        // tolerance allows: nearly every step is a W-step (no new Jacobian), and the
        // result stays accurate. Measured: 90 Jacobians for 10 038 steps, error 1.1e-9.
        let o = Oscillator { omega: 2.0 * std::f64::consts::PI * 50.0, zeta: 0.1, stiff_rate: 2e5 };
        let mut y = State::zeros();
        y[0] = 1.0;
        let (mut t, mut stats) = (0.0, Stats::default());
        let mut s = Rosenbrock::new(1e-7, State::repeat(1.0));
        for n in 1..=10_000 {
            s.integrate(&o, &mut t, &mut y, n as f64 * 1e-5, &mut stats).unwrap();
        }
        let error = (y[0] - exact_position(&o, 0.1)).abs();
        println!("error {error:.1e}, {stats:?}");
        assert!(stats.jacobian_evaluations * 20 < stats.accepted_steps, "{stats:?}");
        assert!(error < 1e-6, "error {error:e}, {stats:?}");
    }

    /// y0' = λ·(y0 − sin t) + cos t, with t carried in y6: solution sin t from
    /// y0(0) = 0, whatever λ.
    struct ProtheroRobinson {
        lambda: f64,
    }

    impl OdeProblem<7> for ProtheroRobinson {
        fn rhs(&self, _t: f64, y: &State) -> State {
            let mut d = State::zeros();
            d[0] = self.lambda * (y[0] - y[6].sin()) + y[6].cos();
            d[6] = 1.0;
            d
        }
        fn linearize(&self, t: f64, y: &State) -> Linearization<7> {
            let mut j = Jacobian::zeros();
            j[(0, 0)] = self.lambda;
            j[(0, 6)] = -self.lambda * y[6].cos() - y[6].sin();
            Linearization { f: self.rhs(t, y), dfdy: j, dfdt: State::zeros() }
        }
    }

    #[test]
    fn rodas4p_keeps_its_order_on_the_prothero_robinson_problem() {
        // hλ from −250 to −1000: the stiff limit, as for the bearing's fast root. The
        // error of f(y) (the bearing's acceleration output) is that of y times λ.
        // Measured: RODAS4P orders 3.0 and 2.9, error 1.7e-12; RODAS4 1.4 and 1.3, 2.3e-8.
        let p = ProtheroRobinson { lambda: -1e4 };
        let exact = 0.4f64.sin();
        let orders = |tableau: &Tableau<6>| {
            let e: Vec<f64> =
                [0.1, 0.05, 0.025].iter().map(|&h| fixed_step_error(tableau, &p, State::zeros(), h, exact)).collect();
            (observed_order(e[0], e[1]), observed_order(e[1], e[2]), e[2])
        };
        let (p1, p2, e4p) = orders(&RODAS4P);
        assert!(p1 > 2.5 && p2 > 2.5, "RODAS4P: orders {p1}, {p2}");
        let (q1, q2, e4) = orders(&RODAS4);
        assert!(q1 < 2.0 && q2 < 2.0, "RODAS4: orders {q1}, {q2}");
        assert!(e4p < e4 / 100.0, "{e4p:e} vs {e4:e}");
    }

    /// y0' = √(max(t − t_k, 0)): a kink at t_k like a ball coming into contact. Records
    /// where each step starts.
    struct Kink {
        t_k: f64,
        report: bool,
        starts: std::cell::RefCell<Vec<f64>>,
        /// (start, end) of every step the solver asked about.
        checked: std::cell::RefCell<Vec<(f64, f64)>>,
    }

    impl OdeProblem<7> for Kink {
        fn rhs(&self, _t: f64, y: &State) -> State {
            let mut d = State::zeros();
            d[0] = (y[6] - self.t_k).max(0.0).sqrt();
            d[6] = 1.0;
            d
        }
        fn linearize(&self, t: f64, y: &State) -> Linearization<7> {
            self.starts.borrow_mut().push(t);
            let mut j = Jacobian::zeros();
            if y[6] > self.t_k {
                j[(0, 6)] = 0.5 / (y[6] - self.t_k).sqrt();
            }
            Linearization { f: self.rhs(t, y), dfdy: j, dfdt: State::zeros() }
        }
        fn first_switch(&self, t0: f64, y0: &State, t1: f64, y1: &State) -> Option<Switch> {
            self.checked.borrow_mut().push((t0, t1));
            let (g0, g1) = (y0[6] - self.t_k, y1[6] - self.t_k);
            (self.report && (g0 > 0.0) != (g1 > 0.0)).then(|| Switch { at: g0 / (g0 - g1), starts: g1 > 0.0 })
        }
    }

    /// Integrates the kink at `t_k` over [0, 1] starting with one step over all of it,
    /// and checks that the retry after that step ends just past the kink.
    fn check_first_step_is_retried_to_the_kink(t_k: f64, tolerance: f64) {
        let p = Kink { t_k, report: true, starts: Default::default(), checked: Default::default() };
        let mut y = State::zeros();
        let mut t = 0.0;
        let mut s = Rosenbrock::new(tolerance, State::repeat(1.0));
        s.next_step = 1.0;
        s.integrate(&p, &mut t, &mut y, 1.0, &mut Stats::default()).unwrap();
        let checked = p.checked.borrow();
        assert_eq!(checked[0], (0.0, 1.0));
        let (start, end) = checked[1];
        assert_eq!(start, 0.0);
        assert!(end > t_k && end < t_k + SWITCH_TAIL, "retried to {end}");
    }

    #[test]
    fn a_step_over_a_kink_lands_on_it_even_when_its_error_is_too_large() {
        // Far too large an error (y0 grows by 0.24) and the kink at 0.6 inside: the
        // retry ends just past the kink rather than where the error estimate would have
        // put it (0.2·h at most, short of the kink).
        check_first_step_is_retried_to_the_kink(0.6, 1e-8);
    }

    #[test]
    fn a_kink_just_before_the_end_of_the_interval_is_landed_on() {
        // The retry to 0.95·(1 + SWITCH_TAIL/2) of the step must not be stretched back to t_end (by the
        // 10 % that avoids slivers): that would try the same step again.
        check_first_step_is_retried_to_the_kink(0.95, 1e-3);
    }

    #[test]
    fn steps_end_just_past_a_reported_kink() {
        for report in [true, false] {
            let p = Kink { t_k: 0.3718, report, starts: Default::default(), checked: Default::default() };
            let mut y = State::zeros();
            let mut t = 0.0;
            let mut stats = Stats::default();
            let mut s = Rosenbrock::new(1e-6, State::repeat(1.0));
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
