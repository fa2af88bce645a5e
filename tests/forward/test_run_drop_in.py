"""A run that starts with a drop-in from the left wall's lip: the frictionless level pipe's
closed forms (by energy and time reversal), the carved line's default heading, the energy
books at every exit, bad input."""

from __future__ import annotations

import math

import pytest

from halfpipe_cli.forward.runs import run
from tests.conftest import run_cli
from tests.forward.test_run import HALF_FLAT, LEVEL, VERT, R, climb_time, energy_residuals

G, H = 9.81, 0.9


def test_level_frictionless_drop_in_first_exit_from_energy():
    """Constant h, no friction: the drop from the left lip and the climb of the right wall
    are each other's time reversal. The CoM starts at the lip's height, h in from the left
    wall; the first exit leaves at √(v0² + 2g(y_start − y_exit)) = v0, after twice the climb
    from the centre line at v_c = √(v0² + 2g(R + V − h)); every hit is the first."""
    v0 = 3.0
    result = run(v0=v0, hits=3, start="drop-in", **LEVEL)
    x0, y0, z0 = result.start_position
    assert (x0, y0, z0) == pytest.approx((-(HALF_FLAT + R - H), R + VERT, 0.0), abs=1e-9)
    assert result.start_speed == pytest.approx(v0)
    v_c = math.sqrt(v0**2 + 2 * G * (R + VERT - H))
    first = result.hits[0]
    assert first.wall == "right"
    assert first.vertical_speed == pytest.approx(
        math.sqrt(v0**2 + 2 * G * (y0 - first.position[1])), rel=1e-9)
    assert first.vertical_speed == pytest.approx(v0, rel=1e-9)
    assert first.time == pytest.approx(2 * climb_time(v_c, G), rel=1e-9)
    for hit in result.hits:
        assert hit.air_height == pytest.approx(v0**2 / (2 * G), rel=1e-8)
    assert result.parameters["run"]["start"] == "drop-in"


def test_drop_in_carved_default_line_crosses_the_flat_at_the_energy_heading():
    """Frictionless level pipe, carved line at its default angle for a drop-in,
    atan2(v_c, w0) with v_c = √(v0² + 2g(y_lip − h)) the drop's speed across by energy:
    on the flat the board's line is the CoM's heading, so the CoM crosses the centre line
    with vx/vz = v_c/w0; the speed there is the energy book's (the edge's work on the CoM
    is booked as pumping, physics.md §6)."""
    v0, w0 = 1.0, 4.0
    result = run(v0=v0, axial_speed=w0, hits=1, start="drop-in", line="carve", **LEVEL)
    tr = result.trajectory
    drop = (tr.phase == "descent") & (tr.hit == 1)
    v_c = math.sqrt(v0**2 + 2 * G * (R + VERT - H))
    assert result.parameters["model"]["line_angle"] == pytest.approx(
        math.degrees(math.atan2(v_c, w0)), rel=1e-12)
    assert tr.x[drop][-1] == pytest.approx(0.0, abs=1e-9)
    assert tr.vx[drop][-1] / tr.vz[drop][-1] == pytest.approx(v_c / w0, rel=1e-9)
    assert max(abs(r) for r in energy_residuals(result)) < 1e-9


def test_drop_in_energy_books_close_at_every_exit_on_snow_carved():
    result = run(preset="superpipe-run", v0=0.5, start="drop-in", hits=4, length=1e5,
                 rtol=1e-12, atol=1e-12, integrator="native")
    assert len(result.hits) == 4
    assert max(abs(r) for r in energy_residuals(result)) < 1e-9
    assert result.hits[0].work["friction"] < 0  # the drop's friction is in the first books


def test_drop_in_too_slow_for_the_far_wall_stalls_there():
    """With friction a drop from the lip cannot climb back to the same height."""
    result = run(preset="superpipe", pump="none", pump_params=["h_const=0.9"], v0=0.5,
                 friction=0.05, start="drop-in", hits=2, integrator="native")
    assert result.outcome == "stalled" and result.hits == ()
    assert result.end["phase"] == "climb" and result.end["hit"] == 1


@pytest.mark.parametrize(("args", "named"), [
    (("--start", "sideways"), "--start"),
    (("--start", "drop-in", "--v0", "0"), "--v0"),
])
def test_bad_start_exits_2_naming_it(tmp_path, args, named):
    out = tmp_path / "run.json"
    done = run_cli("run", *args, "--json", str(out))
    assert done.returncode == 2, done.stderr.decode()
    assert named in done.stderr.decode() and "Traceback" not in done.stderr.decode()
    assert not out.exists()


def test_scenario_start_key_is_checked(tmp_path):
    scenario = tmp_path / "bad.toml"
    scenario.write_text('[run]\nstart = "top"\n')
    done = run_cli("run", "--scenario", str(scenario))
    assert done.returncode == 2
    assert "[run].start" in done.stderr.decode()
