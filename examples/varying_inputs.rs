//! The work per communication point of the Simulation under inputs that change at every
//! point and are held over each step (a coupled master's load or speed), against the same
//! inputs held constant, with the errors against tolerance 1e-10 on the second half of
//! 0.3 s: where the time of a coupled bearing goes.
//!
//!   cargo run --release --example varying_inputs [TOLERANCE [SIGMA CASE COMM]]
//!
//! (with SIGMA CASE COMM, e.g. `1e-7 0.0025 Load 1e-4`, that one case; with `work` after
//! them, without the reference run, for a profiler or callgrind).
#[path = "../tests/common/accuracy.rs"]
mod accuracy;
#[path = "../tests/common/varying.rs"]
mod varying;

use varying::{errors, run, Varying};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let tolerance: f64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(1e-7);
    let only = (args.len() >= 5).then(|| (args[2].clone(), args[3].clone(), args[4].clone()));
    let work_only = args.get(5).is_some_and(|a| a == "work");
    println!("tolerance {tolerance:e}; per communication point: accepted and rejected steps, evaluations, Jacobians");
    println!("| sigma (s) | inputs | comm (s) | steps | rejected | evaluations | Jacobians | RTF | delta err/std | v err/std |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for sigma in [0.0025, 2.5e-5] {
        for case in [Varying::Constant, Varying::Load, Varying::Speed] {
            for comm in [1e-3, 3e-4, 1e-4, 3e-5, 1e-5] {
                let wanted = |(s, c, h): &(String, String, String)| {
                    s.parse() == Ok(sigma) && *c == format!("{case:?}") && h.parse() == Ok(comm)
                };
                if only.as_ref().is_some_and(|o| !wanted(o)) {
                    continue;
                }
                let r = run(sigma, case, comm, tolerance, 0.3);
                let (delta, v) = if work_only {
                    (f64::NAN, f64::NAN)
                } else {
                    errors(&r.states, &run(sigma, case, comm, 1e-10, 0.3).states)
                };
                let per = |n: u64| n as f64 / r.points as f64;
                println!(
                    "| {sigma} | {case:?} | {comm:e} | {:.2} | {:.2} | {:.1} | {:.2} | {:.1} | {delta:.1e} | {v:.1e} |",
                    per(r.work.accepted_steps),
                    per(r.work.rejected_steps),
                    per(r.work.rhs_evaluations),
                    per(r.work.jacobian_evaluations),
                    0.15 / r.wall,
                );
            }
        }
    }
}
