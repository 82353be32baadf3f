"""Figures (PNG), the data behind them (CSV) and one HTML index for a set of studies: a
paper-versus-simulation table first, then each study's figures. Nothing here knows a
study: what to draw comes from the study file and the runs' own parameters."""

from __future__ import annotations

import html
import io
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from scipy import signal  # noqa: E402

from . import ROOT, analysis, claims  # noqa: E402
from .sweep import Regime, Study  # noqa: E402

AXES = analysis.AXES
SERIES = [("delta", 1e6, "δ", "µm"), ("v", 1e3, "v", "mm/s"), ("a", 1.0, "a", "m/s²")]
DPI = 80
#: The narrow spectra's upper frequency (Hz), as the paper's figures.
F_NARROW = 150.0


def regime_tag(sigma: float) -> str:
    """The tag of the regime of damping σ with the default (tangent) law."""
    return Regime.parse(sigma).tag


def value_label(study: Study, value: float) -> str:
    if study.sweep is None:
        return "run"
    return f"{study.sweep} = {value * study.display_scale:g} {study.display_unit}".strip()


def _save(fig, out: Path, name: str) -> str:
    """The figure as a PNG with a 256-colour palette: line plots lose nothing and the
    report stays small."""
    from PIL import Image

    buffer = io.BytesIO()
    fig.savefig(buffer, dpi=DPI)
    plt.close(fig)
    buffer.seek(0)
    Image.open(buffer).convert("RGB").quantize(colors=256).save(out / name, optimize=True)
    return name


def _colours(n: int) -> list:
    """n distinct colours: tab10 up to 10 curves, then tab20 (20), then a sequential map."""
    if n <= 10:
        return list(plt.get_cmap("tab10").colors[:n])
    if n <= 20:
        return list(plt.get_cmap("tab20").colors[:n])
    return [plt.get_cmap("viridis")(x) for x in np.linspace(0.0, 1.0, n)]


def _write_csv(path: Path, header: list[str], columns: list[np.ndarray], compress: bool = True, digits: int = 7) -> str:
    """Columns of equal length, ``digits`` significant digits; gzip-compressed
    (``.csv.gz``) unless ``compress`` is false."""
    if compress:
        path = path.with_name(path.name + ".gz")
    np.savetxt(path, np.column_stack(columns), delimiter=",", header=",".join(header), comments="", fmt=f"%.{digits}g")
    return path.name


def _spectra_runs(study: Study, runs: list[dict], most: int = 5) -> list[dict]:
    """The runs whose spectra, series and orbits are drawn: the study's ``spectra_at``,
    else up to ``most`` spread over the sweep (the summary shows every run)."""
    if study.spectra_at:
        return [claims._run_at(runs, v) for v in study.spectra_at]
    if len(runs) <= most:
        return runs
    idx = np.unique(np.linspace(0, len(runs) - 1, most).round().astype(int))
    return [runs[i] for i in idx]


def series_figure(study: Study, runs: list[dict], regime: Regime, out: Path) -> list[str]:
    runs = _spectra_runs(study, runs)
    fig, axes = plt.subplots(3, 3, figsize=(13, 8), sharex=True)
    header, columns = [], []
    for r, colour in zip(runs, _colours(len(runs))):
        last = r["last"]
        t = last["time"] - last["time"][0]
        header.append(f"time[{value_label(study, r['value'])}]")
        columns.append(last["time"])
        for row, (key, scale, symbol, unit) in enumerate(SERIES):
            for col, ax in enumerate(AXES):
                axes[row, col].plot(t * 1e3, last[f"{key}_{ax}"] * scale, lw=0.8, color=colour,
                                    label=value_label(study, r["value"]))
                axes[row, col].set_ylabel(f"{symbol}_{ax} ({unit})")
                header.append(f"{key}_{ax}[{value_label(study, r['value'])}]")
                columns.append(last[f"{key}_{ax}"])
    span = runs[0]["last"]["time"][-1] - runs[0]["last"]["time"][0]
    revolutions = span * study.inputs["omega_s"] / (2 * np.pi)
    for col in range(3):
        axes[2, col].set_xlabel(f"time in the last {span:.2f} s ({revolutions:.1f} shaft revolutions) (ms)")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(f"{study.title}: displacement, velocity, acceleration\n{regime.label}", fontsize=10)
    fig.tight_layout()
    tag = regime.tag
    return [_save(fig, out, f"{study.name}_{tag}_series.png"),
            _write_csv(out / f"{study.name}_{tag}_series.csv", header, columns, digits=5)]


def orbit_figure(study: Study, runs: list[dict], regime: Regime, out: Path) -> list[str]:
    runs = _spectra_runs(study, runs)
    fig, ax = plt.subplots(figsize=(6.5, 6))
    header, columns = [], []
    for r, colour in zip(runs, _colours(len(runs))):
        o = r["orbit"]
        ax.plot(o["delta_x"] * 1e6, o["delta_y"] * 1e6, lw=0.8, color=colour, label=value_label(study, r["value"]))
        header += [f"delta_x[{value_label(study, r['value'])}]", f"delta_y[{value_label(study, r['value'])}]"]
        columns += [o["delta_x"][::5], o["delta_y"][::5]]
    ax.set_xlabel("δ_x (µm)")
    ax.set_ylabel("δ_y (µm)")
    ax.invert_yaxis()
    # Equal scales on both axes: a circular orbit is drawn as a circle.
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.set_title(f"{study.title}: shaft-centre orbit, last 1 s (equal scales)\n{regime.label}", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    return [_save(fig, out, f"{study.name}_{regime.tag}_orbit.png"),
            _write_csv(out / f"{study.name}_{regime.tag}_orbit.csv", header, columns, digits=5)]


def _grid_lines(bases: dict[str, float], f_max: float) -> list[float]:
    """k·ω_cN_b + m·ω_s (0 ≤ k ≤ 3, |m| ≤ 3) in (0.5 Hz, f_max]."""
    return [hz for line, hz, _ in analysis.combinations(bases, wave_multiples=())
            if line.get("ball_pass", 0) >= 0 and 0.5 < hz <= f_max]


def _label_for(hz: float, bases: dict[str, float], df: float) -> str:
    """The name of the simplest line within 2 bins of ``hz``: j·(a wave line) + k·ω_cN_b +
    m·ω_s with 1 ≤ j ≤ 2, |k|, |m| ≤ 3, the fewest terms first; else its frequency alone."""
    best = None
    for line, f, order in analysis.combinations(bases, wave_multiples=(1, 2)):
        if f > 0 and abs(f - hz) <= 2 * df and (best is None or order < best[0]):
            best = (order, analysis.line_name(line))
    return f"{best[1]} = {hz:.1f} Hz" if best else f"{hz:.1f} Hz (unnamed)"


def _top_peaks(freq: np.ndarray, amp: np.ndarray, band: np.ndarray, count: int = 3) -> list[int]:
    """Indices of the ``count`` largest peaks (scipy's find_peaks) in the band, largest first."""
    idx = np.flatnonzero(band)
    peaks, props = signal.find_peaks(amp[idx], prominence=0.0)
    order = np.argsort(amp[idx][peaks])[::-1][:count]
    return [int(idx[peaks[i]]) for i in order]


def spectra_figure(study: Study, runs: list[dict], regime: Regime, out: Path) -> list[str]:
    """PSD in dB up to F_NARROW, a marker grid at k·ω_cN_b + m·ω_s, the three largest
    peaks of each panel labelled by the line they stand on."""
    chosen = _spectra_runs(study, runs)
    fig, axes = plt.subplots(len(chosen), 3, figsize=(14, 2.4 * len(chosen) + 1), squeeze=False, sharex=True)
    freq = chosen[0]["spectra"]["freq"]
    df = freq[1] - freq[0]
    band = (freq > 0) & (freq <= F_NARROW)
    header, columns = ["frequency (Hz)"], [freq[band]]
    for i, r in enumerate(chosen):
        bases = analysis.base_frequencies(study.inputs["omega_s"], r["parameters"])
        for j, ax in enumerate(AXES):
            amp = r["spectra"][f"a_{ax}"]
            db = analysis.psd_db(amp, df)
            a = axes[i, j]
            a.plot(freq[band], db[band], lw=0.6, color="tab:blue")
            header.append(f"PSD a_{ax}[{value_label(study, r['value'])}] (dB re 1 (m/s²)²/Hz)")
            columns.append(db[band])
            low, high = np.percentile(db[band], 5), db[band].max()
            a.set_ylim(low - 5, high + 12)
            # The marker grid as one collection: a line artist each would cost seconds.
            a.vlines(_grid_lines(bases, F_NARROW), 0, 1, transform=a.get_xaxis_transform(),
                     colors="0.6", lw=0.4, linestyles=":", zorder=0)
            for k, p in enumerate(_top_peaks(freq, amp, band)):
                # Labels of lines in the right third open to the left, to stay inside the panel.
                right = freq[p] > 0.66 * F_NARROW
                a.annotate(_label_for(freq[p], bases, df), (freq[p], db[p]), xytext=(-4 if right else 4, 2 - 10 * k),
                           textcoords="offset points", fontsize=7.5, color="tab:red", ha="right" if right else "left",
                           bbox={"fc": "white", "ec": "none", "alpha": 0.7, "pad": 0.5})
                a.plot(freq[p], db[p], "v", color="tab:red", ms=3)
            a.set_ylabel(f"a_{ax} PSD (dB)", fontsize=8)
            if i == 0:
                a.set_title(f"a_{ax}; dotted: k·ω_cN_b + m·ω_s", fontsize=9)
        axes[i, 0].annotate(value_label(study, r["value"]), (0.01, 0.04), xycoords="axes fraction", fontsize=8,
                            bbox={"fc": "white", "ec": "0.7", "pad": 2})
    for j in range(3):
        axes[-1, j].set_xlabel("frequency (Hz)")
    fig.suptitle(f"{study.title}: acceleration PSD (Hann window, after the transient), the three largest peaks "
                 f"named\n{regime.label}", fontsize=10)
    fig.tight_layout()
    tag = regime.tag
    return [_save(fig, out, f"{study.name}_{tag}_spectra.png"),
            _write_csv(out / f"{study.name}_{tag}_spectra.csv", header, columns)]


def wide_spectra_figure(study: Study, runs: list[dict], regime: Regime, out: Path, dt: float) -> list[str]:
    """Welch PSD (50 ms segments, 20 Hz resolution) up to the Nyquist frequency: the
    natural-frequency peaks, with the tangent-stiffness estimate and the spectral peak marked."""
    chosen = _spectra_runs(study, runs)
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2), squeeze=False)
    header, columns = [], []
    for r, colour in zip(chosen, _colours(len(chosen))):
        for j, ax in enumerate(AXES):
            f, p = r["welch"]["freq"], r["welch"][f"a_{ax}"]
            axes[0, j].plot(f, 10 * np.log10(np.maximum(p, 1e-300)), lw=0.7, color=colour, label=value_label(study, r["value"]))
            fn, fp = r["metrics"][f"f_n_{ax}"], r["metrics"][f"f_peak_{ax}"]
            axes[0, j].axvline(fn, color=colour, lw=0.7, ls=":")
            if np.isfinite(fp):
                axes[0, j].plot(fp, 10 * np.log10(max(np.interp(fp, f, p), 1e-300)), "o", color=colour, ms=4)
            header.append(f"PSD a_{ax}[{value_label(study, r['value'])}] (dB)")
            columns.append(10 * np.log10(np.maximum(p, 1e-300)))
    for j, ax in enumerate(AXES):
        axes[0, j].set_xlabel("frequency (Hz)")
        axes[0, j].set_ylabel(f"a_{ax} PSD (dB re 1 (m/s²)²/Hz)")
        axes[0, j].set_title(f"a_{ax}: dotted f_n = √(k_t/M)/2π, dot the spectral peak", fontsize=9)
        axes[0, j].grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(f"{study.title}: Welch PSD up to {0.5 / dt:.0f} Hz (50 ms segments, 20 Hz resolution)\n{regime.label}",
                 fontsize=10)
    fig.tight_layout()
    f = chosen[0]["welch"]["freq"]
    tag = regime.tag
    return [_save(fig, out, f"{study.name}_{tag}_spectra_wide.png"),
            _write_csv(out / f"{study.name}_{tag}_spectra_wide.csv", ["frequency (Hz)", *header], [f, *columns])]


def summary_figure(study: Study, runs: list[dict], regime: Regime, out: Path) -> list[str]:
    """Against the swept value: RMS and peak of δ and of a, natural frequencies (tangent
    estimate and spectral peak), static stiffness, and the loaded balls per row."""
    x = np.array([r["value"] for r in runs]) * study.display_scale
    fig, panels = plt.subplots(2, 3, figsize=(15, 8))
    (p_d, p_a, p_f), (p_pk, p_k, p_b) = panels
    colours = dict(zip(AXES, ("tab:blue", "tab:orange", "tab:green")))
    for ax in AXES:
        c = colours[ax]
        p_d.plot(x, [r["metrics"][f"rms_delta_{ax}"] * 1e6 for r in runs], "o-", color=c, label=f"RMS δ_{ax}")
        p_a.plot(x, [r["metrics"][f"rms_a_{ax}"] for r in runs], "o-", color=c, label=f"RMS a_{ax}")
        p_pk.plot(x, [r["metrics"][f"peak_a_{ax}"] for r in runs], "s-", color=c, label=f"peak |a_{ax} − mean|")
        p_f.plot(x, [r["metrics"][f"f_n_{ax}"] for r in runs], "o-", color=c, label=f"f_n,{ax} = √(k_t/M)/2π")
        if regime.sigma <= 1e-4:
            p_f.plot(x, [r["metrics"][f"f_peak_{ax}"] for r in runs], "x--", color=c, label=f"spectral peak of a_{ax}")
        p_k.plot(x, [r["static"][f"kt_{ax}"] * 1e-6 for r in runs], "o-", color=c, label=f"k_t,{ax} at rest")
    if "n_loaded_1" in runs[0]["metrics"]:
        p_b.plot(x, [r["metrics"]["n_loaded_1"] for r in runs], "o-", label="loaded balls, row 1")
        p_b.plot(x, [r["metrics"]["n_loaded_2"] for r in runs], "s-", label="loaded balls, row 2")
        twin = p_b.twinx()
        twin.plot(x, [r["metrics"]["Q_max"] for r in runs], "^:", color="tab:red", label="largest ball load Q_max")
        twin.set_ylabel("Q_max (N), mean over the run", color="tab:red")
        twin.legend(fontsize=7, loc="lower right")
    else:
        p_b.set_axis_off()
    xlabel = f"{study.sweep} ({study.display_unit})" if study.display_unit else study.sweep
    for a, y in ((p_d, "RMS displacement (µm)"), (p_a, "RMS acceleration (m/s²)"), (p_f, "natural frequency (Hz)"),
                 (p_pk, "peak acceleration (m/s²)"), (p_k, "static tangent stiffness (N/µm)"),
                 (p_b, "loaded balls (mean over the run)")):
        if not a.axison:
            continue
        a.set_xlabel(xlabel)
        a.set_ylabel(y)
        a.legend(fontsize=7)
        a.grid(alpha=0.3)
    fig.suptitle(f"{study.title}: summary\n{regime.label}", fontsize=10)
    fig.tight_layout()
    keys = sorted(runs[0]["metrics"])
    csv = _write_csv(out / f"{study.name}_{regime.tag}_metrics.csv", [study.sweep or "value", *keys],
                     [np.array([r["value"] for r in runs])] + [np.array([r["metrics"][k] for r in runs]) for k in keys],
                     compress=False)
    return [_save(fig, out, f"{study.name}_{regime.tag}_summary.png"), csv]


def start_figure(study: Study, run: dict, regime: Regime, out: Path) -> list[str]:
    """The run-up: δ, v, a, F_b (F_bz on its own axis) and ω_s against time; the windowed
    RMS against ω_s; and a Campbell diagram of a_z."""
    full = run["full"]
    t = full["time"]
    omega = np.minimum(study.omega_rate * t, study.inputs["omega_s"])
    fig, axes = plt.subplots(6, 1, figsize=(11, 13), sharex=True)
    for i, (key, scale, symbol, unit) in enumerate(SERIES):
        for ax in AXES:
            axes[i].plot(t, full[f"{key}_{ax}"] * scale, lw=0.6, label=f"{symbol}_{ax}")
        axes[i].set_ylabel(f"{symbol} ({unit})")
        axes[i].legend(fontsize=7, loc="upper left")
    for ax in ("x", "y"):
        axes[3].plot(t, full[f"Fb_{ax}"], lw=0.6, label=f"F_b{ax}")
    axes[3].set_ylabel("F_bx, F_by (N)")
    axes[3].legend(fontsize=7, loc="upper left")
    axes[4].plot(t, full["Fb_z"], lw=0.6, color="tab:green", label="F_bz")
    axes[4].set_ylabel("F_bz (N)")
    axes[4].legend(fontsize=7, loc="upper left")
    axes[5].plot(t, omega, label="ω_s")
    omega_star = claims.unbalance_speed(study.inputs, run["parameters"])
    axes[5].axhline(omega_star, ls="--", color="tab:red", label="ω_s at which F_u = F_y + M g")
    axes[5].set_ylabel("ω_s (rad/s)")
    axes[5].set_xlabel("time (s)")
    axes[5].legend(fontsize=7, loc="upper left")
    force = ", ".join(f"{study.inputs[k]:g}" for k in ("F_x", "F_y", "F_z"))
    p = run["parameters"]
    fig.suptitle(f"{study.title}: F = ({force}) N, ω_s from 0 at {study.omega_rate:g} rad/s² to "
                 f"{study.inputs['omega_s']:g} rad/s, e = {p['e'] * 1e3:g} mm\n{regime.label}", fontsize=10)
    fig.tight_layout()
    tag = regime.tag
    files = [_save(fig, out, f"{study.name}_{tag}_series.png")]
    names = [k for k in full if k != "time"]
    files.append(_write_csv(out / f"{study.name}_{tag}_series.csv", ["time", "omega_s", *names],
                            [t, omega, *[full[k] for k in names]]))
    # The windowed RMS against the speed: the curves the start-up claims are about.
    fig, axes = plt.subplots(1, 3, figsize=(15, 4))
    for a, (key, scale, symbol, unit) in zip(axes, SERIES):
        for ax in AXES:
            w, rms = claims.run_up(study, run, f"{key}_{ax}")
            a.plot(w, rms * scale, "o-", ms=3, label=f"{symbol}_{ax}")
        a.axvline(omega_star, ls="--", color="tab:red", lw=0.8, label="F_u = F_y + M g")
        a.set_xlabel("ω_s (rad/s), window centre")
        a.set_ylabel(f"RMS {symbol} about the window mean ({unit})")
        a.set_yscale("log")
        a.grid(alpha=0.3)
        a.legend(fontsize=7)
    fig.suptitle(f"{study.title}: vibration against speed during the run-up\n{regime.label}", fontsize=10)
    fig.tight_layout()
    files.append(_save(fig, out, f"{study.name}_{tag}_runup.png"))
    # Campbell diagram: spectrogram of a_z against ω_s with ω_s and ω_c·N_b drawn over it.
    dt = t[1] - t[0]
    f, tt, s = signal.spectrogram(full["a_z"] - full["a_z"].mean(), fs=1.0 / dt, nperseg=256, noverlap=192)
    w = np.minimum(study.omega_rate * tt, study.inputs["omega_s"])
    ramp = tt <= study.inputs["omega_s"] / study.omega_rate
    fig, ax = plt.subplots(figsize=(9, 5))
    level = 10 * np.log10(np.maximum(s[:, ramp], 1e-300))
    shown = f <= min(0.5 / dt, 200.0)
    # 50 dB of range below the strongest line: the ridges of the lines stand out.
    top = level[shown].max()
    mesh = ax.pcolormesh(w[ramp], f[shown], level[shown], shading="nearest", cmap="magma", vmin=top - 50, vmax=top)
    fig.colorbar(mesh, ax=ax, label="a_z PSD (dB re 1 (m/s²)²/Hz)")
    bases = analysis.base_frequencies(1.0, p)
    for name, k, style in (("ω_s", bases["shaft"], "w--"), ("ω_c·N_b", bases["ball_pass"], "c--"),
                           ("2·ω_c·N_b", 2 * bases["ball_pass"], "c:")):
        ax.plot(w[ramp], k * w[ramp], style, lw=1, label=name)
    ax.set_ylim(0, min(0.5 / dt, 200.0))
    ax.set_xlabel("ω_s (rad/s)")
    ax.set_ylabel("frequency (Hz)")
    ax.legend(fontsize=7, loc="upper left")
    ax.set_title(f"{study.title}: Campbell diagram of a_z during the run-up (0.26 s windows)\n{regime.label}", fontsize=9)
    fig.tight_layout()
    files.append(_save(fig, out, f"{study.name}_{tag}_campbell.png"))
    fig, ax = plt.subplots(figsize=(6.5, 6))
    ax.plot(full["delta_x"] * 1e6, full["delta_y"] * 1e6, lw=0.5)
    ax.set_xlabel("δ_x (µm)")
    ax.set_ylabel("δ_y (µm)")
    ax.invert_yaxis()
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.set_title(f"{study.title}: shaft-centre path (equal scales)\n{regime.label}", fontsize=9)
    fig.tight_layout()
    files.append(_save(fig, out, f"{study.name}_{tag}_orbit.png"))
    return files


def write_study(study: Study, runs: list[dict], out: Path) -> dict:
    """Figures and CSV of one study; returns what the index shows (verdicts come later,
    when every study has run: a claim may compare two studies)."""
    out.mkdir(parents=True, exist_ok=True)
    sections = []
    for regime in study.regimes:
        mine = [r for r in runs if r["regime"] == regime.tag]
        files: list[str] = []
        if study.sweep is None:
            files += start_figure(study, mine[0], regime, out)
        else:
            files += summary_figure(study, mine, regime, out)
            files += spectra_figure(study, mine, regime, out)
            if regime.sigma <= 1e-4:
                files += wide_spectra_figure(study, mine, regime, out, study.output_interval)
            files += series_figure(study, mine, regime, out)
            files += orbit_figure(study, mine, regime, out)
        sections.append({"regime": regime, "files": files, "runs": mine})
    return {"study": study, "sections": sections, "runs": runs}


KEY_METRICS = [("rms_delta", 1e6, "RMS δ (µm)"), ("rms_a", 1.0, "RMS a (m/s²)"), ("mean_delta_y", 1e6, "mean δ_y (µm)"),
               ("f_n_x", 1.0, "f_n,x (Hz)"), ("f_n_y", 1.0, "f_n,y (Hz)"), ("f_n_z", 1.0, "f_n,z (Hz)"),
               ("f_peak_x", 1.0, "spectral peak x (Hz)"), ("f_peak_y", 1.0, "spectral peak y (Hz)"),
               ("f_peak_z", 1.0, "spectral peak z (Hz)")]

VERDICT = {True: ("ok", "reproduced"), False: ("no", "not reproduced"), None: ("na", "not checked")}
# A control row (`control = true`: what explains another row, not the paper's words) is
# printed as a control, never as a failure of the reproduction.
CONTROL = {True: ("ctl", "control holds"), False: ("ctl", "control does not hold"), None: ("na", "not checked")}


def claims_table(written: list[dict]) -> list[str]:
    """One row per claim of the paper's section 4, a column per regime."""
    tags = []
    for w in written:
        for r in w["study"].regimes:
            if r.tag not in tags:
                tags.append(r.tag)
    rows = ["<table class='claims'><tr><th>§, figure</th><th>the paper says</th>"
            + "".join(f"<th>{html.escape(t.replace('_', ' '))}</th>" for t in tags) + "<th>explanation</th></tr>"]
    for w in written:
        s = w["study"]
        for claim in s.claims:
            mine = {v["regime"]: v for v in w["verdicts"] if v["claim"] is claim}
            cells = []
            for t in tags:
                v = mine.get(t)
                if v is None:
                    cells.append("<td class='na'>—</td>")
                    continue
                cls, word = (CONTROL if claim.get("control") else VERDICT)[v["verdict"]]
                cells.append(f"<td class='{cls}'><b>{word}</b><br><small>{html.escape(v['detail'])}</small></td>")
            # Shown whenever there is one: a row that passes may pass with a caveat.
            explanation = " ".join(filter(None, [claim.get("explanation", ""), claim.get("note", "")]))
            rows.append(f"<tr><td><a href='#{s.name}'>§{html.escape(str(claim.get('section', '')))} "
                        f"{html.escape(claim.get('figure', s.figure))}</a></td><td>{html.escape(claim.get('paper', claim.get('text', '')))}</td>"
                        + "".join(cells) + f"<td>{html.escape(explanation)}</td></tr>")
    rows.append("</table>")
    return rows


def false_alarm_section(written: list[dict]) -> tuple[list[str], dict]:
    """The line detector's false-alarm rate, measured on every narrow spectrum of the report."""
    spectra = []
    for w in written:
        s = w["study"]
        for r in w["runs"]:
            if s.sweep is None:
                continue
            bases = analysis.base_frequencies(s.inputs["omega_s"], r["parameters"])
            for ax in AXES:
                spectra.append((r["spectra"]["freq"], r["spectra"][f"a_{ax}"], bases))
    if not spectra:
        return [], {}
    fa = analysis.false_alarm_rate(spectra, 5.0, F_NARROW)
    text = (f"<p><b>The line detector</b> (a local maximum {analysis.LINE_PROMINENCE:g}× above the median of ±5 Hz around "
            f"it, whose frequency, interpolated between bins, is within {analysis.LINE_TOLERANCE:g} bin of the line) was tried "
            f"at frequencies drawn at random in 5–{F_NARROW:g} Hz on all {fa['spectra']} acceleration spectra of this report. "
            "Away from every low-order combination j·(wave line) + k·ω_cN_b + m·ω_s (|j| ≤ 2, |k|, |m| ≤ 3) it found a line "
            f"<b>{100 * fa['rate']:.2f} %</b> of the time ({fa['false']} of {fa['tested']}): the false-alarm rate. "
            f"With nothing left out, {100 * fa['uniform_rate']:.2f} %. On the combination frequencies themselves, where "
            f"weak lines need not stand out, {100 * fa['grid_detection_rate']:.1f} %.</p>")
    return [text], fa


STYLE = ("body{font-family:sans-serif;max-width:95em;margin:1.5em auto;line-height:1.4}"
         "img{max-width:100%;border:1px solid #ddd;margin:0.3em 0}table{border-collapse:collapse;font-size:0.85em}"
         "td,th{border:1px solid #ccc;padding:0.2em 0.5em;vertical-align:top}.ok{color:#070}.no{color:#b00}"
         ".na{color:#666}.ctl{color:#235}table.claims small{color:#333}table.claims td:nth-child(2){min-width:14em}"
         "table.claims td:last-child{min-width:24em}")


def shown_path(path: str | Path) -> str:
    """A path as the page shows it: relative to the repository where it lies inside it, else its
    file name. The page names no absolute path, so that it reads the same wherever it was made."""
    p = Path(path)
    if not p.is_absolute():
        return p.as_posix()
    try:
        return p.resolve().relative_to(ROOT).as_posix()
    except ValueError:
        return p.name


def write_index(out: Path, written: list[dict], elapsed: float, fmu_path: str, systems: list[dict] = ()) -> Path:
    others = {w["study"].name: w["runs"] for w in written}
    for w in written:
        w["verdicts"] = claims.evaluate(w["study"], w["runs"], others)
    fa_html, _ = false_alarm_section(written)
    regimes = {r.tag: r.label for w in written for r in w["study"].regimes}
    parts = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>SABB studies</title>",
        f"<style>{STYLE}</style></head><body>",
        "<h1>The paper's parametric studies, run through the SABB FMU</h1>",
        f"<p>Zhuo, Zhou &amp; Yang (J. Sound Vib. 2014), section 4, reproduced with <code>{html.escape(shown_path(fmu_path))}</code> "
        "through fmpy. Each run starts from the static equilibrium at ω_s = 0, the speed is switched on at t = 0 "
        "(or ramped, where a study says so), and the transient named in each study is discarded. The damping "
        "regimes: " + "; ".join(f"<b>{html.escape(t.replace('_', ' '))}</b>: {html.escape(label)}" for t, label in regimes.items())
        + ". Table 2's σ = 0.0025 s is heavily overdamped, so that no natural-frequency peak shows; at σ = 2.5e-5 s "
        "the natural frequencies show; the secant law is the other reading of the paper's eq. 16–22 "
        "(docs/model.md §6). Amplitudes are in SI units, not the paper's (which mixes mm and N); "
        "its characteristic frequencies and trends are the target. Every frequency and speed in the checks is "
        "computed from the run's own parameters. The accuracy of the integration behind these numbers is measured in "
        "the repository's BENCHMARKS.md (sections b and f; the page links only to files in its own folder, so that "
        "it can be moved). "
        f"Report written in {elapsed:.0f} s.</p>",
        "<h2>The paper against this simulation</h2>",
        "<p>One row per claim of section 4. A cell gives the verdict in that regime and the numbers it rests on "
        "(RMS and peak about the mean over the steady part of the run; f_n from the tangent stiffness, the "
        "spectral peak from the light regime's Welch PSD). The explanation says why a claim is not reproduced, as "
        "found by running the alternatives the paper's text allows (docs/reproduction.md).</p>",
        *claims_table(written),
        *fa_html,
    ]
    for w in written:
        s = w["study"]
        parts.append(f"<h2 id='{s.name}'>{html.escape(s.title)} ({html.escape(s.figure)})</h2>")
        parts.append(f"<p>Study file: <code>{html.escape(Path(s.source).name)}</code>. Inputs: "
                     + ", ".join(f"{k} = {v:g}" for k, v in s.inputs.items())
                     + ("; parameters: " + ", ".join(f"{k} = {v:g}" for k, v in s.parameters.items()) if s.parameters else "")
                     + (f"; swept: {html.escape(s.sweep)}" if s.sweep else "") + ".</p>")
        for sec in w["sections"]:
            parts.append(f"<h3>{html.escape(sec['regime'].label)}</h3>")
            if s.sweep:
                parts.append("<table><tr><th>" + html.escape(s.sweep) + "</th>"
                             + "".join(f"<th>{html.escape(n)}</th>" for _, _, n in KEY_METRICS) + "</tr>")
                for r in sec["runs"]:
                    m = r["metrics"]
                    # Spectral peaks mean something only where the natural frequencies show.
                    shown = [(k, scale) for k, scale, _ in KEY_METRICS]
                    cells = "".join("<td>—</td>" if k.startswith("f_peak") and sec["regime"].sigma > 1e-4
                                    else f"<td>{m[k] * scale:.4g}</td>" for k, scale in shown)
                    parts.append(f"<tr><td>{r['value'] * s.display_scale:g} {html.escape(s.display_unit)}</td>{cells}</tr>")
                parts.append("</table>")
            for f in sec["files"]:
                if f.endswith(".png"):
                    parts.append(f"<div><img src='{f}' alt='{f}'></div>")
            parts.append("<p>Data: " + ", ".join(f"<a href='{f}'>{f}</a>" for f in sec["files"] if ".csv" in f) + "</p>")
    for system in systems:
        parts.append(f"<h2>{html.escape(system['title'])}</h2><p>{html.escape(system['description'])} "
                     f"Source: <code>{html.escape(shown_path(system['source']))}</code>.</p>")
        parts.append(system.get("html", ""))
        for f in system["files"]:
            if f.endswith(".png"):
                parts.append(f"<div><img src='{f}' alt='{f}'></div>")
        parts.append("<p>Data: " + ", ".join(f"<a href='{f}'>{f}</a>" for f in system["files"] if ".csv" in f) + "</p>")
    parts.append("</body></html>")
    index = out / "index.html"
    index.write_text("\n".join(parts))
    return index
