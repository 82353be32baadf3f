//! The FMUs' win64 binaries work, not just exist: a C master (tests/c_master/master.c),
//! compiled with mingw-w64 and run under Wine, drives the packaged dll of both FMUs
//! through the default experiment and the starting procedure, and its outputs equal those
//! of the same master compiled for Linux on the linux64 binary to 1e-12; an FMU state
//! serialized on one platform restores on the other. The dll's import table names only
//! DLLs that every Windows has. Needs mingw-w64 and Wine (scripts/setup.sh and
//! scripts/test.sh install them).

mod abi;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use abi::{Model, ELEMENT, SABB};

const MINGW_GCC: &str = "x86_64-w64-mingw32-gcc-win32";

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn run(command: &mut Command) -> String {
    let out = command.output().unwrap_or_else(|e| panic!("{command:?}: {e} (bash scripts/setup.sh installs it)"));
    assert!(out.status.success(), "{command:?} failed:\n{}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).unwrap()
}

/// The work folder with both masters, the Wine stand-in for bcryptprimitives.dll, and
/// both FMUs' binaries, made once per test process.
fn work() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = root().join("target/windows-tests");
        std::fs::create_dir_all(&dir).unwrap();
        let source = root().join("tests/c_master");
        run(Command::new("gcc")
            .args(["-O2", "-Wall", "-Wextra", "-Werror", "-o"])
            .arg(dir.join("master"))
            .arg(source.join("master.c"))
            .arg("-ldl"));
        run(Command::new(MINGW_GCC)
            .args(["-O2", "-Wall", "-Wextra", "-Werror", "-static", "-o"])
            .arg(dir.join("master.exe"))
            .arg(source.join("master.c")));
        run(Command::new(MINGW_GCC)
            .args(["-O2", "-shared", "-o"])
            .arg(dir.join("bcryptprimitives.dll"))
            .arg(source.join("bcryptprimitives.c"))
            .arg("-ladvapi32"));
        for model in [&SABB, &ELEMENT] {
            let fmu = root().join(format!("target/fmu/{}.fmu", model.identifier));
            let mut archive = zip::ZipArchive::new(std::fs::File::open(&fmu).expect("the packaged FMU")).unwrap();
            for (platform, extension) in [("linux64", "so"), ("win64", "dll")] {
                let name = format!("binaries/{platform}/{}.{extension}", model.identifier);
                let mut entry = archive.by_name(&name).unwrap_or_else(|_| panic!("{name} in {}", fmu.display()));
                let mut out = std::fs::File::create(dir.join(format!("{}.{extension}", model.identifier))).unwrap();
                std::io::copy(&mut entry, &mut out).unwrap();
            }
        }
        dir
    })
}

/// What the master printed: one row of (t, outputs…) per communication point.
type Rows = Vec<Vec<f64>>;

fn master(windows: bool, model: &Model, args: &[String]) -> Rows {
    let dir = work();
    let mut command = if windows {
        let mut c = Command::new("wine");
        c.arg(dir.join("master.exe")).arg(format!("{}.dll", model.identifier));
        c.env("WINEPREFIX", root().join("target/wine-prefix")).env("WINEDEBUG", "-all");
        c
    } else {
        let mut c = Command::new(dir.join("master"));
        c.arg(dir.join(format!("{}.so", model.identifier)));
        c
    };
    command.current_dir(dir).arg(model.guid).args(args);
    let text = run(&mut command);
    text.lines().map(|l| l.split(',').map(|x| x.parse().unwrap()).collect()).collect()
}

/// Every column equal to 1e-12 of its largest magnitude.
fn assert_equal(a: &Rows, b: &Rows, what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: row counts");
    for column in 0..a[0].len() {
        let scale = a.iter().map(|r| r[column].abs()).fold(0.0, f64::max);
        let worst = a.iter().zip(b).map(|(x, y)| (x[column] - y[column]).abs()).fold(0.0, f64::max);
        assert!(worst <= 1e-12 * scale, "{what}: column {column} differs by {worst:e} (scale {scale:e})");
    }
}

fn list(model: &Model, items: &[(&str, f64)]) -> String {
    items.iter().map(|(n, v)| format!("{}={v:e}", model.vr(n))).collect::<Vec<_>>().join(",")
}

fn outputs(model: &Model) -> String {
    model.real_outputs().iter().map(|v| v.to_string()).collect::<Vec<_>>().join(",")
}

/// (name, model, stop, step, start values, ramps): the experiments both platforms run.
fn experiments() -> Vec<(&'static str, &'static Model, f64, f64, String, String)> {
    let start = [("F_y", 200.0), ("F_z", 40.0), ("e", 0.02)];
    let journal = [("delta_x", 1e-6), ("delta_y", 17e-6), ("delta_z", 3e-6), ("v_y", 1e-3), ("sigma", 1e-3)];
    // A spall on each race: the depth profile's sines and arctangents are portable code too.
    let spalled =
        [("F_y", 2000.0), ("F_z", 40.0), ("sigma", 2.5e-5), ("spall_or_depth", 20e-6), ("spall_ir_depth", 10e-6)];
    let spalled_journal = [journal.as_slice(), &[("spall_ir_depth", 20e-6), ("spall_ir_width", 0.3)]].concat();
    vec![
        ("sabb default experiment", &SABB, 1.0, 1e-3, String::new(), String::new()),
        ("sabb starting procedure", &SABB, 2.0, 1e-3, list(&SABB, &start), list(&SABB, &[("omega_s", 50.0)])),
        ("sabb_element default experiment", &ELEMENT, 1.0, 1e-3, String::new(), String::new()),
        (
            "sabb_element speed ramp",
            &ELEMENT,
            2.0,
            1e-3,
            list(&ELEMENT, &journal),
            list(&ELEMENT, &[("omega_s", 50.0)]),
        ),
        ("sabb with spalls", &SABB, 0.5, 1e-3, list(&SABB, &spalled), list(&SABB, &[("omega_s", 50.0)])),
        (
            "sabb_element with an inner spall",
            &ELEMENT,
            2.0,
            1e-3,
            list(&ELEMENT, &spalled_journal),
            list(&ELEMENT, &[("omega_s", 50.0)]),
        ),
    ]
}

fn arguments(stop: f64, h: f64, set: &str, ramp: &str, model: &Model, extra: &[String]) -> Vec<String> {
    let mut args = vec![stop.to_string(), h.to_string()];
    if !set.is_empty() {
        args.push(format!("set:{set}"));
    }
    if !ramp.is_empty() {
        args.push(format!("ramp:{ramp}"));
    }
    args.push(format!("out:{}", outputs(model)));
    args.extend_from_slice(extra);
    args
}

#[test]
fn win64_binaries_import_only_system_dlls() {
    let allowed =
        ["kernel32", "msvcrt", "ucrtbase", "ntdll", "bcrypt", "bcryptprimitives", "ws2_32", "advapi32", "userenv"];
    for model in [&SABB, &ELEMENT] {
        let dll = work().join(format!("{}.dll", model.identifier));
        let dump = run(Command::new("x86_64-w64-mingw32-objdump").arg("-p").arg(&dll));
        let imports: Vec<String> =
            dump.lines().filter_map(|l| l.trim().strip_prefix("DLL Name: ")).map(|s| s.to_lowercase()).collect();
        println!("{}: {imports:?}", model.identifier);
        assert!(!imports.is_empty());
        for name in &imports {
            let stem = name.trim_end_matches(".dll");
            // api-ms-win-core-* are Windows' own API sets.
            assert!(
                allowed.contains(&stem) || stem.starts_with("api-ms-win-core-") || stem.starts_with("api-ms-win-crt-"),
                "{}: imports {name}, which a bare Windows lacks",
                model.identifier
            );
        }
        assert!(dump.contains("fmi2DoStep") && dump.contains("fmi2Instantiate"), "the FMI functions are exported");
    }
}

#[test]
fn win64_under_wine_gives_the_outputs_of_linux64() {
    for (what, model, stop, h, set, ramp) in experiments() {
        let args = arguments(stop, h, &set, &ramp, model, &[]);
        let linux = master(false, model, &args);
        let windows = master(true, model, &args);
        assert_eq!(linux.len(), (stop / h).round() as usize + 1);
        assert_equal(&linux, &windows, what);
        println!("{what}: {} rows x {} columns equal to 1e-12", linux.len(), linux[0].len());
    }
}

#[test]
fn fmu_states_serialized_on_one_platform_restore_on_the_other() {
    for (what, model, stop, h, set, ramp) in experiments().into_iter().filter(|e| !e.4.is_empty()) {
        let half = (stop / h / 2.0).round() as usize;
        for (saver, loader) in [(false, true), (true, false)] {
            let file = format!("{}-{}.state", model.identifier, if saver { "win64" } else { "linux64" });
            let save = arguments(stop, h, &set, &ramp, model, &[format!("save:{file}@{half}")]);
            let full = master(saver, model, &save);
            let load = arguments(stop, h, &set, &ramp, model, &[format!("load:{file}")]);
            let resumed = master(loader, model, &load);
            assert_equal(&full[half..].to_vec(), &resumed, &format!("{what}, saved on {file}"));
            // The restored run really starts half way, not from the start values.
            assert_eq!(resumed[0][0], full[half][0]);
        }
    }
}
