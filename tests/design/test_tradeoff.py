"""``halfpipe optimise --tradeoff``: the Pareto front of air height against the load
limit is monotone, every point holds its limit under exact physics, and bad ranges are
usage errors (exit 2)."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from halfpipe_cli.design.tradeoff import parse_tradeoff, tradeoff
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
                                  "width=1:2:3", "max-load=4:7", "max-load=a:7:3",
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
