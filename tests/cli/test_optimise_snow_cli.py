"""``halfpipe optimise`` on real snow through a subprocess: the flags act, the JSON and the
summary state them, and bad values exit 2 naming the flag or the scenario key."""

from __future__ import annotations

import json

import pytest

from tests.conftest import run_cli

FAST = ("--starts", "1", "--basis", "8", "--refine", "0")


def test_snow_flags_reach_the_result(tmp_path):
    target = tmp_path / "snow.json"
    result = run_cli("optimise", *FAST, "--friction", "0.05", "--drag-area", "0.45",
                     "--air-density", "1.1", "--json", str(target))
    assert result.returncode == 0, result.stderr.decode()
    data = json.loads(target.read_text())
    stated = {"friction": 0.05, "drag_area": 0.45, "air_density": 1.1, "incline": 0.0,
              "axial_speed": 0.0}
    assert data["parameters"]["snow"] == stated
    assert data["exact_check"]["parameters"]["model"]["snow"] == stated
    assert data["exact_check"]["work"]["friction"] < 0
    assert data["exact_check"]["work"]["drag"] < 0
    assert data["objective"] == pytest.approx(data["exact_check"]["exit"]["air_height"],
                                              rel=1e-3)
    assert "snow (exact model): friction mu = 0.05" in result.stdout.decode()


def test_a_frictionless_incline_is_g_cos_beta(tmp_path):
    """Without friction and drag the cross-section decouples exactly (g cos β): the inner
    model agrees with the re-simulation in 3-D, where the speed along the pipe grows."""
    target = tmp_path / "incline.json"
    result = run_cli("optimise", *FAST, "--incline", "18", "--json", str(target), "--quiet")
    assert result.returncode == 0, result.stderr.decode()
    data = json.loads(target.read_text())
    assert data["parameters"]["snow"]["incline"] == 18.0
    assert data["exact_check"]["exit"]["axial_speed"] > 1.0
    assert data["objective"] == pytest.approx(data["exact_check"]["exit"]["air_height"],
                                              rel=1e-6)


@pytest.mark.parametrize(("args", "message"), [
    (("--friction", "1.5"), "--friction"),
    (("--friction", "nan"), "--friction"),
    (("--drag-area", "-0.1"), "--drag-area"),
    (("--air-density", "0"), "--air-density"),
    (("--incline", "90"), "--incline"),
    (("--preset", "superpipe-snow"), "speed along it at the start must be 0"),
])
def test_bad_snow_exits_2(args, message, tmp_path):
    target = tmp_path / "never.json"
    result = run_cli("optimise", *FAST, *args, "--json", str(target))
    assert result.returncode == 2, result.stderr.decode()
    stderr = result.stderr.decode()
    assert message in stderr and "Traceback" not in stderr
    assert not target.exists()


def test_a_bad_scenario_key_names_the_key(tmp_path):
    scenario = tmp_path / "bad.toml"
    scenario.write_text("[model]\nfriction = -0.1\n")
    result = run_cli("optimise", *FAST, "--scenario", str(scenario))
    assert result.returncode == 2, result.stderr.decode()
    assert "friction" in result.stderr.decode()
