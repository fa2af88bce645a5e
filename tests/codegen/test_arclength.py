"""The emitted arc-length form, lever, CoM and smoothstep against docs/physics.md.

Each reference below is a NumPy transcription of the equations as physics.md states them
(§1 geometry, §3 the exact model, §2 the paper's lever), written here independently of
the SymPy program that codegen emits; closed forms (energy on a circle) check the
direct optimiser's inner model as a whole.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from halfpipe_cli.design.direct import DENOMINATOR_FLOOR, ArcLengthRide, Layout
from halfpipe_cli.model.pumping import Pumping
from halfpipe_cli.model.ramps import QuarterPipe, smoothstep_coefficients

G = 9.81


def local_points(rng, n=40):
    """Random local states where the model is regular: (θ, κ, κ_σ, h, h_σ, h_σσ, σ')."""
    return {"theta": rng.uniform(-1.4, 1.5, n), "kappa": rng.uniform(-0.3, 0.45, n),
            "kappa_s": rng.uniform(-0.2, 0.2, n), "h": rng.uniform(0.4, 1.2, n),
            "h_s": rng.uniform(-0.3, 0.3, n), "h_ss": rng.uniform(-0.5, 0.5, n),
            "speed": rng.uniform(2.0, 12.0, n), "x": rng.uniform(-3, 3, n),
            "y": rng.uniform(0, 6, n)}


def frame(theta):
    """T and N = M T of physics.md §1, as (n, 2) arrays."""
    tangent = np.column_stack([np.cos(theta), np.sin(theta)])
    return tangent, np.column_stack([-tangent[:, 1], tangent[:, 0]])


def exact_model(p):
    """physics.md §3: σ'' from the T-component, λ/m from the N-component."""
    a = 1 - p["h"] * p["kappa"]
    accel = (-G * np.sin(p["theta"])
             + (2 * p["h_s"] * p["kappa"] + p["h"] * p["kappa_s"]) * p["speed"]**2) / a
    force = ((p["h_ss"] + p["kappa"] * a) * p["speed"]**2 + p["h_s"] * accel
             + G * np.cos(p["theta"]))
    return accel, force


def test_arc_length_state_is_the_exact_model(model, rng):
    p = local_points(rng)
    accel, force = exact_model(p)
    w = ((1 - p["h"] * p["kappa"]) * p["speed"])**2
    inputs = np.column_stack([p["theta"], p["kappa"], p["kappa_s"], p["h"], p["h_s"],
                              p["h_ss"], w])
    out = model.function("arc_length_state")(inputs, [G, DENOMINATOR_FLOOR])
    np.testing.assert_allclose(out[:, 0], p["speed"]**2, rtol=1e-13)
    np.testing.assert_allclose(out[:, 1], accel, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(out[:, 2], force, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(out[:, 3], p["h"] * p["kappa"], rtol=1e-15)
    np.testing.assert_allclose(out[:, 4], w / (2 * G), rtol=1e-15)


def test_arc_length_equation_is_dw_dsigma_of_the_exact_model(model, rng):
    """A w + B = d/dσ [(1 − hκ)² σ'²] with dσ'²/dσ = 2σ'' and d(1 − hκ)/dσ = −(h_σκ + hκ_σ)."""
    p = local_points(rng)
    accel, _ = exact_model(p)
    a = 1 - p["h"] * p["kappa"]
    a_rate = -(p["h_s"] * p["kappa"] + p["h"] * p["kappa_s"])
    w = (a * p["speed"])**2
    dw = 2 * a * a_rate * p["speed"]**2 + a**2 * 2 * accel
    out = model.function("arc_length_coefficients")(
        np.column_stack([p["theta"], p["kappa"], p["h"], p["h_s"]]), [G, DENOMINATOR_FLOOR])
    np.testing.assert_allclose(out[:, 0] * w + out[:, 1], dw, rtol=1e-11, atol=1e-10)
    np.testing.assert_allclose(out[:, 2], a, rtol=1e-15)


def test_arc_length_start_gives_the_com_speed(model, rng):
    """w where |p'| = v: σ' = v / |P_σ| with P_σ = (1 − hκ) T + h_σ N (physics.md §1)."""
    p = local_points(rng)
    tangent, normal = frame(p["theta"])
    a = 1 - p["h"] * p["kappa"]
    p_s = a[:, None] * tangent + p["h_s"][:, None] * normal
    speed = p["speed"] / np.linalg.norm(p_s, axis=1)
    out = model.function("arc_length_start")(
        np.column_stack([p["kappa"], p["h"], p["h_s"], p["speed"]]), [DENOMINATOR_FLOOR])
    np.testing.assert_allclose(out[:, 0], (a * speed)**2, rtol=1e-13)


def test_denominator_floor_applies_only_beyond_the_centre(model):
    """1 − hκ below the floor is replaced by the floor; above it, nothing changes."""
    f = model.function("arc_length_coefficients")
    beyond = f([0.3, 2.0, 0.6, 0.1], [G, 0.02])  # h κ = 1.2
    inside = f([0.3, 1.0, 0.6, 0.1], [G, 0.02])  # h κ = 0.6
    assert beyond[2] == 0.02
    assert beyond[0] == pytest.approx(2 * 0.1 * 2.0 / 0.02, rel=1e-15)
    assert inside[2] == pytest.approx(0.4, rel=1e-15)


def test_inner_model_conserves_energy_on_a_circle():
    """Constant h on a circle of radius R from flat to vertical: ½v² + g p_y is constant,
    the CoM rises by R − h, so the air height is v0²/(2g) − (R − h) (physics.md §3)."""
    layout = Layout(8, 0)
    h, v0, height = 0.9, 9.0, 3.5
    model = ArcLengthRide(layout, Pumping.named("none", {"h_const": h}), h, v0=v0, g=G,
                          height=height)
    z = layout.pack(math.pi / 2, np.ones(8))  # c_j = 1: a circle of radius 2L/π = H
    result = model.evaluate(z)
    assert result["lip_y"][0] == pytest.approx(height, rel=1e-12)
    assert result["air"][0] == pytest.approx(v0**2 / (2 * G) - (height - h), rel=1e-11)
    # and the load along it: λ/m = κ(1 − hκ) σ'² + g cos θ with σ' = v_CoM / (1 − hκ)
    r = height - h
    speed_sq = v0**2 - 2 * G * (r - r * np.cos(result["theta"]))  # CoM speed², by energy
    expected = (1 / height) * (r / height) * speed_sq / (r / height)**2 + G * np.cos(
        result["theta"])
    np.testing.assert_allclose(result["load"] * G, expected, rtol=1e-10)


def test_paper_lever_is_r_cross_p_sigma(model, rng):
    """R = φ + hN − O, P_σ = (1 − hκ)T + h_σN; lever R × P_σ, ratio |R × P_σ|/(|R||P_σ|),
    and the approximation's denominator 1 − hκ − h_σ²/2 (physics.md §2)."""
    p = local_points(rng)
    origin = np.array([0.4, 5.5])
    tangent, normal = frame(p["theta"])
    feet = np.column_stack([p["x"], p["y"]])
    radius = feet + p["h"][:, None] * normal - origin
    p_s = (1 - p["h"] * p["kappa"])[:, None] * tangent + p["h_s"][:, None] * normal
    lever = radius[:, 0] * p_s[:, 1] - radius[:, 1] * p_s[:, 0]
    ratio = np.abs(lever) / (np.linalg.norm(radius, axis=1) * np.linalg.norm(p_s, axis=1))
    denominator = 1 - p["h"] * p["kappa"] - p["h_s"]**2 / 2
    out = model.function("paper_lever")(
        np.column_stack([p["x"], p["y"], p["theta"], p["kappa"], p["h"], p["h_s"]]), origin)
    np.testing.assert_allclose(out[:, 0], lever, rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(out[:, 1], ratio, rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(out[:, 2], denominator, rtol=1e-13)
    paper = model.function("forward_paper_approx_full")(
        np.column_stack([p["x"], p["y"], p["theta"], p["kappa"], p["kappa_s"], p["h"],
                         p["h_s"], p["h_ss"], p["speed"]]), [G, *origin])
    named = dict(zip(model.function("forward_paper_approx_full").outputs, paper.T))
    np.testing.assert_allclose(named["lever"], lever, rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(named["lever_ratio"], ratio, rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(named["com_denominator"], 1 - p["h"] * p["kappa"], rtol=1e-15)


def test_com_state_and_pumping_power(model, rng):
    """p = φ + hN, p' = P_σ σ', E/m = ½|p'|² + g p_y, |p'|; dE/dt / m = λ h_σ σ'."""
    p = local_points(rng)
    tangent, normal = frame(p["theta"])
    com = np.column_stack([p["x"], p["y"]]) + p["h"][:, None] * normal
    p_s = (1 - p["h"] * p["kappa"])[:, None] * tangent + p["h_s"][:, None] * normal
    velocity = p_s * p["speed"][:, None]
    out = model.function("com_state")(
        np.column_stack([p["x"], p["y"], p["theta"], p["kappa"], p["h"], p["h_s"],
                         p["speed"]]), [G])
    np.testing.assert_allclose(out[:, :2], com, rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(out[:, 2:4], velocity, rtol=1e-13, atol=1e-13)
    speed = np.linalg.norm(velocity, axis=1)
    np.testing.assert_allclose(out[:, 4], speed**2 / 2 + G * com[:, 1], rtol=1e-13)
    np.testing.assert_allclose(out[:, 5], speed, rtol=1e-14)
    accel = rng.uniform(-9, 9, len(p["h"]))
    local = np.column_stack([p["theta"], p["kappa"], p["kappa_s"], p["h"], p["h_s"],
                             p["h_ss"], p["speed"], accel])
    force = model.function("normal_force")(local, [G])
    lam = ((p["h_ss"] + p["kappa"] * (1 - p["h"] * p["kappa"])) * p["speed"]**2
           + p["h_s"] * accel + G * np.cos(p["theta"]))
    np.testing.assert_allclose(force[:, 0], lam, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(force[:, 1], lam * p["h_s"] * p["speed"], rtol=1e-12,
                               atol=1e-12)


@pytest.mark.parametrize("blend", [0.0, 0.4, 1.2])
def test_default_origin_is_the_centre_of_the_circular_part(blend):
    """Every point of the constant-curvature arc is at distance R from the origin along
    its normal N (the centre of curvature φ + N/κ, physics.md §1)."""
    ramp = QuarterPipe(radius=5.0, flat=2.0, vert=1.0, blend=blend)
    origin = np.array(ramp.default_origin())
    index = next(i for i, c in enumerate(ramp.coefficients)
                 if len(np.trim_zeros(c, "b")) == 1 and c[0] > 0)
    sigma = np.linspace(ramp.breaks[index], ramp.breaks[index + 1], 7)
    points = ramp.evaluate(sigma)
    _, normal = frame(points.theta)
    centres = np.column_stack([points.x, points.y]) + 5.0 * normal
    np.testing.assert_allclose(centres, np.broadcast_to(origin, centres.shape), atol=1e-12)
    if blend == 0.0:
        np.testing.assert_allclose(origin, [2.0, 5.0], atol=1e-14)


@pytest.mark.parametrize("length", [0.3, 1.0, 2.5])
def test_smoothstep_rises_from_0_to_1_with_three_flat_derivatives(length):
    """S(t/L): 0 at t = 0, 1 at t = L, ½ at L/2 (odd about the middle), and its first
    three derivatives vanish at both ends (C³)."""
    poly = np.polynomial.Polynomial(smoothstep_coefficients(length))
    assert poly(0.0) == 0.0
    assert poly(length) == pytest.approx(1.0, abs=1e-14)
    assert poly(length / 2) == pytest.approx(0.5, abs=1e-14)
    for order in (1, 2, 3):
        derivative = poly.deriv(order)
        scale = length**-order
        assert abs(derivative(0.0)) <= 1e-12 * scale
        assert abs(derivative(length)) <= 1e-11 * scale
    assert np.all(np.diff(poly(np.linspace(0, length, 101))) > 0)
