"""A study is data: a TOML file naming a swept parameter or input, its values, the
inputs, the duration and the damping regimes. Its cases run in parallel on Dask
(an embedded LocalCluster, or an existing scheduler), each worker reducing its run
to metrics, spectra and short series, so results are identical to a serial run."""

from __future__ import annotations

import sys
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import analysis
from .simulate import Case, parameters_of, run

INPUTS = ("F_x", "F_y", "F_z", "omega_s")


@dataclass
class Study:
    name: str
    title: str
    figure: str
    sweep: str | None
    values: list[float]
    unit: str
    display_scale: float
    display_unit: str
    duration: float
    transient: float
    output_interval: float
    regimes: list[float]
    inputs: dict[str, float]
    parameters: dict[str, float]
    claims: list[dict] = field(default_factory=list)
    omega_rate: float = 0.0
    source: str = ""

    @classmethod
    def load(cls, path: str | Path) -> "Study":
        spec = tomllib.loads(Path(path).read_text())
        inputs = {k: 0.0 for k in INPUTS} | spec.get("inputs", {})
        return cls(
            name=spec["name"],
            title=spec["title"],
            figure=spec.get("figure", ""),
            sweep=spec.get("sweep"),
            values=[float(v) for v in spec.get("values", [0.0])],
            unit=spec.get("unit", ""),
            display_scale=float(spec.get("display_scale", 1.0)),
            display_unit=spec.get("display_unit", spec.get("unit", "")),
            duration=float(spec["duration"]),
            transient=float(spec.get("transient", 0.0)),
            output_interval=float(spec.get("output_interval", 1e-3)),
            regimes=[float(s) for s in spec.get("regimes", [0.0025])],
            inputs={k: float(v) for k, v in inputs.items() if k in INPUTS},
            parameters={k: float(v) for k, v in spec.get("parameters", {}).items()},
            claims=spec.get("claim", []),
            omega_rate=float(spec.get("inputs", {}).get("omega_rate", 0.0)),
            source=str(path),
        )

    def cases(self) -> list[Case]:
        """Every (regime, value) combination, regime-major."""
        out = []
        for sigma in self.regimes:
            for value in self.values:
                inputs = dict(self.inputs)
                params = dict(self.parameters) | {"sigma": sigma}
                if self.sweep in INPUTS:
                    inputs[self.sweep] = value
                elif self.sweep:
                    params[self.sweep] = value
                out.append(
                    Case(
                        label=f"{self.name} sigma={sigma:g} {self.sweep}={value:g}",
                        parameters=tuple(sorted(params.items())),
                        force=(inputs["F_x"], inputs["F_y"], inputs["F_z"]),
                        omega=inputs["omega_s"],
                        omega_rate=self.omega_rate,
                        duration=self.duration,
                        output_interval=self.output_interval,
                        meta=(("sigma", sigma), ("value", value)),
                    )
                )
        return out


def reduce_run(case: Case, fmu_path: str, transient: float) -> dict:
    """Runs a case and keeps what the report needs: metrics, spectra, short series."""
    result = run(case, fmu_path)
    parameters = parameters_of(fmu_path, dict(case.parameters))
    meta = dict(case.meta)
    steady = analysis.window(result, transient)
    dt = case.output_interval
    spectra = {}
    for ax in analysis.AXES:
        freq, amp = analysis.amplitude_spectrum(steady[f"a_{ax}"], dt)
        spectra["freq"] = freq
        spectra[f"a_{ax}"] = amp
    t = result["time"]
    last = t >= t[-1] - 0.1 - 1e-12
    orbit = t >= t[-1] - 1.0 - 1e-12
    series_keys = [k for k in result if k != "time"]
    stride = max(1, int(round(1e-3 / dt)))
    return {
        "label": case.label,
        "sigma": meta.get("sigma"),
        "value": meta.get("value"),
        "parameters": parameters,
        "metrics": analysis.metrics(steady, parameters["M"]),
        "spectra": spectra,
        "last": {k: v[last] for k, v in result.items()},
        "orbit": {k: result[k][orbit] for k in ("delta_x", "delta_y", "delta_z")},
        "full": {k: v[::stride] for k, v in result.items() if k in ["time", *series_keys]},
    }


def run_cases(cases: list[Case], fmu_path: str, transient: float | list[float], scheduler: str | None = None,
              workers: int = 2, progress: bool = True, reducer=None) -> list[dict]:
    """Runs cases on Dask, in order; ``scheduler`` is an address, or None for an embedded LocalCluster.
    ``transient`` is one for all cases, or one per case. Each worker reduces its run with
    ``reducer(case, fmu_path, transient)`` (default :func:`reduce_run`)."""
    from dask.distributed import Client, LocalCluster
    from dask.distributed import progress as show_progress

    cluster = None
    if scheduler is None:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0")
        client = Client(cluster)
    else:
        client = Client(scheduler)
    try:
        transients = transient if isinstance(transient, list) else [transient] * len(cases)
        futures = client.map(reducer or reduce_run, cases, [str(fmu_path)] * len(cases), transients, pure=False)
        if progress and sys.stdout.isatty():
            show_progress(futures, notebook=False)
            print()
        elif progress:
            # Not a terminal (a log file, CI): one line per tenth of the runs.
            from dask.distributed import as_completed

            done, step = 0, max(1, len(futures) // 10)
            for _ in as_completed(futures):
                done += 1
                if done % step == 0 or done == len(futures):
                    print(f"  {done}/{len(futures)} runs done", flush=True)
        return client.gather(futures)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def run_serial(cases: list[Case], fmu_path: str, transient: float | list[float]) -> list[dict]:
    """The same, in this process: the reference the parallel runs must equal."""
    transients = transient if isinstance(transient, list) else [transient] * len(cases)
    return [reduce_run(c, str(fmu_path), t) for c, t in zip(cases, transients)]


def same_results(a: list[dict], b: list[dict]) -> bool:
    """Bit-for-bit equality of two lists of reduced runs."""
    if len(a) != len(b):
        return False
    for x, y in zip(a, b):
        if x["label"] != y["label"] or x["metrics"] != y["metrics"]:
            return False
        for part in ("spectra", "last", "orbit", "full"):
            if x[part].keys() != y[part].keys():
                return False
            if not all(np.array_equal(x[part][k], y[part][k]) for k in x[part]):
                return False
    return True
