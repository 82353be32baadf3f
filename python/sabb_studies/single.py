"""A single run from the command line: CSV out, optional plot."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .simulate import Case, run


def single_run(fmu: str, parameters: dict[str, float], inputs: dict[str, float], omega_rate: float,
               stop: float, step: float, out: str, plot: str | None) -> dict[str, np.ndarray]:
    unknown = set(inputs) - {"F_x", "F_y", "F_z", "omega_s"}
    if unknown:
        raise SystemExit(f"unknown inputs {sorted(unknown)}: the inputs are F_x, F_y, F_z, omega_s")
    case = Case(
        label="run",
        parameters=tuple(sorted(parameters.items())),
        force=(inputs.get("F_x", 0.0), inputs.get("F_y", 0.0), inputs.get("F_z", 0.0)),
        omega=inputs.get("omega_s", 0.0),
        omega_rate=omega_rate,
        duration=stop,
        output_interval=step,
    )
    result = run(case, fmu)
    names = list(result)
    np.savetxt(out, np.column_stack([result[n] for n in names]), delimiter=",", header=",".join(names), comments="", fmt="%.12g")
    print(f"wrote {out} ({len(result['time'])} rows)")
    if plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
        for ax in "xyz":
            axes[0].plot(result["time"], result[f"delta_{ax}"] * 1e6, label=f"δ_{ax}")
            axes[1].plot(result["time"], result[f"a_{ax}"], label=f"a_{ax}", lw=0.7)
        axes[0].set_ylabel("displacement (µm)")
        axes[1].set_ylabel("acceleration (m/s²)")
        axes[1].set_xlabel("time (s)")
        for a in axes:
            a.legend(fontsize=8)
            a.grid(alpha=0.3)
        fig.tight_layout()
        fig.savefig(Path(plot), dpi=110)
        print(f"wrote {plot}")
    return result
