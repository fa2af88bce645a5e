"""``halfpipe run`` from the command line: its outputs, and bad input refused with exit 2
naming the problem, no traceback and nothing written."""

from __future__ import annotations

import csv
import json
import math

import pytest

from tests.conftest import run_cli

FAST = ("--integrator", "native")


def test_run_writes_json_csv_and_figure(tmp_path):
    """Two hits on the run preset: the JSON has the issue's keys per hit, the CSV the
    trajectory through both walls, the figure is a PNG; exit 0 with the summary."""
    out = tmp_path / "run.json"
    table = tmp_path / "run.csv"
    figure = tmp_path / "run.png"
    done = run_cli("run", "--hits", "2", *FAST, "--json", str(out), "--csv", str(table),
                   "--plot", str(figure))
    assert done.returncode == 0, done.stderr.decode()
    assert b"hit" in done.stdout and b"stopped after its last hit" in done.stdout
    data = json.loads(out.read_text())
    assert data["outcome"] == "hits" and len(data["hits"]) == 2
    assert set(data["start"]) == {"speed", "position"}
    first = data["hits"][0]
    for key in ("index", "wall", "time", "position", "exit", "air_height", "air_time",
                "landing", "max_normal_load_g", "work"):
        assert key in first
    assert set(first["exit"]) == {"speed", "vertical_speed", "axial_speed"}
    assert {"pumping", "friction", "drag"} <= set(first["work"])
    assert [hit["wall"] for hit in data["hits"]] == ["right", "left"]
    assert data["parameters"]["model"]["line"] == "carve"
    with table.open() as handle:
        rows = list(csv.DictReader(handle))
    assert {row["phase"] for row in rows} == {"climb", "flight", "descent"}
    xs = [float(row["x"]) for row in rows]
    assert max(xs) > 8 and min(xs) < -8  # both walls
    assert all(math.isfinite(float(row["speed"])) for row in rows)
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(("args", "named"), [
    (("--hits", "2.5"), "--hits"),
    (("--hits", "0"), "--hits"),
    (("--hits", "1e9"), "--hits"),
    (("--flat-width", "-3"), "--flat-width"),
    (("--line", "zigzag"), "--line"),
    (("--line-angle", "0"), "--line-angle"),
    (("--line", "free", "--line-angle", "30"), "--line-angle"),
    (("--ramp", "curve"), "--ramp"),
    (("--length", "-5"), "--length"),
    (("--friction", "nan"), "--friction"),
    (("--preset", "default", "--model", "paper"), "--model"),
])
def test_bad_input_exits_2_naming_it(tmp_path, args, named):
    out = tmp_path / "run.json"
    done = run_cli("run", *args, "--json", str(out))
    assert done.returncode == 2, done.stderr.decode()
    message = done.stderr.decode()
    assert named in message and "Traceback" not in message
    assert not out.exists()


def test_scenario_run_keys_are_checked(tmp_path):
    scenario = tmp_path / "bad.toml"
    scenario.write_text('[run]\nhits = "six"\n')
    done = run_cli("run", "--scenario", str(scenario))
    assert done.returncode == 2
    assert "[run].hits" in done.stderr.decode()
