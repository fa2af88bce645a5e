"""Geometry of the feet path and of the centre-of-mass path (physics.md §1).

The feet path is described locally by its tangent angle θ (or its velocity α'),
signed curvature κ and dκ/dσ in arc length σ. With ``T = (cos θ, sin θ)``,
``N = M T = (−sin θ, cos θ)``, ``dT/dσ = κN`` and ``dN/dσ = −κT``, the CoM path
``P(σ) = φ + hN`` has

* ``P_σ  = (1 − hκ) T + h_σ N``, so ``|P_σ| = √((1 − hκ)² + h_σ²)``;
* ``P_σσ = −(2 h_σ κ + h κ_σ) T + (h_σσ + κ(1 − hκ)) N``.

A pumping law h(y, s) of the feet height y and the arc length s gives ``h_σ`` and
``h_σσ`` along the path by the chain rule (:func:`height_along_path`). Every model
(the forward models, the torque functional, the variational problem) builds on these
functions, so the frame, the CoM, its lever R = p − O and its curvature are written once.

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


def frame_of_velocity(velocity: sp.Matrix) -> tuple[sp.Matrix, sp.Matrix, sp.Expr]:
    """``T = α'/|α'|``, ``N = M T`` and the speed ``|α'|`` of a feet velocity α'."""
    speed = sp.sqrt(dot(velocity, velocity))
    tangent = velocity / speed
    return tangent, rotate(tangent), speed


def curvature_of(velocity: sp.Matrix, acceleration: sp.Matrix) -> sp.Expr:
    """Signed curvature ``κ = (α' × α'')/|α'|³`` of a path with velocity α' and α''."""
    return cross(velocity, acceleration) / sp.sqrt(dot(velocity, velocity)) ** 3


def height_along_path(tangent: sp.Matrix, kappa, h_y, h_yy=0, h_ys=0, h_s=0, h_ss=0):
    """``(h_σ, h_σσ)`` of a pumping law h(y, s) along the path (chain rule).

    ``h_y … h_ss`` are the partial derivatives in the feet height y and the arc length s;
    with ``T = (cos θ, sin θ)``, dy/dσ = sin θ and d(sin θ)/dσ = κ cos θ.
    """
    cos, sin = tangent[0], tangent[1]
    h_sigma = h_y * sin + h_s
    h_sigma_sigma = h_yy * sin**2 + h_y * kappa * cos + 2 * h_ys * sin + h_ss
    return h_sigma, h_sigma_sigma


def com_position(feet: sp.Matrix, normal: sp.Matrix, h) -> sp.Matrix:
    """The CoM ``p = φ + hN``, at height h above the feet φ along the ramp normal."""
    return feet + h * normal


def com_energy_per_mass(speed_squared, com_y, g) -> sp.Expr:
    """``E/m = ½|p'|² + g p_y``: the CoM's energy per mass (frictionless, level pipe)."""
    return speed_squared / 2 + g * com_y


def torque_radius(com: sp.Matrix, origin_x, origin_y) -> sp.Matrix:
    """The paper's lever ``R = p − O`` from the torque origin O to the CoM."""
    return com - sp.Matrix([origin_x, origin_y])


def com_velocity_per_rate(tangent: sp.Matrix, normal: sp.Matrix, kappa, h,
                          h_s) -> sp.Matrix:
    """``P_σ = (1 − hκ) T + h_σ N``: the CoM velocity per unit feet arc-length rate."""
    return (1 - h * kappa) * tangent + h_s * normal


def com_speed_per_rate(kappa, h, h_s) -> sp.Expr:
    """``|P_σ| = √((1 − hκ)² + h_σ²)``: the CoM speed per unit feet arc-length rate."""
    return sp.sqrt((1 - h * kappa) ** 2 + h_s**2)


def along_com_path(vector: sp.Matrix, tangent: sp.Matrix, normal: sp.Matrix, kappa, h,
                   h_s) -> sp.Expr:
    """``v · P_σ = (1 − hκ)(v · T) + h_σ (v · N)`` in the ramp's frame."""
    return (1 - h * kappa) * vector.dot(tangent) + h_s * vector.dot(normal)


def com_path_derivatives(theta, kappa, kappa_s, h, h_s, h_ss) -> tuple[sp.Matrix, sp.Matrix]:
    """Return ``P_σ`` and ``P_σσ`` of the CoM path in world coordinates."""
    tangent, normal = frame(theta)
    a = 1 - h * kappa
    p_s = com_velocity_per_rate(tangent, normal, kappa, h, h_s)
    p_ss = -(2 * h_s * kappa + h * kappa_s) * tangent + (h_ss + kappa * a) * normal
    return p_s, p_ss


def com_curvature_exact(kappa, kappa_s, h, h_s, h_ss) -> sp.Expr:
    """Signed curvature of the CoM path, exact: ``(P_σ × P_σσ)/|P_σ|³``.

    In the (T, N) frame this is
    ``[κa² + a h_σσ + κ_σ h h_σ + 2κ h_σ²] / (a² + h_σ²)^{3/2}`` with ``a = 1 − hκ``.
    """
    a = 1 - h * kappa
    numerator = kappa * a**2 + a * h_ss + kappa_s * h * h_s + 2 * kappa * h_s**2
    return numerator / com_speed_per_rate(kappa, h, h_s) ** 3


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
