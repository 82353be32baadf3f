//! Inputs that change at every communication point and are held over each step, as a
//! coupled master sends them: the load of a rotor, or the speed of a drivetrain. The
//! cases of BENCHMARKS.md's coupled regime, on the Simulation (no FMI in the way): one
//! definition for the example that measures them and the test that pins their accuracy.
#![allow(dead_code)] // each user takes what it needs: the test no timings, the example all

use nalgebra::Vector3;
use sabb::bearing::{BearingParams, Inputs};
use sabb::simulation::{Simulation, SolverSettings};
use sabb::solver::Stats;

/// How the inputs vary; each is held over a communication step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Varying {
    /// F = (0, 2000, 40) N, ω_s = 50 rad/s.
    Constant,
    /// F_y = 2000 N + 100 N·sin(2π·100 Hz·t).
    Load,
    /// ω_s = 50 rad/s + 1 rad/s·sin(2π·10 Hz·t).
    Speed,
}

impl Varying {
    pub fn inputs(self, t: f64) -> Inputs {
        let two_pi = 2.0 * std::f64::consts::PI;
        let f_y = if self == Varying::Load { 2000.0 + 100.0 * (two_pi * 100.0 * t).sin() } else { 2000.0 };
        let omega_s = if self == Varying::Speed { 50.0 + (two_pi * 10.0 * t).sin() } else { 50.0 };
        Inputs { force: Vector3::new(0.0, f_y, 40.0), omega_s }
    }
}

/// A run from the static equilibrium at rest (e = 20 mm), the inputs set at every
/// communication point: the state (δ, v) after each step, and the work and wall time
/// of the second half.
pub struct Run {
    pub states: Vec<[f64; 6]>,
    pub work: Stats,
    pub points: usize,
    pub wall: f64,
}

pub fn run(sigma: f64, case: Varying, comm: f64, tolerance: f64, duration: f64) -> Run {
    let params = BearingParams { sigma, e: 0.02, ..Default::default() };
    let rest = Inputs { omega_s: 0.0, ..case.inputs(0.0) };
    let settings = SolverSettings::Adaptive { tolerance, max_step: f64::INFINITY };
    let mut sim = Simulation::at_equilibrium(params, rest, settings, 0.0).expect("a valid case");
    let n = (duration / comm).round() as usize;
    let mut states = Vec::with_capacity(n);
    let (mut before, mut start) = (sim.stats(), std::time::Instant::now());
    for k in 0..n {
        if k == n / 2 {
            (before, start) = (sim.stats(), std::time::Instant::now());
        }
        sim.set_inputs(case.inputs(k as f64 * comm), Inputs::default());
        sim.advance_to((k + 1) as f64 * comm).expect("the step");
        let y = sim.state();
        states.push([y[0], y[1], y[2], y[3], y[4], y[5]]);
    }
    let wall = start.elapsed().as_secs_f64();
    let s = sim.stats();
    let work = Stats {
        accepted_steps: s.accepted_steps - before.accepted_steps,
        rejected_steps: s.rejected_steps - before.rejected_steps,
        rhs_evaluations: s.rhs_evaluations - before.rhs_evaluations,
        jacobian_evaluations: s.jacobian_evaluations - before.jacobian_evaluations,
    };
    Run { states, work, points: n - n / 2, wall }
}

/// max|x − x_ref|/std(x_ref) over the second half of the states (δ, v) after each step,
/// the worst of the three displacements and the worst of the three velocities.
pub fn errors(states: &[[f64; 6]], reference: &[[f64; 6]]) -> (f64, f64) {
    let half = states.len() / 2;
    let mut worst = [0.0f64; 2];
    for c in 0..6 {
        let x: Vec<f64> = states[half..].iter().map(|s| s[c]).collect();
        let r: Vec<f64> = reference[half..].iter().map(|s| s[c]).collect();
        worst[c / 3] = worst[c / 3].max(super::accuracy::relative_error(&x, &r));
    }
    (worst[0], worst[1])
}
