"""`halfpipe sweep`: rows ridden in time equal single simulate runs, identical tables
whatever runs them (1 process, 2 processes, a Dask LocalCluster), the CLI end to end and
its error exits. (Rows by quadrature, the default: tests/forward/test_quadrature.py.)"""

from __future__ import annotations

import csv
import io
import json

import pytest

from halfpipe_cli.errors import InputError
from halfpipe_cli.forward.simulation import simulate
from halfpipe_cli.forward.sweep import CHUNK, RESULT_COLUMNS, sweep
from tests.conftest import run_cli

# 3 x 10 x 10 = 300 rides: two chunks, so that two workers really share them.
AXES = ["radius=3:5:3", "v0=8:12:10", "h2=0.9:1.1:10"]


@pytest.fixture(scope="module")
def one_process():
    return sweep(grid_axes=AXES, workers=1)


@pytest.fixture(scope="module")
def in_time():
    return sweep(grid_axes=AXES, workers=1, ride_method="time")


def test_grid_order_columns_and_size(one_process):
    assert len(one_process) == 300 > CHUNK
    assert one_process.columns == ("radius", "v0", "h2", *RESULT_COLUMNS)
    first, second, last = one_process.rows[0], one_process.rows[1], one_process.rows[-1]
    assert first[:3] == (3.0, 8.0, 0.9) and second[:3] == (3.0, 8.0, pytest.approx(0.9222222))
    assert last[:3] == (5.0, 12.0, 1.1)
    assert {r["outcome"] for r in one_process.records()} <= {"lip", "left-ramp", "stalled"}


def test_rows_in_time_equal_single_simulate_runs(in_time):
    assert in_time.settings["rides_by_quadrature"] == 0
    records = in_time.records()
    for i in (0, 57, 123, 188, 299):
        row = records[i]
        kwargs = {"radius": row["radius"], "v0": row["v0"], "pump_params": {"h2": row["h2"]}}
        native = simulate(integrator="native", **kwargs).rides[0]
        assert row["outcome"] == native.outcome.value
        assert row["reached_lip"] == native.reached_lip
        assert row["exit_speed"] == native.exit.speed  # the same C, bit for bit
        assert row["air_height"] == native.exit.air_height
        assert row["max_normal_load_g"] == native.max_normal_load_g
        assert row["pumping_work"] == native.pumping_work
        assert row["time_to_lip"] == native.time_to_lip
        assert row["left_ramp"] == (native.left_ramp is not None)
        assert row["left_s"] == (native.left_ramp.s if native.left_ramp else None)
        if i in (0, 299):  # and the default (scipy) integrator, to its tolerance
            reference = simulate(**kwargs).rides[0]
            assert row["exit_speed"] == pytest.approx(reference.exit.speed, rel=1e-8, abs=1e-9)
            assert row["max_normal_load_g"] == pytest.approx(reference.max_normal_load_g,
                                                             rel=1e-8)


def test_same_table_with_two_processes_and_dask(one_process):
    two = sweep(grid_axes=AXES, workers=2)
    assert two.settings["workers"] == "2 processes"
    assert two.rows == one_process.rows
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        by_address = sweep(grid_axes=AXES, scheduler=cluster.scheduler_address)
        with distributed.Client(cluster) as client:
            by_client = sweep(grid_axes=AXES, scheduler=client)
    assert by_address.settings["workers"].startswith("dask at ")
    assert by_address.rows == one_process.rows
    assert by_client.rows == one_process.rows


def test_an_unreachable_scheduler_exits_2_and_says_so():
    pytest.importorskip("distributed")
    result = run_cli("sweep", "--grid", "v0=8:9:2", "--scheduler", "tcp://127.0.0.1:1",
                     env={"DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT": "1s"}, timeout=60)
    stderr = result.stderr.decode()
    assert result.returncode == 2, stderr
    assert "cannot connect to the Dask scheduler" in stderr and "Traceback" not in stderr
    assert result.stdout == b""


def test_list_of_rides_and_sweep_section(tmp_path, one_process):
    records = one_process.records()
    picks = [records[i] for i in (5, 77, 250)]
    rides_csv = tmp_path / "rides.csv"
    rides_csv.write_text("v0,radius,h2\n" + "".join(
        f"{r['v0']!r},{r['radius']!r},{r['h2']!r}\n" for r in picks))
    listed = sweep(rides=rides_csv)
    assert [r["exit_speed"] for r in listed.records()] == [r["exit_speed"] for r in picks]
    rides_toml = tmp_path / "rides.toml"
    rides_toml.write_text("".join(f"[[ride]]\nradius = {r['radius']!r}\nv0 = {r['v0']!r}\n"
                                  f"h2 = {r['h2']!r}\n" for r in picks))
    assert sweep(rides=rides_toml).column("exit_speed") == listed.column("exit_speed")
    scenario = tmp_path / "scenario.toml"
    scenario.write_text('[ramp]\nkind = "quarter-pipe"\nradius = 3.5\nvert = 0.5\n'
                        '[rider]\nv0 = 9.0\n[pumping]\nstrategy = "stand-up"\nh1 = 0.7\n'
                        'h2 = 1.0\ny1 = 0.0\ny2 = 3.0\n'
                        '[sweep]\ngrid = { radius = "3:5:3", v0 = [8.0, 10.0] }\nworkers = 1\n')
    section = sweep(scenario=scenario)
    assert len(section) == 6 and section.parameters == ("radius", "v0")


def test_a_ride_breaking_the_pumping_bounds_is_a_row_with_its_error():
    result = sweep(grid_axes=["radius=0.6,3.5", "v0=9"], workers=1)
    small, normal = result.records()
    assert small["outcome"] == "input-error" and "1/kappa" in small["error"]
    assert small["exit_speed"] is None
    assert normal["outcome"] == "lip" and normal["error"] == ""


def test_a_ride_ending_in_a_fault_is_a_row_that_says_why():
    failed = sweep(grid_axes=["v0=8,9"], rtol=1e-300, atol=1e-300, workers=1).records()
    for row in failed:
        assert row["outcome"] == "integrator-failure" and row["exit_speed"] is None
        assert "spacing between numbers" in row["error"] and "t = " in row["error"]


def test_the_paper_origin_at_the_com_start_is_a_row_that_says_so(tmp_path):
    scenario = tmp_path / "s.toml"
    scenario.write_text("[ramp]\nradius = 3.5\n[rider]\nv0 = 9.0\n[pumping]\n"
                        "strategy = \"none\"\nh_const = 0.9\n[model]\norigin = [0.0, 0.9]\n")
    rows = sweep(scenario=scenario, model="paper", grid_axes=["v0=8,9"], workers=1).records()
    for row in rows:
        assert row["outcome"] == "input-error" and "the CoM's start point" in row["error"]


def test_an_output_may_not_overwrite_an_input(tmp_path):
    rides = tmp_path / "rides.csv"
    rides.write_text("v0\n8\n9\n")
    done = run_cli("sweep", "--quiet", "--rides", str(rides), "--csv", str(rides))
    assert done.returncode == 2 and b"is the file of --rides too" in done.stderr
    assert rides.read_text() == "v0\n8\n9\n"


@pytest.mark.parametrize("axes, message", [
    (["radius"], "expected NAME=START:STOP:COUNT"),
    (["radiuss=3:5:2"], "did you mean 'radius'"),
    (["radius=3:5:0"], "COUNT must be at least 1"),
    (["radius=3:5:x"], "whole COUNT"),
    (["radius=-1:5:3"], "radius: expected a finite number > 0"),
    (["v0=8,,9"], "empty value"),
    (["v0=8,8"], "repeated values"),
    (["v0=8,9", "v0=10"], "given twice"),
    (["h_const=0.8:0.9:2"], "do not apply to the pumping strategy 'stand-up'"),
])
def test_bad_grids_are_input_errors(axes, message):
    with pytest.raises(InputError, match=message):
        sweep(grid_axes=axes, workers=1)


def test_cli_end_to_end(tmp_path):
    out_csv, out_json = tmp_path / "rows.csv", tmp_path / "rows.json"
    done = run_cli("sweep", "--grid", "radius=3:4:2", "--grid", "v0=8,10", "--workers", "2",
                   "--csv", str(out_csv), "--json", str(out_json))
    assert done.returncode == 0, done.stderr.decode()
    assert b"4 rides over radius, v0" in done.stdout
    rows = list(csv.DictReader(io.StringIO(out_csv.read_text())))
    payload = json.loads(out_json.read_text())
    assert payload["count"] == 4 == len(rows)
    assert [r["radius"] for r in rows] == ["3.0", "3.0", "4.0", "4.0"]
    api = sweep(grid_axes=["radius=3:4:2", "v0=8,10"], workers=1)
    assert [float(r["exit_speed"]) for r in rows] == api.column("exit_speed")
    assert [r["exit_speed"] for r in payload["rows"]] == api.column("exit_speed")
    to_stdout = run_cli("sweep", "--grid", "v0=8,10", "--quiet")
    assert to_stdout.returncode == 0 and to_stdout.stdout.decode().startswith("v0,outcome,")


@pytest.mark.parametrize("args, message", [
    (["--grid", "radius=3:5"], "expected START:STOP:COUNT"),
    (["--grid", "speed=8:9:2"], "not a sweep parameter"),
    (["--rides", "missing.csv"], "cannot read rides file"),
    (["--rides", "{bad}"], "ride 1 has 1 values"),
    (["--rides", "{txt}"], "must be .csv or .toml"),
    (["--grid", "v0=8,9", "--rides", "{bad}"], "either --grid or --rides"),
    (["--grid", "v0=8,9", "--workers", "0"], "--workers"),
    ([], "nothing to sweep"),
])
def test_cli_usage_errors_exit_2_with_a_message(tmp_path, args, message):
    bad = tmp_path / "bad.csv"
    bad.write_text("radius,v0\n3.5\n")
    txt = tmp_path / "rides.txt"
    txt.write_text("v0\n9\n")
    args = [a.replace("{bad}", str(bad)).replace("{txt}", str(txt)) for a in args]
    done = run_cli("sweep", *args, cwd=tmp_path)
    assert done.returncode == 2, (done.stdout, done.stderr)
    err = done.stderr.decode()
    assert message in err and "Traceback" not in err


@pytest.mark.parametrize(("spec", "expected"), [
    ("0.9:1.1:5", [0.9, 0.95, 1.0, 1.05, 1.1]),
    ("8:12:9", [8.0, 8.5, 9.0, 9.5, 10.0, 10.5, 11.0, 11.5, 12.0]),
    ("0.1:0.3:3", [0.1, 0.2, 0.3]),
])
def test_grid_values_are_the_round_numbers_within_an_ulp_of_linspace(spec, expected):
    import math

    import numpy as np

    from halfpipe_cli.forward.sweep import axis_values

    values = axis_values("h2", spec, "--grid h2")
    assert values == expected
    start, stop, count = (float(v) for v in spec.split(":"))
    exact = np.linspace(start, stop, int(count))
    assert all(abs(v - e) <= math.ulp(e) for v, e in zip(values, exact))


def test_no_progress_bar_off_a_terminal():
    """Off a terminal (a pipe, a log file) the bar is not drawn: click would print its
    label alone, with no newline, into the log."""
    result = run_cli("sweep", "--grid", "v0=8,9", "--workers", "1")
    assert result.returncode == 0, result.stderr.decode()
    assert result.stderr == b""
