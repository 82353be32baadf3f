//! The contact law: ball kinematics, clearance and waviness, Hertz contact,
//! restoring force and stiffness (eq. 1–19 of the paper, docs/model.md §2–3).
//!
//! Every ball angle is ψ_c + φ_k with φ_k = π·k/N_b, k = 0..2N_b: even k are
//! row 1, odd k row 2 (eq. 11). The trigonometry of φ_k (and of N_w·φ_k for
//! waviness) is tabulated once per parameter set, so one evaluation costs one packed
//! `sin_cos` and, with waviness, a complex power ([`Bearing::angles`]), plus a few
//! multiplications per ball and two square roots and two divisions per loaded ball.
//!
//! The loop (`Bearing::sweep_with`) takes ball j of both rows together, as the two
//! lanes of a `wide::f64x2`: every operation of the contact law is one packed
//! instruction for both balls, and every sum is kept per lane and added once at the
//! end. An unloaded lane has δ = 0, so it contributes exactly nothing.
//!
//! Every sine and cosine is computed by portable code — `wide`'s packed polynomial, or
//! the pure-Rust `libm` crate — never by the platform's C library, so that the linux64 and
//! win64 binaries give the same numbers (tests/windows.rs).

use nalgebra::{Complex, Matrix3, Vector3};
use wide::{f64x2, CmpGt};

use super::params::BearingParams;
use super::spall::{SpallPhase, SpallShape};

/// Precomputed trigonometry of the fixed offsets φ_k within the cage of ball j of both
/// rows: lane 0 is row 1 (k = 2j), lane 1 row 2 (k = 2j + 1).
#[derive(Clone, Copy, Debug)]
struct BallPair {
    cos_phi: f64x2,
    sin_phi: f64x2,
    /// cos, sin of N_irw·φ_k.
    cos_inner: f64x2,
    sin_inner: f64x2,
    /// cos, sin of N_orw·φ_k.
    cos_outer: f64x2,
    sin_outer: f64x2,
    /// (−1)^i for row i: −1 for row 1, +1 for row 2.
    row_sign: f64x2,
}

/// One ball's contact, as callers see it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BallContact {
    /// Row i ∈ {1, 2}.
    pub row: usize,
    /// Ball index j ∈ 0..N_b within its row.
    pub index: usize,
    /// Azimuth ψ_ij (rad), eq. 11.
    pub azimuth: f64,
    /// Contact deformation δ_ij (m), eq. 2; 0 when unloaded.
    pub deformation: f64,
    /// Contact load Q_ij (N), eq. 7.
    pub load: f64,
    /// Loaded contact angle α_ij (rad), eq. 14–15.
    pub contact_angle: f64,
}

/// Aggregate contact quantities useful as outputs.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactSummary {
    /// Number of loaded balls in row 1 and row 2.
    pub loaded_balls: [usize; 2],
    /// Largest contact load Q_ij (N).
    pub max_load: f64,
}

/// The geometry of ball j of both rows at one configuration, shared by every consumer:
/// lane 0 is row 1 (ball k = 2j), lane 1 row 2 (k = 2j + 1). At least one lane is
/// loaded; an unloaded lane has δ = √δ = 0, so its g and h are 0 and it adds nothing
/// to any sum.
#[derive(Clone, Copy, Debug)]
struct BallState {
    j: usize,
    /// All ones on a loaded lane.
    loaded: f64x2,
    sin_psi: f64x2,
    cos_psi: f64x2,
    row_sign: f64x2,
    /// Radial and axial components of the loaded centre distance, eq. 4–5.
    delta_r: f64x2,
    delta_z: f64x2,
    /// Loaded centre distance A_ij, eq. 6, and 1/A_ij.
    centre_distance: f64x2,
    inv_centre_distance: f64x2,
    /// Contact deformation δ_ij, and √δ_ij.
    deformation: f64x2,
    root: f64x2,
    /// ∂(A − A0)/∂θ_s: how fast the waviness and the spalls under the ball change with
    /// the shaft angle.
    reduction_rate: f64x2,
}

impl BallState {
    /// The loaded lanes: (ball index k, lane).
    fn loaded_lanes(&self) -> impl Iterator<Item = (usize, usize)> {
        let mask = self.loaded.move_mask();
        let j = self.j;
        (0..2).filter(move |i| mask & (1 << i) != 0).map(move |i| (2 * j + i, i))
    }
}

/// Per-lane sums of a 3-vector and of a 3×3 matrix; the lanes are added once, at the end.
type Lanes3 = [f64x2; 3];
type Lanes33 = [[f64x2; 3]; 3];

fn sum_lanes3(x: &Lanes3) -> Vector3<f64> {
    Vector3::new(x[0].reduce_add(), x[1].reduce_add(), x[2].reduce_add())
}

fn sum_lanes33(x: &Lanes33) -> Matrix3<f64> {
    Matrix3::from_fn(|r, c| x[r][c].reduce_add())
}

/// The trigonometry of one shaft angle θ_s that every ball and the unbalance share
/// (see [`Bearing::angles`]): θ_s itself, the cage angle ψ_c, and the phases of the
/// waviness terms.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Angles {
    /// sin, cos of θ_s (eq. 24: the direction of the unbalance force).
    pub sin_theta: f64,
    pub cos_theta: f64,
    /// sin, cos of the cage angle ψ_c (eq. 11).
    sin_c: f64,
    cos_c: f64,
    /// sin, cos of N_irw·(ψ_c − θ_s) + θ0_irw (eq. 9).
    sin_pi: f64,
    cos_pi: f64,
    /// sin, cos of N_orw·ψ_c + θ0_orw (eq. 12).
    sin_po: f64,
    cos_po: f64,
    /// Where the outer (0) and inner (1) spall are relative to the cage.
    spall: [SpallPhase; 2],
}

impl Angles {
    /// These angles, with the balls over a spall decided at the angles `window` instead:
    /// between two edges of a spall's window (see [`Bearing::next_spall_edge`]) the same
    /// balls are over it all along, even at an end where θ_s is on the edge itself.
    pub fn with_spall_window(mut self, window: &Angles) -> Angles {
        for (mine, theirs) in self.spall.iter_mut().zip(&window.spall) {
            mine.window = theirs.now;
        }
        self
    }
}

/// Up to this |angle| (rad) [`sin_cos_pair`] uses the packed polynomial, as accurate as
/// libm's sin and cos there (docs/tuning.md). Beyond it, libm.
const PACKED_TRIG_LIMIT: f64 = 1e7;

/// (sin a, sin b), (cos a, cos b) in one packed evaluation, cheaper than two libm
/// `sin_cos` calls.
#[inline(always)]
fn sin_cos_pair(a: f64, b: f64) -> ([f64; 2], [f64; 2]) {
    if a.abs() < PACKED_TRIG_LIMIT && b.abs() < PACKED_TRIG_LIMIT {
        let (s, c) = f64x2::new([a, b]).sin_cos();
        (s.to_array(), c.to_array())
    } else {
        let ((sa, ca), (sb, cb)) = (libm::sincos(a), libm::sincos(b));
        ([sa, sb], [ca, cb])
    }
}

/// The geometry of a [`BallPair`] up to the contact test (see [`Bearing::approach`]).
#[derive(Clone, Copy, Debug)]
struct Approach {
    sin_psi: f64x2,
    cos_psi: f64x2,
    /// Radial and axial components of the loaded centre distance, eq. 4–5.
    delta_r: f64x2,
    delta_z: f64x2,
    /// A_ij² − A²: > 0 when the ball is loaded.
    excess: f64x2,
    /// d(A − A0)/dθ_s from the spalls under the balls.
    spall_rate: f64x2,
}

/// F_b and its derivatives at one configuration: what the Jacobian of the equations of
/// motion needs (see [`Bearing::contact_jacobian`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactJacobian {
    /// F_b (eq. 13).
    pub force: Vector3<f64>,
    /// K_t = ∂F_b/∂q.
    pub tangent: Matrix3<f64>,
    /// `[(k, m)]` = ∂K_t,kk/∂q_m.
    pub diagonal_by_displacement: Matrix3<f64>,
    /// ∂F_b/∂θ_s.
    pub force_by_angle: Vector3<f64>,
    /// ∂K_t,kk/∂θ_s.
    pub diagonal_by_angle: Vector3<f64>,
}

/// The bearing: parameters plus everything derived from them once.
#[derive(Clone, Debug)]
pub struct Bearing {
    params: BearingParams,
    /// A = r_ir + r_or − D_b (eq. 3).
    centre_distance: f64,
    /// ω_c/ω_s (eq. 1).
    cage_ratio: f64,
    cos_alpha_0: f64,
    sin_alpha_0: f64,
    /// Ball j of both rows, j = 0..N_b.
    pairs: Vec<BallPair>,
    /// e^{iθ0_irw} and e^{iθ0_orw}.
    waviness_phases: [Complex<f64>; 2],
    /// The outer (0) and inner (1) race's spall, where it has a depth.
    spalls: [Option<SpallShape>; 2],
    /// Either spall has a depth.
    has_spall: bool,
}

/// `self.method::<INNER, OUTER, SPALL>(args)` with INNER, OUTER saying whether the inner
/// and outer races are wavy and SPALL whether either race has a spall: one loop per
/// combination, so that no loop tests for them (the spall's tests cost a bearing without
/// one 10 % of its instructions).
macro_rules! with_waviness {
    ($self:ident . $method:ident ( $($arg:expr),* )) => {
        match ($self.params.p_irw != 0.0, $self.params.p_orw != 0.0, $self.has_spall) {
            (false, false, false) => $self.$method::<false, false, false>($($arg),*),
            (true, false, false) => $self.$method::<true, false, false>($($arg),*),
            (false, true, false) => $self.$method::<false, true, false>($($arg),*),
            (true, true, false) => $self.$method::<true, true, false>($($arg),*),
            (false, false, true) => $self.$method::<false, false, true>($($arg),*),
            (true, false, true) => $self.$method::<true, false, true>($($arg),*),
            (false, true, true) => $self.$method::<false, true, true>($($arg),*),
            (true, true, true) => $self.$method::<true, true, true>($($arg),*),
        }
    };
}

/// What [`Bearing::sweep_with`] does with each loaded ball. Closures are visitors; the
/// Jacobian's is a struct, whose method can be forced inline into the ball loop (LLVM
/// keeps a closure that large as a call per ball).
trait VisitBall {
    fn visit(&mut self, b: &BallState);
}

impl<F: FnMut(&BallState)> VisitBall for F {
    #[inline(always)]
    fn visit(&mut self, b: &BallState) {
        self(b)
    }
}

/// Accumulates [`Bearing::contact_jacobian`] over the loaded balls, per lane.
struct JacobianSum<'a> {
    bearing: &'a Bearing,
    /// 1/√ of the smallest deformation whose δ^-1/2 enters ∂K_t/∂q.
    max_inv_root: f64x2,
    /// Whether the derivatives in θ_s are wanted (the equations of motion's Jacobian) or
    /// not (the force element's, whose θ_s is no input).
    with_angle: bool,
    q: Vector3<f64>,
    force: Lanes3,
    tangent: Lanes33,
    diagonal_by_displacement: Lanes33,
    force_by_angle: Lanes3,
    diagonal_by_angle: Lanes3,
}

impl VisitBall for &mut JacobianSum<'_> {
    #[inline(always)]
    fn visit(&mut self, b: &BallState) {
        let (bearing, q) = (self.bearing, self.q);
        bearing.add_ball_jacobian(b, &q, self);
    }
}

impl Bearing {
    /// Derives the geometry tables. The parameters must have passed `validate()`.
    pub fn new(params: BearingParams) -> Self {
        let n_b = params.n_b;
        let offset = |k: usize| {
            let phi = std::f64::consts::PI * k as f64 / n_b as f64;
            let (sin_inner, cos_inner) = libm::sincos(params.n_irw as f64 * phi);
            let (sin_outer, cos_outer) = libm::sincos(params.n_orw as f64 * phi);
            (libm::sincos(phi), (sin_inner, cos_inner), (sin_outer, cos_outer))
        };
        let pairs = (0..n_b)
            .map(|j| {
                let rows = [offset(2 * j), offset(2 * j + 1)];
                let lanes =
                    |f: fn(&((f64, f64), (f64, f64), (f64, f64))) -> f64| f64x2::new([f(&rows[0]), f(&rows[1])]);
                BallPair {
                    sin_phi: lanes(|o| o.0 .0),
                    cos_phi: lanes(|o| o.0 .1),
                    sin_inner: lanes(|o| o.1 .0),
                    cos_inner: lanes(|o| o.1 .1),
                    sin_outer: lanes(|o| o.2 .0),
                    cos_outer: lanes(|o| o.2 .1),
                    row_sign: f64x2::new([-1.0, 1.0]),
                }
            })
            .collect();
        let d_b = params.d_b;
        let r_or = params.f_or * d_b;
        let (sin_alpha_0, cos_alpha_0) = libm::sincos(params.alpha_0);
        let cage_ratio = (r_or - d_b) / (2.0 * r_or - d_b);
        let spalls = [
            SpallShape::new(&params, &params.spall_or, false, cage_ratio),
            SpallShape::new(&params, &params.spall_ir, true, cage_ratio),
        ];
        Self {
            centre_distance: params.centre_distance(),
            cage_ratio,
            cos_alpha_0,
            sin_alpha_0,
            pairs,
            waviness_phases: [params.theta0_irw, params.theta0_orw].map(|phase| {
                let (sin, cos) = libm::sincos(phase);
                Complex::new(cos, sin)
            }),
            has_spall: spalls.iter().any(Option::is_some),
            spalls,
            params,
        }
    }

    /// Either race has a spall.
    pub fn has_spall(&self) -> bool {
        self.has_spall
    }

    /// How far θ_s must turn from `theta_s`, increasing if `forward`, else decreasing, and
    /// by more than `beyond` (rad), before a ball reaches an edge of a spall's window:
    /// where the rectangular profile jumps and the half-sine has a kink. Infinite when
    /// there is no spall.
    pub fn next_spall_edge(&self, theta_s: f64, forward: bool, beyond: f64) -> f64 {
        self.spalls
            .iter()
            .flatten()
            .map(|s| s.next_edge(&self.params, self.cage_ratio, theta_s, forward, beyond))
            .fold(f64::INFINITY, f64::min)
    }

    pub fn params(&self) -> &BearingParams {
        &self.params
    }

    /// Whether the equations jump where a ball reaches a spall's edge (a rectangular
    /// profile); the half-sine one only kinks there.
    pub fn spall_jumps(&self) -> bool {
        self.spalls.iter().flatten().any(SpallShape::is_rectangular)
    }

    /// The event indicators of model exchange: for the outer and then the inner spall, one
    /// per edge of the window, each changing sign exactly where a ball reaches that edge
    /// and 1 where the equations do not jump (no spall, or a half-sine one).
    pub fn spall_edge_indicators(&self, theta_s: f64) -> [f64; 4] {
        let mut z = [1.0; 4];
        for (i, shape) in self.spalls.iter().enumerate() {
            if let Some(s) = shape.as_ref().filter(|s| s.is_rectangular()) {
                for side in 0..2 {
                    z[2 * i + side] = s.edge_indicator(&self.params, self.cage_ratio, theta_s, side);
                }
            }
        }
        z
    }

    /// Number of balls, both rows.
    pub fn ball_count(&self) -> usize {
        2 * self.pairs.len()
    }

    /// Unloaded centre distance A (m), eq. 3.
    pub fn centre_distance(&self) -> f64 {
        self.centre_distance
    }

    /// Cage speed ω_c for shaft speed ω_s (eq. 1).
    pub fn cage_speed(&self, omega_s: f64) -> f64 {
        self.cage_ratio * omega_s
    }

    /// ω_c/ω_s = (r_or − D_b)/(2·r_or − D_b).
    pub fn cage_ratio(&self) -> f64 {
        self.cage_ratio
    }

    /// Pitch radius (r_or − D_b/2)·cos α0 (m).
    pub fn pitch_radius(&self) -> f64 {
        (self.params.f_or * self.params.d_b - 0.5 * self.params.d_b) * self.cos_alpha_0
    }

    /// Cage angle ψ0 + ∫ω_c dt = ψ0 + (ω_c/ω_s)·(θ_s − θ0_s), eq. 11 with no slip.
    pub fn cage_angle(&self, theta_s: f64) -> f64 {
        self.params.psi_0 + self.cage_ratio * (theta_s - self.params.theta0_s)
    }

    /// Visits every loaded ball at displacement `q` and shaft angle `theta_s`.
    #[inline(always)]
    fn for_each_loaded_ball(&self, q: &Vector3<f64>, angles: &Angles, visit: impl VisitBall) {
        with_waviness!(self.sweep_with(q, angles, visit))
    }

    /// The contact function A_ij² − A² of every ball (> 0: loaded), into `out[k]`:
    /// where it changes sign the equations of motion stop being smooth.
    pub fn contact_functions(&self, q: &Vector3<f64>, angles: &Angles, out: &mut [f64]) {
        debug_assert_eq!(out.len(), self.ball_count());
        with_waviness!(self.contact_functions_with(q, angles, out))
    }

    #[inline(always)]
    fn contact_functions_with<const INNER: bool, const OUTER: bool, const SPALL: bool>(
        &self,
        q: &Vector3<f64>,
        angles: &Angles,
        out: &mut [f64],
    ) {
        for (slots, o) in out.chunks_exact_mut(2).zip(&self.pairs) {
            slots.copy_from_slice(&self.approach::<INNER, OUTER, SPALL>(o, angles, q).excess.to_array());
        }
    }

    /// The trigonometry of shaft angle θ_s that one evaluation needs: one packed `sin_cos`
    /// (eq. 11, 24); the waviness phases follow by complex powers,
    /// e^{i(N(ψ_c − θ_s) + θ0)} = (e^{i(ψ_c − θ_s)})^N·e^{iθ0} (eq. 9, 12), which is cheaper
    /// than a second `sin_cos` and as accurate (about N ulp). With inner waviness the
    /// packed pair is (ψ_c − θ_s, θ_s), so that the power does not wait for the product
    /// that gives e^{iψ_c}.
    pub fn angles(&self, theta_s: f64) -> Angles {
        let p = &self.params;
        let psi_c = self.cage_angle(theta_s);
        let lobes = |n: usize| u32::try_from(n).unwrap_or(u32::MAX);
        let zero = Complex::new(0.0, 0.0);
        let (shaft, cage, inner) = if p.p_irw != 0.0 {
            let ([sin_r, sin_theta], [cos_r, cos_theta]) = sin_cos_pair(psi_c - theta_s, theta_s);
            let (relative, shaft) = (Complex::new(cos_r, sin_r), Complex::new(cos_theta, sin_theta));
            (shaft, relative * shaft, relative.powu(lobes(p.n_irw)) * self.waviness_phases[0])
        } else {
            let ([sin_c, sin_theta], [cos_c, cos_theta]) = sin_cos_pair(psi_c, theta_s);
            (Complex::new(cos_theta, sin_theta), Complex::new(cos_c, sin_c), zero)
        };
        let outer = if p.p_orw != 0.0 { cage.powu(lobes(p.n_orw)) * self.waviness_phases[1] } else { zero };
        let mut spall = [SpallPhase::default(); 2];
        if self.has_spall {
            for (phase, shape) in spall.iter_mut().zip(&self.spalls) {
                if let Some(s) = shape {
                    let now = s.phase(cage, shaft);
                    *phase = SpallPhase { now, window: now };
                }
            }
        }
        Angles {
            sin_theta: shaft.im,
            cos_theta: shaft.re,
            sin_c: cage.im,
            cos_c: cage.re,
            sin_pi: inner.im,
            cos_pi: inner.re,
            sin_po: outer.im,
            cos_po: outer.re,
            spall,
        }
    }

    /// The depth of the spalls under ball j of both rows, and its rate in θ_s
    /// (docs/model.md §3, Spalls): only the lane of a spall's row can be over it.
    #[inline(never)]
    fn spall_terms(&self, o: &BallPair, ph: &Angles) -> (f64x2, f64x2) {
        let (mut depth, mut rate) = ([0.0; 2], [0.0; 2]);
        let (cos_phi, sin_phi) = (o.cos_phi.to_array(), o.sin_phi.to_array());
        for (shape, phase) in self.spalls.iter().zip(&ph.spall) {
            if let Some(s) = shape {
                let l = s.lane;
                if let Some((d, r)) = s.under_ball(phase, Complex::new(cos_phi[l], sin_phi[l])) {
                    depth[l] += d;
                    rate[l] += r;
                }
            }
        }
        (f64x2::new(depth), f64x2::new(rate))
    }

    /// The geometry of ball j of both rows up to the contact test: azimuth, clearance
    /// and waviness, and A_ij² − A² (eq. 4–9, 12).
    #[inline(always)]
    fn approach<const INNER: bool, const OUTER: bool, const SPALL: bool>(
        &self,
        o: &BallPair,
        ph: &Angles,
        q: &Vector3<f64>,
    ) -> Approach {
        let p = &self.params;
        let a = self.centre_distance;
        let sin_psi = ph.sin_c * o.cos_phi + ph.cos_c * o.sin_phi;
        let cos_psi = ph.cos_c * o.cos_phi - ph.sin_c * o.sin_phi;
        // A − A0: clearance and waviness, eq. 8, 9, 12.
        let mut reduction = f64x2::splat(0.5 * p.p_n);
        if INNER {
            reduction += p.p_irw * (ph.sin_pi * o.cos_inner + ph.cos_pi * o.sin_inner);
        }
        if OUTER {
            reduction += p.p_orw * (ph.sin_po * o.cos_outer + ph.cos_po * o.sin_outer);
        }
        // A spall is a local extra clearance, eq. 8 with d(u) (docs/model.md §3, Spalls).
        let mut spall_rate = f64x2::ZERO;
        if SPALL {
            let (depth, rate) = self.spall_terms(o, ph);
            reduction += depth;
            spall_rate = rate;
        }
        let radial = q.x * sin_psi + q.y * cos_psi;
        let axial = o.row_sign * q.z;
        // δ = A_ij − A (eq. 2) is formed without subtracting two numbers near A:
        // A_ij² − A² = −reduction·(2A − reduction) + 2·A0·(cos α0·radial + sin α0·axial)
        // + radial² + axial², and its sign alone decides contact.
        let a0 = a - reduction;
        let excess = -reduction * (2.0 * a - reduction)
            + 2.0 * a0 * (self.cos_alpha_0 * radial + self.sin_alpha_0 * axial)
            + radial * radial
            + axial * axial;
        Approach {
            sin_psi,
            cos_psi,
            // eq. 4 and 5
            delta_r: a0 * self.cos_alpha_0 + radial,
            delta_z: a0 * self.sin_alpha_0 + axial,
            excess,
            spall_rate,
        }
    }

    /// The loop over the balls. They go two at a time (ball j of both rows): the square
    /// roots and divisions of the contact law, whose long dependency chains bound the
    /// loop, are packed two-lane instructions; a pair with no loaded ball costs only its
    /// contact test.
    #[inline(always)]
    fn sweep_with<const INNER: bool, const OUTER: bool, const SPALL: bool>(
        &self,
        q: &Vector3<f64>,
        ph: &Angles,
        mut visit: impl VisitBall,
    ) {
        let p = &self.params;
        for (j, o) in self.pairs.iter().enumerate() {
            let b = self.approach::<INNER, OUTER, SPALL>(o, ph, q);
            let loaded = b.excess.cmp_gt(f64x2::ZERO);
            if loaded.none() {
                continue;
            }
            // eq. 6, then δ = (A_ij² − A²)/(A_ij + A), 0 on an unloaded lane (eq. 2).
            let centre_distance = (b.delta_r * b.delta_r + b.delta_z * b.delta_z).sqrt();
            let deformation = b.excess.max(f64x2::ZERO) / (centre_distance + self.centre_distance);
            let root = deformation.sqrt();
            let inv_a = f64x2::ONE / centre_distance;
            // The inner race turns with the shaft relative to the cage, the outer one
            // stands still: d(ψ − θ_s)/dθ_s = ω_c/ω_s − 1 and dψ/dθ_s = ω_c/ω_s.
            let mut reduction_rate = f64x2::ZERO;
            if INNER {
                let cos_w = ph.cos_pi * o.cos_inner - ph.sin_pi * o.sin_inner;
                reduction_rate += p.p_irw * p.n_irw as f64 * (self.cage_ratio - 1.0) * cos_w;
            }
            if OUTER {
                let cos_w = ph.cos_po * o.cos_outer - ph.sin_po * o.sin_outer;
                reduction_rate += p.p_orw * p.n_orw as f64 * self.cage_ratio * cos_w;
            }
            if SPALL {
                reduction_rate += b.spall_rate;
            }
            visit.visit(&BallState {
                j,
                loaded,
                sin_psi: b.sin_psi,
                cos_psi: b.cos_psi,
                row_sign: o.row_sign,
                delta_r: b.delta_r,
                delta_z: b.delta_z,
                centre_distance,
                inv_centre_distance: inv_a,
                deformation,
                root,
                reduction_rate,
            });
        }
    }

    /// Contact load Q = K·δ^1.5 (eq. 7) and its derivative dQ/dδ = 1.5·K·δ^0.5.
    #[inline(always)]
    fn hertz(&self, b: &BallState) -> (f64x2, f64x2) {
        let k = self.params.k_contact;
        (k * b.deformation * b.root, (1.5 * k) * b.root)
    }

    /// The stiffness terms of a ball: g = Q/A_ij, h = (dQ/dδ − g)/A_ij² and
    /// d = (δr sin ψ, δr cos ψ, (−1)^i δz), so that its force is g·d (eq. 13) and its
    /// tangent stiffness g·J + h·d dᵀ (docs/model.md §3).
    #[inline(always)]
    fn stiffness_terms(&self, b: &BallState) -> (f64x2, f64x2, Lanes3) {
        // g = √δ·K·δ/A_ij and h = √δ·(1.5·K − K·δ/A_ij)/A_ij²: everything but the last
        // product is formed while √δ is still being taken.
        let k = self.params.k_contact;
        let inv_a = b.inv_centre_distance;
        let k_delta = k * b.deformation * inv_a;
        let g = k_delta * b.root;
        let h = b.root * ((1.5 * k - k_delta) * (inv_a * inv_a));
        (g, h, [b.delta_r * b.sin_psi, b.delta_r * b.cos_psi, b.row_sign * b.delta_z])
    }

    /// Restoring force of all balls on the shaft, F_b (eq. 13).
    pub fn restoring_force(&self, q: &Vector3<f64>, angles: &Angles) -> Vector3<f64> {
        let mut f = Lanes3::default();
        self.for_each_loaded_ball(q, angles, |b: &BallState| {
            // Q·(cos α sin ψ, cos α cos ψ, (−1)^i sin α) with cos α = δr/A_ij, sin α = δz/A_ij.
            let (g, _, d) = self.stiffness_terms(b);
            for k in 0..3 {
                f[k] += g * d[k];
            }
        });
        sum_lanes3(&f)
    }

    /// F_b and the diagonal of the tangent stiffness ∂F_b/∂q: what the equations of motion need.
    pub fn restoring_force_and_tangent_diagonal(
        &self,
        q: &Vector3<f64>,
        angles: &Angles,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let mut f = Lanes3::default();
        let mut diag = Lanes3::default();
        self.for_each_loaded_ball(q, angles, |b: &BallState| {
            let (g, h, d) = self.stiffness_terms(b);
            // g·J + h·d dᵀ on the diagonal; J = e_r e_rᵀ + e_z e_zᵀ.
            let j = [b.sin_psi * b.sin_psi, b.cos_psi * b.cos_psi, f64x2::ONE];
            for k in 0..3 {
                f[k] += g * d[k];
                diag[k] += g * j[k] + h * d[k] * d[k];
            }
        });
        (sum_lanes3(&f), sum_lanes3(&diag))
    }

    /// F_b and the full tangent stiffness ∂F_b/∂q (docs/model.md §3, closed form).
    pub fn restoring_force_and_tangent(&self, q: &Vector3<f64>, angles: &Angles) -> (Vector3<f64>, Matrix3<f64>) {
        let out = self.contact_jacobian(q, angles);
        (out.force, out.tangent)
    }

    /// F_b, K_t = ∂F_b/∂q, and the derivatives of F_b and of diag(K_t) in θ_s and of
    /// diag(K_t) in q, which the Jacobian of the tangent damping needs.
    ///
    /// Per ball, with g = Q/A_ij, h = (dQ/dδ − g)/A_ij², d = (δr sin ψ, δr cos ψ, (−1)^i δz)
    /// and J = ∂d/∂q (J_kk = sin²ψ, cos²ψ, 1): F = g·d, K_t = g·J + h·d dᵀ, and every
    /// derivative goes through A_ij: ∂g = h·A_ij·∂A_ij, ∂h = h'·∂A_ij with
    /// h' = dh/dA_ij = 0.75·K/(√δ·A_ij²) − 3h/A_ij. In q, ∂A_ij/∂q_m = d_m/A_ij, so
    /// ∂K_t,kk/∂q_m = Σ h·d_m·J_kk + (h'/A_ij)·d_m·d_k² + 2h·d_k·J_km. In θ_s the ball
    /// moves on at dψ/dθ_s = ω_c/ω_s and the waviness under it changes (`reduction_rate`).
    /// The 1/√δ of a ball that only just touches is capped at δ =
    /// [`JACOBIAN_MIN_DEFORMATION`]: a Jacobian needs the trend, not the singularity.
    pub fn contact_jacobian(&self, q: &Vector3<f64>, angles: &Angles) -> ContactJacobian {
        self.jacobian_sum(q, angles, JACOBIAN_MIN_DEFORMATION, true)
    }

    /// [`Bearing::contact_jacobian`] in q alone, with the 1/√δ of ∂K_t/∂q capped at δ =
    /// `min_deformation` instead of [`JACOBIAN_MIN_DEFORMATION`]: the force element's
    /// partial derivatives, exact down to δ = [`EXACT_MIN_DEFORMATION`]. The derivatives in
    /// θ_s are not computed and are left at zero; F_b, K_t and ∂diag(K_t)/∂q are the same
    /// bits as [`Bearing::contact_jacobian`]'s at that floor.
    pub fn contact_jacobian_floored(&self, q: &Vector3<f64>, angles: &Angles, min_deformation: f64) -> ContactJacobian {
        self.jacobian_sum(q, angles, min_deformation, false)
    }

    fn jacobian_sum(
        &self,
        q: &Vector3<f64>,
        angles: &Angles,
        min_deformation: f64,
        with_angle: bool,
    ) -> ContactJacobian {
        let mut sum = JacobianSum {
            bearing: self,
            max_inv_root: f64x2::splat(1.0 / min_deformation.sqrt()),
            with_angle,
            q: *q,
            force: Lanes3::default(),
            tangent: Lanes33::default(),
            diagonal_by_displacement: Lanes33::default(),
            force_by_angle: Lanes3::default(),
            diagonal_by_angle: Lanes3::default(),
        };
        self.for_each_loaded_ball(q, angles, &mut sum);
        ContactJacobian {
            force: sum_lanes3(&sum.force),
            tangent: Matrix3::from_fn(|r, m| sum.tangent[r.min(m)][r.max(m)].reduce_add()),
            diagonal_by_displacement: sum_lanes33(&sum.diagonal_by_displacement),
            force_by_angle: sum_lanes3(&sum.force_by_angle),
            diagonal_by_angle: sum_lanes3(&sum.diagonal_by_angle),
        }
    }

    /// One ball pair's terms of [`Bearing::contact_jacobian`].
    #[inline(always)]
    fn add_ball_jacobian(&self, b: &BallState, q: &Vector3<f64>, out: &mut JacobianSum) {
        let k = self.params.k_contact;
        let (c0, s0) = (self.cos_alpha_0, self.sin_alpha_0);
        let rate = self.cage_ratio;
        let (g, h, d) = self.stiffness_terms(b);
        let (s, c) = (b.sin_psi, b.cos_psi);
        let (zero, one) = (f64x2::ZERO, f64x2::ONE);
        // J = ∂d/∂q: sin²ψ, sin ψ cos ψ, cos²ψ in the radial block, 1 at (z, z), 0 elsewhere;
        // the zeros and ones are written out, not multiplied.
        let (j00, j01, j11) = (s * s, s * c, c * c);
        for r in 0..3 {
            out.force[r] += g * d[r];
        }
        // K_t = g·J + h·d dᵀ, symmetric: the upper triangle (the lower one is filled in at
        // the end).
        let hd = [h * d[0], h * d[1], h * d[2]];
        out.tangent[0][0] += g * j00 + hd[0] * d[0];
        out.tangent[0][1] += g * j01 + hd[0] * d[1];
        out.tangent[0][2] += hd[0] * d[2];
        out.tangent[1][1] += g * j11 + hd[1] * d[1];
        out.tangent[1][2] += hd[1] * d[2];
        out.tangent[2][2] += g + hd[2] * d[2];
        // 1/√max(δ, JACOBIAN_MIN_DEFORMATION) as √δ·(1/δ), whose division does not wait
        // for the square root; h' is 0 on an unloaded lane like g and h.
        let inv_root = (b.root * (one / b.deformation)).min(out.max_inv_root);
        let a_ij = b.centre_distance;
        let inv_a = b.inv_centre_distance;
        let h_prime = b.loaded.blend((0.75 * k) * inv_root * (inv_a * inv_a) - 3.0 * h * inv_a, zero);
        // ∂K_t,kk/∂q_m = d_m·(h·J_kk + h'·d_k²/A_ij) + 2h·d_k·J_km; J_km ≠ 0 only
        // within the radial block (k, m < 2) and at (z, z).
        let h_prime_a = h_prime * inv_a;
        let along = [h * j00 + h_prime_a * d[0] * d[0], h * j11 + h_prime_a * d[1] * d[1], h + h_prime_a * d[2] * d[2]];
        for r in 0..3 {
            for m in 0..3 {
                out.diagonal_by_displacement[r][m] += along[r] * d[m];
            }
        }
        let two_hd = [2.0 * hd[0], 2.0 * hd[1], 2.0 * hd[2]];
        out.diagonal_by_displacement[0][0] += two_hd[0] * j00;
        out.diagonal_by_displacement[0][1] += two_hd[0] * j01;
        out.diagonal_by_displacement[1][0] += two_hd[1] * j01;
        out.diagonal_by_displacement[1][1] += two_hd[1] * j11;
        out.diagonal_by_displacement[2][2] += two_hd[2];
        if !out.with_angle {
            return;
        }
        // θ_s: δr, δz and ψ move; A_ij follows.
        let radial_rate = rate * (q.x * c - q.y * s);
        let delta_r_rate = radial_rate - b.reduction_rate * c0;
        let delta_z_rate = zero - b.reduction_rate * s0;
        let a_rate = (b.delta_r * delta_r_rate + b.delta_z * delta_z_rate) * inv_a;
        let g_rate = h * a_ij * a_rate;
        let h_rate = h_prime * a_rate;
        let d_rate = [
            delta_r_rate * s + b.delta_r * rate * c,
            delta_r_rate * c - b.delta_r * rate * s,
            b.row_sign * delta_z_rate,
        ];
        // dJ_kk/dθ_s = ±2 sin ψ cos ψ·ω_c/ω_s in the radial block, 0 at (z, z).
        let j_rate = 2.0 * j01 * rate;
        for r in 0..3 {
            out.force_by_angle[r] += g_rate * d[r] + g * d_rate[r];
        }
        let square_rate = |r: usize| h_rate * d[r] * d[r] + two_hd[r] * d_rate[r];
        out.diagonal_by_angle[0] += g_rate * j00 + g * j_rate + square_rate(0);
        out.diagonal_by_angle[1] += g_rate * j11 - g * j_rate + square_rate(1);
        out.diagonal_by_angle[2] += g_rate + square_rate(2);
    }

    /// Tangent stiffness ∂F_b/∂q (N/m), 3×3.
    pub fn tangent_stiffness(&self, q: &Vector3<f64>, angles: &Angles) -> Matrix3<f64> {
        self.restoring_force_and_tangent(q, angles).1
    }

    /// Secant stiffness k_k = F_bk/q_k of eq. 16–19, regularised as in docs/model.md §3:
    /// k_k = (F_bk(q) − F_bk(q with q_k = 0))/q_k, and the tangent diagonal where
    /// |q_k| is too small for the difference to carry information.
    pub fn secant_stiffness(&self, q: &Vector3<f64>, angles: &Angles) -> Vector3<f64> {
        let (f, diag) = self.restoring_force_and_tangent_diagonal(q, angles);
        self.secant_from(q, angles, &f, &diag)
    }

    /// The secant stiffness given the angles of θ_s, and F_b(q) and the tangent diagonal
    /// already computed at q.
    pub(crate) fn secant_from(
        &self,
        q: &Vector3<f64>,
        angles: &Angles,
        f: &Vector3<f64>,
        tangent_diagonal: &Vector3<f64>,
    ) -> Vector3<f64> {
        let mut k = *tangent_diagonal;
        for axis in 0..3 {
            if q[axis].abs() > SECANT_MIN_DISPLACEMENT {
                let mut q0 = *q;
                q0[axis] = 0.0;
                let f0 = self.restoring_force(&q0, angles);
                k[axis] = (f[axis] - f0[axis]) / q[axis];
            }
        }
        k
    }

    /// Every ball's contact: azimuth, deformation, load and loaded contact angle.
    pub fn ball_contacts(&self, q: &Vector3<f64>, theta_s: f64) -> Vec<BallContact> {
        let n_b = self.params.n_b;
        let psi_c = self.cage_angle(theta_s);
        let mut balls: Vec<BallContact> = (0..2 * n_b)
            .map(|k| BallContact {
                row: 1 + k % 2,
                index: k / 2,
                azimuth: psi_c + std::f64::consts::PI * k as f64 / n_b as f64,
                deformation: 0.0,
                load: 0.0,
                contact_angle: f64::NAN,
            })
            .collect();
        self.for_each_loaded_ball(q, &self.angles(theta_s), |b: &BallState| {
            let load = self.hertz(b).0.to_array();
            for (k, i) in b.loaded_lanes() {
                let ball = &mut balls[k];
                ball.deformation = b.deformation.to_array()[i];
                ball.load = load[i];
                ball.contact_angle = b.delta_z.to_array()[i].atan2(b.delta_r.to_array()[i]);
            }
        });
        balls
    }

    /// Loaded balls per row and the largest contact load.
    pub fn contact_summary(&self, q: &Vector3<f64>, angles: &Angles) -> ContactSummary {
        let mut s = ContactSummary::default();
        self.for_each_loaded_ball(q, angles, |b: &BallState| {
            let load = self.hertz(b).0.to_array();
            for (_, i) in b.loaded_lanes() {
                s.loaded_balls[i] += 1;
                s.max_load = s.max_load.max(load[i]);
            }
        });
        s
    }

    /// Elastic energy stored in the contacts, Σ (2/5)·K·δ^(5/2) (J).
    pub fn contact_energy(&self, q: &Vector3<f64>, angles: &Angles) -> f64 {
        let mut e = f64x2::ZERO;
        self.for_each_loaded_ball(q, angles, |b: &BallState| {
            e += 0.4 * self.params.k_contact * b.deformation * b.deformation * b.root;
        });
        e.reduce_add()
    }
}

/// Smallest deformation (m) whose δ^-1/2 enters the Jacobian (see
/// [`Bearing::contact_jacobian`]): larger, a ball just entering contact is misjudged and
/// the steps multiply; smaller changes nothing (docs/tuning.md).
pub const JACOBIAN_MIN_DEFORMATION: f64 = 1e-10;

/// The floor of [`Bearing::contact_jacobian_floored`] for exact derivatives: far below any
/// deformation that carries a load (1e-30 m gives 1e-45 N), and its 1/√δ stays finite.
pub const EXACT_MIN_DEFORMATION: f64 = 1e-30;

/// Below this |q_k| (m) the secant difference quotient is replaced by the tangent diagonal,
/// its limit: the quotient of two nearly equal forces would carry only rounding noise.
pub const SECANT_MIN_DISPLACEMENT: f64 = 1e-13;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derived_geometry_matches_model_md() {
        let b = Bearing::new(BearingParams::default());
        assert!((b.centre_distance() - 23.669625e-3).abs() < 1e-12);
        assert!((b.cage_ratio() - 0.398580122).abs() < 1e-9);
        assert!((b.pitch_radius() - 22.9038e-3).abs() < 1e-7);
    }

    #[test]
    fn unloaded_bearing_carries_nothing() {
        let b = Bearing::new(BearingParams { p_n: 10e-6, ..Default::default() });
        let f = b.restoring_force(&Vector3::new(1e-6, -2e-6, 1e-6), &b.angles(0.3));
        assert_eq!(f, Vector3::zeros());
    }

    /// F_b of eq. 4–13 written out one ball at a time, as docs/model.md writes it.
    fn restoring_force_as_printed(p: &BearingParams, q: &Vector3<f64>, theta_s: f64) -> Vector3<f64> {
        let a = (p.f_ir + p.f_or - 1.0) * p.d_b;
        let omega_ratio = (p.f_or - 1.0) / (2.0 * p.f_or - 1.0);
        let mut f = Vector3::zeros();
        for i in 1..=2 {
            let sign = if i == 1 { -1.0 } else { 1.0 };
            for j in 0..p.n_b {
                let psi = p.psi_0
                    + std::f64::consts::PI * (2 * j + i - 1) as f64 / p.n_b as f64
                    + omega_ratio * (theta_s - p.theta0_s);
                let a0 = a
                    - p.p_n / 2.0
                    - p.p_irw * (p.n_irw as f64 * (psi - theta_s) + p.theta0_irw).sin()
                    - p.p_orw * (p.n_orw as f64 * psi + p.theta0_orw).sin();
                let dr = a0 * p.alpha_0.cos() + q.x * psi.sin() + q.y * psi.cos();
                let dz = a0 * p.alpha_0.sin() + sign * q.z;
                let a_ij = dr.hypot(dz);
                let delta = (a_ij - a).max(0.0);
                let load = p.k_contact * delta.powf(1.5);
                f += load * Vector3::new(dr / a_ij * psi.sin(), dr / a_ij * psi.cos(), sign * dz / a_ij);
            }
        }
        f
    }

    #[test]
    fn paired_ball_loop_equals_the_printed_law_ball_by_ball() {
        // Odd and even N_b, both wavinesses, and loads that leave some pairs half loaded.
        for (n_b, q) in [
            (7, Vector3::new(4e-6, 15e-6, 3e-6)),
            (11, Vector3::new(-2e-6, 6e-6, -8e-6)),
            (16, Vector3::new(9e-6, -3e-6, 1e-6)),
        ] {
            let p = BearingParams {
                n_b,
                p_n: 2e-6,
                p_irw: 1.5e-6,
                n_irw: 5,
                theta0_irw: 0.4,
                p_orw: 1e-6,
                n_orw: 9,
                theta0_orw: -1.1,
                psi_0: 0.2,
                ..Default::default()
            };
            let b = Bearing::new(p.clone());
            for theta in [0.0, 0.77, 3.9] {
                let printed = restoring_force_as_printed(&p, &q, theta);
                let (f, _) = b.restoring_force_and_tangent_diagonal(&q, &b.angles(theta));
                let loaded = b.contact_summary(&q, &b.angles(theta)).loaded_balls;
                assert!(loaded[0] + loaded[1] > 0 && loaded[0] + loaded[1] < 2 * n_b, "{loaded:?}");
                assert!((f - printed).norm() <= 1e-9 * printed.norm(), "N_b {n_b}, θ {theta}: {f} vs {printed}");
                assert_eq!(f, b.restoring_force(&q, &b.angles(theta)));
                assert_eq!(f, b.contact_jacobian(&q, &b.angles(theta)).force);
            }
        }
    }

    #[test]
    fn angles_by_packed_sin_cos_and_complex_powers_match_libm() {
        for (n_irw, n_orw) in [(1, 0), (7, 3), (1000, 999)] {
            let p = BearingParams {
                p_irw: 1e-6,
                n_irw,
                theta0_irw: 0.7,
                p_orw: 1e-6,
                n_orw,
                theta0_orw: -2.0,
                ..Default::default()
            };
            let b = Bearing::new(p.clone());
            for theta in [0.3, -47.0, 400.0, 3e7] {
                let a = b.angles(theta);
                let psi_c = b.cage_angle(theta);
                let inner = n_irw as f64 * (psi_c - theta) + p.theta0_irw;
                let outer = n_orw as f64 * psi_c + p.theta0_orw;
                // The direct arguments carry rounding of their own, about N·|θ_s|·ε.
                let tol = 1e-15 * (1.0 + n_irw.max(n_orw) as f64 * theta.abs()) * 4.0;
                for (got, want, what) in [
                    (a.sin_theta, theta.sin(), "sin θ_s"),
                    (a.cos_theta, theta.cos(), "cos θ_s"),
                    (a.sin_c, psi_c.sin(), "sin ψ_c"),
                    (a.cos_c, psi_c.cos(), "cos ψ_c"),
                    (a.sin_pi, inner.sin(), "sin inner"),
                    (a.cos_pi, inner.cos(), "cos inner"),
                    (a.sin_po, outer.sin(), "sin outer"),
                    (a.cos_po, outer.cos(), "cos outer"),
                ] {
                    assert!((got - want).abs() <= tol, "{what} at θ_s {theta}, N {n_irw}/{n_orw}: {got} vs {want}");
                }
            }
        }
    }

    #[test]
    fn ball_contacts_sum_to_restoring_force() {
        let b = Bearing::new(BearingParams { n_b: 13, ..Default::default() });
        let q = Vector3::new(3e-6, 20e-6, 10e-6);
        let f = b.restoring_force(&q, &b.angles(0.7));
        let mut sum = Vector3::zeros();
        for c in b.ball_contacts(&q, 0.7) {
            if c.load > 0.0 {
                let s = if c.row == 1 { -1.0 } else { 1.0 };
                let (sa, ca) = c.contact_angle.sin_cos();
                sum += c.load * Vector3::new(ca * c.azimuth.sin(), ca * c.azimuth.cos(), s * sa);
            }
        }
        assert!((f - sum).norm() <= 1e-9 * f.norm(), "{f} vs {sum}");
    }
}
