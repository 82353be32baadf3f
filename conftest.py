"""Fixtures shared by tests/python and python/tests: the packaged FMU.

The studies package is used from the source tree (PYTHONPATH=python), also by the Dask
workers these tests start."""

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent
FMU = ROOT / "target" / "fmu" / "sabb.fmu"
os.environ["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT / "python"), os.environ.get("PYTHONPATH")]))


@pytest.fixture(scope="session")
def fmu_path() -> str:
    if not FMU.exists():
        pytest.fail(f"{FMU} is missing: build it with `cargo run --release -p fmu-packaging`")
    return str(FMU)


@pytest.fixture(scope="session")
def model_description(fmu_path):
    from fmpy import read_model_description

    return read_model_description(fmu_path)
