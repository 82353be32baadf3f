//! The paper's model, checked claim by claim (issue 2's "must show" list and
//! the reference values of MODEL.md §6).

use nalgebra::Vector3;
use sabb::bearing::dynamics::{displacement, shaft_angle};
use sabb::bearing::{Bearing, BearingParams, Inputs};
use sabb::simulation::{Simulation, SolverSettings};

fn load(fx: f64, fy: f64, fz: f64) -> Inputs {
    Inputs { force: Vector3::new(fx, fy, fz), omega_s: 0.0 }
}

/// Deterministic pseudo-random numbers in [0, 1) (SplitMix64).
fn uniform(seed: &mut u64) -> f64 {
    *seed = seed.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *seed;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
}

fn natural_frequencies(b: &Bearing, q: &Vector3<f64>) -> Vector3<f64> {
    let k = b.tangent_stiffness(q, b.params().theta0_s).diagonal();
    k.map(|k| (k / b.params().mass).sqrt() / (2.0 * std::f64::consts::PI))
}

#[test]
fn reference_equilibria_of_model_md_section_6() {
    struct Case {
        f: (f64, f64, f64),
        params: BearingParams,
        q_um: (f64, f64, f64),
        f_n: (f64, f64, f64),
    }
    let d = BearingParams::default;
    let cases = [
        Case { f: (0.0, 200.0, 40.0), params: d(), q_um: (0.0, 3.7665, 5.7014), f_n: (854.0, 1002.0, 297.0) },
        Case { f: (0.0, 0.0, 40.0), params: d(), q_um: (0.0, 0.3004, 8.9617), f_n: (910.0, 909.0, 291.0) },
        Case { f: (0.0, 2000.0, 40.0), params: d(), q_um: (0.0, 17.3027, 2.8406), f_n: (1238.0, 1488.0, 438.0) },
        Case { f: (0.0, 2000.0, 1400.0), params: d(), q_um: (0.0, 9.6879, 92.0183), f_n: (1625.0, 1613.0, 529.0) },
        Case {
            f: (0.0, 2000.0, 200.0),
            params: BearingParams { p_n: 20e-6, ..d() },
            q_um: (0.0, 29.0466, 16.3812),
            f_n: (840.0, 1455.0, 380.0),
        },
        Case {
            f: (0.0, 2000.0, 200.0),
            params: BearingParams { p_n: 40e-6, ..d() },
            q_um: (0.0, 40.6055, 18.4029),
            f_n: (811.0, 1450.0, 376.0),
        },
        Case {
            f: (0.0, 8000.0, 1000.0),
            params: BearingParams { n_b: 13, ..d() },
            q_um: (0.0, 37.9627, 38.1408),
            f_n: (1638.0, 1962.0, 581.0),
        },
        Case {
            f: (0.0, 8000.0, 1000.0),
            params: BearingParams { p_irw: 2e-6, n_irw: 7, ..d() },
            q_um: (-0.1939, 42.5186, 41.9862),
            f_n: (1578.0, 1853.0, 554.0),
        },
    ];
    for c in cases {
        let b = Bearing::new(c.params.clone());
        let eq = b.static_equilibrium(0.0, &load(c.f.0, c.f.1, c.f.2)).unwrap();
        let q = eq.displacement * 1e6;
        let want = Vector3::new(c.q_um.0, c.q_um.1, c.q_um.2);
        // The reference is printed to 0.1 nm; its 12.71° and our 0.221831 rad differ by 3e-7 rad.
        assert!((q - want).amax() < 2e-4_f64.max(2e-6 * want.amax()), "F = {:?}: q0 = {q} µm, want {want}", c.f);
        let f_n = natural_frequencies(&b, &eq.displacement);
        let want = Vector3::new(c.f_n.0, c.f_n.1, c.f_n.2);
        assert!((f_n - want).amax() < 0.5 + 1e-9, "F = {:?}: f_n = {f_n} Hz, want {want}", c.f);
    }
}
