"""The ramp's cross-section: its width and the snow under it (a practical pipe's costs).

The feet path runs from its start φ(0) = (x₀, y₀), heading +x (θ = 0), to the lip at
σ = L. With the tangent ``T = (cos θ, sin θ)`` of :func:`codegen.geometry.frame`,
``dφ/dσ = T``, and the two measures of the cross-section are integrals along the path:

* the **width** ``W = x(L) − x₀ = ∫₀^L dx/dσ dσ``: the horizontal distance from the start
  of the transition to the lip (the flat bottom between the two walls and the deck
  behind the lip are not counted);
* the **snow volume** per metre of pipe, the area under the ramp above the start's
  level, from the start to the vertical through the lip,
  ``S = ∫_{x₀}^{x(L)} (y − y₀) dx = ∫₀^L (y(σ) − y₀) dx/dσ dσ``  (m³/m = m²).
  The path is a graph y(x) wherever θ stays in [0, π/2] (the direct optimiser's ramps:
  κ ≥ 0 from θ = 0 to θ = π/2), and then S is the snow between the bottom's level, the
  ramp and the lip's vertical. A quarter circle of radius R has S = R² − πR²/4.

Both are emitted as their integrands (:func:`integrands`) in the tangent angle θ and the
height above the start ``y − y₀``; the numerics integrate them with the inner model's
quadrature, and the integrands' Jacobian (:func:`codegen.arclength_gradients.jacobian_of`)
carries the decision vector's tangents of θ and y through the same quadrature, so the
constraints' gradients are exact. The closed forms of the quarter circle are checked by
:func:`quarter_circle` (SymPy integrates the same integrands along θ = σ/R).
"""

from __future__ import annotations

import sympy as sp

from codegen import notation as n
from codegen.arclength_gradients import jacobian_of
from codegen.emit import CFunction, make_function
from codegen.geometry import frame

#: The feet height above the start, y − y₀ (m).
rise = n.real("rise")


def integrands() -> dict[str, sp.Expr]:
    """``dW/dσ`` and ``dS/dσ`` in θ and the rise y − y₀ (module docstring)."""
    tangent, _ = frame(n.theta)
    dx_dsigma = tangent[0]
    return {"width": dx_dsigma, "snow_volume": rise * dx_dsigma}


def quarter_circle(radius: sp.Expr) -> dict[str, sp.Expr]:
    """W and S of a quarter circle of ``radius`` (θ = σ/R, y − y₀ = R(1 − cos θ)), by
    SymPy's integration of :func:`integrands` along it: the closed forms R and
    R² − πR²/4 that the numerics' tests compare with."""
    sigma = sp.Symbol("sigma", positive=True)
    theta = sigma / radius
    tangent, _ = frame(theta)
    height = sp.integrate(tangent[1], (sigma, 0, sigma))
    out = {}
    for name, expr in integrands().items():
        along = expr.xreplace({n.theta: theta, rise: height})
        out[name] = sp.simplify(sp.integrate(along, (sigma, 0, sp.pi * radius / 2)))
    return out


def cross_section_function() -> CFunction:
    """The integrands of the width and the snow volume at a point of the feet path."""
    expressions = integrands()
    return make_function(
        "ramp_cross_section",
        "integrands along sigma of the ramp's width W and snow volume S per metre of pipe",
        [(n.theta, "tangent angle of the feet path (rad)"),
         (rise, "feet height above the start, y - y0 (m)")],
        [],
        [("width_rate", expressions["width"], "dW/dsigma = dx/dsigma"),
         ("snow_volume_rate", expressions["snow_volume"],
          "dS/dsigma = (y - y0) dx/dsigma (m)")],
    )


def functions() -> list[CFunction]:
    """The cross-section integrands and their Jacobian (``generated/cross_section.c``)."""
    function = cross_section_function()
    return [function, jacobian_of(function)]
