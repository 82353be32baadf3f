"""The paper's claims (its section 4), checked against a study's results.

A claim is data in a study file: its section, figure and words, and a check from a small
declarative vocabulary (``kind``). Nothing in a study file is executed. Line frequencies
are sums of whole multiples of the base lines of :data:`analysis.BASES`, each computed
from the run's own parameters.

kinds:
  trend         metrics [+ trend] or checks = [{metric, trend}], optional from_value/to_value
  lines         lines, at_values, axes, present (default true), axes_each
  dominant      line, at_values, axes, band = [low, high] Hz: the largest peak is the line
  line_growth   line, axis [, trend]: the line's amplitude grows along the sweep
  compare       metric, smaller_at, larger_at
  peak_at_unbalance  metric: largest at the swept load nearest F_u = M·e·ω_s²
  near          metric, reference, within: |metric/reference − 1| ≤ within at every value
  odd_even      metric: every odd value below the mean of its even neighbours
  slower_than   metric or metrics, study: each grows less (last/first) than in that study
  row_unloading metric: a row unloads along the sweep, and the metric peaks there
  start_trend   checks = [{series, trend}]: windowed RMS against ω_s during the run-up
  start_resonance  the z vibration of the run-up peaks where F_u = F_y + M g
  not_checked   why
"""

from __future__ import annotations

import math

import numpy as np

from . import analysis

TRENDS = ("increasing", "decreasing", "generally_increasing", "generally_decreasing", "first_increases_then_decreases",
          "first_decreases_then_increases", "rises_falls_rises", "flattening")


def trend_holds(values: list[float], kind: str) -> bool:
    """Whether ``values`` follow ``kind`` (one of :data:`TRENDS`): strictly for increasing
    and decreasing; 'generally' when the end is past the start and at least 3 in 4 steps
    go that way; a rise-then-fall (fall-then-rise) when the extreme is inside the sweep
    and the values go that way on each side of it, at least 3 in 4 steps (so that a
    rise–fall–rise is not one); rises_falls_rises when a maximum is followed by a lower
    minimum at least two values before the end, and the end rises above it again; flattening when generally decreasing and the
    last half of the steps falls by less than half as much as the first half."""
    v = np.asarray(values, dtype=float)
    d = np.diff(v)
    if len(d) == 0 or not np.all(np.isfinite(v)):
        return False
    if kind == "increasing":
        return bool(np.all(d > 0))
    if kind == "decreasing":
        return bool(np.all(d < 0))
    if kind == "generally_increasing":
        return bool(v[-1] > v[0] and np.mean(d > 0) >= 0.75)
    if kind == "generally_decreasing":
        return bool(v[-1] < v[0] and np.mean(d < 0) >= 0.75)
    if kind == "first_increases_then_decreases":
        i = int(np.argmax(v))
        return bool(0 < i < len(v) - 1 and np.mean(d[:i] > 0) >= 0.75 and np.mean(d[i:] < 0) >= 0.75)
    if kind == "first_decreases_then_increases":
        i = int(np.argmin(v))
        return bool(0 < i < len(v) - 1 and np.mean(d[:i] < 0) >= 0.75 and np.mean(d[i:] > 0) >= 0.75)
    if kind == "rises_falls_rises":
        if len(v) < 4:
            return False
        i = 1 + int(np.argmax(v[1:-2]))
        j = i + 1 + int(np.argmin(v[i + 1 :]))
        return bool(v[i] > v[0] and j <= len(v) - 3 and v[j] < v[i] and v[-1] > v[j])
    if kind == "flattening":
        half = len(d) // 2
        return bool(trend_holds(values, "generally_decreasing") and abs(d[half:].sum()) < 0.5 * abs(d[:half].sum()))
    raise ValueError(f"unknown trend {kind!r}; the trends are {', '.join(TRENDS)}")


def display_unit(name: str) -> tuple[float, str]:
    """How a metric or series is printed: scale and unit (µm, mm/s, m/s², Hz, N)."""
    if "delta" in name:
        return 1e6, "µm"
    if name.startswith(("rms_v", "peak_v", "v_")):
        return 1e3, "mm/s"
    if name.startswith(("rms_a", "peak_a", "mean_abs_a", "a_")):
        return 1.0, "m/s²"
    if name.startswith(("f_n", "f_peak")):
        return 1.0, "Hz"
    if name.startswith(("Fb_", "Q_max")):
        return 1.0, "N"
    return 1.0, ""


def _values(name: str, values, digits: int = 3) -> str:
    """'name (unit): v1, v2, …' in the unit of :func:`display_unit`."""
    scale, unit = display_unit(name)
    return f"{name}" + (f" ({unit})" if unit else "") + ": " + ", ".join(f"{v * scale:.{digits}g}" for v in values)


def _value(name: str, value: float) -> str:
    scale, unit = display_unit(name)
    return f"{value * scale:.3g}" + (f" {unit}" if unit else "")


def unbalance_speed(inputs: dict[str, float], parameters: dict[str, float]) -> float:
    """The ω_s (rad/s) at which the unbalance force reaches the radial load, F_u = F_y + M·g
    (eq. 23 at q ≈ 0), with M, g and e of the run."""
    m, g, e = parameters["M"], parameters["g"], parameters["e"]
    radial = inputs["F_y"] + m * g
    return math.sqrt(radial / (m * e)) if e > 0 else math.inf


def run_up(study, run: dict, series: str, windows: int = 20) -> tuple[np.ndarray, np.ndarray]:
    """ω_s at the centre of each of ``windows`` equal windows of the run-up, and the RMS of
    ``series`` about its own mean in each: how the vibration grows with the speed."""
    full = run["full"]
    t = full["time"]
    t_ramp = (study.inputs["omega_s"] - 0.0) / study.omega_rate
    edges = np.linspace(0.0, t_ramp, windows + 1)
    omega, rms = [], []
    for lo, hi in zip(edges[:-1], edges[1:]):
        keep = (t >= lo) & (t < hi)
        x = full[series][keep]
        omega.append(study.omega_rate * 0.5 * (lo + hi))
        rms.append(float(np.sqrt(np.mean((x - x.mean()) ** 2))) if x.size else float("nan"))
    return np.array(omega), np.array(rms)


def evaluate(study, runs: list[dict], others: dict[str, list[dict]] | None = None) -> list[dict]:
    """One verdict per (claim, regime): {'claim', 'regime', 'verdict' (True, False or None
    for not checked), 'detail'}. ``others``: the runs of the other studies, by name."""
    verdicts = []
    for claim in study.claims:
        judged = claim.get("regimes")
        for regime in study.regimes:
            if judged is not None and regime.tag not in judged:
                continue
            mine = [r for r in runs if r["regime"] == regime.tag]
            verdict, detail = check(claim, mine, study, regime.tag, others or {})
            verdicts.append({"claim": claim, "regime": regime.tag, "verdict": verdict, "detail": detail})
    return verdicts


def _run_at(runs: list[dict], value: float) -> dict:
    for r in runs:
        if math.isclose(r["value"], value, rel_tol=1e-9, abs_tol=1e-15):
            return r
    raise ValueError(f"no run at {value:g}; the values are {[r['value'] for r in runs]}")


def _line(claim: dict, run: dict, study) -> float:
    return analysis.line_frequency(claim["line"], analysis.base_frequencies(study.inputs["omega_s"], run["parameters"]))


def _mark(ok: bool) -> str:
    return " ✓" if ok else " ✗"


def _decided_by(claim: dict, one) -> tuple[bool | None, str]:
    """The verdict of ``one(metric)`` on every metric of the claim (all must hold), and
    beside it, not deciding, each of its ``shown`` metrics: which one the paper means is not
    always clear, so every candidate is printed and the row says which decides and why."""
    decided = [one(m) for m in checked_metrics(claim)]
    verdicts = [ok for ok, _ in decided]
    verdict = None if any(v is None for v in verdicts) else all(verdicts)
    text = "; ".join(t for _, t in decided)
    if claim.get("basis"):
        text = f"verdict on {', '.join(checked_metrics(claim))} ({claim['basis']}): {text}"
    shown = [one(m)[1] for m in claim.get("shown", [])]
    if shown:
        text += " — shown, not deciding: " + "; ".join(shown)
    return verdict, text


def checked_metrics(claim: dict) -> list[str]:
    """The metrics a claim's verdict rests on: its `checks`, `metrics` or `metric`."""
    if "checks" in claim:
        return [c["metric"] for c in claim["checks"] if "metric" in c]
    if "metrics" in claim:
        return list(claim["metrics"])
    return [claim["metric"]] if "metric" in claim else []


def check(claim: dict, runs: list[dict], study, regime: str, others: dict[str, list[dict]]) -> tuple[bool | None, str]:
    kind = claim["kind"]
    omega_s = study.inputs["omega_s"]
    if kind == "not_checked":
        return None, claim["why"]
    if kind == "trend":
        lo, hi = claim.get("from_value", -math.inf), claim.get("to_value", math.inf)
        chosen = [r for r in runs if lo <= r["value"] <= hi]
        checks = claim.get("checks") or [{"metric": m, "trend": claim["trend"]} for m in claim["metrics"]]
        results, parts = [], []
        for c in checks:
            series = [r["metrics"][c["metric"]] for r in chosen]
            ok = trend_holds(series, c["trend"])
            results.append(ok)
            # The paper's figures may plot peaks rather than RMS: the peak's verdict beside it.
            other = c["metric"].replace("rms_", "peak_", 1)
            alternative = ""
            if other != c["metric"] and other in chosen[0]["metrics"]:
                alternative = " (peak:" + _mark(trend_holds([r["metrics"][other] for r in chosen], c["trend"])) + ")"
            parts.append(_values(c["metric"], series).replace(": ", f", {c['trend'].replace('_', ' ')}: ", 1)
                         + _mark(ok) + alternative)
        return all(results), "; ".join(parts)
    if kind == "lines":
        present, axes, each = claim.get("present", True), claim["axes"], claim.get("axes_each", False)
        results, parts = [], []
        for value in claim["at_values"]:
            run = _run_at(runs, value)
            bases = analysis.base_frequencies(omega_s, run["parameters"])
            freq = run["spectra"]["freq"]
            for line in claim["lines"]:
                hz = analysis.line_frequency(line, bases)
                seen = [ax for ax in axes if analysis.has_line(freq, run["spectra"][f"a_{ax}"], hz)]
                ok = (len(seen) == len(axes) if each else bool(seen)) if present else not seen
                results.append(ok)
                parts.append(f"{study.sweep}={value:g}: {analysis.line_name(line)} = {hz:.1f} Hz in "
                             + (",".join(seen) or "none") + _mark(ok))
        return all(results), "; ".join(parts)
    if kind == "dominant":
        low, high = claim["band"]
        results, parts = [], []
        for value in claim["at_values"]:
            run = _run_at(runs, value)
            hz = _line(claim, run, study)
            freq = run["spectra"]["freq"]
            df = freq[1] - freq[0]
            for ax in claim["axes"]:
                amp = run["spectra"][f"a_{ax}"]
                top = analysis.dominant_peak(freq, amp, low, high)
                ok = abs(top - hz) <= 2 * df
                results.append(ok)
                present = "present" if analysis.has_line(freq, amp, hz) else "absent"
                parts.append(f"{study.sweep}={value:g}, a_{ax}: largest peak in {low:g}–{high:g} Hz at {top:.1f} Hz; "
                             f"{analysis.line_name(claim['line'])} = {hz:.1f} Hz ({present})" + _mark(ok))
        return all(results), "; ".join(parts)
    if kind == "line_growth":
        amplitudes = []
        for r in runs:
            hz = _line(claim, r, study)
            freq, amp = r["spectra"]["freq"], r["spectra"][f"a_{claim['axis']}"]
            i = int(round(hz / (freq[1] - freq[0])))
            amplitudes.append(float(amp[max(i - 1, 0) : i + 2].max()))
        ok = trend_holds(amplitudes, claim.get("trend", "increasing"))
        return ok, f"amplitude at {analysis.line_name(claim['line'])} in a_{claim['axis']}: " + ", ".join(
            f"{a:.3g}" for a in amplitudes) + " m/s²" + _mark(ok)
    if kind == "compare":
        def one(m):
            small = _run_at(runs, claim["smaller_at"])["metrics"][m]
            large = _run_at(runs, claim["larger_at"])["metrics"][m]
            ok = small < large
            return ok, (f"{m}: {_value(m, small)} at {study.sweep} = {claim['smaller_at']:g}, {_value(m, large)} at "
                        f"{claim['larger_at']:g}" + _mark(ok))
        return _decided_by(claim, one)
    if kind == "peak_at_unbalance":
        m = claim["metric"]
        p = runs[0]["parameters"]
        f_u = p["M"] * p["e"] * omega_s**2
        nearest = min(runs, key=lambda r: abs(r["value"] - f_u))
        top = max(runs, key=lambda r: r["metrics"][m])
        ok = top is nearest
        return ok, (f"F_u = M·e·ω_s² = {f_u:.4g} N; the largest {m} ({_value(m, top['metrics'][m])}) at {study.sweep} = "
                    f"{top['value']:g}; " + ", ".join(f"{r['value']:g}: {_value(m, r['metrics'][m])}" for r in runs) + _mark(ok))
    if kind == "near":
        m, ref, within = claim["metric"], claim["reference"], claim["within"]
        ratios = [r["metrics"][m] / r["metrics"][ref] for r in runs]
        ok = all(abs(x - 1.0) <= within for x in ratios)
        return ok, f"{m}/{ref}: " + ", ".join(f"{x:.3f}" for x in ratios) + f" (within {within:g} of 1 needed)" + _mark(ok)
    if kind == "odd_even":
        def one(m):
            by_value = {r["value"]: r["metrics"][m] for r in runs}
            results, parts = [], []
            for v, x in sorted(by_value.items()):
                if v % 2 == 1 and v - 1 in by_value and v + 1 in by_value:
                    neighbours = 0.5 * (by_value[v - 1] + by_value[v + 1])
                    ok = x < neighbours
                    results.append(ok)
                    parts.append(f"{v:g}: {_value(m, x)} vs {_value(m, neighbours)}" + _mark(ok))
            return (all(results) if results else None), f"{m}, odd N against the mean of its even neighbours: " + "; ".join(parts)
        return _decided_by(claim, one)
    if kind == "slower_than":
        other = [r for r in others.get(claim["study"], []) if r["regime"] == regime]
        if not other:
            return None, f"study {claim['study']} was not run in this regime"
        # Every quantity the row names: it holds where each grows more slowly.
        results, parts = [], []
        for m in checked_metrics(claim):
            growth = runs[-1]["metrics"][m] / runs[0]["metrics"][m]
            reference = other[-1]["metrics"][m] / other[0]["metrics"][m]
            ok = growth < reference
            results.append(ok)
            parts.append(f"{m} grows ×{growth:.3g} over the sweep, ×{reference:.3g} in {claim['study']}" + _mark(ok))
        return all(results), "; ".join(parts)
    if kind == "row_unloading":
        m = claim["metric"]
        rows = [min(r["metrics"]["n_loaded_1"], r["metrics"]["n_loaded_2"]) for r in runs]
        values = [r["metrics"][m] for r in runs]
        unloaded = [i for i, n in enumerate(rows) if n < 0.5]
        peak = int(np.argmax(values))
        text = "fewer loaded balls of a row: " + ", ".join(f"{n:.2g}" for n in rows) + "; " + _values(m, values)
        if not unloaded:
            return False, "no row unloads in the sweep; " + text + " ✗"
        first = unloaded[0]
        ok = peak in (first - 1, first)
        return ok, f"a row unloads from {study.sweep} = {runs[first]['value']:g}; the largest {m} at {runs[peak]['value']:g}; " + text + _mark(ok)
    if kind == "start_trend":
        run = runs[0]
        results, parts = [], []
        for c in claim["checks"]:
            omega, rms = run_up(study, run, c["series"])
            ok = trend_holds(list(rms), c["trend"])
            results.append(ok)
            parts.append(_values(c["series"], rms[::2], 2).replace(": ", f", {c['trend'].replace('_', ' ')}: ", 1) + _mark(ok))
        return all(results), f"RMS in {len(omega)} windows of the run-up (every second shown); " + "; ".join(parts)
    if kind == "start_resonance":
        run = runs[0]
        omega, rms = run_up(study, run, "a_z", windows=40)
        omega_peak = float(omega[np.argmax(rms)])
        omega_star = unbalance_speed(study.inputs, run["parameters"])
        ok = abs(omega_peak - omega_star) <= 0.2 * omega_star
        return ok, (f"a_z RMS (40 windows of the run-up) peaks at ω_s = {omega_peak:.1f} rad/s; "
                    f"F_u = F_y + M g at ω_s = {omega_star:.1f} rad/s (within 20 % needed)" + _mark(ok))
    raise ValueError(f"unknown claim kind {kind!r}")
