//! The coupling table of the README: a rigid mass on sabb_element.fmu against
//! sabb.fmu, for every scheme of tests/common/coupling.rs, both damping regimes and
//! communication steps from 1e-3 to 1e-6 s. Prints a Markdown table.
//!
//!     cargo run --release -p fmu-packaging && cargo run --release --example coupling

#[path = "../tests/abi/mod.rs"]
mod abi;
#[path = "../tests/common/coupling.rs"]
mod coupling;

use coupling::*;

const DURATION: f64 = 0.2;
const GRID: f64 = 1e-5;
const STEPS: [f64; 10] = [1e-3, 5e-4, 2e-4, 1e-4, 5e-5, 2e-5, 1e-5, 5e-6, 2e-6, 1e-6];

fn main() {
    println!("Rigid mass M = {MASS} kg on sabb_element.fmu, F = {LOAD:?} N, omega_s = {OMEGA_S} rad/s, e = 0,");
    println!("{DURATION} s from the static equilibrium; max|delta - delta_ref|/std(delta_ref) per axis (x / y / z)");
    println!("against sabb.fmu at tolerance 1e-10, at the points shared with its {GRID:e} s grid; '-' diverged.\n");
    for sigma in [0.0025, 2.5e-5] {
        let reference = reference(sigma, DURATION, GRID);
        let q0 = reference[0];
        println!("sigma = {sigma} s\n");
        println!("| step (s) | Jacobi | Gauss-Seidel | linear-implicit | linear-implicit, corrected |");
        println!("|---|---|---|---|---|");
        let mut stable = [None; 4];
        for h in STEPS {
            let mut row = format!("| {h:e} |");
            for (i, scheme) in SCHEMES.iter().enumerate() {
                match coupled(*scheme, sigma, h, DURATION, q0) {
                    Some(run) => {
                        let e = error(&run, h, &reference, GRID);
                        row.push_str(&format!(" {:.1e} / {:.1e} / {:.1e} |", e[0], e[1], e[2]));
                        stable[i].get_or_insert(h);
                    }
                    None => row.push_str(" - |"),
                }
            }
            println!("{row}");
        }
        let limits: Vec<String> = SCHEMES
            .iter()
            .zip(stable)
            .map(|(s, h)| format!("{s:?}: {}", h.map_or("none".into(), |h| format!("{h:e} s"))))
            .collect();
        println!("\nlargest stable step tried: {}\n", limits.join(", "));
    }
}
