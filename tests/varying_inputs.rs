//! A coupled master's inputs change at every communication point, each held over the step
//! (issue 28's accuracy bounds): at communication steps of 1e-4 s and 1e-5 s, under the
//! varying load and the varying speed, in both damping regimes, the default integrator
//! stays within max|Δδ| ≤ 1e-4·std(δ) and max|Δv| ≤ 1e-3·std(v) of the same inputs at
//! tolerance 1e-10, over the second half of 0.3 s. A faster way through the jumps must keep
//! these.

#[path = "common/accuracy.rs"]
mod accuracy;
#[path = "common/varying.rs"]
mod varying;

use varying::{errors, run, Varying};

#[test]
fn held_inputs_that_change_at_every_point_keep_the_accuracy_bounds() {
    for sigma in [0.0025, 2.5e-5] {
        for case in [Varying::Load, Varying::Speed] {
            for comm in [1e-4, 1e-5] {
                let (delta, v) =
                    errors(&run(sigma, case, comm, 1e-7, 0.3).states, &run(sigma, case, comm, 1e-10, 0.3).states);
                println!("sigma {sigma} {case:?} comm {comm:e}: delta {delta:.1e} v {v:.1e} of std");
                assert!(delta <= 1e-4, "sigma {sigma} {case:?} at {comm:e} s: delta off by {delta:.1e} of its spread");
                assert!(v <= 1e-3, "sigma {sigma} {case:?} at {comm:e} s: v off by {v:.1e} of its spread");
            }
        }
    }
}
