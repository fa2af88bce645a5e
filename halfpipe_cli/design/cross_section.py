"""A ramp's width W and snow volume S per metre of pipe, and their exact gradients.

The definitions and the integrands are derived in ``codegen/cross_section.py``
(emitted as ``ramp_cross_section`` and its Jacobian)::

    W = x(L) − x₀ = ∫₀^L cos θ dσ            (m)
    S = ∫_{x₀}^{x(L)} (y − y₀) dx = ∫₀^L (y − y₀) cos θ dσ   (m³ per m of pipe = m²)

the horizontal distance from the start of the transition to the lip, and the snow
under the ramp above the start's level up to the lip's vertical. This module only
integrates them: along the direct optimiser's inner model (its quadrature, with the
forward sensitivities of :mod:`halfpipe_cli.design.direct_gradients` for the gradient in the
decision vector) and along any :class:`~halfpipe_cli.model.ramps.Ramp` (Gauss–Legendre on the
ramp's own check grid), which measures the ramp that is ridden.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from halfpipe_cli.native.build import load_model

#: The emitted integrands, in the order of their outputs.
MEASURES = ("width", "snow_volume")
_FUNCTION = "ramp_cross_section"


def _rates(theta: np.ndarray, rise: np.ndarray) -> np.ndarray:
    """dW/dσ and dS/dσ at every point: shape (2, *theta.shape)."""
    shape = np.shape(theta)
    points = np.stack([np.ravel(theta), np.broadcast_to(rise, shape).ravel()], axis=1)
    out = load_model().function(_FUNCTION)(points, ())
    return out.T.reshape(2, *shape)


def _rate_jacobian(theta: np.ndarray, rise: np.ndarray) -> np.ndarray:
    """d(dW/dσ, dS/dσ)/d(θ, rise) at every point: shape (2, 2, *theta.shape)."""
    shape = np.shape(theta)
    points = np.stack([np.ravel(theta), np.broadcast_to(rise, shape).ravel()], axis=1)
    out = load_model().function(_FUNCTION + "_jacobian")(points, ())
    return out.T.reshape(2, 2, *shape)


def along_model(model: Any, ride: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """W and S (each (k,)) of the rows of :meth:`ArcLengthRide.evaluate
    <halfpipe_cli.design.direct.ArcLengthRide.evaluate>` (``ride``; the feet start at (0, 0))."""
    rates = _rates(ride["theta"], ride["y"])
    return {name: model._cumulative(rates[i], ride["stretch"])[:, -1, -1]
            for i, name in enumerate(MEASURES)}


def gradients(sensitivities: Any) -> dict[str, np.ndarray]:
    """dW/dz and dS/dz (each (len(z),)) from a :class:`~halfpipe_cli.design.direct_gradients.
    Sensitivities` (values and tangents of θ and y, dσ/du moving with ℓ and the breaks)."""
    v, t = sensitivities.values, sensitivities.tangents
    rates = _rates(v["theta"], v["y"])
    jacobian = _rate_jacobian(v["theta"], v["y"])
    out = {}
    for i, name in enumerate(MEASURES):
        d_rate = jacobian[i, 0][None] * t["theta"] + jacobian[i, 1][None] * t["y"]
        _, tangent = sensitivities._integral(rates[i], d_rate)
        out[name] = tangent[:, -1, -1]
    return out


def of_ramp(ramp: Any) -> dict[str, float]:
    """W and S of a :class:`~halfpipe_cli.model.ramps.Ramp` from its start to its lip, by
    12-point Gauss–Legendre on each interval of its check grid (dσ = |dφ/du| du)."""
    knots = np.unique(ramp.check_grid_all())
    nodes, weights = np.polynomial.legendre.leggauss(12)
    mid, half = (knots[:-1] + knots[1:]) / 2, np.diff(knots) / 2
    u = (mid[:, None] + half[:, None] * nodes[None, :]).ravel()
    points = ramp.evaluate(u)
    start = ramp.evaluate(ramp.u_start)
    rates = _rates(points.theta, points.y - start.y[0]) * points.metric[None]
    totals = rates.reshape(2, len(half), -1) @ weights @ half
    return {name: float(totals[i]) for i, name in enumerate(MEASURES)}
