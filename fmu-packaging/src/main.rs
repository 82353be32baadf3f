//! Builds the release cdylib and writes `target/fmu/sabb.fmu`:
//!
//! ```text
//! modelDescription.xml
//! binaries/linux64/sabb.so
//! documentation/index.html
//! documentation/reference_default_experiment.csv
//! ```
//!
//! Run it as `cargo run --release -p fmu-packaging`.

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

use sabb::fmi::instance::{Instance, Status};
use sabb::fmi::variables::{
    Causality, Kind, DEFAULT_STEP_SIZE, DEFAULT_STOP_TIME, GUID, MODEL_DESCRIPTION, VARIABLES, VARIABLES_HTML,
};
use zip::write::SimpleFileOptions;
use zip::{CompressionMethod, ZipWriter};

fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("fmu-packaging sits in the workspace").to_path_buf()
}

fn build_cdylib(root: &Path) -> PathBuf {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let status = Command::new(cargo)
        .args(["build", "--release", "--lib", "-p", "sabb"])
        .current_dir(root)
        .status()
        .expect("run cargo build");
    assert!(status.success(), "cargo build --release --lib -p sabb failed");
    let target = std::env::var("CARGO_TARGET_DIR").map(PathBuf::from).unwrap_or_else(|_| root.join("target"));
    target.join("release").join("libsabb.so")
}

/// The default experiment through the FMI layer, every output at every communication point.
fn reference_results() -> String {
    let mut fmu = Instance::new("reference", Box::new(|_, _, m| eprintln!("{m}")), false);
    assert_eq!(fmu.setup_experiment(Some(1e-6), 0.0, Some(DEFAULT_STOP_TIME)), Status::Ok);
    assert_eq!(fmu.enter_initialization_mode(), Status::Ok);
    assert_eq!(fmu.exit_initialization_mode(), Status::Ok);
    let outputs: Vec<_> =
        VARIABLES.iter().filter(|v| v.causality == Causality::Output && v.kind == Kind::Real).collect();
    let vrs: Vec<u32> = outputs.iter().map(|v| v.vr).collect();
    let mut csv = String::from("time");
    for v in &outputs {
        csv.push(',');
        csv.push_str(v.name);
    }
    csv.push('\n');
    let mut values = vec![0.0; vrs.len()];
    let steps = (DEFAULT_STOP_TIME / DEFAULT_STEP_SIZE).round() as usize;
    for n in 0..=steps {
        let t = n as f64 * DEFAULT_STEP_SIZE;
        assert_eq!(fmu.get_real(&vrs, &mut values), Status::Ok);
        csv.push_str(&format!("{t:.6}"));
        for v in &values {
            csv.push_str(&format!(",{v:.17e}"));
        }
        csv.push('\n');
        if n < steps {
            assert_eq!(fmu.do_step(t, DEFAULT_STEP_SIZE), Status::Ok, "default experiment at t = {t}");
        }
    }
    csv
}

fn documentation() -> String {
    include_str!("index.html").replace("{{VARIABLES}}", VARIABLES_HTML).replace("{{GUID}}", GUID)
}

fn main() {
    let root = workspace_root();
    let library = build_cdylib(&root);
    let out_dir = root.join("target").join("fmu");
    std::fs::create_dir_all(&out_dir).expect("create target/fmu");
    let fmu_path = out_dir.join("sabb.fmu");
    let mut zip = ZipWriter::new(File::create(&fmu_path).expect("create target/fmu/sabb.fmu"));
    let options = SimpleFileOptions::default().compression_method(CompressionMethod::Deflated);
    let mut add = |name: &str, bytes: &[u8]| {
        zip.start_file(name, options).expect("zip entry");
        zip.write_all(bytes).expect("zip write");
    };
    add("modelDescription.xml", MODEL_DESCRIPTION.as_bytes());
    add("binaries/linux64/sabb.so", &std::fs::read(&library).expect("read libsabb.so"));
    add("documentation/index.html", documentation().as_bytes());
    add("documentation/reference_default_experiment.csv", reference_results().as_bytes());
    zip.finish().expect("finish the FMU archive");
    println!("wrote {}", fmu_path.display());
}
