//! Until the first step, a new load re-solves sabb.fmu's static equilibrium (masters
//! that break an algebraic loop at the bearing deliver the partner's load only after
//! initialization); a new speed alone does not, and neither does a load after a step.

mod abi;

use abi::*;

fn delta(f: &Fmu) -> Vec<f64> {
    let (s, q) = f.get(&["delta_x", "delta_y", "delta_z"]);
    assert_eq!(s, OK);
    q
}

#[test]
fn a_load_set_after_initialization_moves_the_start_to_its_equilibrium() {
    let reference = Fmu::new("reference");
    assert_eq!(reference.set(&[("F_y", 2000.0), ("F_z", 40.0)]), OK);
    reference.initialize();
    let expected = delta(&reference);

    let late = Fmu::new("late");
    late.initialize();
    assert_eq!(late.set(&[("F_y", 2000.0), ("F_z", 40.0)]), OK);
    assert_eq!(delta(&late), expected, "the outputs before the first step");
    assert_eq!(late.step(0.0, 1e-3), OK);
    let after = delta(&late);
    let scale = expected.iter().map(|x| x * x).sum::<f64>().sqrt();
    let moved = after.iter().zip(&expected).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt();
    assert!(moved <= 1e-9 * scale, "it stays at rest: moved {moved:e} m");
}

#[test]
fn a_speed_set_after_initialization_starts_from_the_equilibrium_at_rest() {
    let reference = Fmu::new("reference");
    assert_eq!(reference.set(&[("F_y", 2000.0), ("e", 0.02)]), OK);
    reference.initialize();
    let at_rest = delta(&reference);
    assert_eq!(reference.set(&[("omega_s", 50.0)]), OK);
    assert_eq!(delta(&reference), at_rest);
}

#[test]
fn a_load_set_after_the_first_step_is_a_load_step() {
    let f = Fmu::new("stepped");
    f.initialize();
    let at_rest = delta(&f);
    assert_eq!(f.step(0.0, 1e-3), OK);
    assert_eq!(f.set(&[("F_y", 2000.0)]), OK);
    assert_eq!(f.step(1e-3, 1e-3), OK);
    let after = delta(&f);
    assert!(after[1] > at_rest[1] && after[1] < 17e-6, "a transient, not a jump: {after:?}");
}
