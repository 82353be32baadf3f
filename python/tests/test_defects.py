"""Localized defects (docs/model.md §3, Spalls): the fault frequencies, and the envelope
spectra of a spall's fault signature, simulated through the FMU (fmpy), at the fault-signature
conditions: ω_s = 50 rad/s, F = (0, 2000, 40) N, σ = 2.5e-5 s, depth 20 µm, width 0.05 rad."""

import functools

import numpy as np
import pytest

from sabb_studies import defects
from sabb_studies.simulate import Case, run

DT = 1e-4
TRANSIENT = 0.5
BAND = (800.0, 2000.0)
CHANNELS = ("a_x", "a_y", "a_z")


@functools.lru_cache(maxsize=4)
def signature(fmu_path: str, race: str | None, depth: float = 20e-6) -> tuple[dict, float, dict]:
    """Envelope spectra (per channel) of a run with a spall on ``race`` (None: healthy),
    the resolution in Hz, and the fault frequencies of the run's parameters."""
    parameters = {"sigma": 2.5e-5}
    if race:
        parameters |= {f"spall_{race}_depth": depth, f"spall_{race}_width": 0.05}
    case = Case(label=f"spall {race}", parameters=tuple(sorted(parameters.items())), force=(0.0, 2000.0, 40.0),
                omega=50.0, duration=4.5, output_interval=DT, outputs=CHANNELS)
    result = run(case, fmu_path)
    keep = result["time"] >= TRANSIENT
    spectra = {ch: defects.envelope_spectrum(result[ch][keep], DT, BAND) for ch in CHANNELS}
    ff = defects.fault_frequencies(50.0, defects.parameters_of(fmu_path, parameters))
    return spectra, defects.resolution(int(keep.sum()), DT), ff


def lines(spectrum) -> list[tuple[float, float]]:
    return defects.envelope_lines(*spectrum, low=2.0, high=400.0)


def level_at(found: list[tuple[float, float]], hz: float, df: float) -> float:
    """The level of the line within one bin of ``hz``, 0 if there is none."""
    near = [rel for f, rel in found if abs(f - hz) <= df]
    return max(near, default=0.0)


def test_fault_frequencies_follow_the_geometry(fmu_path):
    ff = defects.fault_frequencies(50.0, defects.parameters_of(fmu_path))
    # docs/model.md §3 (Spalls) and §10: BPFO is the ball passage line of the paper, 34.9 Hz.
    assert round(ff["BPFO"], 3) == 34.890 and round(ff["BPFI"], 3) == 52.645
    assert round(ff["FTF"], 3) == 3.172 and round(ff["BSF"], 3) == 18.809
    assert ff["BPFO"] + ff["BPFI"] == pytest.approx(11 * ff["f_s"], rel=1e-14)
    # The parameters are read from the run: 13 balls move every line but FTF.
    ff13 = defects.fault_frequencies(50.0, defects.parameters_of(fmu_path, {"N_b": 13}))
    assert ff13["BPFO"] == pytest.approx(13 / 11 * ff["BPFO"]) and ff13["FTF"] == ff["FTF"]


def test_an_outer_spall_puts_bpfo_on_top_with_its_second_harmonic(fmu_path):
    spectra, df, ff = signature(fmu_path, "or")
    for ch in CHANNELS:
        found = lines(spectra[ch])
        top = found[0][0]
        assert abs(top - ff["BPFO"]) <= df, f"{ch}: the largest envelope line is at {top} Hz, BPFO {ff['BPFO']} Hz"
    # In y (the load's direction, where the spall is) and z the 2nd harmonic is strong;
    # in x it is a small line (the report shows it).
    for ch in ("a_y", "a_z"):
        assert level_at(lines(spectra[ch]), 2 * ff["BPFO"], df) >= 0.3, ch


def test_an_inner_spall_puts_bpfi_on_top_with_shaft_sidebands(fmu_path):
    spectra, df, ff = signature(fmu_path, "ir")
    for ch in CHANNELS:
        found = lines(spectra[ch])
        top = found[0][0]
        assert abs(top - ff["BPFI"]) <= df, f"{ch}: the largest envelope line is at {top} Hz, BPFI {ff['BPFI']} Hz"
        for side in (-1, 1):
            assert level_at(found, ff["BPFI"] + side * ff["f_s"], df) >= 0.3, f"{ch}: BPFI {side:+} f_s"


def test_every_line_above_ten_percent_has_a_name(fmu_path):
    """Every envelope line above 10 % of the largest is a fault line, a harmonic, or a
    shaft-speed sideband; how much that says is measured too (the share of the axis a
    random line would find a name on)."""
    for race in ("or", "ir"):
        spectra, df, ff = signature(fmu_path, race)
        for ch in CHANNELS:
            unnamed = [(f, rel) for f, rel in lines(spectra[ch]) if defects.explain(f, ff, df) is None]
            assert not unnamed, f"{race} {ch}: unexplained lines {unnamed}"
    share = defects.explained_fraction(ff, 2.0, 400.0, df)
    assert 0.0 < share < 0.5, share


def test_a_healthy_bearing_has_no_fault_signature(fmu_path):
    """The control: without a spall, the envelope has nothing near the fault lines'
    level, so the lines above are the spall's."""
    healthy, df, ff = signature(fmu_path, None)
    for race, line in (("or", "BPFO"), ("ir", "BPFI")):
        spalled, _, _ = signature(fmu_path, race)
        for ch in CHANNELS:
            f, a = spalled[ch]
            near = np.abs(f - ff[line]) <= df
            fault = a[near].max()
            h_f, h_a = healthy[ch]
            band = (h_f >= 2.0) & (h_f <= 400.0)
            assert h_a[band].max() < 0.05 * fault, f"{ch}: healthy {h_a[band].max()} vs {line} {fault}"


def test_the_signature_grows_with_depth(fmu_path):
    shallow, df, ff = signature(fmu_path, "or", 5e-6)
    deep, _, _ = signature(fmu_path, "or", 20e-6)
    for ch in CHANNELS:
        at = lambda s: s[ch][1][np.abs(s[ch][0] - ff["BPFO"]) <= df].max()  # noqa: E731
        assert at(deep) > 1.5 * at(shallow), ch


def test_a_users_copy_of_the_defect_study_runs_and_writes_its_section(fmu_path, tmp_path):
    """The study file is the interface: a trimmed copy of defects/spalls.toml runs on Dask
    and writes the figures, the CSV and a section whose every line has its name."""
    spec = (defects.DEFECT_STUDIES / "spalls.toml").read_text()
    trimmed = (spec.replace("duration = 4.5", "duration = 1.2").replace("regimes = [0.0025, 2.5e-5]", "regimes = [2.5e-5]")
               .replace("depths = [5e-6, 10e-6, 20e-6, 40e-6]", "depths = [10e-6, 20e-6]")
               .replace("widths = [0.02, 0.05, 0.1, 0.2]", "widths = [0.05, 0.1]"))
    assert trimmed.count("1.2") and "regimes = [2.5e-5]" in trimmed, "the shipped study file changed shape"
    path = tmp_path / "my_spalls.toml"
    path.write_text(trimmed)
    study = defects.DefectStudy.load(path)
    assert len(study.cases()) == 2 * 3, "per race: two depths, and one more width"
    section = defects.defect_section(path, tmp_path / "out", fmu_path, workers=1)
    for name in section["files"]:
        assert (tmp_path / "out" / name).stat().st_size > 1000, name
    assert {"spalls_light_envelope.png", "spalls_light_series.png", "spalls_light_sweeps.png", "spalls.csv"} <= set(section["files"])
    assert "BPFO = 34.890 Hz" in section["html"] and "BPFI = 52.645 Hz" in section["html"]
    rows = np.loadtxt(tmp_path / "out" / "spalls.csv", delimiter=",", skiprows=1)
    assert rows.shape == (6, 8) and np.all(rows[:, 7] > 0.0), "race, σ, depth, width, three RMS, Q_max per run"
