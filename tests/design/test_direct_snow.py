"""The direct method on real snow (friction, drag, the frictionless incline).

Its inner model against the closed form on a circle, its exact gradients against central
differences at random decision vectors, the KKT conditions at an optimum, and the exact
re-simulation of the optimum (scipy, in time) against the inner model."""

from __future__ import annotations

import math

import numpy as np
import pytest

from halfpipe_cli.design.direct import DirectOptions, DirectProblem, PumpBounds
from halfpipe_cli.design.direct_gradients import Sensitivities
from halfpipe_cli.errors import InputError
from halfpipe_cli.forward.ride import Snow
from halfpipe_cli.model.pumping import Pumping

G = 9.81
MASS = 70.0
STAND_UP = "0.5 + 0.5*(atan(2*(y - 1))/pi + 0.5)"
SNOW = Snow(friction=0.06, drag_area=0.45, air_density=1.1)
QUANTITIES = ("x", "y", "h", "h_sigma", "w", "load", "kh", "air")


def _problem(law: str = STAND_UP, snow: Snow = SNOW, pump: PumpBounds | None = None,
             height: float = 3.5, v0: float = 9.0, **options) -> DirectProblem:
    settings = {"max_load": 6.5, "basis": 12, "pump": pump, "pump_degree": 4, **options}
    return DirectProblem(Pumping.from_expression(law, "test law"), v0=v0, mass=MASS, g=G,
                         height=height, options=DirectOptions(**settings), snow=snow)


# --- the inner model against a closed form ---------------------------------------------


def _circle_lip_speed(r: float, v0: float, mu: float, k: float, g_c: float) -> float:
    """The CoM's speed at the top of a quarter circle (constant h, CoM radius r) from
    u' + k u = −(2 g_c / r)(sin θ + μ cos θ), u = θ'², by the integrating factor e^{kθ}."""
    e = math.exp(k * math.pi / 2)
    sin_integral = (e * k + 1) / (k * k + 1)
    cos_integral = (e - k) / (k * k + 1)
    u = ((v0 / r) ** 2 - 2 * g_c / r * (sin_integral + mu * cos_integral)) / e
    return r * math.sqrt(u)


@pytest.mark.parametrize("snow", [SNOW, Snow(friction=0.1), Snow(drag_area=0.5),
                                  Snow(incline=18.0)])
def test_inner_model_on_a_circle_is_the_closed_form(snow):
    """On a quarter circle of radius R with h constant the inner model's air height is the
    vertical flight's ln(1 + c v²/g_c)/(2c) (v²/(2 g_c) without drag) from the closed-form
    lip speed, with k = 2μ + ρC_dA r/m = 2μ + 2cr and g_c = g cos β."""
    radius, h, v0 = 4.0, 0.9, 10.0
    problem = _problem("0.9", snow, height=radius, v0=v0)
    z = problem.layout.pack(math.pi / 2, np.ones(problem.layout.curvature))  # L = πR/2
    r = radius - h
    c = snow.drag_per_mass(MASS)
    g_c = G * math.cos(math.radians(snow.incline))
    v = _circle_lip_speed(r, v0, snow.friction, 2 * snow.friction + 2 * c * r, g_c)
    expected = math.log1p(c * v**2 / g_c) / (2 * c) if c > 0 else v**2 / (2 * g_c)
    assert problem.air_height(z) == pytest.approx(expected, rel=1e-9)
    frictionless = _problem("0.9", Snow(), height=radius, v0=v0)
    if not snow.incline:  # friction and drag cost air
        assert problem.air_height(z) < frictionless.air_height(z) - 1e-3


def _flight_apex(u0: float, v0: float, c: float, g_c: float) -> float:
    """The apex of the 2-D flight u' = −c|v|u, v' = −g_c − c|v|v from (u0, v0), integrated."""
    from scipy.integrate import solve_ivp

    def rate(_, q):
        speed = math.hypot(q[0], q[1])
        return [-c * speed * q[0], -g_c - c * speed * q[1], q[1]]

    def top(_, q):
        return q[1]

    top.terminal, top.direction = True, -1
    flight = solve_ivp(rate, (0.0, 100.0), [u0, v0, 0.0], method="DOP853", rtol=1e-13,
                       atol=1e-14, events=top)
    return float(flight.y_events[0][0][2])


@pytest.mark.parametrize(("h_sigma", "tolerance"), [(0.0, 1e-12), (0.0125, 2e-9),
                                                  (0.05, 5e-7)])
def test_the_lip_air_height_is_the_apex_of_the_flight_with_drag(h_sigma, tolerance):
    """At a vertical lip the CoM leaves at √w up and h_σ√w/D across; the emitted air height
    (the apex to second order in the horizontal speed, its error third order) against the
    integrated flight; the straight-up apex misses it by far more where h_σ ≠ 0."""
    from halfpipe_cli.native.build import load_model

    state = load_model().function("arc_length_snow_state")
    w, h, kappa, c, beta = 64.0, 0.9, 0.1, 0.004, math.radians(10.0)
    d = 1 - h * kappa
    air = state([[math.pi / 2, kappa, 0.0, h, h_sigma, 0.0, w]],
                [G, 0.02, 0.05, c, beta])[0, 4]
    expected = _flight_apex(h_sigma * math.sqrt(w) / d, math.sqrt(w), c, G * math.cos(beta))
    assert air == pytest.approx(expected, rel=tolerance)
    straight_up = math.log1p(c * w / (G * math.cos(beta))) / (2 * c)
    assert h_sigma == 0 or abs(straight_up - expected) > 10 * tolerance * expected


# --- exact gradients -------------------------------------------------------------------


def _random_point(problem: DirectProblem, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    starts = problem.start_points()
    _, z = starts[1 + seed % (len(starts) - 1)]
    return z * (1 + 0.1 * rng.standard_normal(len(z)))


def _relative_error(exact: np.ndarray, differences: np.ndarray, scale: float) -> float:
    return float(np.max(np.abs(exact - differences)) / max(np.max(np.abs(exact)), scale))


def _central(problem: DirectProblem, z: np.ndarray, j: int, what):
    step = 1e-6 * max(1.0, abs(z[j]))
    up, down = z.copy(), z.copy()
    up[j] += step
    down[j] -= step
    return [(a - b) / (2 * step) for a, b in zip(what(up), what(down), strict=True)]


@pytest.mark.parametrize(("law", "snow", "pump"), [
    (STAND_UP, SNOW, None),
    ("0.9 + 0.1*sin(y) + 0.01*s**2", Snow(friction=0.1, drag_area=0.35), None),
    ("0.9", SNOW, PumpBounds(0.4, 1.2, 0.25)),
    (STAND_UP, Snow(incline=18.0), None),
])
@pytest.mark.parametrize("seed", [0, 1])
def test_sensitivities_on_snow_match_central_differences(law, snow, pump, seed):
    problem = _problem(law, snow, pump)
    z = _random_point(problem, seed)
    sens = Sensitivities(problem.model, z)
    ride = problem.model.evaluate(z)
    for key in QUANTITIES:
        np.testing.assert_allclose(sens.values[key], ride[key][0], rtol=1e-12, atol=1e-12)
    keys = [k for k in QUANTITIES]
    for j in range(len(z)):
        differences = _central(problem, z, j,
                               lambda v: [problem.model.evaluate(v)[k][0] for k in keys])
        for key, difference in zip(keys, differences, strict=True):
            scale = 1e-3 * float(np.max(np.abs(ride[key][0])))
            assert _relative_error(sens.tangents[key][j], difference, scale) < 1e-6, \
                (key, problem.layout.names()[j])


def test_objective_and_constraint_jacobians_on_snow_match_central_differences():
    problem = _problem()
    z = _random_point(problem, 3)
    jac_f, jac_eq, jac_ineq = problem._jacobian(z)
    for j in range(len(z)):
        df, deq, dineq = _central(problem, z, j, lambda v: problem._values(v[None])[:3])
        for exact, difference in ((jac_f[j], df[0]), (jac_eq[:, j], deq[0]),
                                  (jac_ineq[:, j], dineq[0])):
            assert _relative_error(np.atleast_1d(exact), np.atleast_1d(difference),
                                   1e-3) < 1e-6


def test_the_objective_on_snow_is_the_air_height_of_the_flight_with_drag():
    """−2g·air/v0² with drag (not −w/v0², which has no drag in the flight)."""
    problem = _problem()
    z = _random_point(problem, 2)
    f = problem._values(z[None])[0][0]
    air = problem.air_height(z)
    assert f == pytest.approx(-2 * G * air / 9.0**2, rel=1e-14)
    w = problem.model.evaluate(z)["w"][0, -1, -1]
    assert air < w / (2 * G) * (1 - 1e-3)


# --- the optimum -----------------------------------------------------------------------


@pytest.fixture(scope="module")
def snow_optimum():
    problem = _problem(basis=10, starts=1, refine=0)
    kind, z0 = problem.start_points()[0]
    result = problem.solve_start(0, kind, z0)
    assert result.success
    return problem, np.array(result.z), z0


def test_kkt_conditions_hold_at_the_optimum_on_snow(snow_optimum):
    problem, z, z0 = snow_optimum
    kkt = problem.kkt(z)
    assert kkt["violation"] < 1e-8
    assert kkt["stationarity"] < 1e-6
    assert kkt["complementarity"] < 1e-6
    assert kkt["active"] >= 2
    start = problem.kkt(z0)  # the same check rejects the start
    assert start["stationarity"] > 1e-3 or start["violation"] > 1e-6


def test_the_frictionless_optimum_is_not_stationary_on_snow(snow_optimum):
    """Friction and drag move the optimum: the frictionless one fails the KKT check of the
    problem on snow (so the check sees the snow terms)."""
    problem, _, _ = snow_optimum
    frictionless = _problem(snow=Snow(), basis=10, starts=1, refine=0)
    kind, z0 = frictionless.start_points()[0]
    result = frictionless.solve_start(0, kind, z0)
    assert result.success
    kkt = problem.kkt(np.array(result.z))
    assert kkt["stationarity"] > 1e-4 or kkt["violation"] > 1e-6


# --- the re-simulation -----------------------------------------------------------------


@pytest.fixture(scope="module")
def optimised():
    from halfpipe_cli.design.optimisation import optimise

    return optimise(friction=0.05, drag_area=0.45, air_density=1.0, basis=10, refine=0,
                    starts=2)


def test_the_re_simulation_of_the_optimum_agrees_with_the_inner_model(optimised):
    """The optimum ridden again in time (scipy DOP853, friction and drag, the flight
    integrated with drag) against the inner model: air height within 0.1 %, the load at
    its limit, and the books: pumping + friction + drag + gravity = the change of
    kinetic energy."""
    candidate = optimised["direct"]
    ride = candidate.check.exact
    assert ride.reached_lip
    assert ride.exit.air_height == pytest.approx(candidate.objective, rel=1e-3)
    assert ride.max_normal_load_g == pytest.approx(5.0, rel=1e-3)
    work = ride.work
    assert work.friction < 0 and work.drag < 0
    kinetic = 0.5 * MASS * (ride.exit.speed**2 - 9.0**2)
    total = work.pumping + work.friction + work.drag + work.gravity
    assert total == pytest.approx(kinetic, rel=1e-6, abs=1e-6 * MASS * 9.0**2)


def test_the_result_states_the_snow(optimised):
    out = optimised.to_dict()
    stated = {"friction": 0.05, "drag_area": 0.45, "air_density": 1.0, "incline": 0.0,
              "axial_speed": 0.0}
    assert out["parameters"]["snow"] == stated
    assert out["direct"]["snow"] == stated
    assert out["exact_check"]["parameters"]["model"]["snow"] == stated
    assert out["baseline"]["exact_check"]["parameters"]["model"]["snow"] == stated
    assert "friction" in out["model"]


def test_friction_and_drag_cost_air_within_the_energy_bound(optimised):
    """The energy at the lip (H = 4 m, h from 0.7 m) bounds the apex: air ≤ v0²/(2g) +
    h(0) − H + (W_pump + W_friction + W_drag)/(mg), with W_pump ≤ λ_max m Σdh⁺ = 5 mg ·
    0.3 m; friction and drag (< 0) take their share; the optimum still beats the baseline
    ridden on the same snow."""
    candidate = optimised["direct"]
    ride = candidate.check.exact
    work = ride.work
    bound = 9.0**2 / (2 * G) + 0.7 - 4.0 + (work.pumping + work.friction + work.drag) / (
        MASS * G)
    assert ride.exit.air_height <= bound + 1e-9
    assert work.pumping <= 5.0 * MASS * G * 0.3 * (1 + 1e-9)
    assert candidate.objective > optimised.baseline.exact.exit.air_height


# --- what the inner model cannot take -------------------------------------------------


def test_a_speed_along_the_pipe_is_refused():
    with pytest.raises(InputError) as error:
        _problem(snow=Snow(axial_speed=6.0))
    assert error.value.parameter == "axial_speed"


def test_on_the_incline_with_friction_and_drag_the_3d_ride_agrees_within_0_1_percent():
    """On an 18° pipe the ride in 3-D gains speed along the pipe, which friction and drag
    couple into the cross-section and the inner model leaves out: the optimum's
    re-simulation agrees with it within 0.1 % (and is not the same number: the 3-D ride
    is what is checked), its load held at the limit by the compiled check."""
    from halfpipe_cli.design.optimisation import optimise

    result = optimise(friction=0.05, drag_area=0.45, incline=18.0, basis=10, refine=0,
                      starts=1)
    candidate = result["direct"]
    ride = candidate.check.exact
    assert ride.exit.axial_speed > 1.0
    assert ride.exit.air_height == pytest.approx(candidate.objective, rel=1e-3)
    assert ride.exit.air_height != pytest.approx(candidate.objective, rel=1e-7)
    assert ride.max_normal_load_g <= 5.0 * (1 + 1e-6)
