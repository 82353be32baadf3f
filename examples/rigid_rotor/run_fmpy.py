"""An fmpy master for a rigid rotor (examples/partners/rigid_rotor.py) on
sabb_element.fmu, Gauss-Seidel with the element's stiffness and damping outputs
(linear-implicit coupling), against sabb.fmu's own trajectory (the same mass on the same
bearing, tolerance 1e-10). Prints max|delta - delta_ref|/std(delta_ref) per axis.

    python examples/rigid_rotor/run_fmpy.py [STEP] [SIGMA]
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


def coupled(sigma, h, n, q0, rotor_fmu):
    element, ev = slave(str(ROOT / "target/fmu/sabb_element.fmu"), "bearing")
    rotor, rv = slave(rotor_fmu, "rotor")
    for fmu in (element, rotor):
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
    element.setReal([ev["sigma"], ev["omega_s"]], [sigma, OMEGA])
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
    return np.array(out)


def main(h=1e-5, sigma=0.0025, duration=0.05, rotor_fmu=None):
    if rotor_fmu is None:
        sys.path.insert(0, str(ROOT / "examples/partners"))
        from build import build

        rotor_fmu = str(build(ROOT / "target/partners")["rigid_rotor"])
    n = int(round(duration / h))
    ref = reference(sigma, h, n)
    run = coupled(sigma, h, n, ref[0], rotor_fmu)
    error = np.abs(run - ref).max(axis=0) / ref.std(axis=0)
    print(f"step {h:g} s, sigma {sigma:g} s: max|delta - delta_ref|/std = " + " / ".join(f"{e:.1e}" for e in error))
    return error


if __name__ == "__main__":
    main(*(float(x) for x in sys.argv[1:3]))
