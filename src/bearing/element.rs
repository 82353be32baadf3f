//! The bearing as a force element, for rotor models that carry the journal's mass
//! (sabb_element.fmu): the journal's displacement q and velocity v relative to the
//! housing in, the bearing force and its exact partial derivatives out. The same
//! contact law and damping law as the equations of motion ([`super::dynamics`]):
//!
//!   F_t = F_b(q, θ_s) + C(q, θ_s)·v,    C = σ·diag(k(q, θ_s))                 (eq. 13, 22)
//!
//! with k the tangent diagonal or the regularised secant stiffness (`damping_law`).
//! F_b and F_t are the forces of the journal on the bearing; the journal feels −F_t.

use nalgebra::{Matrix3, Vector3};

use super::contact::{Angles, Bearing, EXACT_MIN_DEFORMATION, SECANT_MIN_DISPLACEMENT};
use super::params::DampingLaw;

/// The force element's forces at one configuration, without their derivatives: what an
/// exchange needs, at the cost of one right-hand side of sabb's equations of motion.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ElementForce {
    /// Ball restoring force F_b (N), eq. 13.
    pub restoring_force: Vector3<f64>,
    /// Total force F_t = F_b + C·v (N).
    pub transmitted_force: Vector3<f64>,
    /// The damping coefficients, the diagonal of C = ∂F_t/∂v (N·s/m).
    pub damping: Vector3<f64>,
}

/// The force element's outputs at one configuration, with their partial derivatives.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ElementForces {
    /// Ball restoring force F_b (N), eq. 13.
    pub restoring_force: Vector3<f64>,
    /// Total force F_t = F_b + C·v (N).
    pub transmitted_force: Vector3<f64>,
    /// ∂F_b/∂q, the tangent stiffness K_t (N/m).
    pub restoring_stiffness: Matrix3<f64>,
    /// ∂F_t/∂q = K_t + σ·diag(v)·∂k/∂q (N/m).
    pub stiffness: Matrix3<f64>,
    /// ∂F_t/∂v = C, diagonal (N·s/m).
    pub damping: Vector3<f64>,
}

impl ElementForces {
    /// The forces alone: the same bits as [`Bearing::element_force`] at the same point.
    pub fn force(&self) -> ElementForce {
        ElementForce {
            restoring_force: self.restoring_force,
            transmitted_force: self.transmitted_force,
            damping: self.damping,
        }
    }
}

impl Bearing {
    /// F_b, F_t and C at the angles of θ_s, as the equations of motion form them
    /// ([`Bearing::contact_response`]).
    pub fn element_force(&self, q: &Vector3<f64>, v: &Vector3<f64>, angles: &Angles) -> ElementForce {
        let r = self.contact_response(q, angles);
        let (f_b, damping) = (r.restoring_force, r.damping);
        ElementForce { restoring_force: f_b, transmitted_force: f_b + damping.component_mul(v), damping }
    }

    /// F_b, F_t and their exact derivatives in q and v at the angles of θ_s.
    pub fn element_forces(&self, q: &Vector3<f64>, v: &Vector3<f64>, angles: &Angles) -> ElementForces {
        let contact = self.contact_jacobian_floored(q, angles, EXACT_MIN_DEFORMATION);
        let (f_b, k_t) = (contact.force, contact.tangent);
        let sigma = self.params().sigma;
        let (stiffness, by_displacement) = match self.params().damping_law {
            DampingLaw::Tangent => (k_t.diagonal(), contact.diagonal_by_displacement),
            DampingLaw::Secant => self.secant_and_derivative(q, angles, &f_b, &k_t, &contact.diagonal_by_displacement),
        };
        let damping = sigma * stiffness;
        let mut d_ft = k_t;
        for k in 0..3 {
            for m in 0..3 {
                d_ft[(k, m)] += sigma * v[k] * by_displacement[(k, m)];
            }
        }
        ElementForces {
            restoring_force: f_b,
            transmitted_force: f_b + damping.component_mul(v),
            restoring_stiffness: k_t,
            stiffness: d_ft,
            damping,
        }
    }

    /// The regularised secant stiffness k (as the equations of motion use it) and
    /// `[(k, m)]` = ∂k_k/∂q_m. Where k_k = (F_k(q) − F_k(q⁰))/q_k with q⁰ = q but
    /// q⁰_k = 0: ∂k_k/∂q_m = (K_t,km(q) − [m ≠ k]·K_t,km(q⁰))/q_k − [m = k]·k_k/q_k.
    /// Where |q_k| is too small, k_k is the tangent diagonal and so is its derivative.
    fn secant_and_derivative(
        &self,
        q: &Vector3<f64>,
        angles: &Angles,
        f_b: &Vector3<f64>,
        k_t: &Matrix3<f64>,
        diagonal_by_displacement: &Matrix3<f64>,
    ) -> (Vector3<f64>, Matrix3<f64>) {
        let stiffness = self.secant_from(q, angles, f_b, &k_t.diagonal());
        let mut derivative = Matrix3::zeros();
        for k in 0..3 {
            if q[k].abs() > SECANT_MIN_DISPLACEMENT {
                let mut q0 = *q;
                q0[k] = 0.0;
                let k_t0 = self.contact_jacobian_floored(&q0, angles, EXACT_MIN_DEFORMATION).tangent;
                for m in 0..3 {
                    derivative[(k, m)] =
                        if m == k { (k_t[(k, k)] - stiffness[k]) / q[k] } else { (k_t[(k, m)] - k_t0[(k, m)]) / q[k] };
                }
            } else {
                for m in 0..3 {
                    derivative[(k, m)] = diagonal_by_displacement[(k, m)];
                }
            }
        }
        (stiffness, derivative)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bearing::{BearingParams, Spall};

    /// The FMU takes the forces from `element_forces` when a derivative is asked for
    /// first, and from `element_force` otherwise: both must give the same bits, or an
    /// output would depend on the order of the calls.
    #[test]
    fn the_forces_are_the_same_bits_with_or_without_derivatives() {
        let mut seed = 0x2545_F491_4F6C_DD1Du64;
        let mut uniform = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for damping_law in [DampingLaw::Tangent, DampingLaw::Secant] {
            for depth in [0.0, 5e-6] {
                let spall_or = Spall { depth, width: 0.3, ..Default::default() };
                let b =
                    Bearing::new(BearingParams { damping_law, spall_or, p_irw: 1e-6, n_irw: 7, ..Default::default() });
                for _ in 0..5000 {
                    let q = Vector3::new(20e-6 * uniform(), 20e-6 * uniform() + 10e-6, 10e-6 * uniform());
                    let v = Vector3::new(uniform(), uniform(), uniform()) * 1e-2;
                    let theta = 10.0 * uniform();
                    assert_eq!(
                        b.element_force(&q, &v, &b.angles(theta)),
                        b.element_forces(&q, &v, &b.angles(theta)).force()
                    );
                }
            }
        }
    }

    fn central_difference(f: impl Fn(&Vector3<f64>) -> Vector3<f64>, x: &Vector3<f64>, h: f64) -> Matrix3<f64> {
        let mut j = Matrix3::zeros();
        for m in 0..3 {
            let (mut plus, mut minus) = (*x, *x);
            plus[m] += h;
            minus[m] -= h;
            j.set_column(m, &((f(&plus) - f(&minus)) / (2.0 * h)));
        }
        j
    }

    #[test]
    fn stiffness_is_the_derivative_of_the_total_force_for_both_damping_laws() {
        for law in [DampingLaw::Tangent, DampingLaw::Secant] {
            let bearing = Bearing::new(BearingParams { damping_law: law, ..BearingParams::default() });
            let (q, v, theta) = (Vector3::new(1.3e-6, 17e-6, 3e-6), Vector3::new(2e-3, -1e-3, 4e-3), 0.37);
            let e = bearing.element_forces(&q, &v, &bearing.angles(theta));
            let fd = central_difference(
                |x| bearing.element_forces(x, &v, &bearing.angles(theta)).transmitted_force,
                &q,
                1e-11,
            );
            let scale = e.stiffness.abs().max();
            assert!((e.stiffness - fd).abs().max() <= 1e-6 * scale, "{law:?}: {} vs {fd}", e.stiffness);
        }
    }

    #[test]
    fn the_force_alone_is_the_force_with_derivatives() {
        for law in [DampingLaw::Tangent, DampingLaw::Secant] {
            let bearing = Bearing::new(BearingParams { damping_law: law, ..BearingParams::default() });
            let (q, v, theta) = (Vector3::new(1.3e-6, 17e-6, 3e-6), Vector3::new(2e-3, -1e-3, 4e-3), 0.37);
            let (cheap, full) = (
                bearing.element_force(&q, &v, &bearing.angles(theta)),
                bearing.element_forces(&q, &v, &bearing.angles(theta)),
            );
            assert!((cheap.restoring_force - full.restoring_force).norm() <= 1e-12 * full.restoring_force.norm());
            assert!((cheap.transmitted_force - full.transmitted_force).norm() <= 1e-12 * full.transmitted_force.norm());
            assert!((cheap.damping - full.damping).norm() <= 1e-12 * full.damping.norm());
        }
    }

    #[test]
    fn force_element_agrees_with_the_equations_of_motion() {
        let bearing = Bearing::new(BearingParams::default());
        let (q, v, theta) = (Vector3::new(0.2e-6, 17e-6, 3e-6), Vector3::new(2e-3, -1e-3, 4e-3), 1.1);
        let e = bearing.element_forces(&q, &v, &bearing.angles(theta));
        let y = crate::bearing::dynamics::state(q, v, theta);
        let eval = bearing.evaluate(&y, &crate::bearing::Inputs::default(), &bearing.angles(theta));
        assert!((e.restoring_force - eval.restoring_force).norm() <= 1e-12 * eval.restoring_force.norm());
        let ft = eval.transmitted_force(&v);
        assert!((e.transmitted_force - ft).norm() <= 1e-12 * ft.norm());
    }
}
