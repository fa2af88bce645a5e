"""``halfpipe optimise --tradeoff``: the Pareto fronts of air height against the load
limit, the width and the snow volume are monotone, every point holds its limit under
exact physics (and reaches it where it binds), bad ranges are usage errors (exit 2) and
a limit no ramp can hold a solver failure (exit 1)."""

from __future__ import annotations

import csv
import json
import re

import numpy as np
import pytest

from halfpipe_cli.design.cross_section import of_ramp
from halfpipe_cli.design.tradeoff import _design, parse_tradeoff, tradeoff
from halfpipe_cli.errors import InputError
from tests.conftest import run_cli

SMALL = {"basis": 8, "refine": 0, "starts": 1}


@pytest.fixture(scope="module")
def front():
    return tradeoff("max-load=4:7:4", **SMALL)


def test_front_is_monotone_and_each_point_holds_its_limit(front):
    values = [p.value for p in front.points]
    assert values == pytest.approx([4.0, 5.0, 6.0, 7.0])
    air = np.array([p.air_height for p in front.points])
    # A looser load limit admits every ramp of a tighter one: never less air.
    assert np.all(np.diff(air) >= 0)
    for point in front.points:
        assert point.candidate.check.exact.max_normal_load_g <= point.value * (1 + 1e-6)
    # Pumping work bounds the gain: more allowed load, more work, more air.
    work = [p.to_dict()["pumping_work"] for p in front.points]
    assert np.all(np.diff(work) >= -1e-9 * max(work))


def test_front_outputs(front, tmp_path):
    data = front.to_dict()
    assert data["tradeoff"] == "max-load" and len(data["front"]) == 4
    target = tmp_path / "front.csv"
    front.write_csv(target)
    rows = list(csv.DictReader(target.open()))
    assert [float(r["max-load"]) for r in rows] == pytest.approx([4.0, 5.0, 6.0, 7.0])
    assert [float(r["air_height"]) for r in rows] == pytest.approx(
        [p.air_height for p in front.points], rel=1e-15)


@pytest.mark.parametrize("text", ["max-load=7:4:3", "max-load=4:4:3", "max-load=4:7:1",
                                  "depth=1:2:3", "width=5:3:3", "snow-volume=3:3:2",
                                  "max-load=4:7", "max-load=a:7:3",
                                  "max-load=-1:7:3", "max-load=4:nan:3"])
def test_bad_ranges_are_input_errors(text):
    with pytest.raises(InputError):
        parse_tradeoff(text)


def test_cli_front_and_bad_range(tmp_path):
    bad = run_cli("optimise", "--tradeoff", "max-load=7:4:3", "--quiet")
    assert bad.returncode == 2 and b"empty or decreasing" in bad.stderr
    assert b"Traceback" not in bad.stderr
    out = tmp_path / "front.json"
    good = run_cli("optimise", "--tradeoff", "max-load=4:5:2", "--basis", "8", "--refine", "0",
                   "--starts", "1", "--quiet", "--json", str(out), "--plot",
                   str(tmp_path / "front.png"))
    assert good.returncode == 0, good.stderr
    assert (tmp_path / "front.png").stat().st_size > 0
    data = json.loads(out.read_text())
    assert [p["value"] for p in data["front"]] == [4.0, 5.0]
    assert data["front"][1]["air_height"] >= data["front"][0]["air_height"]


# The default problem (H = 4 m, 5 g): its free optimum is 5.17 m wide and holds 3.55 m^3/m
# of snow, so the tighter limits of these ranges bind and the loosest does not.
GEOMETRY = {"width": ("width=3.5:5.5:3", "width"),
            "snow-volume": ("snow-volume=2.6:3.8:3", "snow_volume")}


@pytest.fixture(scope="module", params=sorted(GEOMETRY))
def geometry_front(request):
    text, key = GEOMETRY[request.param]
    return tradeoff(text, **SMALL), key


def test_geometry_front_is_monotone_and_each_point_holds_its_limit(geometry_front):
    front, key = geometry_front
    air = np.array([p.air_height for p in front.points])
    assert np.all(np.diff(air) >= 0)
    rows = front.rows()
    for point, row in zip(front.points, rows, strict=True):
        # Measured on the ramp ridden, by its own quadrature (not the optimiser's).
        measured = of_ramp(_design(point.candidate).ramp())[key]
        assert row[key] == measured
        residual = point.value - measured
        assert residual >= -1e-9 * point.value
        if row["limit_active"]:
            assert abs(residual) <= 1e-6 * point.value
        assert point.candidate.check.exact.max_normal_load_g <= 5.0 * (1 + 1e-6)
    # The tightest limit binds: a ramp with less width or snow than the free optimum's.
    assert rows[0]["limit_active"] and abs(rows[0][key] - front.points[0].value) <= 1e-6
    assert "not reached" in front.table().splitlines()[-1]
    # Where the limit does not bind, the optimum is the free one: no looser limit gains.
    free = [p.air_height for p, r in zip(front.points, rows, strict=True)
            if not r["limit_active"]]
    assert free and air[0] < free[0]


def test_geometry_front_outputs(geometry_front, tmp_path):
    front, key = geometry_front
    data = front.to_dict()
    assert data["tradeoff"] == front.name and key in data["definitions"]
    target = tmp_path / "front.csv"
    front.write_csv(target)
    rows = list(csv.DictReader(target.open()))
    limit_column = "width_limit" if front.name == "width" else front.name
    assert [float(r[limit_column]) for r in rows] == pytest.approx(
        [p.value for p in front.points], rel=1e-15)
    assert [float(r[key]) for r in rows] == pytest.approx(
        [p[key] for p in data["front"]], rel=1e-15)


def test_cli_geometry_fronts_and_bad_names(tmp_path):
    unknown = run_cli("optimise", "--tradeoff", "depth=1:2:3", "--quiet")
    assert unknown.returncode == 2 and b"unknown trade-off 'depth'" in unknown.stderr
    empty = run_cli("optimise", "--tradeoff", "snow-volume=3:3:2", "--quiet")
    assert empty.returncode == 2 and b"empty or decreasing" in empty.stderr
    twice = run_cli("optimise", "--tradeoff", "width=3:5:2", "--width", "4", "--quiet")
    assert twice.returncode == 2 and b"--width" in twice.stderr
    small = run_cli("optimise", "--tradeoff", "width=1:2:2", "--basis", "8", "--refine", "0",
                    "--starts", "1", "--quiet")
    # A width too small: exit 1, naming the limit and why no ramp holds it.
    assert small.returncode == 1
    assert re.search(rb"--tradeoff width = 1 m: .*no feasible ramp", small.stderr)
    assert b"Traceback" not in unknown.stderr + empty.stderr + twice.stderr + small.stderr
    out = tmp_path / "front.json"
    good = run_cli("optimise", "--tradeoff", "snow-volume=2.8:3.2:2", "--basis", "8",
                   "--refine", "0", "--starts", "1", "--quiet", "--json", str(out),
                   "--plot", str(tmp_path / "front.png"))
    assert good.returncode == 0, good.stderr
    assert (tmp_path / "front.png").stat().st_size > 0
    data = json.loads(out.read_text())
    assert [p["value"] for p in data["front"]] == [2.8, 3.2]
    assert all(p["snow_volume"] <= p["value"] * (1 + 1e-9) for p in data["front"])
    assert data["front"][1]["air_height"] >= data["front"][0]["air_height"]
