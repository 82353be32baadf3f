//! The performance figures of BENCHMARKS.md, measured through the packaged FMU's C ABI
//! (and, for the right-hand side and the overhead split, the Rust core).
//!
//! `cargo bench --bench performance -- --write BENCHMARKS.md` regenerates the file;
//! scripts/bench.sh does that pinned to one core.

#[path = "../tests/abi/mod.rs"]
mod abi;
#[path = "../tests/common/accuracy.rs"]
mod accuracy;

use std::fmt::Write as _;
use std::hint::black_box;
use std::time::Instant;

use abi::{Fmu, OK};
use nalgebra::Vector3;
use sabb::bearing::{Bearing, BearingParams, Inputs};
use sabb::simulation::{Simulation, SolverSettings};

#[derive(Clone)]
struct Bench {
    name: &'static str,
    sigma: f64,
    p_irw: f64,
    force: [f64; 3],
}

const OMEGA: f64 = 50.0;
const DURATION: f64 = 1.0;
const DEFAULT: f64 = sabb::simulation::DEFAULT_TOLERANCE;

fn cases() -> Vec<Bench> {
    vec![
        Bench { name: "B1 σ=0.0025, smooth races", sigma: 0.0025, p_irw: 0.0, force: [0.0, 2000.0, 40.0] },
        Bench { name: "B2 σ=0.0025, P_irw=2 µm N_irw=7", sigma: 0.0025, p_irw: 2e-6, force: [0.0, 2000.0, 40.0] },
        Bench { name: "B3 σ=2.5e-5, smooth races", sigma: 2.5e-5, p_irw: 0.0, force: [0.0, 2000.0, 40.0] },
        Bench { name: "B4 σ=2.5e-5, P_irw=2 µm N_irw=7", sigma: 2.5e-5, p_irw: 2e-6, force: [0.0, 2000.0, 40.0] },
        Bench { name: "B5 σ=0.0025, F=(0,8000,1000) N", sigma: 0.0025, p_irw: 0.0, force: [0.0, 8000.0, 1000.0] },
    ]
}

#[derive(Clone, Copy)]
enum Method {
    Adaptive(f64),
    Rk4(f64),
    /// solver = 2, the BDF/NDF, at this tolerance.
    Bdf(f64),
}

/// The tolerance at which the BDF matches RODAS4P's worst acceleration error at the default.
const BDF_TOLERANCE: f64 = 1e-8;

/// One run through the C ABI; returns (wall seconds, rhs evaluations, q and a samples per axis).
fn run(b: &Bench, n_b: usize, method: Method, comm: f64) -> (f64, f64, Vec<[f64; 6]>) {
    let fmu = Fmu::new("bench");
    let mut set = vec![
        ("sigma", b.sigma),
        ("e", 0.02),
        ("F_x", b.force[0]),
        ("F_y", b.force[1]),
        ("F_z", b.force[2]),
        ("N_b", n_b as f64),
    ];
    if b.p_irw > 0.0 {
        set.extend([("P_irw", b.p_irw), ("N_irw", 7.0)]);
    }
    let tolerance = match method {
        Method::Adaptive(tol) => tol,
        Method::Rk4(h) => {
            set.extend([("solver", 1.0), ("rk4_step", h)]);
            DEFAULT
        }
        Method::Bdf(tol) => {
            set.push(("solver", 2.0));
            tol
        }
    };
    assert_eq!(fmu.set(&set), OK);
    unsafe {
        assert_eq!((fmu.api.fmi2SetupExperiment)(fmu.c, 1, tolerance, 0.0, 0, 0.0), OK);
    }
    assert_eq!(fmu.enter(), OK);
    assert_eq!(fmu.exit(), OK);
    assert_eq!(fmu.set(&[("omega_s", OMEGA)]), OK);
    let vrs: Vec<u32> = ["delta_x", "delta_y", "delta_z", "a_x", "a_y", "a_z"].iter().map(|n| abi::vr(n)).collect();
    let n = (DURATION / comm).round() as usize;
    let mut samples = Vec::with_capacity(n + 1);
    let mut values = [0.0; 6];
    let start = Instant::now();
    for k in 0..n {
        unsafe {
            let status = (fmu.api.fmi2DoStep)(fmu.c, k as f64 * comm, comm, 1);
            if status != OK {
                return (f64::NAN, f64::NAN, Vec::new());
            }
            (fmu.api.fmi2GetReal)(fmu.c, vrs.as_ptr(), 6, values.as_mut_ptr());
        }
        samples.push(values);
    }
    let wall = start.elapsed().as_secs_f64();
    let (_, rhs) = fmu.get(&["solver_rhs_evaluations"]);
    (wall, rhs[0], samples)
}

fn best_of<T>(k: usize, mut f: impl FnMut() -> (f64, T)) -> (f64, T) {
    let mut best = f();
    for _ in 1..k {
        let r = f();
        if r.0 < best.0 {
            best = r;
        }
    }
    best
}

/// Per axis: max|x − x_ref| / std(x_ref) over the second half, on the run's own grid.
/// `stride` maps the run's samples onto the reference's (finer) grid.
fn errors(run: &[[f64; 6]], reference: &[[f64; 6]], stride: usize) -> [f64; 6] {
    let n = run.len();
    let mut out = [0.0; 6];
    for c in 0..6 {
        let (x, x_ref): (Vec<f64>, Vec<f64>) =
            (n / 2..n).map(|k| (run[k][c], reference[(k + 1) * stride - 1][c])).unzip();
        out[c] = accuracy::relative_error(&x, &x_ref);
    }
    out
}

fn worst(e: &[f64; 6]) -> (f64, f64) {
    (e[..3].iter().cloned().fold(0.0, f64::max), e[3..].iter().cloned().fold(0.0, f64::max))
}

/// The reference of a case: the same FMU at tolerance 1e-9, communication step 1e-4 s.
fn reference(b: &Bench) -> Vec<[f64; 6]> {
    run(b, 11, Method::Adaptive(1e-9), 1e-4).2
}

/// A case run with `method`: best wall time of 3 at communication step 1e-3 s, its RHS
/// evaluations, and its errors per axis on its own 1e-3 s grid and on the 1e-4 s grid.
fn measure(b: &Bench, method: Method, reference: &[[f64; 6]]) -> (f64, f64, [f64; 6], [f64; 6]) {
    let (wall, (rhs, samples)) = best_of(3, || {
        let r = run(b, 11, method, 1e-3);
        (r.0, (r.1, r.2))
    });
    let fine = run(b, 11, method, 1e-4).2;
    (wall, rhs, errors(&samples, reference, 10), errors(&fine, reference, 1))
}

fn fmt3(e: &[f64]) -> String {
    e.iter().map(|x| format!("{x:.1e}")).collect::<Vec<_>>().join(" / ")
}

/// The columns (b) and the BDF table share: case, wall time (ms), real-time factor, RHS
/// evaluations, then err q and err a on the 1e-3 and on the 1e-4 grid.
fn case_row(b: &Bench, wall: f64, rhs: f64, e3: &[f64; 6], e4: &[f64; 6]) -> String {
    let (name, rtf) = (b.name, DURATION / wall);
    let (q3, a3, q4, a4) = (fmt3(&e3[..3]), fmt3(&e3[3..]), fmt3(&e4[..3]), fmt3(&e4[3..]));
    format!("| {name} | {:.2} | {rtf:.0} | {rhs:.0} | {q3} | {a3} | {q4} | {a4} |", wall * 1e3)
}

fn rhs_per_ball(md: &mut String) {
    writeln!(md, "## (a) One right-hand-side evaluation (contact forces + equations of motion)\n").unwrap();
    writeln!(md, "At the static equilibrium for F = (0, 2000, 40) N, inner waviness 2 µm × 7 lobes, ω_s = 50 rad/s, σ = 0.0025 s; best of 5 batches of 200 000 evaluations.\n").unwrap();
    writeln!(md, "| N_b | balls (2 rows) | loaded | ns per evaluation | ns per ball |\n|---|---|---|---|---|").unwrap();
    for n_b in [7, 11, 20, 40, 80] {
        let b = Bearing::new(BearingParams { n_b, p_irw: 2e-6, n_irw: 7, e: 0.02, ..Default::default() });
        let u = Inputs { force: Vector3::new(0.0, 2000.0, 40.0), omega_s: OMEGA };
        let q = b.static_equilibrium(0.0, &u).unwrap().displacement;
        let y = sabb::bearing::dynamics::state(q, Vector3::new(1e-4, -1e-4, 1e-5), 0.3);
        let loaded = b.contact_summary(&q, &b.angles(0.3)).loaded_balls;
        let batch = 200_000;
        let (best, _) = best_of(5, || {
            let t = Instant::now();
            let mut acc = 0.0;
            for i in 0..batch {
                let mut yy = y;
                yy[6] += i as f64 * 1e-9;
                let yy = black_box(&yy);
                acc += black_box(b.state_derivative(yy, &u, &b.angles(yy[6])))[4];
            }
            black_box(acc);
            (t.elapsed().as_secs_f64(), ())
        });
        let ns = best / batch as f64 * 1e9;
        writeln!(md, "| {n_b} | {} | {} | {ns:.0} | {:.2} |", 2 * n_b, loaded[0] + loaded[1], ns / (2 * n_b) as f64)
            .unwrap();
    }
    writeln!(md).unwrap();
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let write = args.iter().position(|a| a == "--write").map(|i| args[i + 1].clone());
    if args.iter().any(|a| a == "--bench") && write.is_none() && args.len() <= 2 {
        // `cargo bench` without arguments runs everything and prints the table.
    }
    // `--quick`: only (b), for tuning.
    let quick = args.iter().any(|a| a == "--quick");
    let mut md = String::new();
    let commit = std::process::Command::new("git")
        .args(["rev-parse", "--short", "HEAD"])
        .output()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_default();
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_default();
    let date = std::process::Command::new("date")
        .args(["-u", "+%Y-%m-%d %H:%M UTC"])
        .output()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_default();
    writeln!(md, "# Benchmarks\n").unwrap();
    writeln!(md, "The measurements behind the integrators' tuning constants are at the end (from docs/tuning.md).\n")
        .unwrap();
    writeln!(md, "Regenerate with `bash scripts/bench.sh` (it runs `cargo bench --bench performance -- --write BENCHMARKS.md` pinned to one core with `taskset -c 0`).\n").unwrap();
    let cores = std::fs::read_to_string("/proc/cpuinfo")
        .map(|s| s.lines().filter(|l| l.starts_with("processor")).count())
        .unwrap_or(0);
    writeln!(md, "Machine: {cpu}, {cores} logical cores, this process pinned to one; {date}; commit {commit}. Wall times are the best of 3 runs; overheads below ~200 ns are within the noise.\n").unwrap();
    if !quick {
        rhs_per_ball(&mut md);
    }

    writeln!(md, "## (b) 1 s through the FMI C ABI of target/fmu/sabb.fmu, communication step 1e-3 s\n").unwrap();
    writeln!(md, "F as given, ω_s switched from 0 to 50 rad/s at t = 0 (start at the static equilibrium), e = 20 mm. Default integrator: RODAS4P at the default tolerance 1e-7. Reference: the same FMU at tolerance 1e-9 (100× tighter) with communication step 1e-4 s; converged: it differs from tolerance 1e-10 by the figure in the last column. Errors: max|x − x_ref| / std(x_ref) over 0.5–1 s, per axis x / y / z, on the run's own 1e-3 s grid; the '1e-4 grid' columns are the same settings run with communication step 1e-4 s and compared on every 1e-4 s point.\n").unwrap();
    writeln!(md, "| case | wall (ms) | real-time factor | RHS evaluations | err q (1e-3 grid) | err a (1e-3 grid) | err q (1e-4 grid) | err a (1e-4 grid) | reference converged to (q / a) |\n|---|---|---|---|---|---|---|---|---|").unwrap();
    let mut rk4_rows = String::new();
    let mut summary = Vec::new();
    let references: Vec<Vec<[f64; 6]>> = cases().iter().map(reference).collect();
    for (b, reference) in cases().into_iter().zip(&references) {
        let finer = run(&b, 11, Method::Adaptive(1e-10), 1e-4).2;
        let converged = worst(&errors(reference, &finer, 1));
        let (wall, rhs, e3, e4) = measure(&b, Method::Adaptive(DEFAULT), reference);
        writeln!(md, "{} {:.0e} / {:.0e} |", case_row(&b, wall, rhs, &e3, &e4), converged.0, converged.1).unwrap();
        if quick {
            continue;
        }
        // (c) RK4 at the largest step (1e-3/n) at least as accurate as the adaptive run, on the 1e-3 grid.
        let target = worst(&e3);
        let mut found = None;
        for n in [1usize, 2, 4, 5, 8, 10, 16, 20, 25, 40, 50, 80, 100, 125, 160, 200, 250, 400, 500, 800, 1000, 2000] {
            let h = 1e-3 / n as f64;
            let (w, rhs_k, s) = run(&b, 11, Method::Rk4(h), 1e-3);
            if s.is_empty() || !w.is_finite() {
                continue;
            }
            let e = worst(&errors(&s, reference, 10));
            if e.0 <= target.0 && e.1 <= target.1 {
                let (w, (rhs_k, s)) = best_of(3, || {
                    let r = run(&b, 11, Method::Rk4(h), 1e-3);
                    (r.0, (r.1, r.2))
                });
                let e = worst(&errors(&s, reference, 10));
                found = Some((h, w, rhs_k, e));
                break;
            }
            let _ = rhs_k;
        }
        match found {
            Some((h, w, rhs_k, e)) => {
                writeln!(
                    rk4_rows,
                    "| {} | {:.2e} | {:.2} | {:.0} | {:.0} | {:.1e} / {:.1e} | {:.1}× |",
                    b.name,
                    h,
                    w * 1e3,
                    DURATION / w,
                    rhs_k,
                    e.0,
                    e.1,
                    rhs_k / rhs
                )
                .unwrap();
                summary.push((b.name, DURATION / wall, ("", rhs_k / rhs), worst(&e3)));
            }
            None => {
                // Not even 5e-7 s (8e6 evaluations) is as accurate: the saving is at least that ratio.
                let bound = 4.0 * DURATION / 5e-7 / rhs;
                writeln!(
                    rk4_rows,
                    "| {} | below 5e-7 (none of the steps tried is as accurate) | | | > 8000000 | | > {bound:.0}× |",
                    b.name
                )
                .unwrap();
                summary.push((b.name, DURATION / wall, ("> ", bound), worst(&e3)));
            }
        }
    }
    // (b') the same cases with the BDF.
    writeln!(md, "\n### (b') The same cases with `solver = 2` (BDF/NDF) at tolerance {BDF_TOLERANCE:.0e}\n").unwrap();
    writeln!(md, "The BDF needs a tolerance 10× tighter than RODAS4P for the same worst acceleration error on the 1e-4 s grid; same reference, same columns.\n").unwrap();
    writeln!(md, "| case | wall (ms) | real-time factor | RHS evaluations | err q (1e-3 grid) | err a (1e-3 grid) | err q (1e-4 grid) | err a (1e-4 grid) |\n|---|---|---|---|---|---|---|---|").unwrap();
    let mut bdf_summary = Vec::new();
    for (b, reference) in cases().into_iter().zip(&references) {
        let (wall, rhs, e3, e4) = measure(&b, Method::Bdf(BDF_TOLERANCE), reference);
        writeln!(md, "{}", case_row(&b, wall, rhs, &e3, &e4)).unwrap();
        let (q3, a3) = worst(&e3);
        let (q4, a4) = worst(&e4);
        bdf_summary.push((b.name, DURATION / wall, (q3.max(q4), a3.max(a4))));
    }
    if quick {
        print!("{md}");
        return;
    }
    writeln!(
        md,
        "\n## (c) The paper's fixed-step RK4 at the largest step (1e-3/n s) as accurate as (b) on the 1e-3 grid\n"
    )
    .unwrap();
    writeln!(md, "| case | RK4 step (s) | wall (ms) | real-time factor | RHS evaluations | err q / err a (worst axis) | RHS ratio RK4 / RODAS4P |\n|---|---|---|---|---|---|---|").unwrap();
    md.push_str(&rk4_rows);

    // (d) per-doStep overhead at h = 1e-6.
    writeln!(md, "\n## (d) Work outside the physics: per-doStep overhead at h = 1e-6 s\n").unwrap();
    let b = &cases()[0];
    let steps = 50_000;
    let (abi_wall, _) = best_of(3, || {
        let fmu = Fmu::new("overhead");
        assert_eq!(fmu.set(&[("sigma", b.sigma), ("e", 0.02), ("F_y", 2000.0), ("F_z", 40.0)]), OK);
        fmu.initialize();
        assert_eq!(fmu.set(&[("omega_s", OMEGA)]), OK);
        let t = Instant::now();
        for k in 0..steps {
            unsafe { (fmu.api.fmi2DoStep)(fmu.c, k as f64 * 1e-6, 1e-6, 1) };
        }
        (t.elapsed().as_secs_f64(), ())
    });
    let (core_wall, _) = best_of(3, || {
        let params = BearingParams { sigma: b.sigma, e: 0.02, ..Default::default() };
        let mut sim = Simulation::at_equilibrium(
            params,
            Inputs { force: Vector3::new(0.0, 2000.0, 40.0), omega_s: 0.0 },
            SolverSettings::default(),
            0.0,
        )
        .unwrap();
        sim.set_inputs(Inputs { force: Vector3::new(0.0, 2000.0, 40.0), omega_s: OMEGA }, Inputs::default());
        let t = Instant::now();
        for k in 0..steps {
            sim.advance_to((k + 1) as f64 * 1e-6).unwrap();
        }
        (t.elapsed().as_secs_f64(), ())
    });
    let get_ns = {
        let fmu = Fmu::new("get");
        fmu.initialize();
        let vrs = abi::real_outputs();
        let mut v = vec![0.0; vrs.len()];
        let t = Instant::now();
        for i in 0..20_000 {
            // A new value every time: an unchanged input would leave the outputs cached.
            let f_y = 2000.0 + (i % 2) as f64;
            unsafe { (fmu.api.fmi2SetReal)(fmu.c, &abi::vr("F_y"), 1, &f_y) };
            unsafe { (fmu.api.fmi2GetReal)(fmu.c, vrs.as_ptr(), vrs.len(), v.as_mut_ptr()) };
        }
        t.elapsed().as_secs_f64() / 20_000.0 * 1e9
    };
    writeln!(md, "| | per call |\n|---|---|").unwrap();
    writeln!(md, "| fmi2DoStep(h = 1e-6 s), B1 | {:.0} ns |", abi_wall / steps as f64 * 1e9).unwrap();
    writeln!(
        md,
        "| the same integration in the Rust core (Simulation::advance_to) | {:.0} ns |",
        core_wall / steps as f64 * 1e9
    )
    .unwrap();
    writeln!(
        md,
        "| overhead of the FMI layer per doStep (difference) | {:.0} ns |",
        (abi_wall - core_wall) / steps as f64 * 1e9
    )
    .unwrap();
    writeln!(
        md,
        "| fmi2SetReal(1 input) + fmi2GetReal(all {} Real outputs, recomputed) | {:.0} ns |",
        abi::real_outputs().len(),
        get_ns
    )
    .unwrap();

    // (e) N_b sweep of B1.
    writeln!(md, "\n## (e) Cost against the number of balls (B1, 1 s, communication step 1e-3 s)\n").unwrap();
    writeln!(md, "| N_b | wall (ms) | RHS evaluations | µs per RHS evaluation (incl. Jacobian, LU) | ns per ball per RHS |\n|---|---|---|---|---|").unwrap();
    let mut per_ball = Vec::new();
    for n_b in [7usize, 11, 20, 40, 80] {
        let (wall, (rhs, _)) = best_of(3, || {
            let r = run(b, n_b, Method::Adaptive(DEFAULT), 1e-3);
            (r.0, (r.1, r.2))
        });
        let us = wall / rhs * 1e6;
        per_ball.push((n_b as f64, us));
        writeln!(md, "| {n_b} | {:.2} | {rhs:.0} | {us:.3} | {:.2} |", wall * 1e3, us * 1e3 / (2 * n_b) as f64)
            .unwrap();
    }
    let (n, m) = (per_ball.len() as f64, per_ball.iter().map(|p| p.0).sum::<f64>() / per_ball.len() as f64);
    let mean_y = per_ball.iter().map(|p| p.1).sum::<f64>() / n;
    let sxy: f64 = per_ball.iter().map(|p| (p.0 - m) * (p.1 - mean_y)).sum();
    let sxx: f64 = per_ball.iter().map(|p| (p.0 - m).powi(2)).sum();
    let slope = sxy / sxx;
    let intercept = mean_y - slope * m;
    let ss_res: f64 = per_ball.iter().map(|p| (p.1 - intercept - slope * p.0).powi(2)).sum();
    let ss_tot: f64 = per_ball.iter().map(|p| (p.1 - mean_y).powi(2)).sum();
    writeln!(
        md,
        "\nLinear fit of the cost per RHS evaluation: {:.3} µs + {:.1} ns × N_b, R² = {:.4}.",
        intercept,
        slope * 1e3,
        1.0 - ss_res / ss_tot
    )
    .unwrap();

    // The accuracy at a tighter tolerance, for the cases where 1e-6 misses 1e-2 in a.
    writeln!(md, "\n## Accuracy and cost against the tolerance (communication step 1e-4 s, errors on the 1e-4 grid, worst axis)\n").unwrap();
    writeln!(md, "| case | tolerance | wall for 1 s at comm. step 1e-3 s (ms) | RHS evaluations | err q | err a |\n|---|---|---|---|---|---|").unwrap();
    for (b, reference) in cases().into_iter().zip(&references) {
        for tol in [1e-5, 1e-6, 1e-7, 1e-8] {
            let (wall, rhs, _, e4) = measure(&b, Method::Adaptive(tol), reference);
            let e = worst(&e4);
            writeln!(md, "| {} | {tol:.0e} | {:.2} | {rhs:.0} | {:.1e} | {:.1e} |", b.name, wall * 1e3, e.0, e.1)
                .unwrap();
        }
    }

    writeln!(md, "\n## Against the targets\n").unwrap();
    writeln!(md, "Targets: real-time factor ≥ 100 (σ = 0.0025 s) and ≥ 20 (σ = 2.5e-5 s); ≥ 5× fewer RHS evaluations than RK4 (σ = 0.0025 s); err q ≤ 1e-3, err a ≤ 1e-2 (both grids).\n").unwrap();
    writeln!(md, "| case | RODAS4P (default) real-time factor | RHS saving vs RK4 | worst err q / err a (1e-3 grid) | BDF ({BDF_TOLERANCE:.0e}) real-time factor | BDF worst err q / err a (both grids) |\n|---|---|---|---|---|---|").unwrap();
    // A saving is a lower bound ("> ") when no RK4 step tried was as accurate.
    for ((name, rtf, (bound, saving), e), (_, bdf_rtf, bdf_e)) in summary.into_iter().zip(bdf_summary) {
        writeln!(
            md,
            "| {name} | {rtf:.0} | {bound}{saving:.1}× | {:.1e} / {:.1e} | {bdf_rtf:.0} | {:.1e} / {:.1e} |",
            e.0, e.1, bdf_e.0, bdf_e.1
        )
        .unwrap();
    }
    print!("{md}");
    if let Some(path) = write {
        std::fs::write(&path, &md).expect("write BENCHMARKS.md");
        eprintln!("wrote {path}");
    }
}
