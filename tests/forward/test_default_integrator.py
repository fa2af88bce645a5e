"""The compiled DOP853 is the default integrator; scipy's solve_ivp is the cross-check.

Also: a native ride's output samples taken from the dense outputs it kept are the samples
of riding it again with them (the route for rides of more steps than it keeps), and what
simulate keeps between calls (scenarios by text, ramps by section, pumping checks per
ramp and law) follows a change of its inputs.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from halfpipe_cli.errors import InputError
from halfpipe_cli.forward import ride as ride_module
from halfpipe_cli.forward.ride import (
    NativeIntegrator,
    ScipyIntegrator,
    default_integrator,
    native_segment_limit,
)
from halfpipe_cli.forward.simulation import ride, simulate
from halfpipe_cli.model.pumping import Pumping
from halfpipe_cli.model.ramps import CurvatureRamp, QuarterPipe, ramp_from_section

G = 9.81


def test_simulate_rides_the_compiled_integrator_unless_told_and_scipy_agrees():
    default = simulate(model="both")
    for result in default.rides:
        assert result.parameters["solver"]["integrator"] == "native"
    scipy = simulate(model="both", integrator="scipy")
    for a, b in zip(default.rides, scipy.rides):
        assert b.parameters["solver"]["integrator"] == "scipy"
        # Same DOP853 method and tolerances (rtol 1e-10): the exits agree far below 1e-8.
        assert a.exit.speed == pytest.approx(b.exit.speed, rel=1e-8)
        assert a.time_to_lip == pytest.approx(b.time_to_lip, rel=1e-8)
        assert a.max_normal_load_g == pytest.approx(b.max_normal_load_g, rel=1e-8)


def test_a_scipy_method_without_an_integrator_chooses_scipy():
    result = simulate(method="RK45", rtol=1e-8, atol=1e-10).ride
    assert result.parameters["solver"]["integrator"] == "scipy"
    assert result.parameters["solver"]["method"] == "RK45"
    with pytest.raises(InputError, match="DOP853 only"):
        simulate(method="RK45", integrator="native")


def test_the_default_of_a_ramp_beyond_the_native_limit_is_scipy_at_the_same_tolerances():
    limit = native_segment_limit()
    breaks = np.linspace(0.0, 5.6, limit + 2)
    kappa = [[(math.pi / 2) / 5.6 * (1 + 0.2 * (-1) ** i)] for i in range(limit + 1)]
    many = CurvatureRamp(breaks, kappa)
    assert many.segments == limit + 1
    chosen = default_integrator(many, rtol=1e-9, atol=1e-11)
    assert isinstance(chosen, ScipyIntegrator)
    assert (chosen.rtol, chosen.atol, chosen.method) == (1e-9, 1e-11, "DOP853")
    assert isinstance(default_integrator(QuarterPipe(3.5, 0.0, 0.5)), NativeIntegrator)


def test_ride_without_an_integrator_is_native_and_conserves_energy():
    ramp, law = QuarterPipe(3.5, 0.0, 0.5), Pumping.named("none", {"h_const": 0.9})
    result = ride(ramp, law, "exact", v0=9.0)
    assert result.parameters["solver"]["integrator"] == "native"
    # Constant h: the CoM rises from h to lip + h (upright on the vert), energy conserved.
    rise = result.exit.position[1] - 0.9
    assert result.exit.speed == pytest.approx(math.sqrt(81 - 2 * G * rise), rel=1e-9)


@pytest.mark.parametrize("options", [
    {"preset": "superpipe"},                                    # junctions
    {"h": "0.7 + 0.3*tanh(y - 1.5)"},                           # thrown off the ramp
    {"h": "0.8 + 0.1*abs(y - 1)", "contact": "bilateral"},      # a kink of h
    {"model": "paper"},
    {"preset": "superpipe-snow"},                               # 8 integrated values
], ids=["junctions", "thrown-off", "kink", "paper", "snow"])
def test_samples_from_kept_dense_outputs_are_those_of_riding_again(options, monkeypatch):
    kept = simulate(**options).rides[0]
    monkeypatch.setattr(ride_module, "DENSE_CAPACITY", 1)  # too few: rides again instead
    again = simulate(**options).rides[0]
    assert kept.trajectory.rows().shape == again.trajectory.rows().shape
    assert np.array_equal(kept.trajectory.rows(), again.trajectory.rows())
    assert np.array_equal(kept.trajectory.segment, again.trajectory.segment)
    assert kept.to_dict() == again.to_dict()


def test_a_changed_scenario_file_is_read_again(tmp_path):
    path = tmp_path / "ride.toml"
    text = "[ramp]\nkind = 'quarter-pipe'\nradius = 3.5\nvert = 0.5\n[rider]\nv0 = {}\n"
    path.write_text(text.format(9.0))
    first = simulate(scenario=path).ride
    path.write_text(text.format(10.0))
    second = simulate(scenario=path).ride
    assert (first.parameters["rider"]["v0"], second.parameters["rider"]["v0"]) == (9.0, 10.0)
    # Constant h (no [pumping]: 0.9 m): the exit speed follows the start speed's energy.
    for result, v0 in ((first, 9.0), (second, 10.0)):
        rise = result.exit.position[1] - 0.9
        assert result.exit.speed == pytest.approx(math.sqrt(v0**2 - 2 * G * rise), rel=1e-9)


def test_ramps_of_equal_sections_are_built_once_and_others_apart():
    section = {"kind": "quarter-pipe", "radius": 3.5, "flat": 0.0, "vert": 0.5}
    assert ramp_from_section(dict(section)) is ramp_from_section(dict(section))
    other = ramp_from_section({**section, "radius": 4.0})
    assert other.radius == 4.0
    curve = {"kind": "curve", "x": "u", "y": "u**2/4", "u_range": (0.0, 3.0)}
    assert ramp_from_section(dict(curve)) is ramp_from_section(dict(curve))
    assert ramp_from_section({**curve, "y": "u**2/5"}).lip().y[0] == pytest.approx(9 / 5)


def test_a_pumping_check_found_once_is_found_again():
    """The checks are kept per ramp and law: the same violation raises on every call."""
    for _ in range(2):
        with pytest.raises(InputError, match="not below the radius of curvature"):
            simulate(radius=1.0, vert=0.0, pump="none", pump_params={"h_const": 1.2})
    assert simulate(radius=1.5, vert=0.0, pump="none", pump_params={"h_const": 1.2}).ride
