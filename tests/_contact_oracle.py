"""Where a rider leaves a quarter pipe, from an independent derivation of the exact model.

Not the code's arc-length form: on a circle of radius R (centre C, feet at angle θ from
the bottom) the CoM is at distance r = R − h(y) from C in polar coordinates, and the
ramp pushes only along the normal, which passes through C. So the ramp exerts no torque
about C, and the angular momentum obeys d(r²θ')/dt = −g r sin θ, while the radial balance
gives the normal force per mass λ = r θ'² − r'' + g cos θ. On a vert (feet at x = X) the
normal is horizontal, so the CoM falls freely in y, y'' = −g, and its x = X − h(y) needs
λ = h_yy y'² − g h_y. A flat with h constant is ridden at constant speed, and an arc with
h constant conserves energy. The rider leaves where λ/g first falls below −1e-9, the
documented leave tolerance (it matters where λ only grazes zero: on a vert with h
constant λ = 0 exactly, and the first rise of the pumping makes it negative).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.integrate import quad, solve_ivp
from scipy.optimize import brentq

#: λ/(m g) below minus this is a loss of contact (the documented tolerance)
LEAVE_TOLERANCE = 1e-9

#: h, dh/dy and d²h/dy² as functions of the feet height y (vectorised)
Height = tuple[Callable, Callable, Callable]


def stand_up(h1: float, h2: float, y1: float, y2: float) -> Height:
    """h = h1 + (h2 − h1) S((y − y1)/(y2 − y1)), S(z) = 35z⁴ − 84z⁵ + 70z⁶ − 20z⁷ on [0, 1]."""
    span = y2 - y1

    def z(y):
        return np.clip((np.asarray(y, dtype=float) - y1) / span, 0.0, 1.0)

    def h(y):
        u = z(y)
        return h1 + (h2 - h1) * u**4 * (35 - 84 * u + 70 * u**2 - 20 * u**3)

    def h_y(y):
        u = z(y)
        return (h2 - h1) * 140 * u**3 * (1 - u) ** 3 / span

    def h_yy(y):
        u = z(y)
        return (h2 - h1) * 420 * u**2 * (1 - u) ** 2 * (1 - 2 * u) / span**2

    return h, h_y, h_yy


def arctan_law(offset: float, amplitude: float, steepness: float, y_mid: float) -> Height:
    """h = offset + amplitude·atan(steepness (y − y_mid))/π."""
    a = amplitude * steepness / math.pi

    def h(y):
        return offset + amplitude * np.arctan(steepness * (np.asarray(y) - y_mid)) / math.pi

    def h_y(y):
        u = steepness * (np.asarray(y) - y_mid)
        return a / (1 + u**2)

    def h_yy(y):
        u = steepness * (np.asarray(y) - y_mid)
        return -a * 2 * u * steepness / (1 + u**2) ** 2

    return h, h_y, h_yy


@dataclass(frozen=True)
class Leave:
    t: float       # time since the start (s)
    s: float       # feet arc length (m)
    y: float       # feet height (m)


def _first_root(function, t: np.ndarray) -> tuple[float, float] | None:
    values = function(t)
    below = np.flatnonzero(values < 0)
    if not below.size or below[0] == 0:
        return None
    j = below[0]
    return float(t[j - 1]), float(t[j])


def leave_circle(radius: float, height: Height, v0: float, g: float = 9.81,
                 t_max: float = 3.0) -> Leave | None:
    """First loss of contact on a circular arc from its bottom (θ < π/2), or None."""
    h, h_y, h_yy = height
    R = radius

    def accel(theta, omega):
        r = R - h(R * (1 - np.cos(theta)))
        r_dot = -h_y(R * (1 - np.cos(theta))) * R * np.sin(theta) * omega
        return (-g * np.sin(theta) - 2 * r_dot * omega) / r

    def rhs(t, state):
        return [state[1], accel(state[0], state[1])]

    def quarter(t, state):
        return state[0] - math.pi / 2
    quarter.terminal = True

    r0 = R - float(h(0.0))
    sol = solve_ivp(rhs, (0.0, t_max), [0.0, v0 / r0], method="DOP853", rtol=1e-12,
                    atol=1e-12, dense_output=True, events=quarter, max_step=1e-3)

    def lam(t):
        theta, omega = sol.sol(t)
        y = R * (1 - np.cos(theta))
        r = R - h(y)
        alpha = accel(theta, omega)
        dy = R * np.sin(theta) * omega
        r_ddot = -(h_yy(y) * dy**2 + h_y(y) * (R * np.cos(theta) * omega**2
                                                 + R * np.sin(theta) * alpha))
        return r * omega**2 - r_ddot + g * np.cos(theta)

    def leave(t):
        return lam(t) / g + LEAVE_TOLERANCE

    bracket = _first_root(leave, np.linspace(0.0, sol.t[-1], 400_001))
    if bracket is None:
        return None
    t_left = brentq(lambda t: float(leave(t)), *bracket, xtol=1e-15)
    theta = float(sol.sol(t_left)[0])
    return Leave(t_left, R * theta, R * (1 - math.cos(theta)))


def leave_vert(radius: float, flat: float, vert: float, height: Height, v0: float,
               g: float = 9.81) -> Leave | None:
    """First loss of contact on the vert of a quarter pipe whose h is constant on the
    flat and the arc (the pumping starts above the arc), or None."""
    h, h_y, h_yy = height
    r = radius - float(h(0.0))
    assert float(h(radius)) == float(h(0.0)), "h must be constant below the vert"
    t_arc, _ = quad(lambda theta: r / math.sqrt(v0**2 - 2 * g * r * (1 - math.cos(theta))),
                    0.0, math.pi / 2, epsabs=1e-14, epsrel=1e-13)
    v_up = math.sqrt(v0**2 - 2 * g * r)
    t_top = min((v_up - math.sqrt(max(v_up**2 - 2 * g * vert, 0.0))) / g, v_up / g)

    def leave(tau):
        y = radius + v_up * tau - g * tau**2 / 2
        return (h_yy(y) * (v_up - g * tau) ** 2 - g * h_y(y)) / g + LEAVE_TOLERANCE

    bracket = _first_root(leave, np.linspace(0.0, t_top, 400_001))
    if bracket is None:
        return None
    tau = brentq(lambda t: float(leave(t)), *bracket, xtol=1e-15)
    rise = v_up * tau - g * tau**2 / 2
    return Leave(flat / v0 + t_arc + tau, flat + radius * math.pi / 2 + rise, radius + rise)
