"""``halfpipe optimise --method direct``: the ramp shape that maximises the exact air height.

The unknown is the ramp's curvature κ(σ) as a smooth function of arc length in a small
basis, from a flat start (θ = 0 at the feet's start (0, 0)) to a vertical lip (θ = π/2)
at feet height H. For a given rider (CoM speed v0, mass, pumping law) the exact model of
``docs/physics.md`` §3 is solved along the ramp and the air height at the lip is
maximised with :func:`scipy.optimize.minimize` (SLSQP) from several starts, subject to
the lip height, the vertical lip, a normal-load limit, the CoM staying inside the
centre of curvature with a margin (κh ≤ 1 − margin), contact (λ ≥ 0), no stall, and an
optional largest width and snow volume (:mod:`halfpipe_cli.design.cross_section`). Optionally
the pumping law is optimised too: h(σ) within [h_min, h_max] with |dh/dσ| ≤ rate_limit.
The Jacobians are exact (forward sensitivities, :mod:`halfpipe_cli.design.direct_gradients`, of
the Jacobians emitted by ``codegen/arclength_gradients.py``). The optimum is then refined
(:meth:`DirectProblem.refine`: a break where κ jumps, then finer bases) and its estimated
discretisation error reported.

Decision vector (``z``, see :class:`Layout`)::

    z = [ ℓ,  c_0 … c_{n−1},  b_1 … b_m,  p_1 … p_k ]

* ``ℓ = L/H``: the ramp's arc length L over the lip height H (a circle: π/2);
* ``c_j ≥ 0``: curvature coefficients, ``κ(σ) = (π/2L) Σ_j c_j B_j(σ/L)`` with
  ``B_j`` the clamped quintic B-splines on n − 5 equal intervals of [0, 1]
  (κ is C⁴, and ``c_j = 1`` for all j is a circle of radius 2L/π). The lip is
  vertical when ``Σ_j c_j ∫B_j = 1`` (a linear equality); ``c ≥ 0`` makes κ ≥ 0, so
  θ rises monotonically from 0 to π/2 (no bumps, no overhang);
* ``b_j`` (only with the pumping optimised): ``h(σ) = Σ_{j=0}^{m} b_j β_{j,m}(σ/L)``,
  Bernstein polynomials of degree m; ``b_0`` is fixed to the given law's h at the
  start (the rider arrives in the same state), ``h_min ≤ b_j ≤ h_max``;
* ``p_j`` (only with free breaks, :class:`Layout`): the ends of the basis's segments as
  fractions of L, where κ may jump.

:meth:`Layout.pack` and :meth:`Layout.unpack` convert between ``z`` and its parts.

The inner model is the exact model with arc length as the independent variable. With
``w = ((1 − hκ) σ')²``, the square of the CoM's tangential speed, the equation of motion
``(1 − hκ) σ'' = −g sin θ + (2 h_σ κ + h κ_σ) σ'²`` becomes the *linear* equation

    dw/dσ = 2 h_σ κ w / (1 − hκ) − 2 g (1 − hκ) sin θ,

solved by an integrating factor with composite Gauss–Lobatto quadrature (w is
continuous where κ jumps: the exact junction rule). The normal force
``λ/m = (h_σσ + κ(1 − hκ)) σ'² + h_σ σ'' + g cos θ`` follows at every node, and at the
vertical lip the CoM's vertical speed is ``√w`` exactly, so the air height is
``w(L)/(2g)``. These formulas are derived in ``codegen/arclength.py`` and emitted
(``arc_length_coefficients``, ``arc_length_state``, ``arc_length_start``; h_σ, h_σσ of a
given law by ``pumping_chain``); this module holds the basis, the quadrature and the
optimisation. On real snow (``snow``: friction, drag, the incline's g cos β, no speed
along the pipe) the grown model's arc-length form takes their place
(``arc_length_snow_coefficients``, ``arc_length_snow_state``), still linear in w, and the
objective is the air height of the flight with drag. Every optimum is ridden again in compiled code
(:class:`~halfpipe_cli.forward.batch.RideProblem`, the native DOP853 in time) and the two must
agree; :mod:`halfpipe_cli.design.optimisation` then re-simulates it with both models.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import Any

import numpy as np
from numpy.polynomial import legendre

from halfpipe_cli.errors import InputError, SolverError
from halfpipe_cli.forward.ride import FRICTIONLESS, ExactModel, Snow
from halfpipe_cli.model.pumping import Pumping
from halfpipe_cli.model.ramps import CurvatureRamp
from halfpipe_cli.native.build import load_model

DEGREE = 5
#: Defaults of :class:`DirectOptions` (documented in docs/optimise.md).
DEFAULT_MAX_LOAD = 5.0
DEFAULT_RADIUS_MARGIN = 0.2
DEFAULT_BASIS = 13
#: Refinement of the optimum (a break where κ jumps, then the intervals doubled,
#: warm-started; see DirectProblem.refine) until the air
#: height changes by less than REFINE_TOLERANCE (m), at most DEFAULT_REFINE times.
DEFAULT_REFINE = 2
REFINE_TOLERANCE = 1e-4
#: SLSQP iterations of a refined level at least (an arc at the load limit holds the
#: constraint at nearly every node there, which slows SLSQP's active set down).
REFINE_MAX_ITERATIONS = 800
#: The smallest segment between breaks (a fraction of L).
MIN_SEGMENT = 0.01
#: Breaks where the optimum's arcs meet (opt-in, ``max_breaks``): at most
#: DEFAULT_MAX_BREAKS of them, placed after SMOOTH_LEVELS levels with one break, on
#: ARC_INTERVALS intervals (doubled on each further level); arcs are told apart
#: (:func:`arc_breaks`) by κ or the load within ARC_TOLERANCE (relative) of 0 or of the
#: limit, contact by a load of at most CONTACT_ARC (g).
DEFAULT_MAX_BREAKS = 0
SMOOTH_LEVELS = 2
ARC_INTERVALS = 32
ARC_TOLERANCE = 0.01
CONTACT_ARC = 0.05
#: Fresh starts per refinement level, besides the coarser optimum.
REFINE_STARTS = 0
#: The largest curvature basis a refinement reaches (``--basis`` itself stops at 40).
MAX_BASIS = 96
DEFAULT_STARTS = 6
DEFAULT_MAX_ITERATIONS = 200
DEFAULT_PUMP_DEGREE = 8
DEFAULT_RATE_LIMIT = 0.25
#: SLSQP's tolerance on the objective and the largest accepted constraint violation.
FTOL = 1e-10
FEASIBILITY_TOLERANCE = 1e-7
#: Bounds on ℓ = L/H and on the curvature coefficients.
LENGTH_BOUNDS = (1.05, 6.0)
COEFFICIENT_MAX = 30.0
#: Contact: λ/(mg) ≥ CONTACT_MARGIN (cos θ + |dh/dσ|) at the nodes.
CONTACT_MARGIN = 1e-3
#: The speed constraint w ≥ SPEED_FLOOR v0² keeps iterates away from stalling.
SPEED_FLOOR = 1e-3
#: The floor of 1 − hκ in the inner model: iterates with hκ ≥ 1 are infeasible (the
#: radius constraint rejects them) and the floor keeps their numbers finite.
DENOMINATOR_FLOOR = 0.02
#: Quadrature: Gauss–Lobatto nodes per panel and panels per B-spline interval.
LOBATTO_NODES = 8
PANELS = 30
#: Panels per B-spline interval at least with several breaks: the segments are short
#: and the constraints hold at the nodes only (on one panel per interval a
#: 57-coefficient optimum lost contact between the nodes, at -0.18 g).
PANELS_PER_INTERVAL = 3


# --- the decision vector --------------------------------------------------------------


@dataclass(frozen=True)
class Layout:
    """Where each unknown sits in the decision vector ``z`` (module docstring).

    Attributes
    ----------
    curvature
        n, the number of curvature coefficients (≥ 6: a quintic B-spline).
    pump_degree
        m, the degree of the optimised pumping law; 0 when the law is given.
    break_at
        Fixed breaks, where κ may jump (fractions of L, one number or an increasing
        tuple; see :func:`knots`), or ``None``.
    free_breaks
        k free breaks: the ramp is cut into k + 1 segments, each with its own quintic
        basis (κ may jump between them), and the breaks' positions p_1 < … < p_k (fractions
        of L) are unknowns at the end of ``z`` (:func:`segment_map`). Not with
        ``break_at`` nor an optimised pumping law.
    """

    curvature: int = DEFAULT_BASIS
    pump_degree: int = 0
    break_at: float | tuple[float, ...] | None = None
    free_breaks: int = 0

    def __post_init__(self) -> None:
        breaks = break_tuple(self.break_at)
        edges = np.diff([0.0, *breaks, 1.0])
        if breaks and not (np.all(edges >= MIN_SEGMENT)
                           and self.curvature >= (len(breaks) + 1) * (DEGREE + 1)):
            raise InputError(f"curvature breaks need 0 < break_at < 1, increasing and "
                             f"{MIN_SEGMENT:g} apart, and {(len(breaks) + 1) * (DEGREE + 1)} "
                             f"or more coefficients, got {self.break_at!r}, "
                             f"{self.curvature!r}")
        if not (isinstance(self.curvature, int) and 6 <= self.curvature <= MAX_BASIS):
            raise InputError(f"the curvature basis needs 6 to 40 coefficients, got "
                             f"{self.curvature!r} (a refinement reaches at most {MAX_BASIS})")
        if not (isinstance(self.pump_degree, int) and 0 <= self.pump_degree <= 12):
            raise InputError(f"the pumping polynomial's degree must be 0 to 12, got "
                             f"{self.pump_degree!r}")
        if not (isinstance(self.free_breaks, int) and self.free_breaks >= 0):
            raise InputError(f"the number of free curvature breaks must be a whole number "
                             f">= 0, got {self.free_breaks!r}")
        segments = self.free_breaks + 1
        if self.free_breaks and not (
                self.break_at is None
                and self.pump_degree == 0 and self.curvature >= segments * (DEGREE + 1)):
            raise InputError(f"{self.free_breaks!r} free curvature breaks need no fixed "
                             f"break, a given pumping law and {segments * (DEGREE + 1)} or "
                             f"more coefficients, got {self.curvature!r}")

    @property
    def size(self) -> int:
        return 1 + self.curvature + self.pump_degree + self.free_breaks

    @property
    def length(self) -> slice:
        return slice(0, 1)

    @property
    def coefficients(self) -> slice:
        return slice(1, 1 + self.curvature)

    @property
    def pump(self) -> slice:
        return slice(1 + self.curvature, 1 + self.curvature + self.pump_degree)

    @property
    def breaks(self) -> slice:
        """The free breaks' positions p_1..p_k in ``z``."""
        return slice(1 + self.curvature + self.pump_degree, self.size)

    @property
    def unit_breaks(self) -> tuple[float, ...]:
        """The breaks of the basis in its own coordinate u ∈ [0, 1]: the fixed break, or
        k free breaks at u = j/(k + 1) (which :func:`segment_map` moves to p_j)."""
        if self.break_at is not None:
            return break_tuple(self.break_at)
        return tuple(j / (self.free_breaks + 1) for j in range(1, self.free_breaks + 1))

    def pack(self, ell: float, c: np.ndarray, b: np.ndarray | None = None,
             p: np.ndarray | None = None) -> np.ndarray:
        """``z`` from ℓ = L/H, the curvature coefficients, the pumping b_1..b_m and the
        free breaks' positions (default: where the basis has them, :attr:`unit_breaks`)."""
        c = np.asarray(c, dtype=float)
        if c.shape != (self.curvature,):
            raise InputError(f"expected {self.curvature} curvature coefficients, got "
                             f"{c.shape}")
        b = np.zeros(0) if b is None else np.asarray(b, dtype=float)
        if b.shape != (self.pump_degree,):
            raise InputError(f"expected {self.pump_degree} pumping coefficients, got {b.shape}")
        p = np.asarray(self.unit_breaks[:self.free_breaks] if p is None else p, dtype=float)
        if p.shape != (self.free_breaks,):
            raise InputError(f"expected {self.free_breaks} break positions, got {p.shape}")
        return np.concatenate([[float(ell)], c, b, p])

    def unpack(self, z: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        """ℓ, the curvature coefficients and b_1..b_m of ``z`` (:meth:`positions`: the
        free breaks)."""
        z = np.asarray(z, dtype=float)
        if z.shape != (self.size,):
            raise InputError(f"expected a decision vector of {self.size} numbers, got {z.shape}")
        return float(z[0]), z[self.coefficients].copy(), z[self.pump].copy()

    def positions(self, z: np.ndarray) -> np.ndarray:
        """The breaks' positions in σ/L: the free ones of ``z``, else :attr:`unit_breaks`."""
        if self.free_breaks:
            return np.asarray(z, dtype=float)[self.breaks].copy()
        return np.asarray(self.unit_breaks, dtype=float)

    def names(self) -> list[str]:
        """A name per entry of ``z`` (for reports)."""
        return (["ell"] + [f"c{j}" for j in range(self.curvature)]
                + [f"b{j}" for j in range(1, self.pump_degree + 1)]
                + [f"p{j}" for j in range(1, self.free_breaks + 1)])

    def to_dict(self) -> dict[str, Any]:
        if self.free_breaks:
            shape = (f"B-splines on {self.free_breaks + 1} segments with free ends p_j "
                     "(kappa may jump there), in each equal intervals")
        elif self.break_at is None:
            shape = f"B-splines on {self.curvature - DEGREE} equal intervals"
        else:
            shape = ("B-splines with breaks (kappa may jump) at sigma/L = "
                     + ", ".join(f"{b:.6g}" for b in self.unit_breaks))
        return {"z": "[ell, c_0..c_{n-1}, b_1..b_m, p_1..p_k]", "size": self.size,
                "curvature_coefficients": self.curvature, "pump_degree": self.pump_degree,
                "ell": "L/H (arc length over lip height)",
                "curvature": "kappa(sigma) = (pi/2L) sum_j c_j B_j(u)/phi'(u), sigma = "
                             "L phi(u), clamped quintic " + shape,
                "break_at": (list(self.unit_breaks) if np.ndim(self.break_at) else
                             self.break_at), "free_breaks": self.free_breaks,
                "pumping": ("h(sigma) = sum_j b_j Bernstein_{j,m}(sigma/L), b_0 fixed"
                            if self.pump_degree else "given law h(y, s)")}


def break_tuple(break_at: float | tuple[float, ...] | None) -> tuple[float, ...]:
    """Breaks given as ``None``, one number or a sequence, as a tuple."""
    if break_at is None:
        return ()
    if np.ndim(break_at) == 0:
        return (float(break_at),)
    return tuple(float(b) for b in break_at)


def knots(n: int, break_at: float | tuple[float, ...] | None = None) -> np.ndarray:
    """Clamped knots on [0, 1] of n quintic B-splines: n − 5 equal intervals, or with
    breaks (knots of multiplicity 6, where κ may jump) at ``break_at`` (one or several),
    n − 5(k + 1) intervals shared by the k + 1 segments in proportion to their widths."""
    breaks = break_tuple(break_at)
    edges = [0.0, *breaks, 1.0]
    total = n - DEGREE * len(edges[1:])
    if total < len(edges) - 1:
        raise InputError(f"{n} coefficients are too few for {len(breaks)} breaks")
    widths = np.diff(edges)
    counts = np.maximum(1, np.round(total * widths).astype(int))
    while counts.sum() != total:  # rounding: adjust the widest (or most crowded) segment
        j = int(np.argmax(widths / counts)) if counts.sum() < total else int(np.argmax(counts))
        counts[j] += 1 if counts.sum() < total else -1
    parts = [[0.0] * DEGREE]
    for j, (a, b) in enumerate(zip(edges[:-1], edges[1:], strict=True)):
        parts.append(np.linspace(a, b, counts[j] + 1))
        parts.append([b] * (DEGREE - 1 if j < len(breaks) else DEGREE))
    return np.concatenate(parts)


def segment_map(unit_breaks: tuple[float, ...], positions: np.ndarray, u: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
    """σ/L = φ(u), the piecewise linear map of the basis coordinate u that takes the
    basis's breaks to the breaks' positions, and the index of u's segment."""
    edges = np.concatenate([[0.0], unit_breaks, [1.0]])
    targets = np.concatenate([[0.0], positions, [1.0]])
    segment = np.clip(np.searchsorted(edges, u, side="right") - 1, 0, len(edges) - 2)
    return np.interp(u, edges, targets), segment


def _basis_matrices(n: int, s: np.ndarray, break_at: float | None = None
                    ) -> tuple[np.ndarray, ...]:
    """B_j, B_j' and ∫_0^s B_j at the points s (each (len(s), n)); ∫_0^1 B_j (n,)."""
    from scipy.interpolate import BSpline

    t = knots(n, break_at)
    values = np.empty((len(s), n))
    slopes = np.empty_like(values)
    integrals = np.empty_like(values)
    totals = np.empty(n)
    for j in range(n):
        unit = np.zeros(n)
        unit[j] = 1.0
        spline = BSpline(t, unit, DEGREE, extrapolate=False)
        values[:, j] = np.nan_to_num(spline(s))
        slopes[:, j] = np.nan_to_num(spline(s, nu=1))
        antiderivative = spline.antiderivative()
        integrals[:, j] = np.nan_to_num(antiderivative(s)) - antiderivative(0.0)
        totals[j] = antiderivative(1.0) - antiderivative(0.0)
    # At s = 1 the clamped basis is the last function alone (extrapolate=False gives nan).
    values[s >= 1.0] = np.eye(n)[-1]
    slopes[s >= 1.0] = _end_slopes(t, n)
    integrals[s >= 1.0] = totals
    return values, slopes, integrals, totals


def _end_slopes(t: np.ndarray, n: int) -> np.ndarray:
    from scipy.interpolate import BSpline

    out = np.empty(n)
    for j in range(n):
        unit = np.zeros(n)
        unit[j] = 1.0
        out[j] = BSpline(t, unit, DEGREE)(1.0, nu=1)
    return out


def _bernstein(m: int, s: np.ndarray, order: int) -> np.ndarray:
    """The order-th derivative (in s) of the degree-m Bernstein polynomials: (len(s), m+1)."""
    out = np.zeros((len(s), m + 1))
    for j in range(m + 1):
        poly = np.polynomial.Polynomial(bernstein_monomials(m, j))
        out[:, j] = poly.deriv(order)(s) if order else poly(s)
    return out


def bernstein_monomials(m: int, j: int) -> np.ndarray:
    """Ascending power coefficients of β_{j,m}(u) = C(m, j) u^j (1 − u)^{m−j}."""
    from math import comb

    coefficients = np.zeros(m + 1)
    for k in range(j, m + 1):
        coefficients[k] = comb(m, j) * comb(m - j, k - j) * (-1) ** (k - j)
    return coefficients


def _lobatto(p: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss–Lobatto nodes on [−1, 1] and the matrix S with (S f)_i = ∫_{−1}^{ξ_i} f."""
    interior = np.sort(legendre.Legendre.basis(p - 1).deriv().roots().real)
    xi = np.concatenate([[-1.0], interior, [1.0]])
    vandermonde = legendre.legvander(xi, p - 1)
    primitive = np.empty((p, p))
    for j in range(p):
        unit = np.zeros(p)
        unit[j] = 1.0
        primitive[:, j] = legendre.legval(xi, legendre.legint(unit, lbnd=-1))
    return xi, primitive @ np.linalg.inv(vandermonde)


# --- the inner model: the exact ride in arc length ------------------------------------


@dataclass(frozen=True)
class PumpBounds:
    """Bounds of an optimised pumping law: h_min ≤ h ≤ h_max, |dh/dσ| ≤ rate_limit."""

    h_min: float
    h_max: float
    rate_limit: float

    def __post_init__(self) -> None:
        if not (0 < self.h_min < self.h_max and math.isfinite(self.h_max)):
            raise InputError(f"pumping bounds: need 0 < h_min < h_max, got h_min = "
                             f"{self.h_min!r}, h_max = {self.h_max!r}")
        if not (self.rate_limit > 0 and math.isfinite(self.rate_limit)):
            raise InputError(f"pumping rate limit: expected a finite number > 0, got "
                             f"{self.rate_limit!r}")

    def to_dict(self) -> dict[str, float]:
        return {"h_min": self.h_min, "h_max": self.h_max, "rate_limit": self.rate_limit}


@dataclass(frozen=True)
class SnowParameters:
    """Real snow in the inner model (physics.md §5) without speed along the pipe: the
    friction coefficient μ, the drag per mass c = ρC_dA/(2m) (1/m) and the pipe's
    incline β (rad), which leaves g cos β in the cross-section."""

    friction: float = 0.0
    drag_per_mass: float = 0.0
    incline: float = 0.0

    @classmethod
    def of(cls, snow: Snow, mass: float) -> SnowParameters:
        """The inner model's parameters of a ride's :class:`~halfpipe_cli.forward.ride.Snow`."""
        return cls(snow.friction, snow.drag_per_mass(mass), math.radians(snow.incline))

    @property
    def frictionless(self) -> bool:
        return self.friction == 0 and self.drag_per_mass == 0 and self.incline == 0

    def emitted(self) -> tuple[float, float, float]:
        """μ, c, β: the last three parameters of the emitted snow functions."""
        return (self.friction, self.drag_per_mass, self.incline)


class ArcLengthRide:
    """The exact model along σ for a batch of decision vectors (module docstring).

    Parameters
    ----------
    layout
        The decision vector's layout.
    pumping
        The given pumping law h(y, s), or ``None`` when the layout optimises h(σ).
    h_start
        h at the start (fixes b_0 of an optimised law).
    v0, g, height
        CoM speed at the start (m/s), gravity (m/s²) and the lip height H (m).
    snow
        Real snow without speed along the pipe, :class:`SnowParameters`; all 0 (the
        default): the frictionless model.
    panels
        Quadrature panels (rounded up to a whole number per B-spline interval).
    """

    def __init__(self, layout: Layout, pumping: Pumping | None, h_start: float, *,
                 v0: float, g: float, height: float, snow: SnowParameters | None = None,
                 panels: int = PANELS, nodes: int = LOBATTO_NODES) -> None:
        if pumping is None and layout.pump_degree == 0:
            raise InputError("give a pumping law or optimise one")
        self.snow = snow if snow is not None else SnowParameters()
        self.layout, self.pumping = layout, pumping
        self.h_start, self.v0, self.g, self.height = float(h_start), float(v0), float(g), \
            float(height)
        breaks = layout.unit_breaks
        spans = np.unique(knots(layout.curvature, breaks or None))
        per = max(PANELS_PER_INTERVAL if len(breaks) > 1 else 1,
                  math.ceil(panels / (len(spans) - 1)))
        edges = np.concatenate([np.linspace(a, b, per + 1)[:-1]
                                for a, b in zip(spans[:-1], spans[1:], strict=True)] + [[1.0]])
        xi, self._S = _lobatto(nodes)
        self._half = np.diff(edges) / 2
        self.s = ((edges[:-1] + edges[1:]) / 2)[:, None] + self._half[:, None] * xi[None, :]
        self.shape = self.s.shape
        # The segment of each panel and each segment's width in u (free breaks move the
        # segments' ends: σ/L = φ(u), segment_map).
        self._segment = segment_map(breaks, np.asarray(breaks), (edges[:-1] + edges[1:]) / 2)[1]
        self._unit_widths = np.diff(np.concatenate([[0.0], breaks, [1.0]]))
        # Each panel's last node takes the limit from inside the panel (where κ jumps at
        # a break, the panel on the left needs the left limit).
        inside = self.s.copy()
        inside[:-1, -1] = np.nextafter(inside[:-1, -1], 0.0)
        flat = inside.ravel()
        B, dB, IB, self.omega = _basis_matrices(layout.curvature, flat, breaks or None)
        self._B, self._dB, self._IB = B, dB, IB
        if layout.pump_degree:
            m = layout.pump_degree
            self._P = [_bernstein(m, flat, k) for k in range(3)]
        # Unique nodes (panel ends are shared) in order: every panel's nodes but its last,
        # then the very end; at a break both sides (κ and the load jump there).
        keep = np.zeros(self.shape, dtype=bool)
        keep[:, :-1] = True
        keep[-1, -1] = True
        for u in breaks:
            keep[np.isclose(edges[1:], u, rtol=0, atol=1e-14), -1] = True
        self.unique = keep.ravel()

    def stretch(self, Z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """dσ/du on every panel, L φ' (k, panels), and σ at every node (k, panels, nodes)
        for the rows of Z (without free breaks φ is the identity)."""
        layout = self.layout
        length = Z[:, 0] * self.height
        if not layout.free_breaks:
            return (np.broadcast_to(length[:, None], (len(Z), self.shape[0])),
                    self.s[None, :, :] * length[:, None, None])
        unit = np.asarray(layout.unit_breaks)
        edges = np.concatenate([np.zeros((len(Z), 1)), Z[:, layout.breaks],
                                np.ones((len(Z), 1))], axis=1)
        slope = np.diff(edges, axis=1) / self._unit_widths[None, :]
        panel = slope[:, self._segment]
        start = np.concatenate([[0.0], unit])[self._segment]
        offset = (edges[:, :-1])[:, self._segment]
        phi = offset[:, :, None] + panel[:, :, None] * (self.s[None] - start[None, :, None])
        return length[:, None] * panel, phi * length[:, None, None]

    @property
    def parameters(self) -> tuple[float, ...]:
        """The parameters of the coefficient and state functions (and of their emitted
        Jacobians, which take the same): g and the floor, then μ, c, β on real snow."""
        if self.snow.frictionless:
            return (self.g, DENOMINATOR_FLOOR)
        return (self.g, DENOMINATOR_FLOOR, *self.snow.emitted())

    @property
    def coefficient_function(self) -> str:
        """The emitted ``dw/dσ = A w + B``: the frictionless form, or the grown one."""
        return ("arc_length_coefficients" if self.snow.frictionless
                else "arc_length_snow_coefficients")

    @property
    def state_function(self) -> str:
        """The emitted σ'², σ'', λ/m, hκ and air height at a known w (their order is the
        same in both forms)."""
        return "arc_length_state" if self.snow.frictionless else "arc_length_snow_state"

    def coefficient_inputs(self, q: dict[str, Any]) -> tuple[Any, ...]:
        """The inputs of :attr:`coefficient_function` from the node quantities ``q``
        (friction brings in λ, hence h_σσ and κ_σ)."""
        names = ("theta", "kappa", "h", "h_sigma")
        if not self.snow.frictionless:
            names += ("h_sigma2", "kappa_s")
        return tuple(q[name] for name in names)

    @property
    def start_parameters(self) -> tuple[float, ...]:
        """The parameters of ``arc_length_start`` (and its Jacobian)."""
        return (DENOMINATOR_FLOOR,)

    def _cumulative(self, f: np.ndarray, length: np.ndarray) -> np.ndarray:
        """∫_0^σ f dσ at every node for a batch f of shape (k, panels, nodes); ``length``
        is dσ/du, (k,) or per panel (k, panels) (:meth:`stretch`)."""
        local = np.einsum("bpj,ij->bpi", f, self._S) * self._half[None, :, None]
        length = np.asarray(length)
        local *= length[:, :, None] if length.ndim == 2 else length[:, None, None]
        totals = local[:, :, -1]
        offsets = np.concatenate([np.zeros((len(f), 1)), np.cumsum(totals, axis=1)[:, :-1]],
                                 axis=1)
        return local + offsets[:, :, None]

    def pump_full(self, b: np.ndarray) -> np.ndarray:
        """b_0..b_m of a batch of b_1..b_m (b_0 = h at the start)."""
        b = np.atleast_2d(b)
        return np.concatenate([np.full((len(b), 1), self.h_start), b], axis=1)

    def evaluate(self, Z: np.ndarray) -> dict[str, np.ndarray]:
        """The ride for each row of ``Z``: arrays (k, panels, nodes) and lip values (k,)."""
        Z = np.atleast_2d(np.asarray(Z, dtype=float))
        layout, g = self.layout, self.g
        k = len(Z)
        length = Z[:, 0] * self.height
        stretch, sigma = self.stretch(Z)
        c = Z[:, layout.coefficients]
        shape = (k, *self.shape)
        scale = ((math.pi / 2) / stretch)[:, :, None]
        kappa = (c @ self._B.T).reshape(shape) * scale
        kappa_s = (c @ self._dB.T).reshape(shape) * scale / stretch[:, :, None]
        theta = (c @ self._IB.T).reshape(shape) * (math.pi / 2)
        x = self._cumulative(np.cos(theta), stretch)
        y = self._cumulative(np.sin(theta), stretch)
        if layout.pump_degree:
            b = self.pump_full(Z[:, layout.pump])
            h = (b @ self._P[0].T).reshape(shape)
            h_sigma = (b @ self._P[1].T).reshape(shape) / length[:, None, None]
            h_sigma2 = (b @ self._P[2].T).reshape(shape) / (length**2)[:, None, None]
        else:
            along = self.pumping.along(SimpleNamespace(y=y.ravel(), theta=theta.ravel(),
                                                       kappa=kappa.ravel()), sigma.ravel())
            h, h_sigma, h_sigma2 = (along[:, i].reshape(shape) for i in range(3))
        nodes = {"theta": theta, "kappa": kappa, "h": h, "h_sigma": h_sigma,
                 "h_sigma2": h_sigma2, "kappa_s": kappa_s}
        a, rhs = self._emitted(self.coefficient_function, self.coefficient_inputs(nodes),
                               self.parameters)[:2]
        A = np.minimum(self._cumulative(a, stretch), 50.0)
        w0 = self._emitted("arc_length_start", (kappa[:, :1, :1], h[:, :1, :1],
                                                h_sigma[:, :1, :1],
                                                np.full((k, 1, 1), self.v0)),
                           self.start_parameters)[0]
        integral = self._cumulative(rhs * np.exp(-A), stretch)
        w = np.exp(A) * (w0 + integral)
        _, _, force, kh, air = self._emitted(
            self.state_function, (theta, kappa, kappa_s, h, h_sigma, h_sigma2, w),
            self.parameters)
        return {"sigma": sigma, "kappa": kappa, "theta": theta, "x": x, "y": y, "h": h,
                "h_sigma": h_sigma, "kh": kh, "w": w, "load": force / g,
                "length": length, "stretch": stretch, "air": air[:, -1, -1],
                "lip_x": x[:, -1, -1], "lip_y": y[:, -1, -1],
                "lip_theta": theta[:, -1, -1]}

    @staticmethod
    def _emitted(name: str, inputs: tuple[np.ndarray, ...],
                 params: tuple[float, ...]) -> list[np.ndarray]:
        """The outputs of the emitted function ``hp_NAME`` at every point of ``inputs``
        (arrays of one shape), each of that shape."""
        shape = inputs[0].shape
        points = np.stack([np.broadcast_to(v, shape).ravel() for v in inputs], axis=1)
        out = load_model().function(name)(points, params)
        return [out[:, j].reshape(shape) for j in range(out.shape[1])]


# --- the optimisation problem ---------------------------------------------------------


@dataclass(frozen=True)
class DirectOptions:
    """The constraints and the solver's settings of the direct method.

    Attributes
    ----------
    max_load
        Largest normal load λ/(mg) anywhere on the ramp (g).
    radius_margin
        κ h ≤ 1 − radius_margin: the radius of curvature stays above h/(1 − margin).
    width
        Largest horizontal extent of the ramp, x(L) ≤ width (m), or ``None``.
    snow_volume
        Largest snow volume under the ramp per metre of pipe (m³/m = m², the
        cross-section area of :mod:`halfpipe_cli.design.cross_section`), or ``None``.
    starts
        Number of starts: the first is the circle, the others random (``seed``).
    seed
        Seed of :func:`numpy.random.default_rng` for the random starts.
    max_iterations
        SLSQP iterations per start.
    basis
        Curvature coefficients n (quintic B-splines).
    pump
        Optimise the pumping law within these bounds (``None``: keep the given law).
    pump_degree
        Degree m of the optimised pumping polynomial.
    refine
        Refinements of the basis from ``basis`` (default 2): a break where the
        curvature falls fastest, then the intervals doubled (13 → 21 → 32 → 54); stops
        early when the air height changes by < 0.1 mm (:meth:`DirectProblem.refine`).
    break_at
        Fixed breaks of the basis (fractions of L in (0, 1), one number or an increasing
        tuple at least 0.01 apart): knots of multiplicity 6 where κ may jump; with k
        breaks the basis needs 6(k + 1) or more coefficients. ``None`` (default): the
        multi-start's basis is smooth.
    free_breaks
        k free breaks in the basis (default 0): k + 1 segments whose ends p_j are
        unknowns of the optimisation, each with its own quintic basis (:class:`Layout`);
        needs 6(k + 1) or more coefficients, no ``break_at`` and a given pumping law.
    max_breaks
        Opt-in (default 0): after two levels with one break, the refinement places up
        to this many breaks where the optimum's arcs meet (:func:`arc_breaks`: load
        limit, straight, contact) and doubles their intervals (32, 64).
    """

    max_load: float = DEFAULT_MAX_LOAD
    radius_margin: float = DEFAULT_RADIUS_MARGIN
    width: float | None = None
    starts: int = DEFAULT_STARTS
    seed: int = 0
    max_iterations: int = DEFAULT_MAX_ITERATIONS
    basis: int = DEFAULT_BASIS
    pump: PumpBounds | None = None
    pump_degree: int = DEFAULT_PUMP_DEGREE
    refine: int = DEFAULT_REFINE
    break_at: float | tuple[float, ...] | None = None
    snow_volume: float | None = None
    free_breaks: int = 0
    max_breaks: int = DEFAULT_MAX_BREAKS

    def __post_init__(self) -> None:
        if not (isinstance(self.max_breaks, int) and 0 <= self.max_breaks <= 8):
            raise InputError(f"expected a whole number from 0 to 8, got {self.max_breaks!r}",
                             parameter="max_breaks")
        if not (isinstance(self.refine, int) and not isinstance(self.refine, bool)
                and 0 <= self.refine <= 4):
            raise InputError(f"expected a whole number from 0 to 4, got {self.refine!r}",
                             parameter="refine")
        for name, value in (("max_load", self.max_load),
                            ("radius_margin", self.radius_margin)):
            if not (isinstance(value, int | float) and math.isfinite(value)):
                raise InputError(f"expected a finite number, got {value!r}", parameter=name)
        if self.max_load <= 0:
            raise InputError(f"expected a number of g > 0, got {self.max_load!r}",
                             parameter="max_load")
        if not 0 <= self.radius_margin < 1:
            raise InputError(f"expected a number in [0, 1), got {self.radius_margin!r}",
                             parameter="radius_margin")
        if self.width is not None and not (math.isfinite(self.width) and self.width > 0):
            raise InputError(f"expected a finite number > 0, got {self.width!r}",
                             parameter="width")
        if self.snow_volume is not None and not (math.isfinite(self.snow_volume)
                                                 and self.snow_volume > 0):
            raise InputError(f"expected a finite number > 0, got {self.snow_volume!r}",
                             parameter="snow_volume")
        # The scenario schema's ranges; the upper bounds are far above any use, so that a
        # typo cannot start a week-long run.
        from halfpipe_cli.config.scenario import SCHEMA

        for key, value in (("starts", self.starts), ("max_iterations", self.max_iterations),
                           ("seed", self.seed)):
            low, high = SCHEMA["variational"][key].bounds
            if not (isinstance(value, int) and not isinstance(value, bool)
                    and low <= value <= high):
                raise InputError(f"expected a whole number >= {low} (at most {high}), got "
                                 f"{value!r}", parameter=key)
        if self.pump is not None and not (isinstance(self.pump_degree, int)
                                          and 1 <= self.pump_degree <= 12):
            raise InputError(f"expected a whole number from 1 to 12, got "
                             f"{self.pump_degree!r}", parameter="pump_degree")
        if not (isinstance(self.basis, int) and 6 <= self.basis <= MAX_BASIS):
            raise InputError(f"expected a whole number from 6 to 40, got {self.basis!r}",
                             parameter="basis")
        _ = self.layout

    @property
    def layout(self) -> Layout:
        return Layout(self.basis, self.pump_degree if self.pump else 0, self.break_at,
                      self.free_breaks)

    def to_dict(self) -> dict[str, Any]:
        return {"max_load_g": self.max_load, "radius_margin": self.radius_margin,
                "width": self.width, "starts": self.starts, "seed": self.seed,
                "max_iterations": self.max_iterations, "basis": self.basis,
                "optimise_pumping": self.pump is not None,
                "pump_bounds": self.pump.to_dict() if self.pump else None,
                "pump_degree": self.pump_degree if self.pump else None,
                "refine": self.refine, "refine_tolerance": REFINE_TOLERANCE,
                "break_at": list(break_tuple(self.break_at)) if np.ndim(self.break_at)
                else self.break_at, "snow_volume": self.snow_volume,
                "free_breaks": self.free_breaks, "max_breaks": self.max_breaks}


@dataclass(frozen=True)
class Progress:
    """One SLSQP iteration, for progress bars: air height (m) and constraint violation."""

    start: int
    starts: int
    iteration: int
    max_iterations: int
    air_height: float
    violation: float


@dataclass(frozen=True)
class DirectDesign:
    """An optimised ramp (and pumping law): the unpacked decision vector.

    ``coefficients`` are the dimensionless c_j; ``pump`` the Bernstein coefficients
    b_0..b_m of h(σ) (empty when the given law is kept).
    """

    height: float
    length: float
    coefficients: tuple[float, ...]
    pump: tuple[float, ...] = ()
    break_at: float | tuple[float, ...] | None = None
    #: The free breaks' positions p_1..p_k (fractions of L), see :class:`Layout`.
    breaks: tuple[float, ...] = ()

    def kappa_spline(self):
        """κ(σ) as a :class:`scipy.interpolate.BSpline` in σ (1/m)."""
        from scipy.interpolate import BSpline

        n = len(self.coefficients)
        layout = Layout(n, 0, self.break_at, len(self.breaks))
        unit = layout.unit_breaks
        t = knots(n, unit or None)
        phi, _ = segment_map(unit, np.asarray(self.breaks or unit), t)
        # Each basis function lives in one segment (the breaks have full multiplicity);
        # there κ = (π/2) c_j B_j(u)/(L φ').
        _, segment = segment_map(unit, np.asarray(unit), (t[:n] + t[DEGREE + 1:]) / 2)
        edges = np.concatenate([[0.0], self.breaks or unit, [1.0]])
        slope = np.diff(edges) / np.diff(np.concatenate([[0.0], unit, [1.0]]))
        c = np.asarray(self.coefficients) * (math.pi / 2) / (self.length * slope[segment])
        return BSpline(phi * self.length, c, DEGREE)

    def ramp(self) -> CurvatureRamp:
        """The ramp as a :class:`~halfpipe_cli.model.ramps.CurvatureRamp` (feet start at (0, 0))."""
        from scipy.interpolate import PPoly

        ppoly = PPoly.from_spline(self.kappa_spline())
        keep = np.flatnonzero(np.diff(ppoly.x) > 0)
        breaks = np.concatenate([ppoly.x[keep], [ppoly.x[keep[-1] + 1]]])
        pieces = [ppoly.c[::-1, i] for i in keep]
        return CurvatureRamp(breaks, pieces, 0.0, (0.0, 0.0))

    def pump_monomials(self) -> np.ndarray:
        """Ascending power coefficients of h(σ) in σ (m^(1−k))."""
        m = len(self.pump) - 1
        u = np.zeros(m + 1)
        for j, b in enumerate(self.pump):
            u += b * bernstein_monomials(m, j)
        return u / self.length ** np.arange(m + 1)

    def pumping(self) -> Pumping | None:
        """The optimised pumping law as a formula in the arc length s (or ``None``)."""
        if not self.pump:
            return None
        terms = []
        for k, a in enumerate(self.pump_monomials()):
            if a == 0:
                continue
            sign = "-" if a < 0 else "+"
            monomial = "" if k == 0 else ("*s" if k == 1 else f"*s**{k}")
            terms.append(f"{sign} {abs(float(a))!r}{monomial}")
        text = " ".join(terms).lstrip("+ ")
        if text.startswith("- "):
            text = "-" + text[2:]
        return Pumping.from_expression(text, "optimised pumping law")

    def to_dict(self) -> dict[str, Any]:
        ramp = self.ramp()
        return {"height": self.height, "length": self.length, "ell": self.length / self.height,
                "coefficients": list(self.coefficients),
                "curvature_breaks": ramp.breaks.tolist(),
                "curvature_pieces": [c.tolist() for c in ramp.coefficients],
                "pump_bernstein": list(self.pump) or None,
                "break_at": list(break_tuple(self.break_at)) if np.ndim(self.break_at)
                else self.break_at,
                "breaks": list(self.breaks),
                "pump_formula": self.pumping().formula() if self.pump else None}


@dataclass(frozen=True)
class StartResult:
    """What one start of the multi-start gave."""

    index: int
    kind: str
    success: bool
    message: str
    iterations: int
    evaluations: int
    air_height: float
    violation: float
    worst: str
    seconds: float
    z: tuple[float, ...] = field(repr=False)
    check_air_height: float | None = None
    check_load: float | None = None
    check_outcome: str | None = None
    accepted: bool = False
    reason: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {"index": self.index, "kind": self.kind, "success": self.success,
                "message": self.message, "iterations": self.iterations,
                "evaluations": self.evaluations, "air_height": self.air_height,
                "violation": self.violation, "worst_constraint": self.worst,
                "seconds": self.seconds, "check_outcome": self.check_outcome,
                "check_air_height": self.check_air_height,
                "check_max_normal_load_g": self.check_load, "accepted": self.accepted,
                "reason": self.reason}


@dataclass(frozen=True)
class DirectSolution:
    """The direct method's result before re-simulation.

    ``air_height`` is the inner (arc-length) model's; ``check_air_height`` the compiled
    time integration's of the same ramp, which must agree.
    """

    converged: bool
    message: str
    design: DirectDesign | None
    air_height: float
    violation: float
    iterations: int
    evaluations: int
    seconds: float
    starts: tuple[StartResult, ...]
    options: DirectOptions
    layout: Layout
    z: tuple[float, ...] = ()
    #: The refinement: (coefficients, best accepted start) per refined basis.
    refinement: tuple[tuple[int, StartResult], ...] = ()
    #: The inner air height per basis, coarse to fine (the multi-start's, then each
    #: refinement's).
    air_by_basis: tuple[tuple[int, float], ...] = ()
    #: Estimated discretisation error of ``air_height`` (m): the distance to the limit of
    #: the refinement estimated from the levels with the break (see
    #: :func:`discretisation_error`).
    discretisation_error: float = math.nan

    @property
    def discretisation_converged(self) -> bool:
        """The refinement met its criterion: the last change of the air height and the
        estimate are below REFINE_TOLERANCE (else the estimate is the last change or a
        geometric tail, and a level that found less air ended it: a lower bound)."""
        if len(self.air_by_basis) < 2:
            return False
        last = abs(self.air_by_basis[-1][1] - self.air_by_basis[-2][1])
        return bool(last < REFINE_TOLERANCE and self.discretisation_error < REFINE_TOLERANCE)

    def to_dict(self) -> dict[str, Any]:
        return {"converged": self.converged, "message": self.message,
                "air_height_inner_model": self.air_height, "violation": self.violation,
                "discretisation_error_estimate": self.discretisation_error,
                "discretisation_converged": self.discretisation_converged,
                "refinement": [{"basis": n, "air_height_inner_model": a}
                               for n, a in self.air_by_basis],
                "refinement_starts": [{"basis": n, **r.to_dict()} for n, r in self.refinement],
                "iterations": self.iterations, "evaluations": self.evaluations,
                "seconds": self.seconds, "options": self.options.to_dict(),
                "layout": self.layout.to_dict(), "z": list(self.z),
                "design": self.design.to_dict() if self.design else None,
                "starts": [s.to_dict() for s in self.starts]}


class DirectProblem:
    """The direct shape optimisation for one rider (see the module docstring).

    Parameters
    ----------
    pumping
        The rider's pumping law h(y, s) (also fixes h at the start when h is optimised).
    v0, mass, g
        CoM speed at the start (m/s), mass (kg), gravity (m/s²).
    height
        Lip height H of the feet path (m).
    options
        :class:`DirectOptions`.
    snow
        Real snow (:class:`~halfpipe_cli.forward.ride.Snow`, physics.md §5): friction, drag and
        the incline (g cos β) in the inner model, and in the compiled ride in 3-D; see
        :func:`inner_model_snow` for what the inner model cannot take.
    """

    def __init__(self, pumping: Pumping, *, v0: float, mass: float, g: float, height: float,
                 options: DirectOptions | None = None, snow: Snow = FRICTIONLESS) -> None:
        for name, value in (("v0", v0), ("mass", mass), ("g", g), ("height", height)):
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise InputError(f"expected a finite number > 0, got {value!r}",
                                 parameter=name)
        self.snow = snow
        self.snow_parameters = inner_model_snow(snow, float(mass))
        self.agreement = inner_model_agreement(snow)
        self.options = options or DirectOptions()
        self.layout = self.options.layout
        self.pumping = pumping
        self.v0, self.mass, self.g, self.height = float(v0), float(mass), float(g), float(height)
        self.h_start = float(pumping.evaluate(0.0, 0.0)[0, 0])
        if not (math.isfinite(self.h_start) and self.h_start > 0):
            raise InputError(f"pumping: h at the start is {self.h_start!r}; it must be > 0")
        pump = self.options.pump
        if pump is not None and not pump.h_min <= self.h_start <= pump.h_max:
            raise InputError(f"pumping bounds: h at the start ({self.h_start:.4g} m) is "
                             f"outside [h_min, h_max] = [{pump.h_min:g}, {pump.h_max:g}] m")
        self.model = ArcLengthRide(self.layout, None if pump else pumping, self.h_start,
                                   v0=self.v0, g=self.g, height=self.height,
                                   snow=self.snow_parameters)
        self._cache: dict[bytes, tuple] = {}
        self._order: list[bytes] = []
        self.evaluations = 0
        # Tightening used when the compiled ride finds a peak or a loss of contact
        # between the quadrature nodes (see _judge).
        self._load_scale = 1.0
        self._contact_margin = CONTACT_MARGIN
        self._fine: ArcLengthRide | None = None

    # -- objective and constraints, batched ------------------------------------------

    def _values(self, Z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
        """Objective (k,), equalities (k, 2) and inequalities (k, m) for rows of Z."""
        r = self.model.evaluate(Z)
        self.evaluations += len(Z)
        o, unique = self.options, self.model.unique
        k = len(Z)
        load = r["load"].reshape(k, -1)[:, unique]
        parts = [1 - load / (o.max_load * self._load_scale),  # normal load below the limit
                 # contact: lambda >= 0, with a small margin wherever lambda need not
                 # vanish (it is exactly 0 on a vertical wall with h constant), so that
                 # the ride does not lose contact between the nodes.
                 load - self._contact_margin * (
                     np.cos(r["theta"]).reshape(k, -1)[:, unique]
                     + np.abs(r["h_sigma"]).reshape(k, -1)[:, unique]),
                 (1 - o.radius_margin) - r["kh"].reshape(k, -1)[:, unique],
                 r["w"].reshape(k, -1)[:, unique] / self.v0**2 - SPEED_FLOOR]
        parts += self._cross_section_values(r)
        if o.pump is not None:
            rate = r["h_sigma"].reshape(k, -1)[:, unique] / o.pump.rate_limit
            parts += [1 - rate, 1 + rate]
        if self.layout.free_breaks:
            ends = np.concatenate([np.zeros((k, 1)), Z[:, self.layout.breaks],
                                   np.ones((k, 1))], axis=1)
            parts.append(np.diff(ends, axis=1) / MIN_SEGMENT - 1)
        inequalities = np.concatenate(parts, axis=1)
        c = Z[:, self.layout.coefficients]
        equalities = np.column_stack([(r["lip_y"] - self.height) / self.height,
                                      c @ self.model.omega - 1.0])
        return self._objective(r["w"][:, -1, -1], r["air"]), equalities, inequalities, r

    def _objective(self, w_lip: np.ndarray, air: np.ndarray) -> np.ndarray:
        """The scaled objective (or its gradient, from those of w and the air height at
        the lip): −w/v0² frictionless, where the air height is w/(2g); on real snow the
        air height of the flight with drag, −2g·air/v0²."""
        if self.snow_parameters.frictionless:
            return -w_lip / self.v0**2
        return -2 * self.g * air / self.v0**2

    def _limits(self) -> list[tuple[str, float, float]]:
        """The cross-section limits set: (measure, limit, scale) for width and snow."""
        o, height = self.options, self.height
        limits = [("width", o.width, height), ("snow_volume", o.snow_volume, height**2)]
        return [(name, limit, scale) for name, limit, scale in limits if limit is not None]

    def _cross_section_values(self, ride: dict[str, np.ndarray]) -> list[np.ndarray]:
        """(limit − measure)/scale ≥ 0 for the width and the snow volume, when set."""
        from halfpipe_cli.design import cross_section
        limits = self._limits()
        if not limits:
            return []
        measures = cross_section.along_model(self.model, ride)
        return [((limit - measures[name]) / scale)[:, None] for name, limit, scale in limits]

    def _cross_section_jacobians(self, sensitivities) -> list[np.ndarray]:
        """The exact gradients of :meth:`_cross_section_values` (columns (len(z), 1))."""
        from halfpipe_cli.design import cross_section
        limits = self._limits()
        if not limits:
            return []
        gradients = cross_section.gradients(sensitivities)
        return [(-gradients[name] / scale)[:, None] for name, _, scale in limits]

    def _families(self) -> list[tuple[str, int]]:
        """The inequality families in order, with their sizes."""
        n = int(self.model.unique.sum())
        out = [("load", n), ("contact", n), ("radius", n), ("stall", n)]
        if self.options.width is not None:
            out.append(("width", 1))
        if self.options.snow_volume is not None:
            out.append(("snow_volume", 1))
        if self.options.pump is not None:
            out += [("rate", n), ("rate", n)]
        if self.layout.free_breaks:
            out.append(("segment", self.layout.free_breaks + 1))
        return out

    def describe(self, z: np.ndarray) -> str:
        """The worst violated constraint at z, in physical units."""
        _, eq, ineq = self._point(z)
        o = self.options
        worst_eq = float(np.max(np.abs(eq)))
        worst_ineq = float(max(0.0, -np.min(ineq)))
        if max(worst_eq, worst_ineq) <= 0:
            return "none"
        if worst_eq >= worst_ineq:
            if abs(eq[0]) >= abs(eq[1]):
                return (f"lip height: the feet reach y = {(1 + eq[0]) * self.height:.4g} m, "
                        f"not H = {self.height:g} m")
            return f"vertical lip: the tangent misses vertical by {eq[1] * 90:.3g} degrees"
        index = int(np.argmin(ineq))
        value = float(ineq[index])
        start, family = 0, ""
        for name, size in self._families():
            family = name
            if index < start + size:
                break
            start += size
        r = self.model.evaluate(z)
        where = r["sigma"].reshape(-1)[self.model.unique]
        at = (f" at s = {where[index - start]:.3g} m"
              if family not in ("width", "snow_volume", "segment") else "")
        if family == "load":
            return (f"load limit: the normal load reaches {(1 - value) * o.max_load:.4g} g > "
                    f"{o.max_load:g} g{at}")
        if family == "contact":
            load = float(self.model.evaluate(z)["load"].reshape(-1)[self.model.unique][
                index - start])
            return (f"contact: the normal load falls to {load:.4g} g{at} (the ramp would have "
                    "to pull the rider)")
        if family == "radius":
            return (f"radius: h kappa reaches {(1 - o.radius_margin) - value:.4g} > "
                    f"{1 - o.radius_margin:g}{at}")
        if family == "stall":
            return f"stall: the rider nearly stops{at}"
        if family == "width":
            return (f"width: the lip is at x = {o.width - value * self.height:.4g} m > "
                    f"{o.width:g} m")
        if family == "segment":
            return (f"segments: curvature segment {index - start + 1} is shorter than "
                    f"{MIN_SEGMENT:g} L")
        if family == "snow_volume":
            return (f"snow volume: the ramp holds "
                    f"{o.snow_volume - value * self.height**2:.4g} m^3/m > "
                    f"{o.snow_volume:g} m^3/m")
        return (f"pumping rate: |dh/ds| reaches {(1 - value) * o.pump.rate_limit:.4g} > "
                f"{o.pump.rate_limit:g}{at}")

    def _remember(self, key: bytes, value: tuple) -> tuple:
        self._cache[key] = value
        self._order.append(key)
        if len(self._order) > 16:
            self._cache.pop(self._order.pop(0), None)
        return value

    def _point(self, z: np.ndarray) -> tuple:
        """Objective, equalities and inequalities at z (cached)."""
        z = np.asarray(z, dtype=float)
        key = b"v" + z.tobytes()
        hit = self._cache.get(key)
        if hit is not None:
            return hit
        f, eq, ineq, _ = self._values(z[None, :])
        return self._remember(key, (f[0], eq[0], ineq[0]))

    def air_height(self, z: np.ndarray) -> float:
        """The inner model's air height at z (m): w/(2g) at the lip, which the equality
        constraints make vertical."""
        with np.errstate(all="ignore"):
            return float(self.model.evaluate(np.asarray(z, dtype=float))["air"][0])

    def _jacobian(self, z: np.ndarray) -> tuple:
        """Exact Jacobians of the objective and the constraints at z (cached): forward
        sensitivities of the inner model (:mod:`halfpipe_cli.design.direct_gradients`), in the
        same order and scaling as :meth:`_values`."""
        from halfpipe_cli.design.direct_gradients import Sensitivities

        z = np.asarray(z, dtype=float)
        key = b"j" + z.tobytes()
        hit = self._cache.get(key)
        if hit is not None:
            return hit
        sens = Sensitivities(self.model, z)
        self.evaluations += 1
        o, unique, v, t = self.options, self.model.unique, sens.values, sens.tangents
        n = len(z)

        def nodes(tangent: np.ndarray) -> np.ndarray:
            return tangent.reshape(n, -1)[:, unique]

        weight_rate = (-np.sin(v["theta"])[None] * t["theta"]
                       + np.sign(v["h_sigma"])[None] * t["h_sigma"])
        parts = [-nodes(t["load"]) / (o.max_load * self._load_scale),
                 nodes(t["load"] - self._contact_margin * weight_rate),
                 -nodes(t["kh"]), nodes(t["w"]) / self.v0**2]
        parts += self._cross_section_jacobians(sens)
        if o.pump is not None:
            rate = nodes(t["h_sigma"]) / o.pump.rate_limit
            parts += [-rate, rate]
        if self.layout.free_breaks:
            k = self.layout.free_breaks
            segments = np.zeros((n, k + 1))
            rows = np.arange(n)[self.layout.breaks]
            segments[rows, np.arange(k)] = 1 / MIN_SEGMENT
            segments[rows, np.arange(1, k + 1)] = -1 / MIN_SEGMENT
            parts.append(segments)
        jac_ineq = np.concatenate(parts, axis=1).T
        jac_eq = np.zeros((2, n))
        jac_eq[0] = t["y"][:, -1, -1] / self.height
        jac_eq[1, self.layout.coefficients] = self.model.omega
        jac_f = self._objective(t["w"][:, -1, -1], t["air"])
        return self._remember(key, (jac_f, jac_eq, jac_ineq))

    def kkt(self, z: np.ndarray, active_tolerance: float = 1e-6) -> dict[str, float]:
        """The Karush-Kuhn-Tucker conditions at z (minimising the scaled objective).

        The multipliers of the equalities (free) and of the active inequalities and
        bounds (≥ 0, by non-negative least squares) that best satisfy
        ∇f = Σ μ_i ∇c_i; returns the stationarity residual |∇f − Σ μ_i ∇c_i| relative to
        |∇f|, the largest violation, the number of active constraints and the largest
        |μ_i c_i| (complementary slackness over every inequality).
        """
        from scipy.optimize import nnls

        z = np.asarray(z, dtype=float)
        f, eq, ineq = self._point(z)
        jac_f, jac_eq, jac_ineq = self._jacobian(z)
        lower = np.array([b[0] if b[0] is not None else -np.inf for b in self.bounds()])
        upper = np.array([b[1] if b[1] is not None else np.inf for b in self.bounds()])
        rows = [jac_eq, -jac_eq]
        values = [np.zeros(len(eq)), np.zeros(len(eq))]
        active = ineq <= active_tolerance
        rows.append(jac_ineq[active])
        values.append(ineq[active])
        eye = np.eye(len(z))
        at_lower, at_upper = z - lower <= active_tolerance, upper - z <= active_tolerance
        rows += [eye[at_lower], -eye[at_upper]]
        values += [(z - lower)[at_lower], (upper - z)[at_upper]]
        gradients = np.vstack(rows)
        multipliers, residual = nnls(gradients.T, jac_f, maxiter=50 * len(gradients))
        start = 2 * len(eq)
        slack = np.concatenate(values[2:])
        return {"stationarity": float(residual / max(np.linalg.norm(jac_f), 1e-300)),
                "violation": float(max(np.max(np.abs(eq)), max(0.0, -np.min(ineq)))),
                "active": int(len(gradients) - start),
                "complementarity": float(np.max(np.abs(multipliers[start:] * slack),
                                                initial=0.0))}

    def violation(self, z: np.ndarray) -> tuple[float, str]:
        """Largest constraint violation at z (scaled units) and what it is."""
        _, eq, ineq = self._point(z)
        worst = float(max(np.max(np.abs(eq)), max(0.0, -np.min(ineq))))
        return worst, self.describe(z) if worst > 0 else "none"

    def least_violation(self, z0: np.ndarray) -> tuple[float, np.ndarray, str]:
        """Relax every inequality by τ ≥ 0 and minimise τ from z0 (SLSQP): evidence of
        infeasibility. Returns τ, the point and its description."""
        from scipy.optimize import minimize

        n = len(z0)
        tau0 = max(0.0, -float(np.min(self._point(z0)[2])))

        def ineq(v):
            return self._point(v[:n])[2] + v[n]

        def ineq_jac(v):
            jac = self._jacobian(v[:n])[2]
            return np.hstack([jac, np.ones((len(jac), 1))])

        constraints = [
            {"type": "eq", "fun": lambda v: self._point(v[:n])[1],
             "jac": lambda v: np.hstack([self._jacobian(v[:n])[1], np.zeros((2, 1))])},
            {"type": "ineq", "fun": ineq, "jac": ineq_jac}]
        objective_jac = np.zeros(n + 1)
        objective_jac[n] = 1.0
        with np.errstate(all="ignore"):
            result = minimize(lambda v: v[n], np.append(z0, tau0), method="SLSQP",
                              jac=lambda v: objective_jac,
                              bounds=self.bounds() + [(0.0, None)],
                              constraints=constraints,
                              options={"maxiter": self.options.max_iterations, "ftol": 1e-12})
        z = np.asarray(result.x[:n], dtype=float)
        with np.errstate(all="ignore"):
            worst, _ = self.violation(z)
            return worst, z, self.describe(z)

    # -- starts ------------------------------------------------------------------------

    def start_points(self) -> list[tuple[str, np.ndarray]]:
        """The starts: the circle, then random shapes, each scaled to the lip height."""
        layout, o = self.layout, self.options
        rng = np.random.default_rng(o.seed)
        omega = self.model.omega
        points = []
        for index in range(o.starts):
            if index == 0:
                c = np.ones(layout.curvature)
                kind = "circle"
            else:
                c = rng.uniform(0.2, 2.5, layout.curvature)
                kind = "random"
            c = c / (omega @ c)
            b = np.zeros(layout.pump_degree)
            if layout.pump_degree:
                pump = o.pump
                b = (np.full(layout.pump_degree, self.h_start) if index == 0
                     else rng.uniform(pump.h_min, pump.h_max, layout.pump_degree))
            # The lip height scales with L for a fixed normalised shape: y(L) = L Y(c).
            unit = self.model.evaluate(layout.pack(1.0 / self.height, c, b))
            ell = float(np.clip(1.0 / unit["lip_y"][0], *LENGTH_BOUNDS))
            points.append((kind, layout.pack(ell, c, b)))
        return points

    def bounds(self) -> list[tuple[float | None, float | None]]:
        out: list[tuple[float | None, float | None]] = [LENGTH_BOUNDS]
        out += [(0.0, COEFFICIENT_MAX)] * self.layout.curvature
        if self.options.pump is not None:
            out += [(self.options.pump.h_min, self.options.pump.h_max)] * \
                self.layout.pump_degree
        out += [(MIN_SEGMENT, 1 - MIN_SEGMENT)] * self.layout.free_breaks
        return out

    def solve_start(self, index: int, kind: str, z0: np.ndarray,
                    progress: Callable[[Progress], None] | None = None,
                    load_scale: float = 1.0,
                    contact_margin: float = CONTACT_MARGIN) -> StartResult:
        """Run SLSQP from z0 (``load_scale`` < 1 and a larger ``contact_margin`` tighten
        the load limit and the contact constraint at the nodes)."""
        from scipy.optimize import minimize

        o = self.options
        tightened = (load_scale, contact_margin) != (1.0, CONTACT_MARGIN)
        if tightened:
            self._load_scale, self._contact_margin = load_scale, contact_margin
            self._cache.clear()
            self._order.clear()
        evaluations_before = self.evaluations
        started = time.perf_counter()
        state = {"iteration": 0}

        def callback(zk: np.ndarray) -> None:
            state["iteration"] += 1
            if progress is not None:
                worst, _ = self.violation(zk)
                progress(Progress(index, o.starts, state["iteration"], o.max_iterations,
                                  self.air_height(zk), worst))

        constraints = [
            {"type": "eq", "fun": lambda z: self._point(z)[1],
             "jac": lambda z: self._jacobian(z)[1]},
            {"type": "ineq", "fun": lambda z: self._point(z)[2],
             "jac": lambda z: self._jacobian(z)[2]},
        ]
        try:
            with np.errstate(all="ignore"):
                result = minimize(lambda z: self._point(z)[0], z0, method="SLSQP",
                                  jac=lambda z: self._jacobian(z)[0], bounds=self.bounds(),
                                  constraints=constraints, callback=callback,
                                  options={"maxiter": o.max_iterations, "ftol": FTOL})
            z = np.asarray(result.x, dtype=float)
            with np.errstate(all="ignore"):
                worst, which = self.violation(z)
            air = self.air_height(z)
            finite = bool(np.isfinite(air) and np.isfinite(worst))
            out = StartResult(index, kind, bool(result.success) and finite,
                              str(result.message), int(result.nit),
                              self.evaluations - evaluations_before, air if finite else math.nan,
                              worst if finite else math.inf, which,
                              time.perf_counter() - started, tuple(float(v) for v in z))
        finally:
            if tightened:
                self._load_scale, self._contact_margin = 1.0, CONTACT_MARGIN
                self._cache.clear()
                self._order.clear()
        return out

    def design(self, z: np.ndarray | tuple[float, ...]) -> DirectDesign:
        ell, c, b = self.layout.unpack(np.asarray(z, dtype=float))
        pump = tuple(float(v) for v in self.model.pump_full(b)[0]) if self.layout.pump_degree \
            else ()
        breaks = tuple(float(v) for v in self.layout.positions(z)) \
            if self.layout.free_breaks else ()
        return DirectDesign(self.height, ell * self.height, tuple(float(v) for v in c), pump,
                            self.layout.break_at, breaks)

    def check(self, design: DirectDesign):
        """Ride the design in compiled code (native DOP853 in time): its summary."""
        from halfpipe_cli.forward.batch import RideProblem

        pumping = design.pumping() or self.pumping
        model = "exact" if self.snow.is_frictionless else ExactModel(self.snow)
        problem = RideProblem(design.ramp(), pumping, model, v0=self.v0, mass=self.mass,
                              g=self.g)
        return problem.run()

    def warm_start(self, design: DirectDesign) -> np.ndarray:
        """z of a design from another solve (its curvature fitted to this basis)."""
        c = refined_coefficients(np.asarray(design.coefficients), self.layout.curvature,
                                 design.break_at, self.layout.break_at)
        c = c / (self.model.omega @ c)
        b = np.asarray(design.pump[1:]) if self.layout.pump_degree else None
        if b is not None and len(b) != self.layout.pump_degree:
            b = np.full(self.layout.pump_degree, self.h_start)
        return self.layout.pack(design.length / self.height, c, b)

    def solve(self, progress: Callable[[Progress], None] | None = None,
              warm: tuple[DirectDesign, ...] = ()) -> DirectSolution:
        """Every start (designs ``warm`` first), each local optimum checked in compiled
        code; the best accepted."""
        o = self.options
        started = time.perf_counter()
        results: list[StartResult] = []
        points = [("warm", self.warm_start(d)) for d in warm] + self.start_points()
        for index, (kind, z0) in enumerate(points):
            result = self.solve_start(index, kind, z0, progress)
            results.append(self._judge(result, progress))
        accepted = [r for r in results if r.accepted]
        total_iterations = sum(r.iterations for r in results)
        total_evaluations = sum(r.evaluations for r in results)
        seconds = time.perf_counter() - started
        if not accepted:
            message = _failure(results)
            finite = [r for r in results if math.isfinite(r.violation)]
            if finite:
                least = min(finite, key=lambda r: r.violation)
                tau, _, text = self.least_violation(np.array(least.z))
                if tau > FEASIBILITY_TOLERANCE:
                    message += (f". Relaxing every inequality by one amount t (in its "
                                f"scaled units) and minimising t from there ends at t = "
                                f"{tau:.3g}, still breaking {text}: no feasible ramp of "
                                "this family was found")
                else:
                    message += (". A feasible point exists (the least-violation search "
                                "reached it) but no start converged from it: try more "
                                "starts or iterations (starts, max_iterations)")
            seconds = time.perf_counter() - started
            return DirectSolution(False, message, None, math.nan, math.nan,
                                  total_iterations, total_evaluations, seconds, tuple(results),
                                  o, self.layout)
        # The best by the compiled ride's air height; ties go to the earlier start.
        best = max(accepted, key=lambda r: (round(r.check_air_height, 9), -r.index))
        message = (f"{len(accepted)} of {len(results)} starts converged to a feasible "
                   f"optimum; best from start {best.index + 1}/{len(results)} ({best.kind}): "
                   f"{best.message}")
        history = [(self.layout.curvature, best.air_height)]
        final, best, levels, note, family = self.refine(best, progress)
        history += [(n, r.air_height) for n, r in levels]
        # The error estimate from the levels of one family (the same breaks, when any).
        if len(family) < 2:
            family = tuple(a for _, a in history)
        iterations = total_iterations + sum(r.iterations for _, r in levels)
        evaluations = total_evaluations + sum(r.evaluations for _, r in levels)
        return DirectSolution(True, message + note, final.design(best.z), best.air_height,
                              best.violation, iterations, evaluations,
                              time.perf_counter() - started, tuple(results),
                              o, final.layout, best.z, tuple(levels), tuple(history),
                              discretisation_error(tuple(family)))

    def refine(self, best: StartResult, progress=None
               ) -> tuple[DirectProblem, StartResult, list[tuple[int, StartResult]], str,
                          tuple[float, ...]]:
        """Refine the basis until the air height changes by less than REFINE_TOLERANCE or
        ``options.refine`` refinements are done: SMOOTH_LEVELS levels with one break
        where κ falls fastest (:meth:`_refine_fixed_break`), then, unless ``max_breaks``
        is 0, a fixed break was given or the pumping law is optimised, breaks where the
        optimum's arcs meet (:meth:`_refine_arc_breaks`). Returns the finest problem, its
        optimum, every level's (basis, best result), a note and the air heights of the
        levels that share the finest level's breaks (for :func:`discretisation_error`)."""
        o = self.options
        arcs = (o.max_breaks and o.break_at is None and not self.layout.pump_degree
                and not self.layout.free_breaks)
        smooth = min(o.refine, SMOOTH_LEVELS) if arcs else o.refine
        problem, best, levels, note = self._refine_fixed_break(best, progress, smooth)
        converged = len(levels) >= 2 and abs(levels[-1][1].air_height
                                             - levels[-2][1].air_height) < REFINE_TOLERANCE
        if arcs and levels and len(levels) == smooth and not converged and o.refine > smooth:
            problem, best, more, note = problem._refine_arc_breaks(
                best, progress, o.refine - smooth, levels[-1][1].air_height)
            levels += more
            if len(more) >= 2:
                return problem, best, levels, note, tuple(r.air_height for _, r in more)
        return problem, best, levels, note, tuple(r.air_height for _, r in levels)

    def _refine_level(self, n: int, free_breaks: int, break_at: float | None,
                      z0: np.ndarray, what: str, progress) -> tuple[DirectProblem, list]:
        """The problem on a finer basis and its judged results from z0 (and from
        REFINE_STARTS fresh starts)."""
        import dataclasses

        options = dataclasses.replace(
            self.options, basis=n, starts=max(1, REFINE_STARTS), break_at=break_at,
            free_breaks=free_breaks,
            max_iterations=max(self.options.max_iterations, REFINE_MAX_ITERATIONS))
        finer = DirectProblem(self.pumping, v0=self.v0, mass=self.mass, g=self.g,
                              height=self.height, options=options, snow=self.snow)
        points = [(f"basis {n}, {what}", z0)]
        points += [(f"basis {n}, {kind}", z)
                   for kind, z in finer.start_points()[:REFINE_STARTS]]
        return finer, [finer._judge(finer.solve_start(i, kind, z, progress), progress)
                       for i, (kind, z) in enumerate(points)]

    def _refine_arc_breaks(self, best: StartResult, progress, count: int,
                           previous: float) -> tuple[DirectProblem, StartResult, list, str]:
        """Breaks where this optimum's arcs meet, then finer bases.

        The optimum is made of arcs: at the load limit, straight (κ = 0), at contact
        (λ = 0); κ jumps where they meet, which a smooth spline resolves only slowly.
        The first level places breaks there (:func:`arc_breaks`) on ARC_INTERVALS
        intervals, fitted to this optimum's curvature; each further level doubles the
        intervals (exact knot insertion, the same breaks). Each segment then holds
        smooth arcs, which its quintic basis resolves at a high order."""
        breaks = arc_breaks(self, best.z, self.options.max_breaks)
        problem, levels, intervals = self, [], ARC_INTERVALS
        for _ in range(count):
            n = intervals + DEGREE * (len(breaks) + 1)
            if n > MAX_BASIS:
                break
            layout = Layout(n, 0, breaks)
            if problem is self:
                z0, what = fitted_point(layout, self.design(best.z), self), "fitted to"
            else:
                ell, c, _ = problem.layout.unpack(np.asarray(best.z))
                z0 = layout.pack(ell, refined_coefficients(c, n, breaks, breaks))
                what = "from"
            finer, results = problem._refine_level(
                n, 0, breaks, z0, f"{what} basis {problem.layout.curvature}", progress)
            outcome = self._accept_level(problem, best, n, results)
            if isinstance(outcome, str):
                return problem, best, levels, outcome
            levels.append((n, outcome[1]))
            problem, best = finer, outcome[0]
            if abs(best.air_height - previous) < REFINE_TOLERANCE:
                break
            previous, intervals = best.air_height, 2 * intervals
        note = (f"; refined to basis {problem.layout.curvature} with breaks at sigma/L = "
                + ", ".join(f"{b:.4g}" for b in problem.layout.unit_breaks) if levels else "")
        return problem, best, levels, note

    @staticmethod
    def _accept_level(coarser: DirectProblem, best: StartResult, n: int,
                      results: list[StartResult]) -> tuple[StartResult, StartResult] | str:
        """The best accepted result of a level and that result with the level's totals,
        or the note why the coarser level is kept."""
        accepted = [r for r in results if r.accepted]
        if not accepted:
            return (f"; no start on basis {n} was accepted ({results[0].reason}), basis "
                    f"{coarser.layout.curvature} kept")
        result = max(accepted, key=lambda r: (round(r.check_air_height, 9), -r.index))
        if result.air_height < best.air_height - REFINE_TOLERANCE:
            # The coarser optimum fitted to these knots is a start: less air means the
            # compiled ride's checks between the nodes tightened the constraints.
            return (f"; on basis {n} the best accepted optimum has less air "
                    f"({result.air_height:.6g} m; {result.reason or 'constraints tightened'}"
                    f"), basis {coarser.layout.curvature} kept")
        spent = _replace(result, iterations=sum(r.iterations for r in results),
                         evaluations=sum(r.evaluations for r in results),
                         seconds=sum(r.seconds for r in results))
        return result, spent

    def _refine_fixed_break(self, best: StartResult, progress, count: int
                            ) -> tuple[DirectProblem, StartResult, list, str]:
        """One fixed break, then finer bases.

        The first refinement puts a break (a knot where κ may jump) where the coarse
        optimum's curvature falls fastest, :func:`steepest_fall`: the optimum hands over
        there from the load limit to contact (λ from the limit to ~0), a jump that a
        smooth spline resolves only as about h^1.5. Each refinement then doubles the
        intervals on both sides. Each level starts from the coarser optimum (fitted to
        the new knots, exactly where they contain the old ones) and from REFINE_STARTS
        fresh starts; the best accepted is kept."""
        problem, levels, previous = self, [], best.air_height
        for _ in range(count):
            layout = problem.layout
            if layout.break_at is None:
                n, break_at = DEGREE + 2 * (layout.curvature - DEGREE), steepest_fall(
                    problem.design(best.z))
                n = max(n, 2 * DEGREE + 2)
            else:
                n, break_at = 2 * DEGREE + 2 * (layout.curvature - 2 * DEGREE), layout.break_at
            if n > MAX_BASIS:
                break
            ell, c, b = problem.layout.unpack(np.asarray(best.z))
            z0 = Layout(n, layout.pump_degree, break_at).pack(
                ell, refined_coefficients(c, n, layout.break_at, break_at), b)
            finer, results = problem._refine_level(
                n, 0, break_at, z0, f"from basis {problem.layout.curvature}", progress)
            outcome = self._accept_level(problem, best, n, results)
            if isinstance(outcome, str):
                return problem, best, levels, outcome
            levels.append((n, outcome[1]))
            problem, best = finer, outcome[0]
            result = best
            if abs(result.air_height - previous) < REFINE_TOLERANCE:
                break
            previous = result.air_height
        note = (f"; refined to basis {problem.layout.curvature}" if levels else "")
        return problem, best, levels, note

    def fine_model(self) -> ArcLengthRide:
        """The inner model on 8 times as many panels (to look between the nodes)."""
        if self._fine is None:
            m = self.model
            self._fine = ArcLengthRide(self.layout, m.pumping, self.h_start, v0=self.v0,
                                       g=self.g, height=self.height, snow=m.snow,
                                       panels=8 * PANELS)
        return self._fine

    def _judge(self, result: StartResult, progress) -> StartResult:
        """Accept a start if SLSQP converged, it is feasible, and the compiled ride agrees.

        The constraints hold at the quadrature nodes; the compiled ride locates the peak
        load and any loss of contact between them. If it finds either, the load limit
        (by the overshoot) or the contact margin (to cover the dip found on a finer grid)
        is tightened and the start polished again, up to 4 times.
        """
        o = self.options
        if not result.success:
            return _replace(result, reason=f"SLSQP: {result.message}")
        if result.violation > FEASIBILITY_TOLERANCE:
            return _replace(result, reason=f"infeasible: {result.worst} "
                                           f"(violation {result.violation:.3g})")
        load_scale, contact = 1.0, CONTACT_MARGIN
        for attempt in range(5):
            try:
                summary = self.check(self.design(result.z))
            except (InputError, SolverError) as exc:
                return _replace(result, reason=f"compiled ride failed: {exc}")
            load_ok = summary.max_normal_load_g <= o.max_load * (1 + 1e-9)
            if summary.outcome == "lip" and load_ok:
                break
            if summary.outcome not in ("lip", "left-ramp") or attempt == 4:
                return _replace(result, check_outcome=summary.outcome,
                                reason=f"the compiled ride ended with {summary.outcome}, "
                                       f"peak {summary.max_normal_load_g:.6g} g")
            if summary.outcome == "left-ramp":
                fine = self.fine_model().evaluate(np.asarray(result.z)[None, :])
                load = fine["load"].ravel()
                weight = np.cos(fine["theta"]).ravel() + np.abs(fine["h_sigma"]).ravel()
                i = int(np.argmin(load))
                if load[i] >= 0 or weight[i] <= 0:
                    return _replace(result, check_outcome=summary.outcome,
                                    reason="the compiled ride leaves the ramp where the inner "
                                           "model keeps contact")
                contact = max(2 * contact, contact + 1.5 * float(-load[i]) / weight[i])
            if not load_ok:
                load_scale *= o.max_load / summary.max_normal_load_g * (1 - 1e-7)
            polished = self.solve_start(result.index, result.kind, np.array(result.z), None,
                                        load_scale=load_scale, contact_margin=contact)
            if not polished.success or polished.violation > FEASIBILITY_TOLERANCE:
                return _replace(result, reason="polishing under the located peak or loss of "
                                               f"contact failed: {polished.message}")
            result = _replace(polished, iterations=result.iterations + polished.iterations,
                              evaluations=result.evaluations + polished.evaluations,
                              seconds=result.seconds + polished.seconds)
        agree = abs(summary.air_height - result.air_height) <= self.agreement * max(
            1.0, result.air_height)
        if not agree:
            return _replace(result, check_outcome=summary.outcome,
                            check_air_height=summary.air_height,
                            check_load=summary.max_normal_load_g,
                            reason=f"the compiled ride disagrees: air {summary.air_height:.9g} "
                                   f"m vs {result.air_height:.9g} m")
        return _replace(result, check_outcome=summary.outcome,
                        check_air_height=summary.air_height,
                        check_load=summary.max_normal_load_g, accepted=True)


def inner_model_snow(snow: Snow, mass: float) -> SnowParameters:
    """The inner model's real snow, or an :class:`InputError` for what it cannot take.

    The arc-length form has no speed along the pipe: a start speed along it is refused.
    On the incline the cross-section has g cos β; the rider gains speed along the pipe
    from rest (z'' = g sin β − ...), which friction and drag couple back into the
    cross-section and the arc-length form leaves out (see :func:`inner_model_agreement`);
    without friction and drag the cross-section decouples exactly."""
    if snow.axial_speed != 0:
        raise InputError(f"the direct method rides across the pipe only: the speed along it "
                         f"at the start must be 0, got {snow.axial_speed:g} m/s (a scenario's "
                         "[rider].axial_speed)",
                         parameter="axial_speed")
    return SnowParameters.of(snow, mass)


#: How closely the compiled ride's air height must agree with the inner model's
#: (relative, of at least 1 m): where the arc-length form is the model ridden, to
#: rounding and quadrature; on an incline with friction or drag, where it leaves out the
#: speed along the pipe that the ride gains, to 0.1 %.
EXACT_AGREEMENT = 1e-6
INCLINE_AGREEMENT = 1e-3


def inner_model_agreement(snow: Snow) -> float:
    """:data:`EXACT_AGREEMENT`, or :data:`INCLINE_AGREEMENT` on an incline with friction
    or drag (the inner model without the speed along the pipe is an approximation)."""
    coupled = snow.incline != 0 and (snow.friction != 0 or snow.drag_area != 0)
    return INCLINE_AGREEMENT if coupled else EXACT_AGREEMENT


def refined_coefficients(c: np.ndarray, n: int, break_from: float | None = None,
                         break_to: float | None = None) -> np.ndarray:
    """The coefficients on n quintic B-splines (break at ``break_to``) of the spline with
    coefficients c (break at ``break_from``): exact when the new knots contain the old
    ones, else the least-squares fit at many points."""
    s = np.linspace(0.0, 1.0, 8 * n + 1)
    coarse = _basis_matrices(len(c), s, break_from)[0] @ np.asarray(c, dtype=float)
    fine = _basis_matrices(n, s, break_to)[0]
    return np.linalg.lstsq(fine, coarse, rcond=None)[0]


def arc_breaks(problem: DirectProblem, z: np.ndarray | tuple[float, ...],
               most: int) -> tuple[float, ...]:
    """Where (σ/L, increasing) the arcs of the optimum z meet: at most ``most`` breaks.

    On the inner model 8 times finer (:meth:`DirectProblem.fine_model`) every node is
    classed as straight (κ ≤ 1 % of its largest), at the load limit (within 1 %), at
    contact (λ ≤ 0.05 g) or free; runs of one class at least 0.005 L long are arcs. Between
    two arcs of different classes, ending at a and beginning at b, the break is where a
    jump from κ(a) to κ(b) turns the ramp by as much as the optimum turns over [a, b];
    where the arcs touch (a break already there) it stays. Beyond ``most`` the smallest
    jumps are dropped; with no two arcs, the steepest fall of κ."""
    ride = problem.fine_model().evaluate(np.asarray(z, dtype=float)[None])
    length = float(ride["length"][0])
    s, kappa, load, theta = ((ride[k][0] / (length if k == "sigma" else 1)).ravel()
                             for k in ("sigma", "kappa", "load", "theta"))
    limit = problem.options.max_load
    kinds = np.select([kappa <= ARC_TOLERANCE * kappa.max(),
                       load >= limit * (1 - ARC_TOLERANCE), load <= CONTACT_ARC],
                      [1, 2, 3], 0)
    change = np.flatnonzero(np.diff(kinds)) + 1
    starts, ends = np.concatenate([[0], change]), np.concatenate([change - 1, [len(s) - 1]])
    arcs = [(kinds[i], i, j) for i, j in zip(starts, ends, strict=True)
            if kinds[i] and s[j] - s[i] >= 0.005]
    found = []
    for (kind_a, _, a), (kind_b, b, _) in zip(arcs[:-1], arcs[1:], strict=False):
        if kind_a == kind_b:
            continue
        jump = kappa[a] - kappa[b]
        turn = (theta[b] - theta[a]) / length
        at = ((turn - kappa[b] * s[b] + kappa[a] * s[a]) / jump if abs(jump) > 1e-12
              else (s[a] + s[b]) / 2)
        found.append((-abs(float(jump)), float(np.clip(at, s[a], s[b]))))
    found = sorted(found)[:most] if most else []
    chosen: list[float] = []
    for _, at in sorted(found, key=lambda item: item[1]):
        if MIN_SEGMENT <= at <= 1 - MIN_SEGMENT and all(at - c >= MIN_SEGMENT
                                                        for c in chosen):
            chosen.append(round(at, 12))
    return tuple(chosen) or (steepest_fall(problem.design(z)),)


def fitted_point(layout: Layout, design: DirectDesign, problem: DirectProblem,
                 positions: tuple[float, ...] | None = None) -> np.ndarray:
    """z on ``layout`` (free breaks at ``positions``, default where the basis has
    them) whose curvature is the least-squares fit (c ≥ 0, the lip vertical) of the
    curvature of ``design``."""
    from scipy.optimize import nnls

    unit = layout.unit_breaks
    positions = unit if positions is None else positions
    edges = np.concatenate([[0.0], unit, [1.0]])
    u = np.concatenate([np.linspace(a, b, 12 * layout.curvature)[1:-1]
                        for a, b in zip(edges[:-1], edges[1:], strict=True)])
    phi, segment = segment_map(unit, np.asarray(positions), u)
    slope = (np.diff(np.concatenate([[0.0], positions, [1.0]])) / np.diff(edges))[segment]
    values, _, _, omega = _basis_matrices(layout.curvature, u, unit or None)
    target = design.kappa_spline()(phi * design.length) * design.length / (math.pi / 2)
    c = nnls(values / slope[:, None], target)[0]
    c = c / (omega @ c)
    free = np.asarray(positions) if layout.free_breaks else None
    return layout.pack(design.length / problem.height, c, None, free)


def steepest_fall(design: DirectDesign) -> float:
    """Where (σ/L) the curvature of ``design`` falls fastest: where the optimum hands over
    from the load limit to contact, and a finer basis gets its break."""
    s = np.linspace(0.05, 0.95, 1801)
    slope = design.kappa_spline()(s * design.length, nu=1)
    return float(s[int(np.argmin(slope))])


def discretisation_error(air: tuple[float, ...]) -> float:
    """Estimated distance of the last air height to the limit of the refinement (m).

    With three levels (intervals halved each time) and a contracting sequence of
    differences d₁, d₂ (ratio r = d₂/d₁ in (0, 1)), Richardson's geometric tail
    |d₂| r/(1 − r); otherwise the last difference |d₂|, and NaN for a single level.
    """
    if len(air) < 2:
        return math.nan
    last = abs(air[-1] - air[-2])
    if len(air) < 3:
        return last
    d1, d2 = air[-2] - air[-3], air[-1] - air[-2]
    ratio = d2 / d1 if d1 != 0 else math.inf
    if 0 < ratio < 1:
        return max(last * ratio / (1 - ratio), 0.0)
    return last


def _replace(result: StartResult, **changes: Any) -> StartResult:
    import dataclasses

    return dataclasses.replace(result, **changes)


def _failure(results: list[StartResult]) -> str:
    finite = [r for r in results if math.isfinite(r.violation)]
    least = min(finite, key=lambda r: r.violation) if finite else None
    lines = [f"no start of {len(results)} converged to a feasible ramp"]
    if least is not None:
        lines.append(f"The least infeasible (start {least.index + 1}/{len(results)}, "
                     f"{least.kind}) ends after "
                     f"{least.iterations} iterations (SLSQP: {least.message}) still breaking "
                     f"{least.worst}")
    reasons = sorted({r.reason for r in results if r.reason and least is not None
                      and r.index != least.index})
    if reasons:
        lines.append("Other starts: " + "; ".join(reasons[:3]))
    return ". ".join(lines)


__all__ = ["ArcLengthRide", "DirectDesign", "DirectOptions", "DirectProblem", "DirectSolution",
           "Layout", "Progress", "PumpBounds", "SnowParameters", "StartResult",
           "bernstein_monomials", "inner_model_agreement", "inner_model_snow", "knots"]
