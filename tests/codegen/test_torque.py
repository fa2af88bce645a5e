"""The paper's torque functional in compiled code: physics, Taylor data, Euler-Lagrange.

Oracles independent of the code under test: a plain NumPy transcription of physics.md
§2/§4 for τ; finite differences for the Taylor data; the first variation of the
integral J[α] = ∫τ dt (by quadrature) for the Euler-Lagrange residuals and momenta.
"""

from __future__ import annotations

import numpy as np
import pytest

from halfpipe_cli.model.pumping import Pumping

MASS, G, ORIGIN = 70.0, 9.81, np.array([0.2, 5.5])
PARAMS = np.array([MASS, G, *ORIGIN])
PAPER = Pumping.named("paper")


def h_derivatives(y):
    """h, h', …, h'''' of the paper's pumping law at feet heights y, shape (n, 5)."""
    return PAPER.evaluate(np.atleast_1d(y))[:, :5]


def tau_numpy(x: np.ndarray) -> float:
    """τ = (MR, F_g) + (MR, F_c) straight from physics.md, without the code's shortcuts."""
    alpha, velocity, acceleration = x[0:2], x[2:4], x[4:6]
    speed = np.hypot(*velocity)
    tangent = velocity / speed
    normal = np.array([-tangent[1], tangent[0]])
    kappa = (velocity[0] * acceleration[1] - velocity[1] * acceleration[0]) / speed**3
    h, dh = h_derivatives(alpha[1])[0, :2]
    h_sigma = dh * velocity[1] / speed
    com = alpha + h * normal
    com_velocity = velocity + h_sigma * speed * normal - h * kappa * speed * tangent
    radius = com - ORIGIN
    com_speed = np.hypot(*com_velocity)
    com_normal = np.array([-com_velocity[1], com_velocity[0]]) / com_speed
    com_curvature = kappa / (1 - h * kappa - 0.5 * h_sigma**2)
    centripetal = MASS * com_speed**2 * com_curvature * com_normal
    gravity = np.array([0.0, -MASS * G])
    rotated = np.array([-radius[1], radius[0]])  # M R
    return float(rotated @ gravity + rotated @ centripetal)


def tau_native(model, x: np.ndarray) -> np.ndarray:
    """τ at points x (n, 6) from the compiled ``torque``."""
    x = np.atleast_2d(x)
    inputs = np.column_stack([x, h_derivatives(x[:, 1])[:, :2]])
    return model.function("torque")(inputs, PARAMS)[:, 0]


POINTS = np.array([
    [0.0, 0.0, 10.0, 0.0, 0.0, 15.0],
    [0.3, 1.2, 6.0, 4.0, -3.0, 5.0],
    [-0.5, 4.8, 1.5, 7.0, -6.0, 1.0],
    [1.0, 5.3, 0.4, 6.0, -9.0, 0.8],
])


def test_torque_matches_an_independent_transcription(model):
    for point in POINTS:
        assert tau_native(model, point)[0] == pytest.approx(tau_numpy(point), rel=1e-12)


def test_constant_h_on_a_circle_has_only_the_gravity_torque(model):
    """On a circle about O with constant h the centripetal force points at O."""
    radius, h, speed = 4.0, 0.8, 7.0
    for angle in (0.0, 0.4, 1.2):
        tangent = np.array([np.cos(angle), np.sin(angle)])
        normal = np.array([-tangent[1], tangent[0]])
        feet = ORIGIN - radius * normal
        x = np.array([*feet, *(speed * tangent), *(speed**2 / radius * normal)])
        inputs = np.array([*x, h, 0.0])
        tau = model.function("torque")(inputs, PARAMS)[0]
        com_x = feet[0] + h * normal[0]
        assert tau == pytest.approx(-MASS * G * (com_x - ORIGIN[0]), rel=1e-12, abs=1e-9)


@pytest.mark.parametrize("point", POINTS[1:])
def test_taylor_gradient_and_hessian_against_finite_differences(model, point):
    h_at = h_derivatives(point[1])[0, :4]
    data = model.function("taylor_data")(np.concatenate([point, h_at]), PARAMS)
    value, gradient, hessian = data[0], data[1:7], data[7:].reshape(6, 6)
    assert value == pytest.approx(tau_numpy(point), rel=1e-12)
    np.testing.assert_allclose(hessian, hessian.T, rtol=0, atol=1e-9 * np.abs(hessian).max())
    scale = np.maximum(np.abs(point), 1.0)
    for i in range(6):
        step = np.zeros(6)
        step[i] = 1e-5 * scale[i]
        fd = (tau_native(model, point + step) - tau_native(model, point - step))[0] / (
            2 * step[i])
        assert fd == pytest.approx(gradient[i], rel=1e-6, abs=1e-6 * np.abs(gradient).max())
        for j in range(6):
            step_j = np.zeros(6)
            step_j[j] = 1e-4 * scale[j]
            fd2 = (tau_native(model, point + step + step_j) - tau_native(model, point + step
                   - step_j) - tau_native(model, point - step + step_j)
                   + tau_native(model, point - step - step_j))[0] / (4 * step[i] * step_j[j])
            assert fd2 == pytest.approx(hessian[i, j], rel=2e-4,
                                        abs=2e-4 * np.abs(hessian).max())


def test_taylor_polynomial_error_shrinks_like_epsilon_cubed(model):
    point = POINTS[1]
    h_at = h_derivatives(point[1])[0, :4]
    coefficients = model.function("taylor_polynomial")(np.concatenate([point, h_at]), PARAMS)
    names = model.function("taylor_polynomial").outputs
    direction = np.array([0.3, -0.2, 0.5, 0.4, -0.6, 0.7])

    def polynomial(x):
        total = 0.0
        for name, c in zip(names, coefficients):
            term = c
            for factor in name.split("*"):
                if factor == "1":
                    continue
                index, _, power = factor.partition("^")
                term *= x[int(index[1:]) - 1] ** (int(power) if power else 1)
            total += term
        return total

    errors = []
    for eps in (0.08, 0.04, 0.02, 0.01):
        x = point + eps * direction
        errors.append(abs(tau_native(model, x)[0] - polynomial(x)))
    ratios = [errors[k] / errors[k + 1] for k in range(3)]
    assert all(7.0 < r < 9.0 for r in ratios), ratios
    assert polynomial(point) == pytest.approx(tau_numpy(point), rel=1e-11)


def test_taylor_el_coefficients_have_rank_one_top_block(model):
    point = POINTS[1]
    h_at = h_derivatives(point[1])[0, :4]
    out = model.function("taylor_el_coefficients")(np.concatenate([point, h_at]), PARAMS)
    a4 = out[16:20].reshape(2, 2)
    assert abs(np.linalg.det(a4)) < 1e-10 * np.abs(a4).max() ** 2
    np.testing.assert_allclose(a4 @ point[2:4], 0, atol=1e-10 * np.abs(a4).max())


# --- Euler-Lagrange residuals through the first variation ------------------------------

T_END = 0.8


def path(t):
    """A smooth test feet path and its derivatives 0..4: shape (5, 2, n)."""
    x = [3 * t + 0.5 * t**2 - 0.2 * t**4, 3 + t - 0.8 * t**3, 1 - 2.4 * t**2, -4.8 * t,
         -4.8 + 0 * t]
    y = [0.2 + 2 * t**2 + t**3, 4 * t + 3 * t**2, 4 + 6 * t, 6 + 0 * t, 0 * t]
    return np.array([[x[k], y[k]] for k in range(5)])


def bump(t, vanishing_at_end: bool):
    """Perturbation ν with derivatives 0..1, ν(0) = ν'(0) = 0 (and at T_END if asked)."""
    u = t / T_END
    if vanishing_at_end:
        f, df = np.sin(np.pi * u) ** 4, 4 * np.sin(np.pi * u) ** 3 * np.cos(np.pi * u) * np.pi
    else:
        f, df = u**2 * (1 + u), (2 * u + 3 * u**2)
    df = df / T_END
    return np.array([[0.7 * f, -0.4 * f], [0.7 * df, -0.4 * df]])


def quadrature(n=200):
    nodes, weights = np.polynomial.legendre.leggauss(n)
    return 0.5 * T_END * (nodes + 1), 0.5 * T_END * weights


def action(model, eps, vanishing):
    t, w = quadrature()
    alpha = path(t)
    nu = bump(t, vanishing)
    # ν'' by differentiating ν' numerically is avoided: build it analytically below.
    nu2 = bump_second(t, vanishing)
    x = np.column_stack([alpha[0, 0] + eps * nu[0, 0], alpha[0, 1] + eps * nu[0, 1],
                         alpha[1, 0] + eps * nu[1, 0], alpha[1, 1] + eps * nu[1, 1],
                         alpha[2, 0] + eps * nu2[0], alpha[2, 1] + eps * nu2[1]])
    return float(w @ tau_native(model, x))


def bump_second(t, vanishing):
    u = t / T_END
    if vanishing:
        s, c = np.sin(np.pi * u), np.cos(np.pi * u)
        f2 = 4 * np.pi**2 * (3 * s**2 * c**2 - s**4)
    else:
        f2 = 2 + 6 * u
    f2 = f2 / T_END**2
    return np.array([0.7 * f2, -0.4 * f2])


def el_terms(model, t):
    alpha = path(t)
    jets = np.column_stack([alpha[k, c] for k in range(5) for c in range(2)])
    h = h_derivatives(alpha[0, 1])
    residual = model.function("el_residual")(np.column_stack([jets, h]), PARAMS)
    boundary = model.function("el_boundary")(np.column_stack([jets[:, :8], h[:, :4]]), PARAMS)
    return residual, boundary


@pytest.mark.parametrize("vanishing", [True, False])
def test_el_residual_and_momenta_give_the_first_variation(model, vanishing):
    """dJ/dε = ∫ E·ν dt + [p1·ν + p2·ν']_0^T  (ν(0) = ν'(0) = 0)."""
    eps = 1e-4
    d1 = (action(model, eps, vanishing) - action(model, -eps, vanishing)) / (2 * eps)
    d2 = (action(model, 2 * eps, vanishing) - action(model, -2 * eps, vanishing)) / (4 * eps)
    derivative = (4 * d1 - d2) / 3  # Richardson: O(eps^4)
    t, w = quadrature()
    residual, _ = el_terms(model, t)
    nu = bump(t, vanishing)
    interior = float(w @ (residual[:, 0] * nu[0, 0] + residual[:, 1] * nu[0, 1]))
    _, boundary_end = el_terms(model, np.array([T_END]))
    nu_end = bump(np.array([T_END]), vanishing)
    boundary = (boundary_end[0, 0] * nu_end[0, 0, 0] + boundary_end[0, 1] * nu_end[0, 1, 0]
                + boundary_end[0, 2] * nu_end[1, 0, 0] + boundary_end[0, 3] * nu_end[1, 1, 0])
    assert derivative == pytest.approx(interior + boundary, rel=1e-7)
    if not vanishing:
        assert abs(boundary) > 1e-3 * abs(interior)  # the momenta are really exercised


def test_free_end_quantity_changes_at_the_rate_e_dot_alpha_prime(model):
    t = np.linspace(0.1, 0.7, 7)
    residual, boundary = el_terms(model, t)
    step = 1e-5
    _, forward = el_terms(model, t + step)
    _, backward = el_terms(model, t - step)
    rate = (forward[:, 4] - backward[:, 4]) / (2 * step)
    alpha = path(t)
    expected = residual[:, 0] * alpha[1, 0] + residual[:, 1] * alpha[1, 1]
    np.testing.assert_allclose(rate, expected, rtol=1e-6, atol=1e-6 * np.abs(expected).max())
