//! The force element's exchange cost through the C ABI of target/fmu/sabb_element.fmu:
//! one exchange (fmi2SetReal of its 7 inputs, fmi2DoStep, fmi2GetReal of Ft) and the 3×6
//! Jacobian of Ft by fmi2GetDirectionalDerivative (6 calls, one input each), at N_b = 11 in
//! contact, best of 5 batches of 200 000. Prints a Markdown section; scripts/bench.sh
//! appends it to BENCHMARKS.md.
//!
//!     cargo bench --bench element

#[path = "../tests/abi/mod.rs"]
mod abi;

use std::time::Instant;

use abi::{Fmu, OK};

const BATCH: usize = 200_000;

fn best_ns(mut f: impl FnMut(usize)) -> f64 {
    (0..5)
        .map(|_| {
            let start = Instant::now();
            for k in 0..BATCH {
                f(k);
            }
            start.elapsed().as_secs_f64() * 1e9 / BATCH as f64
        })
        .fold(f64::INFINITY, f64::min)
}

fn main() {
    if std::env::args().any(|a| a == "--list") {
        return;
    }
    let f = Fmu::element("bench");
    assert_eq!(f.set(&[("sigma", 0.0025)]), OK);
    f.initialize();
    let m = f.model;
    let inputs: Vec<u32> =
        ["delta_x", "delta_y", "delta_z", "v_x", "v_y", "v_z", "omega_s"].iter().map(|n| m.vr(n)).collect();
    let forces: Vec<u32> = ["Ft_x", "Ft_y", "Ft_z"].iter().map(|n| m.vr(n)).collect();
    let h = 1e-5;
    let exchange = best_ns({
        let (mut t, mut out) = (0.0, [0.0; 3]);
        let (inputs, forces) = (&inputs, &forces);
        move |k| unsafe {
            let u = [1e-6, 17e-6 + 1e-12 * (k % 1000) as f64, 3e-6, 1e-3, -1e-3, 2e-4, 50.0];
            (f.api.fmi2SetReal)(f.c, inputs.as_ptr(), 7, u.as_ptr());
            (f.api.fmi2DoStep)(f.c, t, h, 1);
            t += h;
            (f.api.fmi2GetReal)(f.c, forces.as_ptr(), 3, out.as_mut_ptr());
        }
    });
    let g = Fmu::element("jacobian");
    g.initialize();
    let mut column = [0.0; 3];
    let jacobian = best_ns(|k| unsafe {
        let u = [1e-6, 17e-6 + 1e-12 * (k % 1000) as f64, 3e-6, 1e-3, -1e-3, 2e-4, 50.0];
        (g.api.fmi2SetReal)(g.c, inputs.as_ptr(), 7, u.as_ptr());
        for i in 0..6 {
            (g.api.fmi2GetDirectionalDerivative)(g.c, forces.as_ptr(), 3, &inputs[i], 1, &1.0, column.as_mut_ptr());
        }
    });
    let set_only = best_ns(|k| unsafe {
        let u = [1e-6, 17e-6 + 1e-12 * (k % 1000) as f64, 3e-6, 1e-3, -1e-3, 2e-4, 50.0];
        (g.api.fmi2SetReal)(g.c, inputs.as_ptr(), 7, u.as_ptr());
    });
    println!("\n## (g) The force element, sabb_element.fmu, through its C ABI\n");
    println!("N_b = 11, journal in contact (δ = (1, 17, 3) µm), σ = 0.0025 s; best of 5 batches of {BATCH}. `cargo bench --bench element`.\n");
    println!("| operation | ns | target (the coupling issue) |\n|---|---|---|");
    println!(
        "| one exchange: fmi2SetReal of the 7 inputs, fmi2DoStep (1e-5 s), fmi2GetReal of Ft | {exchange:.0} | ≤ 400 |"
    );
    println!("| the 3×6 Jacobian of Ft: fmi2SetReal of the inputs, then 6 fmi2GetDirectionalDerivative | {jacobian:.0} | ≤ 600 (+ the SetReal) |");
    println!("| fmi2SetReal of the 7 inputs alone | {set_only:.0} | |");
}
