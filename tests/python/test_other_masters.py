"""Other FMI tools accept the FMU: fmutool's checks (fmu-manipulation-toolbox) and
libcosim (the Open Simulation Platform's master, which reads the XML with FMI Library),
whose results equal fmpy's on the same case."""

import subprocess
import sys
from pathlib import Path

import numpy as np

CASE = {"F_y": 2000.0, "F_z": 40.0, "sigma": 2.5e-5, "e": 0.02, "omega_s": 50.0}
# The fixed-step RK4 makes the comparison independent of how each master rounds its
# communication points (libcosim counts integer nanoseconds, fmpy multiplies k·h): with
# the adaptive integrator a last-bit difference in t changes the step sequence, and the
# results then agree only to the tolerance.
RK4 = {"rk4_step": 1e-5}
OUTPUTS = ["delta_x", "delta_y", "delta_z", "a_x", "a_y", "a_z", "Fb_y", "theta_s"]
H, STEPS = 1e-3, 100


def test_fmutool_check_passes(fmu_path):
    fmutool = Path(sys.executable).with_name("fmutool")
    r = subprocess.run([str(fmutool), "-input", fmu_path, "-check"], capture_output=True, text=True, timeout=300)
    text = r.stdout + r.stderr
    assert r.returncode == 0, text
    assert "compliant with FMI-2.0" in text, text
    assert "No semantic error" in text, text
    assert "ERROR" not in text.upper().replace("NO SEMANTIC ERROR", ""), text


def fmpy_run(fmu_path, model_description):
    from fmpy import extract
    from fmpy.fmi2 import FMU2Slave

    vr = {v.name: v.valueReference for v in model_description.modelVariables}
    fmu = FMU2Slave(guid=model_description.guid, unzipDirectory=extract(fmu_path), modelIdentifier="sabb", instanceName="fmpy")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.setInteger([vr["solver"]], [1])
    fmu.enterInitializationMode()
    for name, value in (CASE | RK4).items():
        fmu.setReal([vr[name]], [value])
    fmu.exitInitializationMode()
    for k in range(STEPS):
        fmu.doStep(k * H, H)
    values = fmu.getReal([vr[n] for n in OUTPUTS])
    fmu.terminate()
    fmu.freeInstance()
    return np.array(values)


def test_libcosim_runs_the_fmu_and_agrees_with_fmpy(fmu_path, model_description):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.WARNING)
    execution = CosimExecution.from_step_size(step_size=int(round(H * 1e9)))
    index = execution.add_local_slave(local_slave=CosimLocalSlave(fmu_path=fmu_path, instance_name="sabb"))
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer=observer)
    vr = {v.name.decode(): v.reference for v in execution.slave_variables(index)}
    assert set(OUTPUTS) <= set(vr)
    for name, value in (CASE | RK4).items():
        assert execution.real_initial_value(index, vr[name], value)
    assert execution.integer_initial_value(index, vr["solver"], 1)
    assert execution.simulate_until(target_time=int(round(STEPS * H * 1e9)))
    assert execution.status().current_time == int(round(STEPS * H * 1e9))
    cosim = np.array(observer.last_real_values(index, [vr[n] for n in OUTPUTS]))
    reference = fmpy_run(fmu_path, model_description)
    assert np.all(np.isfinite(cosim))
    relative = np.abs(cosim - reference) / np.abs(reference)
    print(dict(zip(OUTPUTS, relative)))
    # Displacements, forces and angle to 1e-10; accelerations, the small difference of large
    # forces (M·a ≈ 1e-3 N against F_b ≈ 2e3 N), to 1e-7.
    for name, r in zip(OUTPUTS, relative):
        assert r <= (1e-7 if name.startswith("a_") else 1e-10), f"{name}: libcosim and fmpy differ by {r:.1e}"
