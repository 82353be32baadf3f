//! N instantiate → initialize → step → (get, serialize, restore) → free cycles through the
//! packaged FMUs' C ABI, sabb.fmu and sabb_element.fmu: the workload of scripts/valgrind.sh.
//!
//! `cargo run --release --example lifecycle -- 10000`

#[path = "../tests/abi/mod.rs"]
mod abi;

use abi::{Fmu, OK};

fn main() {
    let cycles: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(10_000);
    let outputs = abi::real_outputs();
    let mut checksum = 0.0;
    for k in 0..cycles {
        let fmu = Fmu::new("cycle");
        assert_eq!(fmu.set(&[("F_y", 500.0 + (k % 100) as f64), ("F_z", 40.0), ("e", 0.02), ("omega_s", 50.0)]), OK);
        fmu.initialize();
        assert_eq!(fmu.step(0.0, 1e-3), OK);
        let (s, values) = fmu.get_vrs(&outputs);
        assert_eq!(s, OK);
        checksum += values[1];
        if k % 10 == 0 {
            // Now and then the FMU-state paths too, and an error with its message.
            let (s, state) = fmu.get_state();
            assert_eq!(s, OK);
            let bytes = fmu.serialize(state);
            let (s, copy) = fmu.deserialize(&bytes);
            assert_eq!(s, OK);
            assert_eq!(fmu.set_state(copy), OK);
            assert_eq!(fmu.step(0.0, -1.0), abi::ERROR);
            assert_eq!(fmu.reset(), OK);
        }
        drop(fmu);
        // The force element's life cycle too.
        let element = Fmu::element("element cycle");
        assert_eq!(element.set(&[("sigma", 1e-3)]), OK);
        element.initialize();
        assert_eq!(element.set(&[("delta_y", 1e-5), ("v_y", 1e-3), ("omega_s", 50.0)]), OK);
        assert_eq!(element.step(0.0, 1e-3), OK);
        let (s, forces) = element.get(&["Ft_y", "kt_yy"]);
        assert_eq!(s, OK);
        checksum += forces[0];
        if k % 10 == 0 {
            let (s, state) = element.get_state();
            assert_eq!(s, OK);
            let bytes = element.serialize(state);
            let (s, copy) = element.deserialize(&bytes);
            assert_eq!(s, OK);
            assert_eq!(element.set_state(copy), OK);
        }
    }
    println!("{cycles} cycles, checksum {checksum:.6e}");
}
