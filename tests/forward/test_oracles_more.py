"""More oracles of physics.md §3, each derived independently of the code under test.

* the angular momentum about the centre of a circular transition (the exact model's ramp
  force passes through it), integrated along the ride;
* W = ∫ λ dh: a crouch on the vert (where λ = 0 for constant h) does no work at all,
  the same crouch at the bottom of the arc costs about λ Δh;
* the air height and the energy exit speed with g ≠ 9.81;
* the JSON's pumping work against the energy change computed from the JSON alone.

:func:`circle_ride` is an independent solver of the exact model on a circular arc (polar
coordinates about the centre, the angular momentum balance), shared with
``test_optimise.py`` and ``test_perf_rides.py``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pytest
from numpy.polynomial import Polynomial
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicSpline

from halfpipe_cli.forward.ride import NativeIntegrator, PaperModel, ScipyIntegrator
from halfpipe_cli.forward.simulation import ride, simulate
from halfpipe_cli.model.pumping import Pumping
from halfpipe_cli.model.ramps import QuarterPipe
from tests.conftest import run_cli

G = 9.81
MASS = 70.0
TIGHT = ScipyIntegrator(rtol=1e-11, atol=1e-12)

# --- an independent exact model on a circle ------------------------------------------

#: The C³ smoothstep of the stand-up law, as documented (pumping.py, codegen/pumping.py):
#: S(z) = 35z⁴ − 84z⁵ + 70z⁶ − 20z⁷ on [0, 1], 0 below, 1 above.
_SMOOTHSTEP = Polynomial([0, 0, 0, 0, 35, -84, 70, -20])


def stand_up(h1: float, h2: float, y1: float, y2: float) -> Callable[[np.ndarray], tuple]:
    """h, h_y, h_yy of the stand-up law at feet heights y (a NumPy transcription)."""
    step, step1, step2 = _SMOOTHSTEP, _SMOOTHSTEP.deriv(1), _SMOOTHSTEP.deriv(2)

    def law(y):
        z = (np.asarray(y, float) - y1) / (y2 - y1)
        inside = (z > 0) & (z < 1)
        zc = np.clip(z, 0.0, 1.0)
        rise, width = h2 - h1, y2 - y1
        return (h1 + rise * step(zc), np.where(inside, rise * step1(zc) / width, 0.0),
                np.where(inside, rise * step2(zc) / width**2, 0.0))

    return law


@dataclass(frozen=True)
class CircleRide:
    """The exact model on a circular arc of radius R, centre C = (0, R), feet from (0, 0).

    In polar coordinates about C the CoM is at distance r = R − h(y) at angle θ (the feet
    at y = R(1 − cos θ)); the ramp force passes through C, so the angular momentum
    ℓ = r²θ' (per mass) obeys ℓ' = R×g⃗ = −g r sin θ, and the radial balance gives the
    normal force λ/m = rθ'² − r'' + g cos θ.
    """

    radius: float
    g: float
    law: Callable[[np.ndarray], tuple]
    solution: object  # solve_ivp's result, with dense output
    t_top: float      # when the feet reach the top of the arc (θ = π/2)

    def at(self, t: np.ndarray) -> dict[str, np.ndarray]:
        """θ, θ', r, r', CoM speed and λ/m at times t."""
        R, g = self.radius, self.g
        theta, ell = self.solution.sol(t)
        y_theta, y_theta2 = R * np.sin(theta), R * np.cos(theta)
        h, h_y, h_yy = self.law(R * (1 - np.cos(theta)))
        r = R - h
        rate = ell / r**2
        r_dot = -h_y * y_theta * rate
        theta_acc = (-g * r * np.sin(theta) - 2 * r * r_dot * rate) / r**2
        r_acc = -(h_yy * y_theta**2 + h_y * y_theta2) * rate**2 - h_y * y_theta * theta_acc
        return {"theta": theta, "rate": rate, "r": r, "r_dot": r_dot,
                "speed": np.hypot(r_dot, r * rate),
                "load": r * rate**2 - r_acc + g * np.cos(theta)}


def circle_ride(radius: float, law, v0: float, g: float = G) -> CircleRide:
    """Ride the arc (no flat) from the bottom to θ = π/2 at rtol 1e-13: independent of
    halfpipe's ramps, pumping code, models and integrators."""

    def rhs(_t, state):
        theta, ell = state
        h = law(radius * (1 - np.cos(theta)))[0]
        r = radius - h
        return [ell / r**2, -g * r * np.sin(theta)]

    def top(_t, state):
        return state[0] - math.pi / 2

    top.terminal, top.direction = True, 1
    r0 = radius - float(law(0.0)[0])
    # At the bottom y_θ = 0, so r' = 0 and the CoM speed is r θ'.
    solution = solve_ivp(rhs, (0.0, 10.0), [0.0, r0 * v0], method="DOP853", rtol=1e-13,
                         atol=1e-13, dense_output=True, events=top)
    assert solution.status == 1, solution.message
    return CircleRide(radius, g, law, solution, float(solution.t_events[0][0]))


def baseline_air_height(radius: float, vert: float, law, v0: float, g: float = G) -> float:
    """Air height over a quarter pipe (no flat) whose stand-up ends below the vert: the
    CoM rises the vert in free fall (h constant there, no corner at the junction)."""
    arc = circle_ride(radius, law, v0, g)
    top = arc.at(np.array([arc.t_top]))
    assert abs(top["r_dot"][0]) < 1e-12  # h_y = 0 at the junction: no corner
    return float(top["speed"][0]) ** 2 / (2 * g) - vert


# --- 1a: angular momentum about the centre of the arc --------------------------------


@pytest.mark.parametrize("law", [
    Pumping.named("stand-up", {"h1": 0.7, "h2": 1.0, "y1": 0.0, "y2": 3.0}),
    Pumping.named("paper", {"offset": 0.85, "amplitude": -0.4, "steepness": 2.0,
                            "y_mid": 1.5}),
], ids=["stand-up", "arctan-crouch"])
@pytest.mark.parametrize("integrator", [TIGHT, NativeIntegrator(rtol=1e-11, atol=1e-12)],
                         ids=["scipy", "native"])
def test_angular_momentum_about_the_arc_centre_changes_by_the_gravity_torque(law,
                                                                             integrator):
    """On a circular arc the exact model's ramp force λN points at the centre C, so
    d/dt (m R × p') = R × m g⃗ with R = p − C, however h varies: the change of
    L = m R × p' equals the time integral of −m g R_x along the trajectory."""
    radius = 3.5
    centre = np.array([0.0, radius])  # feet at (0, 0) heading +x, the arc turns left
    result = ride(QuarterPipe(radius, 0.0, 0.0), law, "exact", v0=9.0, mass=MASS,
                  integrator=integrator)
    assert result.reached_lip
    tr = result.trajectory
    rx, ry = tr.com_x - centre[0], tr.com_y - centre[1]
    momentum = MASS * (rx * tr.com_vy - ry * tr.com_vx)
    torque = -MASS * G * rx                    # R × m g⃗ with g⃗ = (0, −g)
    # ∫ torque dt by the cubic spline through the ride's samples (step ends and the
    # 801-point grid, dt ≤ 0.65 ms; no junction, so the times increase strictly): error
    # O(dt⁴), measured 6e-11 of the change (the trapezoid's O(dt²) is 3.4e-7).
    assert np.all(np.diff(tr.t) > 0)
    gained = CubicSpline(tr.t, torque).antiderivative()(tr.t)
    scale = np.max(np.abs(gained))
    assert scale > 0.3 * abs(momentum[0])  # gravity changes L by a good fraction of it
    error = np.max(np.abs(momentum - momentum[0] - gained))
    assert error < 1e-8 * scale, error / scale
    assert abs(result.pumping_work) > 100  # h really varies: W is hundreds of joules
    assert not result.warnings
    # The oracle has teeth: the paper's model about the same centre is a torque balance
    # with a centripetal "torque" that is not a real one once h varies, and misses it.
    paper = ride(QuarterPipe(radius, 0.0, 0.0), law, PaperModel(tuple(centre)), v0=9.0,
                 mass=MASS, integrator=integrator).trajectory
    rx, ry = paper.com_x - centre[0], paper.com_y - centre[1]
    momentum = MASS * (rx * paper.com_vy - ry * paper.com_vx)
    gained = CubicSpline(paper.t, -MASS * G * rx).antiderivative()(paper.t)
    assert np.max(np.abs(momentum - momentum[0] - gained)) > 0.1 * scale  # measured 0.25


def test_the_independent_circle_solver_is_the_exact_model():
    """The polar solver above against the ride: same speed, load and lip time (so that
    test_optimise.py and test_perf_rides.py may use it as their reference)."""
    law = stand_up(0.7, 1.0, 0.0, 3.0)
    arc = circle_ride(3.5, law, 9.0)
    result = ride(QuarterPipe(3.5, 0.0, 0.0), Pumping.named("stand-up"), "exact", v0=9.0,
                  integrator=TIGHT)
    tr = result.trajectory
    mine = arc.at(tr.t)
    assert result.time_to_lip == pytest.approx(arc.t_top, rel=1e-10)
    np.testing.assert_allclose(mine["speed"], tr.speed, rtol=1e-9)
    np.testing.assert_allclose(mine["load"] * MASS, tr.normal_force, rtol=1e-9)
    np.testing.assert_allclose(mine["r"], 3.5 - tr.h, rtol=1e-12)


# --- 1b: W = ∫ λ dh: crouch where λ is small, and where it is large ------------------


def _work_from_trajectory(tr) -> float:
    """∫ λ dh along the ride (trapezoid on the samples, junction rows included)."""
    return float(np.sum(0.5 * (tr.normal_force[1:] + tr.normal_force[:-1]) * np.diff(tr.h)))


def test_crouching_where_the_normal_force_is_small_loses_little():
    """The same 0.2 m crouch (h 1.0 → 0.8 m) high on a 2.5 m vert and at the bottom of
    the arc. On the vert κ = 0 and λ = 0 for constant h; the crouch itself takes a pull
    and then a push (λ/m = h_σσσ'² − g h_σ, since σ'' = −g there: −5.1 g to +4.5 g
    here, hence bilateral contact). The ramp force
    λN is horizontal and the CoM's horizontal velocity is zero before and after, so
    W = ∫ λ dh = Δ(½ m v_x²) = 0 exactly, and the exit is that of constant h. At the
    bottom λ ≈ m(g + v0²/(R − h)) ≈ 7 mg, so W ≈ λ Δh costs hundreds of joules."""
    ramp = QuarterPipe(3.5, 0.0, 2.5)             # lip at 6 m
    v0, dh = 12.0, -0.2
    kwargs = {"v0": v0, "mass": MASS, "integrator": TIGHT, "contact": "bilateral"}
    constant = ride(ramp, Pumping.named("none", {"h_const": 1.0}), "exact", **kwargs)
    high = ride(ramp, Pumping.named("stand-up", {"h1": 1.0, "h2": 0.8, "y1": 4.0,
                                                 "y2": 5.5}), "exact", **kwargs)
    low = ride(ramp, Pumping.named("stand-up", {"h1": 1.0, "h2": 0.8, "y1": 0.0,
                                                "y2": 1.5}), "exact", **kwargs)
    for result in (constant, high, low):
        assert result.reached_lip
        # All three exit at the lip height: the exit speeds differ only by W.
        assert result.exit.position[1] == pytest.approx(6.0, abs=1e-12)
    assert low.left_ramp is None                 # low on the arc the load stays positive
    assert high.left_ramp is not None            # ... on the vert λ ≈ 0 goes negative
    # W from the trajectory, independently of the integrated W.
    for result in (high, low):
        tr = result.trajectory
        size = float(np.sum(0.5 * np.abs(tr.normal_force[1:] + tr.normal_force[:-1])
                            * np.abs(np.diff(tr.h))))     # ∫ |λ| |dh|, 420 J high, 773 low
        assert size > 300
        assert abs(result.pumping_work - _work_from_trajectory(tr)) < 1e-5 * size
    loss = {name: 0.5 * MASS * (constant.exit.speed**2 - r.exit.speed**2)
            for name, r in (("high", high), ("low", low))}
    # High on the vert: no work and no loss (the vertical motion is free fall either way).
    assert abs(high.pumping_work) < 1e-6
    assert abs(loss["high"]) < 1e-6
    assert high.exit.velocity[1] == pytest.approx(constant.exit.velocity[1], rel=1e-10)
    # At the bottom: W = λ̄ Δh with λ̄ between the least and the largest λ of the crouch
    # (h is monotone there), and the exit kinetic energy is short by exactly -W.
    tr = low.trajectory
    crouch = (tr.feet_y > 0.0) & (tr.feet_y < 1.5)
    lam = tr.normal_force[crouch]
    assert lam.min() > 0
    assert lam.max() * dh <= low.pumping_work <= lam.min() * dh
    assert loss["low"] == pytest.approx(-low.pumping_work, rel=1e-8)
    bottom = MASS * (G + v0**2 / (3.5 - 1.0))    # λ at the start, before the crouch
    assert low.pumping_work == pytest.approx(bottom * dh, rel=0.3)
    assert loss["low"] > 500                     # joules, against zero high on the vert


# --- 1c: the air height and the energy exit speed with g ≠ 9.81 ---------------------


@pytest.mark.parametrize("g", [3.71, 1.62, 12.5])
@pytest.mark.parametrize("integrator", ["scipy", "native"])
def test_air_height_and_exit_speed_use_the_given_g(g, integrator):
    """Constant h = 0.9 m on the default quarter pipe (lip at 4 m, vertical): the CoM
    rises from 0.9 m to 4 m, so v_exit² = v0² − 2gΔy, the exit velocity is vertical and
    the CoM flies v_exit²/(2g) higher."""
    v0, h = 9.0, 0.9
    result = simulate(g=g, pump="none", pump_params={"h_const": h}, v0=v0,
                      integrator=integrator, rtol=1e-11, atol=1e-12).ride
    assert result.reached_lip and result.parameters["model"]["g"] == g
    rise = 4.0 - h
    expected = v0**2 - 2 * g * rise
    assert result.exit.speed == pytest.approx(math.sqrt(expected), rel=1e-9)
    assert result.exit.vertical_speed == pytest.approx(math.sqrt(expected), rel=1e-9)
    assert result.exit.air_height == pytest.approx(expected / (2 * g), rel=1e-9)
    assert result.exit.air_height == pytest.approx(v0**2 / (2 * g) - rise, rel=1e-9)
    vy = result.exit.velocity[1]
    assert result.exit.air_height == pytest.approx(vy**2 / (2 * g), rel=1e-12)


# --- 1d: the JSON's pumping work is the energy change --------------------------------


def _start_height(pumping: dict) -> float:
    """h at the start (feet at (0, 0), s = 0) from the JSON's pumping law, by the
    documented formulas of the two strategies used here."""
    p = pumping["parameters"]
    if pumping["strategy"] == "stand-up":
        z = min(max((0.0 - p["y1"]) / (p["y2"] - p["y1"]), 0.0), 1.0)
        return p["h1"] + (p["h2"] - p["h1"]) * float(_SMOOTHSTEP(z))
    assert pumping["strategy"] == "paper"
    return p["offset"] + p["amplitude"] * math.atan(p["steepness"] * (0.0 - p["y_mid"])) / math.pi


PAPER_CROUCH = ("--pump", "paper", "--pump-param", "offset=0.9", "--pump-param",
                "amplitude=-0.3", "--pump-param", "steepness=1.5", "--pump-param", "y_mid=2")


@pytest.mark.parametrize(("args", "h_start"), [
    ((), 0.7),                                  # the default preset: stand-up, h(0) = h1
    # A crouch that goes on up the vert (a corner at the arc → vert junction, whose
    # energy jump W includes), another mass, g and v0: h(0) = 0.9 + 0.3 atan(3)/π.
    ((*PAPER_CROUCH, "--mass", "82", "--g", "9.6", "--v0", "10"),
     0.9 + 0.3 * math.atan(3.0) / math.pi),
], ids=["default", "varied-h"])
def test_json_pumping_work_is_the_energy_change(args, h_start):
    """E_end − E_start = ½m(v_exit² − v0²) + mg(y_exit − y_start) from the JSON's exit and
    parameters, with the CoM starting at (0, h(y = 0, s = 0)) above the feet at (0, 0)."""
    result = run_cli("simulate", "--quiet", "--json", "-", *args)
    assert result.returncode == 0, result.stderr.decode()
    data = json.loads(result.stdout)
    assert data["model"] == "exact" and data["reached_lip"]
    parameters = data["parameters"]
    mass, v0 = parameters["rider"]["mass"], parameters["rider"]["v0"]
    g = parameters["model"]["g"]
    assert _start_height(parameters["pumping"]) == pytest.approx(h_start, rel=1e-12)
    velocity, position = data["exit"]["velocity"], data["exit"]["position"]
    change = (0.5 * mass * (velocity[0] ** 2 + velocity[1] ** 2 - v0**2)
              + mass * g * (position[1] - h_start))
    assert abs(data["pumping_work"]) > 100
    assert data["pumping_work"] == pytest.approx(change, rel=1e-6)
    assert data["exit"]["air_height"] == pytest.approx(velocity[1] ** 2 / (2 * g), rel=1e-12)
    if args:
        assert (mass, g, v0) == (82.0, 9.6, 10.0)
        assert data["pumping_work"] < 0             # a crouch where the load is large
        assert [w["code"] for w in data["warnings"]] == ["junction-corner"]


def test_native_and_scipy_pumping_work_agree_with_the_circle_solver():
    """The pumping work of the default stand-up on the bare arc is the energy the
    independent polar solver gains: ½m(v_top² − v0²) + mg(y_top − h1)."""
    law = stand_up(0.7, 1.0, 0.0, 3.0)
    arc = circle_ride(3.5, law, 9.0)
    top = arc.at(np.array([arc.t_top]))
    gain = 0.5 * MASS * (top["speed"][0] ** 2 - 81.0) + MASS * G * (3.5 - 0.7)
    for integrator in (TIGHT, NativeIntegrator(rtol=1e-11, atol=1e-12)):
        result = ride(QuarterPipe(3.5), Pumping.named("stand-up"), "exact", v0=9.0,
                      integrator=integrator)
        assert result.pumping_work == pytest.approx(gain, rel=1e-8)
