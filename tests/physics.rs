//! The paper's model, checked claim by claim (the claims the FMU must show and
//! the reference values of docs/model.md §5).

use nalgebra::Vector3;
use sabb::bearing::dynamics::{displacement, shaft_angle};
use sabb::bearing::{Bearing, BearingParams, Inputs};
use sabb::simulation::Solver;
use sabb::simulation::{Simulation, SolverSettings};

#[path = "common/accuracy.rs"]
mod accuracy;
use accuracy::{relative_error, spread};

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
    let k = b.tangent_stiffness(q, &b.angles(b.params().theta0_s)).diagonal();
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

#[test]
fn tangent_stiffness_equals_central_differences_at_random_states() {
    let mut seed = 7u64;
    let mut with_an_unloaded_row = 0;
    for case in 0..24 {
        let params = BearingParams {
            n_b: 7 + (uniform(&mut seed) * 14.0) as usize,
            p_n: uniform(&mut seed) * 20e-6,
            p_irw: if case % 3 == 0 { 1e-6 } else { 0.0 },
            n_irw: 7,
            p_orw: if case % 4 == 0 { 1e-6 } else { 0.0 },
            n_orw: 11,
            ..Default::default()
        };
        let b = Bearing::new(params);
        // Large axial displacement in a quarter of the cases: row 1 lifts off.
        let z = if case % 4 == 1 { 300e-6 } else { 20e-6 * (uniform(&mut seed) - 0.5) };
        let q = Vector3::new(20e-6 * (uniform(&mut seed) - 0.5), 15e-6 + 30e-6 * uniform(&mut seed), z);
        let theta = 10.0 * uniform(&mut seed);
        let balls = b.ball_contacts(&q, theta);
        if balls.iter().filter(|c| c.row == 1).all(|c| c.load == 0.0) {
            with_an_unloaded_row += 1;
        }
        let k = b.tangent_stiffness(&q, &b.angles(theta));
        let h = 1e-11;
        for m in 0..3 {
            let mut qp = q;
            let mut qm = q;
            qp[m] += h;
            qm[m] -= h;
            let fd = (b.restoring_force(&qp, &b.angles(theta)) - b.restoring_force(&qm, &b.angles(theta))) / (2.0 * h);
            let err = (k.column(m) - fd).amax() / k.amax();
            assert!(err <= 1e-6, "case {case}, column {m}: relative error {err:e}");
        }
    }
    assert!(with_an_unloaded_row >= 3, "only {with_an_unloaded_row} states had an unloaded row");
}

#[test]
fn static_equilibrium_converges_from_zero_everywhere() {
    let loads = [
        (0.0, 200.0, 40.0),
        (0.0, 2000.0, 40.0),
        (0.0, 2000.0, 200.0),
        (0.0, 8000.0, 1000.0),
        (0.0, 2000.0, 1400.0),
        (0.0, 0.0, 0.0),
    ];
    let mut unloaded_row_seen = false;
    for n_b in 7..=20 {
        for p_n in [0.0, 5e-6, 10e-6, 20e-6, 40e-6] {
            for f in loads {
                let b = Bearing::new(BearingParams { n_b, p_n, ..Default::default() });
                let u = load(f.0, f.1, f.2);
                let eq = b.static_equilibrium(0.0, &u).unwrap_or_else(|e| panic!("N_b {n_b} P_n {p_n} F {f:?}: {e}"));
                let external = b.external_force(&eq.displacement, &b.angles(0.0), &u);
                let residual = (b.restoring_force(&eq.displacement, &b.angles(0.0)) - external).norm();
                let scale = u.force.norm().max(b.params().mass * b.params().g);
                assert!(residual <= 1e-9 * scale, "N_b {n_b} P_n {p_n} F {f:?}: residual {residual:e} N");
                let row1 = b.ball_contacts(&eq.displacement, 0.0).iter().filter(|c| c.row == 1 && c.load > 0.0).count();
                unloaded_row_seen |= row1 == 0;
            }
        }
    }
    assert!(unloaded_row_seen, "F_z = 1400 N with clearance should unload row 1 somewhere");
}

#[test]
fn shaft_stays_centred_in_x_by_symmetry() {
    let params = BearingParams { sigma: 2.5e-5, ..Default::default() };
    let mut sim = Simulation::at_equilibrium(params, load(0.0, 2000.0, 40.0), SolverSettings::default(), 0.0).unwrap();
    // Kick the shaft in y and z so that it moves; x must not follow.
    sim.set_inputs(load(0.0, 3000.0, 300.0), Inputs::default());
    let mut worst: f64 = 0.0;
    for _ in 0..200 {
        sim.advance(5e-4).unwrap();
        worst = worst.max(sim.state()[0].abs()).max(sim.state()[3].abs() * 1e-3);
    }
    assert!(sim.state()[1] > 20e-6, "the shaft should have moved in y");
    assert!(worst <= 1e-15, "δx reached {worst:e} m");
}

/// A smooth, lightly damped run without contact loss: preloaded, moderate load.
fn smooth_case() -> (BearingParams, Inputs) {
    let params = BearingParams { sigma: 2.5e-6, p_n: -30e-6, ..Default::default() };
    (params, Inputs { force: Vector3::new(100.0, 1000.0, 200.0), omega_s: 50.0 })
}

fn run_smooth(settings: SolverSettings) -> (Vector3<f64>, u64) {
    let (params, u) = smooth_case();
    let mut sim = Simulation::at_equilibrium(params, load(0.0, 500.0, 100.0), settings, 0.0).unwrap();
    sim.set_inputs(u, Inputs::default());
    for _ in 0..20 {
        sim.advance(1e-3).unwrap();
        let b = sim.bearing();
        let loaded = b.contact_summary(&displacement(sim.state()), &b.angles(shaft_angle(sim.state()))).loaded_balls;
        assert_eq!(loaded, [11, 11], "a ball lost contact: the case would not be smooth");
    }
    (displacement(sim.state()), sim.stats().rhs_evaluations)
}

#[test]
fn rk4_converges_at_fourth_order() {
    let reference = run_smooth(SolverSettings::FixedRk4 { step: 2.5e-7 }).0;
    let errors: Vec<f64> = [1e-5, 5e-6, 2.5e-6]
        .iter()
        .map(|&h| (run_smooth(SolverSettings::FixedRk4 { step: h }).0 - reference).amax())
        .collect();
    for w in errors.windows(2) {
        let order = (w[0] / w[1]).log2();
        assert!((3.6..4.6).contains(&order), "observed order {order:.2} from {errors:?}");
    }
}

#[test]
fn adaptive_error_falls_with_tolerance_in_both_regimes() {
    for sigma in [0.0025, 2.5e-5] {
        let run = |settings: SolverSettings| {
            let params = BearingParams { sigma, e: 0.02, p_irw: 1e-6, n_irw: 7, ..Default::default() };
            let mut sim = Simulation::at_equilibrium(params, load(0.0, 2000.0, 40.0), settings, 0.0).unwrap();
            sim.set_inputs(Inputs { force: Vector3::new(0.0, 2000.0, 40.0), omega_s: 50.0 }, Inputs::default());
            for _ in 0..100 {
                sim.advance(1e-3).unwrap();
            }
            (displacement(sim.state()), sim.stats().rhs_evaluations)
        };
        let reference = run(SolverSettings::FixedRk4 { step: if sigma > 1e-3 { 1e-6 } else { 2e-6 } }).0;
        let scale = reference.amax();
        for method in ["RODAS4P", "BDF"] {
            let mut last = f64::INFINITY;
            for tol in [1e-4, 1e-6, 1e-8] {
                let settings = match method {
                    "RODAS4P" => SolverSettings::Adaptive { tolerance: tol, max_step: f64::INFINITY },
                    _ => SolverSettings::Bdf { tolerance: tol, max_step: f64::INFINITY },
                };
                let (q, work) = run(settings);
                let err = (q - reference).amax() / scale;
                assert!(err < last, "{method}, σ = {sigma}: tolerance {tol} gave error {err:e}, not below {last:e}");
                assert!(
                    err < 100.0 * tol,
                    "{method}, σ = {sigma}: tolerance {tol} gave error {err:e} ({work} evaluations)"
                );
                last = err;
            }
        }
    }
}

#[test]
fn stiffness_and_natural_frequency_rise_with_radial_load_and_balls_and_fall_with_clearance() {
    let f_n_y = |params: BearingParams, fy: f64| {
        let b = Bearing::new(params);
        // F_z = 40 N as in the paper's radial-load study (Fig. 6).
        let q = b.static_equilibrium(0.0, &load(0.0, fy, 40.0)).unwrap().displacement;
        (b.tangent_stiffness(&q, &b.angles(0.0))[(1, 1)], natural_frequencies(&b, &q).y)
    };
    let increasing = |v: &[(f64, f64)]| v.windows(2).all(|w| w[1].0 > w[0].0 && w[1].1 > w[0].1);
    let by_load: Vec<_> =
        [250.0, 500.0, 1000.0, 2000.0, 4000.0].iter().map(|&fy| f_n_y(BearingParams::default(), fy)).collect();
    assert!(increasing(&by_load), "k_y against F_y: {by_load:?}");
    let by_balls: Vec<_> = (7..=20).map(|n_b| f_n_y(BearingParams { n_b, ..Default::default() }, 2000.0)).collect();
    assert!(increasing(&by_balls), "k_y against N_b: {by_balls:?}");
    let mut by_clearance: Vec<_> = [0.0, 5e-6, 10e-6, 20e-6, 40e-6]
        .iter()
        .map(|&p_n| f_n_y(BearingParams { p_n, ..Default::default() }, 2000.0))
        .collect();
    by_clearance.reverse();
    assert!(increasing(&by_clearance), "k_y against P_n (reversed): {by_clearance:?}");
}

#[test]
fn energy_is_conserved_without_damping() {
    let params = BearingParams { sigma: 0.0, ..Default::default() };
    let u = load(0.0, 2000.0, 40.0);
    let mut sim = Simulation::at_equilibrium(
        params,
        load(0.0, 1500.0, 100.0),
        SolverSettings::Adaptive { tolerance: 1e-10, max_step: 1e-5 },
        0.0,
    )
    .unwrap();
    sim.set_inputs(u, Inputs::default());
    let b = sim.bearing().clone();
    let e0 = b.mechanical_energy(sim.state(), &u);
    let mut range: f64 = 0.0;
    let kinetic = |y: &sabb::bearing::State| 0.5 * 2.0 * (y[3] * y[3] + y[4] * y[4] + y[5] * y[5]);
    let mut max_kinetic: f64 = 0.0;
    for _ in 0..100 {
        sim.advance(1e-3).unwrap();
        range = range.max((b.mechanical_energy(sim.state(), &u) - e0).abs());
        max_kinetic = max_kinetic.max(kinetic(sim.state()));
        assert_eq!(shaft_angle(sim.state()), 0.0);
    }
    // Relative to the energy that is exchanged (the oscillation's kinetic peak) and to |E|.
    let scale = e0.abs().max(max_kinetic);
    assert!(max_kinetic > 1e-4 * e0.abs(), "the shaft should oscillate");
    assert!(range <= 1e-6 * scale, "energy drift {range:e} J against {scale:e} J");
}

#[test]
fn bdf_starts_again_when_an_input_jumps_and_follows_the_jump() {
    let params = BearingParams { sigma: 0.0025, e: 0.02, ..Default::default() };
    let before = Inputs { force: Vector3::new(0.0, 2000.0, 40.0), omega_s: 50.0 };
    let after = Inputs { force: Vector3::new(0.0, 4000.0, 40.0), ..before };
    let run = |settings: SolverSettings, check_history: bool| {
        let mut sim = Simulation::at_equilibrium(params.clone(), load(0.0, 2000.0, 40.0), settings, 0.0).unwrap();
        sim.set_inputs(before, Inputs::default());
        for _ in 0..50 {
            sim.advance(1e-3).unwrap();
        }
        let order = |sim: &Simulation| match sim.snapshot().stepper.solver() {
            Solver::Bdf(b) => b.order(),
            _ => usize::MAX,
        };
        if check_history {
            assert!(order(&sim) >= 2, "the BDF should have raised its order by now");
            // The same inputs again are no jump.
            sim.set_inputs(before, Inputs::default());
            assert!(order(&sim) >= 2);
        }
        sim.set_inputs(after, Inputs::default());
        if check_history {
            assert_eq!(order(&sim), 0, "a jump in the load must drop the history");
        }
        for _ in 0..50 {
            sim.advance(1e-3).unwrap();
        }
        displacement(sim.state())
    };
    let reference = run(SolverSettings::Adaptive { tolerance: 1e-10, max_step: f64::INFINITY }, false);
    let q = run(SolverSettings::Bdf { tolerance: 1e-8, max_step: f64::INFINITY }, true);
    assert!((q - reference).amax() <= 1e-6 * reference.amax(), "{q} vs {reference}");
}

/// A benchmark case of BENCHMARKS.md (b): at the static equilibrium under
/// F = (0, 2000, 40) N, with ω_s switched to 50 rad/s at t = 0, RODAS4P at `tolerance`.
fn benchmark_case(params: &BearingParams, tolerance: f64) -> Simulation {
    let settings = SolverSettings::Adaptive { tolerance, max_step: f64::INFINITY };
    let mut sim = Simulation::at_equilibrium(params.clone(), load(0.0, 2000.0, 40.0), settings, 0.0).unwrap();
    sim.set_inputs(Inputs { force: Vector3::new(0.0, 2000.0, 40.0), omega_s: 50.0 }, Inputs::default());
    sim
}

/// B2 of BENCHMARKS.md (σ = 0.0025 s, inner waviness) has a ball coming into contact
/// 62 ns before the communication point t = 0.543 s. The acceleration reported there
/// must be as good as anywhere else: within 3e-3 of its spread from a reference at
/// tolerance 1e-10. Measured: 4.1e-4; with a switch tail of 2 % (a step that leaves the
/// onset inside its last 2 % is accepted) 7.2e-3.
#[test]
fn acceleration_just_after_a_contact_onset_is_accurate() {
    let params = BearingParams { sigma: 0.0025, e: 0.02, p_irw: 2e-6, n_irw: 7, ..Default::default() };
    let run = |tolerance: f64| {
        let mut sim = benchmark_case(&params, tolerance);
        let mut a_x = Vec::new();
        for i in 1..=543 {
            sim.advance_to(i as f64 * 1e-3).unwrap();
            a_x.push(sim.outputs().acceleration.x);
        }
        (a_x, *sim.state())
    };
    let (reference, y_ref) = run(1e-10);
    let (mine, _) = run(sabb::simulation::DEFAULT_TOLERANCE);
    // The onset: a ball unloaded 0.1 µs before the communication point is loaded at it.
    let bearing = Bearing::new(params.clone());
    let mut before = y_ref;
    before[6] -= 50.0 * 1e-7;
    let (loaded_now, loaded_before) = (
        bearing.contact_summary(&displacement(&y_ref), &bearing.angles(shaft_angle(&y_ref))).loaded_balls,
        bearing.contact_summary(&displacement(&before), &bearing.angles(shaft_angle(&before))).loaded_balls,
    );
    assert_ne!(loaded_now, loaded_before, "no contact onset just before t = 0.543 s: the case no longer tests it");
    let error = (mine[542] - reference[542]).abs() / spread(&reference[300..]);
    assert!(error < 3e-3, "a_x at t = 0.543 s off by {error:.1e} of its spread");
}

/// The accuracy of the default tolerance must not depend on where the balls happen to
/// be: B1 of BENCHMARKS.md (σ = 0.0025 s) at two cage phases ψ0, communication step
/// 1e-4 s, max|a − a_ref|/std(a_ref) per axis over 0.5–1 s against tolerance 1e-10, below
/// the 1e-2 target of BENCHMARKS.md. Measured: 5.3e-3 and 3.7e-3; 1.2e-2 and 1.5e-2 while a step
/// ending just past a contact onset was judged on its embedded estimate alone.
#[test]
fn acceleration_is_accurate_at_every_cage_phase() {
    for psi_0 in [0.07, 0.49] {
        let params = BearingParams { sigma: 0.0025, e: 0.02, psi_0, ..Default::default() };
        let run = |tolerance: f64| {
            let mut sim = benchmark_case(&params, tolerance);
            let mut a = Vec::new();
            for i in 1..=10_000 {
                sim.advance_to(i as f64 * 1e-4).unwrap();
                if i > 5_000 {
                    a.push(sim.outputs().acceleration);
                }
            }
            a
        };
        let (reference, mine) = (run(1e-10), run(sabb::simulation::DEFAULT_TOLERANCE));
        for axis in 0..3 {
            let r: Vec<f64> = reference.iter().map(|a| a[axis]).collect();
            let m: Vec<f64> = mine.iter().map(|a| a[axis]).collect();
            let worst = relative_error(&m, &r);
            assert!(worst < 1e-2, "ψ0 = {psi_0}, axis {axis}: acceleration off by {worst:.1e} of its spread");
        }
    }
}

/// The accuracy of BENCHMARKS.md (f) at its communication steps 1e-3, 3e-4, 1e-4, 3e-5 and
/// 1e-5 s, where the steps cut short by the master are W-steps and, at 3e-5 and 1e-5 s,
/// most communication points are read from the interpolants of steps taken ahead:
/// max|x − x_ref|/std(x_ref) over 0.5–1 s, worst axis, against tolerance 1e-10 on the
/// 1e-5 s grid, within 1e-3 for δ and 1e-2 for a in both damping regimes. Measured (δ / a,
/// worst over the steps): σ = 0.0025 s 4.6e-7 / 5.1e-3; σ = 2.5e-5 s 1.9e-5 / 2.0e-3
/// (before the steps ahead: 2.4e-7 / 5.1e-3 and 1.7e-5 / 1.9e-3). At 3e-5 s,
/// σ = 0.0025 s, a_x was off by 2.3e-2 while steps could leave a switch in their last
/// 0.5 % (SWITCH_TAIL).
#[test]
fn accuracy_holds_at_every_communication_step() {
    const FINEST: f64 = 1e-5;
    for sigma in [0.0025, 2.5e-5] {
        let params = BearingParams { sigma, e: 0.02, ..Default::default() };
        let run = |tolerance: f64, comm: f64| {
            let mut sim = benchmark_case(&params, tolerance);
            let n = (1.0 / comm).round() as usize;
            let mut out = Vec::with_capacity(n);
            for i in 1..=n {
                sim.advance_to(i as f64 * comm).unwrap();
                let o = sim.outputs();
                out.push([o.displacement, o.acceleration]);
            }
            out
        };
        let reference = run(1e-10, FINEST);
        let mut worst = [0.0f64; 2];
        for comm in [1e-3, 3e-4, 1e-4, 3e-5, 1e-5] {
            let mine = run(sabb::simulation::DEFAULT_TOLERANCE, comm);
            let stride = (comm / FINEST).round() as usize;
            let n = mine.len();
            for (quantity, bound) in [(0, 1e-3), (1, 1e-2)] {
                for axis in 0..3 {
                    let (m, r): (Vec<f64>, Vec<f64>) = (n / 2..n)
                        .map(|k| (mine[k][quantity][axis], reference[(k + 1) * stride - 1][quantity][axis]))
                        .unzip();
                    let error = relative_error(&m, &r);
                    worst[quantity] = worst[quantity].max(error);
                    let name = ["δ", "a"][quantity];
                    assert!(
                        error <= bound,
                        "σ = {sigma}, communication step {comm:e}: {name} axis {axis} off by {error:.1e} of its spread"
                    );
                }
            }
        }
        println!("σ = {sigma}: worst δ {:.1e}, worst a {:.1e}", worst[0], worst[1]);
    }
}
