"""Figures (PNG), the data behind them (CSV) and one HTML index for a set of studies."""

from __future__ import annotations

import html
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from . import analysis, claims  # noqa: E402
from .sweep import Study  # noqa: E402

AXES = analysis.AXES
REGIME = {0.0025: "stiff (σ = 0.0025 s, Table 2: overdamped, no natural-frequency peaks)",
          2.5e-5: "lightly damped (σ = 2.5e-5 s: natural frequencies show)"}
SERIES = [("delta", 1e6, "δ", "µm"), ("v", 1e3, "v", "mm/s"), ("a", 1.0, "a", "m/s²")]


def regime_name(sigma: float) -> str:
    return REGIME.get(sigma, f"σ = {sigma:g} s")


def regime_tag(sigma: float) -> str:
    return "stiff" if sigma >= 1e-3 else "light" if sigma <= 1e-4 else f"sigma{sigma:g}"


def value_label(study: Study, value: float) -> str:
    if study.sweep is None:
        return "run"
    v = value * study.display_scale
    text = f"{v:g}"
    return f"{study.sweep} = {text} {study.display_unit}".strip()


def _lines_for(study: Study, run: dict) -> dict[str, float]:
    """The characteristic lines of a run, from the parameters it ran with."""
    p = run["parameters"]
    return analysis.characteristic_frequencies(
        study.inputs["omega_s"], int(p["N_b"]), p["f_or"], int(p["N_irw"]) if p["P_irw"] else 0,
        int(p["N_orw"]) if p["P_orw"] else 0)


def _chosen(study: Study, runs: list[dict], most: int = 5) -> list[dict]:
    if len(runs) <= most:
        return runs
    idx = np.unique(np.linspace(0, len(runs) - 1, most).round().astype(int))
    return [runs[i] for i in idx]


def _save(fig, out: Path, name: str) -> str:
    fig.savefig(out / name, dpi=110)
    plt.close(fig)
    return name


def _colours(n: int) -> list:
    """n distinct colours: tab10 up to 10 curves, tab20 up to 20, then a sequential map."""
    if n <= 10:
        return list(plt.get_cmap("tab10").colors[:n])
    if n <= 20:
        return list(plt.get_cmap("tab20").colors[:n])
    return [plt.get_cmap("viridis")(x) for x in np.linspace(0.0, 1.0, n)]


def _write_csv(path: Path, header: list[str], columns: list[np.ndarray]) -> str:
    data = np.column_stack(columns)
    np.savetxt(path, data, delimiter=",", header=",".join(header), comments="", fmt="%.10g")
    return path.name


def series_figure(study: Study, runs: list[dict], sigma: float, out: Path, tag: str) -> list[str]:
    fig, axes = plt.subplots(3, 3, figsize=(13, 8.5), sharex=True)
    header, columns = [], []
    for r, colour in zip(runs, _colours(len(runs))):
        last = r["last"]
        t = last["time"] - last["time"][0]
        header.append(f"time[{value_label(study, r['value'])}]")
        columns.append(last["time"])
        for row, (key, scale, symbol, unit) in enumerate(SERIES):
            for col, ax in enumerate(AXES):
                axes[row, col].plot(t * 1e3, last[f"{key}_{ax}"] * scale, lw=0.9, color=colour,
                                    label=value_label(study, r["value"]))
                axes[row, col].set_ylabel(f"{symbol}_{ax} ({unit})")
                header.append(f"{key}_{ax}[{value_label(study, r['value'])}]")
                columns.append(last[f"{key}_{ax}"])
    for col in range(3):
        axes[2, col].set_xlabel("time in the last 0.1 s of the run (ms)")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(f"{study.title} — displacement, velocity, acceleration — {regime_name(sigma)}", fontsize=10)
    fig.tight_layout()
    png = _save(fig, out, f"{study.name}_{tag}_series.png")
    csv = _write_csv(out / f"{study.name}_{tag}_series.csv", header, columns)
    return [png, csv]


def orbit_figure(study: Study, runs: list[dict], sigma: float, out: Path, tag: str) -> list[str]:
    fig, ax = plt.subplots(figsize=(6.5, 6))
    header, columns = [], []
    for r, colour in zip(runs, _colours(len(runs))):
        o = r["orbit"]
        ax.plot(o["delta_x"] * 1e6, o["delta_y"] * 1e6, lw=0.8, color=colour, label=value_label(study, r["value"]))
        header += [f"delta_x[{value_label(study, r['value'])}]", f"delta_y[{value_label(study, r['value'])}]"]
        columns += [o["delta_x"], o["delta_y"]]
    ax.set_xlabel("δ_x (µm)")
    ax.set_ylabel("δ_y (µm)")
    ax.invert_yaxis()
    # Equal scales on both axes: a circular orbit is drawn as a circle.
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title(f"{study.title}: shaft-centre orbit, last 1 s\n{regime_name(sigma)}", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    return [_save(fig, out, f"{study.name}_{tag}_orbit.png"), _write_csv(out / f"{study.name}_{tag}_orbit.csv", header, columns)]


def spectra_figure(study: Study, runs: list[dict], sigma: float, out: Path, tag: str, f_max: float) -> list[str]:
    chosen = _chosen(study, runs)
    fig, axes = plt.subplots(len(chosen), 3, figsize=(14, 2.3 * len(chosen) + 1), squeeze=False, sharex=True)
    freq = chosen[0]["spectra"]["freq"]
    band = freq <= f_max
    header, columns = ["frequency (Hz)"], [freq[band]]
    for i, r in enumerate(chosen):
        lines = _lines_for(study, r)
        for j, ax in enumerate(AXES):
            amp = r["spectra"][f"a_{ax}"][band]
            a = axes[i, j]
            a.semilogy(freq[band], np.maximum(amp, 1e-12), lw=0.7)
            header.append(f"a_{ax}[{value_label(study, r['value'])}] (m/s²)")
            columns.append(amp)
            top = amp.max() if amp.size else 1.0
            shown = [(name, hz) for name, hz in sorted(lines.items(), key=lambda kv: kv[1]) if hz < f_max]
            for k, (name, hz) in enumerate(shown):
                a.axvline(hz, color="tab:red", lw=0.6, ls="--", alpha=0.7)
                # Staggered heights keep neighbouring labels apart.
                a.text(hz, top / 10 ** (1.2 * (k % 3)), f" {name}\n {hz:.1f}", fontsize=6, color="tab:red", va="top")
            if f_max > 500:
                fn = r["metrics"][f"f_n_{ax}"]
                a.axvline(fn, color="tab:green", lw=0.8, ls=":")
                a.text(fn, top / 30, f" f_n {fn:.0f}", fontsize=6, color="tab:green")
            a.set_ylabel(f"|a_{ax}| (m/s²)", fontsize=8)
            if i == 0:
                a.set_title(f"a_{ax}", fontsize=9)
        axes[i, 0].annotate(value_label(study, r["value"]), (0.99, 0.04), xycoords="axes fraction", fontsize=8,
                            ha="right", bbox={"fc": "white", "ec": "0.7", "pad": 2})
    for j in range(3):
        axes[-1, j].set_xlabel("frequency (Hz)")
    fig.suptitle(f"{study.title}: acceleration amplitude spectra (Hann window, after the transient) — {regime_name(sigma)}", fontsize=10)
    fig.tight_layout()
    suffix = "spectra" if f_max <= 500 else "spectra_wide"
    return [_save(fig, out, f"{study.name}_{tag}_{suffix}.png"),
            _write_csv(out / f"{study.name}_{tag}_{suffix}.csv", header, columns)]


def summary_figure(study: Study, runs: list[dict], sigma: float, out: Path, tag: str) -> list[str]:
    x = np.array([r["value"] for r in runs]) * study.display_scale
    fig, (a1, a2, a3) = plt.subplots(1, 3, figsize=(15, 4.2))
    for ax in AXES:
        a1.plot(x, [r["metrics"][f"rms_a_{ax}"] for r in runs], "o-", label=f"RMS a_{ax}")
        a2.plot(x, [r["metrics"][f"mean_abs_a_{ax}"] for r in runs], "s-", label=f"mean |a_{ax}|")
        fn = [r["metrics"][f"f_n_{ax}"] for r in runs]
        a3.plot(x, fn, "o-", label=f"f_n,{ax} = √(k_t/M)/2π")
        if sigma <= 1e-4:
            peaks = [analysis.spectral_peak(r["spectra"]["freq"], r["spectra"][f"a_{ax}"], 0.5 * f, 1.5 * f) for r, f in zip(runs, fn)]
            a3.plot(x, peaks, "x--", label=f"spectral peak, a_{ax}")
    xlabel = f"{study.sweep} ({study.display_unit})" if study.display_unit else study.sweep
    for a, y in ((a1, "RMS acceleration (m/s²)"), (a2, "mean |acceleration| (m/s²)"), (a3, "frequency (Hz)")):
        a.set_xlabel(xlabel)
        a.set_ylabel(y)
        a.legend(fontsize=7)
        a.grid(alpha=0.3)
    fig.suptitle(f"{study.title}: summary — {regime_name(sigma)}", fontsize=10)
    fig.tight_layout()
    keys = sorted(runs[0]["metrics"])
    csv = _write_csv(out / f"{study.name}_{tag}_metrics.csv", [study.sweep or "value", *keys],
                     [np.array([r["value"] for r in runs])] + [np.array([r["metrics"][k] for r in runs]) for k in keys])
    return [_save(fig, out, f"{study.name}_{tag}_summary.png"), csv]


def start_figure(study: Study, run: dict, sigma: float, out: Path, tag: str) -> list[str]:
    full = run["full"]
    t = full["time"]
    omega = np.minimum(study.omega_rate * t, study.inputs["omega_s"])
    fig, axes = plt.subplots(5, 1, figsize=(11, 12), sharex=True)
    for key, scale, symbol, unit in SERIES:
        i = [s[0] for s in SERIES].index(key)
        for ax in AXES:
            axes[i].plot(t, full[f"{key}_{ax}"] * scale, lw=0.7, label=f"{symbol}_{ax}")
        axes[i].set_ylabel(f"{symbol} ({unit})")
        axes[i].legend(fontsize=7, loc="upper left")
    for ax in AXES:
        axes[3].plot(t, full[f"Fb_{ax}"], lw=0.7, label=f"F_b{ax}")
    axes[3].set_ylabel("F_b (N)")
    axes[3].legend(fontsize=7, loc="upper left")
    axes[4].plot(t, omega, label="ω_s")
    omega_star = claims.unbalance_speed(study, run["parameters"])
    axes[4].plot(t, omega_star * np.ones_like(t), "--", label="ω_s at which F_u = F_y + M g")
    axes[4].set_ylabel("ω_s (rad/s)")
    axes[4].set_xlabel("time (s)")
    axes[4].legend(fontsize=7, loc="upper left")
    fig.suptitle(f"{study.title}: F = (0, 200, 40) N, ω_s from 0 at 50 rad/s², e = 20 mm — {regime_name(sigma)}", fontsize=10)
    fig.tight_layout()
    png = _save(fig, out, f"{study.name}_{tag}_series.png")
    names = [k for k in full if k != "time"]
    csv = _write_csv(out / f"{study.name}_{tag}_series.csv", ["time", "omega_s", *names], [t, omega, *[full[k] for k in names]])
    fig, ax = plt.subplots(figsize=(6.5, 6))
    ax.plot(full["delta_x"] * 1e6, full["delta_y"] * 1e6, lw=0.5)
    ax.set_xlabel("δ_x (µm)")
    ax.set_ylabel("δ_y (µm)")
    ax.invert_yaxis()
    ax.set_title(f"{study.title}: shaft-centre path\n{regime_name(sigma)}", fontsize=9)
    fig.tight_layout()
    return [png, csv, _save(fig, out, f"{study.name}_{tag}_orbit.png")]


def write_study(study: Study, runs: list[dict], out: Path) -> dict:
    """Figures, CSV and claim verdicts of one study; returns what the index shows."""
    out.mkdir(parents=True, exist_ok=True)
    sections = []
    for sigma in study.regimes:
        mine = [r for r in runs if r["sigma"] == sigma]
        tag = regime_tag(sigma)
        files: list[str] = []
        if study.sweep is None:
            files += start_figure(study, mine[0], sigma, out, tag)
        else:
            files += series_figure(study, mine, sigma, out, tag)
            files += orbit_figure(study, mine, sigma, out, tag)
            files += spectra_figure(study, mine, sigma, out, tag, f_max=150.0)
            if sigma <= 1e-4:
                files += spectra_figure(study, mine, sigma, out, tag, f_max=2500.0)
            files += summary_figure(study, mine, sigma, out, tag)
        sections.append({"sigma": sigma, "files": files, "runs": mine})
    verdicts = claims.evaluate(study, runs)
    return {"study": study, "sections": sections, "verdicts": verdicts}


KEY_METRICS = [("rms_a", "RMS |a| (m/s²)"), ("mean_delta_y", "mean δ_y (µm)"), ("f_n_x", "f_n,x (Hz)"),
               ("f_n_y", "f_n,y (Hz)"), ("f_n_z", "f_n,z (Hz)")]


def write_index(out: Path, written: list[dict], elapsed: float, fmu_path: str, systems: list[dict] = ()) -> Path:
    parts = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>SABB studies</title>",
        "<style>body{font-family:sans-serif;max-width:90em;margin:1.5em auto;line-height:1.4}"
        "img{max-width:100%;border:1px solid #ddd;margin:0.3em 0}table{border-collapse:collapse;font-size:0.85em}"
        "td,th{border:1px solid #ccc;padding:0.2em 0.5em}.ok{color:#070}.no{color:#b00}</style></head><body>",
        "<h1>The paper's parametric studies, run through the SABB FMU</h1>",
        f"<p>Zhuo, Zhou &amp; Yang (J. Sound Vib. 2014), section 4, reproduced with <code>{html.escape(str(fmu_path))}</code> "
        "through fmpy: ω_s = 50 rad/s, e = 20 mm, Table 2 otherwise; each run starts from the static "
        "equilibrium at ω_s = 0, the speed is switched on at t = 0, and the first second is discarded. "
        "Every study runs in both damping regimes: <b>stiff</b> — Table 2's σ = 0.0025 s, heavily overdamped, so "
        "no natural-frequency peak shows — and <b>light</b> — σ = 2.5e-5 s, where the natural frequencies show. "
        "Amplitudes are in consistent SI units and are not the paper's (which mixes mm and N); its characteristic "
        "frequencies and trends are the target. Natural frequencies f_n = √(k_t/M)/2π use the tangent stiffness "
        f"averaged over the run. Report written in {elapsed:.0f} s.</p>",
        "<h2>Claims of the paper (section 5) and this run's verdict</h2><table><tr><th>study</th><th>claim</th>"
        "<th>regime</th><th>verdict</th><th>evidence</th></tr>",
    ]
    for w in written:
        s = w["study"]
        for v in w["verdicts"]:
            cls, word = ("ok", "confirmed") if v["confirmed"] else ("no", "not confirmed")
            parts.append(f"<tr><td><a href='#{s.name}'>{html.escape(s.title)}</a></td><td>{html.escape(v['text'])}</td>"
                         f"<td>{regime_tag(v['sigma'])}</td><td class='{cls}'>{word}</td><td>{html.escape(v['detail'])}</td></tr>")
    parts.append("</table>")
    for w in written:
        s = w["study"]
        parts.append(f"<h2 id='{s.name}'>{html.escape(s.title)} ({html.escape(s.figure)})</h2>")
        parts.append(f"<p>Study file: <code>{html.escape(Path(s.source).name)}</code>. Inputs: "
                     + ", ".join(f"{k} = {v:g}" for k, v in s.inputs.items())
                     + ("; parameters: " + ", ".join(f"{k} = {v:g}" for k, v in s.parameters.items()) if s.parameters else "")
                     + (f"; swept: {html.escape(s.sweep)}" if s.sweep else "") + ".</p>")
        for sec in w["sections"]:
            parts.append(f"<h3>{html.escape(regime_name(sec['sigma']))}</h3>")
            if s.sweep:
                parts.append("<table><tr><th>" + html.escape(s.sweep) + "</th>"
                             + "".join(f"<th>{html.escape(n)}</th>" for _, n in KEY_METRICS) + "</tr>")
                for r in sec["runs"]:
                    m = r["metrics"]
                    cells = "".join(f"<td>{m[k] * (1e6 if k.startswith('mean_delta') else 1):.4g}</td>" for k, _ in KEY_METRICS)
                    parts.append(f"<tr><td>{r['value'] * s.display_scale:g} {html.escape(s.display_unit)}</td>{cells}</tr>")
                parts.append("</table>")
            for f in sec["files"]:
                if f.endswith(".png"):
                    parts.append(f"<div><img src='{f}' alt='{f}'></div>")
            parts.append("<p>Data: " + ", ".join(f"<a href='{f}'>{f}</a>" for f in sec["files"] if f.endswith(".csv")) + "</p>")
    for system in systems:
        parts.append(f"<h2>{html.escape(system['title'])}</h2><p>{html.escape(system['description'])} "
                     f"Source: <code>{html.escape(system['source'])}</code>.</p>")
        parts.append(system.get("html", ""))
        for f in system["files"]:
            if f.endswith(".png"):
                parts.append(f"<div><img src='{f}' alt='{f}'></div>")
        parts.append("<p>Data: " + ", ".join(f"<a href='{f}'>{f}</a>" for f in system["files"] if f.endswith(".csv")) + "</p>")
    parts.append("</body></html>")
    index = out / "index.html"
    index.write_text("\n".join(parts))
    return index
