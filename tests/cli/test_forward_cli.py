"""``halfpipe simulate`` end to end through a subprocess, its files and its error exits."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from tests.conftest import ROOT, run_cli

RIDE_KEYS = {"model", "reached_lip", "time_to_lip", "left_ramp", "stalled", "exit",
             "pumping_work", "max_normal_load_g", "energy_drift", "warnings", "parameters",
             "flight", "work"}
EXIT_KEYS = {"position", "velocity", "speed", "vertical_speed", "air_height",
             "lip_height", "axial_speed", "air_time"}


@pytest.fixture(scope="module")
def both(tmp_path_factory):
    """The default scenario with both models, every output written."""
    out = tmp_path_factory.mktemp("simulate")
    result = run_cli("simulate", "--model", "both", "--json", str(out / "ride.json"),
                     "--csv", str(out / "ride.csv"), "--plot", str(out / "ride.png"))
    return result, out


def test_both_models_json_csv_table(both):
    result, out = both
    assert result.returncode == 0, result.stderr.decode()
    data = json.loads((out / "ride.json").read_text())
    assert set(data) == {"exact", "paper", "differences"}
    for name in ("exact", "paper"):
        ride = data[name]
        assert set(ride) == RIDE_KEYS and set(ride["exit"]) == EXIT_KEYS
        assert ride["model"] == name and ride["reached_lip"] and ride["left_ramp"] is None
        assert ride["parameters"]["ramp"]["kind"] == "quarter-pipe"
        assert ride["parameters"]["pumping"]["strategy"] == "stand-up"
        vy = ride["exit"]["vertical_speed"]
        assert ride["exit"]["air_height"] == pytest.approx(vy**2 / (2 * 9.81))
        # At the vertical lip the standing rider's CoM is h = 1 m in from the wall.
        assert ride["exit"]["position"] == pytest.approx([3.5 - 1.0, 4.0])
    exact, paper = data["exact"], data["paper"]
    assert abs(exact["energy_drift"]) < 1e-9
    assert paper["parameters"]["model"]["origin"] == [0.0, 3.5]
    assert data["differences"]["exit_speed"] == pytest.approx(
        paper["exit"]["speed"] - exact["exit"]["speed"])
    assert exact["exit"]["speed"] > paper["exit"]["speed"] + 1  # the paper loses 1.5 m/s
    table = result.stdout.decode()
    assert "exit speed (m/s)" in table and "air height (m)" in table
    assert f"{exact['exit']['speed']:.6g}" in table
    with open(out / "ride.csv") as handle:
        rows = list(csv.reader(handle))
    assert rows[0] == ["model", "t", "s", "ds_dt", "feet_x", "feet_y", "com_x", "com_y",
                       "com_vx", "com_vy", "h", "normal_force", "energy", "z",
                       "axial_speed"]
    values = np.array([[float(v) for v in row[1:]] for row in rows[1:] if row[0] == "exact"])
    speed = np.hypot(values[:, 7], values[:, 8])
    assert speed[0] == pytest.approx(9.0) and speed[-1] == pytest.approx(exact["exit"]["speed"])
    assert np.all(np.diff(values[:, 0]) >= 0)
    assert {row[0] for row in rows[1:]} == {"exact", "paper"}


def test_plot_is_a_real_png_with_content(both):
    result, out = both
    assert result.returncode == 0
    data = (out / "ride.png").read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    import matplotlib.image

    image = matplotlib.image.imread(out / "ride.png")
    assert image.shape[0] > 600 and image.shape[1] > 1000
    assert image[..., :3].std() > 0.1  # not blank
    assert len(np.unique(image[..., :3].reshape(-1, 3), axis=0)) > 200  # colour map drawn


def test_a_warning_both_models_give_is_printed_once_for_both():
    survey = ROOT / "docs" / "examples" / "survey.csv"
    result = run_cli("simulate", "--ramp", "csv", "--path", str(survey), "--model", "both",
                     "--origin", "3.5,0", "--v0", "9")
    assert result.returncode == 0, result.stderr.decode()
    lines = [line for line in result.stdout.decode().splitlines() if "turns left and right" in line]
    assert len(lines) == 1 and lines[0].startswith("  warning (exact, paper): ")


def test_a_long_first_title_line_wraps_and_keeps_every_word():
    # A CSV survey's full path made the title wider than the figure: it wraps, whole.
    from halfpipe_cli.report.plots import TITLE_WIDTH, wrap_title

    line = "exact model: csv /" + "long/" * 30 + "survey.csv (21 points, smoothing 0.01)"
    wrapped = wrap_title(line)
    assert "\n" in wrapped and all(len(part) <= TITLE_WIDTH for part in wrapped.split("\n"))
    assert "".join(wrapped.split("\n")).replace(" ", "") == line.replace(" ", "")
    assert wrap_title("exact model: quarter-pipe") == "exact model: quarter-pipe"


@pytest.mark.parametrize("suffix, magic", [("svg", b"<svg"), ("pdf", b"%PDF")])
def test_plot_formats_by_extension(tmp_path, suffix, magic):
    target = tmp_path / f"ride.{suffix}"
    result = run_cli("simulate", "--quiet", "--integrator", "native", "--plot", str(target))
    assert result.returncode == 0, result.stderr.decode()
    head = target.read_bytes()[:2000]
    assert magic in head and target.stat().st_size > 5000


def test_json_to_stdout_equals_the_python_api():
    result = run_cli("simulate", "--ramp", "curve", "--x", "u", "--y", "u**2/4",
                     "--u-range", "0,3", "--v0", "8", "--h", "0.8 + 0.05*y", "--model",
                     "paper", "--origin", "0,4", "--gravity", "tangential", "--json", "-")
    assert result.returncode == 0, result.stderr.decode()
    printed = json.loads(result.stdout)
    from halfpipe_cli import simulate
    api = simulate(ramp="curve", x="u", y="u**2/4", u_range=(0, 3), v0=8.0,
                   h="0.8 + 0.05*y", model="paper", origin=(0, 4), gravity="tangential")
    assert printed == json.loads(json.dumps(api.to_dict()))
    assert api.ride is api["paper"] and printed["exit"]["speed"] == api.ride.exit.speed
    assert printed["model"] == "paper" and printed["parameters"]["model"]["gravity"] == \
        "tangential"
    assert printed["parameters"]["ramp"] == {"kind": "curve", "x": "u", "y": "u**2/4",
                                             "u_range": [0.0, 3.0],
                                             "length": printed["parameters"]["ramp"]["length"]}


def test_flags_override_the_scenario_file(tmp_path):
    scenario = tmp_path / "mine.toml"
    scenario.write_text('[ramp]\nkind = "quarter-pipe"\nradius = 5.0\nvert = 1.0\n'
                        '[rider]\nv0 = 11.0\nmass = 60.0\n[pumping]\nstrategy = "none"\n'
                        'h_const = 0.8\n')
    result = run_cli("simulate", "--scenario", str(scenario), "--radius", "4",
                     "--pump-param", "h_const=0.9", "--json", "-")
    assert result.returncode == 0, result.stderr.decode()
    ride = json.loads(result.stdout)
    assert ride["parameters"]["ramp"]["radius"] == 4.0
    assert ride["parameters"]["ramp"]["vert"] == 1.0
    assert ride["parameters"]["rider"] == {"mass": 60.0, "v0": 11.0}
    assert ride["parameters"]["pumping"]["parameters"] == {"h_const": 0.9}
    rise = ride["exit"]["position"][1] - 0.9
    assert ride["exit"]["speed"] == pytest.approx(math.sqrt(121 - 2 * 9.81 * rise), rel=1e-9)


def test_superpipe_and_csv_ramps(tmp_path):
    result = run_cli("simulate", "--preset", "superpipe", "--integrator", "native", "--json",
                     "-")
    assert result.returncode == 0, result.stderr.decode()
    ride = json.loads(result.stdout)
    assert ride["parameters"]["ramp"]["kind"] == "superpipe"
    assert ride["parameters"]["ramp"]["height"] == pytest.approx(6.7)
    assert ride["reached_lip"] and ride["exit"]["air_height"] > 2
    survey = tmp_path / "survey.csv"
    angle = np.linspace(0, math.pi / 2, 25)
    survey.write_text("x,y\n" + "".join(f"{3 * math.sin(a):.9f},{3 * (1 - math.cos(a)):.9f}\n"
                                        for a in angle))
    result = run_cli("simulate", "--ramp", "csv", "--path", str(survey), "--v0", "9", "--pump",
                     "none", "--pump-param", "h_const=0.9", "--json", "-")
    assert result.returncode == 0, result.stderr.decode()
    ride = json.loads(result.stdout)
    assert ride["parameters"]["ramp"]["kind"] == "csv" and ride["reached_lip"]
    assert ride["exit"]["position"][0] == pytest.approx(3 - 0.9, abs=1e-6)
    rise = 3 - 0.9  # the CoM rises from h above the bottom to the lip's height
    assert ride["exit"]["speed"] == pytest.approx(math.sqrt(81 - 2 * 9.81 * rise), rel=1e-6)


@pytest.mark.parametrize("args, message", [
    (["--preset", "nosuch"], "unknown preset 'nosuch'"),
    (["--h", "0.9 + import(y)"], "--h"),
    (["--h", "4"], "1/kappa"),
    (["--radius", "-2"], "--radius"),
    (["--ramp", "curve", "--x", "u"], "--y"),
    (["--ramp", "curve", "--x", "u", "--y", "u", "--u-range", "0,1", "--model", "paper"],
     "--origin"),
    (["--blend", "5"], "--blend"),
    (["--pump", "stand-up", "--pump-param", "h9=1"], "unknown parameter 'h9'"),
    (["--integrator", "native", "--method", "RK45"], "native integrator is DOP853"),
    (["--plot", "ride.gif"], "unknown figure format 'gif'"),
    (["--json", "/proc/halfpipe.json"], "--json"),
    (["--ramp", "csv", "--path", "missing.csv"], "missing.csv"),
    (["--csv", "-", "--json", "-"], "cannot both write to standard output"),
    (["--ramp", "curve", "--x", "u", "--y", "u", "--u-range", "0,1", "--origin", "0,3",
      "--flat", "1"], "--flat does not apply to ramp kind 'curve'"),
])
def test_input_errors_exit_2_with_a_message(args, message, tmp_path):
    result = run_cli("simulate", *args, cwd=tmp_path, env={"PYTHONPATH": str(ROOT)})
    stderr = result.stderr.decode()
    assert result.returncode == 2, stderr
    assert message in stderr and "Traceback" not in stderr
    assert not list(tmp_path.iterdir())  # nothing written


def test_csv_to_stdout_is_only_the_trajectory(tmp_path):
    result = run_cli("simulate", "--csv", "-", cwd=tmp_path, env={"PYTHONPATH": str(ROOT)})
    assert result.returncode == 0, result.stderr.decode()
    rows = list(csv.reader(result.stdout.decode().splitlines()))
    assert rows[0][:3] == ["model", "t", "s"] and len(rows) > 100
    assert all(len(row) == len(rows[0]) and row[0] == "exact" for row in rows[1:])
    assert not list(tmp_path.iterdir())  # no file named '-'


def test_scenario_outputs_are_written_unless_a_flag_overrides_them(tmp_path):
    scenario = tmp_path / "outs.toml"
    scenario.write_text(f'[ramp]\nkind = "quarter-pipe"\nradius = 3.0\n[rider]\nv0 = 8.0\n'
                        f'[outputs]\njson = "{tmp_path / "a.json"}"\n'
                        f'csv = "{tmp_path / "a.csv"}"\n')
    result = run_cli("simulate", "--scenario", str(scenario), "--csv", str(tmp_path / "b.csv"),
                     "--quiet")
    assert result.returncode == 0, result.stderr.decode()
    ride = json.loads((tmp_path / "a.json").read_text())
    assert ride["parameters"]["ramp"]["radius"] == 3.0 and ride["reached_lip"]
    assert (tmp_path / "b.csv").exists() and not (tmp_path / "a.csv").exists()


def test_quiet_and_stdout_outputs_keep_the_warnings_on_stderr():
    for extra in (["--quiet"], ["--json", "-"]):
        result = run_cli("simulate", "--model", "both", *extra)
        assert result.returncode == 0, result.stderr.decode()
        assert "halfpipe: warning: paper model: the paper model does not keep E - W" in \
            result.stderr.decode()
        assert b"exit speed" not in result.stdout  # no table


def test_a_bad_scenario_key_names_the_key(tmp_path):
    scenario = tmp_path / "bad.toml"
    scenario.write_text("[ramp]\nradios = 3.0\n")
    result = run_cli("simulate", "--scenario", str(scenario))
    assert result.returncode == 2
    assert "[ramp].radios" in result.stderr.decode() and "radius" in result.stderr.decode()


def test_a_solver_fault_exits_1_and_saves_nothing(tmp_path):
    target = tmp_path / "ride.json"
    result = run_cli("simulate", "--model", "paper", "--origin", "2.6,10", "--vert", "2",
                     "--pump", "none", "--json", str(target), "--csv", str(tmp_path / "r.csv"))
    stderr = result.stderr.decode()
    assert result.returncode == 1, stderr
    assert "singular" in stderr and "R x P_sigma" in stderr and "feet at" in stderr
    assert "Traceback" not in stderr and not target.exists()
    assert not (tmp_path / "r.csv").exists()


@pytest.mark.parametrize("integrator", ["scipy", "native"])
@pytest.mark.parametrize(("asked", "applied"), [(None, 1.0), (5.0, 1.0), (0.05, 0.05)])
def test_json_states_the_step_bound_the_integrator_applied(integrator, asked, applied):
    """--max-step is reported as asked, and beside it the bound used (capped at 1 s)."""
    from halfpipe_cli import simulate
    extra = {} if asked is None else {"max_step": asked}
    solver = simulate(integrator=integrator, **extra).to_dict()["parameters"]["solver"]
    assert solver["max_step"] == asked and solver["max_step_applied"] == applied


@pytest.mark.parametrize(("duration", "step"), [(0.6, 0.1), (0.65, 0.1), (3.0, 0.5),
                                                (12.0, 2.0), (60.0, 10.0), (0.004, 0.0005)])
def test_time_marks_are_round_and_four_to_ten(duration, step):
    from halfpipe_cli.report.plots import _time_step

    assert _time_step(duration) == pytest.approx(step)
    assert 3.5 <= duration / _time_step(duration) <= 10


def test_h_above_the_radius_names_where_the_pumping_and_the_ramp_came_from(tmp_path):
    """0 < h < 1/kappa fails on the pair (ramp, pumping): the message says where each came
    from, the scenario file or the flags."""
    preset = (ROOT / "halfpipe_cli" / "config" / "presets" / "default.toml").read_text()
    scenario = tmp_path / "tall.toml"
    scenario.write_text(preset.replace("h2 = 1.0", "h2 = 4.0"))
    result = run_cli("simulate", "--scenario", str(scenario), "--radius", "3.6")
    assert result.returncode == 2 and not result.stdout
    message = result.stderr.decode()
    assert "is not below the radius of curvature 1/kappa = 3.6 m" in message
    assert f"(pumping: {scenario} [pumping]; ramp: {scenario} [ramp], with --radius)" \
        in message
    # --pump naming the preset's own strategy keeps the preset's other parameters of it.
    result = run_cli("simulate", "--pump", "stand-up", "--pump-param", "h2=4")
    assert result.returncode == 2
    assert ("(pumping: preset 'default' [pumping], with --pump, --pump-param h2; ramp: "
            "preset 'default' [ramp])") in result.stderr.decode()
    # Another strategy takes nothing from the preset's law.
    result = run_cli("simulate", "--pump", "none", "--pump-param", "h_const=4")
    assert result.returncode == 2
    assert "(pumping: --pump, --pump-param h_const; ramp: preset 'default' [ramp])" in \
        result.stderr.decode()


def test_pump_param_help_gives_the_strategies_defaults():
    """The --pump-param help (kept free of NumPy for start-up) lists every strategy's
    parameters with the defaults pumping.PARAMETERS really uses, in order."""
    import re

    from halfpipe_cli.cli.commands import PUMP_PARAM_HELP
    from halfpipe_cli.model.pumping import PARAMETERS

    for strategy, parameters in PARAMETERS.items():
        part = PUMP_PARAM_HELP.split(f"{strategy.value}: ", 1)[1].split(";")[0]
        listed = re.findall(r"(\w+) \(([-\d.e]+)(?: m)?\)", part)
        assert [(name, float(value)) for name, value in listed] == list(parameters)

