"""Shared fixtures: the packaged FMU and its model description."""

from pathlib import Path

import pytest
from fmpy import read_model_description

ROOT = Path(__file__).resolve().parents[2]
FMU = ROOT / "target" / "fmu" / "sabb.fmu"


@pytest.fixture(scope="session")
def fmu_path() -> str:
    if not FMU.exists():
        pytest.fail(f"{FMU} is missing: build it with `cargo run --release -p fmu-packaging`")
    return str(FMU)


@pytest.fixture(scope="session")
def model_description(fmu_path):
    return read_model_description(fmu_path)
