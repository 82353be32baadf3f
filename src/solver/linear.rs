//! Solves with W = α·I − J, the matrix of every stage of a linearly implicit
//! method (α = 1/(h·γ)).
//!
//! A second-order system written in first-order form, y = (q, v, θ) with
//! q' = v and a clock θ whose rate does not depend on y, has
//!
//! ```text
//!     J = | 0  I  0 |        W x = r  ⇔   x_θ = r_θ / α
//!         | A  B  c |                      (α·I − B − A/α) x_v = r_v + c·x_θ + A·r_q/α
//!         | 0  0  0 |                      x_q = (r_q + x_v) / α
//! ```
//!
//! so one 3×3 inverse replaces the 7×7 factorization.

use nalgebra::{Const, Matrix3, Vector3, LU};

use super::{Factorizable, Matrix, Vector};

/// What ∂f/∂y always looks like.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JacobianShape {
    /// No known structure.
    General,
    /// y = (q, v, θ), q, v ∈ ℝ³ (N = 7): the rows of q are (0, I, 0) and the row of θ is
    /// zero. For another N the general factorization is used.
    SecondOrderWithClock,
}

/// The dimension of [`JacobianShape::SecondOrderWithClock`].
const SECOND_ORDER_WITH_CLOCK: usize = 7;

/// W = α·I − J, factorized once per step and solved once per stage.
#[derive(Clone, Debug)]
pub enum ShiftedJacobian<const N: usize>
where
    Const<N>: Factorizable,
{
    General(LU<f64, Const<N>, Const<N>>),
    SecondOrderWithClock {
        /// 1/α.
        inv_alpha: f64,
        /// ∂v'/∂q.
        a: Matrix3<f64>,
        /// ∂v'/∂θ.
        c: Vector3<f64>,
        /// (α·I − B − A/α)⁻¹ with B = ∂v'/∂v, in closed form: a 3×3 inverse costs less
        /// than its LU and the six solves after it. `None` when it is singular.
        schur_inverse: Option<Matrix3<f64>>,
    },
}

impl<const N: usize> ShiftedJacobian<N>
where
    Const<N>: Factorizable,
{
    pub fn new(alpha: f64, j: &Matrix<N>, shape: JacobianShape) -> Self {
        match shape {
            JacobianShape::SecondOrderWithClock if N == SECOND_ORDER_WITH_CLOCK => {
                debug_assert!(has_second_order_shape(j), "Jacobian without the shape it claims: {j}");
                let a: Matrix3<f64> = j.fixed_view::<3, 3>(3, 0).into_owned();
                let b: Matrix3<f64> = j.fixed_view::<3, 3>(3, 3).into_owned();
                let c: Vector3<f64> = j.fixed_view::<3, 1>(3, 6).into_owned();
                // A singular W is reported by `solve`, as the general LU does.
                let schur_inverse = (Matrix3::identity() * alpha - b - a / alpha).try_inverse();
                ShiftedJacobian::SecondOrderWithClock { inv_alpha: 1.0 / alpha, a, c, schur_inverse }
            }
            _ => ShiftedJacobian::General((Matrix::<N>::identity() * alpha - j).lu()),
        }
    }

    /// x with W·x = r; `None` when W is singular.
    #[inline]
    pub fn solve(&self, r: &Vector<N>) -> Option<Vector<N>> {
        match self {
            ShiftedJacobian::General(lu) => lu.solve(r),
            ShiftedJacobian::SecondOrderWithClock { inv_alpha, a, c, schur_inverse } => {
                let schur_inverse = schur_inverse.as_ref()?;
                let r_q: Vector3<f64> = r.fixed_rows::<3>(0).into_owned();
                let r_v: Vector3<f64> = r.fixed_rows::<3>(3).into_owned();
                let x_theta = r[6] * inv_alpha;
                let x_v = schur_inverse * (r_v + c * x_theta + a * (r_q * *inv_alpha));
                let x_q = (r_q + x_v) * *inv_alpha;
                // N is 7 here (see `new`).
                let mut x = Vector::<N>::zeros();
                x.fixed_rows_mut::<3>(0).copy_from(&x_q);
                x.fixed_rows_mut::<3>(3).copy_from(&x_v);
                x[6] = x_theta;
                Some(x)
            }
        }
    }
}

fn has_second_order_shape<const N: usize>(j: &Matrix<N>) -> bool {
    (0..3).all(|i| (0..N).all(|m| j[(i, m)] == if m == i + 3 { 1.0 } else { 0.0 }))
        && j.row(6).iter().all(|&x| x == 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    type State = Vector<7>;
    type Jacobian = Matrix<7>;

    fn second_order_jacobian(seed: u64) -> Jacobian {
        let mut j = Jacobian::zeros();
        let mut x = seed;
        let mut next = || {
            x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for i in 0..3 {
            j[(i, i + 3)] = 1.0;
            for m in 3..7 {
                j[(i + 3, m - 3)] = -1e8 * next();
                j[(i + 3, m)] = 1e4 * next();
            }
        }
        j
    }

    #[test]
    fn the_structured_solve_agrees_with_a_full_lu() {
        for seed in 0..50 {
            let j = second_order_jacobian(seed);
            for alpha in [1e2, 4e4, 4e7] {
                let r = State::from_fn(|i, _| (i as f64 + 1.0) * if i < 3 { 1e-6 } else { 1.0 });
                let full = ShiftedJacobian::new(alpha, &j, JacobianShape::General).solve(&r).unwrap();
                let fast = ShiftedJacobian::new(alpha, &j, JacobianShape::SecondOrderWithClock).solve(&r).unwrap();
                let w = Jacobian::identity() * alpha - j;
                // The structured solve satisfies W·x = r to rounding, row by row ...
                let residual = w * fast - r;
                let scale = w.abs() * fast.abs() + r.abs();
                for i in 0..7 {
                    assert!(residual[i].abs() <= 1e-12 * scale[i], "seed {seed} α {alpha} row {i}: {residual}");
                }
                // ... and agrees normwise with partial-pivoting LU of the whole matrix.
                assert!((full - fast).amax() <= 1e-9 * fast.amax(), "seed {seed} α {alpha}: {full} vs {fast}");
            }
        }
    }

    #[test]
    fn a_singular_matrix_gives_none() {
        // α·I − B − A/α = 0 for B = α·I/2, A = α²·I/2.
        let alpha = 10.0;
        let mut j = Jacobian::zeros();
        for i in 0..3 {
            j[(i, i + 3)] = 1.0;
            j[(i + 3, i)] = alpha * alpha / 2.0;
            j[(i + 3, i + 3)] = alpha / 2.0;
        }
        let r = State::repeat(1.0);
        assert!(ShiftedJacobian::new(alpha, &j, JacobianShape::SecondOrderWithClock).solve(&r).is_none());
        assert!(ShiftedJacobian::new(alpha, &j, JacobianShape::General).solve(&r).is_none());
    }
}
