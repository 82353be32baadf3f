//! Static equilibrium F_b(q0) = external load (the paper's initial condition, its ref. [25]).
//!
//! The contact energy U(q) = Σ (2/5)·K·δ^(5/2) is convex in q (δ is the positive
//! part of a norm of an affine map), and F_b = ∇U. Newton's method on the
//! analytic tangent stiffness with an Armijo line search on U(q) − F·q therefore
//! converges from q = 0, also when q = 0 has no ball in contact (clearance) or
//! every ball only just touching (P_n = 0, no load).

use nalgebra::Vector3;

use super::contact::{Angles, Bearing};
use super::dynamics::Inputs;
use super::params::BearingError;

/// Largest number of Newton iterations.
pub const MAX_ITERATIONS: usize = 200;

/// The converged equilibrium.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Equilibrium {
    /// Displacement q0 (m).
    pub displacement: Vector3<f64>,
    /// Norm of F_b(q0) − external force (N).
    pub residual: f64,
    pub iterations: usize,
}

impl Bearing {
    /// Solves F_b(q) = (F_x + F_u sin θ_s, F_y + M g + F_u cos θ_s, F_z) at shaft angle
    /// `theta_s` and inputs `u`, starting from q = 0: sabb.fmu's starting point.
    pub fn static_equilibrium(&self, theta_s: f64, u: &Inputs) -> Result<Equilibrium, BearingError> {
        let p = self.params();
        let angles = &self.angles(theta_s);
        let load = |q: &Vector3<f64>| self.external_force(q, angles, u);
        let scale = load(&Vector3::zeros()).norm().max(p.mass * p.g.abs());
        self.equilibrium_of(angles, load, scale)
    }

    /// Solves F_b(q) = `load` at shaft angle `theta_s`, starting from q = 0: the journal
    /// displacement at which the balls carry a given static load (the force element's
    /// `delta_static`). The residual is within 1e-10 of |load|, or of 1 N for a smaller load.
    pub fn equilibrium_under(&self, theta_s: f64, load: &Vector3<f64>) -> Result<Equilibrium, BearingError> {
        self.equilibrium_of(&self.angles(theta_s), |_| *load, load.norm().max(1.0))
    }

    /// Newton's method for F_b(q) = load(q) from q = 0, done when the residual is within
    /// 1e-10·`scale` (N) and no longer shrinks.
    fn equilibrium_of(
        &self,
        angles: &Angles,
        load_at: impl Fn(&Vector3<f64>) -> Vector3<f64>,
        scale: f64,
    ) -> Result<Equilibrium, BearingError> {
        let p = self.params();
        let mut q = Vector3::zeros();
        let accept = 1e-10 * scale;
        // Regularisation for directions without contact stiffness: one ball at 1 nm.
        let mu_floor = 1.5 * p.k_contact * (1e-9f64).sqrt() * 1e-3;
        let mut best = f64::INFINITY;
        let mut previous = f64::INFINITY;
        for iteration in 0..MAX_ITERATIONS {
            let load = load_at(&q);
            let (f_b, k_t) = self.restoring_force_and_tangent(&q, angles);
            let residual = f_b - load;
            let norm = residual.norm();
            if !norm.is_finite() {
                break;
            }
            best = best.min(norm);
            // Done at the rounding floor: small enough, and Newton no longer gains.
            if norm <= 1e-3 * accept || (norm <= accept && norm > 0.25 * previous) {
                return Ok(Equilibrium { displacement: q, residual: norm, iterations: iteration });
            }
            previous = norm;
            let mu = mu_floor + 1e-12 * k_t.trace();
            let mut matrix = k_t;
            for i in 0..3 {
                matrix[(i, i)] += mu;
            }
            let step = match matrix.cholesky() {
                Some(ch) => -ch.solve(&residual),
                None => -residual / mu,
            };
            // Armijo backtracking on Π(q) = U(q) − load·q with the load frozen at q.
            let merit = |x: &Vector3<f64>| self.contact_energy(x, angles) - load.dot(x);
            let slope = residual.dot(&step);
            let pi0 = merit(&q);
            let mut alpha = 1.0;
            let mut moved = false;
            for _ in 0..60 {
                let trial = q + alpha * step;
                // Near the solution Π changes below its rounding; the residual still tells.
                let shrinks = || (self.restoring_force(&trial, angles) - load).norm() <= 0.5 * norm;
                if merit(&trial) <= pi0 + 1e-4 * alpha * slope || shrinks() {
                    moved = trial != q;
                    q = trial;
                    break;
                }
                alpha *= 0.5;
            }
            if !moved {
                // No representable progress: accept if the residual is already small enough.
                return if norm <= accept {
                    Ok(Equilibrium { displacement: q, residual: norm, iterations: iteration })
                } else {
                    Err(BearingError::EquilibriumNotFound { iterations: iteration, residual: norm })
                };
            }
        }
        let load = load_at(&q);
        let norm = (self.restoring_force(&q, angles) - load).norm();
        if norm <= accept {
            Ok(Equilibrium { displacement: q, residual: norm, iterations: MAX_ITERATIONS })
        } else {
            Err(BearingError::EquilibriumNotFound { iterations: MAX_ITERATIONS, residual: best.min(norm) })
        }
    }
}
