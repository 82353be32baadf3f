"""One run of the FMU: parameters, constant loads, a constant or ramped shaft speed."""

from __future__ import annotations

import functools
import tempfile
from dataclasses import dataclass, field

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2Integer, fmi2Real, fmi2True, fmi2ValueReference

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
        # Real and Integer outputs (the loaded-ball counts), each read in one call into
        # buffers made once: building the ctypes arrays at every step (fmpy's getReal)
        # cost as much as the FMU's own step in the stiff regime.
        integer = [variables[name].type == "Integer" for name in case.outputs]
        real_cols, int_cols = np.flatnonzero(~np.array(integer)), np.flatnonzero(integer)
        real_vrs = (fmi2ValueReference * len(real_cols))(*(variables[case.outputs[j]].valueReference for j in real_cols))
        int_vrs = (fmi2ValueReference * len(int_cols))(*(variables[case.outputs[j]].valueReference for j in int_cols))
        reals, ints = (fmi2Real * len(real_cols))(), (fmi2Integer * len(int_cols))()
        real_view, int_view = np.ctypeslib.as_array(reals), np.ctypeslib.as_array(ints) if len(int_cols) else None
        data = np.empty((n + 1, len(case.outputs)))

        def read(row: np.ndarray) -> None:
            fmu.fmi2GetReal(fmu.component, real_vrs, len(real_cols), reals)
            row[real_cols] = real_view
            if len(int_cols):
                fmu.fmi2GetInteger(fmu.component, int_vrs, len(int_cols), ints)
                row[int_cols] = int_view

        read(data[0])
        h = case.output_interval
        omega_vr = (fmi2ValueReference * 1)(vr["omega_s"])
        omega_value, order, rate_value = (fmi2Real * 1)(), (fmi2Integer * 1)(1), (fmi2Real * 1)()
        for k in range(n):
            t = k * h
            omega, rate = case.omega_at(t)
            omega_value[0] = omega
            fmu.fmi2SetReal(fmu.component, omega_vr, 1, omega_value)
            if rate != 0.0:
                rate_value[0] = rate
                fmu.fmi2SetRealInputDerivatives(fmu.component, omega_vr, 1, order, rate_value)
            fmu.fmi2DoStep(fmu.component, t, h, fmi2True)
            read(data[k + 1])
        fmu.terminate()
    finally:
        fmu.freeInstance()
    result = {"time": np.arange(n + 1) * case.output_interval}
    result.update({name: data[:, j] for j, name in enumerate(case.outputs)})
    return result
