//! Helpers shared by the integration tests.
#![allow(dead_code)]

use std::path::PathBuf;

use sabb::fmi::variables::VARIABLES;

/// The packaged FMU; the README's test command builds it first.
pub fn fmu_path() -> PathBuf {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target/fmu/sabb.fmu");
    assert!(
        p.exists(),
        "{} is missing: build it with `cargo run --release -p fmu-packaging` (the README's test command does)",
        p.display()
    );
    p
}

/// The value reference of a variable, by name.
pub fn vr(name: &str) -> u32 {
    VARIABLES.iter().find(|v| v.name == name).unwrap_or_else(|| panic!("no variable {name}")).vr
}
