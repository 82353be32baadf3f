"""Command line: the paper's report, a user's sweep, or a single run.

    python -m sabb_studies report [--out report] [--scheduler ADDRESS] [--only NAME ...] [--system SYSTEM.toml ...] [--defects SPALLS.toml ...]
    python -m sabb_studies defects my_spalls.toml [--out DIR] [--scheduler ADDRESS]
    python -m sabb_studies sweep my_study.toml [--out DIR] [--scheduler ADDRESS]
    python -m sabb_studies run --set sigma=2.5e-5 --input F_y=2000 --input omega_s=50 --stop 1 --out run.csv [--plot run.png]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from . import DEFAULT_FMU, STUDIES
from .sweep import Study, run_cases


def _pairs(items: list[str]) -> dict[str, float]:
    out = {}
    for item in items:
        name, _, value = item.partition("=")
        if not value:
            raise SystemExit(f"expected NAME=VALUE, got {item!r}")
        out[name.strip()] = float(value)
    return out


def _report(studies: list[Study], out: Path, fmu: str, scheduler: str | None, workers: int,
            systems: list[str] = (), defects: list[str] = ()) -> Path:
    from .defects import defect_section
    from .report import write_index, write_study
    from .system import system_section

    started = time.time()
    cases, transients, owners = [], [], []
    for s in studies:
        for c in s.cases():
            cases.append(c)
            transients.append(s.transient)
            owners.append(s.name)
    where = scheduler or f"an embedded LocalCluster of {workers} workers"
    print(f"{len(cases)} runs from {len(studies)} studies on Dask ({where})")
    runs = run_cases(cases, fmu, transients, scheduler=scheduler, workers=workers)
    print(f"simulated in {time.time() - started:.0f} s; writing figures")
    # The studies' figures in parallel processes: matplotlib is the slow part of a report.
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    # Spawned, not forked: this process has run Dask's threads.
    with ProcessPoolExecutor(max_workers=max(1, workers), mp_context=multiprocessing.get_context("spawn")) as pool:
        futures = [pool.submit(write_study, s, [r for r, o in zip(runs, owners) if o == s.name], out) for s in studies]
        results = []
        for s, f in zip(studies, futures):
            results.append(f.result())
            print(f"- {s.title}")
    sections = []
    for spec in defects:
        sections.append(defect_section(spec, out, fmu, scheduler, workers))
        print(f"- defects {spec}")
    for spec in systems:
        sections.append(system_section(spec, out))
        print(f"- system {spec}")
    index = write_index(out, results, time.time() - started, fmu, sections)
    print(f"wrote {index}")
    return index


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="sabb_studies", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--fmu", default=str(DEFAULT_FMU), help="the FMU (default: target/fmu/sabb.fmu)")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("report", help="run the paper's studies and write an HTML report")
    p.add_argument("--out", default="report")
    p.add_argument("--scheduler", default=None, help="address of an existing Dask scheduler")
    p.add_argument("--workers", type=int, default=2, help="workers of the embedded LocalCluster")
    p.add_argument("--only", nargs="*", default=None, help="study names to run (default: all)")
    p.add_argument("--system", action="append", default=[], help="a coupled system to run in libcosim (report TOML)")
    p.add_argument("--defects", action="append", default=[], help="a defect study (TOML, as defects/spalls.toml)")
    p = sub.add_parser("defects", help="run a defect study file (TOML) and write its figures, CSV and index")
    p.add_argument("study")
    p.add_argument("--out", default="defects")
    p.add_argument("--scheduler", default=None)
    p.add_argument("--workers", type=int, default=2)
    p = sub.add_parser("sweep", help="run a study file (TOML) and write its figures and CSV")
    p.add_argument("study")
    p.add_argument("--out", default="sweep")
    p.add_argument("--scheduler", default=None)
    p.add_argument("--workers", type=int, default=2)
    p = sub.add_parser("run", help="one run: CSV out, optional plot")
    p.add_argument("--set", action="append", default=[], metavar="PARAMETER=VALUE")
    p.add_argument("--input", action="append", default=[], metavar="INPUT=VALUE", help="F_x, F_y, F_z, omega_s")
    p.add_argument("--omega-rate", type=float, default=0.0, help="ramp ω_s from 0 to its --input value at this rate (rad/s²)")
    p.add_argument("--stop", type=float, default=1.0)
    p.add_argument("--step", type=float, default=1e-3)
    p.add_argument("--out", default="run.csv")
    p.add_argument("--plot", default=None, help="PNG of displacement and acceleration")
    args = parser.parse_args(argv)

    if args.command == "report":
        studies = [Study.load(f) for f in sorted(STUDIES.glob("*.toml"))]
        if args.only:
            studies = [s for s in studies if s.name in args.only]
        _report(studies, Path(args.out), args.fmu, args.scheduler, args.workers, args.system, args.defects)
    elif args.command == "defects":
        _report([], Path(args.out), args.fmu, args.scheduler, args.workers, defects=[args.study])
    elif args.command == "sweep":
        _report([Study.load(args.study)], Path(args.out), args.fmu, args.scheduler, args.workers)
    else:
        from .single import single_run

        single_run(args.fmu, _pairs(args.set), _pairs(args.input), args.omega_rate, args.stop, args.step, args.out, args.plot)
    return 0


if __name__ == "__main__":
    sys.exit(main())
