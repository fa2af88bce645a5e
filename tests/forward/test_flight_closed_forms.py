"""The closed forms emitted by ``codegen/flight.py``, through the functions that call them,
against kinematics worked out here.

The drag-free flight from the CoM's exit state (y0, v_y) under g_c = g cos β is
y(t) = y0 + v_y t − ½ g_c t²: its apex is where y'(t) = 0, it is back at y0 at the other
root of y(t) = y0; both are also found by integrating y'' = −g_c numerically, which
knows no closed form.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from halfpipe_cli.forward.summary import apex_above, closed_flight, closed_flight_time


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
