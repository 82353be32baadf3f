"""A coupled system in libcosim, from its OSP system-structure file (or an SSP one),
with the orbits of chosen (x, y) output pairs: the bearings of a rotor, say. What the
report's system section and the coupling tests use; for a user's own system too:

    run_system("examples/flexible_rotor/OspSystemStructure.xml", stop=0.3,
               observe=[("rotor", "delta_A_x"), ("rotor", "delta_A_y")])
"""

from __future__ import annotations

from pathlib import Path

import numpy as np


def execution(path: str | Path):
    """A libcosim execution of the system described by `path` (.xml: OSP, .ssp or a
    folder with SystemStructure.ssd: SSP)."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(CosimLogLevel.WARNING)
    path = Path(path)
    if path.suffix == ".xml":
        return CosimExecution.from_osp_config_file(osp_path=str(path))
    return CosimExecution.from_ssp_file(ssp_path=str(path))


def run_system(path: str | Path, stop: float, observe: list[tuple[str, str]], step: float) -> dict:
    """Simulates to `stop` s at the system's base step `step` (s) and returns the time
    and each observed (simulator, variable) at every step."""
    from libcosimpy.CosimObserver import CosimObserver

    ex = execution(path)
    observer = CosimObserver.create_last_value()
    ex.add_observer(observer=observer)
    slots = []
    for simulator, variable in observe:
        index = ex.slave_index_from_instance_name(simulator)
        refs = {v.name.decode(): v.reference for v in ex.slave_variables(index)}
        slots.append((index, refs[variable]))
    n = int(round(stop / step))
    times, values = np.zeros(n), np.zeros((n, len(slots)))
    for k in range(n):
        if not ex.step():
            raise RuntimeError(f"libcosim stopped at step {k} of {path}")
        times[k] = (k + 1) * step
        for j, (index, ref) in enumerate(slots):
            values[k, j] = observer.last_real_values(index, [ref])[0]
    return {"time": times, **{f"{s}.{v}": values[:, j] for j, (s, v) in enumerate(observe)}}


def orbit_figure(result: dict, orbits: list[dict], skip: float, path: Path, title: str) -> None:
    """Equal-aspect orbits (µm) about their mean, after `skip` s."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keep = result["time"] >= skip
    fig, axes = plt.subplots(1, len(orbits), figsize=(5 * len(orbits), 4.8), squeeze=False)
    for ax, orbit in zip(axes[0], orbits):
        x = result[orbit["x"]][keep] * 1e6
        y = result[orbit["y"]][keep] * 1e6
        ax.plot(x - x.mean(), y - y.mean(), lw=0.6)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x − mean (µm)")
        ax.set_ylabel("y − mean (µm)")
        ax.set_title(f"{orbit['label']}: mean ({x.mean():.3f}, {y.mean():.3f}) µm")
        ax.xaxis.set_major_locator(plt.MaxNLocator(5))
        ax.grid(alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def system_section(spec_path: str | Path, out: Path) -> dict:
    """Runs the system of a report TOML (see examples/flexible_rotor/report.toml) and
    writes its orbit figure and CSV into `out`; returns what the report shows."""
    import tomllib

    spec_path = Path(spec_path)
    spec = tomllib.loads(spec_path.read_text())
    observe = []
    for orbit in spec["orbit"]:
        for key in ("x", "y"):
            simulator, _, variable = orbit[key].partition(".")
            observe.append((simulator, variable))
    result = run_system(spec_path.parent / spec["structure"], spec["stop"], observe, spec["step"])
    name = spec_path.parent.name
    out.mkdir(parents=True, exist_ok=True)
    figure = f"{name}_orbits.png"
    orbit_figure(result, spec["orbit"], spec["skip"], out / figure, spec["title"])
    data = f"{name}.csv"
    keys = list(result)
    np.savetxt(out / data, np.column_stack([result[k] for k in keys]), delimiter=",", header=",".join(keys), comments="")
    return {"title": spec["title"], "description": spec.get("description", ""), "files": [figure, data],
            "source": str(spec_path)}
