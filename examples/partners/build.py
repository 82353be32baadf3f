"""Builds the partner FMUs of the coupling examples with pythonfmu into a folder:
python examples/partners/build.py OUT_DIR. Prints the paths."""

import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
PARTNERS = ["load", "drivetrain", "rigid_rotor", "flexible_rotor"]


def build(out_dir: Path) -> dict[str, Path]:
    out_dir.mkdir(parents=True, exist_ok=True)
    pythonfmu = Path(sys.executable).with_name("pythonfmu")
    paths = {}
    for name in PARTNERS:
        script = HERE / f"{name}.py"
        target = out_dir / f"{name}.fmu"
        if not target.exists() or target.stat().st_mtime < script.stat().st_mtime:
            subprocess.run([str(pythonfmu), "build", "-f", str(script), "-d", str(out_dir)], check=True,
                           capture_output=True)
        paths[name] = target
    return paths


if __name__ == "__main__":
    for name, path in build(Path(sys.argv[1] if len(sys.argv) > 1 else "target/partners")).items():
        print(path)
