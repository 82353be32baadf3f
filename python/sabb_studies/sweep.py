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

from scipy import signal

from . import analysis
from .simulate import OUTPUTS, Case, parameters_of, run

INPUTS = ("F_x", "F_y", "F_z", "omega_s")


@dataclass(frozen=True)
class Regime:
    """A damping regime a study runs in: σ and any other parameters (the damping law)."""

    parameters: tuple[tuple[str, float], ...]
    #: The runs' duration in this regime (s), if not the study's.
    duration: float | None = None

    @classmethod
    def parse(cls, entry: float | dict) -> "Regime":
        """``0.0025``, or a table such as ``{sigma = 0.0025, damping_law = 1, duration = 3}``:
        parameters of the FMU, and optionally a shorter duration for a costly regime."""
        values = {"sigma": float(entry)} if isinstance(entry, (int, float)) else {k: float(v) for k, v in entry.items()}
        if "sigma" not in values:
            raise ValueError(f"a regime needs sigma: {entry!r}")
        duration = values.pop("duration", None)
        return cls(tuple(sorted(values.items())), duration)

    @property
    def sigma(self) -> float:
        return dict(self.parameters)["sigma"]

    @property
    def secant(self) -> bool:
        return dict(self.parameters).get("damping_law", 0.0) == 1.0

    @property
    def tag(self) -> str:
        """stiff, light (or σ…), with _secant for the regularised secant damping law."""
        s = self.sigma
        base = "stiff" if s >= 1e-3 else "light" if s <= 1e-4 else f"sigma{s:g}"
        extra = [f"{k}{v:g}" for k, v in self.parameters if k not in ("sigma", "damping_law")]
        return "_".join([base, *(["secant"] if self.secant else []), *extra])

    @property
    def label(self) -> str:
        s = self.sigma
        text = ("stiff (σ = 0.0025 s, Table 2: overdamped, no natural-frequency peaks)" if s == 0.0025 else
                "lightly damped (σ = 2.5e-5 s: natural frequencies show)" if s == 2.5e-5 else f"σ = {s:g} s")
        law = "regularised secant damping law" if self.secant else "tangent damping law"
        others = ", ".join(f"{k} = {v:g}" for k, v in self.parameters if k not in ("sigma", "damping_law"))
        return f"{text}, {law}" + (f", {others}" if others else "") + (
            f", runs of {self.duration:g} s" if self.duration else "")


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
    regimes: list[Regime]
    inputs: dict[str, float]
    parameters: dict[str, float]
    claims: list[dict] = field(default_factory=list)
    spectra_at: list[float] = field(default_factory=list)
    #: Outputs recorded besides simulate.OUTPUTS (each costs a call per communication step).
    extra_outputs: list[str] = field(default_factory=list)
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
            regimes=[Regime.parse(r) for r in spec.get("regimes", [0.0025])],
            inputs={k: float(v) for k, v in inputs.items() if k in INPUTS},
            parameters={k: float(v) for k, v in spec.get("parameters", {}).items()},
            claims=spec.get("claim", []),
            spectra_at=[float(v) for v in spec.get("spectra_at", [])],
            extra_outputs=list(spec.get("extra_outputs", [])),
            omega_rate=float(spec.get("inputs", {}).get("omega_rate", 0.0)),
            source=str(path),
        )

    def cases(self) -> list[Case]:
        """Every (regime, value) combination, regime-major."""
        out = []
        for regime in self.regimes:
            for value in self.values:
                inputs = dict(self.inputs)
                params = dict(self.parameters) | dict(regime.parameters)
                if self.sweep in INPUTS:
                    inputs[self.sweep] = value
                elif self.sweep:
                    params[self.sweep] = value
                out.append(
                    Case(
                        label=f"{self.name} {regime.tag} {self.sweep}={value:g}",
                        parameters=tuple(sorted(params.items())),
                        force=(inputs["F_x"], inputs["F_y"], inputs["F_z"]),
                        omega=inputs["omega_s"],
                        omega_rate=self.omega_rate,
                        duration=regime.duration or self.duration,
                        output_interval=self.output_interval,
                        outputs=(*OUTPUTS, *self.extra_outputs),
                        meta=(("regime", regime.tag), ("sigma", regime.sigma), ("value", value)),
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
    spectra, welch = {}, {}
    for ax in analysis.AXES:
        freq, amp = analysis.amplitude_spectrum(steady[f"a_{ax}"], dt)
        spectra["freq"] = freq
        spectra[f"a_{ax}"] = amp
        welch["freq"], welch[f"a_{ax}"] = analysis.resonance_envelope(steady[f"a_{ax}"], dt)
    t = result["time"]
    # Two shaft revolutions at the final speed (0.25 s at 50 rad/s), at least 0.1 s.
    revolutions = 2.0 * 2.0 * np.pi / case.omega if case.omega > 0 else 0.25
    last = t >= t[-1] - max(revolutions, 0.1) - 1e-12
    orbit = t >= t[-1] - 1.0 - 1e-12
    return {
        "label": case.label,
        "regime": meta.get("regime"),
        "sigma": meta.get("sigma"),
        "value": meta.get("value"),
        "parameters": parameters,
        "metrics": analysis.metrics(steady, parameters, dt, welch),
        "static": {k: float(result[k][0]) for k in ("kt_x", "kt_y", "kt_z", "delta_x", "delta_y", "delta_z")},
        "spectra": spectra,
        "welch": welch,
        "last": {k: v[last] for k, v in result.items()},
        "orbit": {k: result[k][orbit] for k in ("delta_x", "delta_y", "delta_z")},
        "full": decimated(result, max(1, int(round(1e-3 / dt)))),
    }


def decimated(result: dict[str, np.ndarray], q: int) -> dict[str, np.ndarray]:
    """Every q-th sample, each continuous series low-pass filtered first (scipy's
    polyphase FIR resampling, zero phase), so that the accelerations are not aliased; the
    series are extended by their end values, not by zeros, so that the ends carry no
    filter transient. Time, the angle and the loaded-ball counts are sampled as they are."""
    if q == 1:
        return dict(result)
    plain = ("time", "n_loaded_1", "n_loaded_2", "theta_s")
    return {k: v[::q].copy() if k in plain else signal.resample_poly(v, 1, q, padtype="edge")
            for k, v in result.items()}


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
        if x["label"] != y["label"] or x["metrics"].keys() != y["metrics"].keys():
            return False
        # NaN (a spectral peak outside the band) equals NaN here: bit-for-bit equality.
        if not np.array_equal([x["metrics"][k] for k in x["metrics"]], [y["metrics"][k] for k in x["metrics"]], equal_nan=True):
            return False
        if x["static"] != y["static"]:
            return False
        for part in ("spectra", "welch", "last", "orbit", "full"):
            if x[part].keys() != y[part].keys():
                return False
            if not all(np.array_equal(x[part][k], y[part][k]) for k in x[part]):
                return False
    return True
