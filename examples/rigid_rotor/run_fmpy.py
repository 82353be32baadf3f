"""An fmpy master for a rigid rotor (examples/partners/rigid_rotor.py) on
sabb_element.fmu, Gauss-Seidel with the element's stiffness and damping outputs
(linear-implicit coupling), against sabb.fmu's own trajectory (the same mass on the same
bearing, tolerance 1e-10). Prints max|delta - delta_ref|/std(delta_ref) per axis.

The rotor starts at the static equilibrium that the element solves itself: the element's
parameters F_static_* take the static load on the journal (the load, the rotor's weight and
the unbalance force at the start), its calculated parameters delta_static_* give the
displacement that carries it, and the rotor starts there at rest. The unbalance force
M*(e + |q_xy|)*omega_s^2 depends on that displacement, so the load is set again from it
until it no longer moves: three passes in initialization mode.

    .venv/bin/python examples/rigid_rotor/run_fmpy.py [STEP] [SIGMA]

It builds the FMUs it needs when they are missing (sabb.fmu, sabb_element.fmu and the
rigid-rotor partner), and says so.
"""

import sys
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

ROOT = Path(__file__).resolve().parents[2]
AXES = "xyz"
CASE = {"F_y": 2000.0, "F_z": 40.0}
OMEGA = 50.0
# The rigid rotor partner's mass and gravity (examples/partners/rigid_rotor.py).
MASS, G = 2.0, 9.81


def slave(path, name):
    md = read_model_description(path)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName=name)
    fmu.instantiate()
    return fmu, {v.name: v.valueReference for v in md.modelVariables}


def reference(sigma, h, n):
    """sabb.fmu at tolerance 1e-10, delta at every communication point."""
    fmu, vr = slave(str(ROOT / "target/fmu/sabb.fmu"), "reference")
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    for name, value in (CASE | {"sigma": sigma, "omega_s": OMEGA, "tolerance": 1e-10}).items():
        fmu.setReal([vr[name]], [value])
    fmu.exitInitializationMode()
    out = []
    for k in range(n + 1):
        out.append(fmu.getReal([vr[f"delta_{a}"] for a in AXES]))
        if k < n:
            fmu.doStep(k * h, h)
    fmu.terminate()
    fmu.freeInstance()
    return np.array(out)


def coupled(sigma, h, n, rotor_fmu):
    """The rotor on the element, from the element's static equilibrium; delta at every
    communication point, and that starting point."""
    element, ev = slave(str(ROOT / "target/fmu/sabb_element.fmu"), "bearing")
    rotor, rv = slave(rotor_fmu, "rotor")
    for fmu in (element, rotor):
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
    element.setReal([ev["sigma"], ev["omega_s"]], [sigma, OMEGA])
    q0 = [0.0, 0.0, 0.0]
    for _ in range(3):
        # sabb's load at theta0_s = 0: the unbalance (e = 0 here) acts along +y.
        unbalance = MASS * np.hypot(q0[0], q0[1]) * OMEGA**2
        static_load = [0.0, CASE["F_y"] + MASS * G + unbalance, CASE["F_z"]]
        element.setReal([ev[f"F_static_{a}"] for a in AXES], static_load)
        q0 = element.getReal([ev[f"delta_static_{a}"] for a in AXES])
    rotor.setReal([rv[f"delta0_{a}"] for a in AXES] + [rv[f"F_{a}"] for a in AXES] + [rv["omega_s"]],
                  list(q0) + [0.0, CASE["F_y"], CASE["F_z"], OMEGA])
    rotor.setInteger([rv["coupling"], rv["lin_point"]], [1, 0])
    for fmu in (element, rotor):
        fmu.exitInitializationMode()
    motion = [f"delta_{a}" for a in AXES] + [f"v_{a}" for a in AXES]
    forces = [f"Ft_{a}" for a in AXES] + [f"kt_{a}{b}" for a in AXES for b in AXES] + [f"ct_{a}{a}" for a in AXES]
    out = []
    for k in range(n + 1):
        # Gauss-Seidel: the rotor's state to the bearing, the bearing's force to the rotor.
        state = rotor.getReal([rv[m] for m in motion])
        out.append(state[:3])
        if k == n:
            break
        element.setReal([ev[m] for m in motion], state)
        rotor.setReal([rv[f] for f in forces], element.getReal([ev[f] for f in forces]))
        element.doStep(k * h, h)
        rotor.doStep(k * h, h)
    for fmu in (element, rotor):
        fmu.terminate()
        fmu.freeInstance()
    return np.array(out), np.array(q0)


def main(h=1e-5, sigma=0.0025, duration=0.05, rotor_fmu=None):
    sys.path.insert(0, str(ROOT / "examples/partners"))
    from build import build, sabb_fmus

    sabb_fmus()
    if rotor_fmu is None:
        rotor_fmu = str(build(ROOT / "target/partners")["rigid_rotor"])
    n = int(round(duration / h))
    ref = reference(sigma, h, n)
    run, q0 = coupled(sigma, h, n, rotor_fmu)
    # The element's equilibrium is sabb.fmu's own start.
    assert np.all(np.abs(q0 - ref[0]) <= 1e-12 * np.abs(ref[0]).max()), (q0, ref[0])
    error = np.abs(run - ref).max(axis=0) / ref.std(axis=0)
    print(f"step {h:g} s, sigma {sigma:g} s: max|delta - delta_ref|/std = " + " / ".join(f"{e:.1e}" for e in error))
    return error


if __name__ == "__main__":
    main(*(float(x) for x in sys.argv[1:3]))
