//! The FMUs' win64 binaries work, not just exist: a C master (tests/c_master/master.c),
//! compiled with mingw-w64 and run under Wine, drives the packaged dll of both FMUs
//! through the default experiment and the starting procedure, and its outputs equal those
//! of the same master compiled for Linux on the linux64 binary to 1e-12; an FMU state
//! serialized on one platform restores on the other. The dll's import table names only
//! DLLs that every Windows has. Needs mingw-w64 and Wine (scripts/setup.sh and
//! scripts/test.sh install them).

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

const MINGW_GCC: &str = "x86_64-w64-mingw32-gcc-win32";

/// The work folder with both masters, the Wine stand-in for bcryptprimitives.dll, and
/// both FMUs' binaries, made once per test process.
fn work() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = root().join("target/windows-tests");
        std::fs::create_dir_all(&dir).unwrap();
        compile_master("gcc", &dir.join("master"), &["-ldl"]);
        compile_master(MINGW_GCC, &dir.join("master.exe"), &["-static"]);
        run(Command::new(MINGW_GCC)
            .args(["-O2", "-shared", "-o"])
            .arg(dir.join("bcryptprimitives.dll"))
            .arg(root().join("tests/c_master/bcryptprimitives.c"))
            .arg("-ladvapi32"));
        for model in [&SABB, &ELEMENT] {
            extract_binary(model, "linux64", "so", &dir);
            extract_binary(model, "win64", "dll", &dir);
        }
        // The prefix made once, before the tests start Wine from several threads at once:
        // first starts on a new prefix race (seen once on a fresh clone: "chdir to
        // /tmp/wine-…/server-…: No such file or directory").
        let prefix = root().join("target/wine-prefix");
        run(Command::new("wine").args(["wineboot", "--init"]).env("WINEPREFIX", &prefix).env("WINEDEBUG", "-all"));
        run(Command::new("wineserver").arg("-w").env("WINEPREFIX", &prefix));
        dir
    })
}

fn master(windows: bool, model: &Model, args: &[String]) -> Rows {
    let dir = work();
    let command = if windows {
        let mut c = Command::new("wine");
        c.arg(dir.join("master.exe")).arg(format!("{}.dll", model.identifier));
        c.env("WINEPREFIX", root().join("target/wine-prefix")).env("WINEDEBUG", "-all");
        c
    } else {
        let mut c = Command::new(dir.join("master"));
        c.arg(dir.join(format!("{}.so", model.identifier)));
        c
    };
    rows(command, dir, model, args)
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
    check_outputs(master);
}

#[test]
fn win64_under_wine_gives_the_model_exchange_of_linux64() {
    check_outputs_of(model_exchange_experiments(), master);
}

#[test]
fn fmu_states_serialized_on_one_platform_restore_on_the_other() {
    check_state_exchange(master, ["linux64", "win64"]);
}
