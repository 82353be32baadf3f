"""The claim vocabulary: lines are declared as sums of the run's base lines, never
executed; the trends mean what their names say; the rotor's parameters come from the run."""

import math
import re
import tomllib

import numpy as np
import pytest

from sabb_studies import STUDIES, analysis, claims

TABLE_2 = {"N_b": 11, "f_or": 2.965, "N_irw": 11, "N_orw": 0}


def test_lines_are_sums_of_the_runs_base_lines():
    # docs/model.md §10: (ω_s − ω_c)·N_irw at N_irw = 11 is 52.6 Hz, ω_c·N_b is 34.9 Hz.
    bases = analysis.base_frequencies(50.0, TABLE_2)
    assert analysis.line_frequency({"inner_pass": 1}, bases) == pytest.approx(52.645, abs=1e-3)
    assert analysis.line_frequency({"ball_pass": 1, "shaft": -1}, bases) == pytest.approx(34.890 - 7.958, abs=1e-3)
    assert analysis.line_frequency({"ball_pass": 2}, bases) == pytest.approx(2 * 34.890, abs=2e-3)
    # A study that changes f_or or N_b moves its lines: nothing is hard-coded.
    other = analysis.base_frequencies(50.0, TABLE_2 | {"f_or": 3.5, "N_b": 13})
    assert other["ball_pass"] != bases["ball_pass"] and other["shaft"] == bases["shaft"]


@pytest.mark.parametrize("line", [{"__import__": 1}, {"ws": 1}, {"shaft": 1, "os.system": 2}])
def test_anything_but_a_base_line_is_refused(line):
    with pytest.raises(ValueError, match="unknown base"):
        analysis.line_frequency(line, analysis.base_frequencies(50.0, TABLE_2))


@pytest.mark.parametrize("values, trend, holds", [
    ([1, 2, 3], "increasing", True), ([1, 3, 2], "increasing", False),
    ([1, 3, 2, 4, 5], "generally_increasing", True), ([1, 3, 2, 1.5, 5], "generally_increasing", False),
    ([1, 3, 2], "first_increases_then_decreases", True), ([3, 2, 1], "first_increases_then_decreases", False),
    # Fig. 6b's v_z (stiff, µm/s): a rise, a fall, and a rise again 2.5x is not "increases,
    # then decreases"; δ_z's small last uptick is.
    ([18.6, 65.6, 29.0, 10.4, 14.0, 26.2], "first_increases_then_decreases", False),
    ([0.367, 1.2, 0.527, 0.196, 0.098, 0.121], "first_increases_then_decreases", True),
    ([1, 3, 1, 2, 0.5], "first_increases_then_decreases", False),
    ([3, 1, 2, 1, 2.5], "first_decreases_then_increases", False),
    ([3, 1, 2], "first_decreases_then_increases", True), ([1, 2, 3], "first_decreases_then_increases", False),
    ([1, 3, 2, 2.5, 4], "rises_falls_rises", True), ([1, 3, 2, 1], "rises_falls_rises", False),
    ([1, 3, 2, 1, 1.5], "rises_falls_rises", False),
    ([1, 2, 3, 4], "rises_falls_rises", False),
    ([10, 5, 4, 3.8], "flattening", True), ([10, 9, 8, 1], "flattening", False),
    ([1, float("nan"), 3], "increasing", False),
])
def test_trends_mean_what_they_say(values, trend, holds):
    assert claims.trend_holds(values, trend) is holds


def test_an_unknown_trend_is_refused():
    with pytest.raises(ValueError, match="unknown trend"):
        claims.trend_holds([1, 2], "wobbly")


def test_the_unbalance_speed_uses_the_runs_mass_gravity_and_eccentricity():
    p = {"M": 2.0, "g": 9.81, "e": 0.02}
    inputs = {"F_y": 200.0}
    assert claims.unbalance_speed(inputs, p) == pytest.approx(math.sqrt((200 + 2 * 9.81) / (2 * 0.02)))
    assert claims.unbalance_speed(inputs, p | {"M": 4.0}) < claims.unbalance_speed(inputs, p)
    assert claims.unbalance_speed(inputs, p | {"e": 0.0}) == math.inf


def test_the_detector_finds_a_line_and_rarely_noise():
    # A 40 Hz line 20 times the noise in white noise: found at 40 Hz, and on the noise
    # alone the false-alarm rate is below 1 % (Rayleigh amplitudes: P(A > 6 median) ≈ 1e-11
    # per bin, so nearly every alarm here would be a bug).
    rng = np.random.default_rng(3)
    dt, n = 1e-3, 4000
    t = np.arange(n) * dt
    noise = rng.normal(size=n)
    freq, amp = analysis.amplitude_spectrum(noise + 0.5 * np.sin(2 * np.pi * 40.0 * t), dt)
    assert analysis.has_line(freq, amp, 40.0)
    assert not analysis.has_line(freq, amp, 43.0)
    freq, amp = analysis.amplitude_spectrum(noise, dt)
    bases = analysis.base_frequencies(50.0, TABLE_2)
    rate = analysis.false_alarm_rate([(freq, amp, bases)], 5.0, 150.0, trials=2000)
    assert rate["rate"] < 0.01 and rate["tested"] > 500


class _Regime:
    tag = "stiff"


class _Sweep:
    sweep = "N_b"
    inputs = {"omega_s": 50.0, "F_y": 2000.0}
    regimes = [_Regime]


def _runs(metric: str, values: dict[float, float], **extra) -> list[dict]:
    p = {"M": 2.0, "e": 0.02, "g": 9.81, "N_b": 11, "f_or": 2.965}
    return [{"regime": "stiff", "value": v, "parameters": p, "metrics": {metric: x, **extra}} for v, x in values.items()]


def _verdict(claim: dict, runs: list[dict]) -> bool | None:
    return claims.check(claim, runs, _Sweep, "stiff", {})[0]


def test_comparisons_odd_even_and_flattening_can_fail():
    odd_low = _runs("rms_a", {12: 1.0, 13: 0.8, 14: 0.9, 15: 0.7, 16: 0.8})
    assert _verdict({"kind": "odd_even", "metric": "rms_a"}, odd_low) is True
    odd_high = _runs("rms_a", {12: 1.0, 13: 1.2, 14: 0.9, 15: 0.95, 16: 0.8})
    assert _verdict({"kind": "odd_even", "metric": "rms_a"}, odd_high) is False
    claim = {"kind": "compare", "metric": "rms_a", "smaller_at": 15, "larger_at": 16}
    assert _verdict(claim, odd_low) is True and _verdict(claim, odd_high) is False


def test_the_peak_at_the_unbalance_force_is_where_f_u_is():
    # F_u = M e ω_s² = 2 · 0.02 · 2500 = 100 N.
    claim = {"kind": "peak_at_unbalance", "metric": "rms_delta_z"}
    assert _verdict(claim, _runs("rms_delta_z", {0: 1.0, 100: 3.0, 500: 2.0})) is True
    assert _verdict(claim, _runs("rms_delta_z", {0: 1.0, 100: 2.0, 500: 3.0})) is False


def test_row_unloading_needs_a_row_to_unload_and_the_peak_there():
    def runs(rows, values):
        return [{"regime": "stiff", "value": v, "parameters": {}, "metrics": {"rms_delta": x, "n_loaded_1": n, "n_loaded_2": 6.0}}
                for v, n, x in zip((50, 350, 700, 1050), rows, values)]

    claim = {"kind": "row_unloading", "metric": "rms_delta"}
    assert _verdict(claim, runs([5, 4, 2, 0], [1, 2, 3, 1])) is True
    assert _verdict(claim, runs([5, 4, 2, 0], [3, 2, 1, 0.5])) is False
    assert _verdict(claim, runs([5, 5, 5, 5], [1, 2, 3, 1])) is False


def test_dominance_is_the_largest_peak_and_names_its_line():
    dt, n = 2e-4, 20000
    t = np.arange(n) * dt
    bases = analysis.base_frequencies(50.0, TABLE_2)
    signal_ = 1.0 * np.sin(2 * np.pi * bases["inner_pass"] * t) + 0.3 * np.sin(2 * np.pi * bases["ball_pass"] * t)
    freq, amp = analysis.amplitude_spectrum(signal_, dt)
    run = {"regime": "stiff", "value": 11, "parameters": TABLE_2, "metrics": {}, "spectra": {"freq": freq, "a_z": amp}}
    on_top = {"kind": "dominant", "at_values": [11], "axes": ["z"], "line": {"inner_pass": 1}, "band": [5.0, 150.0]}
    assert _verdict(on_top, [run]) is True
    assert _verdict(on_top | {"line": {"ball_pass": 1}}, [run]) is False


# The paper's symbols for displacement, velocity and acceleration, and the metric families
# that measure them: q, q̇ (q + U+0307) and q̈ (q + U+0308).
QUANTITIES = {
    "displacement": (re.compile(r"(?<![A-Za-z_])q(?![A-Za-z_\u0307\u0308])"), ("rms_delta", "peak_delta")),
    "velocity": (re.compile("q\u0307"), ("rms_v", "peak_v")),
    "acceleration": (re.compile("q\u0308"), ("rms_a", "peak_a", "mean_abs_a")),
}


def test_a_row_checks_every_quantity_it_names_and_no_other():
    """Issue 32, §2: 'q, q̇ and q̈ grow more slowly' was judged on q̈ alone. A row whose paper
    text names q, q̇ or q̈ checks each of them, and no quantity it does not name."""
    rows = 0
    for path in sorted(STUDIES.glob("*.toml")):
        for claim in tomllib.loads(path.read_text())["claim"]:
            metrics = claims.checked_metrics(claim)
            named = {q for q, (symbol, _) in QUANTITIES.items() if symbol.search(claim["paper"])}
            if not named:
                continue
            rows += 1
            checked = {q for q, (_, families) in QUANTITIES.items() if any(m.startswith(families) for m in metrics)}
            assert checked == named, f"{path.name}, {claim['figure']}: names {sorted(named)}, checks {metrics}"
    assert rows >= 7, rows


def test_a_comparison_decides_on_its_metrics_and_only_shows_the_others():
    """Issue 32, §2, Fig. 13d–e: the verdict rests on the metrics the row names (all of them);
    the other candidates are printed beside it, marked as not deciding."""
    from types import SimpleNamespace

    study = SimpleNamespace(sweep="N_b", inputs={"omega_s": 50.0})
    values = {15: {"a": 1.0, "b": 2.0, "c": 3.0}, 16: {"a": 2.0, "b": 3.0, "c": 1.0}}
    runs = [{"value": v, "metrics": m} for v, m in values.items()]
    claim = {"kind": "compare", "smaller_at": 15, "larger_at": 16, "metrics": ["a", "b"], "shown": ["c"],
             "basis": "why"}
    ok, detail = claims.check(claim, runs, study, "stiff", {})
    assert ok is True and "verdict on a, b (why)" in detail and "shown, not deciding: c" in detail
    assert claims.check(claim | {"metrics": ["a", "c"]}, runs, study, "stiff", {})[0] is False
    # The paper's "average accelerations": Fig. 13d and 13e decide on the mean |a| of every axis.
    rows = [c for c in tomllib.loads((STUDIES / "09_balls.toml").read_text())["claim"]
            if c["kind"] in ("compare", "odd_even")]
    assert len(rows) == 2
    for c in rows:
        assert claims.checked_metrics(c) == ["mean_abs_a_x", "mean_abs_a_y", "mean_abs_a_z"] and c["basis"]
        assert "rms_a" in c["shown"]
