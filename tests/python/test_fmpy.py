"""The FMU as fmpy users see it: validation, simulation, input tables, FMU state across processes."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import numpy as np
from fmpy import simulate_fmu
from fmpy.validation import validate_fmu

MASS, G = 2.0, 9.81


def test_fmpy_validate_finds_no_problems(fmu_path):
    assert validate_fmu(fmu_path) == []
    fmpy_cli = str(Path(sys.executable).with_name("fmpy"))
    cli = subprocess.run([fmpy_cli, "validate", fmu_path], capture_output=True, text=True)
    assert cli.returncode == 0, cli.stderr
    assert "No problems found" in cli.stdout


def test_default_experiment_is_finite_and_at_rest(fmu_path):
    r = simulate_fmu(fmu_path)
    assert r["time"][-1] == 1.0
    for name in r.dtype.names:
        assert np.all(np.isfinite(r[name])), name
    # No load, ω_s = 0: the balls carry gravity alone.
    fb = np.array([r["Fb_x"][-1], r["Fb_y"][-1], r["Fb_z"][-1]])
    expected = np.array([0.0, MASS * G, 0.0])
    assert np.linalg.norm(fb - expected) <= 1e-6 * np.linalg.norm(expected)


def test_default_experiment_matches_the_packaged_rust_reference(fmu_path):
    """The packaged CSV was written by the Rust FMI layer directly, without the C ABI or fmpy."""
    with zipfile.ZipFile(fmu_path) as z:
        text = z.read("documentation/reference_default_experiment.csv").decode()
    header, *rows = text.strip().splitlines()
    names = header.split(",")
    reference = np.array([[float(x) for x in row.split(",")] for row in rows])
    r = simulate_fmu(fmu_path, output=names[1:])
    assert len(r) == len(reference)
    for j, name in enumerate(names[1:], start=1):
        a, b = r[name], reference[:, j]
        # Relative to the signal's size: components that sit at 0 carry only rounding noise.
        scale = max(np.max(np.abs(b)), 1e-300)
        assert np.max(np.abs(a - b)) <= 1e-12 * scale, name


def test_constant_load_at_rest_balances(fmu_path):
    load = {"F_x": 50.0, "F_y": 2000.0, "F_z": 400.0}
    r = simulate_fmu(fmu_path, stop_time=0.2, output_interval=1e-3, start_values=load)
    fb = np.array([r["Fb_x"][-1], r["Fb_y"][-1], r["Fb_z"][-1]])
    expected = np.array([load["F_x"], load["F_y"] + MASS * G, load["F_z"]])
    assert np.linalg.norm(fb - expected) <= 1e-6 * np.linalg.norm(expected)


def starting_procedure(fmu_path, **kwargs):
    """The paper's Fig. 5: F = (0, 200, 40) N, ω_s from 0 at 50 rad/s², 2 s."""
    t = np.array([0.0, 2.0])
    table = np.array(
        [(ti, 0.0, 200.0, 40.0, 50.0 * ti) for ti in t],
        dtype=[("time", float), ("F_x", float), ("F_y", float), ("F_z", float), ("omega_s", float)],
    )
    return simulate_fmu(
        fmu_path,
        stop_time=2.0,
        output_interval=1e-3,
        input=table,
        start_values={"e": 0.02},
        output=["delta_x", "delta_y", "delta_z", "a_x", "a_y", "a_z", "theta_s", "omega_c", "Fb_y"],
        **kwargs,
    )


def test_starting_procedure_from_an_input_table(fmu_path):
    r = starting_procedure(fmu_path)
    for name in r.dtype.names:
        assert np.all(np.isfinite(r[name])), name
    # fmpy sets the table's value at each communication point and holds it for the step:
    # θ_s lags the exact 25 t² by at most ω'·h·t/2.
    assert np.max(np.abs(r["theta_s"] - 25.0 * r["time"] ** 2)) <= 50.0 * 1e-3 * 2.0 / 2 + 1e-9
    # The shaft starts from equilibrium: no start transient.
    assert abs(r["a_y"][0]) < 1e-6


def test_starting_procedure_with_input_derivatives_integrates_the_ramp_exactly(fmu_path, model_description):
    """One doStep per output point, ω_s and dω_s/dt set: the ramp is exact inside each step.

    (fmpy 0.3.32's simulate_fmu(set_input_derivatives=True) sizes its derivative buffer for
    exactly nine inputs, so this drives fmpy's low-level API, as a master would.)
    """
    from fmpy import extract
    from fmpy.fmi2 import FMU2Slave

    vr = {v.name: v.valueReference for v in model_description.modelVariables}
    fmu = FMU2Slave(guid=model_description.guid, unzipDirectory=extract(fmu_path), modelIdentifier="sabb", instanceName="ramp")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0, stopTime=2.0)
    fmu.setReal([vr["e"], vr["F_y"], vr["F_z"]], [0.02, 200.0, 40.0])
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    h, t = 1e-3, 0.0
    for n in range(2000):
        t = n * h
        fmu.setReal([vr["omega_s"]], [50.0 * t])
        fmu.setRealInputDerivatives([vr["omega_s"]], [1], [50.0])
        fmu.doStep(t, h)
        theta, omega_c, a_y = fmu.getReal([vr["theta_s"], vr["omega_c"], vr["a_y"]])
        assert np.isfinite(a_y)
        assert abs(theta - 25.0 * (t + h) ** 2) <= 1e-9 * max(1.0, theta)
    ratio = (2.965 - 1) / (2 * 2.965 - 1)
    assert abs(omega_c - ratio * 100.0) < 1e-9
    fmu.terminate()
    fmu.freeInstance()


CHILD = textwrap.dedent(
    """
    import json, sys
    import numpy as np
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    fmu_path, blob_path, t0, n = sys.argv[1], sys.argv[2], float(sys.argv[3]), int(sys.argv[4])
    md = read_model_description(fmu_path)
    vrs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu_path), modelIdentifier="sabb", instanceName="B")
    fmu.instantiate()
    state = fmu.deserializeFMUState(open(blob_path, "rb").read())
    fmu.setFMUState(state)
    out, t = [], t0
    for _ in range(n):
        fmu.doStep(t, 1e-3)
        t += 1e-3
        out.append([float(x).hex() for x in fmu.getReal(vrs)])
    fmu.freeFMUState(state)
    fmu.freeInstance()
    print(json.dumps(out))
    """
)


def test_state_serialized_in_one_process_continues_bit_identically_in_another(fmu_path, model_description, tmp_path):
    from fmpy import extract
    from fmpy.fmi2 import FMU2Slave

    md = model_description
    vr = {v.name: v.valueReference for v in md.modelVariables}
    outputs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu_path), modelIdentifier="sabb", instanceName="A")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.setReal([vr["sigma"], vr["e"], vr["P_irw"]], [2.5e-5, 0.02, 1e-6])
    fmu.setInteger([vr["N_irw"]], [7])
    fmu.setReal([vr["F_y"], vr["F_z"], vr["omega_s"]], [2000.0, 40.0, 50.0])
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    t = 0.0
    for _ in range(100):
        fmu.doStep(t, 1e-3)
        t += 1e-3
    state = fmu.getFMUState()
    blob = tmp_path / "state.bin"
    blob.write_bytes(bytes(fmu.serializeFMUState(state)))
    mine, t0 = [], t
    for _ in range(100):
        fmu.doStep(t, 1e-3)
        t += 1e-3
        mine.append([float(x).hex() for x in fmu.getReal(outputs)])
    fmu.freeFMUState(state)
    fmu.terminate()
    fmu.freeInstance()

    child = subprocess.run([sys.executable, "-c", CHILD, fmu_path, str(blob), repr(t0), "100"], capture_output=True, text=True)
    assert child.returncode == 0, child.stderr
    theirs = json.loads(child.stdout)
    assert theirs == mine
