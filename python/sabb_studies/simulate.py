"""One run of the FMU: parameters, constant loads, a constant or ramped shaft speed."""

from __future__ import annotations

import functools
import tempfile
from dataclasses import dataclass, field

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

#: Outputs recorded by default.
OUTPUTS = (
    "delta_x", "delta_y", "delta_z", "v_x", "v_y", "v_z", "a_x", "a_y", "a_z",
    "Fb_x", "Fb_y", "Fb_z", "kt_x", "kt_y", "kt_z", "theta_s", "omega_c",
)


@dataclass(frozen=True)
class Case:
    """A run: start from the static equilibrium at ω_s = ``omega_start``, then drive
    ω_s towards ``omega`` at ``omega_rate`` (rad/s², 0 = switch on at t = 0)."""

    label: str
    parameters: tuple[tuple[str, float], ...] = ()
    force: tuple[float, float, float] = (0.0, 0.0, 0.0)
    omega: float = 0.0
    omega_start: float = 0.0
    omega_rate: float = 0.0
    duration: float = 1.0
    output_interval: float = 1e-3
    outputs: tuple[str, ...] = OUTPUTS
    tolerance: float | None = None
    meta: tuple[tuple[str, float], ...] = field(default=(), compare=False)

    def omega_at(self, t: float) -> tuple[float, float]:
        """ω_s and dω_s/dt at time t (the speed programme)."""
        if self.omega_rate == 0.0:
            return (self.omega, 0.0) if t >= 0.0 else (self.omega_start, 0.0)
        t_end = (self.omega - self.omega_start) / self.omega_rate
        if t < t_end:
            return self.omega_start + self.omega_rate * t, self.omega_rate
        return self.omega, 0.0


@functools.lru_cache(maxsize=8)
def _unpacked(fmu_path: str) -> tuple[str, object]:
    """Extract once per process."""
    directory = extract(fmu_path, unzipdir=tempfile.mkdtemp(prefix="sabb-fmu-"))
    return directory, read_model_description(fmu_path)


def parameters_of(fmu_path: str, overrides: dict[str, float] | None = None) -> dict[str, float]:
    """Every parameter's value for a run: the FMU's start values, then ``overrides``. What
    the analysis reads (M, f_or, N_b …), so that a study that changes them is judged right."""
    _, md = _unpacked(str(fmu_path))
    values = {v.name: float(v.start) for v in md.modelVariables if v.causality == "parameter" and v.start is not None}
    return values | dict(overrides or {})


def run(case: Case, fmu_path: str) -> dict[str, np.ndarray]:
    """Simulates ``case``; returns ``time`` and every output, one sample per communication point."""
    directory, md = _unpacked(str(fmu_path))
    variables = {v.name: v for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=directory, modelIdentifier="sabb", instanceName=case.label[:40] or "run")
    fmu.instantiate()
    try:
        n = int(round(case.duration / case.output_interval))
        fmu.setupExperiment(tolerance=case.tolerance, startTime=0.0)
        for name, value in case.parameters:
            v = variables[name]
            if v.type == "Integer":
                fmu.setInteger([v.valueReference], [int(value)])
            else:
                fmu.setReal([v.valueReference], [float(value)])
        vr = {k: variables[k].valueReference for k in ("F_x", "F_y", "F_z", "omega_s")}
        fmu.setReal([vr["F_x"], vr["F_y"], vr["F_z"], vr["omega_s"]], [*map(float, case.force), case.omega_start])
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        out_vrs = [variables[name].valueReference for name in case.outputs]
        data = np.empty((n + 1, len(out_vrs)))
        data[0] = fmu.getReal(out_vrs)
        h = case.output_interval
        for k in range(n):
            t = k * h
            omega, rate = case.omega_at(t)
            fmu.setReal([vr["omega_s"]], [omega])
            if rate != 0.0:
                fmu.setRealInputDerivatives([vr["omega_s"]], [1], [rate])
            fmu.doStep(t, h)
            data[k + 1] = fmu.getReal(out_vrs)
        fmu.terminate()
    finally:
        fmu.freeInstance()
    result = {"time": np.arange(n + 1) * case.output_interval}
    result.update({name: data[:, j] for j, name in enumerate(case.outputs)})
    return result
