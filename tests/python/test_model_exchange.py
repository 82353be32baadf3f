"""FMI 2.0 Model Exchange of both FMUs, as a host integrator sees it.

- fmpy validates both archives, each with <ModelExchange> beside <CoSimulation>;
- sabb.fmu as Model Exchange, integrated by fmpy's CVode at rtol 1e-9, equals its own
  co-simulation at tolerance 1e-10 (issue 30's bounds: 1e-4 of the signal's standard
  deviation in δ, 1e-3 in v), in both damping regimes and with a rectangular spall, whose
  edges CVode locates through the event indicators;
- a host written here: a rigid 2 kg journal on sabb_element.fmu as Model Exchange,
  integrated by scipy's implicit Radau with the force's Jacobian from
  fmi2GetDirectionalDerivative and sabb's unbalance law (eq. 23) in the host, equals
  sabb.fmu with the same bounds.
"""

from __future__ import annotations

import ctypes
import shutil
import time

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Model
from fmpy.validation import validate_fmu
from scipy.integrate import solve_ivp

# The case of issue 30: F = (0, 2000, 40) N, ω_s = 50 rad/s, e = 20 mm, 0.3 s.
LOAD = {"F_x": 0.0, "F_y": 2000.0, "F_z": 40.0}
CASE = {**LOAD, "omega_s": 50.0, "e": 0.02}
STOP, INTERVAL = 0.3, 1e-4
STATES = ["delta_x", "delta_y", "delta_z", "v_x", "v_y", "v_z"]
STIFF, LIGHT = 0.0025, 2.5e-5
RECTANGULAR = {"spall_profile": 1}


def test_both_fmus_validate_with_both_interfaces(fmu_path, element_fmu_path):
    for path in (fmu_path, element_fmu_path):
        assert validate_fmu(path) == []
        md = read_model_description(path)
        assert md.modelExchange is not None and md.coSimulation is not None
        assert md.numberOfEventIndicators == 4
        # The state vector: sabb integrates (δ, v, θ_s), the element θ_s alone.
        states = [d.variable.derivative.name for d in md.derivatives]
        assert states == (STATES + ["theta_s"] if "element" not in path else ["theta_s"])


def on_grid(result, times):
    """The rows of `result` at `times`: at an event fmpy writes a row before and after it."""
    rows = [np.flatnonzero(np.abs(result["time"] - t) < 1e-12)[-1] for t in times]
    return result[rows]


def worst(me, cs, names):
    """max |ME − CS| / std(CS) per variable."""
    return {n: np.max(np.abs(me[n] - cs[n])) / np.std(cs[n]) for n in names}


@pytest.mark.parametrize(
    "what, extra",
    [
        ("stiff", {"sigma": STIFF}),
        ("light", {"sigma": LIGHT}),
        ("stiff, outer rectangular spall", {"sigma": STIFF, "spall_or_depth": 2e-5, **RECTANGULAR}),
        ("light, inner rectangular spall", {"sigma": LIGHT, "spall_ir_depth": 2e-5, **RECTANGULAR}),
    ],
)
def test_sabb_model_exchange_in_cvode_equals_its_co_simulation(fmu_path, what, extra):
    start = {**CASE, **extra}
    common = dict(stop_time=STOP, output_interval=INTERVAL, start_values=start, output=STATES)
    me = simulate_fmu(fmu_path, fmi_type="ModelExchange", solver="CVode", relative_tolerance=1e-9, **common)
    cs = simulate_fmu(fmu_path, fmi_type="CoSimulation", relative_tolerance=1e-10, **common)
    events = len(me) - len(cs)
    if "spall" in what:
        # Every edge a ball reaches is an event: a row before it and a row after.
        assert events > 0 and events % 2 == 0, f"{what}: {events} extra rows"
    else:
        assert events == 0
    me = on_grid(me, cs["time"])
    errors = worst(me, cs, STATES)
    for name, error in errors.items():
        bound = 1e-4 if name.startswith("delta") else 1e-3
        assert error <= bound, f"{what}: {name} differs by {error:.2e} of its std (bound {bound:.0e})"


class Element:
    """sabb_element.fmu as Model Exchange in a host of our own: its inputs are the journal's
    motion, its one state θ_s, its outputs the force Ft of the journal on the bearing."""

    def __init__(self, path, sigma):
        md = read_model_description(path)
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.unzipped = extract(path)
        self.fmu = FMU2Model(
            guid=md.guid,
            unzipDirectory=self.unzipped,
            modelIdentifier=md.modelExchange.modelIdentifier,
            instanceName="journal",
        )
        self.fmu.instantiate()
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.fmu.setReal([self.vr["sigma"]], [sigma])
        self.fmu.exitInitializationMode()
        self.fmu.newDiscreteStates()
        self.fmu.enterContinuousTimeMode()
        self.inputs = [self.vr[n] for n in ("delta_x", "delta_y", "delta_z", "v_x", "v_y", "v_z", "omega_s")]
        self.force = [self.vr[n] for n in ("Ft_x", "Ft_y", "Ft_z")]
        self.knowns = self.inputs[:6] + [self.vr["theta_s"]]
        self.evaluations = 0
        self.jacobians = 0

    def at(self, t, y, omega):
        self.fmu.setTime(t)
        self.fmu.setReal(self.inputs, list(y[:6]) + [omega])
        self.fmu.setContinuousStates((ctypes.c_double * 1)(y[6]), 1)

    def ft(self, t, y, omega):
        self.at(t, y, omega)
        self.evaluations += 1
        return np.array(self.fmu.getReal(self.force))

    def dft(self, t, y, omega):
        """∂Ft/∂(δ, v, θ_s), 3×7, one directional derivative per column."""
        self.at(t, y, omega)
        self.jacobians += 1
        columns = [self.fmu.getDirectionalDerivative(self.force, [k], [1.0]) for k in self.knowns]
        return np.array(columns).T

    def free(self):
        self.fmu.terminate()
        self.fmu.freeInstance()
        self.fmu.freeLibrary()
        shutil.rmtree(self.unzipped, ignore_errors=True)


def journal_on_element(element, y0, mass=2.0, g=9.81, e=CASE["e"], omega=CASE["omega_s"], load=LOAD):
    """M·q'' = F + F_u·(sin θ_s, cos θ_s, 0) + (0, M·g, 0) − Ft(q, v, θ_s), θ_s' = ω_s, with
    F_u = M·(e + |q_xy|)·ω_s² (sabb's eq. 23), integrated by Radau."""
    f_load = np.array([load["F_x"], load["F_y"] + mass * g, load["F_z"]])

    def unbalance(y):
        r = np.hypot(y[0], y[1])
        f_u = mass * (e + r) * omega**2
        return f_u, r

    def rhs(t, y):
        f_u, _ = unbalance(y)
        s, c = np.sin(y[6]), np.cos(y[6])
        a = (f_load + np.array([f_u * s, f_u * c, 0.0]) - element.ft(t, y, omega)) / mass
        return np.concatenate([y[3:6], a, [omega]])

    def jacobian(t, y):
        f_u, r = unbalance(y)
        s, c = np.sin(y[6]), np.cos(y[6])
        dfu = mass * omega**2 * np.array([y[0], y[1], 0.0]) / r if r > 0 else np.zeros(3)
        j = np.zeros((7, 7))
        j[0:3, 3:6] = np.eye(3)
        d_unbalance = np.zeros((3, 7))
        d_unbalance[0, 0:3], d_unbalance[1, 0:3] = s * dfu, c * dfu
        d_unbalance[0, 6], d_unbalance[1, 6] = f_u * c, -f_u * s
        j[3:6, :] = (d_unbalance - element.dft(t, y, omega)) / mass
        return j

    nominal = np.array([1e-6] * 3 + [1e-3] * 3 + [1.0])
    times = np.arange(0.0, STOP + 0.5 * INTERVAL, INTERVAL)
    return solve_ivp(rhs, (0.0, STOP), y0, method="Radau", t_eval=times, rtol=1e-9, atol=1e-9 * nominal, jac=jacobian)


@pytest.mark.parametrize("sigma", [STIFF, LIGHT])
def test_a_host_integrating_a_journal_on_the_element_equals_sabb(fmu_path, element_fmu_path, sigma):
    start = {**CASE, "sigma": sigma}
    outputs = STATES + ["theta_s"]
    cs = simulate_fmu(
        fmu_path, relative_tolerance=1e-10, stop_time=STOP, output_interval=INTERVAL, start_values=start, output=outputs
    )
    # The same start: sabb's static equilibrium at t = 0.
    y0 = np.array([cs[n][0] for n in outputs])
    element = Element(element_fmu_path, sigma)
    began = time.perf_counter()
    try:
        solution = journal_on_element(element, y0)
    finally:
        element.free()
    wall = time.perf_counter() - began
    assert solution.success, solution.message
    host = {n: solution.y[i] for i, n in enumerate(outputs)}
    errors = worst(host, cs, STATES)
    print(
        f"\nsigma = {sigma}: Radau {solution.nfev} f, {solution.njev} Jacobians, {solution.nlu} LU; "
        f"{element.evaluations} element evaluations, {element.jacobians} element Jacobians (7 directional "
        f"derivatives each); {wall:.2f} s wall; worst |host - sabb|/std: "
        + ", ".join(f"{n} {e:.1e}" for n, e in errors.items())
    )
    for name, error in errors.items():
        bound = 1e-4 if name.startswith("delta") else 1e-3
        assert error <= bound, f"sigma = {sigma}: {name} differs by {error:.2e} of its std (bound {bound:.0e})"
