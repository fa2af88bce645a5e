"""``air_height`` through the CLI: the CoM's apex above the lip's height in every verb.

A rider thrown off the ramp before the lip flies from the take-off state; the apex of
that flight is y + v_y^2/(2g), and the air height is that apex minus the lip's height H
(negative when it stays below the lip). At a vertical lip the CoM is at the lip's height
and the air height is v_y^2/(2g).
"""

from __future__ import annotations

import csv
import io
import json

import pytest

from tests.conftest import run_cli

G = 9.81
#: The default preset's quarter pipe: radius 3.5 m, no flat, 0.5 m of vert.
LIP_HEIGHT = 3.5 + 0.5
THROWN_OFF = ("--h", "0.7 + 0.3*tanh(y - 1.5)")  # still standing up on the vert


def _ok(*args: str):
    result = run_cli(*args)
    assert result.returncode == 0, result.stderr.decode()
    return result.stdout.decode()


def test_a_thrown_off_ride_reports_its_apex_above_the_lip():
    ride = json.loads(_ok("simulate", *THROWN_OFF, "--json", "-"))
    rows = list(csv.DictReader(io.StringIO(_ok("simulate", *THROWN_OFF, "--csv", "-"))))
    assert ride["left_ramp"] is not None and not ride["reached_lip"]
    takeoff = rows[-1]  # the trajectory ends where the rider leaves the ramp
    assert float(takeoff["t"]) == pytest.approx(ride["left_ramp"]["time"], abs=1e-12)
    y, vy = float(takeoff["com_y"]), float(takeoff["com_vy"])
    assert y < LIP_HEIGHT  # thrown off below the lip
    apex_above_lip = y + max(vy, 0.0) ** 2 / (2 * G) - LIP_HEIGHT
    assert ride["exit"]["air_height"] == pytest.approx(apex_above_lip, rel=1e-9)
    assert ride["exit"]["lip_height"] == pytest.approx(LIP_HEIGHT, rel=1e-12)
    # Not the rise above the take-off point, which is larger by the take-off's depth.
    assert ride["exit"]["air_height"] < vy**2 / (2 * G) - 0.4
    assert ride["exit"]["air_height"] == pytest.approx(2.29, abs=0.005)  # the figure


def test_the_summary_says_thrown_off_at_s():
    table = _ok("simulate", *THROWN_OFF)
    ride = json.loads(_ok("simulate", *THROWN_OFF, "--json", "-"))
    assert f"thrown off at s = {ride['left_ramp']['s']:.4g} m" in table
    assert "above the lip's height (4 m)" in table


def test_a_ride_to_a_vertical_lip_has_air_v_y_squared_over_2g():
    ride = json.loads(_ok("simulate", "--pump", "none", "--json", "-"))
    assert ride["reached_lip"]
    vy = ride["exit"]["vertical_speed"]
    assert ride["exit"]["position"][1] == pytest.approx(LIP_HEIGHT, abs=1e-12)
    assert ride["exit"]["air_height"] == pytest.approx(vy**2 / (2 * G), rel=1e-12)


def test_a_ride_that_stays_below_the_lip_has_negative_air():
    ride = json.loads(_ok("simulate", "--v0", "3", "--pump", "none", "--json", "-"))
    assert ride["stalled"]
    # A stall: at rest, so the apex is where the CoM stopped, below the lip.
    assert ride["exit"]["air_height"] == pytest.approx(ride["exit"]["position"][1]
                                                      - LIP_HEIGHT, rel=1e-12)
    assert ride["exit"]["air_height"] < 0


def test_sweep_rows_measure_air_as_simulate_does():
    """A thrown-off and a lip row of a sweep ridden in time equal simulate's native ride
    of the same scenario (h2 = 1.3 throws the default rider off, h2 = 1.0 does not)."""
    rows = {float(r["h2"]): r for r in csv.DictReader(io.StringIO(_ok(
        "sweep", "--grid", "h2=1.0,1.3", "--workers", "1", "--ride-method", "time",
        "--quiet")))}
    for h2, row in rows.items():
        ride = json.loads(_ok("simulate", "--integrator", "native", "--pump", "stand-up",
                              "--pump-param", "h1=0.7", "--pump-param", "y1=0",
                              "--pump-param", "y2=3", "--pump-param", f"h2={h2}",
                              "--json", "-"))
        assert row["outcome"] == ("lip" if ride["reached_lip"] else "left-ramp")
        assert float(row["air_height"]) == pytest.approx(ride["exit"]["air_height"],
                                                         rel=1e-12)
    assert rows[1.3]["outcome"] == "left-ramp" and rows[1.0]["outcome"] == "lip"
    table = _ok("sweep", "--grid", "h2=1.0,1.3", "--workers", "1", "--csv", "/dev/null")
    assert "thrown off at s = " in table


def _exits(node, path=""):
    """Every ``exit`` object in a JSON tree, with where it is."""
    if isinstance(node, dict):
        for key, value in node.items():
            if key == "exit" and isinstance(value, dict):
                yield path, value
            else:
                yield from _exits(value, f"{path}/{key}")
    elif isinstance(node, list):
        for i, value in enumerate(node):
            yield from _exits(value, f"{path}/{i}")


def test_optimise_re_simulations_measure_air_above_the_lip(tmp_path):
    target = tmp_path / "design.json"
    _ok("optimise", "--starts", "1", "--basis", "8", "--quiet", "--json", str(target))
    design = json.loads(target.read_text())
    exits = dict(_exits(design))
    assert {"/exact_check", "/baseline/exact_check"} <= set(exits)
    for where, state in exits.items():
        if state["air_height"] is None:
            continue
        vy = state["velocity"][1]
        apex = state["position"][1] + max(vy, 0.0) ** 2 / (2 * G)
        assert state["lip_height"] == pytest.approx(LIP_HEIGHT, rel=1e-12), where
        assert state["air_height"] == pytest.approx(apex - LIP_HEIGHT, rel=1e-9,
                                                    abs=1e-12), where
    # The energy book (v0, W, the CoM's start and exit) predicts the same air.
    budget = design["comparison"]
    assert budget["air_height_from_energy"] == pytest.approx(budget["air_height"], rel=1e-6)
