"""Spectra, characteristic frequencies (docs/model.md §10), a line detector and the metrics
of a run. Every frequency comes from the run's own parameters (N_b, f_or, N_irw, N_orw)."""

from __future__ import annotations

import math

import numpy as np
from scipy import signal

AXES = ("x", "y", "z")

#: The base frequencies a line is built from (docs/model.md §10), by name.
BASES = ("shaft", "cage", "ball_pass", "inner_wave", "inner_pass", "outer_wave", "outer_pass")


def cage_ratio(f_or: float) -> float:
    """ω_c/ω_s = (r_or − D_b)/(2 r_or − D_b) (eq. 1)."""
    return (f_or - 1.0) / (2.0 * f_or - 1.0)


def base_frequencies(omega_s: float, parameters: dict[str, float]) -> dict[str, float]:
    """The base lines in Hz for a run at ω_s (rad/s) with ``parameters`` (N_b, f_or, N_irw,
    N_orw): shaft ω_s, cage ω_c, ball pass ω_c·N_b, inner wave ω_s·N_irw, inner wave
    passage (ω_s − ω_c)·N_irw, outer wave ω_s·N_orw (the line a rotating outer race would
    give) and outer wave passage ω_c·N_orw."""
    ws = omega_s
    wc = cage_ratio(parameters["f_or"]) * ws
    hz = 1.0 / (2.0 * math.pi)
    n_irw, n_orw = parameters.get("N_irw", 0.0), parameters.get("N_orw", 0.0)
    return {"shaft": ws * hz, "cage": wc * hz, "ball_pass": wc * parameters["N_b"] * hz,
            "inner_wave": ws * n_irw * hz, "inner_pass": (ws - wc) * n_irw * hz,
            "outer_wave": ws * n_orw * hz, "outer_pass": wc * n_orw * hz}


def line_frequency(line: dict[str, float], bases: dict[str, float]) -> float:
    """A line as a sum of whole multiples of base lines, e.g. {ball_pass = 1, shaft = -1}."""
    unknown = set(line) - set(BASES)
    if unknown:
        raise ValueError(f"line {line}: unknown base {sorted(unknown)}; the bases are {', '.join(BASES)}")
    return float(sum(k * bases[name] for name, k in line.items()))


def line_name(line: dict[str, float]) -> str:
    symbol = {"shaft": "ω_s", "cage": "ω_c", "ball_pass": "ω_cN_b", "inner_wave": "ω_sN_irw",
              "inner_pass": "(ω_s−ω_c)N_irw", "outer_wave": "ω_sN_orw",
              "outer_pass": "ω_cN_orw"}
    terms = []
    for name, k in line.items():
        k = float(k)
        sign = "−" if k < 0 else "+"
        mag = "" if abs(k) == 1 else f"{abs(k):g}·"
        terms.append(f"{sign}{mag}{symbol[name]}")
    text = "".join(terms)
    return text[1:] if text.startswith("+") else text


#: The wave lines a combination may hold, where the run has waviness.
WAVES = ("inner_wave", "inner_pass", "outer_pass")


def combinations(bases: dict[str, float], orders: int = 3, wave_multiples=(-2, -1, 1, 2)):
    """Every line j·(a wave line) + k·ω_cN_b + m·ω_s, |k|, |m| ≤ ``orders``, j in
    ``wave_multiples`` for each wave line of the run (or none): yields (line, frequency in
    Hz, order |j| + |k| + |m|), wave outermost, then k, then m."""
    waves = [None] + [(w, j) for w in WAVES if bases[w] for j in wave_multiples]
    for wave in waves:
        for k in range(-orders, orders + 1):
            for m in range(-orders, orders + 1):
                line = {n: c for n, c in (("ball_pass", k), ("shaft", m), *([wave] if wave else [])) if c}
                if line:
                    yield line, line_frequency(line, bases), abs(k) + abs(m) + (abs(wave[1]) if wave else 0)


def combination_grid(bases: dict[str, float], f_max: float, orders: int = 3) -> np.ndarray:
    """The frequencies of :func:`combinations` in (0, f_max]: where a low-order line of this
    model may stand."""
    out = {round(hz, 9) for _, hz, _ in combinations(bases, orders)}
    return np.array(sorted(f for f in out if 0.0 < f <= f_max))


def amplitude_spectrum(signal_: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """One-sided amplitude spectrum with a Hann window (amplitude-corrected)."""
    n = len(signal_)
    window = np.hanning(n)
    x = (signal_ - signal_.mean()) * window
    spectrum = np.abs(np.fft.rfft(x)) * 2.0 / window.sum()
    return np.fft.rfftfreq(n, dt), spectrum


def psd_db(amp: np.ndarray, df: float) -> np.ndarray:
    """The amplitude spectrum as a power spectral density in dB re 1 (m/s²)²/Hz. A Hann
    window's equivalent noise bandwidth is 1.5 bins."""
    return 10.0 * np.log10(np.maximum(amp**2 / 2.0 / (1.5 * df), 1e-300))


#: How far above its surroundings a line must stand (amplitude ratio), and how close to
#: the line's frequency its interpolated peak must be (in bins). These spectra are dense:
#: within every 8 Hz there stand lines of this model's many combinations, so a detector
#: that accepted any peak within a bin of the frequency would confirm a random frequency
#: 14 % of the time. The frequency test is what keeps the false-alarm rate, measured on
#: the report's own spectra by :func:`false_alarm_rate` and printed in the report, at or
#: below 1 %.
LINE_PROMINENCE = 6.0
LINE_TOLERANCE = 0.1


def peak_offset(amp: np.ndarray, i: int) -> float:
    """Where between bins the peak at bin i lies: the vertex of the parabola through the
    log amplitudes of bins i − 1, i, i + 1 (for a Hann window, a few hundredths of a bin
    from the tone's frequency)."""
    a, b, c = np.log(np.maximum(amp[i - 1 : i + 2], 1e-300))
    denominator = a - 2.0 * b + c
    return 0.0 if denominator == 0.0 else float(0.5 * (a - c) / denominator)


def has_line(freq: np.ndarray, amp: np.ndarray, hz: float, prominence: float = LINE_PROMINENCE,
             tolerance: float = LINE_TOLERANCE) -> bool:
    """A local maximum whose interpolated frequency is within ``tolerance`` bins of ``hz``
    and which stands ``prominence``× above the median of the spectrum within ±5 Hz of it
    (its own ±3 bins left out)."""
    df = freq[1] - freq[0]
    c = int(round(hz / df))
    if c < 2 or c > len(amp) - 3:
        return False
    k = max(int(5.0 / df), 6)
    around = np.r_[amp[max(c - k, 1) : c - 3], amp[c + 4 : min(c + k, len(amp) - 1) + 1]]
    background = np.median(around)
    for i in range(c - 1, c + 2):
        if amp[i] > amp[i - 1] and amp[i] >= amp[i + 1] and amp[i] >= prominence * background:
            if abs(i + peak_offset(amp, i) - hz / df) <= tolerance:
                return True
    return False


def false_alarm_rate(spectra: list[tuple[np.ndarray, np.ndarray, dict[str, float]]], f_low: float, f_high: float,
                     trials: int = 200, seed: int = 1, prominence: float = LINE_PROMINENCE,
                     tolerance: float = LINE_TOLERANCE) -> dict[str, float]:
    """How often :func:`has_line` finds a line where none can be. For each (freq, amp,
    bases) spectrum, ``trials`` frequencies drawn uniformly in [f_low, f_high] Hz, those
    within 3 bins of :func:`combination_grid` left out; also the rate at uniform
    frequencies with none left out, and the detection rate on the grid itself."""
    rng = np.random.default_rng(seed)
    false, tested, uniform_hits, grid_hits, grid_n = 0, 0, 0, 0, 0
    for freq, amp, bases in spectra:
        df = freq[1] - freq[0]
        grid = combination_grid(bases, f_high)
        grid = grid[grid >= f_low]
        for hz in rng.uniform(f_low, f_high, trials):
            hit = has_line(freq, amp, hz, prominence, tolerance)
            uniform_hits += hit
            if grid.size == 0 or np.min(np.abs(grid - hz)) > 3 * df:
                tested += 1
                false += hit
        for hz in grid:
            grid_n += 1
            grid_hits += has_line(freq, amp, hz, prominence, tolerance)
    return {"rate": false / max(tested, 1), "false": false, "tested": tested,
            "uniform_rate": uniform_hits / max(trials * len(spectra), 1),
            "grid_detection_rate": grid_hits / max(grid_n, 1), "spectra": len(spectra)}


def dominant_peak(freq: np.ndarray, amp: np.ndarray, low: float, high: float) -> float:
    """Frequency of the largest local maximum of ``amp`` in [low, high] Hz."""
    band = np.flatnonzero((freq >= low) & (freq <= high))
    if band.size == 0:
        return float("nan")
    return float(freq[band[np.argmax(amp[band])]])


def window(result: dict[str, np.ndarray], transient: float) -> dict[str, np.ndarray]:
    """The part of a run after the transient."""
    keep = result["time"] >= transient - 1e-12
    return {k: v[keep] for k, v in result.items()}


def resonance_envelope(a: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """The acceleration's Welch PSD with 50 ms segments (20 Hz resolution): the harmonics
    of ω_cN_b, 35 Hz apart, merge into the resonances' envelope, where 1 Hz bins would
    draw the dense combination lines as a band and a peak search would pick them one by
    one."""
    nperseg = min(len(a), max(int(round(0.05 / dt)), 16))
    return signal.welch(a - a.mean(), fs=1.0 / dt, nperseg=nperseg)


def natural_frequency_peak(freq: np.ndarray, p: np.ndarray, estimate: float, dt: float) -> float:
    """The natural frequency as the peak of a :func:`resonance_envelope` (``freq``, ``p``)
    of a series sampled every ``dt`` s, within a factor 2 of ``estimate`` (Hz), the
    tangent-stiffness estimate, and below 0.9 of the Nyquist frequency. A spectral figure,
    as the paper reads its own, to stand beside that estimate."""
    if not np.isfinite(estimate) or estimate <= 0.0:
        return float("nan")
    band = np.flatnonzero((freq >= 0.5 * estimate) & (freq <= min(2.0 * estimate, 0.45 / dt)))
    if band.size == 0:
        return float("nan")
    i = int(band[np.argmax(p[band])])
    # Between bins: the vertex of the parabola through the log PSD around the peak.
    offset = peak_offset(p, i) if 0 < i < len(p) - 1 else 0.0
    return float(freq[i] + offset * (freq[1] - freq[0]))


def metrics(steady: dict[str, np.ndarray], parameters: dict[str, float], dt: float,
            envelopes: dict[str, np.ndarray]) -> dict[str, float]:
    """Vibration, stiffness and load figures of the steady part of a run, with the run's
    own rotor mass ``parameters['M']``: for δ, v and a per axis the RMS about the mean
    (the standard deviation) and the peak |x − mean|, and both over the three axes; the
    tangent-stiffness natural frequency f_n, and the spectral peak f_peak near it in the
    accelerations' ``envelopes`` (:func:`resonance_envelope`, sampled every ``dt`` s)."""
    m: dict[str, float] = {}
    mass = parameters["M"]
    for ax in AXES:
        for key in ("delta", "v", "a"):
            x = steady[f"{key}_{ax}"]
            d = x - x.mean()
            m[f"rms_{key}_{ax}"] = float(np.sqrt(np.mean(d**2)))
            m[f"peak_{key}_{ax}"] = float(np.max(np.abs(d)))
        m[f"mean_abs_a_{ax}"] = float(np.mean(np.abs(steady[f"a_{ax}"])))
        m[f"mean_delta_{ax}"] = float(np.mean(steady[f"delta_{ax}"]))
        kt = float(np.mean(steady[f"kt_{ax}"]))
        m[f"kt_{ax}"] = kt
        m[f"f_n_{ax}"] = math.sqrt(max(kt, 0.0) / mass) / (2.0 * math.pi)
        m[f"f_peak_{ax}"] = natural_frequency_peak(envelopes["freq"], envelopes[f"a_{ax}"], m[f"f_n_{ax}"], dt)
    for key in ("delta", "v", "a"):
        for stat in ("rms", "peak"):
            m[f"{stat}_{key}"] = math.sqrt(sum(m[f"{stat}_{key}_{ax}"] ** 2 for ax in AXES))
    for row in (1, 2):
        if f"n_loaded_{row}" in steady:
            m[f"n_loaded_{row}"] = float(np.mean(steady[f"n_loaded_{row}"]))
    if "Q_max" in steady:
        m["Q_max"] = float(np.mean(steady["Q_max"]))
    return m
