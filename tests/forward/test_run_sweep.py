"""A sweep of whole runs (halfpipe sweep --run): per-hit amplitudes against the level
frictionless pipe's closed form, the run's own axes, rows for runs it cannot ride, bad
grids refused naming the problem."""

from __future__ import annotations

import json
import math

import pytest

from halfpipe_cli.errors import InputError
from halfpipe_cli.forward.run_sweep import sweep_runs
from tests.conftest import run_cli

G = 9.81
R, VERT = 6.5, 0.2
LEVEL = {"preset": "superpipe", "pump": "none", "g": G, "integrator": "native",
         "rtol": 1e-12, "atol": 1e-12}


def test_level_frictionless_grid_every_hit_has_the_closed_form_amplitude():
    """v0 × h on the frictionless level pipe: every hit of every run leaves with
    v = √(v0² − 2g(R + V − h)), so its air is v²/(2g), hit after hit."""
    result = sweep_runs(grid_axes=["v0=12.5:14:3", "h_const=0.8,0.95"], hits=4, **LEVEL)
    assert result.parameters == ("v0", "h_const") and len(result) == 6
    for row in result.records():
        assert row["outcome"] == "hits" and row["hit_count"] == 4 and row["error"] == ""
        v_vert2 = row["v0"] ** 2 - 2 * G * (R + VERT - row["h_const"])
        for k in range(1, 5):
            assert row[f"air_height_{k}"] == pytest.approx(v_vert2 / (2 * G), rel=1e-8)
            assert row[f"air_time_{k}"] == pytest.approx(2 * math.sqrt(v_vert2) / G, rel=1e-8)


def test_the_runs_own_axes_vary_hits_and_line_angle():
    """hits as an axis caps each run; a steeper carved line covers less of the pipe."""
    result = sweep_runs(preset="superpipe-run", grid_axes={"line_angle": [70, 80],
                                                           "hits": [2, 3]}, length=1e4)
    counts = {(r["line_angle"], r["hits"]): r["hit_count"] for r in result.records()}
    assert counts == {(70.0, 2): 2, (70.0, 3): 3, (80.0, 2): 2, (80.0, 3): 3}
    rows = {(r["line_angle"], r["hits"]): r for r in result.records()}
    assert rows[(80.0, 3)]["distance_along_pipe"] < rows[(70.0, 3)]["distance_along_pipe"]
    assert rows[(70.0, 2)]["air_height_3"] is None  # past that run's last hit


def test_a_run_it_cannot_ride_is_a_row_saying_why():
    """A stall ends a run (a row with its outcome, no hits); a crouch deeper than the
    transition's radius is refused for that run only."""
    result = sweep_runs(grid_axes=["v0=8,13", "h_const=0.9"], hits=2, **LEVEL)
    stalled, flying = result.records()
    assert stalled["outcome"] == "stalled" and stalled["hit_count"] == 0
    assert flying["outcome"] == "hits" and flying["hit_count"] == 2
    refused = sweep_runs(grid_axes=["radius=0.5,6.5", "h_const=0.9"], v0=13.0, hits=1,
                         **LEVEL).records()
    assert refused[0]["outcome"] == "input-error" and refused[0]["error"]
    assert refused[1]["outcome"] == "hits"


@pytest.mark.parametrize(("axes", "options", "named"), [
    (["hits=2.5"], {}, "hits"),
    (["hits=0"], {}, "hits"),
    (["line_angle=95"], {}, "line_angle"),
    (["flat_width=-1"], {}, "flat_width"),
    (["flat=2"], {}, "flat"),
    (["zigzag=1"], {}, "zigzag"),
    (["v0=14"], {"v0": 15.0}, "v0"),
    (["v0=14"], {"line": "zigzag"}, "line"),
    (["v0=14"], {"workers": 2}, "workers"),
])
def test_bad_grids_and_options_are_refused_naming_them(axes, options, named):
    with pytest.raises(InputError, match=named):
        sweep_runs(grid_axes=axes, **options)


def test_cli_sweep_run_writes_json_rows(tmp_path):
    out = tmp_path / "runs.json"
    done = run_cli("sweep", "--run", "--grid", "v0=14,15", "--grid", "hits=2",
                   "--json", str(out))
    assert done.returncode == 0, done.stderr.decode()
    data = json.loads(out.read_text())
    assert data["count"] == 2 and data["settings"]["what"] == "run"
    assert all(row["hit_count"] == 2 and row["air_height_2"] > 0 for row in data["rows"])


@pytest.mark.parametrize(("args", "named"), [
    (("--grid", "hits=2.5"), "hits"),
    (("--grid", "v0=14", "--workers", "2"), "--workers"),
    (("--grid", "v0=14", "--model", "paper"), "--model"),
    (("--grid", "bogus=1"), "bogus"),
])
def test_cli_sweep_run_bad_input_exits_2(tmp_path, args, named):
    out = tmp_path / "runs.json"
    done = run_cli("sweep", "--run", *args, "--json", str(out))
    assert done.returncode == 2, done.stderr.decode()
    message = done.stderr.decode()
    assert named in message and "Traceback" not in message
    assert not out.exists()
