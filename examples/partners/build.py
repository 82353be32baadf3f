"""Builds the partner FMUs of the coupling examples with pythonfmu into a folder:
python examples/partners/build.py OUT_DIR. Prints the paths.

`sabb_fmus()` builds the project's own two FMUs (target/fmu) when one is missing, so that
the examples run on a fresh clone after `bash scripts/setup.sh`."""

import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
PARTNERS = ["load", "drivetrain", "rigid_rotor", "flexible_rotor"]


def sabb_fmus() -> dict[str, Path]:
    """target/fmu/sabb.fmu and sabb_element.fmu, packaged first if either is missing."""
    paths = {name: ROOT / "target" / "fmu" / f"{name}.fmu" for name in ("sabb", "sabb_element")}
    missing = [p.name for p in paths.values() if not p.exists()]
    if missing:
        print(f"building {', '.join(missing)} (missing): cargo run --release -p fmu-packaging", flush=True)
        subprocess.run(["cargo", "run", "--release", "--quiet", "-p", "fmu-packaging"], cwd=ROOT, check=True)
    return paths


def build(out_dir: Path) -> dict[str, Path]:
    out_dir.mkdir(parents=True, exist_ok=True)
    pythonfmu = Path(sys.executable).with_name("pythonfmu")
    paths = {}
    for name in PARTNERS:
        script = HERE / f"{name}.py"
        target = out_dir / f"{name}.fmu"
        if not target.exists() or target.stat().st_mtime < script.stat().st_mtime:
            why = "missing" if not target.exists() else "older than its script"
            print(f"building the partner FMU {target} ({why}) with pythonfmu", flush=True)
            subprocess.run([str(pythonfmu), "build", "-f", str(script), "-d", str(out_dir)], check=True,
                           capture_output=True)
        paths[name] = target
    return paths


if __name__ == "__main__":
    for name, path in build(Path(sys.argv[1] if len(sys.argv) > 1 else "target/partners")).items():
        print(path)
