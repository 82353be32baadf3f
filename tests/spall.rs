//! Localized defects (docs/model.md §3, Spalls): a spall is clearance where a ball is over it,
//! the rectangular profile's edges end integration steps, and both profiles converge.

use std::cell::RefCell;
use std::f64::consts::{PI, TAU};

use nalgebra::Vector3;
use sabb::bearing::{Bearing, BearingParams, ElementForce, Inputs, Spall, SpallProfile};
use sabb::simulation::{Simulation, SolverSettings};

/// The running condition of the fault-signature cases, F = (0, 2000, 40) N at ω_s = 50 rad/s.
fn running() -> Inputs {
    Inputs { force: Vector3::new(0.0, 2000.0, 40.0), omega_s: 50.0 }
}

fn spall(depth: f64) -> Spall {
    Spall { depth, width: 0.05, position: 0.0, row: 1 }
}

/// δ at every communication point of `duration` s in steps of `step`.
fn run(params: BearingParams, settings: SolverSettings, duration: f64, step: f64) -> Vec<Vector3<f64>> {
    let u = running();
    let at_rest = Inputs { omega_s: 0.0, ..u };
    let mut sim = Simulation::at_equilibrium(params, at_rest, settings, 0.0).unwrap();
    sim.set_inputs(u, Inputs::default());
    let n = (duration / step).round() as usize;
    (1..=n)
        .map(|i| {
            sim.advance_to(i as f64 * step).unwrap();
            sim.outputs().displacement
        })
        .collect()
}

#[test]
fn a_spall_of_no_depth_changes_nothing_to_the_last_bit() {
    // Every other spall parameter away from its default: with depth 0 they must not matter.
    let moved = Spall { depth: 0.0, width: 0.3, position: 1.0, row: 2 };
    let params = BearingParams { sigma: 2.5e-5, p_irw: 1e-6, n_irw: 7, ..Default::default() };
    let quiet =
        BearingParams { spall_or: moved, spall_ir: moved, spall_profile: SpallProfile::Rectangular, ..params.clone() };
    let settings = SolverSettings::default();
    assert_eq!(run(params.clone(), settings, 0.05, 1e-3), run(quiet.clone(), settings, 0.05, 1e-3));
    let (a, b) = (Bearing::new(params), Bearing::new(quiet));
    let q = Vector3::new(1e-6, 17e-6, 3e-6);
    let v = Vector3::new(1e-3, -2e-3, 3e-4);
    for theta in [0.0, 0.4, 2.1] {
        let force = |b: &Bearing| -> ElementForce { b.element_force(&q, &v, &b.angles(theta)) };
        assert_eq!(force(&a), force(&b));
        assert_eq!(a.contact_jacobian(&q, &a.angles(theta)), b.contact_jacobian(&q, &b.angles(theta)));
    }
}

#[test]
fn a_ball_over_an_outer_spall_carries_what_the_added_clearance_predicts() {
    // ψ0 = 0: ball 0 of row 1 is at the top (+y), the most loaded ball under F_y > 0 and
    // gravity, and the spall's centre is under it (u = 0, so d = h for either profile).
    let h = 5e-6;
    let load = Inputs { omega_s: 0.0, ..running() };
    for profile in [SpallProfile::HalfSine, SpallProfile::Rectangular] {
        let plain = BearingParams::default();
        let spalled = BearingParams { spall_or: spall(h), spall_profile: profile, ..plain.clone() };
        let bearing = Bearing::new(spalled.clone());
        let q = bearing.static_equilibrium(0.0, &load).unwrap().displacement;
        let with = bearing.ball_contacts(&q, 0.0);
        let without = Bearing::new(plain.clone()).ball_contacts(&q, 0.0);
        // The contact law with the clearance term larger by h for every ball (P_n/2 + h).
        let clearance =
            Bearing::new(BearingParams { p_n: plain.p_n + 2.0 * h, ..plain.clone() }).ball_contacts(&q, 0.0);
        let most_loaded = without.iter().enumerate().max_by(|a, b| a.1.load.total_cmp(&b.1.load)).unwrap().0;
        assert_eq!(most_loaded, 0, "ball 0 of row 1 carries the most");
        let (over, predicted) = (with[0].load, clearance[0].load);
        assert!(over < without[0].load - 10.0, "{profile:?}: {over} N over the spall, {} N without", without[0].load);
        assert!((over - predicted).abs() <= 1e-9 * predicted, "{profile:?}: {over} N, predicted {predicted} N");
        // Every other ball carries what it carries without the spall, at the same q.
        for (k, (a, b)) in with.iter().zip(&without).enumerate().skip(1) {
            assert!((a.load - b.load).abs() <= 1e-9 * b.load.max(1.0), "ball {k}: {} vs {}", a.load, b.load);
        }
        // And the equilibrium holds the load with the spalled ball carrying less.
        let plain_q = Bearing::new(plain).static_equilibrium(0.0, &load).unwrap().displacement;
        assert!(q.y > plain_q.y, "{profile:?}: the shaft sinks into the spall ({} vs {} m)", q.y, plain_q.y);
        let summary = bearing.contact_summary(&q, &bearing.angles(0.0));
        let top = with.iter().map(|b| b.load).fold(0.0, f64::max);
        assert_eq!(summary.max_load, top, "Q_max sees the spall");
    }
}

/// The times in (0, t1) at which a ball of the spall's row reaches an edge of an
/// outer-race window, with ψ0 = θ0_s = 0 and θ_s = ω0·t + α·t²/2 (ω0, α ≥ 0, not both 0):
/// u_k = wrap(ω_c/ω_s·θ_s + π·k/N_b − φ) crosses ±width/2.
fn outer_edges(bearing: &Bearing, spall: &Spall, omega0: f64, alpha: f64, t1: f64) -> Vec<f64> {
    let n_b = bearing.params().n_b;
    let ratio = bearing.cage_ratio();
    let time_of = |theta: f64| {
        if alpha == 0.0 {
            theta / omega0
        } else {
            (-omega0 + (omega0 * omega0 + 2.0 * alpha * theta).sqrt()) / alpha
        }
    };
    let theta_end = omega0 * t1 + 0.5 * alpha * t1 * t1;
    let mut edges = Vec::new();
    for j in 0..n_b {
        let k = 2 * j + spall.row - 1;
        let phi_k = PI * k as f64 / n_b as f64;
        for edge in [-0.5 * spall.width, 0.5 * spall.width] {
            // ratio·θ_s = edge + φ − φ_k + 2π·m
            let base = edge + spall.position - phi_k;
            let mut m = (-base / TAU).ceil() as i64;
            loop {
                let theta = (base + TAU * m as f64) / ratio;
                if theta >= theta_end {
                    break;
                }
                if theta > 0.0 {
                    edges.push(time_of(theta));
                }
                m += 1;
            }
        }
    }
    edges.sort_by(f64::total_cmp);
    edges
}

#[test]
fn the_rectangular_profile_jumps_only_on_step_boundaries() {
    let s = Spall { depth: 10e-6, width: 0.05, position: 0.3, row: 1 };
    let params =
        BearingParams { spall_or: s, spall_profile: SpallProfile::Rectangular, sigma: 2.5e-5, ..Default::default() };
    let u = running();
    // Constant speed with each integrator; and a run-up, ω_s = 20 + 200·t rad/s, set once
    // as an input ramp (fmi2SetRealInputDerivatives), so that θ_s is quadratic in t.
    let ramp = Inputs { force: Vector3::zeros(), omega_s: 200.0 };
    let runs = [
        (SolverSettings::default(), u, Inputs::default()),
        (SolverSettings::Bdf { tolerance: 1e-8, max_step: f64::INFINITY }, u, Inputs::default()),
        (SolverSettings::FixedRk4 { step: 2e-6 }, u, Inputs::default()),
        (SolverSettings::default(), Inputs { omega_s: 20.0, ..u }, ramp),
    ];
    for (settings, start, rate) in runs {
        let mut sim = Simulation::at_equilibrium(params.clone(), Inputs { omega_s: 0.0, ..u }, settings, 0.0).unwrap();
        sim.set_inputs(start, rate);
        let ends = RefCell::new(Vec::new());
        let record = |t: f64, _: &sabb::bearing::State| ends.borrow_mut().push(t);
        let duration = 0.3;
        for i in 1..=300 {
            sim.advance_observed(i as f64 * 1e-3, Some(&record)).unwrap();
        }
        let ends = ends.into_inner();
        let edges = outer_edges(sim.bearing(), &s, start.omega_s, rate.omega_s, duration);
        assert!(edges.len() >= 20, "{} edges in {duration} s", edges.len());
        for t_e in &edges {
            let nearest = ends.iter().map(|t| (t - t_e).abs()).fold(f64::INFINITY, f64::min);
            assert!(nearest < 1e-12, "{settings:?}: no step ends at the edge {t_e} s (nearest {nearest:e} s)");
        }
        // Between two step ends the depth profile does not jump: no edge lies strictly inside.
        for w in ends.windows(2) {
            assert!(
                !edges.iter().any(|t| *t > w[0] + 1e-12 && *t < w[1] - 1e-12),
                "{settings:?}: a step from {} to {} s holds an edge",
                w[0],
                w[1]
            );
        }
    }
}

#[test]
fn both_profiles_converge_as_the_tolerance_tightens() {
    for profile in [SpallProfile::HalfSine, SpallProfile::Rectangular] {
        for race in ["outer", "inner"] {
            let s = spall(20e-6);
            let (spall_or, spall_ir) = if race == "outer" { (s, Spall::default()) } else { (Spall::default(), s) };
            let params =
                BearingParams { spall_or, spall_ir, spall_profile: profile, sigma: 2.5e-5, ..Default::default() };
            let at = |tolerance: f64| {
                run(params.clone(), SolverSettings::Adaptive { tolerance, max_step: f64::INFINITY }, 0.1, 1e-4)
            };
            let reference = at(1e-11);
            let mean = reference.iter().map(|q| q.y).sum::<f64>() / reference.len() as f64;
            let std = (reference.iter().map(|q| (q.y - mean).powi(2)).sum::<f64>() / reference.len() as f64).sqrt();
            let errors: Vec<f64> = [1e-5, 1e-7, 1e-9]
                .iter()
                .map(|&tol| at(tol).iter().zip(&reference).map(|(a, b)| (a - b).amax()).fold(0.0, f64::max))
                .collect();
            assert!(errors[1] < errors[0] && errors[2] < errors[1], "{profile:?} {race}: {errors:?}");
            assert!(errors[2] < 1e-3 * std, "{profile:?} {race}: {errors:?} m against std {std:e} m");
        }
    }
}

#[test]
fn an_inner_spall_turns_with_the_shaft() {
    // A ball sits still at the top (ω_s = 0 keeps the cage still); turning θ0_s carries an
    // inner spall under it and away, while an outer spall stays where it is.
    let load = Inputs { omega_s: 0.0, ..running() };
    let q = Bearing::new(BearingParams::default()).static_equilibrium(0.0, &load).unwrap().displacement;
    let top_load = |params: BearingParams, theta: f64| Bearing::new(params).ball_contacts(&q, theta)[0].load;
    let inner = BearingParams { spall_ir: spall(5e-6), ..Default::default() };
    let outer = BearingParams { spall_or: spall(5e-6), ..Default::default() };
    // θ_s turns the inner race by θ and the cage by ω_c/ω_s·θ: the ball is at u = (ρ − 1)·θ.
    let ratio = Bearing::new(BearingParams::default()).cage_ratio();
    let inside = 0.02 / (1.0 - ratio);
    let outside = 0.03 / (1.0 - ratio);
    let clean = top_load(BearingParams::default(), inside);
    assert!(top_load(inner.clone(), inside) < clean);
    assert_eq!(top_load(inner, outside), top_load(BearingParams::default(), outside));
    // The outer spall at φ = 0 is under the ball while the cage turns less than 0.025 rad.
    assert!(top_load(outer.clone(), 0.02 / ratio) < top_load(BearingParams::default(), 0.02 / ratio));
    assert_eq!(top_load(outer, 0.03 / ratio), top_load(BearingParams::default(), 0.03 / ratio));
}

#[test]
fn the_force_element_over_a_spall_keeps_its_exact_derivatives() {
    // Ball 0 of row 1 over both spalls at θ_s = 0.4 (cage at 0.159 rad): ∂F_t/∂q against
    // central differences of F_t, for both profiles and both damping laws.
    for profile in [SpallProfile::HalfSine, SpallProfile::Rectangular] {
        for damping_law in [sabb::bearing::DampingLaw::Tangent, sabb::bearing::DampingLaw::Secant] {
            let params = BearingParams {
                spall_or: Spall { depth: 3e-6, width: 0.3, position: 0.21, row: 1 },
                spall_ir: Spall { depth: 2e-6, width: 0.3, position: -0.2, row: 1 },
                spall_profile: profile,
                damping_law,
                ..Default::default()
            };
            let b = Bearing::new(params);
            let (q, v, theta) = (Vector3::new(1e-6, 17e-6, 3e-6), Vector3::new(1e-3, -2e-3, 3e-4), 0.4);
            let plain = Bearing::new(BearingParams { spall_profile: profile, damping_law, ..Default::default() });
            assert!(
                b.element_force(&q, &v, &b.angles(theta)).transmitted_force.y
                    < plain.element_force(&q, &v, &plain.angles(theta)).transmitted_force.y
            );
            let exact = b.element_forces(&q, &v, &b.angles(theta)).stiffness;
            for m in 0..3 {
                let h = 1e-11;
                let (mut qp, mut qm) = (q, q);
                qp[m] += h;
                qm[m] -= h;
                let fd = (b.element_force(&qp, &v, &b.angles(theta)).transmitted_force
                    - b.element_force(&qm, &v, &b.angles(theta)).transmitted_force)
                    / (2.0 * h);
                let scale = exact.column(m).amax();
                assert!(
                    (exact.column(m) - fd).amax() <= 1e-5 * scale,
                    "{profile:?} {damping_law:?} column {m}: {} vs {fd}",
                    exact.column(m)
                );
            }
        }
    }
}
