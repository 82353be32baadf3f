//! Equations of motion (eq. 20–25): unbalance, gravity, proportional damping.
//!
//! State y = (δx, δy, δz, δx', δy', δz', θ_s); θ_s is a state so that a
//! speed ramp within a step is integrated exactly.

use nalgebra::{SMatrix, SVector, Vector3};

use super::contact::{Angles, Bearing, ContactJacobian};
use super::params::DampingLaw;

/// Step of the forward difference in θ_s of the Jacobian (rad).
const THETA_DIFFERENCE: f64 = 1e-7;

/// Number of states.
pub const N_STATES: usize = 7;
/// The state vector (δx, δy, δz, δx', δy', δz', θ_s).
pub type State = SVector<f64, N_STATES>;
/// ∂f/∂y of the state equations.
pub type Jacobian = SMatrix<f64, N_STATES, N_STATES>;

/// The state equations y' = f(t, y) to first order about one point: what a
/// linearly implicit step needs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Linearization {
    /// f(t, y).
    pub f: State,
    /// ∂f/∂y at (t, y).
    pub dfdy: Jacobian,
    /// ∂f/∂t at (t, y).
    pub dfdt: State,
}

/// Displacement part of a state.
pub fn displacement(y: &State) -> Vector3<f64> {
    y.fixed_rows::<3>(0).into_owned()
}

/// Velocity part of a state.
pub fn velocity(y: &State) -> Vector3<f64> {
    y.fixed_rows::<3>(3).into_owned()
}

/// Shaft angle θ_s of a state.
pub fn shaft_angle(y: &State) -> f64 {
    y[6]
}

/// Assembles a state from its parts.
pub fn state(q: Vector3<f64>, v: Vector3<f64>, theta_s: f64) -> State {
    State::from_column_slice(&[q.x, q.y, q.z, v.x, v.y, v.z, theta_s])
}

/// External inputs: applied load (F_x, F_y, F_z) and shaft speed ω_s.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Inputs {
    pub force: Vector3<f64>,
    pub omega_s: f64,
}

/// Inputs linear in time over a step: `value` at `t0`, changing at `rate`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct InputRamp {
    pub t0: f64,
    pub value: Inputs,
    pub rate: Inputs,
}

impl InputRamp {
    /// Inputs held constant.
    pub fn constant(value: Inputs) -> Self {
        Self { t0: 0.0, value, rate: Inputs::default() }
    }

    /// The inputs at time t.
    #[inline]
    pub fn at(&self, t: f64) -> Inputs {
        let dt = t - self.t0;
        Inputs { force: self.value.force + self.rate.force * dt, omega_s: self.value.omega_s + self.rate.omega_s * dt }
    }
}

/// Everything the equations of motion compute at one state, for outputs and tests.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Evaluation {
    /// Ball restoring force F_b (N), eq. 13.
    pub restoring_force: Vector3<f64>,
    /// Diagonal of the tangent stiffness ∂F_b/∂q (N/m).
    pub tangent_diagonal: Vector3<f64>,
    /// Damping coefficients c_x, c_y, c_z (N·s/m), eq. 22.
    pub damping: Vector3<f64>,
    /// Acceleration (δx'', δy'', δz'') (m/s²), eq. 24–25.
    pub acceleration: Vector3<f64>,
}

/// What the balls do at one displacement δ and shaft angle θ_s: the part of an
/// [`Evaluation`] that depends on neither the velocity nor the inputs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactResponse {
    /// F_b (N).
    pub restoring_force: Vector3<f64>,
    /// Diagonal of ∂F_b/∂q (N/m).
    pub tangent_diagonal: Vector3<f64>,
    /// c_x, c_y, c_z (N·s/m).
    pub damping: Vector3<f64>,
}

impl Evaluation {
    /// Force transmitted to the housing at velocity v, F_b + C·q'.
    pub fn transmitted_force(&self, v: &Vector3<f64>) -> Vector3<f64> {
        self.restoring_force + self.damping.component_mul(v)
    }

    /// Whether the ball forces, the tangent stiffness and the acceleration are finite:
    /// every output is, when the state is too.
    pub fn finite(&self) -> bool {
        [self.restoring_force, self.acceleration, self.tangent_diagonal].iter().all(|v| v.iter().all(|x| x.is_finite()))
    }

    /// y' = f(t, y) at the state y and inputs u it was evaluated at.
    #[inline]
    pub fn state_derivative(&self, y: &State, u: &Inputs) -> State {
        let a = self.acceleration;
        State::from_column_slice(&[y[3], y[4], y[5], a.x, a.y, a.z, u.omega_s])
    }
}

impl Bearing {
    /// Unbalance force F_u = M·(e + sqrt(δx² + δy²))·ω_s² (eq. 23).
    pub fn unbalance_force(&self, q: &Vector3<f64>, omega_s: f64) -> f64 {
        let p = self.params();
        p.mass * (p.e + (q.x * q.x + q.y * q.y).sqrt()) * omega_s * omega_s
    }

    /// External force on the shaft other than the bearing: load, gravity, unbalance.
    pub fn external_force(&self, q: &Vector3<f64>, angles: &Angles, u: &Inputs) -> Vector3<f64> {
        let p = self.params();
        let f_u = self.unbalance_force(q, u.omega_s);
        let (s, c) = (angles.sin_theta, angles.cos_theta);
        Vector3::new(u.force.x + f_u * s, u.force.y + p.mass * p.g + f_u * c, u.force.z)
    }

    /// Evaluates the equations of motion at state y with inputs u. Every function of the
    /// contact law takes the trigonometry of the shaft angle, `angles` =
    /// `self.angles(shaft_angle(y))`, from its caller, who may keep it for the next call
    /// at the same θ_s (the integrators' stages share one).
    #[inline]
    pub fn evaluate(&self, y: &State, u: &Inputs, angles: &Angles) -> Evaluation {
        self.evaluate_from(y, u, angles, &self.contact_response(&displacement(y), angles))
    }

    /// The part of the equations of motion that depends on δ and θ_s alone (the sweeps over
    /// the balls), at the angles of θ_s.
    #[inline]
    pub fn contact_response(&self, q: &Vector3<f64>, angles: &Angles) -> ContactResponse {
        let (f_b, diag) = self.restoring_force_and_tangent_diagonal(q, angles);
        self.response_of(q, angles, f_b, diag)
    }

    /// [`Bearing::contact_response`] from the contact Jacobian at the same δ and θ_s,
    /// bit for bit: its F_b and the diagonal of its K_t are the same sums, and the sweep
    /// is not taken again.
    #[inline]
    pub fn contact_response_from(
        &self,
        q: &Vector3<f64>,
        angles: &Angles,
        contact: &ContactJacobian,
    ) -> ContactResponse {
        self.response_of(q, angles, contact.force, contact.tangent.diagonal())
    }

    #[inline]
    fn response_of(&self, q: &Vector3<f64>, angles: &Angles, f_b: Vector3<f64>, diag: Vector3<f64>) -> ContactResponse {
        let p = self.params();
        let stiffness = match p.damping_law {
            DampingLaw::Tangent => diag,
            DampingLaw::Secant => self.secant_from(q, angles, &f_b, &diag),
        };
        ContactResponse { restoring_force: f_b, tangent_diagonal: diag, damping: p.sigma * stiffness }
    }

    /// [`Bearing::evaluate`] with the contact response at y's δ and θ_s already computed.
    #[inline]
    pub fn evaluate_from(&self, y: &State, u: &Inputs, angles: &Angles, r: &ContactResponse) -> Evaluation {
        let acceleration = self.acceleration(&displacement(y), angles, &velocity(y), u, &r.restoring_force, &r.damping);
        Evaluation {
            restoring_force: r.restoring_force,
            tangent_diagonal: r.tangent_diagonal,
            damping: r.damping,
            acceleration,
        }
    }

    /// M·q'' = external force − F_b − C·q' (eq. 24–25), given F_b and the damping coefficients.
    #[inline]
    fn acceleration(
        &self,
        q: &Vector3<f64>,
        angles: &Angles,
        v: &Vector3<f64>,
        u: &Inputs,
        f_b: &Vector3<f64>,
        damping: &Vector3<f64>,
    ) -> Vector3<f64> {
        // One division, off the critical path, instead of three at its end.
        let inv_m = 1.0 / self.params().mass;
        (self.external_force(q, angles, u) - f_b - damping.component_mul(v)) * inv_m
    }

    /// Right-hand side y' = f(t, y) with inputs u(t), at the angles of y's θ_s.
    #[inline]
    pub fn state_derivative(&self, y: &State, u: &Inputs, angles: &Angles) -> State {
        self.evaluate(y, u, angles).state_derivative(y, u)
    }

    /// f, ∂f/∂y and ∂f/∂t at (t, y) for inputs ramping as `ramp`.
    ///
    /// ∂f/∂y has the shape of a second-order system with a clock: rows of q are
    /// (0, I, 0), the row of θ_s is zero; only the acceleration rows are computed.
    ///
    /// Analytic (tangent stiffness, the damping and its dependence on q and θ_s,
    /// unbalance; [`Bearing::contact_jacobian`]); with the secant damping law the θ_s
    /// column is a forward difference. Rosenbrock methods keep their order only with the
    /// exact Jacobian: leaving σ·v·∂diag(K_t)/∂q out cost a factor 12 in steps at
    /// tolerance 1e-8 (σ = 0.0025 s).
    pub fn linearize(&self, t: f64, y: &State, ramp: &InputRamp, angles: &Angles) -> Linearization {
        self.linearize_from(t, y, ramp, angles, &self.contact_jacobian(&displacement(y), angles))
    }

    /// [`Bearing::linearize`] with the contact Jacobian at y's δ and θ_s already computed.
    pub fn linearize_from(
        &self,
        t: f64,
        y: &State,
        ramp: &InputRamp,
        angles: &Angles,
        contact: &ContactJacobian,
    ) -> Linearization {
        let p = self.params();
        let u = ramp.at(t);
        let q = displacement(y);
        let v = velocity(y);
        let (f_b, k_t) = (contact.force, contact.tangent);
        let stiffness = match p.damping_law {
            DampingLaw::Tangent => k_t.diagonal(),
            DampingLaw::Secant => self.secant_from(&q, angles, &f_b, &k_t.diagonal()),
        };
        // ∂(c_k·v_k)/∂q_m = σ·v_k·∂D_k/∂q_m for the tangent law (the secant law leaves it out).
        let damping_derivative = match p.damping_law {
            DampingLaw::Tangent => contact.diagonal_by_displacement,
            DampingLaw::Secant => nalgebra::Matrix3::zeros(),
        };
        let inv_m = 1.0 / p.mass;
        let w2 = u.omega_s * u.omega_s;
        let (s, c) = (angles.sin_theta, angles.cos_theta);
        let r = (q.x * q.x + q.y * q.y).sqrt();
        let mut j = Jacobian::zeros();
        for i in 0..3 {
            j[(i, 3 + i)] = 1.0;
            j[(3 + i, 3 + i)] = -p.sigma * stiffness[i] * inv_m;
            for m in 0..3 {
                j[(3 + i, m)] = -(k_t[(i, m)] + p.sigma * v[i] * damping_derivative[(i, m)]) * inv_m;
            }
        }
        if r > 0.0 {
            // ∂F_u/∂q = M·ω²·(δx, δy, 0)/r acting along (sin θ, cos θ, 0).
            for m in 0..2 {
                let dr = q[m] / r;
                j[(3, m)] += w2 * dr * s;
                j[(4, m)] += w2 * dr * c;
            }
        }
        // ∂a/∂θ_s: the balls and the waviness travel with θ_s, and the unbalance turns.
        let a = self.acceleration(&q, angles, &v, &u, &f_b, &(p.sigma * stiffness));
        match p.damping_law {
            DampingLaw::Tangent => {
                let f_u = self.unbalance_force(&q, u.omega_s);
                let external = Vector3::new(f_u * c, -f_u * s, 0.0);
                let by_angle =
                    (external - contact.force_by_angle - p.sigma * contact.diagonal_by_angle.component_mul(&v)) * inv_m;
                j.fixed_view_mut::<3, 1>(3, 6).copy_from(&by_angle);
            }
            DampingLaw::Secant => {
                let mut y_theta = *y;
                y_theta[6] += THETA_DIFFERENCE;
                let shifted = self.angles(shaft_angle(&y_theta)).with_spall_window(angles);
                let a_theta = self.evaluate(&y_theta, &u, &shifted).acceleration;
                for i in 0..3 {
                    j[(3 + i, 6)] = (a_theta[i] - a[i]) / THETA_DIFFERENCE;
                }
            }
        }
        // ∂f/∂t through the input ramp.
        let df_u = 2.0 * p.mass * (p.e + r) * u.omega_s * ramp.rate.omega_s;
        let mut f_t = State::zeros();
        f_t[3] = (ramp.rate.force.x + df_u * s) * inv_m;
        f_t[4] = (ramp.rate.force.y + df_u * c) * inv_m;
        f_t[5] = ramp.rate.force.z * inv_m;
        f_t[6] = ramp.rate.omega_s;
        let f = State::from_column_slice(&[v.x, v.y, v.z, a.x, a.y, a.z, u.omega_s]);
        Linearization { f, dfdy: j, dfdt: f_t }
    }

    /// Mechanical energy with constant loads: kinetic + contact − work of load and gravity (J).
    pub fn mechanical_energy(&self, y: &State, u: &Inputs) -> f64 {
        let p = self.params();
        let q = displacement(y);
        let v = velocity(y);
        let load = Vector3::new(u.force.x, u.force.y + p.mass * p.g, u.force.z);
        0.5 * p.mass * v.norm_squared() + self.contact_energy(&q, &self.angles(shaft_angle(y))) - load.dot(&q)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bearing::{BearingParams, Spall, SpallProfile};

    #[test]
    fn free_fall_without_contact() {
        let b = Bearing::new(BearingParams { p_n: 40e-6, ..Default::default() });
        let y = State::zeros();
        let e = b.evaluate(&y, &Inputs::default(), &b.angles(shaft_angle(&y)));
        assert_eq!(e.acceleration, Vector3::new(0.0, 9.81, 0.0));
    }

    #[test]
    fn jacobian_matches_central_differences() {
        let smooth = BearingParams { sigma: 0.0025, e: 0.02, ..Default::default() };
        let wavy = [
            smooth.clone(),
            BearingParams { p_irw: 2e-6, n_irw: 7, theta0_irw: 0.3, ..smooth.clone() },
            BearingParams { p_orw: 1.5e-6, n_orw: 9, theta0_orw: -0.2, ..smooth.clone() },
            BearingParams { p_irw: 1e-6, n_irw: 5, p_orw: 1e-6, n_orw: 11, sigma: 2.5e-5, ..smooth.clone() },
            // A spall on each race under ball 0 of row 1 at θ_s = 0.4 (u = −0.05 and −0.04
            // rad, inside the 0.3 rad windows), both profiles: dd/dθ_s in the θ_s column.
            BearingParams {
                spall_or: Spall { depth: 3e-6, width: 0.3, position: 0.21, row: 1 },
                spall_ir: Spall { depth: 2e-6, width: 0.3, position: -0.2, row: 1 },
                ..smooth.clone()
            },
            BearingParams {
                spall_or: Spall { depth: 3e-6, width: 0.3, position: 0.21, row: 1 },
                spall_ir: Spall { depth: 2e-6, width: 0.3, position: -0.2, row: 1 },
                spall_profile: SpallProfile::Rectangular,
                ..smooth
            },
        ];
        for params in wavy {
            let b = Bearing::new(params.clone());
            for theta in [0.4, 2.1, 5.3] {
                check_jacobian(&b, theta).unwrap_or_else(|e| panic!("{params:?} θ_s = {theta}: {e}"));
            }
        }
    }

    #[test]
    fn the_contact_response_from_the_jacobian_is_the_same_bits() {
        // What lets one sweep serve a step's end and the next step's linearization
        // (simulation::problem's cache): F_b and diag(K_t) are the same sums in both sweeps.
        let smooth = BearingParams { e: 0.02, ..Default::default() };
        let cases = [
            smooth.clone(),
            BearingParams { p_irw: 2e-6, n_irw: 7, p_orw: 1e-6, n_orw: 11, sigma: 2.5e-5, ..smooth.clone() },
            BearingParams { damping_law: DampingLaw::Secant, p_irw: 2e-6, n_irw: 7, ..smooth.clone() },
            BearingParams { spall_ir: Spall { depth: 2e-6, width: 0.3, position: -0.2, row: 1 }, ..smooth },
        ];
        for params in cases {
            let b = Bearing::new(params.clone());
            // Loaded balls on one side, none at all, and all of them.
            for q in [Vector3::new(1e-6, 17e-6, 3e-6), Vector3::new(0.0, -1e-9, 0.0), Vector3::new(-4e-6, 30e-6, -9e-6)]
            {
                for theta in [0.4, 2.1, 5.3] {
                    let angles = b.angles(theta);
                    let from = b.contact_response_from(&q, &angles, &b.contact_jacobian(&q, &angles));
                    assert_eq!(from, b.contact_response(&q, &angles), "{params:?} δ = {q} θ_s = {theta}");
                }
            }
        }
    }

    fn check_jacobian(b: &Bearing, theta: f64) -> Result<(), String> {
        let ramp = InputRamp::constant(Inputs { force: Vector3::new(0.0, 2000.0, 40.0), omega_s: 50.0 });
        let y = state(Vector3::new(1e-6, 17e-6, 3e-6), Vector3::new(1e-3, -2e-3, 3e-4), theta);
        let lin = b.linearize(0.0, &y, &ramp, &b.angles(shaft_angle(&y)));
        let j = lin.dfdy;
        let u = ramp.at(0.0);
        let f = b.state_derivative(&y, &u, &b.angles(shaft_angle(&y)));
        if (lin.f - f).amax() > 1e-12 * f.amax() {
            return Err(format!("f {} vs {}", lin.f, f));
        }
        // The shape the solver's structured linear solve relies on.
        for i in 0..3 {
            for m in 0..7 {
                if j[(i, m)] != if m == i + 3 { 1.0 } else { 0.0 } {
                    return Err(format!("J[{i},{m}] = {}", j[(i, m)]));
                }
            }
        }
        if j.row(6).iter().any(|&x| x != 0.0) {
            return Err("row of θ_s not zero".into());
        }
        for col in 0..7 {
            let h = match col {
                0..=2 => 1e-10,
                _ => 1e-6,
            };
            let mut yp = y;
            let mut ym = y;
            yp[col] += h;
            ym[col] -= h;
            let fd = (b.state_derivative(&yp, &u, &b.angles(shaft_angle(&yp)))
                - b.state_derivative(&ym, &u, &b.angles(shaft_angle(&ym))))
                / (2.0 * h);
            let scale = j.column(col).amax().max(1.0);
            for row in 0..7 {
                if (j[(row, col)] - fd[row]).abs() > 1e-6 * scale {
                    return Err(format!("J[{row},{col}] {} vs {}", j[(row, col)], fd[row]));
                }
            }
        }
        Ok(())
    }
}
