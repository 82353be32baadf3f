//! sabb.fmu where it is coupled: inputs that change at every communication point, held
//! over each step, as a drivetrain or a rotor sends them, against the same inputs held
//! constant, through the C ABI. Each communication step sets F_x, F_y, F_z and ω_s, calls
//! fmi2DoStep and reads δ and v. Prints a Markdown section; scripts/bench.sh appends it
//! to BENCHMARKS.md.
//!
//!     cargo bench --bench coupled
//!
//! One run of one row's loop (σ, inputs, communication step), for a profiler or for
//! callgrind's instruction count, which does not vary with the machine's load:
//!
//!     cargo bench --bench coupled -- --loop 0.0025 load 1e-5

#[path = "../tests/abi/mod.rs"]
mod abi;
#[path = "../tests/common/accuracy.rs"]
mod accuracy;
#[path = "../tests/common/varying.rs"]
mod varying;

use std::time::Instant;

use abi::{Fmu, OK};
use varying::{errors, Varying};

/// The communication steps of the table (s).
const STEPS: [f64; 5] = [1e-3, 3e-4, 1e-4, 3e-5, 1e-5];
/// The run timed (s).
const DURATION: f64 = 1.0;
/// The run whose second half is compared with tolerance 1e-10 (s).
const ACCURACY_RUN: f64 = 0.3;

/// The name of a row's inputs in the table.
fn name(inputs: Varying) -> &'static str {
    match inputs {
        Varying::Constant => "constant",
        Varying::Load => "F_y varying",
        Varying::Speed => "ω_s varying",
    }
}

/// F_x, F_y, F_z and ω_s at t, as SetReal takes them.
fn values(inputs: Varying, t: f64) -> [f64; 4] {
    let u = inputs.inputs(t);
    [u.force.x, u.force.y, u.force.z, u.omega_s]
}

/// An instance at damping `sigma` and tolerance `tolerance` (0: the default), initialized
/// at the static equilibrium for F with the shaft at rest.
fn sabb(sigma: f64, tolerance: f64) -> Fmu {
    let fmu = Fmu::new("coupled");
    let set = [("sigma", sigma), ("e", 0.02), ("F_x", 0.0), ("F_y", 2000.0), ("F_z", 40.0)];
    assert_eq!(fmu.set(&set), OK);
    fmu.initialize_at_tolerance(tolerance);
    fmu
}

/// What one run of the loop gives: its wall time, the states read, and the FMU's
/// evaluations and steps per communication point.
struct Run {
    wall: f64,
    states: Vec<[f64; 6]>,
    evaluations: f64,
    steps: f64,
}

/// `duration` s of the coupled loop at communication step `comm`.
fn run(sigma: f64, inputs: Varying, comm: f64, tolerance: f64, duration: f64) -> Run {
    let fmu = sabb(sigma, tolerance);
    let vr_in: Vec<u32> = ["F_x", "F_y", "F_z", "omega_s"].iter().map(|n| abi::vr(n)).collect();
    let vr_out: Vec<u32> = ["delta_x", "delta_y", "delta_z", "v_x", "v_y", "v_z"].iter().map(|n| abi::vr(n)).collect();
    let n = (duration / comm).round() as usize;
    let mut states = vec![[0.0; 6]; n];
    let start = Instant::now();
    for (k, out) in states.iter_mut().enumerate() {
        let t = k as f64 * comm;
        unsafe {
            (fmu.api.fmi2SetReal)(fmu.c, vr_in.as_ptr(), 4, values(inputs, t).as_ptr());
            assert_eq!((fmu.api.fmi2DoStep)(fmu.c, t, comm, 1), OK, "{}", fmu.last_message());
            (fmu.api.fmi2GetReal)(fmu.c, vr_out.as_ptr(), 6, out.as_mut_ptr());
        }
    }
    let wall = start.elapsed().as_secs_f64();
    let counts = fmu.get(&["solver_rhs_evaluations", "solver_steps"]).1;
    Run { wall, states, evaluations: counts[0] / n as f64, steps: counts[1] / n as f64 }
}

/// The best wall time of three runs, with the work of one (the same in each).
fn timed(sigma: f64, inputs: Varying, comm: f64) -> Run {
    let mut best = run(sigma, inputs, comm, 0.0, DURATION);
    for _ in 0..2 {
        best.wall = best.wall.min(run(sigma, inputs, comm, 0.0, DURATION).wall);
    }
    best
}

fn inputs_named(name: &str) -> Varying {
    match name {
        "constant" => Varying::Constant,
        "load" => Varying::Load,
        "speed" => Varying::Speed,
        other => panic!("inputs {other}: constant, load or speed"),
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.iter().any(|a| a == "--list") {
        return;
    }
    if let Some(i) = args.iter().position(|a| a == "--loop") {
        let arg = |k: usize| args.get(i + k).expect("--loop takes σ (s), the inputs and the communication step (s)");
        let (sigma, inputs, comm) = (arg(1).parse().unwrap(), inputs_named(arg(2)), arg(3).parse().unwrap());
        let r = run(sigma, inputs, comm, 0.0, DURATION);
        println!("{:.1} times real time, {:.2} evaluations per point", DURATION / r.wall, r.evaluations);
        return;
    }
    println!("\n## (h) Coupled: inputs that change at every communication point\n");
    println!("`cargo bench --bench coupled`. sabb.fmu through its C ABI, F = (0, 2000, 40) N, ω_s = 50 rad/s, e = 20 mm, N_b = 11, from the static equilibrium with the shaft at rest, default integrator and tolerance. Each communication step sets F_x, F_y, F_z and ω_s, calls fmi2DoStep and reads δ and v. F_y varying: 2000 N + 100 N·sin(2π·100 Hz·t); ω_s varying: 50 rad/s + 1 rad/s·sin(2π·10 Hz·t); each held over the step (SetReal alone: a jump at every point). Real-time factor over {DURATION} s, best of 3 wall times; its ratio to the constant row's at the same step. Evaluations (of the right-hand side, one contact sweep each) and steps are the FMU's own counters per communication point: they do not depend on the machine's load. Errors: max|x − x_ref| / std(x_ref) over the second half of {ACCURACY_RUN} s, worst axis, against the same FMU at tolerance 1e-10 fed the same inputs.\n");
    println!("| σ (s) | inputs | communication step (s) | real-time factor | against constant | µs per point | evaluations per point | steps per point | err δ | err v |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    let mut small_step_ratios = Vec::new();
    for sigma in [0.0025, 2.5e-5] {
        let constant: Vec<Run> = STEPS.iter().map(|&comm| timed(sigma, Varying::Constant, comm)).collect();
        // RTF(1e-4 s) / RTF(1e-3 s).
        small_step_ratios.push((sigma, constant[0].wall / constant[2].wall));
        for inputs in [Varying::Constant, Varying::Load, Varying::Speed] {
            for (i, &comm) in STEPS.iter().enumerate() {
                let r = if inputs == Varying::Constant { &constant[i] } else { &timed(sigma, inputs, comm) };
                let rtf = DURATION / r.wall;
                let short = run(sigma, inputs, comm, 0.0, ACCURACY_RUN);
                let (ed, ev) = errors(&short.states, &run(sigma, inputs, comm, 1e-10, ACCURACY_RUN).states);
                println!(
                    "| {sigma} | {} | {comm:.0e} | {rtf:.1} | {:.2} | {:.2} | {:.2} | {:.3} | {ed:.1e} | {ev:.1e} |",
                    name(inputs),
                    rtf * constant[i].wall / DURATION,
                    r.wall / (DURATION / comm) * 1e6,
                    r.evaluations,
                    r.steps,
                );
            }
        }
    }
    println!(
        "\nConstant inputs, RTF(1e-4 s) / RTF(1e-3 s) (target ≥ 0.8): {}.",
        small_step_ratios.iter().map(|(s, r)| format!("{r:.2} at σ = {s} s")).collect::<Vec<_>>().join(", ")
    );
    println!("\nThe coupled issue's targets: RTF(varying) / RTF(constant) ≥ 0.5 at 1e-3 s and 1e-4 s, ≥ 0.25 at 1e-5 s; err δ ≤ 1e-4 and err v ≤ 1e-3 at 1e-4 s and 1e-5 s (pinned by tests/varying_inputs.rs on the Simulation itself). docs/tuning.md, \"Inputs that change at every communication point\", has the profile of where the time goes.");
}
