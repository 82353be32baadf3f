//! EXPRB43, the exponential Rosenbrock method of order 4 of Hochbruck, Ostermann and
//! Schweitzer (SIAM J. Numer. Anal. 47 (2009) 786–803), with its embedded method of
//! order 3 for the error estimate. With J = ∂f/∂y and v = ∂f/∂t at (t, y), the φ
//! functions φ_k(z) = Σ_j z^j/(j + k)!, and g(τ, u) = f(t + τ, u) − f(t, y) − J·(u − y) − v·τ
//! the part of f that the linearization misses:
//!
//!   U2 = y + (h/2)·φ1(hJ/2)·f + (h/2)²·φ2(hJ)·v,    D2 = g(h/2, U2)
//!   U3 = y + h·φ1(hJ)·(f + D2) + h²·φ2(hJ)·v,        D3 = g(h, U3)
//!   y1 = y + h·φ1(hJ)·f + h²·φ2(hJ)·v + h·(16φ3 − 48φ4)(hJ)·D2 + h·(12φ4 − 2φ3)(hJ)·D3
//!   error estimate h·φ4(hJ)·(12·D3 − 48·D2)
//!
//! (φ2(hJ/2) is taken as φ2(hJ) in U2: v is zero where the inputs are held, and the
//! difference is of the order of the estimate otherwise.)
//!
//! A linear problem with constant forcing is integrated exactly, whatever its stiffness
//! and the step: the error estimate sees the nonlinearity alone. That makes it the step
//! for a short interval that starts with a jump of the inputs (a coupled master's held
//! load), whose stiff transient a Rosenbrock method resolves in many short steps.
//!
//! The φ functions act on vectors in the coordinates of the error weights (`scale`), where
//! the norm of hJ is what the step's stiffness is to the error control: by their Taylor
//! series up to [`SERIES_NORM`] (a few dozen matrix–vector products), and beyond as
//! matrices, by scaling and squaring ([`phi_functions`]).
//!
//! Besides its error estimate e, a step reports e^(hJ)·e: what that error becomes one more
//! step later under the linearization. In a stiff component it has died out; in an
//! oscillating or slow one it is still there. A step after a jump of the inputs is judged
//! on it: the error it leaves at the next communication point.

use super::{Linearization, Matrix, OdeProblem, Stats, Vector};

/// The largest ∞-norm of h·J, in the coordinates of the error weights, for which the
/// series are summed. Their largest term is then at most 8^8/8! ≈ 416 times the vector:
/// cancellation leaves an error below 1e-11 of it (tested), which in the error weights'
/// units is far below the tolerance. Beyond, the matrices.
pub const SERIES_NORM: f64 = 8.0;

/// Terms of a series at most: at norm 8, 8^60/60! is below 1e-27.
/// (Its stopping rule, below, ends it sooner: at norm 6, after about 35 terms.)
const MAX_TERMS: usize = 60;

/// Which φ functions to apply: bit k for φ_k (k = 0 … 4), bit 5 for φ1 of the half matrix.
pub type Wanted = u8;
/// All six.
#[cfg(test)]
const ALL: Wanted = 0b11_1111;
const PHI: [Wanted; 5] = [1, 1 << 1, 1 << 2, 1 << 3, 1 << 4];
const PHI1_HALF: Wanted = 1 << 5;

/// φ0 … φ4 of `b` applied to `w`, and φ1(b/2) applied to `w`, those `wanted` (the others
/// left zero), from one sequence of powers b^j·w; `b`'s ∞-norm must be at most
/// [`SERIES_NORM`].
pub fn phi_actions<const N: usize>(b: &Matrix<N>, w: &Vector<N>, wanted: Wanted) -> [Vector<N>; 6] {
    let mut out = [Vector::<N>::zeros(); 6];
    let mut power = *w;
    // 1/(j + k)! for k = 0 … 4, and 2^-j/(j + 1)!, at j = 0.
    let mut coefficients = [1.0, 1.0, 0.5, 1.0 / 6.0, 1.0 / 24.0, 1.0];
    let size = w.amax();
    for j in 0..MAX_TERMS {
        let mut largest = 0.0f64;
        for k in 0..6 {
            if wanted & (1 << k) != 0 {
                out[k] += power * coefficients[k];
                largest = largest.max(coefficients[k]);
            }
        }
        power = times(b, &power);
        for k in 0..5 {
            coefficients[k] /= (j + k + 1) as f64;
        }
        coefficients[5] *= 0.5 / (j + 2) as f64;
        // The next term of every wanted series is below 1e-15 of the vector: in the error
        // weights' units, where the tolerance is 1, far below anything the step resolves.
        if power.amax() * largest <= 1e-15 * size {
            break;
        }
    }
    out
}

/// b·x, written out so that it inlines into the series' loop (nalgebra's generic product
/// is a call per term there: a third of the step's time).
#[inline(always)]
fn times<const N: usize>(b: &Matrix<N>, x: &Vector<N>) -> Vector<N> {
    let mut out = Vector::<N>::zeros();
    for j in 0..N {
        let xj = x[j];
        for i in 0..N {
            out[i] += b[(i, j)] * xj;
        }
    }
    out
}

/// B = S⁻¹·hJ·S with S = diag(`scale`): h·J in the coordinates of the error weights, where
/// φ(hJ)·w = S·φ(B)·S⁻¹·w.
pub fn balanced<const N: usize>(dfdy: &Matrix<N>, h: f64, scale: &Vector<N>) -> Matrix<N> {
    let mut b = dfdy * h;
    for i in 0..N {
        for j in 0..N {
            b[(i, j)] *= scale[j] / scale[i];
        }
    }
    b
}

/// The ∞-norm (the largest row sum of magnitudes), by which the series are judged.
pub fn row_norm<const N: usize>(b: &Matrix<N>) -> f64 {
    (0..N).map(|i| b.row(i).abs().sum()).fold(0.0, f64::max)
}

/// φ0(A) = e^A, φ1(A), …, φ4(A) as matrices, and φ1(A/2).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Phi<const N: usize> {
    pub phi: [Matrix<N>; 5],
    pub phi1_half: Matrix<N>,
}

/// Degree of the Taylor polynomial of φ4 on a/2^s, whose 1-norm is at most 1/2: its
/// truncation error is below 2^-53 relative to φ4(0) = 1/24.
const TAYLOR_DEGREE: usize = 14;

/// The φ functions of `a` as matrices, by scaling and squaring: the Taylor polynomial of φ4
/// at X = a/2^s, φ3 … φ0 from it (φ_k = I/k! + X·φ_(k+1)), then s ≥ 1 doublings (Skaflestad
/// and Wright, Appl. Numer. Math. 59 (2009) 783–799),
///
///   φ_k(2X) = 2^-k·(φ0(X)·φ_k(X) + Σ_(j=1..k) φ_j(X)/(k − j)!),
///
/// the last of which starts from the functions of a/2.
pub fn phi_functions<const N: usize>(a: &Matrix<N>) -> Option<Phi<N>> {
    let norm = a.column_iter().map(|c| c.abs().sum()).fold(0.0, f64::max);
    if !norm.is_finite() {
        return None;
    }
    let doublings = (norm / 0.5).log2().ceil().clamp(1.0, 1000.0) as i32;
    let x = a * 0.5f64.powi(doublings);
    let identity = Matrix::<N>::identity();
    let factorial = |n: usize| (1..=n).map(|k| k as f64).product::<f64>();
    let mut phi4 = identity / factorial(TAYLOR_DEGREE + 4);
    for j in (0..TAYLOR_DEGREE).rev() {
        phi4 = x * phi4 + identity / factorial(j + 4);
    }
    let phi3 = identity / 6.0 + x * phi4;
    let phi2 = identity / 2.0 + x * phi3;
    let phi1 = identity + x * phi2;
    let phi0 = identity + x * phi1;
    let mut p = [phi0, phi1, phi2, phi3, phi4];
    let mut phi1_half = phi1;
    for _ in 0..doublings {
        phi1_half = p[1];
        let [e, p1, p2, p3, p4] = p;
        p = [
            e * e,
            (e * p1 + p1) * 0.5,
            (e * p2 + p1 + p2) * 0.25,
            (e * p3 + p1 * 0.5 + p2 + p3) * 0.125,
            (e * p4 + p1 * (1.0 / 6.0) + p2 * 0.5 + p3 + p4) * 0.0625,
        ];
    }
    let finite = p.iter().chain([&phi1_half]).all(|m| m.iter().all(|v| v.is_finite()));
    finite.then_some(Phi { phi: p, phi1_half })
}

/// The φ functions of one matrix B, applied to vectors: φ0 … φ4 of B and φ1 of B/2.
enum PhiOf<const N: usize> {
    Series(Matrix<N>),
    Matrices(Phi<N>),
}

impl<const N: usize> PhiOf<N> {
    fn new(b: Matrix<N>) -> Option<Self> {
        if row_norm(&b) <= SERIES_NORM {
            Some(PhiOf::Series(b))
        } else {
            phi_functions(&b).map(PhiOf::Matrices)
        }
    }

    fn apply(&self, w: &Vector<N>, wanted: Wanted) -> [Vector<N>; 6] {
        match self {
            PhiOf::Series(b) => phi_actions(b, w, wanted),
            PhiOf::Matrices(p) => {
                let mut out = [Vector::<N>::zeros(); 6];
                for (k, m) in p.phi.iter().chain([&p.phi1_half]).enumerate() {
                    if wanted & (1 << k) != 0 {
                        out[k] = m * w;
                    }
                }
                out
            }
        }
    }
}

/// An EXPRB43 step: the new state, the error estimate e, and e^(hJ)·e.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExponentialStep<const N: usize> {
    pub y: Vector<N>,
    pub error: Vector<N>,
    pub error_one_step_later: Vector<N>,
}

/// One EXPRB43 step of size h from (t, y), linearized at (t, y) by `lin`, with `b` =
/// [`balanced`]`(J, h, scale)` and `scale` the error weights; `None` where a state or a
/// matrix function is not finite.
#[allow(clippy::too_many_arguments)]
pub fn exprb43_step<const N: usize, P: OdeProblem<N>>(
    problem: &P,
    t: f64,
    y: &Vector<N>,
    h: f64,
    lin: &Linearization<N>,
    b: Matrix<N>,
    scale: &Vector<N>,
    stats: &mut Stats,
) -> Option<ExponentialStep<N>> {
    let functions = PhiOf::new(b)?;
    let phi = |w: &Vector<N>, wanted: Wanted| -> [Vector<N>; 6] {
        let mut out = functions.apply(&w.component_div(scale), wanted);
        for (k, v) in out.iter_mut().enumerate() {
            if wanted & (1 << k) != 0 {
                *v = v.component_mul(scale);
            }
        }
        out
    };
    let finite = |v: &Vector<N>| v.iter().all(|x| x.is_finite());
    let remainder = |tau: f64, u: &Vector<N>, f_u: Vector<N>| f_u - lin.f - lin.dfdy * (u - y) - lin.dfdt * tau;
    let of_f = phi(&lin.f, PHI[1] | PHI1_HALF);
    let ramp = if lin.dfdt.iter().all(|&x| x == 0.0) { Vector::zeros() } else { phi(&lin.dfdt, PHI[2])[2] };
    let u2 = y + of_f[5] * (0.5 * h) + ramp * (0.25 * h * h);
    if !finite(&u2) {
        return None;
    }
    stats.rhs_evaluations += 1;
    let d2 = remainder(0.5 * h, &u2, problem.rhs(t + 0.5 * h, &u2));
    let base = y + of_f[1] * h + ramp * (h * h);
    let u3 = base + phi(&d2, PHI[1])[1] * h;
    if !finite(&u3) {
        return None;
    }
    stats.rhs_evaluations += 1;
    let d3 = remainder(h, &u3, problem.rhs(t + h, &u3));
    // y1 = base + h·(φ3·a + φ4·b) with a = 16·D2 − 2·D3, b = 12·D3 − 48·D2; e = h·φ4·b.
    let (a, b) = (d2 * 16.0 - d3 * 2.0, d3 * 12.0 - d2 * 48.0);
    let error = phi(&b, PHI[4])[4] * h;
    let y_new = base + phi(&a, PHI[3])[3] * h + error;
    let error_one_step_later = phi(&error, PHI[0])[0];
    (finite(&y_new) && finite(&error_one_step_later)).then_some(ExponentialStep {
        y: y_new,
        error,
        error_one_step_later,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// φ_k(z) = (e^z − Σ_(j<k) z^j/j!)/z^k for a scalar z, by its series where that form
    /// would cancel.
    fn scalar_phi(k: usize, z: f64) -> f64 {
        if z.abs() < 1.0 {
            let mut sum = 0.0;
            let mut term = 1.0 / (1..=k).map(|i| i as f64).product::<f64>();
            for j in 0..30 {
                sum += term;
                term *= z / (j + k + 1) as f64;
            }
            return sum;
        }
        let mut partial = 0.0;
        let mut term = 1.0;
        for j in 0..k {
            partial += term;
            term *= z / (j + 1) as f64;
        }
        (z.exp() - partial) / z.powi(k as i32)
    }

    #[test]
    fn the_series_give_the_phi_functions_of_a_diagonal_matrix() {
        let zs = [-8.0, -2.5, -1.0, -1e-3, 0.0, 0.3, 8.0];
        let b = Matrix::<7>::from_diagonal(&Vector::<7>::from_column_slice(&zs));
        let w = Vector::<7>::from_column_slice(&[1.0, -2.0, 3e-6, 0.25, 0.5, 7.0, -1.0]);
        let out = phi_actions(&b, &w, ALL);
        for (i, &z) in zs.iter().enumerate() {
            for k in 0..5 {
                let exact = scalar_phi(k, z) * w[i];
                // The series stops where its terms fall below 1e-15 of the vector's largest
                // component; at z = -8 it cancels 416-fold: within 1e-11 of the vector.
                let bound = 4e-15 * exact.abs() + 1e-11 * w.amax();
                assert!((out[k][i] - exact).abs() <= bound, "phi_{k}({z}): {} against {exact}", out[k][i]);
            }
            let half = scalar_phi(1, z / 2.0) * w[i];
            assert!((out[5][i] - half).abs() <= 4e-15 * half.abs() + 1e-11 * w.amax(), "phi_1({z}/2)");
        }
    }

    #[test]
    fn the_matrix_phi_functions_of_a_diagonal_matrix_are_the_scalar_functions() {
        let zs = [-2000.0, -25.0, -1.0, -1e-3, 0.0, 0.3, 2.0];
        let a = Matrix::<7>::from_diagonal(&Vector::<7>::from_column_slice(&zs));
        let p = phi_functions(&a).unwrap();
        for (i, &z) in zs.iter().enumerate() {
            for k in 0..5 {
                let exact = scalar_phi(k, z);
                let got = p.phi[k][(i, i)];
                assert!((got - exact).abs() <= 1e-12 * exact.abs(), "phi_{k}({z}): {got} against {exact}");
            }
            let half = scalar_phi(1, z / 2.0);
            assert!((p.phi1_half[(i, i)] - half).abs() <= 1e-12 * half.abs(), "phi_1({z}/2)");
        }
    }

    #[test]
    fn series_and_matrices_agree_on_a_full_matrix() {
        // A damped oscillator's block and a coupling, norm below SERIES_NORM.
        let b = Matrix::<3>::new(0.0, 1.2, 0.1, -1.5, -2.5, 0.3, 0.2, -0.4, -0.7);
        let w = Vector::<3>::new(0.3, -1.0, 2.0);
        let series = phi_actions(&b, &w, ALL);
        let p = phi_functions(&b).unwrap();
        for k in 0..5 {
            let m = p.phi[k] * w;
            assert!((series[k] - m).norm() <= 1e-14 * m.norm(), "phi_{k}: {} against {m}", series[k]);
        }
        assert!((series[5] - p.phi1_half * w).norm() <= 1e-14 * w.norm());
    }

    #[test]
    fn the_series_of_phi0_is_the_matrix_exponential_of_a_damped_oscillator() {
        let (w, zeta, h) = (2.0 * std::f64::consts::PI * 1500.0, 0.3, 2e-4);
        let b = Matrix::<2>::new(0.0, h * w, -w * h, -2.0 * zeta * w * h);
        assert!(b.row_iter().map(|r| r.abs().sum()).fold(0.0, f64::max) <= SERIES_NORM);
        let e = b.exp();
        let x = Vector::<2>::new(1.0, -0.5);
        let out = phi_actions(&b, &x, ALL);
        assert!((out[0] - e * x).norm() <= 1e-14 * (e * x).norm());
        let phi1 = b.try_inverse().unwrap() * (e - Matrix::<2>::identity());
        assert!((out[1] - phi1 * x).norm() <= 1e-14 * (phi1 * x).norm());
    }

    /// y' = J·y + c, linear with constant forcing: one step is exact.
    struct Linear {
        j: Matrix<3>,
        c: Vector<3>,
    }

    impl OdeProblem<3> for Linear {
        fn rhs(&self, _t: f64, y: &Vector<3>) -> Vector<3> {
            self.j * y + self.c
        }
        fn linearize(&self, t: f64, y: &Vector<3>) -> Linearization<3> {
            Linearization { f: self.rhs(t, y), dfdy: self.j, dfdt: Vector::zeros() }
        }
    }

    #[test]
    fn a_stiff_linear_problem_is_integrated_exactly_in_one_step() {
        // Stiff: h·λ = -3.75 on the first component, far outside any explicit method's range.
        let j = Matrix::<3>::new(-2.5e5, 1e3, 0.0, 0.0, -400.0, 10.0, 0.0, 0.0, -1.0);
        let p = Linear { j, c: Vector::<3>::new(1.0, 2.0, 3.0) };
        let (y0, h) = (Vector::<3>::new(1e-3, -2e-3, 0.5), 1.5e-5);
        let lin = p.linearize(0.0, &y0);
        // By the series (h·λ = -3.75 at 1.5e-5 s), and by the matrices (ten and a thousand
        // times the step).
        for h in [h, 10.0 * h, 1000.0 * h] {
            let mut stats = Stats::default();
            let step = exprb43_step(
                &p,
                0.0,
                &y0,
                h,
                &lin,
                balanced(&lin.dfdy, h, &Vector::from_element(1.0)),
                &Vector::from_element(1.0),
                &mut stats,
            )
            .unwrap();
            let e = (j * h).exp();
            let phi1 = (j * h).try_inverse().unwrap() * (e - Matrix::<3>::identity());
            let exact = e * y0 + phi1 * p.c * h;
            assert!((step.y - exact).norm() <= 1e-12 * exact.norm(), "h = {h}: {} against {exact}", step.y);
            assert!(step.error.norm() <= 1e-12 * exact.norm(), "a linear problem leaves no remainder: {}", step.error);
            assert_eq!(stats.rhs_evaluations, 2);
        }
    }

    /// y' = −y², y(0) = 1: y = 1/(1 + t).
    struct Riccati;

    impl OdeProblem<1> for Riccati {
        fn rhs(&self, _t: f64, y: &Vector<1>) -> Vector<1> {
            -y.component_mul(y)
        }
        fn linearize(&self, t: f64, y: &Vector<1>) -> Linearization<1> {
            Linearization { f: self.rhs(t, y), dfdy: Matrix::<1>::new(-2.0 * y[0]), dfdt: Vector::zeros() }
        }
    }

    #[test]
    fn exprb43_has_order_four_and_its_estimate_order_three() {
        let one_step = |h: f64| {
            let y0 = Vector::<1>::new(1.0);
            let lin = Riccati.linearize(0.0, &y0);
            let step =
                exprb43_step(&Riccati, 0.0, &y0, h, &lin, balanced(&lin.dfdy, h, &y0), &y0, &mut Stats::default())
                    .unwrap();
            // One step later under y' = J·y, J = -2: the error shrinks by e^(-2h).
            assert!((step.error_one_step_later[0] - (-2.0 * h).exp() * step.error[0]).abs() <= 1e-15);
            ((step.y[0] - 1.0 / (1.0 + h)).abs(), step.error[0].abs())
        };
        let (e1, d1) = one_step(0.04);
        let (e2, d2) = one_step(0.02);
        // Local errors: O(h^5) for the method, O(h^4) for the estimate.
        let (order, estimate_order) = ((e1 / e2).log2(), (d1 / d2).log2());
        assert!((4.6..5.4).contains(&order), "local error order {order}");
        assert!((3.6..4.4).contains(&estimate_order), "estimate order {estimate_order}");
    }
}
