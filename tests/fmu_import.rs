//! The packaged FMU, loaded by a real FMI importer (the `fmi` crate), behaves
//! as the Rust core says it must.

mod common;

use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation, Common};
use fmi::traits::FmiImport;
use nalgebra::Vector3;
use sabb::bearing::{BearingParams, Inputs};
use sabb::fmi::variables::{Causality, Kind, VARIABLES};
use sabb::simulation::{Simulation, SolverSettings};

use common::{fmu_path, vr};

fn import() -> Fmi2Import {
    fmi::import::from_path(fmu_path()).expect("import target/fmu/sabb.fmu")
}

fn outputs() -> Vec<u32> {
    VARIABLES.iter().filter(|v| v.causality == Causality::Output && v.kind == Kind::Real).map(|v| v.vr).collect()
}

#[test]
fn the_model_description_is_the_one_compiled_in() {
    let import = import();
    let md = import.model_description();
    assert_eq!(md.guid, sabb::fmi::variables::GUID);
    assert_eq!(md.model_variables.variables.len(), VARIABLES.len());
    for (sv, v) in md.model_variables.variables.iter().zip(VARIABLES) {
        assert_eq!(sv.name, v.name);
        assert_eq!(sv.value_reference, v.vr, "{}", v.name);
    }
}

#[test]
fn at_rest_the_ball_force_balances_load_and_gravity() {
    let import = import();
    let mut fmu = import.instantiate_cs("rest", false, false).unwrap();
    let load = [30.0, 1500.0, 300.0];
    fmu.setup_experiment(Some(1e-8), 0.0, None).unwrap();
    fmu.enter_initialization_mode().unwrap();
    fmu.set_real(&[vr("F_x"), vr("F_y"), vr("F_z")], &load).unwrap();
    fmu.exit_initialization_mode().unwrap();
    let mut t = 0.0;
    for _ in 0..200 {
        fmu.do_step(t, 1e-3, true).unwrap();
        t += 1e-3;
    }
    let mut fb = [0.0; 3];
    fmu.get_real(&[vr("Fb_x"), vr("Fb_y"), vr("Fb_z")], &mut fb).unwrap();
    let expected = Vector3::new(load[0], load[1] + 2.0 * 9.81, load[2]);
    let err = (Vector3::from(fb) - expected).norm() / expected.norm();
    assert!(err <= 1e-6, "F_b = {fb:?} against {expected}: relative {err:e}");
}

#[test]
fn fmu_outputs_equal_the_rust_core() {
    // A lively case: lightly damped, unbalance, inner waviness, running at 50 rad/s.
    // (The `fmi` importer has no fmi2SetRealInputDerivatives; ramps are tested from fmpy and robustness.rs.)
    let params = BearingParams { sigma: 2.5e-5, e: 0.02, p_irw: 1e-6, n_irw: 7, ..Default::default() };
    let force = Vector3::new(0.0, 2000.0, 40.0);
    let (h, n, omega) = (1e-3, 300, 50.0);

    let import = import();
    let mut fmu = import.instantiate_cs("core", false, false).unwrap();
    fmu.setup_experiment(None, 0.0, None).unwrap();
    fmu.set_real(&[vr("sigma"), vr("e"), vr("P_irw")], &[params.sigma, params.e, params.p_irw]).unwrap();
    fmu.set_integer(&[vr("N_irw")], &[7]).unwrap();
    fmu.set_real(&[vr("F_y"), vr("F_z"), vr("omega_s")], &[force.y, force.z, omega]).unwrap();
    fmu.enter_initialization_mode().unwrap();
    fmu.exit_initialization_mode().unwrap();

    let mut sim =
        Simulation::at_equilibrium(params, Inputs { force, omega_s: omega }, SolverSettings::default(), 0.0).unwrap();

    let vrs = outputs();
    let mut from_fmu = vec![0.0; vrs.len()];
    let mut worst: f64 = 0.0;
    let mut t = 0.0;
    for _ in 0..n {
        fmu.do_step(t, h, true).unwrap();
        t += h;
        sim.advance_to(t).unwrap();
        fmu.get_real(&vrs, &mut from_fmu).unwrap();
        let o = sim.outputs();
        let core = [
            o.displacement.as_slice(),
            o.velocity.as_slice(),
            o.acceleration.as_slice(),
            o.restoring_force.as_slice(),
            o.secant_stiffness.as_slice(),
            &[o.shaft_angle, o.cage_speed],
            o.tangent_stiffness.as_slice(),
            o.transmitted_force.as_slice(),
            &[o.max_contact_load],
        ]
        .concat();
        for (a, b) in from_fmu.iter().zip(&core) {
            worst = worst.max((a - b).abs() / b.abs().max(1e-300));
        }
    }
    let mut theta = [0.0];
    fmu.get_real(&[vr("theta_s")], &mut theta).unwrap();
    assert!((theta[0] - omega * t).abs() < 1e-9, "θ_s = {} after {t} s at {omega} rad/s", theta[0]);
    assert!(worst <= 1e-12, "largest relative difference FMU/core {worst:e}");
}

#[test]
fn outputs_follow_an_input_set_after_the_step() {
    // The step's own evaluation of the equations of motion serves the outputs until the
    // inputs change: M·a = F − F_b − C·q', so 1000 N more on y is 1000/M m/s² more.
    let import = import();
    let mut fmu = import.instantiate_cs("inputs", false, false).unwrap();
    fmu.setup_experiment(None, 0.0, None).unwrap();
    fmu.set_real(&[vr("F_y"), vr("omega_s")], &[2000.0, 50.0]).unwrap();
    fmu.enter_initialization_mode().unwrap();
    fmu.exit_initialization_mode().unwrap();
    fmu.do_step(0.0, 1e-3, true).unwrap();
    let (mut before, mut after, mut mass) = ([0.0; 2], [0.0; 2], [0.0]);
    fmu.get_real(&[vr("a_y"), vr("k_y")], &mut before).unwrap();
    fmu.get_real(&[vr("M")], &mut mass).unwrap();
    fmu.set_real(&[vr("F_y")], &[3000.0]).unwrap();
    fmu.get_real(&[vr("a_y"), vr("k_y")], &mut after).unwrap();
    let expected = 1000.0 / mass[0];
    assert!(((after[0] - before[0]) - expected).abs() <= 1e-9 * expected, "a_y {} -> {}", before[0], after[0]);
    // The stiffness depends on the state only.
    assert_eq!(after[1], before[1]);
}

#[test]
fn a_serialized_state_restores_and_continues_identically() {
    // RODAS4P in the lightly damped regime, the BDF (its history of differences and its
    // kept Jacobian) in the overdamped one.
    for (solver, sigma) in [(0, 2.5e-5), (2, 0.0025)] {
        serialized_state_restores_and_continues_identically(solver, sigma);
    }
}

fn serialized_state_restores_and_continues_identically(solver: i32, sigma: f64) {
    let import = import();
    let mut a = import.instantiate_cs("a", false, false).unwrap();
    a.set_real(&[vr("sigma"), vr("e")], &[sigma, 0.02]).unwrap();
    a.set_integer(&[vr("solver")], &[solver]).unwrap();
    a.set_real(&[vr("F_y"), vr("F_z"), vr("omega_s")], &[2000.0, 40.0, 50.0]).unwrap();
    a.setup_experiment(None, 0.0, None).unwrap();
    a.enter_initialization_mode().unwrap();
    a.exit_initialization_mode().unwrap();
    let mut t = 0.0;
    for _ in 0..50 {
        a.do_step(t, 1e-3, true).unwrap();
        t += 1e-3;
    }
    let state = a.get_fmu_state().unwrap();
    let bytes = a.serialize_fmu_state(&state).unwrap();
    let vrs = outputs();
    let run = |fmu: &mut fmi::fmi2::instance::InstanceCS, t0: f64| {
        let mut out = Vec::new();
        let mut t = t0;
        let mut values = vec![0.0; vrs.len()];
        for _ in 0..50 {
            fmu.do_step(t, 1e-3, true).unwrap();
            t += 1e-3;
            fmu.get_real(&vrs, &mut values).unwrap();
            out.extend(values.iter().map(|v| v.to_bits()));
        }
        out
    };
    let continued = run(&mut a, t);

    let mut b = import.instantiate_cs("b", false, false).unwrap();
    let restored = b.deserialize_fmu_state(&bytes).unwrap();
    let status: Result<_, _> = b.set_fmu_state(&restored).into();
    assert!(status.is_ok(), "fmi2SetFMUstate: {status:?}");
    assert_eq!(run(&mut b, t), continued, "solver {solver}: the restored instance must continue bit for bit");

    let mut corrupted = bytes.clone();
    corrupted[bytes.len() / 2] ^= 0x40;
    assert!(b.deserialize_fmu_state(&corrupted).is_err(), "a corrupted blob must be refused");
    b.reset().unwrap();
    assert!(b.deserialize_fmu_state(&bytes[..bytes.len() - 1]).is_err(), "a truncated blob must be refused");
}
