//! The packaged linux64 binaries load on old distributions: every glibc symbol version they
//! need is at most GLIBC_2.17 (manylinux2014: RHEL/CentOS 7, Ubuntu 14.04 and newer), and
//! they need no shared library a bare Linux lacks. Read with binutils' objdump from the
//! binaries inside the FMU archives, as a user's loader sees them.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The oldest glibc the FMUs support, as (major, minor).
const OLDEST_GLIBC: (u32, u32) = (2, 17);

/// The shared libraries of glibc and of gcc's runtime, on every glibc-based Linux.
const BASE_LIBRARIES: [&str; 6] =
    ["libc.so.6", "libm.so.6", "libpthread.so.0", "libdl.so.2", "ld-linux-x86-64.so.2", "libgcc_s.so.1"];

fn packaged_so(identifier: &str) -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let fmu = root.join(format!("target/fmu/{identifier}.fmu"));
    assert!(fmu.exists(), "{} is missing: run `cargo run --release -p fmu-packaging`", fmu.display());
    let mut archive = zip::ZipArchive::new(std::fs::File::open(&fmu).unwrap()).unwrap();
    let mut entry = archive.by_name(&format!("binaries/linux64/{identifier}.so")).expect("a linux64 binary");
    let mut bytes = Vec::new();
    entry.read_to_end(&mut bytes).unwrap();
    let dir = std::env::temp_dir().join(format!("sabb-linux-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{identifier}.so"));
    std::fs::write(&path, bytes).unwrap();
    path
}

/// `objdump -p`: the ELF's private headers, where the dynamic section's NEEDED entries and
/// the version references (the symbol versions the loader must find) are.
fn private_headers(so: &Path) -> String {
    let out = Command::new("objdump").arg("-p").arg(so).output().expect("objdump (binutils) runs");
    assert!(out.status.success(), "objdump -p {}: {}", so.display(), String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).unwrap()
}

/// The GLIBC_x.y versions that the version references require.
fn glibc_versions(headers: &str) -> Vec<(u32, u32)> {
    let references = headers.split("Version References:").nth(1).unwrap_or("");
    references
        .split_whitespace()
        .filter_map(|word| word.strip_prefix("GLIBC_"))
        .map(|v| {
            let mut parts = v.split('.').map(|n| n.parse::<u32>().unwrap_or_else(|_| panic!("GLIBC_{v}")));
            (parts.next().unwrap(), parts.next().unwrap_or(0))
        })
        .collect()
}

#[test]
fn the_linux64_binaries_need_at_most_glibc_2_17_and_only_base_libraries() {
    for identifier in ["sabb", "sabb_element"] {
        let so = packaged_so(identifier);
        let headers = private_headers(&so);
        let versions = glibc_versions(&headers);
        assert!(!versions.is_empty(), "{identifier}.so: no GLIBC version reference found in\n{headers}");
        let newest = *versions.iter().max().unwrap();
        println!("{identifier}.so needs GLIBC_{}.{} at most", newest.0, newest.1);
        assert!(
            newest <= OLDEST_GLIBC,
            "{identifier}.so needs GLIBC_{}.{}, newer than {}.{}: it would not load on RHEL 7 or Ubuntu 20.04",
            newest.0,
            newest.1,
            OLDEST_GLIBC.0,
            OLDEST_GLIBC.1
        );
        for line in headers.lines().filter(|l| l.trim_start().starts_with("NEEDED")) {
            let library = line.split_whitespace().nth(1).unwrap();
            assert!(BASE_LIBRARIES.contains(&library), "{identifier}.so needs {library}");
        }
    }
}

#[test]
fn the_version_reader_sees_a_newer_glibc_where_there_is_one() {
    // objdump's layout, as binutils 2.40 prints it for a binary linked against glibc 2.34.
    let headers = "Version References:\n  required from libc.so.6:\n    0x09691a75 0x00 03 GLIBC_2.2.5\n    \
                   0x069691b4 0x00 02 GLIBC_2.34\n";
    assert_eq!(glibc_versions(headers).into_iter().max(), Some((2, 34)));
}
