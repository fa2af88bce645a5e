"""Ramps: the path of the rider's feet, as objects evaluated in compiled code.

Every ramp is a regular plane curve φ(u), u ∈ [u_start, u_end], with the rider's feet
starting at φ(u_start) moving towards increasing u; the lip is the end φ(u_end). A ramp
gives, at any u, the feet position (x, y), the tangent angle θ, the signed curvature κ
(positive when the ramp turns left, physics.md §1), dκ/dσ and the metric |dφ/du|. All
of it is evaluated by ``hp_ramp_eval`` (``halfpipe_cli/native/csrc/ride.c``) from exact
derivatives -- analytic, spline or SymPy ones, never finite differences of samples.

Kinds
-----
:class:`QuarterPipe`
    Flat → circular transition up to vertical → vertical extension; feet start at
    (0, 0) heading +x. Curvature jumps at the junctions are *junctions* (the ride stops
    and restarts there, see :mod:`halfpipe_cli.forward.ride`), unless ``blend`` > 0 replaces each
    jump by a C³ smoothstep of the curvature over that length.
:class:`CurvatureRamp`
    A ramp given by its curvature κ(σ) as a piecewise polynomial in arc length; θ, x
    and y are integrated once, exactly up to rounding, as power series per piece.
:class:`SplineRamp`
    A quintic (C⁴) parametric spline through or near surveyed points (scipy), e.g.
    read from a CSV file.
:class:`CurveRamp`
    A parametric curve ``x(u), y(u)`` typed as two formulas; derivatives by SymPy,
    compiled to C and cached like a pumping law.
"""

from __future__ import annotations

import abc
import hashlib
import math
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from halfpipe_cli.errors import InputError, Parameter, about
from halfpipe_cli.native.build import load_model
from halfpipe_cli.report.io import csv_rows

#: Degree of the θ, x, y polynomials of each arc-length piece. Pieces are split until
#: the truncated power series of x and y is exact to ~1e-16 relative.
ARC_DEGREE = 17
#: Relative size of the dropped tail of the x, y power series of a piece.
ARC_TAIL_TOLERANCE = 1e-17
#: Points per piece (and in all for function ramps) where ramps are checked.
CHECK_POINTS_PER_PIECE = 48
CHECK_POINTS_FUNCTION = 4001
#: A quarter pipe's flat, vert and blend, if not 0, are at least this fraction of its radius
#: (shorter ones are lost in the rounding of the arc-length breaks).
MIN_RELATIVE_LENGTH = 1e-9
#: rad: a curve's tangent turning by more than this at a point is a corner.
CORNER_TOLERANCE = 1e-6


@dataclass(frozen=True)
class RampPoints:
    """The ramp at a set of parameters (arrays of equal shape).

    Attributes are the feet position ``x``, ``y`` (m), tangent angle ``theta`` (rad),
    signed curvature ``kappa`` (1/m), ``kappa_s`` = dκ/dσ (1/m²) and ``metric`` |dφ/du|.
    """

    u: np.ndarray
    x: np.ndarray
    y: np.ndarray
    theta: np.ndarray
    kappa: np.ndarray
    kappa_s: np.ndarray
    metric: np.ndarray


class NativeRamp:
    """An ``hp_ramp`` struct in the main native module, with the buffers it points to."""

    def __init__(self, kind: int, *, breaks: np.ndarray | None = None,
                 coef: np.ndarray | None = None, degree: int = 0,
                 junction_piece: Sequence[int] = (), curve=None, curve_module=None,
                 u_start: float = 0.0, u_end: float = 1.0, segment_steps: int = 0) -> None:
        model = load_model()
        ffi = model.ffi
        self.ffi, self.lib = ffi, model.lib
        self.struct = ffi.new("hp_ramp *")
        self._keep: list[Any] = []
        s = self.struct
        s.kind = kind
        s.u_start, s.u_end = float(u_start), float(u_end)
        s.segment_steps = int(segment_steps)
        if breaks is not None:
            breaks = np.ascontiguousarray(breaks, dtype=float)
            coef = np.ascontiguousarray(coef, dtype=float).ravel()
            s.npieces = len(breaks) - 1
            s.degree = degree
            s.breaks = self._buffer("double[]", breaks)
            s.coef = self._buffer("double[]", coef)
        pieces = np.ascontiguousarray(np.asarray(junction_piece, dtype=np.int32))
        s.njunctions = len(pieces)
        if len(pieces):
            s.junction_piece = self._buffer("int[]", pieces)
        if curve is not None:
            address = int(curve_module.ffi.cast("uintptr_t", curve))
            s.curve = ffi.cast("hp_point_fn", address)
            self._keep.append(curve_module)

    def _buffer(self, ctype: str, array: np.ndarray):
        self._keep.append(array)
        pointer = self.ffi.from_buffer(ctype, array)
        self._keep.append(pointer)
        return pointer

    def evaluate(self, u: np.ndarray, segment: int = -1) -> np.ndarray:
        """``(n, 6)`` values x, y, θ, κ, κ_σ, metric at parameters ``u``."""
        values = np.ascontiguousarray(np.atleast_1d(u), dtype=float)
        out = np.empty((values.size, 6))
        status = self.lib.hp_ramp_eval_batch(self.struct, segment, values.size,
                                             self.ffi.from_buffer("double[]", values),
                                             self.ffi.from_buffer("double[]", out))
        if status != 0:
            raise InputError(f"the ramp cannot be evaluated on segment {segment}")
        return out


class Ramp(abc.ABC):
    """A feet path. Subclasses build their :class:`NativeRamp` in :meth:`_build_native`."""

    kind: str = "ramp"

    @property
    @abc.abstractmethod
    def u_start(self) -> float:
        """Parameter of the start of the ramp."""

    @property
    @abc.abstractmethod
    def u_end(self) -> float:
        """Parameter of the lip (the end of the ramp)."""

    @property
    def junctions(self) -> tuple[float, ...]:
        """Parameters where the curvature or its derivative jumps (the ride restarts there)."""
        return ()

    @abc.abstractmethod
    def _build_native(self) -> NativeRamp: ...

    @abc.abstractmethod
    def to_dict(self) -> dict[str, Any]:
        """The parameters that define the ramp (for results)."""

    def native(self) -> NativeRamp:
        """The compiled ramp (built once per object)."""
        cached = self.__dict__.get("_native_cache")
        if cached is None:
            cached = self._build_native()
            object.__setattr__(self, "_native_cache", cached)
        return cached

    @property
    def segments(self) -> int:
        return len(self.junctions) + 1

    def segment_bounds(self, segment: int) -> tuple[float, float]:
        """Parameter range of a segment (between junctions)."""
        edges = (self.u_start, *self.junctions, self.u_end)
        return edges[segment], edges[segment + 1]

    def evaluate(self, u: np.ndarray | float, segment: int = -1) -> RampPoints:
        """The ramp at parameters ``u`` (``segment`` -1: the piece containing each u)."""
        values = np.atleast_1d(np.asarray(u, dtype=float))
        out = self.native().evaluate(values, segment)
        return RampPoints(values, *out.T)

    def check_grid(self, segment: int) -> np.ndarray:
        """Parameters of a segment where the ramp is checked (pieces and their ends)."""
        lo, hi = self.segment_bounds(segment)
        return np.linspace(lo, hi, CHECK_POINTS_FUNCTION)

    def check_grid_all(self) -> np.ndarray:
        """The check grids of all segments, merged."""
        return np.unique(np.concatenate([self.check_grid(k) for k in range(self.segments)]))

    def arc_length(self, u: np.ndarray | float) -> np.ndarray:
        """Feet arc length σ from the start of the ramp at parameters ``u``."""
        values = np.atleast_1d(np.asarray(u, dtype=float))
        return _arc_length_by_quadrature(self, values)

    @property
    def length(self) -> float:
        """Total arc length (m)."""
        return float(self.arc_length(self.u_end)[0])

    def default_origin(self) -> tuple[float, float] | None:
        """The paper model's default torque origin (the transition circle's centre)."""
        return None

    def lip(self) -> RampPoints:
        """The ramp at its end (evaluated once per ramp; its arrays are read-only)."""
        cached = self.__dict__.get("_lip_cache")
        if cached is None:
            cached = self.evaluate(self.u_end, self.segments - 1)
            for name in ("u", "x", "y", "theta", "kappa", "kappa_s", "metric"):
                getattr(cached, name).flags.writeable = False
            object.__setattr__(self, "_lip_cache", cached)
        return cached


def _arc_length_by_quadrature(ramp: Ramp, u: np.ndarray) -> np.ndarray:
    """σ(u) by composite Gauss–Legendre quadrature of the metric: σ at the knots of the
    ramp's check grid (computed once per ramp), plus the quadrature from the knot below
    each u (a per-call quadrature over the whole ramp made the checks of a spline, one
    segment a piece, quadratic in its number of points)."""
    table = ramp.__dict__.get("_arc_length_table")
    if table is None:
        knots = np.unique(ramp.check_grid_all())
        table = (knots, np.concatenate([[0.0], np.cumsum(
            _gauss_legendre(ramp, knots[:-1], knots[1:]))]))
        object.__setattr__(ramp, "_arc_length_table", table)
    knots, cumulative = table
    below = np.clip(np.searchsorted(knots, u, side="right") - 1, 0, len(knots) - 1)
    return cumulative[below] + _gauss_legendre(ramp, knots[below], u)


def _gauss_legendre(ramp: Ramp, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """∫_a^b |dφ/du| du for each pair, by 12-point Gauss–Legendre (0 where a = b)."""
    nodes, weights = np.polynomial.legendre.leggauss(12)
    mid, half = (a + b) / 2, (b - a) / 2
    points = (mid[:, None] + half[:, None] * nodes[None, :]).ravel()
    metric = ramp.evaluate(points).metric.reshape(len(a), -1)
    return half * (metric @ weights)


@dataclass(frozen=True)
class Jump:
    """A point of a ramp segment where a quantity q jumps instead of changing smoothly.

    ``u`` and ``s``: where (curve parameter, feet arc length); ``x``, ``y``: the feet;
    ``before``, ``after``: q on either side; ``size``: the jump (for an angle, wrapped to
    (-π, π]).
    """

    u: float
    s: float
    x: float
    y: float
    before: float
    after: float
    size: float


#: Each suspect interval is cut into this many pieces per refinement level.
_JUMP_SPLIT = 8
#: Refinement levels: 8^18 shrinks any interval to rounding, where only jumps remain.
_JUMP_LEVELS = 18
#: Suspect intervals kept per level (the largest mismatches).
_JUMP_KEEP = 256
_GAUSS_NODES, _GAUSS_WEIGHTS = np.polynomial.legendre.leggauss(8)


def find_jumps(ramp: Ramp, segment: int,
               quantity: Callable[[RampPoints, np.ndarray], tuple[np.ndarray, np.ndarray]],
               tolerance: float, *, angle: bool = False, limit: int = 8) -> list[Jump]:
    """Where ``quantity(points, s) -> (q, dq/dσ)`` jumps on a segment.

    On each interval of the segment's check grid the change of q is compared with the
    trapezoid integral of dq/dσ. Intervals where they differ by more than ``tolerance``
    are cut into pieces and compared again, level by level: a smooth but sharp feature
    is resolved on the way (the trapezoid error falls 512-fold a level), a jump keeps its
    size down to rounding (abs, min, max, an atan2 branch cut). At most ``limit`` jumps,
    the first along the ramp.
    """
    def difference(after: np.ndarray, before: np.ndarray) -> np.ndarray:
        change = after - before
        return (change + np.pi) % (2 * np.pi) - np.pi if angle else change

    def sample(u: np.ndarray, s: np.ndarray) -> tuple[RampPoints, np.ndarray, np.ndarray]:
        points = ramp.evaluate(u, segment)
        value, derivative = quantity(points, s)
        return points, value, derivative * points.metric  # dq/du

    def arcs(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """σ(b) − σ(a) for arrays of parameter intervals, by 8-point Gauss–Legendre."""
        nodes = 0.5 * (a + b)[..., None] + 0.5 * (b - a)[..., None] * _GAUSS_NODES
        metric = ramp.evaluate(nodes.ravel(), segment).metric.reshape(nodes.shape)
        return 0.5 * (b - a) * (metric @ _GAUSS_WEIGHTS)

    def mismatch(u: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per interval of each row of (u, s): the change of q minus its trapezoid."""
        _, value, rate = sample(u.ravel(), s.ravel())
        value, rate = value.reshape(u.shape), rate.reshape(u.shape)
        change = difference(value[..., 1:], value[..., :-1])
        return change - 0.5 * (rate[..., 1:] + rate[..., :-1]) * np.diff(u, axis=-1), value

    u = ramp.check_grid(segment)
    s = ramp.arc_length(u)
    error, _ = mismatch(u, s)
    suspect = np.abs(error) > tolerance  # NaN: left to the other checks
    a, b, s_a = u[:-1][suspect], u[1:][suspect], s[:-1][suspect]
    found: list[tuple[float, float]] = []  # (u, σ) of each jump
    fractions = np.linspace(0.0, 1.0, _JUMP_SPLIT + 1)
    for _ in range(_JUMP_LEVELS):
        if not a.size:
            break
        cuts = a[:, None] + (b - a)[:, None] * fractions
        cuts[:, -1] = b
        pieces = arcs(cuts[:, :-1], cuts[:, 1:])
        s_cuts = s_a[:, None] + np.concatenate([np.zeros((len(a), 1)),
                                                np.cumsum(pieces, axis=1)], axis=1)
        error, _ = mismatch(cuts, s_cuts)
        rows, columns = np.nonzero(np.abs(error) > tolerance)
        width = cuts[rows, columns + 1] - cuts[rows, columns]
        scale = np.maximum(np.abs(cuts[rows, columns]), np.abs(cuts[rows, columns + 1]))
        done = width <= 64 * np.spacing(np.maximum(scale, 1.0))
        found += [(0.5 * (cuts[r, c] + cuts[r, c + 1]), 0.5 * (s_cuts[r, c] + s_cuts[r, c + 1]))
                  for r, c in zip(rows[done], columns[done])]
        rows, columns = rows[~done], columns[~done]
        if rows.size > _JUMP_KEEP:
            keep = np.sort(np.argsort(-np.abs(error[rows, columns]))[:_JUMP_KEEP])
            rows, columns = rows[keep], columns[keep]
        a, b = cuts[rows, columns], cuts[rows, columns + 1]
        s_a = s_cuts[rows, columns]
    merged: list[tuple[float, float]] = []
    for c, s_c in sorted(found):  # a jump on a cut is approached from both sides
        if not merged or c - merged[-1][0] > 1e-9 * max(abs(c), 1.0):
            merged.append((c, s_c))
    jumps: list[Jump] = []
    for c, s_c in merged[:limit]:
        # q a little way off the jump: at the jump itself a formula may give the mean of
        # its two sides (SymPy's Heaviside(0) = 1/2 in the derivative of min and max).
        offset = 1e-9 * max(abs(c), float(u[-1] - u[0]), 1.0)
        sides = np.array([c - offset, c + offset])
        _, value, _ = sample(sides, s_c + arcs(np.array([c, c]), sides))
        at = ramp.evaluate(np.array([c]), segment)
        jumps.append(Jump(float(c), float(s_c), float(at.x[0]), float(at.y[0]),
                          float(value[0]), float(value[1]),
                          float(difference(value[1:], value[:1])[0])))
    return jumps


# --- arc-length ramps -----------------------------------------------------------------


def _exp_series(g: np.ndarray, count: int) -> np.ndarray:
    """Coefficients f_0..f_{count-1} of exp(i g(t)) for a real series g with g_0 = 0.

    From f' = i g' f: f_n = (i/n) Σ_{k=1..n} k g_k f_{n−k}.
    """
    f = np.zeros(count, dtype=complex)
    f[0] = 1.0
    weighted = np.arange(len(g)) * g
    for n in range(1, count):
        top = min(n, len(g) - 1)
        if top < 1:
            break
        ks = np.arange(1, top + 1)
        f[n] = 1j / n * np.dot(weighted[ks], f[n - ks])
    return f


def _shift(coefficients: np.ndarray, a: float) -> np.ndarray:
    """Ascending coefficients of p(t + a) for p with ascending ``coefficients``: Horner's
    scheme on polynomials, r <- r (t + a) + c_k (numpy's ``p(Polynomial([a, 1]))``, the
    same operations, without its objects)."""
    c = np.asarray(coefficients, dtype=float)
    out = np.zeros(len(c))
    out[0] = c[-1]
    for k in range(len(c) - 2, -1, -1):
        out[1:] = out[1:] * a + out[:-1]
        out[0] = out[0] * a + c[k]
    return out


def _horner(c: np.ndarray, t: float) -> float:
    value = 0.0
    for coefficient in c[::-1]:
        value = value * t + coefficient
    return value


def integrate_curvature(breaks: np.ndarray, kappa: Sequence[np.ndarray], theta0: float,
                        start: tuple[float, float]) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """θ, x, y polynomials of a ramp with piecewise polynomial curvature.

    Parameters
    ----------
    breaks
        Increasing arc lengths σ_0 < … < σ_n of the curvature pieces.
    kappa
        For each piece, ascending coefficients of κ in the local ``t = σ − σ_i``.
    theta0, start
        Tangent angle (rad) and feet position (m) at σ_0.

    Returns
    -------
    breaks_out, coef, first_piece
        Sub-piece breaks, coefficients ``(pieces, 3, ARC_DEGREE + 1)`` (θ, x, y in
        ascending powers of the local variable) and, per curvature piece, the index of
        its first sub-piece.
    """
    size = ARC_DEGREE + 1
    out_breaks = [float(breaks[0])]
    out_coef: list[np.ndarray] = []
    first_piece: list[int] = []
    theta_start, x_start, y_start = float(theta0), float(start[0]), float(start[1])
    for index, k_coef in enumerate(kappa):
        k_coef = np.trim_zeros(np.asarray(k_coef, dtype=float), "b")
        if len(k_coef) + 1 > size:
            raise InputError(f"curvature piece {index}: degree {len(k_coef) - 1} is above "
                             f"the largest supported, {size - 2}")
        first_piece.append(len(out_coef))
        theta_local = np.zeros(size)
        theta_local[0] = theta_start
        for j, c in enumerate(k_coef):
            theta_local[j + 1] = c / (j + 1)
        lo, hi = float(breaks[index]), float(breaks[index + 1])
        todo = [(0.0, hi - lo)]
        while todo:
            a, b = todo.pop(0)
            length = b - a
            theta_sub = _shift(theta_local, a) if a else theta_local.copy()
            series = _exp_series(np.concatenate([[0.0], theta_sub[1:]]), size + 4)
            powers = length ** np.arange(1, size + 5) / np.arange(1, size + 5)
            tail = np.sum(np.abs(series[size - 1:]) * powers[size - 1:])
            if tail > ARC_TAIL_TOLERANCE * max(length, 1e-300) and length > 1e-9 * (hi - lo):
                middle = a + length / 2
                todo[:0] = [(a, middle), (middle, b)]
                continue
            rotation = complex(math.cos(theta_sub[0]), math.sin(theta_sub[0]))
            position = np.zeros(size, dtype=complex)
            position[1:] = rotation * series[: size - 1] / np.arange(1, size)
            x_poly = position.real.copy()
            y_poly = position.imag.copy()
            x_poly[0], y_poly[0] = x_start, y_start
            out_coef.append(np.stack([theta_sub, x_poly, y_poly]))
            out_breaks.append(lo + b)
            x_start, y_start = _horner(x_poly, length), _horner(y_poly, length)
        theta_start = _horner(theta_local, hi - lo)
    out_breaks[-1] = float(breaks[-1])
    return np.array(out_breaks), np.array(out_coef), first_piece


class CurvatureRamp(Ramp):
    """A ramp given by its curvature κ(σ), a piecewise polynomial in arc length.

    Parameters
    ----------
    breaks
        Arc lengths σ_0 < σ_1 < … < σ_n (m) of the pieces; the ramp starts at σ_0 and its
        lip is at σ_n. The ramp parameter u is σ.
    coefficients
        One sequence per piece: ascending coefficients of κ in the local variable
        ``t = σ − σ_i`` (so ``[1/R]`` is an arc of radius R, ``[0]`` a straight piece).
    theta0
        Tangent angle at the start (rad; default 0, heading +x).
    start
        Feet position at the start (m; default the origin).

    Boundaries where κ or dκ/dσ jumps become junctions. See also :meth:`from_ppoly` and
    :meth:`from_samples`.
    """

    kind = "curvature"

    def __init__(self, breaks: Sequence[float], coefficients: Sequence[Sequence[float]],
                 theta0: float = 0.0, start: tuple[float, float] = (0.0, 0.0)) -> None:
        breaks_array = np.asarray(breaks, dtype=float)
        if breaks_array.ndim != 1 or len(breaks_array) < 2:
            raise InputError("a curvature ramp needs at least two breaks")
        if not np.all(np.isfinite(breaks_array)) or not np.all(np.diff(breaks_array) > 0):
            raise InputError("the breaks of a curvature ramp must be finite and increasing")
        if len(coefficients) != len(breaks_array) - 1:
            raise InputError(f"a curvature ramp with {len(breaks_array)} breaks needs "
                             f"{len(breaks_array) - 1} coefficient sequences, got "
                             f"{len(coefficients)}")
        pieces = [np.atleast_1d(np.asarray(c, dtype=float)) for c in coefficients]
        if not all(np.all(np.isfinite(c)) and c.ndim == 1 and c.size for c in pieces):
            raise InputError("curvature coefficients must be non-empty finite sequences")
        if not (math.isfinite(theta0) and all(math.isfinite(v) for v in start)):
            raise InputError("theta0 and start must be finite")
        self.breaks = breaks_array
        self.coefficients = tuple(pieces)
        self.theta0 = float(theta0)
        self.start = (float(start[0]), float(start[1]))
        self._sub_breaks, self._coef, self._first = integrate_curvature(
            breaks_array, pieces, self.theta0, self.start)
        self._junctions = self._find_junctions()

    @classmethod
    def from_ppoly(cls, ppoly, theta0: float = 0.0,
                   start: tuple[float, float] = (0.0, 0.0)) -> CurvatureRamp:
        """From a :class:`scipy.interpolate.PPoly` of κ(σ) (its descending coefficients)."""
        coefficients = [ppoly.c[::-1, i] for i in range(ppoly.c.shape[1])]
        return cls(ppoly.x, coefficients, theta0, start)

    @classmethod
    def from_samples(cls, sigma: Sequence[float], kappa: Sequence[float], theta0: float = 0.0,
                     start: tuple[float, float] = (0.0, 0.0), degree: int = 5) -> CurvatureRamp:
        """Interpolate curvature samples κ(σ_i) by a spline of ``degree`` (C^{degree−1})."""
        from scipy.interpolate import PPoly, make_interp_spline

        sigma_array = np.asarray(sigma, dtype=float)
        if len(sigma_array) < degree + 1:
            raise InputError(f"need at least {degree + 1} curvature samples, got "
                             f"{len(sigma_array)}")
        spline = make_interp_spline(sigma_array, np.asarray(kappa, dtype=float), k=degree)
        ppoly = PPoly.from_spline(spline)
        keep = np.diff(ppoly.x) > 0
        pieces = [ppoly.c[::-1, i] for i in np.flatnonzero(keep)]
        breaks = np.concatenate([ppoly.x[:-1][keep], [ppoly.x[1:][keep][-1]]])
        return cls(breaks, pieces, theta0, start)

    @property
    def u_start(self) -> float:
        return float(self.breaks[0])

    @property
    def u_end(self) -> float:
        return float(self.breaks[-1])

    def _find_junctions(self) -> tuple[int, ...]:
        """Indices i (1..n-1) of breaks where κ or one of its first four derivatives jumps.

        The ride restarts at each: with the jump rule where κ itself jumps, and with an
        unchanged state where only a derivative does (an explicit Runge–Kutta step across
        a jump in a low derivative of the right-hand side is not error-controlled).
        """
        found = []
        scale = max(max(float(np.max(np.abs(c))) for c in self.coefficients), 1e-300)
        for i in range(1, len(self.breaks) - 1):
            left = np.polynomial.Polynomial(self.coefficients[i - 1])
            right = np.polynomial.Polynomial(self.coefficients[i])
            length = self.breaks[i] - self.breaks[i - 1]
            local = min(length, self.breaks[i + 1] - self.breaks[i])
            for order in range(5):
                jump = abs(left.deriv(order)(length) - right.deriv(order)(0.0)) if order \
                    else abs(left(length) - right(0.0))
                size = jump * local**order / math.factorial(order)
                if size > (1e-12 if order == 0 else 1e-9) * scale * max(local, 1.0) ** order:
                    found.append(i)
                    break
        return tuple(found)

    @property
    def junctions(self) -> tuple[float, ...]:
        return tuple(float(self.breaks[i]) for i in self._junctions)

    def _build_native(self) -> NativeRamp:
        model = load_model()
        return NativeRamp(model.lib.HP_RAMP_ARC_LENGTH, breaks=self._sub_breaks,
                          coef=self._coef, degree=ARC_DEGREE,
                          junction_piece=[self._first[i] for i in self._junctions],
                          u_start=self.u_start, u_end=self.u_end)

    def check_grid(self, segment: int) -> np.ndarray:
        lo, hi = self.segment_bounds(segment)
        inside = self._sub_breaks[(self._sub_breaks >= lo) & (self._sub_breaks <= hi)]
        edges = np.unique(np.concatenate([[lo, hi], inside]))
        grid = [np.linspace(a, b, CHECK_POINTS_PER_PIECE, endpoint=False)
                for a, b in zip(edges[:-1], edges[1:])]
        return np.concatenate([*grid, [hi]])

    def arc_length(self, u: np.ndarray | float) -> np.ndarray:
        return np.atleast_1d(np.asarray(u, dtype=float)) - self.u_start

    def curvature(self, sigma: np.ndarray | float) -> np.ndarray:
        """κ at arc lengths σ (the defining polynomials, for checks)."""
        values = np.atleast_1d(np.asarray(sigma, dtype=float))
        index = np.clip(np.searchsorted(self.breaks, values, side="right") - 1, 0,
                        len(self.coefficients) - 1)
        return np.array([np.polynomial.Polynomial(self.coefficients[i])(v - self.breaks[i])
                         for i, v in zip(index, values)])

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "breaks": self.breaks.tolist(),
                "coefficients": [c.tolist() for c in self.coefficients],
                "theta0": self.theta0, "start": list(self.start), "length": self.length}


def smoothstep_coefficients(length: float) -> np.ndarray:
    """Ascending coefficients in t of the C³ smoothstep ``S(t/length)`` (the emitted
    ``smoothstep7_coefficients``, derived in codegen.pumping)."""
    return load_model().function("smoothstep7_coefficients")([float(length)])


class QuarterPipe(CurvatureRamp):
    """Flat of length ``flat``, a circular arc of ``radius`` up to vertical, then ``vert``.

    The feet start at (0, 0) heading +x; the lip is the top of the vertical extension
    (or of the arc). ``blend`` > 0 replaces each curvature jump by a C³ smoothstep of κ
    over that length, centred on the junction (the total turning stays π/2; the lip
    moves by O(blend²)); with ``blend`` = 0 the jumps are junctions.

    Parameters
    ----------
    radius
        Transition radius R (m).
    flat, vert
        Lengths (m) of the flat before and of the vertical after the transition.
    blend
        Curvature blend length at each junction (m); 0 for none.
    """

    kind = "quarter-pipe"

    def __init__(self, radius: float, flat: float = 0.0, vert: float = 0.0,
                 blend: float = 0.0, name: str = "quarter-pipe") -> None:
        for label, value, positive in (("radius", radius, True), ("flat", flat, False),
                                       ("vert", vert, False), ("blend", blend, False)):
            if not (math.isfinite(value) and (value > 0 if positive else value >= 0)):
                need = "> 0" if positive else ">= 0"
                raise InputError(f"expected a finite number {need}, got {value!r}",
                                 parameter=label)
        for label, value in (("flat", flat), ("vert", vert), ("blend", blend)):
            if 0 < value < MIN_RELATIVE_LENGTH * radius:
                raise InputError(f"{value:g} m is too short to be a piece of a ramp of "
                                 f"radius {radius:g} m (less than {MIN_RELATIVE_LENGTH:g} "
                                 "of it); give 0 for none", parameter=label)
        self.radius, self.flat, self.vert, self.blend = (float(radius), float(flat),
                                                         float(vert), float(blend))
        self.kind = name
        arc = math.pi * radius / 2
        kappa = 1.0 / radius
        half = blend / 2
        junctions_present = [flat > 0, vert > 0]
        if blend > 0:
            if flat > 0 and flat < half:
                raise InputError(f"{blend:g} m is too long: half the blend must fit on the "
                                 f"flat ({flat:g} m)", parameter="blend")
            if vert > 0 and vert < half:
                raise InputError(f"{blend:g} m is too long: half the blend must fit on the "
                                 f"vert ({vert:g} m)", parameter="blend")
            if half * sum(junctions_present) > arc:
                raise InputError(f"{blend:g} m is too long: the blends do not fit on the "
                                 f"transition arc ({arc:.4g} m)", parameter="blend")
        breaks: list[float] = [0.0]
        pieces: list[np.ndarray] = []
        step = smoothstep_coefficients(blend) if blend > 0 else None

        def add(length: float, coefficients) -> None:
            if length > 0:
                breaks.append(breaks[-1] + length)
                pieces.append(np.asarray(coefficients, dtype=float))

        if flat > 0:
            if step is not None:
                add(flat - half, [0.0])
                add(blend, kappa * step)
            else:
                add(flat, [0.0])
        arc_left = arc - (half if (flat > 0 and step is not None) else 0.0) \
            - (half if (vert > 0 and step is not None) else 0.0)
        add(arc_left, [kappa])
        if vert > 0:
            if step is not None:
                falling = -kappa * step
                falling[0] += kappa
                add(blend, falling)
                add(vert - half, [0.0])
            else:
                add(vert, [0.0])
        super().__init__(breaks, pieces, 0.0, (0.0, 0.0))

    def default_origin(self) -> tuple[float, float]:
        """Centre of the constant-curvature part of the transition (exactly (flat, R)
        without blends)."""
        if self.blend == 0:
            return (self.flat, self.radius)
        index = next(i for i, c in enumerate(self.coefficients)
                     if len(np.trim_zeros(c, "b")) == 1 and c[0] > 0)
        middle = (self.breaks[index] + self.breaks[index + 1]) / 2
        point = self.evaluate(middle)
        centre = load_model().function("centre_of_curvature")(
            [point.x[0], point.y[0], point.theta[0], point.kappa[0]])
        return (float(centre[0]), float(centre[1]))

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "radius": self.radius, "flat": self.flat,
                "vert": self.vert, "blend": self.blend, "length": self.length,
                "height": float(self.lip().y[0])}


# --- parametric ramps -----------------------------------------------------------------


#: A spline ramp's pieces are crossed in at least about this many steps each
#: (``hp_ramp.segment_steps``; docs/forward.md, junctions, gives the review behind it).
SPLINE_SEGMENT_STEPS = 2


class SplineRamp(Ramp):
    """A quintic parametric spline ``x(u), y(u)`` (C⁴), e.g. through surveyed points.

    Build it with :meth:`from_points` or :meth:`from_csv`. The parameter u is the
    cumulative chord length of the points (m), so u is close to arc length.

    Every knot is a junction, as in :class:`CurvatureRamp`: the position is C⁴ there but
    the curvature only C², so dκ/dσ, which the equation of motion contains, is only C¹,
    and an explicit Runge–Kutta step across a knot is not error-controlled (a ride
    through 30 points missed its tolerance 70-fold). The ride restarts at each knot
    with its state unchanged (nothing jumps there), and crosses each piece in at least
    about :data:`SPLINE_SEGMENT_STEPS` steps: a step longer than its piece was accepted
    with an error up to 900 times the tolerance (the error estimate of DOP853 does not
    hold for steps longer than the scale on which the ramp's curvature changes).
    """

    kind = "spline"
    degree = 5

    def __init__(self, breaks: np.ndarray, coefficients: np.ndarray, *,
                 source: str = "points", smoothing: float = 0.0, points: int = 0) -> None:
        self.breaks = np.asarray(breaks, dtype=float)
        self.coefficients = np.asarray(coefficients, dtype=float)  # (pieces, 2, degree+1)
        self.source = source
        self.smoothing = float(smoothing)
        self.points = points
        self.units = "m"  # the unit of the survey file (the ramp itself is in metres)
        self.ramp_name: str | None = None  # the ramp chosen from a file of several
        #: Parameters u of the points where the curvature may jump (see from_points).
        self.curvature_breaks: tuple[float, ...] = ()

    @classmethod
    def from_points(cls, x: Sequence[float], y: Sequence[float], smoothing: float = 0.0, *,
                    source: str = "points", breaks: Sequence[int] = ()) -> SplineRamp:
        """Fit a quintic smoothing spline through the points (x_i, y_i), in ride order.

        ``smoothing`` is FITPACK's ``s``: the fit keeps Σ|residual|² ≤ s (m²); 0
        interpolates. Needs at least 6 finite, distinct points on a path that never
        turns back on itself (consecutive chords turning by less than 90°).

        ``breaks``: indices (from 0) of interior points where the curvature may jump (a
        line into an arc). The points between two breaks are fitted alone (smoothed,
        each piece with its share of ``smoothing`` by its number of points, and then all
        by least squares on the knots those fits chose), and the pieces are joined at
        each break with a common point and tangent direction: the curvature jumps there
        instead of ringing on both sides as one spline through it does. Each piece
        needs at least 6 points, its ends included.
        """
        breaks = tuple(int(i) for i in breaks)
        xs = np.asarray(x, dtype=float).ravel()
        ys = np.asarray(y, dtype=float).ravel()
        where = f"{source}: " if source != "points" else ""
        if xs.shape != ys.shape:
            raise InputError(f"{where}x and y must have the same number of points")
        if len(xs) < cls.degree + 1:
            raise InputError(f"{where}a spline ramp needs at least {cls.degree + 1} points "
                             f"(quintic spline), got {len(xs)}")
        bad = np.flatnonzero(~(np.isfinite(xs) & np.isfinite(ys)))
        if bad.size:
            i = bad[0]
            raise InputError(f"{where}point {i + 1} is not finite: ({xs[i]}, {ys[i]})")
        if not (math.isfinite(smoothing) and smoothing >= 0):
            raise InputError(f"{where}smoothing must be a finite number >= 0, got {smoothing}")
        chords = np.hypot(np.diff(xs), np.diff(ys))
        scale = max(float(np.ptp(xs)), float(np.ptp(ys)), 1e-300)
        duplicate = np.flatnonzero(chords <= 1e-9 * scale)
        if duplicate.size:
            i = duplicate[0]
            raise InputError(f"{where}points {i + 1} and {i + 2} coincide at "
                             f"({xs[i]:g}, {ys[i]:g}): remove duplicates")
        dx, dy = np.diff(xs) / chords, np.diff(ys) / chords  # unit chords: no under/overflow
        turn = dx[:-1] * dx[1:] + dy[:-1] * dy[1:]
        back = np.flatnonzero(turn <= 0)
        if back.size:
            i = back[0] + 1
            raise InputError(f"{where}the path doubles back at point {i + 1} "
                             f"({xs[i]:g}, {ys[i]:g}): it turns by 90 degrees or more "
                             "between neighbouring points (are the points in ride order?)")
        u = np.concatenate([[0.0], np.cumsum(chords)])
        if breaks:
            knots, coefficients = _fit_with_breaks(u, xs, ys, breaks, smoothing, where)
        else:
            knots, coefficients = _quintic_fit(u, xs, ys, smoothing, where)
        ramp = cls(knots, coefficients, source=source, smoothing=smoothing, points=len(xs))
        ramp.curvature_breaks = tuple(float(u[i]) for i in breaks)
        ramp._check_regular(where)
        return ramp

    def _curvature_breaks_s(self) -> list[float]:
        """The feet arc length (m) of each curvature break."""
        if not self.curvature_breaks:
            return []
        return self.arc_length(np.array(self.curvature_breaks)).tolist()

    @classmethod
    def from_csv(cls, path: str | Path, smoothing: float = 0.0, what: str = Parameter("path"),
                 units: str | None = None, ramp_name: str | None = None,
                 option_names: tuple[str, str] = (Parameter("units"), Parameter("ramp_name")),
                 ) -> SplineRamp:
        """Read surveyed points from a CSV file (see :func:`read_points_csv`: a header
        naming x and y, ``units`` m, cm or mm unless the header names one, ``ramp_name``
        for a file of several ramps); ``what`` names where the path came from."""
        survey = read_survey_file(path, what, units, ramp_name, option_names)
        ramp = cls.from_points(survey.x, survey.y, smoothing, source=str(path),
                               breaks=survey.breaks)
        ramp.units, ramp.ramp_name = survey.unit, ramp_name
        return ramp

    def survey_hints(self) -> list[tuple[str, str]]:
        """(code, message) for a survey that looks reversed (it ends lower than it
        starts), swapped (it starts steep and ends flat: x and y the other way round) or
        in the wrong unit (wider than :data:`SURVEY_PLAUSIBLE_EXTENT`)."""
        ends = self.evaluate(np.array([self.u_start, self.u_end]))
        y0, y1 = ends.y
        (t0, t1) = np.degrees(ends.theta)
        extent = max(float(np.ptp(self.evaluate(self.check_grid_all()).x)),
                     abs(float(y1 - y0)))
        where = f"{self.source}: " if self.source != "points" else ""
        hints = []
        if y1 < y0:
            hints.append(("survey-order", f"{where}the points start at y = {y0:.4g} m and end "
                          f"lower, at y = {y1:.4g} m: the ride starts at the first point and "
                          "the lip is the last one; if the rows run from the lip down, "
                          "reverse their order"))
        elif abs(math.sin(math.radians(t0))) > max(abs(math.sin(math.radians(t1))),
                                                    math.sqrt(0.5)):
            hints.append(("survey-order", f"{where}the points start steep (heading "
                          f"{t0:.0f} degrees) and end flatter ({t1:.0f} degrees); a ramp "
                          "starts flat and ends steep at the lip: if the file's x and y "
                          "columns are the other way round, say so in its header (y,x)"))
        if extent > SURVEY_PLAUSIBLE_EXTENT and self.units == "m":
            hints.append(("survey-units", f"{where}the ramp spans {extent:.4g} m: if the "
                          "survey is in centimetres or millimetres, say so with units='cm' or "
                          "units='mm', or in its header (x_mm,y_mm)"))
        return hints

    def _check_regular(self, where: str) -> None:
        grid = self.check_grid_all()
        points = self.evaluate(grid)
        if not np.all(np.isfinite(points.kappa)):
            raise InputError(f"{where}the fitted spline is not finite")
        typical = float(np.median(points.metric))
        low = np.flatnonzero(points.metric < 1e-3 * typical)
        if low.size:
            i = low[0]
            raise InputError(f"{where}the fitted spline has a cusp near ({points.x[i]:.4g}, "
                             f"{points.y[i]:.4g}) m: smooth the survey or increase smoothing")

    @property
    def u_start(self) -> float:
        return float(self.breaks[0])

    @property
    def u_end(self) -> float:
        return float(self.breaks[-1])

    @property
    def junctions(self) -> tuple[float, ...]:
        """The interior knots (see the class docstring)."""
        return tuple(float(b) for b in self.breaks[1:-1])

    def segment_bounds(self, segment: int) -> tuple[float, float]:
        """One piece (the base class's lookup builds the list of all junctions)."""
        return float(self.breaks[segment]), float(self.breaks[segment + 1])

    def _build_native(self) -> NativeRamp:
        model = load_model()
        return NativeRamp(model.lib.HP_RAMP_PARAMETRIC, breaks=self.breaks,
                          coef=self.coefficients, degree=self.degree,
                          junction_piece=range(1, len(self.breaks) - 1),
                          u_start=self.u_start, u_end=self.u_end,
                          segment_steps=SPLINE_SEGMENT_STEPS)

    def check_grid(self, segment: int) -> np.ndarray:
        """16 points a piece (a segment is one piece), its ends included."""
        return np.linspace(*self.segment_bounds(segment), 17)

    def check_grid_all(self) -> np.ndarray:
        edges = self.breaks
        grid = [np.linspace(a, b, 16, endpoint=False) for a, b in zip(edges[:-1], edges[1:])]
        return np.concatenate([*grid, [edges[-1]]])

    def to_dict(self) -> dict[str, Any]:
        return {"kind": "csv" if self.source != "points" else self.kind,
                "source": self.source, "points": self.points, "smoothing": self.smoothing,
                "units": self.units, "ramp_name": self.ramp_name,
                "pieces": len(self.breaks) - 1, "length": self.length,
                "steps_per_piece": SPLINE_SEGMENT_STEPS,
                "curvature_breaks": self._curvature_breaks_s()}


def _quintic_fit(u: np.ndarray, xs: np.ndarray, ys: np.ndarray, smoothing: float,
                 where: str) -> tuple[np.ndarray, np.ndarray]:
    """A quintic smoothing spline x(u), y(u) through or near the points (FITPACK's
    ``splprep``, ``s`` = ``smoothing``) as piecewise polynomials: the knots and the
    ascending coefficients ``(pieces, 2, 6)`` in the local variable u − knot."""
    from scipy.interpolate import PPoly, splprep

    try:
        tck, _ = splprep([xs, ys], u=u, k=SplineRamp.degree, s=smoothing, quiet=2)
    except (ValueError, TypeError) as exc:
        raise InputError(f"{where}the spline fit failed: {exc}") from None
    knots, (cx, cy), k = tck
    return _spline_pieces(PPoly.from_spline((knots, cx, k)), PPoly.from_spline((knots, cy, k)),
                          u[0], u[-1])


def _spline_pieces(px, py, lo: float, hi: float) -> tuple[np.ndarray, np.ndarray]:
    """The breaks and ascending coefficients ``(pieces, 2, 6)`` of the pieces of x(u),
    y(u) (scipy PPoly) of positive length in [lo, hi]."""
    keep = np.flatnonzero(np.diff(px.x) > 0)
    keep = keep[(px.x[keep] >= lo) & (px.x[keep + 1] <= hi)]
    breaks = np.concatenate([px.x[keep], [px.x[keep[-1] + 1]]])
    coefficients = np.stack([px.c[::-1, keep].T, py.c[::-1, keep].T], axis=1)
    return breaks, coefficients


def _fit_with_breaks(u: np.ndarray, xs: np.ndarray, ys: np.ndarray, breaks: tuple[int, ...],
                     smoothing: float, where: str) -> tuple[np.ndarray, np.ndarray]:
    """The spline of :meth:`SplineRamp.from_points` for a survey with curvature breaks
    (0-based point indices): each piece between them fitted alone by
    :func:`_quintic_fit` with its share of ``smoothing``; through the points, the pieces
    are joined by :func:`_join_tangent_continuous`; smoothed, by a least-squares fit on
    their knots (:func:`_least_squares_joined`)."""
    cuts = _piece_ends(breaks, len(xs), SplineRamp.degree + 1, where)
    shared = len(xs) + len(cuts) - 2  # the points of all pieces, breaks counted twice
    fits = [_quintic_fit(u[a:b + 1], xs[a:b + 1], ys[a:b + 1],
                         smoothing * (b + 1 - a) / shared, where)
            for a, b in zip(cuts[:-1], cuts[1:])]
    if smoothing == 0:
        return _join_tangent_continuous(fits)
    return _least_squares_joined(u, xs, ys, fits, where)


def _least_squares_joined(u: np.ndarray, xs: np.ndarray, ys: np.ndarray,
                          fits: list[tuple[np.ndarray, np.ndarray]],
                          where: str) -> tuple[np.ndarray, np.ndarray]:
    """The least-squares quintic spline of all the points on the knots that the pieces'
    smoothing fits chose, with a knot of multiplicity 4 at each break: C¹ there (the
    curvature may jump), C⁴ elsewhere. Smoothed alone, two pieces end at points and
    tangents as far apart as the noise, and moving them together moved them off their
    points by more than the smoothing allows."""
    from scipy.interpolate import PPoly, make_lsq_spline

    k = SplineRamp.degree
    knots = [np.full(k + 1, u[0])]
    for index, (piece_knots, _) in enumerate(fits):
        if index:
            knots.append(np.full(k - 1, piece_knots[0]))
        knots.append(piece_knots[1:-1])
    knots.append(np.full(k + 1, u[-1]))
    t = np.concatenate(knots)
    try:
        spline = make_lsq_spline(u, np.column_stack([xs, ys]), t, k)
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise InputError(f"{where}the spline fit failed: {exc}") from None
    return _spline_pieces(PPoly.from_spline((t, spline.c[:, 0], k)),
                          PPoly.from_spline((t, spline.c[:, 1], k)), u[0], u[-1])


def _piece_ends(breaks: tuple[int, ...], count: int, least: int, where: str) -> list[int]:
    """The first and last point of each piece between curvature breaks (0-based point
    indices ``breaks`` of ``count`` points); InputError for a break that is not an
    interior point, given twice, or a piece of fewer than ``least`` points."""
    for i in breaks:
        if not 0 < i < count - 1:
            raise InputError(f"{where}a curvature break at point {i + 1} of {count}: a break "
                             "must be an interior point (between two pieces of the ramp)")
    if list(breaks) != sorted(set(breaks)):
        raise InputError(f"{where}the curvature breaks must be distinct points in ride "
                         f"order, got points {', '.join(str(i + 1) for i in breaks)}")
    cuts = [0, *breaks, count - 1]
    for a, b in zip(cuts[:-1], cuts[1:]):
        if b + 1 - a < least:
            raise InputError(f"{where}the piece from point {a + 1} to point {b + 1} (between "
                             f"curvature breaks) has {b + 1 - a} points; a quintic piece "
                             f"needs at least {least}, its ends included")
    return cuts


def _end_jet(knots: np.ndarray, coefficients: np.ndarray, at_end: bool) -> np.ndarray:
    """``(3, 2)``: the point, d/du and d²/du² of a piecewise polynomial x(u), y(u) at its
    first knot or (``at_end``) its last."""
    c = coefficients[-1] if at_end else coefficients[0]  # (2, degree + 1)
    t = float(knots[-1] - knots[-2]) if at_end else 0.0
    return np.array([[np.polynomial.polynomial.polyval(
        t, np.polynomial.polynomial.polyder(row, order)) for row in c] for order in range(3)])


def _hermite_quintic(length: float, start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """``(2, 6)``: ascending coefficients in τ ∈ [0, length] of the quintic q(τ) with the
    point, first and second derivative ``start`` at τ = 0 and ``end`` at τ = length
    (each ``(3, 2)``)."""
    tau = np.polynomial.polynomial
    rows = []
    for end_at in (0.0, 1.0):  # in σ = τ/length: q(σ), q'(σ)/length, q''(σ)/length²
        for order in range(3):
            rows.append([tau.polyval(end_at, tau.polyder(np.eye(6)[k], order))
                         for k in range(6)])
    scale = length ** np.arange(3)
    rhs = np.concatenate([start * scale[:, None], end * scale[:, None]])
    unit = np.linalg.solve(np.array(rows), rhs)  # (6, 2), in σ
    return (unit / length ** np.arange(6)[:, None]).T


def _join_tangent_continuous(fits: list[tuple[np.ndarray, np.ndarray]]
                             ) -> tuple[np.ndarray, np.ndarray]:
    """One piecewise polynomial from the pieces fitted between curvature breaks.

    At each break the two sides are moved to their mean point and their mean tangent
    direction, each keeping its own parametric speed and second derivative (so its own
    curvature): each piece gets the quintic that changes its ends by that much, the
    far ends of the ramp unchanged. Fitted through the same point, the sides' tangents
    differ by the fits' error, so the quintic is as small."""
    zero = np.zeros((3, 2))
    changes = [[zero, zero.copy()] for _ in fits]  # per piece: at its start, at its end
    for left, (fit_l, fit_r) in enumerate(zip(fits[:-1], fits[1:])):
        jet_l, jet_r = _end_jet(*fit_l, at_end=True), _end_jet(*fit_r, at_end=False)
        point = 0.5 * (jet_l[0] + jet_r[0])
        speeds = np.hypot(*jet_l[1]), np.hypot(*jet_r[1])
        tangent = jet_l[1] / speeds[0] + jet_r[1] / speeds[1]
        tangent /= np.hypot(*tangent)
        changes[left][1] = np.array([point - jet_l[0], speeds[0] * tangent - jet_l[1],
                                     [0.0, 0.0]])
        changes[left + 1][0] = np.array([point - jet_r[0], speeds[1] * tangent - jet_r[1],
                                         [0.0, 0.0]])
    knots, coefficients = [], []
    for (piece_knots, piece_coefficients), (start, end) in zip(fits, changes):
        q = _hermite_quintic(float(piece_knots[-1] - piece_knots[0]), start, end)
        moved = piece_coefficients.copy()
        for i, knot in enumerate(piece_knots[:-1]):
            for axis in range(2):
                moved[i, axis] += _shift(q[axis], float(knot - piece_knots[0]))
        knots.append(piece_knots[:-1])
        coefficients.append(moved)
    knots.append(fits[-1][0][-1:])
    return np.concatenate(knots), np.concatenate(coefficients)


#: Length units a survey may be written in: name -> metres.
SURVEY_UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}
#: A header cell naming a coordinate, with an optional unit: x, y, x_mm, "y (cm)", "x [m]"
#: (any other cell, "x_offset" too, is a column to ignore).
_COORDINATE = re.compile(r"^\s*([xy])\s*(?:[_/ ]\s*(mm|cm|m)|[(\[]\s*(mm|cm|m)\s*[)\]])?\s*$",
                         re.IGNORECASE)
#: The column of a file of several ramps that names each row's ramp (optimise --csv).
RAMP_COLUMN = "ramp"
#: The optional column that marks, with 1, the points where the curvature may jump (0 or
#: empty elsewhere): the spline is fitted piecewise between them (SplineRamp.from_points).
BREAK_COLUMN = "break"
#: m: a survey in metres wider or taller than this is probably in another unit.
SURVEY_PLAUSIBLE_EXTENT = 100.0
#: The most points :func:`write_points_csv` writes.
MAX_SURVEY_POINTS = 1_000_000
SURVEY_HEADER_HINT = ("the first row must name the columns: x and y, in any order, "
                      "optionally with a unit (x_mm, y_mm); other columns are ignored")


@dataclass(frozen=True)
class SurveyColumns:
    """Where a survey's header puts x, y (and the ``ramp`` and ``break`` columns), and the
    unit it names."""

    x: int
    y: int
    ramp: int | None
    unit: str | None
    breaks: int | None = None


def survey_columns(header: Sequence[str], source: str) -> SurveyColumns:
    """Read a survey's header row (see :data:`SURVEY_HEADER_HINT`)."""
    if all(_is_number(cell) for cell in header):
        raise InputError(f"{source}: row 1 ({', '.join(header)}) holds numbers, not a "
                         f"header: {SURVEY_HEADER_HINT}")
    found: dict[str, int] = {}
    units: dict[str, str | None] = {}
    ramp = breaks = None
    for index, cell in enumerate(header):
        match = _COORDINATE.match(cell)
        if cell.strip().lower() == RAMP_COLUMN:
            ramp = index
        if cell.strip().lower() == BREAK_COLUMN:
            if breaks is not None:
                raise InputError(f"{source}: the header names {BREAK_COLUMN} twice")
            breaks = index
        if match is None:
            continue
        name = match.group(1).lower()
        unit = (match.group(2) or match.group(3) or "").lower() or None
        if name in found:
            raise InputError(f"{source}: the header names {name} twice ({header[found[name]]!r}"
                             f" and {cell!r})")
        found[name], units[name] = index, unit
    missing = [name for name in ("x", "y") if name not in found]
    if missing:
        raise InputError(f"{source}: the header ({', '.join(header)}) has no column "
                         f"{' or '.join(missing)}: {SURVEY_HEADER_HINT}")
    if units["x"] != units["y"]:
        raise InputError(f"{source}: the header gives x in {units['x'] or 'no unit'} and y in "
                         f"{units['y'] or 'no unit'}; give both in one unit")
    return SurveyColumns(found["x"], found["y"], ramp, units["x"], breaks)


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def survey_scale(columns: SurveyColumns, units: str | None, source: str,
                 units_what: str = Parameter("units")) -> tuple[float, str]:
    """(metres per unit, unit) of a survey: the header's unit or ``units`` (default m);
    InputError if both are given and differ."""
    if units is not None and units not in SURVEY_UNITS:
        raise about(units_what, f"expected one of {', '.join(SURVEY_UNITS)}, got {units!r}")
    if columns.unit is not None and units is not None and units != columns.unit:
        given, mentions = _given(units_what, units)
        raise InputError(f"{given}: the header of {source} says its points are in "
                         f"{columns.unit}", mentions=mentions)
    unit = columns.unit or units or "m"
    return SURVEY_UNITS[unit], unit


def _given(what: str, value: str | None) -> tuple[str, tuple[str, ...]]:
    """How a message writes the option ``what`` given as ``value`` (None: a placeholder),
    and the parameters that names: ``ramp_name='jump'`` for a :class:`Parameter` (the CLI
    writes ``--ramp-name jump``), else ``WHAT jump``."""
    if isinstance(what, Parameter):
        return (f"{what}=NAME" if value is None else f"{what}='{value}'"), (str(what),)
    return f"{what} {'NAME' if value is None else value}", ()


def select_ramp(rows: list[list[str]], columns: SurveyColumns, ramp_name: str | None,
                source: str, name_what: str = Parameter("ramp_name"),
                ) -> list[tuple[int, list[str]]]:
    """The data rows (numbered as in the file's rows) of the chosen ramp of a file of
    several ramps, or all of them for a single survey."""
    numbered = list(enumerate(rows[1:], start=2))
    given, mentions = _given(name_what, ramp_name)
    if columns.ramp is None:
        if ramp_name is not None:
            raise InputError(f"{given}: {source} has no {RAMP_COLUMN!r} column to choose a "
                             "ramp from", mentions=mentions)
        return numbered
    names = list(dict.fromkeys(row[columns.ramp] if columns.ramp < len(row) else ""
                               for _, row in numbered))
    if ramp_name is None:
        if len(names) <= 1:
            return numbered
        example, mentions = _given(name_what, names[-1])
        raise InputError(f"{source} holds {len(names)} ramps in its {RAMP_COLUMN!r} column "
                         f"({', '.join(names)}): choose one with {_given(name_what, None)[0]}, "
                         f"e.g. {example}", mentions=mentions)
    if ramp_name not in names:
        raise InputError(f"{given}: no such ramp in {source} (its {RAMP_COLUMN!r} column "
                         f"names {', '.join(names)})", mentions=mentions)
    return [(n, row) for n, row in numbered
            if columns.ramp < len(row) and row[columns.ramp] == ramp_name]


def read_points_csv(path: str | Path, what: str = Parameter("path"), units: str | None = None,
                    ramp_name: str | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The points of a survey CSV file in metres (see :func:`read_survey`)."""
    xs, ys, _ = read_survey(path, what, units, ramp_name)
    return xs, ys


@dataclass(frozen=True)
class Survey:
    """A survey file's points in metres, in file order: ``x``, ``y``; the ``unit`` the file
    is in; ``breaks``: 0-based indices of the points its ``break`` column marks."""

    x: np.ndarray
    y: np.ndarray
    unit: str
    breaks: tuple[int, ...] = ()


def read_survey(path: str | Path, what: str = Parameter("path"), units: str | None = None,
                ramp_name: str | None = None,
                option_names: tuple[str, str] = (Parameter("units"), Parameter("ramp_name")),
                ) -> tuple[np.ndarray, np.ndarray, str]:
    """x, y (m) and the unit of a survey CSV file (see :func:`read_survey_file`)."""
    survey = read_survey_file(path, what, units, ramp_name, option_names)
    return survey.x, survey.y, survey.unit


def read_survey_file(path: str | Path, what: str = Parameter("path"),
                     units: str | None = None, ramp_name: str | None = None,
                     option_names: tuple[str, str] = (Parameter("units"),
                                                      Parameter("ramp_name"))) -> Survey:
    """The points of a survey CSV file, in metres, in file order.

    The first row is a header naming the columns x and y in any order (other columns are
    ignored), optionally with a unit: ``x_mm``, ``y (cm)``; else ``units`` (m, cm or mm;
    default m) gives it. Lines starting with ``#`` are comments. A file of several ramps
    (a ``ramp`` column, as ``optimise --csv`` writes) needs ``ramp_name``: the rows of
    that ramp are read. An optional ``break`` column marks with 1 the points where the
    curvature may jump (0 or empty elsewhere). ``what`` and ``option_names`` name where
    the path, the units and the ramp name came from in messages.
    """
    source = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise about(what, f"cannot read {source}: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise InputError(f"{source}: not UTF-8 text") from None
    rows = csv_rows(text, source)
    if not rows:
        raise InputError(f"{source}: no header and no points: {SURVEY_HEADER_HINT}, then "
                         "one point per row in ride order")
    columns = survey_columns(rows[0], source)
    scale, unit = survey_scale(columns, units, source, option_names[0])
    data = select_ramp(rows, columns, ramp_name, source, option_names[1])
    if not data:
        raise InputError(f"{source}: a header ({', '.join(rows[0])}) but no points")
    points = np.array([_survey_point(row, number, columns, scale, unit, source)
                       for number, row in data])
    breaks = tuple(i for i, (number, row) in enumerate(data)
                   if _marks_a_break(row, number, columns, source))
    return Survey(points[:, 0], points[:, 1], unit, breaks)


def _survey_point(row: list[str], number: int, columns: SurveyColumns, scale: float,
                  unit: str, source: str) -> tuple[float, float]:
    """x, y (m) of the survey's row ``number``."""
    from halfpipe_cli.config.scenario import MAX_MAGNITUDE

    if len(row) < max(columns.x, columns.y) + 1:
        raise InputError(f"{source}: row {number} has {len(row)} "
                         f"value{'s' if len(row) != 1 else ''}; the header "
                         f"puts x in column {columns.x + 1} and y in column "
                         f"{columns.y + 1}")
    try:
        xv, yv = float(row[columns.x]) * scale, float(row[columns.y]) * scale
    except ValueError:
        raise InputError(f"{source}: row {number} is not two numbers x, y: "
                         f"{row}") from None
    if max(abs(xv), abs(yv)) > MAX_MAGNITUDE:
        raise InputError(f"{source}: row {number}: ({row[columns.x]}, {row[columns.y]}) "
                         f"{unit} is outside the range halfpipe handles (at most "
                         f"{MAX_MAGNITUDE:g} m)")
    return xv, yv


def _marks_a_break(row: list[str], number: int, columns: SurveyColumns, source: str) -> bool:
    """Whether the survey's row ``number`` is a curvature break (its ``break`` cell 1)."""
    if columns.breaks is None or columns.breaks >= len(row):
        return False
    cell = row[columns.breaks]
    if cell not in ("", "0", "1"):
        raise InputError(f"{source}: row {number}: the {BREAK_COLUMN} column holds "
                         f"{cell!r}; expected 1 where the curvature may jump (a flat into "
                         "an arc), else 0 or nothing")
    return cell == "1"


def write_points_csv(path: str | Path, ramp: Ramp, spacing: float,
                     comments: Sequence[str] = (), what: str = Parameter("ramp_csv")) -> int:
    """Write a ramp's feet path as a survey (``x_m, y_m``: metres, in ride order) that
    :func:`read_survey_file` reads back: points every ``spacing`` metres of arc length or
    closer (the ends included), ``comments`` as ``#`` lines first. A ramp with junctions
    (where its curvature or a derivative of it jumps) gets a point at each and a
    ``break`` column marking them with 1, with at least 6 points between two of them, so
    that the spline through the survey is fitted piecewise there. Returns the points."""
    from halfpipe_cli.report.io import output_text

    if not (math.isfinite(spacing) and spacing > 0):
        raise InputError(f"expected a positive length (m), got {spacing!r}",
                         parameter="spacing")
    u, breaks = _survey_parameters(ramp, spacing)
    points = ramp.evaluate(np.array(u))
    with output_text(path, newline="", what=what) as handle:
        for line in comments:
            handle.write(f"# {line}\n")
        if breaks:
            at = ", ".join(f"{float(v):.6g}" for v in ramp.arc_length(np.array(ramp.junctions)))
            handle.write(f"# {BREAK_COLUMN} = 1: the curvature (or a derivative of it) jumps "
                         f"at that point (s = {at} m); the spline through the points is "
                         "fitted piecewise there\n")
            handle.write(f"x_m,y_m,{BREAK_COLUMN}\n")
            for index, (xv, yv) in enumerate(zip(points.x, points.y)):
                handle.write(f"{float(xv)!r},{float(yv)!r},{int(index in breaks)}\n")
        else:
            handle.write("x_m,y_m\n")
            for xv, yv in zip(points.x, points.y):
                handle.write(f"{float(xv)!r},{float(yv)!r}\n")
    return len(u)


#: Next to a junction a survey's points are closer: the intervals of the spacing nearest
#: to it (this many on each side) are cut into :data:`BREAK_REFINE_SPLIT`. A spline is
#: least accurate at the ends of a piece; on the default design this brings the air
#: height of the round trip from 2e-5 to 5e-8 m of the design's and its peak load from
#: 5.12 to 5.0002 g (the design's 4.9991 g).
BREAK_REFINE_INTERVALS = 2
BREAK_REFINE_SPLIT = 4


def _survey_parameters(ramp: Ramp, spacing: float) -> tuple[list[float], set[int]]:
    """The parameters u of a survey of ``ramp``: per segment between its junctions, equal
    arc lengths of at most ``spacing`` (at least 6 points, the junctions included, and
    closer next to a junction, see :data:`BREAK_REFINE_INTERVALS`); and the indices of
    the junctions among them."""
    from scipy.optimize import brentq

    def arc(v: float) -> float:
        return float(np.ravel(ramp.arc_length(np.array([v])))[0])

    edges = [ramp.u_start, *ramp.junctions, ramp.u_end]
    lengths = [ramp.length] if len(edges) == 2 else np.diff([arc(v) for v in edges])
    counts = [max(SplineRamp.degree + 1, math.ceil(length / spacing - 1e-9) + 1)
              for length in lengths]
    last = len(counts) - 1
    refined = [(k > 0, k < last) for k in range(len(counts))]  # a junction at start, end
    total = sum(counts) - last + 2 * last * BREAK_REFINE_INTERVALS * (BREAK_REFINE_SPLIT - 1)
    if total > MAX_SURVEY_POINTS:
        raise InputError(f"{spacing:g} m gives {total} points for a {ramp.length:.4g} m "
                         f"ramp; at most {MAX_SURVEY_POINTS}", parameter="spacing")
    u = [ramp.u_start]
    breaks = set()
    start = arc(ramp.u_start)
    for end, length, count, (fine_start, fine_end) in zip(edges[1:], lengths, counts, refined):
        targets = np.linspace(0.0, length, count)
        if fine_start or fine_end:
            targets = _refined_ends(targets, fine_start, fine_end)
        for target in targets[1:-1] + start:  # u at each arc length (increasing in u)
            u.append(brentq(lambda v, t=target: arc(v) - t, u[-1], end, xtol=1e-14,
                            rtol=4 * np.finfo(float).eps))
        u.append(end)
        breaks.add(len(u) - 1)
        start = arc(end)
    breaks.discard(len(u) - 1)
    return u, breaks


def _refined_ends(targets: np.ndarray, at_start: bool, at_end: bool) -> np.ndarray:
    """Equally spaced ``targets`` with the :data:`BREAK_REFINE_INTERVALS` intervals at
    the start and/or end cut into :data:`BREAK_REFINE_SPLIT` each."""
    fractions = np.linspace(0.0, 1.0, BREAK_REFINE_SPLIT + 1)[:-1]
    steps = len(targets) - 1
    fine = min(BREAK_REFINE_INTERVALS, steps)
    out = []
    for i in range(steps):
        near = (at_start and i < fine) or (at_end and i >= steps - fine)
        out += [targets[i]] if not near else list(
            targets[i] + fractions * (targets[i + 1] - targets[i]))
    return np.array(out + [targets[-1]])


class CurveRamp(Ramp):
    """A parametric curve ``x(u), y(u)`` for u in ``u_range``, typed as two formulas.

    The formulas are parsed by :mod:`halfpipe_cli.config.expr` (variable ``u``); SymPy
    differentiates them three times and the result is compiled to C (cached by the
    formulas' canonical key).
    """

    kind = "curve"

    def __init__(self, x: str, y: str, u_range: tuple[float, float], *,
                 what: tuple[str, str, str] = (Parameter("x"), Parameter("y"),
                                               Parameter("u_range"))) -> None:
        from halfpipe_cli.config.expr import parse_expression

        self._what = what  # how x, y and u_range are named in messages
        self.x_expression = parse_expression(x, ("u",), what=what[0])
        self.y_expression = parse_expression(y, ("u",), what=what[1])
        lo, hi = (float(v) for v in u_range)
        if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
            raise about(what[2], f"expected two finite numbers A < B, got {u_range}")
        self._range = (lo, hi)
        self.key = hashlib.sha256(
            f"{self.x_expression.key}\0{self.y_expression.key}".encode()).hexdigest()
        self._check()

    @property
    def u_start(self) -> float:
        return self._range[0]

    @property
    def u_end(self) -> float:
        return self._range[1]

    def _native_function(self):
        from halfpipe_cli.native.build import user_function

        x_expression, y_expression = self.x_expression, self.y_expression

        def build(name: str):
            import sympy as sp

            from codegen.emit import make_function
            from halfpipe_cli.config.expr import symbol

            u = symbol("u")
            outputs = []
            for label, expr in (("x", x_expression.to_sympy()), ("y", y_expression.to_sympy())):
                for order in range(4):
                    outputs.append((f"{label}_{order}", expr,
                                    f"d^{order} {label}/du^{order}"))
                    expr = sp.diff(expr, u)
            summary = f"curve ramp x = {x_expression.text}, y = {y_expression.text}"
            return [make_function(name, summary, [(u, "curve parameter u")], [], outputs)]

        return user_function("curve", self.key, build)

    def _build_native(self) -> NativeRamp:
        model = load_model()
        function = self._native_function()
        return NativeRamp(model.lib.HP_RAMP_FUNCTION, curve=function.pointer,
                          curve_module=function.module, u_start=self.u_start,
                          u_end=self.u_end)

    def _check(self) -> None:
        grid = self.check_grid(0)
        points = self.evaluate(grid)
        metric = points.metric
        finite_metric = metric[np.isfinite(metric)]
        largest = float(np.max(finite_metric)) if finite_metric.size else 0.0
        low = np.flatnonzero(metric <= 1e-9 * largest)
        both = f"{self._what[0]}/{self._what[1]}"
        mentions = tuple(str(w) for w in self._what[:2] if isinstance(w, Parameter))
        if low.size:
            raise InputError(f"{both}: the curve is not regular at u = {grid[low[0]]:.6g} "
                             "(dx/du = dy/du = 0 there)", mentions=mentions)
        values = np.column_stack([points.x, points.y, points.kappa, points.kappa_s, metric])
        bad = np.flatnonzero(~np.all(np.isfinite(values), axis=1))
        if bad.size:
            raise InputError(f"{both}: the curve or its derivatives are not finite at "
                             f"u = {grid[bad[0]]:.6g}", mentions=mentions)
        if self.x_expression.smooth and self.y_expression.smooth:
            return  # no corner or gap can hide in a formula of smooth form
        scale = max(1.0, float(np.max(np.abs(points.x))), float(np.max(np.abs(points.y))))
        for name, quantity in (("x", lambda p, s: (p.x, np.cos(p.theta))),
                               ("y", lambda p, s: (p.y, np.sin(p.theta)))):
            for gap in find_jumps(self, 0, quantity, 1e-9 * scale, limit=1):
                raise InputError(f"{both}: the curve is not continuous at u = {gap.u:.6g}: "
                                 f"{name} jumps from {gap.before:.6g} to {gap.after:.6g} m")
        for corner in find_jumps(self, 0, lambda p, s: (p.theta, p.kappa), CORNER_TOLERANCE,
                                 angle=True, limit=1):
            turn = math.degrees(corner.size)
            why = ("a concave corner is a bend of radius 0, which puts the CoM beyond its "
                   "centre of curvature (h < 1/kappa fails)" if corner.size > 0 else
                   "a convex corner would throw the rider off (the ramp would have to pull)")
            raise InputError(
                f"{both}: the curve has a corner at u = {corner.u:.6g} (feet at "
                f"({corner.x:.4g}, {corner.y:.4g}) m): its tangent turns by {turn:+.4g} "
                f"degrees at a point; {why}. A ramp's tangent must turn continuously: round "
                "the corner off with a bend of radius above the CoM height (e.g. "
                "sqrt((u - 1)**2 + 1) for abs(u - 1): radius 1 m)")

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "x": self.x_expression.text, "y": self.y_expression.text,
                "u_range": list(self._range), "length": self.length}


# --- from a scenario ------------------------------------------------------------------

_QUARTER_KEYS = {"kind", "radius", "flat", "vert", "blend"}
_KIND_KEYS = {
    "quarter-pipe": _QUARTER_KEYS,
    "superpipe": _QUARTER_KEYS,
    "curve": {"kind", "x", "y", "u_range"},
    "csv": {"kind", "path", "smoothing", "units", "ramp_name"},
}


def superpipe_dimensions() -> dict[str, float]:
    """radius, flat and vert of the ``superpipe`` preset (the one source of them)."""
    from halfpipe_cli.config.scenario import load_preset

    section = load_preset("superpipe").section("ramp")
    return {key: section[key] for key in ("radius", "flat", "vert")}


def ramp_from_section(section: dict[str, Any], source: str = "[ramp]",
                      overridden: Sequence[str] = ()) -> Ramp:
    """Build the ramp described by a validated ``[ramp]`` section.

    Messages name a key as the API parameter (``x``, which the CLI names by its flag) if
    it is in ``overridden`` (``"ramp.x"``), else by ``source`` and the key
    (``"file.toml: [ramp].x"``). A quarter pipe or curve
    ramp of the same section (and the same names for messages) is built once: ramps are
    not changed after construction, and building one integrates its curvature or
    compiles its formulas. A csv ramp is read from its file every time.
    """
    key = _section_key(section, source, overridden)
    found = _BUILT_RAMPS.get(key) if key is not None else None
    if found is not None:
        return found
    ramp = _ramp_from_section(section, source, overridden)
    if key is not None:
        if len(_BUILT_RAMPS) >= _BUILT_RAMPS_LIMIT:
            _BUILT_RAMPS.clear()
        _BUILT_RAMPS[key] = ramp
    return ramp


#: Ramps built from sections, by :func:`_section_key`.
_BUILT_RAMPS: dict[tuple, Ramp] = {}
_BUILT_RAMPS_LIMIT = 64


def _section_key(section: dict[str, Any], source: str, overridden: Sequence[str]
                 ) -> tuple | None:
    """A key of everything a section's ramp depends on, or None (not cached: a csv ramp,
    whose file may change, or values that are not plain numbers and text)."""
    if section.get("kind", "quarter-pipe") not in ("quarter-pipe", "superpipe", "curve"):
        return None
    items = []
    for name, value in sorted(section.items()):
        if isinstance(value, list | tuple):
            value = tuple(value)
        if not all(isinstance(v, int | float | str) and not isinstance(v, bool)
                   for v in (value if isinstance(value, tuple) else (value,))):
            return None
        items.append((name, repr(value)))  # repr: 0.0 and -0.0, 1 and 1.0 kept apart
    return (tuple(items), source, tuple(overridden))


def _ramp_from_section(section: dict[str, Any], source: str,
                       overridden: Sequence[str]) -> Ramp:
    kind = section.get("kind", "quarter-pipe")
    allowed = _KIND_KEYS[kind] | {"width"}
    extra = sorted(set(section) - allowed)
    if extra:
        takes = ", ".join(sorted(allowed - {"kind", "width"}))
        given = [key for key in extra if f"ramp.{key}" in overridden]
        keys = [key for key in extra if f"ramp.{key}" not in overridden]
        what = ", ".join(given + ([f"{source}: {', '.join(keys)}"] if keys else []))
        verb = "does" if len(extra) == 1 else "do"
        raise InputError(f"{what} {verb} not apply to ramp kind {kind!r} (it takes {takes})",
                         mentions=tuple(given))
    if kind in ("quarter-pipe", "superpipe"):
        values = superpipe_dimensions() if kind == "superpipe" else {}
        values.update({k: v for k, v in section.items() if k in ("radius", "flat", "vert")})
        if "radius" not in values:
            raise InputError(f"{source}: a quarter pipe needs radius", mentions=("radius",))
        return QuarterPipe(values["radius"], values.get("flat", 0.0), values.get("vert", 0.0),
                           section.get("blend", 0.0), name=kind)
    if kind == "curve":
        missing = [k for k in ("x", "y", "u_range") if k not in section]
        if missing:
            raise InputError(f"{source}: a curve ramp needs {', '.join(missing)}",
                             mentions=tuple(missing))
        what = tuple(Parameter(k) if f"ramp.{k}" in overridden
                     else f"{source}.{k}" for k in ("x", "y", "u_range"))
        return CurveRamp(section["x"], section["y"], tuple(section["u_range"]), what=what)
    if "path" not in section:
        raise InputError(f"{source}: a csv ramp needs path", mentions=("path",))
    names = tuple(f"{source}.{key}" if key in section and f"ramp.{key}" not in overridden
                  else Parameter(key) for key in ("path", "units", "ramp_name"))
    return SplineRamp.from_csv(section["path"], section.get("smoothing", 0.0), names[0],
                               section.get("units"), section.get("ramp_name"), names[1:])


#: Points of the feet path in results (``ramp.x``, ``ramp.y``) and the CSV.
RAMP_SAMPLES = 201


def ramp_samples(ramp: Ramp, count: int = RAMP_SAMPLES) -> dict[str, list[float]]:
    """The feet path at ``count`` points: arc length s, x, y, θ and κ (lists)."""
    u = np.linspace(ramp.u_start, ramp.u_end, count)
    points = ramp.evaluate(u)
    s = ramp.arc_length(u)
    return {"s": s.tolist(), "x": points.x.tolist(), "y": points.y.tolist(),
            "theta": points.theta.tolist(), "kappa": points.kappa.tolist()}


__all__ = ["CurvatureRamp", "CurveRamp", "NativeRamp", "QuarterPipe", "Ramp", "RampPoints",
           "SplineRamp", "integrate_curvature", "ramp_from_section",
           "ramp_samples", "read_points_csv", "read_survey", "read_survey_file",
           "smoothstep_coefficients", "Survey",
           "write_points_csv", "RAMP_SAMPLES"]
