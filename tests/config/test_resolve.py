"""The ride specification resolver: one torque origin for derive and simulate on every
ramp kind, and ``--pump NAME`` keeping the scenario's parameters of its own strategy."""

from __future__ import annotations

import json
import math
import tomllib

import numpy as np
import pytest

from halfpipe_cli import defaults
from halfpipe_cli.config.resolve import resolve_ride
from halfpipe_cli.design.derivation import derive
from halfpipe_cli.errors import InputError
from halfpipe_cli.forward.simulation import simulate
from halfpipe_cli.model.pumping import PARAMETERS, Strategy
from tests.conftest import ROOT, run_cli

#: A Taylor expansion point that needs no transition circle (derive's default does).
EXPAND_AT = [0.0, 0.0, 10.0, 0.0, 0.0, 20.0]
SURVEY = ROOT / "docs" / "examples" / "survey.csv"

#: Every ramp kind, blended quarter pipes and superpipes included.
RAMPS = {
    "quarter-pipe": {"preset": "default"},
    "quarter-pipe blended": {"preset": "default", "flat": 1.0, "blend": 1.0},
    "superpipe": {"preset": "superpipe"},
    "superpipe blended": {"preset": "superpipe", "blend": 0.4},
    "curve": {"preset": "default", "ramp": "curve", "x": "3*sin(u)", "y": "3*(1 - cos(u))",
              "u_range": "0,1.5", "origin": "0.1,3.05"},
    "csv": {"preset": "default", "ramp": "csv", "path": str(SURVEY), "smoothing": 0.01,
            "origin": "0,3.5"},
}


def _preset(name: str) -> dict:
    preset = ROOT / "halfpipe_cli" / "config" / "presets" / f"{name}.toml"
    return tomllib.loads(preset.read_text())


def _centre_is_at_radius(ramp, origin, radius: float) -> None:
    """Physics of the default origin: every point of the ramp where the curvature is 1/R
    lies R from it (it is the centre of the transition circle)."""
    points = ramp.evaluate(ramp.check_grid_all())
    on_circle = np.abs(points.kappa - 1 / radius) < 1e-9
    assert on_circle.sum() > 10
    distance = np.hypot(points.x[on_circle] - origin[0], points.y[on_circle] - origin[1])
    np.testing.assert_allclose(distance, radius, rtol=1e-9)


@pytest.mark.parametrize("kind", list(RAMPS))
def test_derive_and_simulate_take_the_same_torque_origin(kind):
    spec = resolve_ride(model="paper", pump="none", **RAMPS[kind])
    derived = derive(spec, expand_at=EXPAND_AT).parameters["origin"]
    ridden = simulate(spec, integrator="native").ride.parameters["model"]["origin"]
    assert derived == ridden == list(spec.paper_origin())
    if "origin" in RAMPS[kind]:  # no transition circle: the origin given is used
        assert ridden == [float(v) for v in RAMPS[kind]["origin"].split(",")]
    else:
        _centre_is_at_radius(spec.ramp, ridden, spec.ramp.radius)


def test_on_a_blended_ramp_the_origin_is_not_the_unblended_centre():
    """The constant-curvature arc of a blended quarter pipe is shifted: its centre is not
    (flat, R), which is what derive took before."""
    spec = resolve_ride(**RAMPS["quarter-pipe blended"])
    origin = spec.paper_origin()
    assert math.dist(origin, (spec.ramp.flat, spec.ramp.radius)) > 1e-3


@pytest.mark.parametrize("kind", ["curve", "csv"])
def test_without_a_transition_circle_both_verbs_ask_for_an_origin(kind):
    options = {k: v for k, v in RAMPS[kind].items() if k != "origin"}
    spec = resolve_ride(model="paper", pump="none", **options)
    messages = []
    for run in (lambda: derive(spec, expand_at=EXPAND_AT), lambda: simulate(spec)):
        with pytest.raises(InputError) as caught:
            run()
        messages.append(caught.value.message)
    assert messages[0] == messages[1]
    assert "needs a torque origin: give origin=X,Y" in messages[0]


def test_derive_and_simulate_agree_on_the_origin_through_the_cli(tmp_path):
    scenario = tmp_path / "blended.toml"
    scenario.write_text((ROOT / "halfpipe_cli" / "config" / "presets" / "default.toml").read_text()
                        .replace("flat = 0.0", "flat = 1.0\nblend = 1.0"))
    derived = run_cli("derive", "--scenario", str(scenario), "--json", "-")
    ridden = run_cli("simulate", "--scenario", str(scenario), "--model", "paper",
                     "--integrator", "native", "--json", "-")
    assert derived.returncode == 0 and ridden.returncode == 0, derived.stderr + ridden.stderr
    origin = json.loads(derived.stdout)["parameters"]["origin"]
    assert origin == json.loads(ridden.stdout)["parameters"]["model"]["origin"]
    assert math.dist(origin, (1.0, 3.5)) > 1e-3  # not the centre without the blend


def _simulate_json(*args: str) -> dict:
    result = run_cli("simulate", *args, "--integrator", "native", "--json", "-")
    assert result.returncode == 0, result.stderr.decode()
    return json.loads(result.stdout)


def test_pump_naming_the_presets_strategy_keeps_its_other_parameters():
    preset = _preset("superpipe")["pumping"]
    ride = _simulate_json("--preset", "superpipe", "--pump", "stand-up",
                          "--pump-param", "h1=0.6", "--pump-param", "h2=1.1")
    law = ride["parameters"]["pumping"]
    assert law["strategy"] == "stand-up"
    assert law["parameters"] == {"h1": 0.6, "h2": 1.1, "y1": preset["y1"], "y2": preset["y2"]}
    # The same ride as the law written out in full.
    explicit = _simulate_json("--preset", "superpipe", "--pump", "stand-up",
                              "--pump-param", "h1=0.6", "--pump-param", "h2=1.1",
                              "--pump-param", f"y1={preset['y1']}",
                              "--pump-param", f"y2={preset['y2']}")
    assert ride["exit"] == explicit["exit"] and ride["left_ramp"] == explicit["left_ramp"]


def test_the_summary_prints_the_law_used():
    result = run_cli("simulate", "--preset", "superpipe", "--pump", "stand-up",
                     "--pump-param", "h2=1.1", "--integrator", "native")
    assert result.returncode == 0, result.stderr.decode()
    y2 = _preset("superpipe")["pumping"]["y2"]
    assert f"h = 0.7 + (1.1 - 0.7)*S((y - 0)/({y2:g} - 0))" in result.stdout.decode()


def test_pump_naming_another_strategy_starts_from_its_defaults():
    ride = _simulate_json("--preset", "superpipe", "--pump", "none")
    assert ride["parameters"]["pumping"]["parameters"] == dict(PARAMETERS[Strategy.NONE])
    ride = _simulate_json("--preset", "paper", "--pump", "stand-up", "--pump-param", "y2=4")
    assert ride["parameters"]["pumping"]["parameters"] == {
        **dict(PARAMETERS[Strategy.STAND_UP]), "y2": 4.0}


def test_a_formula_replaces_the_law_but_keeps_the_optimisers_bounds(tmp_path):
    scenario = tmp_path / "bounds.toml"
    scenario.write_text("[ramp]\nradius = 4.0\n[rider]\nv0 = 9.0\n[pumping]\n"
                        "strategy = \"stand-up\"\ny2 = 2.5\nh_min = 0.6\nh_max = 1.1\n")
    spec = resolve_ride(scenario=scenario, h="0.8")
    assert spec.pumping.formula() == "0.8"
    assert spec.scenario.section("pumping") == {"h": "0.8", "h_min": 0.6, "h_max": 1.1}
    spec = resolve_ride(scenario=scenario, pump="paper")
    assert dict(spec.pumping.parameters) == dict(PARAMETERS[Strategy.PAPER])
    spec = resolve_ride(scenario=scenario, pump="stand-up", pump_params={"h1": 0.6})
    assert dict(spec.pumping.parameters)["y2"] == 2.5


def test_precedence_keyword_over_file_over_defaults(tmp_path):
    scenario = tmp_path / "bare.toml"
    scenario.write_text("[ramp]\nradius = 4.0\n[rider]\nv0 = 9.0\n[model]\ng = 9.8\n")
    spec = resolve_ride(scenario=scenario)
    assert (spec.mass, spec.g, spec.model, spec.contact) == (
        defaults.MASS, 9.8, defaults.MODEL, defaults.CONTACT)
    assert (spec.solver.rtol, spec.solver.atol, spec.solver.t_max) == (
        defaults.RTOL, defaults.ATOL, defaults.T_MAX)
    assert spec.pumping.strategy is Strategy(defaults.PUMPING)
    spec = spec.replace(g=9.7, mass=80.0, rtol=1e-9)
    assert (spec.mass, spec.g, spec.solver.rtol) == (80.0, 9.7, 1e-9)
    assert set(spec.scenario.overridden) == {"model.g", "rider.mass", "solver.rtol"}


def test_the_specification_is_plain_data():
    spec = resolve_ride(preset="superpipe", blend=0.4, model="both")
    data = json.loads(json.dumps(spec.to_dict()))
    assert data["ramp"]["blend"] == 0.4 and data["model"]["name"] == "both"
    assert data["model"]["origin"] == list(spec.paper_origin())
    assert data["rider"] == {"mass": _preset("superpipe")["rider"]["mass"],
                             "v0": _preset("superpipe")["rider"]["v0"]}


def test_unknown_options_and_missing_speed_are_input_errors(tmp_path):
    with pytest.raises(InputError, match="unknown option"):
        resolve_ride(radiuss=3.0)
    scenario = tmp_path / "still.toml"
    scenario.write_text("[ramp]\nradius = 4.0\n")
    with pytest.raises(InputError, match="give v0"):
        resolve_ride(scenario=scenario)
    assert resolve_ride(scenario=scenario, partial=True).v0 is None


@pytest.mark.parametrize("kind", ["quarter-pipe blended", "superpipe blended"])
def test_a_sweep_rides_the_paper_model_about_the_same_origin(kind):
    """A one-ride sweep of a specification is its native simulation: the same torque
    origin on a blended ramp gives the same exit."""
    from halfpipe_cli.forward.sweep import sweep

    spec = resolve_ride(model="paper", pump="none", **RAMPS[kind])
    row = sweep(spec, grid_axes=[f"v0={spec.v0:g}"], workers=1).records()[0]
    ride = simulate(spec, integrator="native").ride
    assert row["error"] == "" and row["outcome"] == ride.outcome.value
    assert row["exit_speed"] == pytest.approx(ride.exit.speed, rel=1e-12)
