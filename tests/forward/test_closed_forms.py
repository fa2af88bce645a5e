"""The closed forms emitted by codegen (``flight.py``, ``forward.kink_impulse``), through
the functions that call them, against kinematics and energy books worked out here.

The drag-free flight from the CoM's exit state (y0, v_y) under g_c = g cos β is
y(t) = y0 + v_y t − ½ g_c t²: its apex is where y'(t) = 0, it is back at y0 at the other
root of y(t) = y0; both are also found by integrating y'' = −g_c numerically, which
knows no closed form.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from halfpipe_cli.forward.flight import flight_path
from halfpipe_cli.forward.ride import ExactModel, Snow
from halfpipe_cli.forward.simulation import ride
from halfpipe_cli.forward.summary import (
    apex_above,
    closed_flight,
    closed_flight_time,
    energy_drift,
)
from halfpipe_cli.model.pumping import Pumping
from halfpipe_cli.model.ramps import QuarterPipe


def _integrated_flight(y0: float, vy: float, gravity: float) -> tuple[float, float]:
    """Apex height and time back to y0 of y'' = −gravity, by DOP853 with events."""
    def rising(_t, q):
        return q[1]

    def back(t, q):
        return q[0] - y0 if t > 0 else 1.0

    rising.terminal, back.terminal, back.direction = False, True, -1
    solution = solve_ivp(lambda _t, q: [q[1], -gravity], (0.0, 100.0), [y0, vy],
                         method="DOP853", events=(rising, back), rtol=1e-12, atol=1e-12)
    return float(solution.y_events[0][0][0]), float(solution.t_events[1][0])


def test_the_flight_apex_and_time_are_the_parabola_s(rng):
    for _ in range(20):
        y0, vy, lip = rng.uniform(0.5, 6.0), rng.uniform(0.1, 12.0), rng.uniform(3.0, 6.0)
        g, beta = rng.uniform(1.6, 25.0), rng.uniform(0.0, 1.2)
        gc = g * math.cos(beta)
        t_apex = vy / gc  # y'(t) = vy − gc t = 0
        apex = y0 + vy * t_apex - 0.5 * gc * t_apex**2 - lip
        t_back = max(np.roots([-0.5 * gc, vy, 0.0]).real)  # y(t) = y0, t > 0
        flight = closed_flight(y0, vy, g, lip, beta)
        assert flight["apex_above"][0] == pytest.approx(apex, rel=1e-12, abs=1e-12)
        assert flight["air_time"][0] == pytest.approx(t_back, rel=1e-12)
        integrated_apex, integrated_time = _integrated_flight(y0, vy, gc)
        assert flight["apex_above"][0] == pytest.approx(integrated_apex - lip, rel=1e-9,
                                                        abs=1e-9)
        assert flight["air_time"][0] == pytest.approx(integrated_time, rel=1e-9)


def test_a_frictionless_flight_is_v_y_squared_over_2g_and_2_v_y_over_g():
    vy, g = np.array([1.0, 4.0, 9.5]), np.array([9.81, 3.71, 24.79])
    np.testing.assert_allclose(apex_above(0.0, vy, g, 0.0), vy**2 / (2 * g), rtol=1e-15)
    np.testing.assert_allclose(closed_flight_time(vy, g), 2 * vy / g, rtol=1e-15)


def test_the_incline_takes_gravity_out_of_the_cross_section():
    vy, g, beta = 6.0, 9.81, math.radians(30.0)
    assert closed_flight_time(vy, g, beta)[0] == pytest.approx(2 * vy / (g * math.sqrt(0.75)),
                                                               rel=1e-15)
    assert apex_above(4.0, vy, g, 4.0, beta)[0] == pytest.approx(
        vy**2 / (2 * g * math.sqrt(0.75)), rel=1e-15)


def test_a_com_that_does_not_rise_does_not_fly():
    flight = closed_flight(np.array([3.2, 3.2, 4.0]), np.array([-2.0, 0.0, -0.5]), 9.81, 4.0)
    np.testing.assert_array_equal(flight["apex_above"], [3.2 - 4.0, 3.2 - 4.0, 0.0])
    np.testing.assert_array_equal(flight["air_time"], [0.0, 0.0, 0.0])


def test_an_unknown_vertical_speed_gives_no_flight():
    flight = closed_flight([3.0, 3.0], [math.nan, 2.0], [9.81, 9.81], [4.0, 4.0])
    assert np.isnan(flight["apex_above"][0]) and np.isnan(flight["air_time"][0])
    assert np.isfinite(flight["apex_above"][1]) and np.isfinite(flight["air_time"][1])
    assert closed_flight([], [], 9.81, 4.0)["apex_above"].shape == (0,)


# --- the sampled flight path (figures) --------------------------------------------------


def _exit(position, velocity, g=9.81, snow=None, flight=None, axial_speed=0.0):
    """A ride's exit as the figures see it (the fields flight_path reads)."""
    return SimpleNamespace(
        exit=SimpleNamespace(position=position, velocity=velocity, axial_speed=axial_speed),
        parameters={"model": {"g": g, **({"snow": snow} if snow else {})},
                    "rider": {"mass": 70.0}},
        flight=flight)


def test_the_drawn_flight_without_drag_is_the_parabola():
    x0, y0, vx, vy, g = 1.5, 4.0, 0.8, 6.0, 9.81
    x, y = flight_path(_exit((x0, y0), (vx, vy), g), samples=201)
    t = np.linspace(0.0, 2 * vy / g, 201)
    np.testing.assert_allclose(x, x0 + vx * t, rtol=1e-14)
    np.testing.assert_allclose(y, y0 + vy * t - g * t**2 / 2, rtol=1e-14, atol=1e-14)
    assert y[100] == pytest.approx(y0 + vy**2 / (2 * g), rel=1e-14)  # the apex, mid-flight
    assert y[-1] == pytest.approx(y0, abs=1e-13)


def test_the_drawn_flight_on_an_incline_falls_with_g_cos_beta():
    snow = {"friction": 0.0, "drag_area": 0.0, "air_density": 1.0, "incline": 30.0,
            "axial_speed": 0.0}
    x, y = flight_path(_exit((0.0, 4.0), (0.0, 5.0), snow=snow), samples=3)
    assert y[1] - 4.0 == pytest.approx(25.0 / (2 * 9.81 * math.sqrt(0.75)), rel=1e-14)


def test_the_drawn_flight_with_drag_tops_out_at_the_log_apex():
    """Straight up with drag c: y'' = −g − c|v|v rises ln(1 + c v²/g)/(2c)."""
    snow = Snow(drag_area=0.5, air_density=1.2)
    result = ride(QuarterPipe(3.5, 1.0, 0.5), Pumping.named("none", {"h_const": 0.9}),
                  ExactModel(snow), v0=12.0, mass=70.0, g=9.81)
    c, v = snow.drag_per_mass(70.0), result.exit.vertical_speed
    x, y = flight_path(result, samples=4001)
    lip = result.exit.position[1]
    assert y.max() - lip == pytest.approx(math.log(1 + c * v**2 / 9.81) / (2 * c), rel=1e-6)
    assert y.max() - lip < v**2 / (2 * 9.81)  # lower than without drag
    assert y[-1] == pytest.approx(lip, abs=1e-8)  # back at the lip after the air time
    np.testing.assert_allclose(x, result.exit.position[0], atol=1e-8)


# --- the energy book --------------------------------------------------------------------


def test_the_energy_book_predicts_the_apex_of_a_pumped_ride_to_a_slanted_lip():
    """E/m = ½|p'|² + g p_y changes by W/m along a frictionless ride, so the exit's
    vertical speed, hence the apex y + v_y²/(2g) − H, follows from the start and W."""
    from halfpipe_cli import simulate
    from halfpipe_cli.native.build import load_model

    g, mass = 9.81, 70.0
    result = simulate(ramp="curve", x="u", y="u**2/4", u_range="0,3", v0=8.0,
                      model="exact", g=g, mass=mass).ride
    assert result.reached_lip and result.pumping_work > 1.0
    (_, y_end), (vx, vy) = result.exit.position, result.exit.velocity
    assert vx > 1.0  # the lip is not vertical: the book must take vx out
    tr, lip = result.trajectory, result.exit.lip_height
    h_rise = float(np.sum(np.clip(np.diff(tr.h), 0.0, None)))
    work = result.pumping_work / mass
    book = load_model().function("energy_book")(
        [8.0, tr.com_y[0], lip, work, vx, h_rise, 5.0], [g])
    # The apex of the ride's own exit state, and E_end − E_start − W ≈ 0 (its drift).
    assert book[0] == pytest.approx(y_end + vy**2 / (2 * g) - lip, rel=1e-7)
    vy_squared = 8.0**2 + 2 * g * (tr.com_y[0] - y_end) + 2 * work - vx**2
    assert book[0] == pytest.approx(y_end + vy_squared / (2 * g) - lip, rel=1e-13)
    assert book[1] == pytest.approx(result.pumping_work / (mass * g), rel=1e-14)
    assert book[2] == pytest.approx(5.0 * g * h_rise, rel=1e-14)
    assert result.pumping_work <= mass * book[2]  # W = ∫λ dh ≤ λ_max Σdh⁺


# --- the kink of h ----------------------------------------------------------------------


def test_a_kink_s_impulse_is_the_jump_of_the_com_velocity(model, rng):
    """The CoM velocity is ((1 − hκ)T + h_σ N)σ' (T = (cos θ, sin θ), N = (−sin θ, cos θ));
    where h_σ jumps with σ' kept, the impulse per mass is the jump along N (there is none
    along T) and its work per mass the jump of ½|p'|²."""
    kink = model.function("kink_impulse")
    for _ in range(20):
        theta, kappa, h = rng.uniform(-1.4, 1.5), rng.uniform(-0.3, 0.45), rng.uniform(0.4, 1.2)
        speed, before, after = rng.uniform(1.0, 12.0), rng.uniform(-0.5, 0.5), rng.uniform(
            -0.5, 0.5)
        tangent = np.array([math.cos(theta), math.sin(theta)])
        normal = np.array([-tangent[1], tangent[0]])
        v_before, v_after = (((1 - h * kappa) * tangent + h_s * normal) * speed
                             for h_s in (before, after))
        impulse, energy = kink([speed, before, after])
        assert impulse == pytest.approx((v_after - v_before) @ normal, rel=1e-12, abs=1e-13)
        assert (v_after - v_before) @ tangent == pytest.approx(0.0, abs=1e-12)
        assert energy == pytest.approx((v_after @ v_after - v_before @ v_before) / 2,
                                       rel=1e-10, abs=1e-12)


# --- the energy books of a ride ---------------------------------------------------------


def test_the_energy_drift_is_the_book_over_the_start_s_kinetic_energy(rng):
    e_end, e_start = rng.uniform(50, 120, 9), rng.uniform(40, 100, 9)
    work, losses = rng.uniform(0, 20, 9), rng.uniform(-20, 0, 9)
    v0, w0 = rng.uniform(5, 12, 9), rng.uniform(-5, 5, 9)
    expected = (e_end - e_start - work - losses) / (0.5 * v0**2 + 0.5 * w0**2)
    np.testing.assert_allclose(energy_drift(e_end, e_start, work, losses, v0, w0), expected,
                               rtol=1e-13)
    np.testing.assert_allclose(energy_drift(e_end, e_start, work, None, v0, None),
                               (e_end - e_start - work) / (0.5 * v0**2), rtol=1e-13)


def test_the_energy_warning_states_the_book_with_the_speed_along_the_pipe():
    """A kink of h puts in energy that W leaves out, so the exact model's energy warning
    fires. With a speed w0 along the pipe the J it states is the whole book
    E_end − E_start − W − W_friction − W_drag (E with ½w² in it), which here is the kink's
    impulse work ½m σ'²(h_σ+² − h_σ−²) (the pumping-kink warning); ½m v0² times the drift
    would leave out w0's share of K0 = ½m(v0² + w0²)."""
    import re

    from halfpipe_cli.forward.simulation import simulate

    result = simulate(h="min(0.9, 0.7 + 0.1*y)", integrator="native", contact="bilateral",
                      axial_speed=5.0)["exact"]
    path = result.trajectory
    assert path.axial_speed[0] == 5.0
    book = (path.energy[-1] - path.energy[0] - path.pumping_work[-1]
            - path.friction_work[-1] - path.drag_work[-1])
    (warning,) = [w for w in result.warnings if w.code == "exact-energy"]
    stated = float(re.search(r"changed by (\S+) J", warning.message).group(1))
    kinks = [w.energy for w in result.warnings if w.code == "pumping-kink"]
    assert stated == pytest.approx(book, rel=1e-3)
    assert stated == pytest.approx(sum(kinks), rel=1e-3)


def test_gravity_s_work_is_minus_the_change_of_the_inclined_potential():
    """On a pipe inclined by β the CoM at height p_y in the cross-section, z down the axis,
    is g (p_y cos β − z sin β) above the start per mass."""
    snow = Snow(incline=12.0, axial_speed=3.0)
    result = ride(QuarterPipe(3.5, 1.0, 0.5), Pumping.named("none", {"h_const": 0.9}),
                  ExactModel(snow), v0=12.0, mass=70.0, g=9.81)
    tr, beta = result.trajectory, math.radians(12.0)
    assert tr.z[-1] > 1.0  # the rider went down the pipe
    height = tr.com_y * math.cos(beta) - tr.z * math.sin(beta)
    assert result.work.gravity == pytest.approx(-70.0 * 9.81 * (height[-1] - height[0]),
                                                rel=1e-12)
