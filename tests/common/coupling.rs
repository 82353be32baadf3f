//! Co-simulation of a rigid mass M on the force element, sabb_element.fmu, through its
//! C ABI, against the monolithic reference, sabb.fmu (the same mass on the same bearing,
//! integrated at tolerance 1e-10). The master is written out here so that the coupling
//! schemes are plain to read:
//!
//! - `Jacobi`: the force of the previous exchange, as a parallel master (libcosim's fixed
//!   step) delivers it: F_t(q_{n-1}, v_{n-1}, θ_n), held over the step;
//! - `GaussSeidel`: F_t(q_n, v_n, θ_n), held over the step;
//! - `LinearImplicit`: F_t linearised at the start of the step with the element's own
//!   stiffness and damping outputs, F_t(q_n) + K·(q − q_n) + C·(v − v_n), the mass
//!   integrated exactly under it (matrix exponential);
//! - `LinearImplicitCorrected`: the same step, then the element at the predicted end of
//!   the step (q_p, v_p, θ_{n+1}); the step is taken again with the residual of the
//!   linearisation there added linearly in time. Two element evaluations a step.
//!
//! The rotor's side is what any rotor model does at the journal: F + M·g + F_u − F_t on
//! the mass, with sabb's unbalance F_u = M·(e + |q_xy|)·ω_s² turning with θ_s (e = 0 here,
//! but |q_xy| is not), taken linear in time over a step.
#![allow(dead_code)]

use nalgebra::{SMatrix, SVector, Vector3};

use super::abi::{Fmu, OK};

pub const MASS: f64 = 2.0;
pub const GRAVITY: f64 = 9.81;
pub const LOAD: [f64; 3] = [0.0, 2000.0, 40.0];
pub const OMEGA_S: f64 = 50.0;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scheme {
    Jacobi,
    GaussSeidel,
    LinearImplicit,
    LinearImplicitCorrected,
}

pub const SCHEMES: [Scheme; 4] =
    [Scheme::Jacobi, Scheme::GaussSeidel, Scheme::LinearImplicit, Scheme::LinearImplicitCorrected];

/// sabb.fmu at tolerance 1e-10 with the case's load and speed (e = 0), sampled every
/// `grid` s over `duration` s: δ at each point.
pub fn reference(sigma: f64, duration: f64, grid: f64) -> Vec<[f64; 3]> {
    let shaft = Fmu::new("reference");
    let case = [
        ("F_x", LOAD[0]),
        ("F_y", LOAD[1]),
        ("F_z", LOAD[2]),
        ("omega_s", OMEGA_S),
        ("sigma", sigma),
        ("tolerance", 1e-10),
    ];
    assert_eq!(shaft.set(&case), OK);
    shaft.initialize();
    let n = (duration / grid).round() as usize;
    let mut out = Vec::with_capacity(n + 1);
    for k in 0..=n {
        let (s, q) = shaft.get(&["delta_x", "delta_y", "delta_z"]);
        assert_eq!(s, OK);
        out.push([q[0], q[1], q[2]]);
        if k < n {
            assert_eq!(shaft.step(k as f64 * grid, grid), OK, "{}", shaft.last_message());
        }
    }
    out
}

/// What the element returns at one exchange.
struct Exchange {
    force: Vector3<f64>,
    stiffness: SMatrix<f64, 3, 3>,
    damping: Vector3<f64>,
}

const STIFFNESS: [&str; 9] = ["kt_xx", "kt_xy", "kt_xz", "kt_yx", "kt_yy", "kt_yz", "kt_zx", "kt_zy", "kt_zz"];

fn exchange(element: &Fmu, q: &Vector3<f64>, v: &Vector3<f64>) -> Exchange {
    let inputs = [("delta_x", q.x), ("delta_y", q.y), ("delta_z", q.z), ("v_x", v.x), ("v_y", v.y), ("v_z", v.z)];
    assert_eq!(element.set(&inputs), OK, "{}", element.last_message());
    let (s, f) = element.get(&["Ft_x", "Ft_y", "Ft_z", "ct_xx", "ct_yy", "ct_zz"]);
    assert_eq!(s, OK);
    let (s, k) = element.get(&STIFFNESS);
    assert_eq!(s, OK);
    Exchange {
        force: Vector3::new(f[0], f[1], f[2]),
        stiffness: SMatrix::<f64, 3, 3>::from_row_slice(&k),
        damping: Vector3::new(f[3], f[4], f[5]),
    }
}

/// The rotor's own force at t (θ_s = ω_s·t) and its rate: load, weight, unbalance.
fn external(q: &Vector3<f64>, t: f64) -> (Vector3<f64>, Vector3<f64>) {
    let f_u = MASS * (q.x * q.x + q.y * q.y).sqrt() * OMEGA_S * OMEGA_S;
    let (s, c) = (OMEGA_S * t).sin_cos();
    let force = Vector3::new(LOAD[0] + f_u * s, LOAD[1] + MASS * GRAVITY + f_u * c, LOAD[2]);
    (force, Vector3::new(f_u * c, -f_u * s, 0.0) * OMEGA_S)
}

/// The mass under F_ext + Ḟ_ext·τ − [F_n + K·Δq + C·(v − v_n) + r·τ/h] over one step h,
/// exactly: z = (Δq, v, τ, 1), z' = A z, z(h) = e^{A h} z(0).
fn linear_step(
    q: &Vector3<f64>,
    v: &Vector3<f64>,
    e: &Exchange,
    residual: &Vector3<f64>,
    t: f64,
    h: f64,
) -> (Vector3<f64>, Vector3<f64>) {
    let (external, rate) = external(q, t);
    let mut a = SMatrix::<f64, 8, 8>::zeros();
    for i in 0..3 {
        a[(i, 3 + i)] = 1.0;
        for m in 0..3 {
            a[(3 + i, m)] = -e.stiffness[(i, m)] / MASS;
        }
        a[(3 + i, 3 + i)] = -e.damping[i] / MASS;
        a[(3 + i, 6)] = (rate[i] - residual[i] / h) / MASS;
        a[(3 + i, 7)] = (external[i] - e.force[i] + e.damping[i] * v[i]) / MASS;
    }
    a[(6, 7)] = 1.0;
    let mut z0 = SVector::<f64, 8>::zeros();
    z0.fixed_rows_mut::<3>(3).copy_from(v);
    z0[7] = 1.0;
    let z = (a * h).exp() * z0;
    (q + z.fixed_rows::<3>(0), z.fixed_rows::<3>(3).into_owned())
}

/// The coupled run: δ at every communication point, or `None` once it diverges.
pub fn coupled(scheme: Scheme, sigma: f64, h: f64, duration: f64, q0: [f64; 3]) -> Option<Vec<[f64; 3]>> {
    let element = Fmu::element("element");
    assert_eq!(element.set(&[("sigma", sigma), ("omega_s", OMEGA_S)]), OK);
    element.initialize();
    let n = (duration / h).round() as usize;
    let (mut q, mut v) = (Vector3::from(q0), Vector3::zeros());
    let (mut q_last, mut v_last) = (q, v);
    let mut out = Vec::with_capacity(n + 1);
    for k in 0..=n {
        if !(q.iter().chain(v.iter()).all(|x| x.is_finite()) && q.norm() < 1e-3 && v.norm() < 10.0) {
            return None;
        }
        out.push([q.x, q.y, q.z]);
        if k == n {
            break;
        }
        let t = k as f64 * h;
        let (q_new, v_new) = match scheme {
            Scheme::Jacobi | Scheme::GaussSeidel => {
                let e = if scheme == Scheme::Jacobi {
                    exchange(&element, &q_last, &v_last)
                } else {
                    exchange(&element, &q, &v)
                };
                let (force, rate) = external(&q, t);
                let a = (force - e.force) / MASS;
                (
                    q + v * h + a * (0.5 * h * h) + rate * (h * h * h / (6.0 * MASS)),
                    v + a * h + rate * (0.5 * h * h / MASS),
                )
            }
            Scheme::LinearImplicit => linear_step(&q, &v, &exchange(&element, &q, &v), &Vector3::zeros(), t, h),
            Scheme::LinearImplicitCorrected => {
                let e = exchange(&element, &q, &v);
                let (q_p, v_p) = linear_step(&q, &v, &e, &Vector3::zeros(), t, h);
                assert_eq!(element.step(t, h), OK);
                let end = exchange(&element, &q_p, &v_p);
                let linear = e.force + e.stiffness * (q_p - q) + e.damping.component_mul(&(v_p - v));
                let step = linear_step(&q, &v, &e, &(end.force - linear), t, h);
                (q_last, v_last) = (q, v);
                (q, v) = step;
                continue;
            }
        };
        assert_eq!(element.step(t, h), OK);
        (q_last, v_last) = (q, v);
        (q, v) = (q_new, v_new);
    }
    Some(out)
}

/// max|δ − δ_ref|/std(δ_ref) per axis, at the points both grids share.
pub fn error(run: &[[f64; 3]], h: f64, reference: &[[f64; 3]], grid: f64) -> [f64; 3] {
    let stride_run = ((grid / h).round() as usize).max(1);
    let stride_ref = ((h / grid).round() as usize).max(1);
    let mut out = [0.0; 3];
    for axis in 0..3 {
        let r: Vec<f64> = reference.iter().map(|x| x[axis]).collect();
        let mean = r.iter().sum::<f64>() / r.len() as f64;
        let std = (r.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / r.len() as f64).sqrt();
        let worst = run
            .iter()
            .step_by(stride_run)
            .zip(reference.iter().step_by(stride_ref))
            .map(|(a, b)| (a[axis] - b[axis]).abs())
            .fold(0.0, f64::max);
        out[axis] = worst / std;
    }
    out
}
