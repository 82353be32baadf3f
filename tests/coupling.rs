//! Coupling accuracy, measured: a rigid mass on sabb_element.fmu reproduces sabb.fmu's
//! own trajectory (the monolithic reference) with the Jacobian-based coupling, and the
//! explicit schemes break where the README's coupling table says they do.
//! `cargo run --release --example coupling` prints the whole table.

mod abi;
#[path = "common/coupling.rs"]
mod coupling;

use coupling::*;

const DURATION: f64 = 0.1;
const GRID: f64 = 1e-5;

#[test]
fn corrected_linear_implicit_coupling_is_within_1e_2_of_the_spread_at_1e_4_s_in_both_regimes() {
    for sigma in [0.0025, 2.5e-5] {
        let reference = reference(sigma, DURATION, GRID);
        let run = coupled(Scheme::LinearImplicitCorrected, sigma, 1e-4, DURATION, reference[0]).expect("stable");
        let e = error(&run, 1e-4, &reference, GRID);
        println!("sigma = {sigma}: {e:?}");
        assert!(e.iter().all(|x| *x <= 1e-2), "sigma = {sigma}: error / std = {e:?}");
        // And the coupling converges: a 10x smaller step is more than 10x better.
        let fine = coupled(Scheme::LinearImplicitCorrected, sigma, 1e-5, DURATION, reference[0]).expect("stable");
        let e_fine = error(&fine, 1e-5, &reference, GRID);
        assert!((0..3).all(|k| e_fine[k] < 0.1 * e[k]), "sigma = {sigma}: {e_fine:?} against {e:?}");
    }
}

#[test]
fn explicit_coupling_breaks_at_1e_4_s_where_the_linearised_one_holds() {
    let reference = reference(0.0025, DURATION, GRID);
    for scheme in [Scheme::Jacobi, Scheme::GaussSeidel] {
        assert!(coupled(scheme, 0.0025, 1e-4, DURATION, reference[0]).is_none(), "{scheme:?} should diverge");
    }
    // Gauss-Seidel holds at 5e-6 s in the stiff regime (the table's limit).
    let run = coupled(Scheme::GaussSeidel, 0.0025, 5e-6, 0.02, reference[0]).expect("stable at 5e-6 s");
    assert!(run.iter().all(|q| q.iter().all(|x| x.is_finite())));
    assert!(coupled(Scheme::LinearImplicit, 0.0025, 1e-3, DURATION, reference[0]).is_some());
}
