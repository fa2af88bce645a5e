"""The rider's speed check (run --speed-check): a skid at each centre line back to the
first climb's speed, booked as work; the books still close and every hit is the first."""

from __future__ import annotations

import pytest

from halfpipe_cli.forward.runs import run
from tests.conftest import run_cli
from tests.forward.test_run import LEVEL, energy_residuals

TIGHT = {"integrator": "native", "rtol": 1e-12, "atol": 1e-12}


def test_a_run_that_gains_speed_repeats_its_first_hit_and_books_the_skid():
    """The carved preset gains energy every hit (docs/forward.md); checked back to the
    first climb's start state, every climb is the first one again, hit for hit, and the
    skid's work (< 0) closes the books at every exit."""
    result = run(preset="superpipe-run", speed_check=True, hits=5, length=1e5, **TIGHT)
    first = result.hits[0]
    assert first.work["speed_check"] == 0.0
    for hit in result.hits[1:]:
        assert hit.vertical_speed == pytest.approx(first.vertical_speed, rel=1e-9)
        assert hit.axial_speed == pytest.approx(first.axial_speed, rel=1e-9)
        assert hit.air_height == pytest.approx(first.air_height, rel=1e-9)
    skid = [hit.work["speed_check"] for hit in result.hits]
    assert all(b < a for a, b in zip(skid, skid[1:]))
    assert max(abs(r) for r in energy_residuals(result)) < 1e-9
    assert result.parameters["run"]["speed_check"] is True


def test_a_run_that_loses_speed_never_checks_it():
    """Friction on the level pipe: each centre line is slower than the first, so the
    check takes nothing and the run is the unchecked one."""
    options = {"v0": 18.0, "hits": 3, "friction": 0.02, "drag_area": 0.2, **LEVEL}
    checked, free = run(speed_check=True, **options), run(**options)
    assert all(hit.work["speed_check"] == 0.0 for hit in checked.hits)
    assert [h.air_height for h in checked.hits] == [h.air_height for h in free.hits]


def test_scenario_speed_check_must_be_true_or_false(tmp_path):
    scenario = tmp_path / "bad.toml"
    scenario.write_text('[run]\nspeed_check = "yes"\n')
    done = run_cli("run", "--scenario", str(scenario))
    assert done.returncode == 2
    assert "[run].speed_check" in done.stderr.decode()

