"""Sweeps: TOML studies, identical results serial / embedded LocalCluster / external
scheduler with two workers, the claims, and the command lines."""

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from sabb_studies import STUDIES
from sabb_studies.__main__ import main
from sabb_studies.sweep import Study, run_cases, run_serial, same_results

SMALL = """
name = "small"
title = "A small sweep"
sweep = "F_y"
values = [500, 2000]
unit = "N"
duration = 0.3
transient = 0.1
output_interval = 1e-3
regimes = [0.0025, 2.5e-5]
[inputs]
F_z = 40.0
omega_s = 50.0
[parameters]
e = 0.02
[[claim]]
text = "Stiffness rises with the radial load."
kind = "trend"
metrics = ["kt_y"]
trend = "increasing"
"""


@pytest.fixture()
def small(tmp_path) -> Study:
    path = tmp_path / "small.toml"
    path.write_text(SMALL)
    return Study.load(path)


def test_every_shipped_study_loads_and_expands():
    files = sorted(STUDIES.glob("*.toml"))
    names = {Study.load(f).name for f in files}
    assert {"start", "radial_load", "axial_load", "clearance", "inner_amplitude", "inner_lobes",
            "outer_amplitude", "outer_lobes", "balls"} <= names
    balls = Study.load(STUDIES / "09_balls.toml")
    cases = balls.cases()
    assert len(cases) == 14 * 2
    assert dict(cases[0].parameters)["N_b"] == 7 and dict(cases[0].parameters)["sigma"] == 0.0025


def test_embedded_cluster_equals_serial(small, fmu_path):
    cases = small.cases()
    serial = run_serial(cases, fmu_path, small.transient)
    parallel = run_cases(cases, fmu_path, small.transient, progress=False)
    assert same_results(serial, parallel)
    assert serial[1]["metrics"]["kt_y"] > serial[0]["metrics"]["kt_y"]


def test_external_scheduler_with_two_workers_equals_embedded(small, fmu_path, tmp_path):
    scheduler_file = tmp_path / "scheduler.json"
    env = dict(os.environ)
    bin_dir = Path(sys.executable).parent
    procs = [subprocess.Popen([str(bin_dir / "dask"), "scheduler", "--host", "127.0.0.1", "--port", "0",
                               "--no-dashboard", "--scheduler-file", str(scheduler_file)], env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        deadline = time.time() + 60
        while not scheduler_file.exists() and time.time() < deadline:
            time.sleep(0.2)
        assert scheduler_file.exists(), "the scheduler did not start"
        for _ in range(2):
            procs.append(subprocess.Popen([str(bin_dir / "dask"), "worker", "--scheduler-file", str(scheduler_file),
                                           "--nworkers", "1", "--nthreads", "1", "--no-dashboard"], env=env,
                                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        import json

        from dask.distributed import Client

        address = json.loads(scheduler_file.read_text())["address"]
        with Client(address) as client:
            client.wait_for_workers(2, timeout=60)
            assert len(client.scheduler_info()["workers"]) == 2
        cases = small.cases()
        external = run_cases(cases, fmu_path, small.transient, scheduler=address, progress=False)
        embedded = run_cases(cases, fmu_path, small.transient, progress=False)
        assert same_results(external, embedded)
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            p.wait(timeout=30)


def test_sweep_command_writes_figures_csv_and_an_index(small, fmu_path, tmp_path):
    out = tmp_path / "out"
    assert main(["--fmu", fmu_path, "sweep", small.source, "--out", str(out)]) == 0
    index = (out / "index.html").read_text()
    assert "Stiffness rises with the radial load." in index and "<b>reproduced</b>" in index
    for tag in ("stiff", "light"):
        for kind in ("series", "orbit", "spectra", "summary"):
            # Drawn, not blank: more than 3 % of the pixels are not the white background.
            pixels = np.asarray(Image.open(out / f"small_{tag}_{kind}.png").convert("L"))
            assert np.mean(pixels < 250) > 0.03, kind
        metrics = np.genfromtxt(out / f"small_{tag}_metrics.csv", delimiter=",", names=True)
        assert list(metrics["F_y"]) == [500.0, 2000.0]
    assert (out / "small_light_spectra_wide.png").exists()


def test_single_run_command(fmu_path, tmp_path):
    csv, png = tmp_path / "run.csv", tmp_path / "run.png"
    args = ["--fmu", fmu_path, "run", "--set", "sigma=2.5e-5", "--set", "N_b=13", "--input", "F_y=2000",
            "--input", "omega_s=50", "--stop", "0.2", "--step", "1e-3", "--out", str(csv), "--plot", str(png)]
    assert main(args) == 0
    data = np.genfromtxt(csv, delimiter=",", names=True)
    assert len(data) == 201 and abs(data["theta_s"][-1] - 10.0) < 1e-9
    assert png.stat().st_size > 10_000
    with pytest.raises(SystemExit):
        main(["--fmu", fmu_path, "run", "--input", "F_q=1"])
