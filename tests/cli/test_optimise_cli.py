"""``halfpipe optimise`` end to end through a subprocess: files, JSON keys, the API = the
JSON, the progress on stderr, and the error exits (2: usage, 1: no result, nothing written)."""

from __future__ import annotations

import csv
import json

import pytest

from tests.conftest import ROOT, run_cli

KEYS = {"method", "model", "converged", "rideable", "objective", "objective_definition",
        "end_time", "residual", "iterations", "message", "seconds", "ramp", "pumping",
        "exact_check", "paper_check", "direct", "comparison", "baseline", "parameters"}
RIDE_KEYS = {"model", "reached_lip", "time_to_lip", "left_ramp", "stalled", "exit",
             "pumping_work", "max_normal_load_g", "energy_drift", "warnings", "parameters",
             "flight", "work"}
FAST = ("--starts", "2", "--basis", "8")


@pytest.fixture(scope="module")
def direct(tmp_path_factory):
    out = tmp_path_factory.mktemp("optimise")
    result = run_cli("optimise", *FAST, "--seed", "3", "--json", str(out / "opt.json"),
                     "--csv", str(out / "opt.csv"), "--plot", str(out / "opt.png"))
    return result, out


def test_direct_json_csv_plot_and_table(direct):
    result, out = direct
    assert result.returncode == 0, result.stderr.decode()
    data = json.loads((out / "opt.json").read_text())
    assert set(data) == KEYS
    assert data["method"] == "direct" and data["converged"] is True
    assert set(data["exact_check"]) == RIDE_KEYS and data["exact_check"]["model"] == "exact"
    assert data["paper_check"]["model"] == "paper"
    assert set(data["baseline"]) == {"ramp", "exact_check", "paper_check"}
    exact = data["exact_check"]
    assert exact["reached_lip"] and exact["max_normal_load_g"] <= 5.0 * (1 + 1e-9)
    assert exact["exit"]["air_height"] > data["baseline"]["exact_check"]["exit"]["air_height"]
    assert data["ramp"]["y"][-1] == pytest.approx(4.0, abs=1e-8)
    assert data["parameters"]["direct"]["seed"] == 3
    assert data["parameters"]["direct"]["starts"] == 2
    with open(out / "opt.csv") as handle:
        rows = list(csv.reader(handle))
    assert rows[0] == ["ramp", "s", "x", "y", "theta", "kappa"]
    assert {r[0] for r in rows[1:]} == {"baseline", "direct"}
    last = [r for r in rows[1:] if r[0] == "direct"][-1]
    assert float(last[3]) == pytest.approx(4.0, abs=1e-8)
    assert (out / "opt.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    table = result.stdout.decode()
    assert "air height (m)" in table and "over the baseline" in table
    assert "optimising" in result.stderr.decode()      # the progress, on stderr


def test_api_equals_json(direct):
    from halfpipe_cli import optimise
    _, out = direct
    data = json.loads((out / "opt.json").read_text())
    api = optimise(starts=2, basis=8, seed=3).to_dict()
    assert api["objective"] == data["objective"]
    assert api["ramp"]["x"] == data["ramp"]["x"]
    assert api["exact_check"]["exit"] == data["exact_check"]["exit"]


def test_json_to_stdout_is_only_json():
    result = run_cli("optimise", *FAST, "--json", "-", "--quiet")
    assert result.returncode == 0, result.stderr.decode()
    assert json.loads(result.stdout)["method"] == "direct"


def test_csv_to_stdout_is_only_the_ramps(tmp_path):
    result = run_cli("optimise", *FAST, "--csv", "-", cwd=tmp_path,
                     env={"PYTHONPATH": str(ROOT)})
    assert result.returncode == 0, result.stderr.decode()
    rows = list(csv.reader(result.stdout.decode().splitlines()))
    assert rows[0] == ["ramp", "s", "x", "y", "theta", "kappa"]
    assert {row[0] for row in rows[1:]} == {"baseline", "direct"}
    assert not list(tmp_path.iterdir())  # no file named '-'
    both = run_cli("optimise", *FAST, "--csv", "-", "--json", "-")
    assert both.returncode == 2 and b"cannot both write to standard output" in both.stderr


def test_an_unrideable_candidate_is_reported_even_with_quiet():
    result = run_cli("optimise", "--method", "euler-lagrange", "--quiet")
    assert result.returncode == 0, result.stderr.decode()
    assert result.stdout == b""
    stderr = result.stderr.decode()
    assert "warning: euler-lagrange: the solver converged, but its candidate cannot be " \
        "ridden under exact physics" in stderr
    table = run_cli("optimise", "--method", "euler-lagrange").stdout.decode()
    assert "stalled*" in table and "iterations, largest ODE/boundary residual" in table


@pytest.mark.parametrize(("args", "message"), [
    (("--max-load", "-2"), "max-load"),
    (("--method", "euler-lagrange", "--seed", "3"), "only for --method direct"),
    (("--method", "newton"), "newton"),
    (("--integrand", "full"), "only for --method euler-lagrange"),
    (("--method", "euler-lagrange", "--starts", "3"), "only for --method direct"),
    (("--plot", "out.gif"), "figure format"),
    (("--preset", "nope"), "unknown preset"),
    (("--expand-at", "1,2,3", "--method", "euler-lagrange"), "expand-at"),
    (("--h", "__import__('os')"), "--h"),
    (("--seed", "-1"), "seed"),
])
def test_usage_errors_exit_2(args, message, tmp_path):
    target = tmp_path / "never.json"
    result = run_cli("optimise", *FAST, *args, "--json", str(target))
    assert result.returncode == 2, result.stderr.decode()
    assert message in result.stderr.decode()
    assert "Traceback" not in result.stderr.decode()
    assert not target.exists()


def test_no_feasible_ramp_exits_1_and_writes_nothing(tmp_path):
    """The paper's pumping law stands up so fast that the exact rider would need a pull
    (lambda < 0): no ramp of the family keeps contact, and nothing is written."""
    files = [tmp_path / "paper.json", tmp_path / "paper.csv", tmp_path / "paper.png"]
    result = run_cli("optimise", "--preset", "paper", *FAST, "--json", str(files[0]),
                     "--csv", str(files[1]), "--plot", str(files[2]), "--quiet")
    assert result.returncode == 1, result.stderr.decode()
    error = result.stderr.decode()
    assert "did not converge" in error and "contact" in error
    assert not any(f.exists() for f in files)
    assert list(tmp_path.iterdir()) == []


def test_iteration_limit_exits_1(tmp_path):
    result = run_cli("optimise", *FAST, "--max-iterations", "2", "--json",
                     str(tmp_path / "x.json"), "--quiet")
    assert result.returncode == 1
    assert "Iteration limit" in result.stderr.decode()
    assert not (tmp_path / "x.json").exists()


def test_scenario_file_drives_the_verb(tmp_path):
    """The same schema as simulate: [variational] and [ramp].width set the problem, and
    [outputs] says where the result goes when no flag does."""
    target = tmp_path / "from-scenario.json"
    scenario = tmp_path / "design.toml"
    scenario.write_text(f"""
[ramp]
kind = "quarter-pipe"
radius = 3.5
vert = 0.5
width = 5.0

[rider]
mass = 80.0
v0 = 9.5

[pumping]
strategy = "stand-up"
h1 = 0.7
h2 = 1.0
y1 = 0.0
y2 = 3.0

[variational]
method = "direct"
max_load = 4.5
seed = 2
starts = 2
basis = 8

[outputs]
json = "{target}"
""")
    result = run_cli("optimise", "--scenario", str(scenario), "--quiet")
    assert result.returncode == 0, result.stderr.decode()
    data = json.loads(target.read_text())
    p = data["parameters"]
    assert p["mass"] == 80.0 and p["v0"] == 9.5 and p["max_load_g"] == 4.5
    assert p["width"] == 5.0 and p["height"] == 4.0
    assert p["direct"]["seed"] == 2 and p["direct"]["basis"] == 8
    assert data["ramp"]["lip"]["x"] <= 5.0 + 1e-6
    assert data["exact_check"]["max_normal_load_g"] <= 4.5 * (1 + 1e-9)
    scenario.write_text("[variational]\nmax_lod = 4\n")
    bad = run_cli("optimise", "--scenario", str(scenario))
    assert bad.returncode == 2 and "max_load" in bad.stderr.decode()
