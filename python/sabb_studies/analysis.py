"""Spectra, characteristic frequencies (docs/model.md §10) and the metrics of a run."""

from __future__ import annotations

import math

import numpy as np

AXES = ("x", "y", "z")


def cage_ratio(f_or: float) -> float:
    """ω_c/ω_s = (r_or − D_b)/(2 r_or − D_b) (eq. 1)."""
    return (f_or - 1.0) / (2.0 * f_or - 1.0)


def characteristic_frequencies(omega_s: float, n_b: int, f_or: float, n_irw: int = 0, n_orw: int = 0) -> dict[str, float]:
    """The lines of docs/model.md §10 in Hz, by name."""
    ws, wc = omega_s, cage_ratio(f_or) * omega_s
    hz = 1.0 / (2.0 * math.pi)
    lines = {"ω_s": ws * hz, "ω_c·N_b": wc * n_b * hz}
    if n_irw:
        lines["ω_s·N_irw"] = ws * n_irw * hz
        lines["(ω_s−ω_c)·N_irw"] = (ws - wc) * n_irw * hz
    if n_orw:
        lines["ω_c·N_orw"] = wc * n_orw * hz
    return lines


def amplitude_spectrum(signal: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """One-sided amplitude spectrum with a Hann window (amplitude-corrected)."""
    n = len(signal)
    window = np.hanning(n)
    x = (signal - signal.mean()) * window
    spectrum = np.abs(np.fft.rfft(x)) * 2.0 / window.sum()
    return np.fft.rfftfreq(n, dt), spectrum


def has_line(freq: np.ndarray, amp: np.ndarray, hz: float, prominence: float = 3.0) -> bool:
    """A local maximum within one bin of ``hz`` standing ``prominence``× above the median of ±5 Hz."""
    df = freq[1] - freq[0]
    c = int(round(hz / df))
    k = max(int(5.0 / df), 3)
    lo, hi = max(c - k, 1), min(c + k, len(amp) - 2)
    background = np.median(amp[lo : hi + 1])
    return any(
        amp[i] > amp[i - 1] and amp[i] >= amp[i + 1] and amp[i] >= prominence * background
        for i in range(max(c - 1, 1), min(c + 2, len(amp) - 1))
    )


def window(result: dict[str, np.ndarray], transient: float) -> dict[str, np.ndarray]:
    """The part of a run after the transient."""
    keep = result["time"] >= transient - 1e-12
    return {k: v[keep] for k, v in result.items()}


def metrics(steady: dict[str, np.ndarray], mass: float) -> dict[str, float]:
    """Vibration and stiffness figures of the steady part of a run of a rotor of ``mass`` (kg)."""
    m: dict[str, float] = {}
    for ax in AXES:
        a = steady[f"a_{ax}"]
        m[f"rms_a_{ax}"] = float(np.sqrt(np.mean((a - a.mean()) ** 2)))
        m[f"mean_abs_a_{ax}"] = float(np.mean(np.abs(a)))
        m[f"mean_delta_{ax}"] = float(np.mean(steady[f"delta_{ax}"]))
        m[f"std_delta_{ax}"] = float(np.std(steady[f"delta_{ax}"]))
        kt = float(np.mean(steady[f"kt_{ax}"]))
        m[f"kt_{ax}"] = kt
        m[f"f_n_{ax}"] = math.sqrt(max(kt, 0.0) / mass) / (2.0 * math.pi)
    m["rms_a"] = math.sqrt(sum(m[f"rms_a_{ax}"] ** 2 for ax in AXES))
    return m


def spectral_peak(freq: np.ndarray, amp: np.ndarray, low: float, high: float) -> float:
    """Frequency of the largest amplitude in [low, high] Hz."""
    band = (freq >= low) & (freq <= high)
    if not band.any():
        return float("nan")
    return float(freq[band][np.argmax(amp[band])])
