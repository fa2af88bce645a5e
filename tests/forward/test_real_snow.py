"""Real snow (physics.md §5): friction, drag, the inclined pipe and the speed along it,
against closed forms, the energy books and the symbolic model."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
import sympy as sp

from codegen import forward
from codegen import notation as n
from codegen.geometry import com_path_derivatives, frame
from halfpipe_cli.forward.ride import (
    ExactModel,
    NativeIntegrator,
    NativeRide,
    Outcome,
    ScipyIntegrator,
    Snow,
)
from halfpipe_cli.forward.simulation import ride
from halfpipe_cli.model.pumping import Pumping
from halfpipe_cli.model.ramps import QuarterPipe
from halfpipe_cli.native.build import load_model
from tests.conftest import run_cli

G = 9.81
MASS = 70.0
TIGHT = {"scipy": ScipyIntegrator(rtol=1e-12, atol=1e-12),
         "native": NativeIntegrator(rtol=1e-12, atol=1e-12)}
CONSTANT = Pumping.named("none", {"h_const": 0.9})
STAND_UP = Pumping.named("stand-up", {"h1": 0.7, "h2": 1.0, "y1": 0.0, "y2": 3.0})
SNOW = Snow(friction=0.06, drag_area=0.45, air_density=1.0, incline=18.0, axial_speed=6.0)


def _ride(ramp, pumping, snow, integrator="native", v0=12.0, **kwargs):
    return ride(ramp, pumping, ExactModel(snow), v0=v0, mass=MASS, g=G,
                integrator=TIGHT[integrator], **kwargs)


# --- the symbolic model ----------------------------------------------------------------


def test_frictionless_model_is_the_grown_one_with_every_new_term_zero():
    """forward_exact's σ'' and λ/m are the grown model's at μ = c = β = 0, z' = 0, and the
    2x2 system's solution satisfies the vector equation of physics.md §5 in world axes."""
    grown = forward.grown_model()
    zero = forward.FRICTIONLESS
    by_hand = ((-n.g * sp.sin(n.theta) + (2 * n.h_s * n.kappa + n.h * n.kappa_s) * n.speed**2)
               / (1 - n.h * n.kappa))
    assert sp.simplify(grown["accel"].xreplace(zero) - by_hand) == 0
    force = grown["normal_force"].xreplace(zero)
    assert sp.simplify(force - forward.normal_force_per_mass(by_hand)) == 0
    # The vector equation: P_σ σ'' + P_σσ σ'² = λN − μλ(σ'/|v_f|)T − c|v|P_σ σ' + (0, −g cos β)
    tangent, normal = frame(n.theta)
    p_s, p_ss = com_path_derivatives(n.theta, n.kappa, n.kappa_s, n.h, n.h_s, n.h_ss)
    speed3 = sp.sqrt((p_s.dot(p_s)) * n.speed**2 + n.axial_speed**2)
    feet = sp.sqrt(n.speed**2 + n.axial_speed**2)
    lam = grown["normal_force"]
    residual = (p_s * grown["accel"] + p_ss * n.speed**2 - lam * normal
                + n.mu * lam * (n.speed / feet) * tangent + n.drag * speed3 * p_s * n.speed
                - sp.Matrix([0, -n.g * sp.cos(n.incline)]))
    axial = (grown["axial_accel"] - n.g * sp.sin(n.incline) + n.mu * lam * n.axial_speed / feet
             + n.drag * speed3 * n.axial_speed)
    rng = np.random.default_rng(3)
    symbols = [n.theta, n.kappa, n.kappa_s, n.h, n.h_s, n.h_ss, n.speed, n.axial_speed, n.g,
               n.mu, n.drag, n.incline]
    for _ in range(5):
        values = dict(zip(symbols, rng.uniform(0.05, 0.9, len(symbols)).tolist()))
        for expr in (*residual, axial):
            assert abs(float(expr.xreplace(values).evalf())) < 1e-12


def test_energy_rate_of_the_grown_model_is_pumping_friction_and_drag():
    """d/dt(½|v|² + g(p_y cos β − z sin β)) along the model = the three power terms."""
    grown = forward.grown_model()
    tangent, normal = frame(n.theta)
    p_s, p_ss = com_path_derivatives(n.theta, n.kappa, n.kappa_s, n.h, n.h_s, n.h_ss)
    velocity = p_s * n.speed
    acceleration = p_s * grown["accel"] + p_ss * n.speed**2
    rate = (velocity.dot(acceleration) + n.axial_speed * grown["axial_accel"]
            + n.g * (velocity[1] * sp.cos(n.incline) - n.axial_speed * sp.sin(n.incline)))
    books = grown["pumping_power"] + grown["friction_power"] + grown["drag_power"]
    rng = np.random.default_rng(5)
    symbols = [n.theta, n.kappa, n.kappa_s, n.h, n.h_s, n.h_ss, n.speed, n.axial_speed, n.g,
               n.mu, n.drag, n.incline]
    for _ in range(5):
        values = dict(zip(symbols, rng.uniform(0.05, 0.9, len(symbols)).tolist()))
        assert abs(float((rate - books).xreplace(values).evalf())) < 1e-12


# --- the circle ------------------------------------------------------------------------


def circle_exit_speed(radius, h, v0, mu, drag_area, rho, incline_deg, mass=MASS, g=G):
    """u' + k u = −(2 g_c / r)(sin θ + μ cos θ), u = θ'², solved by the integrating factor
    e^{kθ} from θ = 0 to π/2; the CoM's speed r √u there."""
    r = radius - h
    k = 2 * mu + rho * drag_area * r / mass
    g_c = g * math.cos(math.radians(incline_deg))
    theta = math.pi / 2
    # ∫_0^θ e^{kφ} sin φ dφ and ∫_0^θ e^{kφ} cos φ dφ
    e = math.exp(k * theta)
    sin_integral = (e * (k * math.sin(theta) - math.cos(theta)) + 1) / (k * k + 1)
    cos_integral = (e * (k * math.cos(theta) + math.sin(theta)) - k) / (k * k + 1)
    u = ((v0 / r) ** 2 - 2 * g_c / r * (sin_integral + mu * cos_integral)) / e
    return r * math.sqrt(u)


@pytest.mark.parametrize("integrator", ["scipy", "native"])
@pytest.mark.parametrize("mu, drag_area, incline", [(0.08, 0.0, 0.0), (0.0, 0.5, 0.0),
                                                    (0.05, 0.45, 0.0), (0.0, 0.0, 18.0)])
def test_circle_exit_speed_matches_the_integrating_factor(integrator, mu, drag_area, incline):
    """The closed form holds without speed along the pipe: on an incline z' grows by
    g sin β, so there it is tested without friction and drag (they would couple z')."""
    snow = Snow(friction=mu, drag_area=drag_area, air_density=1.1, incline=incline)
    result = _ride(QuarterPipe(4.0), CONSTANT, snow, integrator, v0=10.0)
    assert result.outcome is Outcome.LIP
    expected = circle_exit_speed(4.0, 0.9, 10.0, mu, drag_area, 1.1, incline)
    assert result.exit.speed == pytest.approx(expected, rel=1e-9)


def test_circle_linear_arc_length_form_matches_the_closed_form():
    """dw/dσ = A w + B (arc_length_snow_coefficients) integrated over the circle gives
    w = v² of the closed form at the lip (both hold z' = 0, also on the incline)."""
    from scipy.integrate import solve_ivp

    coefficients = load_model().function("arc_length_snow_coefficients")
    radius, h, v0, mu, drag_area, rho, incline = 4.0, 0.9, 10.0, 0.05, 0.45, 1.1, 18.0
    c = rho * drag_area / (2 * MASS)
    par = [G, 1e-6, mu, c, math.radians(incline)]

    def rate(sigma, w):
        a, b = coefficients([sigma / radius, 1 / radius, 0.9, 0.0, 0.0, 0.0], par)
        return [a * w[0] + b]

    end = solve_ivp(rate, (0.0, radius * math.pi / 2), [v0**2], rtol=1e-12, atol=1e-12)
    expected = circle_exit_speed(radius, h, v0, mu, drag_area, rho, incline)
    assert math.sqrt(end.y[0, -1]) == pytest.approx(expected, rel=1e-9)


def test_linear_arc_length_form_matches_the_time_domain_ride():
    """On a quarter pipe with junctions and a stand-up, with friction and drag, the
    arc-length form's w at the lip is the time-domain ride's ((1 − hκ) σ')² there (w is
    continuous at the junctions, as the ride's jump rule keeps (1 − hκ) σ')."""
    from scipy.integrate import solve_ivp

    snow = dataclasses.replace(SNOW, axial_speed=0.0, incline=0.0)  # z' stays 0
    ramp = QuarterPipe(3.5, 1.0, 0.5)
    result = _ride(ramp, STAND_UP, snow, "scipy", v0=11.0)
    assert result.outcome is Outcome.LIP
    obs = result.trajectory.extras
    w_end = (obs["one_minus_hk"][-1] * result.trajectory.ds_dt[-1]) ** 2
    coefficients = load_model().function("arc_length_snow_coefficients")
    par = [G, 1e-6, snow.friction, snow.drag_per_mass(MASS), math.radians(snow.incline)]

    def rate(sigma, w):
        point = ramp.evaluate(np.array([sigma]))
        h, h_s, h_ss = STAND_UP.along(point, np.array([sigma]))[0]
        a, b = coefficients([float(point.theta[0]), float(point.kappa[0]), h, h_s, h_ss,
                             float(point.kappa_s[0])], par)
        return [a * w[0] + b]

    start = obs["one_minus_hk"][0] ** 2 * result.trajectory.ds_dt[0] ** 2
    end = solve_ivp(rate, (0.0, ramp.length), [start], rtol=1e-11, atol=1e-11,
                    max_step=0.05)
    assert end.y[0, -1] == pytest.approx(w_end, rel=1e-7)


# --- the flight ------------------------------------------------------------------------


@pytest.mark.parametrize("integrator", ["scipy", "native"])
def test_vertical_flight_with_quadratic_drag_reaches_the_log_apex(integrator):
    snow = Snow(drag_area=0.5, air_density=1.2)
    result = _ride(QuarterPipe(3.5, 1.0, 0.5), CONSTANT, snow, integrator)
    c = snow.drag_per_mass(MASS)
    v = result.exit.vertical_speed
    assert abs(result.exit.velocity[0]) < 1e-9 * v
    assert result.flight.apex == pytest.approx(math.log(1 + c * v**2 / G) / (2 * c), rel=1e-9)
    assert result.exit.air_height == result.flight.apex
    assert result.flight.landing_speed < v  # drag took energy on the way up and down


def test_flight_without_drag_on_the_incline_is_the_parabola():
    """No drag: apex v_y²/(2 g cos β), time 2 v_y/(g cos β), distance z'·t + ½ g sin β t²."""
    snow = Snow(incline=18.0, axial_speed=4.0)
    result = _ride(QuarterPipe(3.5, 1.0, 0.5), CONSTANT, snow)
    g_c, g_a = G * math.cos(math.radians(18)), G * math.sin(math.radians(18))
    v = result.exit.vertical_speed
    time = 2 * v / g_c
    assert result.flight.apex == pytest.approx(v**2 / (2 * g_c), rel=1e-10)
    assert result.flight.time == pytest.approx(time, rel=1e-10)
    w = result.exit.axial_speed
    assert result.flight.distance_along_pipe == pytest.approx(w * time + g_a * time**2 / 2,
                                                              rel=1e-10)
    assert result.flight.landing_speed == pytest.approx(math.hypot(v, w + g_a * time),
                                                        rel=1e-10)


# --- the incline -----------------------------------------------------------------------


@pytest.mark.parametrize("integrator", ["scipy", "native"])
def test_frictionless_incline_decouples(integrator):
    """Without friction and drag the cross-section rides with g cos β and z'' = g sin β."""
    beta = math.radians(18.0)
    ramp = QuarterPipe(3.5, 1.0, 0.5)
    inclined = _ride(ramp, STAND_UP, Snow(incline=18.0, axial_speed=5.0), integrator)
    flat = ride(ramp, STAND_UP, "exact", v0=12.0, mass=MASS, g=G * math.cos(beta),
                integrator=TIGHT[integrator])
    assert inclined.time_to_lip == pytest.approx(flat.time_to_lip, rel=1e-9)
    assert inclined.exit.speed == pytest.approx(flat.exit.speed, rel=1e-9)
    assert inclined.exit.air_height == pytest.approx(flat.exit.air_height, rel=1e-9)
    tr = inclined.trajectory
    np.testing.assert_allclose(tr.axial_speed, 5.0 + G * math.sin(beta) * tr.t, rtol=1e-10)
    np.testing.assert_allclose(tr.z, 5.0 * tr.t + 0.5 * G * math.sin(beta) * tr.t**2,
                               rtol=1e-9, atol=1e-12)


# --- the energy books ------------------------------------------------------------------


@pytest.mark.parametrize("integrator", ["scipy", "native"])
def test_energy_books_balance_with_every_term(integrator):
    result = _ride(QuarterPipe(3.5, 1.0, 0.5, blend=0.3), STAND_UP, SNOW, integrator)
    assert result.outcome is Outcome.LIP
    tr = result.trajectory
    kinetic = 0.5 * MASS * (12.0**2 + 6.0**2)
    books = tr.energy - tr.energy[0] - tr.pumping_work - tr.friction_work - tr.drag_work
    assert np.max(np.abs(books)) / kinetic < 1e-9
    assert abs(result.energy_drift) < 1e-9
    work = result.work
    assert work.friction < 0 and work.drag < 0 and work.pumping > 0
    speed = tr.extras["com_speed"]
    kinetic_change = 0.5 * MASS * (speed[-1] ** 2 - speed[0] ** 2)
    total = work.pumping + work.friction + work.drag + work.gravity
    assert total == pytest.approx(kinetic_change, rel=1e-9)
    assert np.all(np.diff(tr.friction_work) <= 0) and np.all(np.diff(tr.drag_work) <= 0)


def test_native_and_scipy_carry_the_same_physics():
    ramp = QuarterPipe(3.5, 1.0, 0.5)
    native = _ride(ramp, STAND_UP, SNOW, "native")
    scipy = _ride(ramp, STAND_UP, SNOW, "scipy")
    frictionless = _ride(ramp, STAND_UP, Snow(), "native")
    for a, b in ((native.exit.speed, scipy.exit.speed),
                 (native.exit.axial_speed, scipy.exit.axial_speed),
                 (native.work.friction, scipy.work.friction),
                 (native.work.drag, scipy.work.drag),
                 (native.flight.apex, scipy.flight.apex)):
        assert a == pytest.approx(b, rel=1e-8)
    assert native.flight.apex < frictionless.flight.apex


# --- stalls and the undefined friction direction ---------------------------------------


@pytest.mark.parametrize("integrator", ["scipy", "native"])
def test_a_ride_that_friction_stops_stalls_and_says_where(integrator):
    result = _ride(QuarterPipe(3.5, 1.0, 0.5), CONSTANT, Snow(friction=0.6), integrator,
                   v0=6.0)
    assert result.outcome is Outcome.STALLED and result.stalled
    assert abs(result.trajectory.ds_dt[-1]) < 1e-9
    stall = [w for w in result.warnings if w.code == "stalled"]
    assert stall and stall[0].s is not None and stall[0].position is not None
    assert 0 < stall[0].s[0] < QuarterPipe(3.5, 1.0, 0.5).length


def test_friction_direction_at_rest_is_zero_not_nan():
    """|v_f| = 0 (σ' = z' = 0): the emitted model gives finite values, no friction."""
    f = load_model().function("forward_snow")
    out = f([0.3, 0.2, 0.0, 0.9, 0.0, 0.0, 0.0, 0.0], [G, 0.5, 0.01, 0.3])
    assert np.all(np.isfinite(out))
    assert out[4] == 0.0  # friction power
    native = NativeRide(QuarterPipe(3.5), CONSTANT, ExactModel(Snow(friction=0.5)), g=G,
                        mass=MASS, v0=5.0)
    state = native.initial_state()
    state[2] = 0.0
    assert np.all(np.isfinite(native.rhs(0, 0.0, state)))


# --- frictionless rides stay the fast path ---------------------------------------------


def test_frictionless_rides_integrate_four_values_and_real_snow_eight():
    ramp = QuarterPipe(3.5)
    assert NativeRide(ramp, CONSTANT, ExactModel(), g=G, mass=MASS, v0=9.0).dimension == 4
    assert NativeRide(ramp, CONSTANT, ExactModel(SNOW), g=G, mass=MASS, v0=9.0).dimension == 8


# --- bad input -------------------------------------------------------------------------


@pytest.mark.parametrize("flag, value", [("--friction", "-0.1"), ("--friction", "1.5"),
                                         ("--drag-area", "-1"), ("--air-density", "0"),
                                         ("--incline", "90"), ("--incline", "-1"),
                                         ("--axial-speed", "inf"), ("--friction", "nan")])
def test_bad_snow_flags_exit_2_naming_the_flag(flag, value):
    result = run_cli("simulate", flag, value)
    assert result.returncode == 2
    assert flag in result.stderr.decode() and "Traceback" not in result.stderr.decode()


@pytest.mark.parametrize("section, key, value", [("model", "friction", "1.2"),
                                                 ("rider", "drag_area", "-0.3"),
                                                 ("model", "air_density", "0.0"),
                                                 ("model", "incline", "95.0")])
def test_bad_snow_scenario_keys_exit_2_naming_the_key(tmp_path, section, key, value):
    path = tmp_path / "bad.toml"
    path.write_text("[ramp]\nkind = \"quarter-pipe\"\nradius = 3.5\n[rider]\nv0 = 9.0\n"
                    + (f"{key} = {value}\n" if section == "rider" else
                       f"[{section}]\n{key} = {value}\n"))
    result = run_cli("simulate", "--scenario", str(path))
    assert result.returncode == 2
    assert f"[{section}].{key}" in result.stderr.decode()


def test_paper_model_refuses_real_snow():
    result = run_cli("simulate", "--model", "paper", "--friction", "0.1")
    assert result.returncode == 2 and "--friction" in result.stderr.decode()


def test_sweep_grid_of_friction_and_drag_area(tmp_path):
    out = tmp_path / "sweep.json"
    result = run_cli("sweep", "--grid", "friction=0,0.08", "--grid", "drag_area=0,0.5",
                     "--json", str(out), "--workers", "1", "--quiet")
    assert result.returncode == 0, result.stderr.decode()
    rows = json.loads(out.read_text())["rows"]
    by = {(r["friction"], r["drag_area"]): r for r in rows}
    assert by[(0.0, 0.0)]["air_height"] > by[(0.08, 0.0)]["air_height"]
    assert by[(0.0, 0.0)]["air_height"] > by[(0.0, 0.5)]["air_height"]
    assert by[(0.08, 0.5)]["friction_work"] < 0 and by[(0.08, 0.5)]["drag_work"] < 0
    assert by[(0.0, 0.0)]["friction_work"] == 0


def test_integrated_flight_without_drag_or_incline_is_the_closed_form():
    """hp_ride_flight on a frictionless ride (which reports the closed form) agrees with it."""
    ramp = QuarterPipe(3.5, 1.0, 0.5)
    native = NativeRide(ramp, STAND_UP, ExactModel(), g=G, mass=MASS, v0=12.0)
    raw = TIGHT["native"].run(native, 60.0, "unilateral")
    result = ride(ramp, STAND_UP, "exact", v0=12.0, mass=MASS, g=G, integrator=TIGHT["native"])
    flight = native.flight(raw.segment_end, raw.y_end)
    assert flight["apex"] == pytest.approx(result.flight.apex, rel=1e-10)
    assert flight["time"] == pytest.approx(result.flight.time, rel=1e-10)
    assert flight["landing_speed"] == pytest.approx(result.exit.speed, rel=1e-10)
    assert abs(flight["distance_along_pipe"]) < 1e-12
