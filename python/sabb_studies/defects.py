"""Localized defects (docs/model.md §3, Spalls): fault frequencies from the geometry,
the envelope spectrum users run on a fault signature, and the defect study of the report.

    ff = fault_frequencies(50.0, parameters_of(fmu, {"N_b": 11}))
    freq, amp = envelope_spectrum(a_x, dt=1e-4, band=(800.0, 2000.0))
    lines = envelope_lines(freq, amp, low=2.0, high=400.0)        # [(Hz, relative level)]
    [explain(f, ff, freq[1] - freq[0]) for f, _ in lines]         # "2·BPFI − f_s", ...

The study is data (a TOML file: ``defects/spalls.toml`` is the report's; copy it).
"""

from __future__ import annotations

import html
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import signal

from . import analysis
from .report import regime_tag
from .simulate import Case, parameters_of, run

DEFECT_STUDIES = Path(__file__).resolve().parent / "defects"
RACES = {"or": "outer race", "ir": "inner race"}


def fault_frequencies(omega_s: float, p: dict[str, float]) -> dict[str, float]:
    """The characteristic fault frequencies (Hz) for shaft speed ω_s and parameters ``p``
    (N_b, f_or, D_b): the shaft's f_s, FTF = f_c, BPFO = N_b·f_c, BPFI = N_b·(f_s − f_c) and
    BSF = (D_p/2D_b)·(1 − (D_b/D_p)²)·f_s, with D_p = 2·r_or − D_b, the pitch diameter of
    eq. 1's cage ratio."""
    n_b, f_or, d_b = int(p["N_b"]), p["f_or"], p["D_b"]
    f_s = omega_s / (2.0 * math.pi)
    f_c = analysis.cage_ratio(f_or) * f_s
    d_p = (2.0 * f_or - 1.0) * d_b
    return {
        "f_s": f_s,
        "FTF": f_c,
        "BPFO": n_b * f_c,
        "BPFI": n_b * (f_s - f_c),
        "BSF": d_p / (2.0 * d_b) * (1.0 - (d_b / d_p) ** 2) * f_s,
    }


def envelope_spectrum(x: np.ndarray, dt: float, band: tuple[float, float], order: int = 4,
                      padding: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """Band-pass ``x`` around a structural resonance (Butterworth, zero-phase), take its
    Hilbert envelope, and return the envelope's one-sided amplitude spectrum (Hann window,
    amplitude-corrected). The spectrum is zero-padded ``padding`` times, so that a line
    between two bins shows its true height: comparing lines (which one dominates) needs
    that; the resolution stays 1/(len(x)·dt), see :func:`resolution`."""
    sos = signal.butter(order, band, btype="bandpass", fs=1.0 / dt, output="sos")
    envelope = np.abs(signal.hilbert(signal.sosfiltfilt(sos, x)))
    n = len(envelope)
    window = signal.get_window("hann", n)
    spectrum = np.abs(np.fft.rfft((envelope - envelope.mean()) * window, padding * n)) * 2.0 / window.sum()
    return np.fft.rfftfreq(padding * n, dt), spectrum


def resolution(n: int, dt: float) -> float:
    """The frequency resolution (Hz) of a record of ``n`` samples ``dt`` apart: one bin."""
    return 1.0 / (n * dt)


def envelope_lines(freq: np.ndarray, amp: np.ndarray, low: float, high: float, level: float = 0.1) -> list[tuple[float, float]]:
    """The spectral lines in [low, high] Hz above ``level`` of the largest one there,
    largest first, as (frequency, amplitude relative to the largest)."""
    sel = (freq >= low) & (freq <= high)
    f, a = freq[sel], amp[sel]
    top = a.max()
    peaks, _ = signal.find_peaks(a, height=level * top)
    peaks = peaks[np.argsort(a[peaks])[::-1]]
    return [(float(f[i]), float(a[i] / top)) for i in peaks]


def candidates(ff: dict[str, float], high: float, sidebands: int = 6) -> list[tuple[str, float]]:
    """The lines a spall explains, up to ``high`` Hz: k·BPFO; k·BPFI ± m·f_s, |m| ≤
    ``sidebands`` (the load zone modulates an inner fault once a revolution); k·f_s (that
    modulation itself) and k·FTF, k ≤ 2·``sidebands``."""
    out = []

    def term(k: int, name: str) -> str:
        return name if k == 1 else f"{k}·{name}"

    for k in range(1, int(high / ff["BPFO"]) + 1):
        out.append((term(k, "BPFO"), k * ff["BPFO"]))
    for k in range(1, int(high / ff["BPFI"]) + 2):
        for m in range(-sidebands, sidebands + 1):
            side = "" if m == 0 else f" {'+' if m > 0 else '−'} {term(abs(m), 'f_s')}"
            out.append((term(k, "BPFI") + side, k * ff["BPFI"] + m * ff["f_s"]))
    for k in range(1, 2 * sidebands + 1):
        out.append((term(k, "f_s"), k * ff["f_s"]))
        out.append((term(k, "FTF"), k * ff["FTF"]))
    return [(name, f) for name, f in out if 0.0 < f <= high]


def explain(f: float, ff: dict[str, float], df: float, tolerance_bins: float = 1.5) -> str | None:
    """The name of the nearest candidate line within ``tolerance_bins`` bins of ``f``, if any."""
    best = min(candidates(ff, f + 10.0 * df), key=lambda c: abs(c[1] - f), default=None)
    if best is None or abs(best[1] - f) > tolerance_bins * df:
        return None
    return best[0]


def explained_fraction(ff: dict[str, float], low: float, high: float, df: float, tolerance_bins: float = 1.5) -> float:
    """The share of [low, high] Hz that :func:`explain` gives a name to: the chance that a
    line at a random frequency there would be "explained" (what an explanation is worth).
    A frequency has a name when a candidate line lies within ``tolerance_bins`` bins of it."""
    grid = np.arange(low, high, df / 10.0)
    lines = np.array([f for _, f in candidates(ff, high + 10.0 * df)])
    nearest = np.min(np.abs(grid[:, None] - lines[None, :]), axis=1)
    return float(np.mean(nearest <= tolerance_bins * df))


@dataclass
class DefectStudy:
    """Depth and width sweeps of a spall on each race, in each damping regime."""

    name: str
    title: str
    duration: float
    transient: float
    output_interval: float
    regimes: list[float]
    inputs: dict[str, float]
    parameters: dict[str, float]
    races: list[str]
    base: dict[str, float]
    depths: list[float]
    widths: list[float]
    channels: list[str]
    band: tuple[float, float]
    lines_up_to: float
    source: str = ""

    @classmethod
    def load(cls, path: str | Path) -> "DefectStudy":
        spec = tomllib.loads(Path(path).read_text())
        return cls(
            name=spec["name"],
            title=spec["title"],
            duration=float(spec["duration"]),
            transient=float(spec["transient"]),
            output_interval=float(spec["output_interval"]),
            regimes=[float(s) for s in spec["regimes"]],
            inputs={k: float(v) for k, v in spec["inputs"].items()},
            parameters={k: float(v) for k, v in spec.get("parameters", {}).items()},
            races=list(spec["races"]),
            base={k: float(v) for k, v in spec["base"].items()},
            depths=[float(d) for d in spec["depths"]],
            widths=[float(w) for w in spec["widths"]],
            channels=list(spec.get("channels", ["a_x", "a_y", "a_z"])),
            band=tuple(float(b) for b in spec["band"]),
            lines_up_to=float(spec.get("lines_up_to", 400.0)),
            source=str(path),
        )

    def case(self, race: str, sigma: float, depth: float, width: float) -> Case:
        """The run of a spall of ``depth`` (m) and ``width`` (rad) on ``race`` ("or", "ir")."""
        spall = {f"spall_{race}_{k}": v for k, v in self.base.items() if k not in ("depth", "width")}
        spall |= {f"spall_{race}_depth": depth, f"spall_{race}_width": width}
        params = dict(self.parameters) | spall | {"sigma": sigma}
        return Case(
            label=f"{self.name} {race} sigma={sigma:g} depth={depth:g} width={width:g}",
            parameters=tuple(sorted(params.items())),
            force=(self.inputs.get("F_x", 0.0), self.inputs.get("F_y", 0.0), self.inputs.get("F_z", 0.0)),
            omega=self.inputs["omega_s"],
            duration=self.duration,
            output_interval=self.output_interval,
            outputs=(*dict.fromkeys([*self.channels, "a_x", "a_y", "a_z"]), "Q_max"),
            meta=(("sigma", sigma), ("depth", depth), ("width", width), ("race", 0.0 if race == "or" else 1.0)),
        )

    def cases(self) -> list[Case]:
        """Per race and regime: the depth sweep at the base width, then the width sweep at
        the base depth (the base case once)."""
        out = []
        for race in self.races:
            for sigma in self.regimes:
                runs = [(d, self.base["width"]) for d in self.depths]
                runs += [(self.base["depth"], w) for w in self.widths if w != self.base["width"]]
                out += [self.case(race, sigma, d, w) for d, w in runs]
        return out


def reduce_defect_run(case: Case, fmu_path: str, transient: float, band: tuple[float, float], channels: list[str],
                      lines_up_to: float) -> dict:
    """Runs a defect case and keeps what the report needs: envelope spectra and their
    lines, the largest Q_max, RMS levels, two shaft revolutions of series at full rate."""
    result = run(case, fmu_path)
    meta = dict(case.meta)
    steady = analysis.window(result, transient)
    dt = case.output_interval
    ff = fault_frequencies(case.omega, parameters_of(fmu_path, dict(case.parameters)))
    spectra, lines = {}, {}
    for ch in channels:
        freq, amp = envelope_spectrum(steady[ch], dt, band)
        keep = freq <= lines_up_to * 1.25
        spectra["freq"] = freq[keep]
        spectra[ch] = amp[keep]
        lines[ch] = envelope_lines(freq, amp, 2.0, lines_up_to)
    revolutions = 2.0 * 2.0 * math.pi / case.omega
    t = result["time"]
    last = t >= t[-1] - revolutions - 1e-12
    return {
        "label": case.label,
        "race": "or" if meta["race"] == 0.0 else "ir",
        "sigma": meta["sigma"],
        "depth": meta["depth"],
        "width": meta["width"],
        "ff": ff,
        "df": resolution(len(steady[channels[0]]), dt),
        "spectra": spectra,
        "lines": lines,
        "rms": {ch: float(np.std(steady[ch])) for ch in ("a_x", "a_y", "a_z")},
        "q_max": float(np.max(steady["Q_max"])),
        "series": {k: result[k][last] for k in ("time", "a_x", "a_y", "a_z", "Q_max")},
    }


def run_defect_study(study: DefectStudy, fmu_path: str, scheduler: str | None = None, workers: int = 2) -> list[dict]:
    """Every case of ``study``, on Dask like the paper's studies."""
    from .sweep import run_cases

    return run_cases(study.cases(), fmu_path, study.transient, scheduler=scheduler, workers=workers,
                     reducer=lambda c, f, t: reduce_defect_run(c, f, t, study.band, study.channels, study.lines_up_to))


def fault_level(r: dict, channel: str, line: str) -> float:
    """The envelope spectrum's height at fault line ``line`` (within one bin) of a reduced run."""
    f, a = r["spectra"]["freq"], r["spectra"][channel]
    return float(a[np.abs(f - r["ff"][line]) <= r["df"]].max())


def _is_base(r: dict, study: DefectStudy) -> bool:
    return r["depth"] == study.base["depth"] and r["width"] == study.base["width"]


def _save(fig, out: Path, name: str, title: str) -> str:
    import matplotlib.pyplot as plt

    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(out / name, dpi=100)
    plt.close(fig)
    return name


def _envelope_figure(study: DefectStudy, base: dict[str, dict], sigma: float, out: Path) -> str:
    """The base case's envelope spectra, race by channel, with the fault lines marked
    and the four largest lines named."""
    import matplotlib.pyplot as plt

    colours = plt.get_cmap("tab10").colors
    fig, axes = plt.subplots(len(study.races), len(study.channels),
                             figsize=(5.2 * len(study.channels), 3.6 * len(study.races)), squeeze=False)
    for row, race in enumerate(study.races):
        r = base[race]
        ff = r["ff"]
        key = "BPFO" if race == "or" else "BPFI"
        for col, ch in enumerate(study.channels):
            ax = axes[row][col]
            f, a = r["spectra"]["freq"], r["spectra"][ch]
            ax.plot(f, a, lw=0.7, color="k")
            top = max(a[(f >= 2.0) & (f <= study.lines_up_to)])
            for k in range(1, 5):
                ax.axvline(k * ff[key], color=colours[0], lw=0.8, ls="--", alpha=0.8, label=f"k·{key}" if k == 1 else None)
                if race == "ir":
                    for m in (-1, 1):
                        ax.axvline(k * ff[key] + m * ff["f_s"], color=colours[1], lw=0.7, ls=":",
                                   label="k·BPFI ± f_s" if (k, m) == (1, -1) else None)
            ax.axvline(ff["f_s"], color=colours[2], lw=0.7, ls="-.", label="f_s")
            # Labels at staggered heights, so that neighbouring lines' do not overlap.
            for rank, (f_line, rel) in enumerate(r["lines"][ch][:4]):
                name = explain(f_line, ff, r["df"]) or "?"
                ax.annotate(f"{name}: {f_line:.2f} Hz", (f_line, rel * top), xytext=(f_line + 12.0, top * (1.55 - 0.13 * rank)),
                            fontsize=7, ha="left", va="center", arrowprops={"arrowstyle": "-", "lw": 0.5, "color": "0.4"})
            ax.set_xlim(0, study.lines_up_to)
            ax.set_ylim(0, top * 1.65)
            ax.set_title(f"{RACES[race]} spall, {ch}: envelope spectrum", fontsize=9)
            ax.set_xlabel("frequency (Hz)")
            ax.set_ylabel("envelope amplitude (m/s²)")
            ax.legend(fontsize=7, loc="upper right", framealpha=0.9)
    return _save(fig, out, f"{study.name}_{regime_tag(sigma)}_envelope.png",
                 f"{regime_tag(sigma)} regime (σ = {sigma:g} s): depth {study.base['depth'] * 1e6:g} µm, "
                 f"width {study.base['width']:g} rad, band {study.band[0]:g}–{study.band[1]:g} Hz")


def _series_figure(study: DefectStudy, base: dict[str, dict], sigma: float, out: Path) -> str:
    """The impacts and Q_max over two shaft revolutions of the base case."""
    import matplotlib.pyplot as plt

    colours = plt.get_cmap("tab10").colors
    fig, axes = plt.subplots(2, len(study.races), figsize=(6.5 * len(study.races), 5.6), squeeze=False, sharex=True)
    for col, race in enumerate(study.races):
        s = base[race]["series"]
        t = s["time"] - s["time"][0]
        for i, ax_name in enumerate(("a_x", "a_y", "a_z")):
            axes[0][col].plot(t, s[ax_name], lw=0.6, color=colours[i], label=ax_name)
        axes[0][col].set_ylabel("acceleration (m/s²)")
        axes[0][col].set_title(f"{RACES[race]} spall: two shaft revolutions")
        axes[0][col].legend(fontsize=7)
        axes[1][col].plot(t, s["Q_max"], lw=0.7, color="k")
        axes[1][col].set_ylabel("Q_max (N)")
        axes[1][col].set_xlabel("time in the window (s)")
    return _save(fig, out, f"{study.name}_{regime_tag(sigma)}_series.png", f"{regime_tag(sigma)} regime (σ = {sigma:g} s)")


def _sweeps_figure(study: DefectStudy, runs: list[dict], sigma: float, out: Path) -> str:
    """RMS acceleration, the largest Q_max and the fault line against depth and width."""
    import matplotlib.pyplot as plt

    colours = plt.get_cmap("tab10").colors
    fig, axes = plt.subplots(3, 2, figsize=(11, 10), squeeze=False)
    for race_i, race in enumerate(study.races):
        mine = [r for r in runs if r["sigma"] == sigma and r["race"] == race]
        line = "BPFO" if race == "or" else "BPFI"
        for j, (what, unit, scale) in enumerate((("depth", "µm", 1e6), ("width", "rad", 1.0))):
            other = "width" if what == "depth" else "depth"
            sel = sorted((r for r in mine if r[other] == study.base[other]), key=lambda r: r[what])
            x = [r[what] * scale for r in sel]
            style = {"color": colours[race_i], "label": RACES[race]}
            axes[0][j].plot(x, [math.hypot(*r["rms"].values()) for r in sel], "o-", **style)
            axes[1][j].plot(x, [r["q_max"] for r in sel], "s-", **style)
            axes[2][j].plot(x, [fault_level(r, study.channels[0], line) for r in sel], "^-", color=colours[race_i],
                            label=f"{RACES[race]}: {line}")
            for row in range(3):
                axes[row][j].set_xlabel(f"spall {what} ({unit})")
    axes[0][0].set_ylabel("RMS |a| (m/s²)")
    axes[1][0].set_ylabel("largest Q_max (N)")
    axes[2][0].set_ylabel(f"envelope line in {study.channels[0]} (m/s²)")
    for ax in axes.flat:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    return _save(fig, out, f"{study.name}_{regime_tag(sigma)}_sweeps.png", f"{regime_tag(sigma)} regime (σ = {sigma:g} s): sweeps")


def _lines_table(study: DefectStudy, base: dict[str, dict], sigma: float) -> str:
    """The envelope lines above 10 %: how many, which have no name, the largest with theirs."""
    rows = [f"<h3>{regime_tag(sigma)} regime (σ = {sigma:g} s): envelope lines above 10 % of the largest, base case</h3>",
            "<table><tr><th>spall</th><th>channel</th><th>lines ≥ 10 %</th><th>without a name</th>"
            "<th>the eight largest (Hz, level, name)</th></tr>"]
    for race in study.races:
        r = base[race]
        for ch in study.channels:
            named = [(f, rel, explain(f, r["ff"], r["df"])) for f, rel in r["lines"][ch]]
            unnamed = ", ".join(f"{f:.2f} Hz ({rel:.2f})" for f, rel, n in named if n is None) or "none"
            top = "; ".join(f"{f:.2f}, {rel:.2f}, {html.escape(n or '?')}" for f, rel, n in named[:8])
            rows.append(f"<tr><td>{RACES[race]}</td><td>{ch}</td><td>{len(named)}</td><td>{unnamed}</td><td>{top}</td></tr>")
    rows.append("</table>")
    return "\n".join(rows)


def defect_section(spec_path: str | Path, out: Path, fmu_path: str, scheduler: str | None = None, workers: int = 2) -> dict:
    """Runs the defect study of ``spec_path`` and writes its figures and CSV into ``out``;
    returns the report's section (title, description, files, html)."""
    import matplotlib

    matplotlib.use("Agg")

    study = DefectStudy.load(spec_path)
    runs = run_defect_study(study, fmu_path, scheduler, workers)
    out.mkdir(parents=True, exist_ok=True)
    files, body = [], []
    for sigma in study.regimes:
        base = {r["race"]: r for r in runs if r["sigma"] == sigma and _is_base(r, study)}
        files += [_envelope_figure(study, base, sigma, out), _series_figure(study, base, sigma, out),
                  _sweeps_figure(study, runs, sigma, out)]
        body.append(_lines_table(study, base, sigma))
    ff = runs[0]["ff"]
    df = runs[0]["df"]
    share = explained_fraction(ff, 2.0, study.lines_up_to, df)
    head = (f"<p>Fault frequencies at ω_s = {study.inputs['omega_s']:g} rad/s: "
            + ", ".join(f"{k} = {v:.3f} Hz" for k, v in ff.items())
            + f". Envelope analysis: {study.band[0]:g}–{study.band[1]:g} Hz Butterworth band-pass (4th order, zero phase), "
            f"Hilbert envelope, Hann-windowed amplitude spectrum over {study.duration - study.transient:g} s (bin {df:.3f} Hz), "
            f"zero-padded 8 times so that each line shows its true height. "
            f"A line is named when it lies within 1.5 bins of k·BPFO, k·BPFI + m·f_s (|m| ≤ 6), k·f_s or k·FTF (k ≤ 12 "
            f"for f_s and FTF); {share:.0%} of 2–{study.lines_up_to:g} Hz is that close to a name, so a name alone is "
            "weak evidence, and the tests check the fault lines' positions and dominance instead. "
            "An inner race spall enters the load zone once per revolution: its impacts are modulated at f_s, "
            "which puts the f_s line and the BPFI ± m·f_s sidebands in its envelope spectrum; in y, the load's "
            "direction, the f_s line is about as strong as BPFI. An outer race spall stands still in the load zone: "
            "its lines are BPFO and its harmonics.</p>")
    csv = f"{study.name}.csv"
    keys = ["race", "sigma", "depth", "width", "rms_a_x", "rms_a_y", "rms_a_z", "q_max"]
    rows = [[0.0 if r["race"] == "or" else 1.0, r["sigma"], r["depth"], r["width"], *r["rms"].values(), r["q_max"]] for r in runs]
    np.savetxt(out / csv, np.array(rows), delimiter=",", header=",".join(keys) + "  (race: 0 outer, 1 inner)", comments="")
    files.append(csv)
    return {"title": study.title, "description": f"Study file: {Path(spec_path).name} (copy it for your own).",
            "files": files, "source": str(spec_path), "html": head + "\n".join(body)}
