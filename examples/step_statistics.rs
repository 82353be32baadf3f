//! Where the default integrator spends its steps on a benchmark case, and how accurate it is.
//!
//!     cargo run --release --example step_statistics -- B2 [tol=1e-7] [comm=1e-3] [psi0=0]
//!
//! Runs case B1–B5 of BENCHMARKS.md for 1 s through the Rust core (ω_s switched from 0 to
//! 50 rad/s at t = 0, from the static equilibrium), communication step `comm`, and prints:
//! the work, the worst error on the communication grid over 0.5–1 s against tolerance 1e-10
//! (max|x − x_ref| / std(x_ref), worst axis), the contact switches (a ball coming into or
//! out of contact), the accepted steps by their distance s to the nearest switch, and the
//! law h ∝ s^p of the steps within 3 ms of one (README, "Model decisions and limits").

use nalgebra::Vector3;
use sabb::bearing::dynamics::{displacement, shaft_angle, State, N_STATES};
use sabb::bearing::{Bearing, BearingParams, InputRamp, Inputs};
use sabb::simulation::{nominal_state, BearingProblem, ProblemCache, Simulation, SolverSettings};
use sabb::solver::{Integrator, JacobianShape, Linearization, OdeProblem, Rosenbrock, Stats, Switch};
use std::cell::RefCell;

#[path = "../tests/common/accuracy.rs"]
mod accuracy;

/// The bearing's problem, recording the state at which every step starts.
struct Recording<'a> {
    problem: BearingProblem<'a>,
    step_starts: RefCell<Vec<(f64, State)>>,
}

impl OdeProblem<N_STATES> for Recording<'_> {
    fn rhs(&self, t: f64, y: &State) -> State {
        self.problem.rhs(t, y)
    }
    fn linearize(&self, t: f64, y: &State) -> Linearization<N_STATES> {
        // One linearization per step, kept for its retries: a step starts here.
        self.step_starts.borrow_mut().push((t, *y));
        self.problem.linearize(t, y)
    }
    fn jacobian_shape(&self) -> JacobianShape {
        self.problem.jacobian_shape()
    }
    fn first_switch(&self, t0: f64, y0: &State, t1: f64, y1: &State) -> Option<Switch> {
        self.problem.first_switch(t0, y0, t1, y1)
    }
}

struct Run {
    wall: f64,
    stats: Stats,
    /// (q, a) at the communication points of the second half.
    samples: Vec<[f64; 6]>,
    step_starts: Vec<(f64, State)>,
    /// Contact switches between consecutive step starts (see [`switches`]).
    switches: Vec<(f64, i32)>,
}

fn run(params: &BearingParams, force: Vector3<f64>, tolerance: f64, comm: f64) -> Run {
    let at_rest = Inputs { force, omega_s: 0.0 };
    let start =
        Simulation::at_equilibrium(params.clone(), at_rest, SolverSettings::default(), 0.0).expect("valid case");
    let bearing = start.bearing();
    let inputs = Inputs { omega_s: 50.0, ..at_rest };
    let cache = ProblemCache::default();
    let problem = Recording {
        problem: BearingProblem::new(bearing, InputRamp::constant(inputs), &cache),
        step_starts: RefCell::default(),
    };
    let mut solver = Rosenbrock::new(tolerance, nominal_state(params));
    let (mut t, mut y, mut stats) = (0.0, *start.state(), Stats::default());
    let n = (1.0 / comm).round() as usize;
    let mut samples = Vec::with_capacity(n / 2 + 1);
    let clock = std::time::Instant::now();
    for i in 1..=n {
        solver.integrate(&problem, &mut t, &mut y, i as f64 * comm, &mut stats).expect("integration");
        if 2 * i > n {
            let a = bearing.evaluate(&y, &inputs, &bearing.angles(shaft_angle(&y))).acceleration;
            samples.push([y[0], y[1], y[2], a.x, a.y, a.z]);
        }
    }
    let wall = clock.elapsed().as_secs_f64();
    let step_starts = problem.step_starts.into_inner();
    let switches = switches(bearing, &step_starts);
    Run { wall, stats, samples, step_starts, switches }
}

/// Worst max|x − x_ref| / std(x_ref) over the axes of q (0..3) and of a (3..6).
fn worst_errors(run: &[[f64; 6]], reference: &[[f64; 6]]) -> (f64, f64) {
    let axis = |samples: &[[f64; 6]], k: usize| samples.iter().map(|s| s[k]).collect::<Vec<f64>>();
    let error = |k: usize| accuracy::relative_error(&axis(run, k), &axis(reference, k));
    ((0..3).map(error).fold(0.0, f64::max), (3..6).map(error).fold(0.0, f64::max))
}

/// Switch times between consecutive step starts, by linear interpolation of the contact
/// functions, and whether each is an onset (+1) or a loss (−1).
fn switches(bearing: &Bearing, starts: &[(f64, State)]) -> Vec<(f64, i32)> {
    let n = bearing.ball_count();
    let g = |y: &State| {
        let mut out = vec![0.0; n];
        bearing.contact_functions(&displacement(y), &bearing.angles(shaft_angle(y)), &mut out);
        out
    };
    let mut found = Vec::new();
    let mut previous = g(&starts[0].1);
    for pair in starts.windows(2) {
        let ((t0, _), (t1, y1)) = (pair[0], pair[1]);
        let next = g(&y1);
        for (&a, &b) in previous.iter().zip(&next) {
            if (a > 0.0) != (b > 0.0) {
                found.push((t0 + (t1 - t0) * a / (a - b), if b > 0.0 { 1 } else { -1 }));
            }
        }
        previous = next;
    }
    found.sort_by(|x, y| x.0.total_cmp(&y.0));
    found
}

fn arg(name: &str, default: f64) -> f64 {
    std::env::args()
        .skip(1)
        .find_map(|a| a.strip_prefix(&format!("{name}=")).map(|v| v.parse().expect("a number")))
        .unwrap_or(default)
}

fn main() {
    let case = std::env::args().nth(1).unwrap_or_else(|| "B1".into());
    let (sigma, wavy, force) = match case.as_str() {
        "B1" => (0.0025, false, Vector3::new(0.0, 2000.0, 40.0)),
        "B2" => (0.0025, true, Vector3::new(0.0, 2000.0, 40.0)),
        "B3" => (2.5e-5, false, Vector3::new(0.0, 2000.0, 40.0)),
        "B4" => (2.5e-5, true, Vector3::new(0.0, 2000.0, 40.0)),
        "B5" => (0.0025, false, Vector3::new(0.0, 8000.0, 1000.0)),
        other => panic!("unknown case {other}: B1 to B5"),
    };
    let (tolerance, comm, psi_0) = (arg("tol", 1e-7), arg("comm", 1e-3), arg("psi0", 0.0));
    let params =
        BearingParams { sigma, e: 0.02, p_irw: if wavy { 2e-6 } else { 0.0 }, n_irw: 7, psi_0, ..Default::default() };
    let mine = run(&params, force, tolerance, comm);
    let reference = run(&params, force, 1e-10, comm);
    let (err_q, err_a) = worst_errors(&mine.samples, &reference.samples);
    let s = mine.stats;
    println!("{case}: 1 s, tolerance {tolerance:e}, communication step {comm:e} s, ψ0 = {psi_0}");
    println!(
        "  work: {} steps, {} rejected, {} RHS evaluations, {} Jacobians, {:.1} ms",
        s.accepted_steps,
        s.rejected_steps,
        s.rhs_evaluations,
        s.jacobian_evaluations,
        mine.wall * 1e3
    );
    println!("  against tolerance 1e-10 over 0.5–1 s, worst axis: err q {err_q:.1e}, err a {err_a:.1e}");

    let found = &mine.switches;
    let onsets = found.iter().filter(|s| s.1 > 0).count();
    println!("  contact switches: {} ({onsets} onsets, {} losses)", found.len(), found.len() - onsets);

    // Accepted steps (start t, size h), their distance to the nearest switch, and whether
    // they end on a communication point (cut short there, so not the controller's choice).
    let steps: Vec<(f64, f64, f64, bool)> = mine
        .step_starts
        .windows(2)
        .map(|pair| {
            let (t, h) = (pair[0].0, pair[1].0 - pair[0].0);
            let after = found.iter().rev().find(|s| s.0 <= t).map_or(f64::INFINITY, |s| t - s.0);
            let before = found.iter().find(|s| s.0 >= t + h).map_or(f64::INFINITY, |s| s.0 - t - h);
            let on_grid = ((t + h) / comm - ((t + h) / comm).round()).abs() < 1e-6;
            (t, h, after.min(before), on_grid)
        })
        .collect();
    // After the start-up (ω_s switched on at t = 0).
    let steps: Vec<_> = steps.into_iter().filter(|x| x.0 > 0.1).collect();
    println!("  accepted steps after 0.1 s by distance s to the nearest switch:");
    let total = steps.len();
    for (lo, hi, label) in [
        (0.0, 1e-5, "s < 10 µs"),
        (1e-5, 1e-4, "10–100 µs"),
        (1e-4, 1e-3, "0.1–1 ms"),
        (1e-3, 3e-3, "1–3 ms"),
        (3e-3, f64::INFINITY, "s > 3 ms"),
    ] {
        let count = steps.iter().filter(|x| x.2 >= lo && x.2 < hi).count();
        println!("    {label:>10}: {count:6} ({:.0} %)", 100.0 * count as f64 / total as f64);
    }
    // Least squares of log h on log s over 2e-5 < s < 3e-3, steps not cut by the grid.
    let fit: Vec<(f64, f64)> =
        steps.iter().filter(|x| !x.3 && x.2 > 2e-5 && x.2 < 3e-3).map(|x| (x.2.ln(), x.1.ln())).collect();
    let m = fit.len() as f64;
    let (sx, sy) = fit.iter().fold((0.0, 0.0), |acc, p| (acc.0 + p.0, acc.1 + p.1));
    let (sxx, sxy) = fit.iter().fold((0.0, 0.0), |acc, p| (acc.0 + p.0 * p.0, acc.1 + p.0 * p.1));
    let slope = (m * sxy - sx * sy) / (m * sxx - sx * sx);
    let intercept = (sy - slope * sx) / m;
    println!(
        "  within 2e-5 < s < 3e-3 s the steps grow as h ∝ s^{slope:.2} (h = {:.2e} s at s = 1 ms; {} steps)",
        (intercept + slope * 1e-3f64.ln()).exp(),
        fit.len()
    );
    let mut far: Vec<f64> = steps.iter().filter(|x| !x.3 && x.2 > 5e-3).map(|x| x.1).collect();
    far.sort_by(f64::total_cmp);
    if let Some(median) = far.get(far.len() / 2) {
        println!("  median step more than 5 ms from any switch: {median:.2e} s ({} steps)", far.len());
    }
}
