"""Pumping laws: the CoM height h(y, s) over the feet height y and arc length s.

Every pumping function has inputs ``(y, s)`` and the outputs, in this order,
``h, h_y, h_yy, h_yyy, h_yyyy, h_s, h_ss, h_ys`` (partial derivatives), so the forward
model (which needs h, h_σ, h_σσ via :func:`codegen.forward` ``pumping_chain``) and the
variational problem (which needs h^(k)(α_y), k ≤ 4) share one interface.

Named laws (their parameters are passed by pointer):

* ``pump_constant`` -- ``h = h_const``.
* ``pump_arctan`` -- ``h = offset + amplitude·atan(steepness·(y − y_mid))/π``; the
  paper's law is ``atan(5(y − 5))/π`` plus a constant lost from the text (the ``paper``
  preset states its reading).
* ``pump_standup`` -- a smooth stand-up from ``h1`` to ``h2`` as the feet rise from
  ``y1`` to ``y2``: ``h1 + (h2 − h1) S(z)``, ``z = (y − y1)/(y2 − y1)``, with the C³
  smoothstep ``S(z) = 35z⁴ − 84z⁵ + 70z⁶ − 20z⁷`` on [0, 1] (0 below, 1 above).

``smoothstep7_coefficients`` (not a pumping law) gives the coefficients of S(t/L) in t,
with which :class:`halfpipe_cli.model.ramps.QuarterPipe` blends its curvature jumps.
"""

from __future__ import annotations

from collections.abc import Sequence

import sympy as sp

from codegen import notation as n
from codegen.emit import CFunction, make_function

OUTPUT_NAMES = ("h", "h_y", "h_yy", "h_yyy", "h_yyyy", "h_s", "h_ss", "h_ys")
INPUTS = [(n.pump_y, "feet height y (m)"), (n.pump_s, "feet arc length s (m)")]


def smoothstep7(z: sp.Expr) -> sp.Expr:
    """The C³ smoothstep: 0 for z ≤ 0, 1 for z ≥ 1, ``35z⁴−84z⁵+70z⁶−20z⁷`` between."""
    polynomial = 35 * z**4 - 84 * z**5 + 70 * z**6 - 20 * z**7
    return sp.Piecewise((0, z <= 0), (1, z >= 1), (polynomial, True))


def smoothstep7_polynomial(z: sp.Symbol) -> sp.Poly:
    """The polynomial piece of :func:`smoothstep7` (its value for 0 < z < 1)."""
    return sp.Poly(smoothstep7(z).args[-1][0], z)


def smoothstep_coefficients_function() -> CFunction:
    """Ascending coefficients in t of ``S(t/L)`` on [0, L]: a ramp's curvature blend."""
    t, length = n.real("t"), n.real("length")
    polynomial = smoothstep7_polynomial(t / length).as_expr()
    scaled = sp.Poly(sp.expand(polynomial), t)
    coefficients = [scaled.coeff_monomial(t**k) for k in range(8)]
    return make_function(
        "smoothstep7_coefficients",
        "ascending coefficients c_k in t of the C3 smoothstep S(t/L), 0 <= t <= L",
        [(length, "the length L over which S rises from 0 to 1 (m)")], [],
        [(f"c{k}", c, f"coefficient of t^{k} (m^-{k})") for k, c in enumerate(coefficients)],
    )


class NoClosedFormDerivativeError(ValueError):
    """A derivative of a pumping law that SymPy leaves unevaluated (``Derivative(...)``),
    so it has no C to emit; the message names which derivative."""


def derivative_outputs(h: sp.Expr) -> list[tuple[str, sp.Expr, str]]:
    """The eight pumping outputs of ``h(y, s)``.

    Raises :class:`NoClosedFormDerivativeError` when one of them is not in closed form (e.g.
    ``abs(y**0.1)``, whose derivative SymPy writes through ``re``, ``im`` and an
    unevaluated derivative of ``sign``)."""
    y, s = n.pump_y, n.pump_s
    values = [h]
    for _ in range(4):
        values.append(sp.diff(values[-1], y))
    values += [sp.diff(h, s), sp.diff(h, s, 2), sp.diff(h, y, s)]
    for name, value in zip(OUTPUT_NAMES, values):
        if value.has(sp.Derivative):
            raise NoClosedFormDerivativeError(f"SymPy cannot write {name} in closed form "
                                         f"(it stays {value.atoms(sp.Derivative).pop()})")
    return [(name, value, name.replace("_", " d/d", 1) if "_" in name else "CoM height (m)")
            for name, value in zip(OUTPUT_NAMES, values)]


def pumping_function(name: str, summary: str, h: sp.Expr,
                     params: Sequence[tuple[sp.Symbol, str]]) -> CFunction:
    """Emit a pumping law ``h(y, s)`` (any expression in y, s and ``params``)."""
    return make_function(name, summary, INPUTS, list(params), derivative_outputs(h))


def standup_expression(h1, h2, y1, y2) -> sp.Expr:
    """``h1 + (h2 − h1) S((y − y1)/(y2 − y1))``."""
    return h1 + (h2 - h1) * smoothstep7((n.pump_y - y1) / (y2 - y1))


def functions() -> list[CFunction]:
    """The named pumping laws emitted to ``generated/pumping.c``, and the smoothstep's
    coefficients (which a ramp's curvature blend uses too)."""
    h_const = n.real("h_const")
    offset, amplitude = n.real("offset"), n.real("amplitude")
    steepness, y_mid = n.real("steepness"), n.real("y_mid")
    h1, h2, y1, y2 = n.real("h1"), n.real("h2"), n.real("y1"), n.real("y2")
    return [
        pumping_function("pump_constant", "constant CoM height", h_const + 0 * n.pump_y,
                         [(h_const, "CoM height (m)")]),
        pumping_function(
            "pump_arctan", "offset + amplitude*atan(steepness*(y - y_mid))/pi",
            offset + amplitude * sp.atan(steepness * (n.pump_y - y_mid)) / sp.pi,
            [(offset, "offset (m)"), (amplitude, "amplitude (m)"),
             (steepness, "steepness (1/m)"), (y_mid, "feet height of the mid-point (m)")]),
        pumping_function(
            "pump_standup", "smooth C3 stand-up from h1 to h2 between feet heights y1 and y2",
            standup_expression(h1, h2, y1, y2),
            [(h1, "CoM height below y1 (m)"), (h2, "CoM height above y2 (m)"),
             (y1, "feet height where the stand-up starts (m)"),
             (y2, "feet height where it ends (m), > y1")]),
        smoothstep_coefficients_function(),
    ]
