"""A stalled ride through the CLI: the rider comes to rest on the ramp, so the exit speed
is 0 in the table, the JSON and the sweep's CSV and JSON (not the integrator's rounding,
1e-15 m/s), and the energy book puts the CoM v0^2/(2g) above its start."""

from __future__ import annotations

import csv
import io
import json

import pytest

from tests.conftest import run_cli

G = 9.81
V0 = 3.0  # too slow for the default 4 m lip
SLOW = ("--v0", str(V0), "--pump", "none")


def _ok(*args: str) -> str:
    result = run_cli(*args)
    assert result.returncode == 0, result.stderr.decode()
    return result.stdout.decode()


def test_simulate_reports_a_stall_at_rest():
    ride = json.loads(_ok("simulate", *SLOW, "--json", "-"))
    assert ride["stalled"] and not ride["reached_lip"]
    assert ride["exit"]["speed"] == 0.0
    assert ride["exit"]["vertical_speed"] == 0.0
    assert ride["exit"]["velocity"] == [0.0, 0.0]
    # Energy with constant h (no pumping work): at rest v0^2/(2g) above the start.
    start = 0.9  # the CoM starts h_const = 0.9 m above the feet at (0, 0)
    assert ride["exit"]["position"][1] - start == pytest.approx(V0**2 / (2 * G), rel=1e-8)
    table = _ok("simulate", *SLOW)
    speed_row = next(line for line in table.splitlines() if "exit speed" in line)
    assert speed_row.split()[-1] == "0"


def test_sweep_rows_of_stalled_rides_have_exit_speed_0():
    args = ("sweep", "--grid", "v0=2.5,3", "--workers", "1", "--quiet")
    rows = list(csv.DictReader(io.StringIO(_ok(*args))))
    data = json.loads(_ok(*args, "--json", "-"))
    assert [r["outcome"] for r in rows] == ["stalled", "stalled"]
    assert [r["exit_speed"] for r in rows] == ["0.0", "0.0"]
    assert [r["exit_speed"] for r in data["rows"]] == [0.0, 0.0]
    assert [r["vertical_speed"] for r in data["rows"]] == [0.0, 0.0]
