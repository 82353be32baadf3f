//! Real-time factor against the communication step, through the C ABI of both FMUs, as a
//! coupled master drives them: every communication step sets the inputs, calls
//! fmi2DoStep and reads the outputs a rotor model needs. Prints a Markdown section;
//! scripts/bench.sh appends it to BENCHMARKS.md.
//!
//!     cargo bench --bench small_steps
//!
//! One run of the table's loop alone (σ, communication step), for a profiler or for
//! callgrind's instruction count, which does not vary with the machine's load:
//!
//!     cargo bench --bench small_steps -- --loop 0.0025 1e-5

#[path = "../tests/abi/mod.rs"]
mod abi;
#[path = "../tests/common/accuracy.rs"]
mod accuracy;

use std::time::Instant;

use abi::{Fmu, OK};

const OMEGA: f64 = 50.0;
const FORCE: [f64; 3] = [0.0, 2000.0, 40.0];
const DURATION: f64 = 1.0;
/// The communication steps of the table (s).
const STEPS: [f64; 5] = [1e-3, 3e-4, 1e-4, 3e-5, 1e-5];
/// The reference's grid: every step of the table is a whole multiple of it.
const FINEST: f64 = 1e-5;

/// An instance of sabb.fmu at damping `sigma` and tolerance `tolerance`, initialized at the
/// static equilibrium for [`FORCE`] with the shaft at rest; tolerance 0 leaves the default.
fn sabb(sigma: f64, tolerance: f64) -> Fmu {
    let fmu = Fmu::new("small steps");
    let set = [("sigma", sigma), ("e", 0.02), ("F_x", FORCE[0]), ("F_y", FORCE[1]), ("F_z", FORCE[2])];
    assert_eq!(fmu.set(&set), OK);
    fmu.initialize_at_tolerance(tolerance);
    fmu
}

/// 1 s of the coupled loop at communication step `comm`: each step sets F and ω_s, calls
/// fmi2DoStep and reads `outputs`. Returns the wall time and the samples read.
fn coupled(fmu: &Fmu, comm: f64, outputs: &[&str]) -> (f64, Vec<Vec<f64>>) {
    let inputs: Vec<u32> = ["F_x", "F_y", "F_z", "omega_s"].iter().map(|n| abi::vr(n)).collect();
    let u = [FORCE[0], FORCE[1], FORCE[2], OMEGA];
    let vrs: Vec<u32> = outputs.iter().map(|n| abi::vr(n)).collect();
    let n = (DURATION / comm).round() as usize;
    let mut samples = vec![vec![0.0; vrs.len()]; n];
    let start = Instant::now();
    for (k, out) in samples.iter_mut().enumerate() {
        unsafe {
            (fmu.api.fmi2SetReal)(fmu.c, inputs.as_ptr(), inputs.len(), u.as_ptr());
            assert_eq!((fmu.api.fmi2DoStep)(fmu.c, k as f64 * comm, comm, 1), OK, "{}", fmu.last_message());
            (fmu.api.fmi2GetReal)(fmu.c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr());
        }
    }
    (start.elapsed().as_secs_f64(), samples)
}

const ACCURACY: [&str; 6] = ["delta_x", "delta_y", "delta_z", "a_x", "a_y", "a_z"];

/// Worst over the axes of max|x − x_ref| / std(x_ref) over 0.5–1 s, for δ and for a;
/// `stride` maps the run's samples onto the reference's grid.
fn errors(run: &[Vec<f64>], reference: &[Vec<f64>], stride: usize) -> (f64, f64) {
    let n = run.len();
    let axis = |c: usize| {
        let (x, r): (Vec<f64>, Vec<f64>) = (n / 2..n).map(|k| (run[k][c], reference[(k + 1) * stride - 1][c])).unzip();
        accuracy::relative_error(&x, &r)
    };
    ((0..3).map(axis).fold(0.0, f64::max), (3..6).map(axis).fold(0.0, f64::max))
}

/// The best of 3 wall times of the coupled loop reading δ and v, at the default tolerance.
fn wall(sigma: f64, comm: f64) -> f64 {
    (0..3)
        .map(|_| coupled(&sabb(sigma, 0.0), comm, &["delta_x", "delta_y", "delta_z", "v_x", "v_y", "v_z"]).0)
        .fold(f64::INFINITY, f64::min)
}

/// One exchange of sabb_element.fmu per communication step for 1 s, best of 3: SetReal of
/// its 7 inputs (the journal in contact), fmi2DoStep, GetReal of Ft.
fn element_wall(sigma: f64, comm: f64) -> f64 {
    let f = Fmu::element("small steps");
    assert_eq!(f.set(&[("sigma", sigma)]), OK);
    f.initialize();
    let m = f.model;
    let inputs: Vec<u32> =
        ["delta_x", "delta_y", "delta_z", "v_x", "v_y", "v_z", "omega_s"].iter().map(|n| m.vr(n)).collect();
    let forces: Vec<u32> = ["Ft_x", "Ft_y", "Ft_z"].iter().map(|n| m.vr(n)).collect();
    let n = (DURATION / comm).round() as usize;
    let mut out = [0.0; 3];
    (0..3)
        .map(|_| {
            let start = Instant::now();
            for k in 0..n {
                let u = [1e-6, 17e-6 + 1e-12 * (k % 1000) as f64, 3e-6, 1e-3, -1e-3, 2e-4, OMEGA];
                unsafe {
                    (f.api.fmi2SetReal)(f.c, inputs.as_ptr(), 7, u.as_ptr());
                    (f.api.fmi2DoStep)(f.c, k as f64 * comm, comm, 1);
                    (f.api.fmi2GetReal)(f.c, forces.as_ptr(), 3, out.as_mut_ptr());
                }
            }
            start.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

/// ns per pair of fmi2SetReal(`set`) and fmi2GetReal(`get`) after a doStep, best of 5
/// batches of 100 000; the set value alternates, so the outputs are recomputed each time.
fn exchange_ns(set: &[&str], get: &[&str]) -> f64 {
    let fmu = sabb(0.0025, 0.0);
    unsafe { assert_eq!((fmu.api.fmi2DoStep)(fmu.c, 0.0, 1e-5, 1), OK) };
    let set: Vec<u32> = set.iter().map(|n| abi::vr(n)).collect();
    let get: Vec<u32> = get.iter().map(|n| abi::vr(n)).collect();
    let mut u = vec![0.0; set.len()];
    let mut out = vec![0.0; get.len()];
    let batch = 100_000;
    (0..5)
        .map(|_| {
            let start = Instant::now();
            for k in 0..batch {
                u[0] = (k % 2) as f64;
                unsafe {
                    (fmu.api.fmi2SetReal)(fmu.c, set.as_ptr(), set.len(), u.as_ptr());
                    (fmu.api.fmi2GetReal)(fmu.c, get.as_ptr(), get.len(), out.as_mut_ptr());
                }
            }
            start.elapsed().as_secs_f64() * 1e9 / batch as f64
        })
        .fold(f64::INFINITY, f64::min)
}

/// `duration` s of sabb.fmu, after [`SETTLE`] s, at communication step `comm` under a load that varies, F_y =
/// 2000 N + 100 N·sin(2π·100 Hz·t) like a rotor's: held constant over each step (SetReal
/// alone), or with the rate of the last two values (fmi2SetRealInputDerivatives, as a
/// master that extrapolates its outputs). Returns the wall time and the FMU's evaluations
/// and steps per communication step.
fn varying_load(sigma: f64, comm: f64, duration: f64, ramped: bool) -> (f64, f64, f64) {
    let fmu = sabb(sigma, 0.0);
    let f_y = |t: f64| FORCE[1] + 100.0 * (2.0 * std::f64::consts::PI * 100.0 * t).sin();
    let (vr_f, vr_w) = (abi::vr("F_y"), abi::vr("omega_s"));
    let outputs: Vec<u32> = ["delta_x", "delta_y", "delta_z", "v_x", "v_y", "v_z"].iter().map(|n| abi::vr(n)).collect();
    let mut out = [0.0; 6];
    let (settle, n) = ((SETTLE / comm).round() as usize, (duration / comm).round() as usize);
    let counts = |f: &Fmu| f.get(&["solver_rhs_evaluations", "solver_steps"]).1;
    let (mut start, mut before) = (Instant::now(), vec![0.0; 2]);
    for k in 0..settle + n {
        if k == settle {
            (start, before) = (Instant::now(), counts(&fmu));
        }
        let t = k as f64 * comm;
        let (now, rate) = (f_y(t), (f_y(t) - f_y(t - comm)) / comm);
        unsafe {
            (fmu.api.fmi2SetReal)(fmu.c, [vr_f, vr_w].as_ptr(), 2, [now, OMEGA].as_ptr());
            if ramped {
                (fmu.api.fmi2SetRealInputDerivatives)(fmu.c, &vr_f, 1, &1, &rate);
            }
            assert_eq!((fmu.api.fmi2DoStep)(fmu.c, t, comm, 1), OK, "{}", fmu.last_message());
            (fmu.api.fmi2GetReal)(fmu.c, outputs.as_ptr(), 6, out.as_mut_ptr());
        }
    }
    let wall = start.elapsed().as_secs_f64();
    let after = counts(&fmu);
    (wall, (after[0] - before[0]) / n as f64, (after[1] - before[1]) / n as f64)
}

/// How long [`varying_load`] runs before it measures (s): the start-up from rest is over.
const SETTLE: f64 = 0.2;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.iter().any(|a| a == "--list") {
        return;
    }
    if let Some(i) = args.iter().position(|a| a == "--loop") {
        let number = |k: usize| -> f64 {
            args.get(i + k).and_then(|a| a.parse().ok()).expect("--loop takes σ (s) and the communication step (s)")
        };
        let (sigma, comm) = (number(1), number(2));
        let (w, _) = coupled(&sabb(sigma, 0.0), comm, &["delta_x", "delta_y", "delta_z", "v_x", "v_y", "v_z"]);
        println!(
            "σ = {sigma} s, communication step {comm:e} s: {:.1} times real time, {:.3} µs per step",
            DURATION / w,
            w / (DURATION / comm) * 1e6
        );
        return;
    }
    println!("\n## (f) Real-time factor against the communication step, both FMUs\n");
    println!("`cargo bench --bench small_steps`. 1 s of F = ({}, {}, {}) N, ω_s = {OMEGA} rad/s from t = 0 (start at the static equilibrium), e = 20 mm, N_b = 11, default integrator and tolerance. Each communication step of sabb.fmu sets F and ω_s, calls fmi2DoStep and reads δ and v; wall time best of 3. The evaluations (of the right-hand side, one contact sweep each; a step taken ahead counts its end and midpoint) and the steps are the FMU's own counters over the run, and do not depend on the machine. Errors: max|x − x_ref| / std(x_ref) over 0.5–1 s, worst axis, against the same FMU at tolerance 1e-9 on a {FINEST:.0e} s grid, which differs from tolerance 1e-10 by the figure in the last column of its first row. Each communication step of sabb_element.fmu is one exchange (SetReal of its 7 inputs, the journal in contact; fmi2DoStep; GetReal of Ft): it integrates nothing, so its accuracy is that of its master.\n", FORCE[0], FORCE[1], FORCE[2]);
    println!("| σ (s) | communication step (s) | sabb.fmu real-time factor | µs per communication step | evaluations per communication step | steps per communication step | err δ | err a | sabb_element.fmu real-time factor | ns per exchange | reference converged to (δ / a) |\n|---|---|---|---|---|---|---|---|---|---|---|");
    for sigma in [0.0025, 2.5e-5] {
        let reference = coupled(&sabb(sigma, 1e-9), FINEST, &ACCURACY).1;
        let finer = coupled(&sabb(sigma, 1e-10), FINEST, &ACCURACY).1;
        let converged = errors(&reference, &finer, 1);
        for (i, &comm) in STEPS.iter().enumerate() {
            let w = wall(sigma, comm);
            let fmu = sabb(sigma, 0.0);
            let samples = coupled(&fmu, comm, &ACCURACY).1;
            let (eq, ea) = errors(&samples, &reference, (comm / FINEST).round() as usize);
            let n = DURATION / comm;
            let counts = fmu.get(&["solver_rhs_evaluations", "solver_steps"]).1;
            let e = element_wall(sigma, comm);
            let conv = if i == 0 { format!("{:.0e} / {:.0e}", converged.0, converged.1) } else { String::new() };
            println!(
                "| {sigma} | {comm:.0e} | {:.1} | {:.2} | {:.2} | {:.3} | {eq:.1e} | {ea:.1e} | {:.0} | {:.0} | {conv} |",
                DURATION / w,
                w / n * 1e6,
                counts[0] / n,
                counts[1] / n,
                DURATION / e,
                e / n * 1e9
            );
        }
    }
    println!("\nThe small-step issue's targets for sabb.fmu: real-time factor ≥ 80 at 1e-4 s and ≥ 15 at 1e-5 s in both regimes, no loss at 1e-3 s; for sabb_element.fmu, ≤ 400 ns per exchange. At 3e-5 s and 1e-5 s most communication points lie inside a step taken ahead and are read from its interpolant (README, \"Model decisions and limits\"); at 1e-3 s none does.");
    println!("\nUnder a varying load, F_y = 2000 N + 100 N·sin(2π·100 Hz·t), 0.1 s after 0.2 s of start-up (wall time of one run): held over each communication step (SetReal alone; a jump at every communication point), or ramped at the rate of the last two values (fmi2SetRealInputDerivatives; canInterpolateInputs is true).\n");
    println!("| σ (s) | communication step (s) | F_y | real-time factor | evaluations per communication step | steps per communication step |\n|---|---|---|---|---|---|");
    for sigma in [0.0025, 2.5e-5] {
        for comm in [1e-4, 1e-5] {
            for ramped in [false, true] {
                let (w, evaluations, steps) = varying_load(sigma, comm, 0.1, ramped);
                let how = if ramped { "ramped" } else { "held" };
                println!("| {sigma} | {comm:.0e} | {how} | {:.1} | {evaluations:.2} | {steps:.2} |", 0.1 / w);
            }
        }
    }
    let forces = exchange_ns(&["F_x", "F_y", "F_z"], &["delta_x", "delta_y", "delta_z"]);
    let loop_io =
        exchange_ns(&["F_x", "F_y", "F_z", "omega_s"], &["delta_x", "delta_y", "delta_z", "v_x", "v_y", "v_z"]);
    println!("\n| sabb.fmu, after a doStep | ns | target |\n|---|---|---|");
    println!("| fmi2SetReal(F) + fmi2GetReal(δ): the six coupling variables | {forces:.0} | ≤ 150 |");
    println!("| fmi2SetReal(F, ω_s) + fmi2GetReal(δ, v): the table's loop | {loop_io:.0} | |");
}
