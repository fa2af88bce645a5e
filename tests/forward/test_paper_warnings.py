"""The paper model's validity warnings, on either side of each threshold.

Each ride is built so that the warned quantity takes a known value in closed form (and
its extreme at a known place), a thousandth on either side of its threshold:

- ``paper-h-sigma``, |h_σ| > 0.3: h = 0.5 + b·s has h_σ = b everywhere;
- ``paper-rho-p``, 1 − hκ − h_σ²/2 < 0.1: a constant h on a circle of radius R from s = 0
  gives 1 − h/R there (and 1 on the vert);
- ``paper-lever``, |R × P_σ|/(|R||P_σ|) < 0.05: at the start the CoM moves along +x, so
  with the origin at (D, h − ε) the ratio is ε/√(D² + ε²); the path then turns up, away
  from the origin's direction, and the ratio only grows.

The thresholds are the documented ones, written here, not read from the code.
"""

from __future__ import annotations

import math

import pytest

from halfpipe_cli.forward.simulation import simulate

H_SIGMA_LIMIT = 0.3
DENOMINATOR_LIMIT = 0.1
LEVER_LIMIT = 0.05
RADIUS = 3.5  # the default quarter pipe's


def paper_ride(**options):
    return simulate(model="paper", **options)["paper"]


def warning(result, code):
    return next((w for w in result.warnings if w.code == code), None)


@pytest.mark.parametrize(("factor", "warns"), [(1 - 1e-3, False), (1 + 1e-3, True)])
def test_h_sigma_threshold(factor, warns):
    slope = H_SIGMA_LIMIT * factor
    result = paper_ride(h=f"0.5 + {slope!r}*s", contact="bilateral")
    found = warning(result, "paper-h-sigma")
    assert (found is not None) is warns
    if warns:
        assert f"reaches {slope:.3g}" in found.message
        assert found.s[0] == 0.0 and found.s[1] == pytest.approx(result.parameters[
            "ramp"]["length"])  # h_sigma = b along the whole ramp


@pytest.mark.parametrize(("factor", "warns"), [(1 + 1e-3, False), (1 - 1e-3, True)])
def test_rho_p_threshold(factor, warns):
    h = RADIUS * (1 - DENOMINATOR_LIMIT * factor)   # 1 - h/R = 0.1 * factor
    result = paper_ride(h=repr(h))
    found = warning(result, "paper-rho-p")
    assert (found is not None) is warns
    if warns:
        assert found.s[0] == 0.0
        assert f"down to {DENOMINATOR_LIMIT * factor:.3g}" in found.message


@pytest.mark.parametrize(("factor", "warns"), [(1 + 1e-3, False), (1 - 1e-3, True)])
def test_lever_threshold(factor, warns):
    distance, h = 10.0, 0.8
    offset = distance * math.tan(math.asin(LEVER_LIMIT * factor))
    result = paper_ride(h=repr(h), origin=f"{distance!r},{h - offset!r}")
    found = warning(result, "paper-lever")
    assert (found is not None) is warns
    if warns:  # only at the start, where the ratio is smallest
        assert found.s == (0.0, 0.0)
        assert f"down to {LEVER_LIMIT * factor:.3g}" in found.message


def test_paper_lever_warning_fires_and_says_where():
    distance, h = 10.0, 0.8
    offset = distance * math.tan(math.asin(0.01))
    result = paper_ride(h=repr(h), origin=f"{distance!r},{h - offset!r}")
    found = warning(result, "paper-lever")
    assert found is not None and "nearly singular" in found.message
    assert found.s[0] == 0.0 < found.s[1]   # below 0.05 for a while after the start
    assert found.position[0] == pytest.approx(0.0, abs=1e-12)


def test_the_exact_model_gives_none_of_them():
    result = simulate(h=f"0.5 + {H_SIGMA_LIMIT * 1.1!r}*s", contact="bilateral")["exact"]
    assert not {w.code for w in result.warnings} & {"paper-h-sigma", "paper-rho-p",
                                                    "paper-lever"}
