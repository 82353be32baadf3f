"""docs/model.md §10: the characteristic lines appear in the acceleration spectra of the
studies that should show them, simulated through the FMU (fmpy)."""

import math

import pytest

from sabb_studies import analysis
from sabb_studies.simulate import Case
from sabb_studies.sweep import reduce_run

WS = 50.0
WC = analysis.cage_ratio(2.965) * WS  # Table 2's f_or
HZ = 1 / (2 * math.pi)


def spectra_of(fmu_path, **parameters):
    case = Case(
        label="lines",
        parameters=tuple(sorted(({"e": 0.02} | parameters).items())),
        force=(0.0, 8000.0, 1000.0),
        omega=WS,
        duration=5.0,
        output_interval=1e-3,
    )
    return reduce_run(case, fmu_path, transient=1.0)["spectra"]


def line_in(s, hz, axes="xyz"):
    return [ax for ax in axes if analysis.has_line(s["freq"], s[f"a_{ax}"], hz)]


def test_model_md_frequencies():
    assert round(WS * HZ, 2) == 7.96
    assert round(WC * 11 * HZ, 1) == 34.9
    assert [round(WC * n * HZ, 1) for n in (13, 14)] == [41.2, 44.4]
    assert abs(WC * 12 * HZ - 38.0) < 0.1
    assert round((WS - WC) * 11 * HZ, 1) == 52.6 and round((WS - WC) * 22 * HZ, 1) == 105.3


@pytest.mark.parametrize("n_b", [11, 12, 13, 14])
def test_ball_passage_line(fmu_path, n_b):
    s = spectra_of(fmu_path, N_b=n_b)
    assert line_in(s, WC * n_b * HZ), f"no ball passage line for N_b = {n_b}"
    assert line_in(s, WS * HZ), "no shaft rotation line"


@pytest.mark.parametrize("n_irw", [5, 7])
def test_inner_wave_passage_and_sidebands(fmu_path, n_irw):
    s = spectra_of(fmu_path, P_irw=1e-6, N_irw=n_irw)
    assert line_in(s, WS * n_irw * HZ), f"no inner wave passage line for N_irw = {n_irw}"
    if n_irw == 7:
        for hz in ((WC * 11 - WS) * HZ, (WC * 11 + WS) * HZ, (WS * 7 - WS) * HZ, (WS * 7 + WS) * HZ):
            assert line_in(s, hz), f"no sideband at {hz:.1f} Hz"


def test_waviness_at_n_b_and_twice_n_b_lobes(fmu_path):
    s = spectra_of(fmu_path, P_irw=1e-6, N_irw=11)
    assert line_in(s, (WS - WC) * 11 * HZ, "z")
    s = spectra_of(fmu_path, P_irw=1e-6, N_irw=22)
    hz = (WS - WC) * 22 * HZ
    assert line_in(s, hz, "yz") == ["y", "z"]
    assert line_in(s, hz - WS * HZ, "x") and line_in(s, hz + WS * HZ, "x")


def test_outer_waviness_has_no_wave_passage_line(fmu_path):
    s = spectra_of(fmu_path, P_orw=1e-6, N_orw=7)
    assert line_in(s, WS * 7 * HZ) == []


def test_the_line_detector_rarely_confirms_a_line_that_is_not_there(fmu_path):
    # These spectra are dense (lines of many combinations in every 8 Hz): at frequencies
    # drawn at random, away from the low-order combinations, the detector must find a line
    # at most 1 % of the time, and still find the lines the studies name (tests above).
    cases = [{}, {"P_irw": 1e-6, "N_irw": 7}, {"P_orw": 1e-6, "N_orw": 7}, {"N_b": 13}]
    spectra = []
    for parameters in cases:
        s = spectra_of(fmu_path, **parameters)
        bases = analysis.base_frequencies(WS, {"N_b": 11, "f_or": 2.965} | parameters)
        spectra += [(s["freq"], s[f"a_{ax}"], bases) for ax in "xyz"]
    rate = analysis.false_alarm_rate(spectra, 5.0, 150.0, trials=400)
    assert rate["tested"] > 1500
    assert rate["rate"] <= 0.01, rate
