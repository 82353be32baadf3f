"""Runs sabb.fmu and sabb_element.fmu of two folders on the same cases and reports whether
their outputs are bit-identical: the check that a change of the code left the numbers alone.

    git worktree add /tmp/base <commit>
    (cd /tmp/base && SABB_PLATFORMS=linux64 cargo run --release -p fmu-packaging)
    .venv/bin/python scripts/compare_fmus.py /tmp/base/target/fmu target/fmu

Exits 1 if any case differs.
"""
import sys

import numpy as np
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Slave

# sabb.fmu: both damping laws and regimes, waviness, clearance, all three integrators.
CASES = [
    dict(F_y=2000.0, F_z=40.0, omega_s=50.0),
    dict(F_y=2000.0, F_z=40.0, omega_s=50.0, sigma=2.5e-5, e=0.02),
    dict(F_y=8000.0, F_z=1000.0, omega_s=50.0, P_irw=2e-6, N_irw=7, P_orw=1e-6, N_orw=11),
    dict(F_y=2000.0, F_z=200.0, omega_s=100.0, P_n=20e-6, damping_law=1),
    dict(F_y=2000.0, F_z=40.0, omega_s=50.0, solver=2),
    dict(F_y=2000.0, F_z=40.0, omega_s=50.0, solver=1, rk4_step=2e-6),
]


def run(folder, start):
    """sabb.fmu's outputs over 0.1 s at a 1 ms step."""
    md = read_model_description(f"{folder}/sabb.fmu")
    outs = [v.name for v in md.modelVariables if v.causality == "output"]
    r = simulate_fmu(f"{folder}/sabb.fmu", stop_time=0.1, output_interval=1e-3, start_values=start, output=outs)
    return np.array(r.tolist())


def element(folder):
    """sabb_element.fmu's outputs and some directional derivatives along random inputs."""
    md = read_model_description(f"{folder}/sabb_element.fmu")
    vr = {v.name: v.valueReference for v in md.modelVariables}
    outs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    d = extract(f"{folder}/sabb_element.fmu")
    f = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier="sabb_element", instanceName="e")
    f.instantiate(); f.setupExperiment(startTime=0.0); f.enterInitializationMode(); f.exitInitializationMode()
    rows = []
    rng = np.random.default_rng(1)
    t = 0.0
    for i in range(300):
        q = rng.normal(0, 10e-6, 3) + [0, 15e-6, 3e-6]
        v = rng.normal(0, 1e-3, 3)
        f.setReal([vr[n] for n in ["delta_x","delta_y","delta_z","v_x","v_y","v_z","omega_s"]], list(q) + list(v) + [50.0])
        f.doStep(t, 1e-3); t += 1e-3
        rows.append(f.getReal(outs))
        if i % 7 == 0:
            dd = f.getDirectionalDerivative([vr["Ft_x"], vr["Ft_y"], vr["Ft_z"]], [vr["delta_y"]], [1.0])
            rows.append(list(dd) + [0.0] * (len(outs) - 3))
    f.terminate(); f.freeInstance()
    return np.array(rows)


def main(a: str, b: str) -> int:
    bad = 0
    for c in CASES:
        x, y = run(a, c), run(b, c)
        same = x.tobytes() == y.tobytes()
        bad += not same
        print("sabb", c, "bit-identical" if same else f"DIFFERENT, max {np.nanmax(np.abs(x - y))}")
    x, y = element(a), element(b)
    same = x.tobytes() == y.tobytes()
    bad += not same
    print("sabb_element", "bit-identical" if same else f"DIFFERENT, max {np.nanmax(np.abs(x - y))}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], sys.argv[2]))
