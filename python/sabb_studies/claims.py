"""The paper's claims (its section 5), checked against a study's results."""

from __future__ import annotations

import ast
import math
import operator

import numpy as np

from . import analysis

_OPERATORS = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul, ast.Div: operator.truediv,
              ast.USub: operator.neg, ast.UAdd: operator.pos}


def _trend(values: list[float], kind: str) -> bool:
    d = np.diff(values)
    if len(d) == 0:
        return False
    if kind == "increasing":
        return bool(np.all(d > 0))
    if kind == "decreasing":
        return bool(np.all(d < 0))
    if kind == "generally_increasing":
        return bool(values[-1] > values[0] and np.mean(d > 0) >= 0.75)
    if kind == "generally_decreasing":
        return bool(values[-1] < values[0] and np.mean(d < 0) >= 0.75)
    i = int(np.argmin(values)) if kind == "first_decreases_then_increases" else int(np.argmax(values))
    if kind in ("first_decreases_then_increases", "first_increases_then_decreases"):
        return 0 < i < len(values) - 1
    raise ValueError(f"unknown trend {kind}")


def _frequency(expression: str, omega_s: float, value: float, f_or: float) -> float:
    """A line's frequency in Hz from an arithmetic expression in ws, wc (rad/s, wc from the
    run's f_or), value (the swept value) and pi: numbers, those names, + − * / and brackets.
    The expression is parsed, never executed: anything else is refused."""
    names = {"ws": omega_s, "wc": analysis.cage_ratio(f_or) * omega_s, "value": value, "pi": math.pi}

    def evaluate(node: ast.AST) -> float:
        if isinstance(node, ast.Expression):
            return evaluate(node.body)
        if isinstance(node, ast.Constant) and type(node.value) in (int, float):
            return float(node.value)
        if isinstance(node, ast.Name) and node.id in names:
            return names[node.id]
        if isinstance(node, ast.BinOp) and type(node.op) in _OPERATORS:
            return _OPERATORS[type(node.op)](evaluate(node.left), evaluate(node.right))
        if isinstance(node, ast.UnaryOp) and type(node.op) in _OPERATORS:
            return _OPERATORS[type(node.op)](evaluate(node.operand))
        raise ValueError(f"line frequency {expression!r}: only numbers, ws, wc, value, pi, + - * / and brackets")

    return evaluate(ast.parse(expression, mode="eval")) / (2.0 * math.pi)


def unbalance_speed(study, parameters: dict[str, float]) -> float:
    """The ω_s (rad/s) at which the unbalance force reaches the radial load, F_u = F_y + M·g
    (eq. 23 at q ≈ 0), with M, g and e of the run."""
    m, g, e = parameters["M"], parameters["g"], parameters["e"]
    radial = study.inputs["F_y"] + m * g
    return math.sqrt(radial / (m * e)) if e > 0 else math.inf


def evaluate(study, runs: list[dict]) -> list[dict]:
    """One verdict per (claim, regime): {'text', 'sigma', 'confirmed', 'detail'}."""
    verdicts = []
    omega_s = study.inputs["omega_s"]
    for claim in study.claims:
        for sigma in study.regimes:
            mine = [r for r in runs if r["sigma"] == sigma]
            confirmed, detail = _check(claim, mine, omega_s, study)
            verdicts.append({"text": claim["text"], "sigma": sigma, "confirmed": confirmed, "detail": detail})
    return verdicts


def _check(claim: dict, runs: list[dict], omega_s: float, study) -> tuple[bool, str]:
    kind = claim["kind"]
    if kind == "trend":
        start = claim.get("from_value", -math.inf)
        chosen = [r for r in runs if r["value"] >= start]
        results, parts = [], []
        for metric in claim["metrics"]:
            series = [r["metrics"][metric] for r in chosen]
            ok = _trend(series, claim["trend"])
            results.append(ok)
            parts.append(f"{metric}: " + ", ".join(f"{v:.4g}" for v in series) + (" ✓" if ok else " ✗"))
        return all(results), "; ".join(parts)
    if kind == "lines":
        present = claim.get("present", True)
        axes = claim["axes"]
        each = claim.get("axes_each", False)
        results, parts = [], []
        for value in claim["at_values"]:
            run = next(r for r in runs if math.isclose(r["value"], value, rel_tol=1e-9, abs_tol=1e-15))
            freq = run["spectra"]["freq"]
            for expression in claim["frequencies"]:
                hz = _frequency(expression, omega_s, value, run["parameters"]["f_or"])
                seen = [ax for ax in axes if analysis.has_line(freq, run["spectra"][f"a_{ax}"], hz)]
                ok = (len(seen) == len(axes) if each else bool(seen)) if present else not seen
                results.append(ok)
                where = ",".join(seen) if seen else "none"
                parts.append(f"{study.sweep}={value:g}: {hz:.1f} Hz in {where}" + (" ✓" if ok else " ✗"))
        return all(results), "; ".join(parts)
    if kind == "line_growth":
        amplitudes = []
        for r in runs:
            hz = _frequency(claim["frequency"], omega_s, r["value"], r["parameters"]["f_or"])
            freq, amp = r["spectra"]["freq"], r["spectra"][f"a_{claim['axis']}"]
            i = int(round(hz / (freq[1] - freq[0])))
            amplitudes.append(float(amp[i - 1 : i + 2].max()))
        ok = _trend(amplitudes, "increasing")
        return ok, f"amplitude at the line in a_{claim['axis']}: " + ", ".join(f"{a:.3g}" for a in amplitudes) + " m/s²"
    if kind == "start_resonance":
        run = runs[0]
        full = run["full"]
        t, a_z = full["time"], full["a_z"]
        omega = np.minimum(study.omega_rate * t, study.inputs["omega_s"])
        width = max(int(0.05 / (t[1] - t[0])), 1)
        rms = np.sqrt(np.convolve((a_z - np.mean(a_z)) ** 2, np.ones(width) / width, mode="same"))
        ramp = t <= study.inputs["omega_s"] / study.omega_rate
        omega_peak = float(omega[ramp][np.argmax(rms[ramp])])
        omega_star = unbalance_speed(study, run["parameters"])
        ok = abs(omega_peak - omega_star) <= 0.2 * omega_star
        return ok, (f"a_z RMS (50 ms windows) peaks at ω_s = {omega_peak:.1f} rad/s during the ramp; "
                    f"F_u = F_y + M g at ω_s = {omega_star:.1f} rad/s")
    raise ValueError(f"unknown claim kind {kind}")
