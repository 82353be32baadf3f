//! RODAS4P (this crate) against diffsol 0.19's stiff solvers (BDF, ESDIRK34, TR-BDF2)
//! on the benchmark cases of BENCHMARKS.md: same equations, same analytic Jacobian,
//! same tolerances; errors against the same converged reference (RODAS4P at 1e-10).
//!
//! Run: `cargo run --release --manifest-path compare/diffsol/Cargo.toml`
//! (scripts/bench.sh does, and appends the table to BENCHMARKS.md).

use std::cell::RefCell;
use std::time::Instant;

use diffsol::{NalgebraLU, NalgebraMat, OdeBuilder, OdeSolverMethod};
use nalgebra::Vector3;
use sabb::bearing::dynamics::{state, Jacobian};
use sabb::bearing::{Bearing, BearingParams, InputRamp, Inputs, State};
use sabb::simulation::{nominal_state, outputs_at, Simulation, SolverSettings, DEFAULT_TOLERANCE};

struct Case {
    name: &'static str,
    sigma: f64,
    p_irw: f64,
    force: [f64; 3],
}

const OMEGA: f64 = 50.0;
const COMM: f64 = 1e-3;

fn params(c: &Case) -> BearingParams {
    let mut p = BearingParams { sigma: c.sigma, e: 0.02, ..Default::default() };
    if c.p_irw > 0.0 {
        p.p_irw = c.p_irw;
        p.n_irw = 7;
    }
    p
}

/// q and a on the communication grid.
type Samples = Vec<[f64; 6]>;

fn sample(bearing: &Bearing, y: &State, u: &Inputs) -> [f64; 6] {
    let o = outputs_at(bearing, y, u);
    [o.displacement.x, o.displacement.y, o.displacement.z, o.acceleration.x, o.acceleration.y, o.acceleration.z]
}

/// This crate's integrators through `Simulation`, stopping at every communication point.
fn ours(c: &Case, settings: SolverSettings) -> (f64, u64, Samples) {
    let u0 = Inputs { force: Vector3::from(c.force), omega_s: 0.0 };
    let mut sim = Simulation::at_equilibrium(params(c), u0, settings, 0.0).unwrap();
    sim.set_inputs(Inputs { omega_s: OMEGA, ..u0 }, Inputs::default());
    let n = (1.0 / COMM).round() as usize;
    let mut out = Vec::with_capacity(n);
    let start = Instant::now();
    for k in 0..n {
        sim.advance_to((k + 1) as f64 * COMM).unwrap();
        out.push(sample(sim.bearing(), sim.state(), &sim.inputs().at(sim.time())));
    }
    (start.elapsed().as_secs_f64(), sim.stats().accepted_steps, out)
}

#[derive(Clone, Copy)]
enum Method {
    Bdf,
    /// BDF stopped at every communication point, as an FMU must.
    BdfStopping,
    Esdirk34,
    TrBdf2,
}

/// Steps to every point of `t_eval`, stopping there, and returns the states.
fn solve_stopping<'a, Eqn, S>(s: &mut S, t_eval: &[f64]) -> Result<Vec<State>, String>
where
    Eqn: diffsol::OdeEquations<T = f64, V = diffsol::NalgebraVec<f64>> + 'a,
    S: OdeSolverMethod<'a, Eqn>,
{
    let mut out = Vec::with_capacity(t_eval.len());
    for &t in t_eval {
        s.set_stop_time(t).map_err(|e| e.to_string())?;
        while !matches!(s.step().map_err(|e| e.to_string())?, diffsol::OdeSolverStopReason::TstopReached) {}
        let y = s.state().y;
        out.push(State::from_fn(|i, _| y[i]));
    }
    Ok(out)
}

fn diffsol(c: &Case, method: Method, tolerance: f64) -> Result<(f64, usize, Samples), String> {
    let bearing = Bearing::new(params(c));
    let u0 = Inputs { force: Vector3::from(c.force), omega_s: 0.0 };
    let q0 = bearing.static_equilibrium(0.0, &u0).map_err(|e| e.to_string())?.displacement;
    let y0 = state(q0, Vector3::zeros(), 0.0);
    let u = Inputs { omega_s: OMEGA, ..u0 };
    let ramp = InputRamp::constant(u);
    let atol = nominal_state(bearing.params()) * tolerance;
    // diffsol asks for J·v column by column at one point: linearize once per point.
    let cache: RefCell<Option<([f64; 7], f64, Jacobian)>> = RefCell::new(None);
    let mut problem = OdeBuilder::<NalgebraMat<f64>>::new()
        .rtol(tolerance)
        .atol(atol.iter().copied())
        .rhs_implicit(
            |x, _p, _t, y| {
                let at = State::from_column_slice(x);
                let f = bearing.state_derivative(&at, &u, &bearing.angles(at[6]));
                y.copy_from_slice(f.as_slice());
            },
            |x, _p, t, v, y| {
                let key: [f64; 7] = x.try_into().unwrap();
                let mut c = cache.borrow_mut();
                if !matches!(&*c, Some((k, kt, _)) if *k == key && *kt == t) {
                    let y = State::from_column_slice(x);
                    let j = bearing.linearize(t, &y, &ramp, &bearing.angles(y[6])).dfdy;
                    *c = Some((key, t, j));
                }
                let j = &c.as_ref().unwrap().2;
                let r = j * State::from_column_slice(v);
                y.copy_from_slice(r.as_slice());
            },
        )
        .init(move |_p, _t, y| y.copy_from_slice(y0.as_slice()), 7)
        .build()
        .map_err(|e| e.to_string())?;
    // Its default of 5000 steps is far below what any method needs for 1 s.
    problem.ode_options.max_number_timesteps = 100_000_000;
    let n = (1.0 / COMM).round() as usize;
    let t_eval: Vec<f64> = (1..=n).map(|k| k as f64 * COMM).collect();
    let start = Instant::now();
    if let Method::BdfStopping = method {
        let mut s = problem.bdf::<NalgebraLU<f64>>().map_err(|e| e.to_string())?;
        let ys = solve_stopping(&mut s, &t_eval)?;
        let wall = start.elapsed().as_secs_f64();
        let steps = s.get_statistics().number_of_steps;
        return Ok((wall, steps, ys.iter().map(|y| sample(&bearing, y, &u)).collect()));
    }
    let (ys, steps) = match method {
        Method::BdfStopping => unreachable!(),
        Method::Bdf => {
            let mut s = problem.bdf::<NalgebraLU<f64>>().map_err(|e| e.to_string())?;
            let (ys, _) = s.solve_dense(&t_eval).map_err(|e| e.to_string())?;
            (ys, s.get_statistics().number_of_steps)
        }
        Method::Esdirk34 => {
            let mut s = problem.esdirk34::<NalgebraLU<f64>>().map_err(|e| e.to_string())?;
            let (ys, _) = s.solve_dense(&t_eval).map_err(|e| e.to_string())?;
            (ys, s.get_statistics().number_of_steps)
        }
        Method::TrBdf2 => {
            let mut s = problem.tr_bdf2::<NalgebraLU<f64>>().map_err(|e| e.to_string())?;
            let (ys, _) = s.solve_dense(&t_eval).map_err(|e| e.to_string())?;
            (ys, s.get_statistics().number_of_steps)
        }
    };
    let wall = start.elapsed().as_secs_f64();
    let out = (0..n)
        .map(|k| {
            let y = State::from_fn(|i, _| ys[(i, k)]);
            sample(&bearing, &y, &u)
        })
        .collect();
    Ok((wall, steps, out))
}

/// Worst axis of max|x − x_ref| / std(x_ref) over the second half, for q and for a.
fn errors(run: &Samples, reference: &Samples) -> (f64, f64) {
    let n = run.len();
    let mut e = [0.0f64; 6];
    for c in 0..6 {
        let r: Vec<f64> = reference[n / 2..].iter().map(|s| s[c]).collect();
        let mean = r.iter().sum::<f64>() / r.len() as f64;
        let std = (r.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / r.len() as f64).sqrt();
        e[c] = (n / 2..n).map(|k| (run[k][c] - reference[k][c]).abs()).fold(0.0, f64::max) / std;
    }
    (e[0].max(e[1]).max(e[2]), e[3].max(e[4]).max(e[5]))
}

fn main() {
    let cases = [
        Case { name: "B1 σ=0.0025, smooth races", sigma: 0.0025, p_irw: 0.0, force: [0.0, 2000.0, 40.0] },
        Case { name: "B3 σ=2.5e-5, smooth races", sigma: 2.5e-5, p_irw: 0.0, force: [0.0, 2000.0, 40.0] },
        Case { name: "B5 σ=0.0025, F=(0,8000,1000) N", sigma: 0.0025, p_irw: 0.0, force: [0.0, 8000.0, 1000.0] },
    ];
    // Appended to BENCHMARKS.md right after its last table: a blank line ends that table.
    println!("\n## diffsol against this crate's integrators\n");
    println!("`cargo run --release --manifest-path compare/diffsol/Cargo.toml` (scripts/bench.sh appends it here). The same equations, analytic Jacobian (diffsol gets J·v from it) and absolute tolerances; 1 s, ω_s = 50 rad/s, errors max|x − x_ref|/std(x_ref) over 0.5–1 s on the 1e-3 s grid, worst axis, against RODAS4P at tolerance 1e-10. diffsol's 'dense output' rows interpolate to the grid without stopping (an FMU cannot: its inputs may change at every communication point); its 'stops' rows stop there. Wall times are the best of 3 for this crate, one run for diffsol.\n");
    println!("| case | solver | tolerance | wall (ms) | steps | err q | err a |\n|---|---|---|---|---|---|---|");
    let adaptive = |tolerance| SolverSettings::Adaptive { tolerance, max_step: f64::INFINITY };
    let bdf = |tolerance| SolverSettings::Bdf { tolerance, max_step: f64::INFINITY };
    for c in &cases {
        let (_, _, reference) = ours(c, adaptive(1e-10));
        for tolerance in [1e-6, DEFAULT_TOLERANCE, 1e-8] {
            for (settings, label) in [(adaptive(tolerance), "RODAS4P (this crate, stops)"), (bdf(tolerance), "BDF/NDF (this crate, stops)")] {
                let (wall, steps, s) = (0..3).map(|_| ours(c, settings)).min_by(|a, b| a.0.total_cmp(&b.0)).unwrap();
                let (eq, ea) = errors(&s, &reference);
                println!("| {} | {label} | {tolerance:.0e} | {:.1} | {steps} | {eq:.1e} | {ea:.1e} |", c.name, wall * 1e3);
            }
            for (method, label) in [(Method::Bdf, "diffsol BDF (dense output)"), (Method::BdfStopping, "diffsol BDF (stops)"), (Method::Esdirk34, "diffsol ESDIRK34 (dense output)"), (Method::TrBdf2, "diffsol TR-BDF2 (dense output)")] {
                match diffsol(c, method, tolerance) {
                    Ok((wall, steps, s)) => {
                        let (eq, ea) = errors(&s, &reference);
                        println!("| {} | {label} | {tolerance:.0e} | {:.1} | {steps} | {eq:.1e} | {ea:.1e} |", c.name, wall * 1e3);
                    }
                    Err(e) => println!("| {} | {label} | {tolerance:.0e} | failed: {e} | | | |", c.name),
                }
            }
        }
    }
    println!();
}
