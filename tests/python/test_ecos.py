"""Ecos (ecospy, the Ecos co-simulation engine from PyPI; its library needs Debian's
libtbb12) runs both FMUs and agrees with fmpy. The communication step is 2^-10 s, exact in
binary, so both masters pass the FMU the same communication points bit for bit: any
difference would be the master's doing, not the rounding of time."""

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

H = 2.0**-10
STEPS = 200
SABB_CASE = {"F_y": 2000.0, "F_z": 40.0, "e": 0.02, "omega_s": 50.0}
SABB_OUTPUTS = ["delta_x", "delta_y", "delta_z", "v_y", "a_x", "a_y", "a_z", "Fb_y", "Ft_y", "theta_s", "Q_max"]
ELEMENT_CASE = {"delta_x": 1e-6, "delta_y": 17e-6, "delta_z": 3e-6, "v_y": 1e-3, "omega_s": 50.0, "P_irw": 1e-6, "N_irw": 7}
ELEMENT_OUTPUTS = ["Fb_x", "Fb_y", "Fb_z", "Ft_y", "kt_yy", "kt_xy", "ct_yy", "theta_s", "Q_max"]


def fmpy_trajectory(fmu_path, identifier, case, outputs, sigma):
    """The outputs at every communication point, fmpy stepping k*H."""
    md = read_model_description(fmu_path)
    vr = {v.name: v for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu_path), modelIdentifier=identifier, instanceName="fmpy")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    for name, value in (case | {"sigma": sigma}).items():
        if vr[name].type == "Integer":
            fmu.setInteger([vr[name].valueReference], [int(value)])
        else:
            fmu.setReal([vr[name].valueReference], [value])
    fmu.exitInitializationMode()
    out = [fmu.getReal([vr[n].valueReference for n in outputs])]
    for k in range(STEPS):
        fmu.doStep(k * H, H)
        out.append(fmu.getReal([vr[n].valueReference for n in outputs]))
    fmu.terminate()
    fmu.freeInstance()
    return np.array(out)


def ecos_trajectory(fmu_path, case, outputs, sigma):
    from ecospy import EcosLib, EcosSimulation, EcosSimulationStructure

    EcosLib.set_log_level("warn")
    with EcosSimulationStructure() as structure:
        structure.add_model("bearing", fmu_path)
        values = {f"bearing::{name}": value for name, value in (case | {"sigma": sigma}).items()}
        structure.add_parameter_set("case", values)
        with EcosSimulation(structure=structure, step_size=H) as sim:
            sim.init(parameter_set="case")
            out = [[sim.get_real(f"bearing::{n}") for n in outputs]]
            for _ in range(STEPS):
                sim.step(1)
                out.append([sim.get_real(f"bearing::{n}") for n in outputs])
            assert sim.get_time() == STEPS * H
    return np.array(out)


def compare(ecos, fmpy, outputs):
    assert ecos.shape == fmpy.shape and np.all(np.isfinite(ecos))
    for k, name in enumerate(outputs):
        scale = np.abs(fmpy[:, k]).max()
        difference = np.abs(ecos[:, k] - fmpy[:, k]).max()
        print(f"{name}: max|ecos - fmpy| = {difference:.1e}, of max|fmpy| {scale:.3e}")
        assert difference <= 1e-12 * scale, f"{name}: Ecos and fmpy differ by {difference:.1e} against {scale:.1e}"


@pytest.mark.parametrize("sigma", [0.0025, 2.5e-5])
def test_ecos_runs_sabb_and_agrees_with_fmpy(fmu_path, sigma):
    ecos = ecos_trajectory(fmu_path, SABB_CASE, SABB_OUTPUTS, sigma)
    fmpy = fmpy_trajectory(fmu_path, "sabb", SABB_CASE, SABB_OUTPUTS, sigma)
    compare(ecos, fmpy, SABB_OUTPUTS)


def test_ecos_runs_the_element_and_agrees_with_fmpy(element_fmu_path):
    ecos = ecos_trajectory(element_fmu_path, ELEMENT_CASE, ELEMENT_OUTPUTS, 0.0025)
    fmpy = fmpy_trajectory(element_fmu_path, "sabb_element", ELEMENT_CASE, ELEMENT_OUTPUTS, 0.0025)
    compare(ecos, fmpy, ELEMENT_OUTPUTS)
    assert abs(fmpy[-1, ELEMENT_OUTPUTS.index("theta_s")] - 50.0 * STEPS * H) < 1e-12
