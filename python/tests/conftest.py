"""The studies package is used from the source tree (PYTHONPATH=python), also by Dask workers."""

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
os.environ["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT / "python"), os.environ.get("PYTHONPATH")]))
FMU = ROOT / "target" / "fmu" / "sabb.fmu"


@pytest.fixture(scope="session")
def fmu_path() -> str:
    if not FMU.exists():
        pytest.fail(f"{FMU} is missing: build it with `cargo run --release -p fmu-packaging`")
    return str(FMU)
