"""Geometry of the feet path and of the centre-of-mass path (physics.md §1).

The feet path is described locally by its tangent angle θ, signed curvature κ and
dκ/dσ in arc length σ. With ``T = (cos θ, sin θ)``, ``N = M T = (−sin θ, cos θ)``,
``dT/dσ = κN`` and ``dN/dσ = −κT``, the CoM path ``P(σ) = φ + hN`` has

* ``P_σ  = (1 − hκ) T + h_σ N``
* ``P_σσ = −(2 h_σ κ + h κ_σ) T + (h_σσ + κ(1 − hκ)) N``.

Curvature, never radius: flat sections have κ = 0.
"""

from __future__ import annotations

import sympy as sp


def rotate(v: sp.Matrix) -> sp.Matrix:
    """Return ``M v`` with ``M = [[0, −1], [1, 0]]`` (rotation by +π/2)."""
    return sp.Matrix([-v[1], v[0]])


def cross(a: sp.Matrix, b: sp.Matrix) -> sp.Expr:
    """Return the 2-D cross product ``a × b = a_x b_y − a_y b_x``."""
    return a[0] * b[1] - a[1] * b[0]


def dot(a: sp.Matrix, b: sp.Matrix) -> sp.Expr:
    """Return the dot product of two 2-vectors."""
    return a[0] * b[0] + a[1] * b[1]


def frame(theta: sp.Expr) -> tuple[sp.Matrix, sp.Matrix]:
    """Return the unit tangent ``T`` and unit normal ``N = M T`` for tangent angle θ."""
    tangent = sp.Matrix([sp.cos(theta), sp.sin(theta)])
    return tangent, rotate(tangent)


def com_path_derivatives(theta, kappa, kappa_s, h, h_s, h_ss) -> tuple[sp.Matrix, sp.Matrix]:
    """Return ``P_σ`` and ``P_σσ`` of the CoM path in world coordinates."""
    tangent, normal = frame(theta)
    a = 1 - h * kappa
    p_s = a * tangent + h_s * normal
    p_ss = -(2 * h_s * kappa + h * kappa_s) * tangent + (h_ss + kappa * a) * normal
    return p_s, p_ss


def com_curvature_exact(kappa, kappa_s, h, h_s, h_ss) -> sp.Expr:
    """Signed curvature of the CoM path, exact: ``(P_σ × P_σσ)/|P_σ|³``.

    In the (T, N) frame this is
    ``[κa² + a h_σσ + κ_σ h h_σ + 2κ h_σ²] / (a² + h_σ²)^{3/2}`` with ``a = 1 − hκ``.
    """
    a = 1 - h * kappa
    numerator = kappa * a**2 + a * h_ss + kappa_s * h * h_s + 2 * kappa * h_s**2
    return numerator / (a**2 + h_s**2) ** sp.Rational(3, 2)


def com_curvature_paper(kappa, h, h_s) -> sp.Expr:
    """The paper's approximation (its eq. 2): ``ρ_p ≈ (ρ − h) − ½ρ h_σ²``.

    As a curvature: ``κ_p ≈ κ / (1 − hκ − ½ h_σ²)`` (exact when h is constant).
    """
    return kappa / paper_curvature_denominator(kappa, h, h_s)


def paper_curvature_denominator(kappa, h, h_s) -> sp.Expr:
    """Return ``1 − hκ − ½h_σ²``, i.e. ``κ ρ_p`` under the paper's approximation.

    The approximation leaves its validity where this is not positive.
    """
    return 1 - h * kappa - h_s**2 / 2
