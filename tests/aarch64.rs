//! The FMUs' code on aarch64-linux: the library cross-built for aarch64-unknown-linux-gnu
//! (Debian's gcc-aarch64-linux-gnu links it) and the C master (tests/c_master/master.c)
//! cross-compiled beside it, run under qemu-user, give the outputs of the same master on
//! the packaged linux64 binary to 1e-12 (bit for bit, as measured); an FMU state serialized on one architecture restores on the other. Ahead of the
//! FMI 3.0 archives, which carry the aarch64-linux binary; the FMI 2.0 archives have no
//! platform folder for it. Needs the Rust target, the cross gcc and qemu-user
//! (scripts/setup.sh and scripts/test.sh install them).

mod abi;
#[path = "common/masters.rs"]
mod masters;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use abi::{Model, ELEMENT, SABB};
use masters::{
    check_outputs, check_outputs_of, check_state_exchange, compile_master, extract_binary, model_exchange_experiments,
    root, rows, run, Rows,
};

const TARGET: &str = "aarch64-unknown-linux-gnu";
const CROSS_GCC: &str = "aarch64-linux-gnu-gcc";
/// Where qemu-user finds the aarch64 loader and C library (Debian's libc6-arm64-cross).
const SYSROOT: &str = "/usr/aarch64-linux-gnu";

/// The work folder with both masters and both libraries, made once per test process. The
/// library is built in a target folder of its own, so that this build and the host's do
/// not rebuild each other's artifacts.
fn work() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = root().join("target/aarch64-tests");
        std::fs::create_dir_all(&dir).unwrap();
        let target_dir = root().join("target/cross-aarch64");
        run(Command::new(env!("CARGO"))
            .args(["build", "--release", "--lib", "-p", "sabb", "--target", TARGET])
            .env("CARGO_TARGET_DIR", &target_dir)
            .current_dir(root()));
        let library = target_dir.join(TARGET).join("release/libsabb.so");
        compile_master("gcc", &dir.join("master"), &["-ldl"]);
        compile_master(CROSS_GCC, &dir.join("master-aarch64"), &["-ldl"]);
        for model in [&SABB, &ELEMENT] {
            extract_binary(model, "linux64", "so", &dir);
            std::fs::copy(&library, dir.join(format!("{}-aarch64.so", model.identifier))).unwrap();
        }
        dir
    })
}

fn master(aarch64: bool, model: &Model, args: &[String]) -> Rows {
    let dir = work();
    let command = if aarch64 {
        let mut c = Command::new("qemu-aarch64");
        c.args(["-L", SYSROOT]).arg(dir.join("master-aarch64"));
        c.arg(dir.join(format!("{}-aarch64.so", model.identifier)));
        c
    } else {
        let mut c = Command::new(dir.join("master"));
        c.arg(dir.join(format!("{}.so", model.identifier)));
        c
    };
    rows(command, dir, model, args)
}

#[test]
fn the_cross_built_binary_is_aarch64() {
    let dir = work();
    for file in ["sabb-aarch64.so", "master-aarch64"] {
        let header = run(Command::new("aarch64-linux-gnu-objdump").arg("-f").arg(dir.join(file)));
        assert!(header.contains("aarch64"), "{file}: {header}");
    }
    let symbols = run(Command::new("aarch64-linux-gnu-objdump").arg("-T").arg(dir.join("sabb-aarch64.so")));
    assert!(symbols.contains("fmi2DoStep") && symbols.contains("fmi2Instantiate"), "the FMI functions are exported");
}

#[test]
fn aarch64_under_qemu_gives_the_outputs_of_linux64() {
    // Measured: bit for bit in every experiment (the same Rust code, no fused
    // multiply-adds, the sines from the crate's own portable code); held to 1e-12.
    for (what, identical) in check_outputs(master) {
        println!("{what}: bit for bit: {identical}");
    }
}

#[test]
fn aarch64_under_qemu_gives_the_model_exchange_of_x86_64() {
    for (what, identical) in check_outputs_of(model_exchange_experiments(), master) {
        println!("{what}: bit-identical {identical}");
    }
}

#[test]
fn fmu_states_serialized_on_one_architecture_restore_on_the_other() {
    check_state_exchange(master, ["x86_64", "aarch64"]);
}
