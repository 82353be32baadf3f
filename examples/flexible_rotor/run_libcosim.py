"""The flexible rotor on two sabb_element bearings in libcosim, in one command: builds
the FMUs it needs when they are missing (sabb_element.fmu and the partners), runs OspSystemStructure.xml as report.toml describes, and writes the
orbit figure and the CSV into OUT (default flexible_rotor_run/). The same system as an
SSP file is ssp/SystemStructure.ssd (tests/python/test_coupling.py runs both).

    .venv/bin/python examples/flexible_rotor/run_libcosim.py [OUT]
"""

import os
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path.insert(0, str(ROOT / "python"))
sys.path.insert(0, str(ROOT / "examples" / "partners"))

from build import build, sabb_fmus  # noqa: E402
from sabb_studies.system import system_section  # noqa: E402


def main(argv: list[str]) -> int:
    out = Path(argv[0] if argv else "flexible_rotor_run")
    sabb_fmus()
    build(ROOT / "target" / "partners")
    section = system_section(HERE / "report.toml", out)
    print(f"{section['title']}: wrote " + ", ".join(str(out / f) for f in section["files"]))
    return 0


if __name__ == "__main__":
    code = main(sys.argv[1:])
    # The partner FMUs are PythonFMU archives: their library finalizes its embedded
    # interpreter when it is unloaded at exit (finalizePythonInterpreter, from _dl_fini),
    # inside this Python process, and valgrind shows it reading freed memory there. From a
    # freshly made venv that aborted about one run in two ("corrupted double-linked list")
    # after the results were written. Everything is written and closed by now: leave
    # without the unload.
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
