"""Plausibility warnings through the CLI: a ride no human could ride is a result (exit 0)
with warnings that say where h leaves the human range or the load passes what a rider
can hold; ``--h-range``, ``--max-load-warning`` and ``[rider]`` keys move the limits."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests.conftest import run_cli

G = 9.81
#: Standing up from 0.7 m to 3 m of CoM height: no human is 3 m tall.
TALL = ("simulate", "--pump", "stand-up", "--pump-param", "h2=3")


def _ride(*args: str) -> tuple[dict, str]:
    result = run_cli(*args, "--json", "-")
    assert result.returncode == 0, result.stderr.decode()
    return json.loads(result.stdout), result.stderr.decode()


def _csv(*args: str) -> dict[str, np.ndarray]:
    result = run_cli(*args, "--csv", "-")
    assert result.returncode == 0, result.stderr.decode()
    lines = result.stdout.decode().splitlines()
    names = lines[0].split(",")
    values = np.array([[float(v) for v in line.split(",")[1:]] for line in lines[1:]])
    return {name: values[:, j] for j, name in enumerate(names[1:])}


def test_a_superhuman_stand_up_is_warned_about_where_it_happens():
    ride, _ = _ride(*TALL)
    warnings = {w["code"]: w for w in ride["warnings"]}
    assert {"rider-h-range", "rider-max-load"} <= set(warnings)
    # Where h passes 1.3 m, from the trajectory: the warning's s range covers it.
    tr = _csv(*TALL)
    above = tr["h"] > 1.3
    h_warning = warnings["rider-h-range"]
    assert h_warning["s"][0] == pytest.approx(tr["s"][above].min(), rel=1e-12)
    assert h_warning["s"][1] == pytest.approx(tr["s"][above].max(), rel=1e-12)
    assert h_warning["time"][0] == pytest.approx(tr["t"][above].min(), rel=1e-12)
    assert "0.3 to 1.3 m" in h_warning["message"]
    # The load (lambda / (m g)) passes 8 g on the ramp, where the warning says.
    load = tr["normal_force"] / (70.0 * G)
    load_warning = warnings["rider-max-load"]
    assert ride["max_normal_load_g"] > 8 and load.max() > 8
    lo, hi = load_warning["s"]
    assert lo <= tr["s"][np.argmax(load)] <= hi
    assert np.all(load[(tr["s"] >= lo) & (tr["s"] <= hi)] > 8 * (1 - 1e-9))
    assert f"reaches {ride['max_normal_load_g']:.4g} g" in load_warning["message"]


def test_the_warnings_are_printed_and_the_exit_code_is_0():
    result = run_cli(*TALL)
    assert result.returncode == 0, result.stderr.decode()
    out = result.stdout.decode()
    assert "outside the range a rider can take (0.3 to 1.3 m" in out
    assert "more than a rider can hold (8 g" in out


def test_the_limits_can_be_moved_by_flags_and_by_the_scenario(tmp_path):
    wide, _ = _ride(*TALL, "--h-range", "0.2,3.5", "--max-load-warning", "5000")
    assert not {"rider-h-range", "rider-max-load"} & {w["code"] for w in wide["warnings"]}
    assert wide["parameters"]["rider_limits"] == {"h_range": [0.2, 3.5],
                                                  "max_load_warning": 5000.0}
    # The default rider (0.7 to 1.0 m, under 5 g) is plausible, until the range shrinks.
    plain, _ = _ride("simulate")
    assert not {"rider-h-range", "rider-max-load"} & {w["code"] for w in plain["warnings"]}
    scenario = tmp_path / "short.toml"
    scenario.write_text('[ramp]\nkind = "quarter-pipe"\nradius = 3.5\nvert = 0.5\n'
                        '[rider]\nv0 = 9.0\nh_range = [0.3, 0.9]\nmax_load_warning = 3\n'
                        '[pumping]\nstrategy = "stand-up"\nh1 = 0.7\nh2 = 1.0\n')
    short, _ = _ride("simulate", "--scenario", str(scenario))
    codes = {w["code"] for w in short["warnings"]}
    assert {"rider-h-range", "rider-max-load"} <= codes
    assert short["max_normal_load_g"] > 3


@pytest.mark.parametrize(("args", "needle"), [
    (("--h-range", "1.3,0.3"), "--h-range: expected MIN,MAX with 0 <= MIN < MAX"),
    (("--h-range", "0.3"), "--h-range: expected 2 finite numbers"),
    (("--max-load-warning", "-1"), "--max-load-warning: expected a finite number > 0"),
])
def test_bad_limits_are_usage_errors(args, needle):
    result = run_cli("simulate", *args)
    assert result.returncode == 2
    assert result.stderr.decode().startswith(f"halfpipe: error: {needle}")
