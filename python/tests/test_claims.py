"""The claim vocabulary reads line frequencies as arithmetic, never as code, and takes
the rotor's parameters from the run."""

import math

import pytest

from sabb_studies import claims


def test_line_frequencies_are_arithmetic_in_the_runs_speeds():
    # docs/model.md §10: (ω_s − ω_c)·N_irw at N_irw = 11 is 52.6 Hz; f_or moves ω_c.
    assert claims._frequency("(ws - wc)*value", 50.0, 11, 2.965) == pytest.approx(52.645, abs=1e-3)
    assert claims._frequency("wc*11 - ws", 50.0, 0, 2.965) == pytest.approx(34.890 - 7.958, abs=1e-3)
    assert claims._frequency("-ws + 2*pi/pi*ws", 50.0, 0, 2.965) == pytest.approx(50.0 / (2 * math.pi))
    assert claims._frequency("wc*value", 50.0, 1, 3.5) != claims._frequency("wc*value", 50.0, 1, 2.965)


@pytest.mark.parametrize("expression", ["__import__('os').system('true')", "ws.real", "ws**2", "[ws][0]", "f(ws)", "x"])
def test_anything_but_arithmetic_is_refused(expression):
    with pytest.raises(ValueError, match="only numbers"):
        claims._frequency(expression, 50.0, 1.0, 2.965)


class _Study:
    inputs = {"F_y": 200.0}


def test_the_unbalance_speed_uses_the_runs_mass_gravity_and_eccentricity():
    p = {"M": 2.0, "g": 9.81, "e": 0.02}
    assert claims.unbalance_speed(_Study, p) == pytest.approx(math.sqrt((200 + 2 * 9.81) / (2 * 0.02)))
    assert claims.unbalance_speed(_Study, p | {"M": 4.0}) < claims.unbalance_speed(_Study, p)
    assert claims.unbalance_speed(_Study, p | {"e": 0.0}) == math.inf
