"""The paper's variational problem, solved by its Euler–Lagrange equations.

Maximise ``J[α] = ∫₀ᵀ τ(α, α', α'') dt`` over feet paths α(t) (physics.md §4). The
printed Euler–Lagrange system (4), (5) is singular (τ sees α'' only through κ); this
module solves the well-posed reformulations of ``docs/variational.md``:

* ``integrand="full"``: the reduced first-order system of dimension 6 in
  ``y = (α_x, α_y, θ, v, κ, μ)`` (:mod:`codegen.variational`, emitted as ``hp_var_*``);
* ``integrand="taylor"``: the paper's second-order Taylor polynomial of τ about an
  expansion point ``a``, whose Euler–Lagrange system is linear with constant
  coefficients, written as ``Y' = A Y + c`` in ``Y = (u, u', w, w', w'', w''')``
  (``u = α·e_t``, ``w = α·n`` along and across the expansion point's velocity).

Both are boundary-value problems solved with :func:`scipy.integrate.solve_bvp`, fixed or
free end time; :func:`solve_euler_lagrange` is the entry point. The problem is data
(:class:`VariationalProblem`), the numerics are options (:class:`SolverOptions`), and
the answer is an :class:`EulerLagrangeResult` (``to_dict()`` for JSON). Non-convergence
raises :class:`~halfpipe_cli.errors.SolverError`; it never returns a result.

Layouts (see :func:`pack_state`, :func:`unpack_state`): the BVP runs in scaled time
``s = t/T ∈ [s0, 1]`` (``s0 = 0`` unless the start is a singular point of the system,
see :func:`singular_start`); its unknown parameters are, in this order, ``T`` (free end
time) and ``v(0)`` (the feet speed at the start, when the start is singular and its
speed condition is not imposed).
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from scipy.integrate import solve_bvp, solve_ivp
from scipy.linalg import expm

import halfpipe_cli.defaults as defaults
from halfpipe_cli.errors import InputError, SolverError
from halfpipe_cli.model.pumping import Pumping
from halfpipe_cli.native.blas import one_blas_thread
from halfpipe_cli.native.build import NativeFunction, load_model

INTEGRANDS = ("full", "taylor")
CONDITION_SETS = ("physical", "natural")
BRANCHES = ("up", "down")

#: The reduced state of the full integrand (codegen.variational.STATE), in order.
STATE_NAMES = ("alpha_x", "alpha_y", "theta", "v", "kappa", "mu")
#: The state of the Taylor integrand's first-order form, in order.
TAYLOR_STATE_NAMES = ("u", "du", "w", "dw", "d2w", "d3w")
TAYLOR_STATE_NAMES_C = ("u", "du", "d2u", "w", "dw", "d2w")
HALF_PI = 0.5 * math.pi


# --- the problem as data --------------------------------------------------------------


@dataclass(frozen=True)
class VariationalProblem:
    """The paper's variational problem, as data.

    Attributes
    ----------
    height
        Lip height H of the feet path: ``α_y(T) = H`` (m).
    v0
        CoM speed at the start: ``p'(0) = (v0, 0)`` (m/s).
    mass, g
        Rider mass (kg) and gravity (m/s²).
    origin
        The torque origin O (m).
    pumping
        The pumping law ``h(α_y)`` (a function of the feet height only).
    integrand
        ``"full"`` (the exact τ) or ``"taylor"`` (its second-order Taylor polynomial).
    end_time
        A fixed end time T (s); ``None`` with ``free_end_time`` false means the default
        rule (a fraction of the baseline ride's time to the lip, see
        :func:`baseline_ride`).
    free_end_time
        T unknown, closed by the transversality condition.
    expansion_point
        The Taylor expansion point ``a = (x1..x6)``; ``None`` is the default of
        :func:`default_expansion_point`.
    start_com
        The CoM position at the start, ``p(0)``. ``None``: ``(0, h(0))``, i.e. the feet
        start at the frame origin (0, 0), the bottom of the baseline quarter pipe, in the
        frame of the ``paper`` preset; the literal text (``p(0) = 0``) is ``(0, 0)``.
    conditions
        ``"physical"``: impose the paper's start speed ``|p'(0)| = v0`` and drop the
        natural condition ``p1_x(T) = 0``; ``"natural"``: impose ``p1_x(T) = 0`` and
        drop the start speed (docs/variational.md §3).
    """

    height: float
    v0: float
    mass: float = defaults.MASS
    g: float = defaults.G
    origin: tuple[float, float] = (0.0, 6.7)
    pumping: Pumping = field(default_factory=lambda: Pumping.named("paper"))
    integrand: str = "full"
    end_time: float | None = None
    free_end_time: bool = False
    expansion_point: tuple[float, ...] | None = None
    start_com: tuple[float, float] | None = None
    conditions: str = "physical"

    def __post_init__(self) -> None:
        for name in ("height", "v0", "mass", "g"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise InputError(f"{name}: expected a finite number > 0, got {value!r}")
        if self.integrand not in INTEGRANDS:
            raise InputError(f"integrand: expected one of {', '.join(INTEGRANDS)}, got "
                             f"{self.integrand!r}")
        if self.conditions not in CONDITION_SETS:
            raise InputError(f"conditions: expected one of {', '.join(CONDITION_SETS)}, "
                             f"got {self.conditions!r}")
        if self.end_time is not None:
            if self.free_end_time:
                raise InputError("give either a fixed end time or a free end time, not both")
            if not (math.isfinite(self.end_time) and self.end_time > 0):
                raise InputError(f"end_time: expected a finite number > 0, got "
                                 f"{self.end_time!r}")
        for name, length in (("origin", 2), ("start_com", 2), ("expansion_point", 6)):
            value = getattr(self, name)
            if value is not None and (len(value) != length
                                      or not all(math.isfinite(v) for v in value)):
                raise InputError(f"{name}: expected {length} finite numbers, got {value!r}")
        if self.expansion_point is not None and self.integrand != "taylor":
            raise InputError("an expansion point applies to the Taylor integrand only")
        if self.pumping.depends_on_arc_length:
            raise InputError("the variational problem takes h as a function of the feet "
                             "height y only; this pumping law uses s")

    @classmethod
    def from_scenario(cls, scenario, **overrides: Any) -> VariationalProblem:
        """Build from a :class:`~halfpipe_cli.config.scenario.Scenario` (``[variational]``,
        ``[rider]``, ``[model]``, ``[pumping]``), with keyword overrides."""
        from halfpipe_cli.config.resolve import resolve_ride

        spec = resolve_ride(scenario=scenario, partial=True)
        values: dict[str, Any] = {
            "height": scenario.get("variational", "height")
            or scenario.get("ramp", "radius"),
            "v0": spec.v0, "mass": spec.mass, "g": spec.g,
            "origin": (tuple(spec.paper_origin()) if overrides.get("origin") is None
                       else None),
            "pumping": spec.pumping,
            "integrand": scenario.get("variational", "integrand", "full"),
            "end_time": scenario.get("variational", "end_time"),
            "free_end_time": scenario.get("variational", "free_end_time", False),
            "expansion_point": scenario.get("variational", "expand_at"),
        }
        values.update({k: v for k, v in overrides.items() if v is not None})
        if values["height"] is None or values["v0"] is None:
            raise InputError("the variational problem needs the lip height H "
                             "([variational].height) and the start speed v0 ([rider].v0)")
        if values.get("free_end_time"):
            values["end_time"] = None
        if values["integrand"] != "taylor":
            values["expansion_point"] = None
        return cls(**values)

    @property
    def params(self) -> np.ndarray:
        """The parameters of every emitted function: ``m, g, O_x, O_y``."""
        return np.array([self.mass, self.g, *self.origin], dtype=float)

    def heights(self, y: np.ndarray | float) -> np.ndarray:
        """``h, h', h'', h''', h''''`` at feet heights y: shape (n, 5)."""
        y = np.atleast_1d(np.asarray(y, dtype=float))
        function, parameters = _height_law(self.pumping)
        points = np.ascontiguousarray(np.column_stack([y, np.zeros_like(y)]))
        values = function(points, parameters)[:, :5]
        if not np.all(np.isfinite(values)):
            raise SolverError("the pumping law h(y) is not finite along the path")
        return values

    def start_feet(self) -> tuple[float, float]:
        """The feet position at the start, from ``p(0)`` with a horizontal tangent."""
        if self.start_com is None:
            return 0.0, 0.0
        px, py = self.start_com
        y = py - float(self.heights(py)[0, 0])
        for _ in range(50):  # y + h(y) = p_y, by Newton
            h = self.heights(y)[0]
            step = (y + h[0] - py) / (1.0 + h[1])
            y -= step
            if abs(step) < 1e-14 * (1 + abs(y)):
                break
        else:  # pragma: no cover - h would have to be wild
            raise InputError(f"start_com: no feet height y with y + h(y) = {py:g}")
        return px, y

    def start_com_point(self) -> tuple[float, float]:
        """``p(0)``: the given one, or the CoM over feet at (0, 0)."""
        if self.start_com is not None:
            return tuple(self.start_com)
        return 0.0, float(self.heights(0.0)[0, 0])

    def to_dict(self) -> dict[str, Any]:
        return {
            "height": self.height, "v0": self.v0, "mass": self.mass, "g": self.g,
            "origin": list(self.origin), "pumping": self.pumping.to_dict(),
            "integrand": self.integrand, "end_time": self.end_time,
            "free_end_time": self.free_end_time,
            "expansion_point": (list(self.expansion_point) if self.expansion_point
                                is not None else None),
            "start_com": list(self.start_com_point()), "conditions": self.conditions,
        }


def _height_law(pumping: Pumping) -> tuple[NativeFunction, np.ndarray]:
    """The compiled pumping law and its parameters (looked up once per law)."""
    try:
        return _HEIGHT_LAWS[pumping]
    except (KeyError, TypeError):
        pass
    found = (pumping.native(), pumping.native_parameters)
    try:
        _HEIGHT_LAWS[pumping] = found
    except TypeError:  # an unhashable expression: no caching
        pass
    return found


_HEIGHT_LAWS: dict[Pumping, tuple[NativeFunction, np.ndarray]] = {}


@dataclass(frozen=True)
class SolverOptions:
    """Numerical settings of :func:`solve_euler_lagrange`.

    Attributes
    ----------
    tol
        ``solve_bvp``'s relative tolerance on the collocation residuals.
    bc_tol
        Tolerance on the boundary-condition residuals (default: ``tol``).
    max_nodes
        ``solve_bvp``'s node limit.
    nodes
        Nodes of the initial mesh.
    end_time_fraction
        The default fixed end time is this fraction of the baseline ride's time to the
        lip ("slightly less than the time to reach the top without pumping").
    continuation
        Retry a failed direct solve by continuation (docs/variational.md §6).
    continuation_steps
        Number of steps of each continuation.
    singular_offset
        At a singular start, the BVP starts at ``t0 = singular_offset · T`` with the
        local solution of :func:`singular_start` (s0 = t0/T).
    branch
        At a singular start, which of the two admissible initial curvatures: ``"up"``
        the larger (the path bends up), ``"down"`` the smaller.
    samples
        Number of path samples in the result.
    """

    tol: float = 1e-6
    bc_tol: float | None = None
    max_nodes: int = 50_000
    nodes: int = 81
    end_time_fraction: float = 0.95
    continuation: bool = True
    continuation_steps: int = 8
    singular_offset: float = 1e-3
    branch: str = "up"
    samples: int = 201

    def __post_init__(self) -> None:
        if not 0 < self.end_time_fraction <= 1:
            raise InputError("end_time_fraction: expected a number in (0, 1]")
        if self.branch not in BRANCHES:
            raise InputError(f"branch: expected one of {', '.join(BRANCHES)}")
        if not 0 < self.singular_offset < 0.1:
            raise InputError("singular_offset: expected a number in (0, 0.1)")


# --- the baseline ride and the default end time ---------------------------------------


@dataclass(frozen=True)
class BaselineRide:
    """The ride without pumping on the baseline quarter pipe.

    The feet follow the circle of radius ``radius`` (centre ``centre``) from its bottom,
    heading +x, to its vertical lip at height H, with constant ``h``. Both the exact
    model and the paper's coincide there: ``(1 − hκ)σ'' = −g sin θ`` with κ = 1/R, i.e.
    the CoM speed obeys ``u(θ)² = v0² − 2g(R − h)(1 − cos θ)`` and
    ``t(θ) = ∫₀^θ (R − h)/u dθ'`` (quadrature); the emitted ``baseline_circle`` gives
    the ride at θ.
    """

    radius: float
    centre: tuple[float, float]
    h: float
    v0: float
    g: float
    time_to_lip: float

    def at(self, theta) -> dict[str, np.ndarray]:
        """The ride at tangent angles ``theta`` (the emitted ``baseline_circle``'s outputs
        by name: feet position, velocity and acceleration, θ', θ'', speeds)."""
        return circle_ride(theta, self.g, self.radius, self.h, self.v0, self.centre)

    def com_speed(self, theta):
        return self.at(theta)["com_speed"]

    def theta_at(self, t: np.ndarray) -> np.ndarray:
        """θ(t) along the ride (t ≤ time_to_lip)."""
        solution = solve_ivp(lambda _t, th: self.at(th)["theta_rate"], (0.0, self.time_to_lip),
                             [0.0], dense_output=True, rtol=1e-11, atol=1e-12)
        return np.clip(solution.sol(np.clip(t, 0, self.time_to_lip))[0], 0.0, HALF_PI)

    def state(self, t: np.ndarray) -> dict[str, np.ndarray]:
        """Feet position, angle, feet speed and curvature along the ride at times t."""
        theta = self.theta_at(np.asarray(t, dtype=float))
        ride = self.at(theta)
        return {
            "alpha_x": ride["feet_x"], "alpha_y": ride["feet_y"],
            "theta": theta, "v": ride["feet_speed"], "kappa": np.full_like(theta, 1 / self.radius),
        }

    def to_dict(self) -> dict[str, Any]:
        return {"radius": self.radius, "centre": list(self.centre), "h": self.h,
                "v0": self.v0, "time_to_lip": self.time_to_lip}


def circle_ride(theta, g: float, radius: float, h: float, v0: float,
                centre: tuple[float, float] = (0.0, 0.0)) -> dict[str, np.ndarray]:
    """The unpumped exact ride on a circle of ``radius`` about ``centre`` at tangent angles
    ``theta`` (h constant, CoM speed v0 at θ = 0): the emitted ``baseline_circle``'s
    outputs by name, one entry per angle."""
    function = _native().baseline
    angles = np.atleast_1d(np.asarray(theta, dtype=float))
    out = function(angles.reshape(-1, 1), [g, radius, h, v0, *centre])
    return {name: out[:, k].reshape(angles.shape) for k, name in enumerate(function.outputs)}


def baseline_ride(problem: VariationalProblem, speed: float | None = None) -> BaselineRide:
    """The baseline ride of ``problem``: a circular quarter pipe from the start feet
    position to the lip height H, radius ``H − α_y(0)``, ``h = h(α_y(0))`` constant."""
    x0, y0 = problem.start_feet()
    radius = problem.height - y0
    h = float(problem.heights(y0)[0, 0])
    if not 0 < h < radius:
        raise InputError(f"the baseline quarter pipe needs 0 < h < R: h = {h:g} m, "
                         f"R = {radius:g} m")
    v0 = problem.v0 if speed is None else speed
    centre = (x0, y0 + radius)
    least = float(circle_ride(0.0, problem.g, radius, h, v0, centre)["least_speed"][0])
    if v0 <= least:
        raise InputError(
            f"v0 = {problem.v0:g} m/s does not carry the rider to the lip of the baseline "
            f"quarter pipe (needs v0 > {least:.4g} m/s): no default end time; give one")
    nodes, weights = np.polynomial.legendre.leggauss(64)
    th = 0.25 * math.pi * (nodes + 1)
    rate = circle_ride(th, problem.g, radius, h, v0, centre)["theta_rate"]
    time_to_lip = float(0.25 * math.pi * weights @ (1 / rate))  # t = ∫ dθ/θ'

    return BaselineRide(radius, centre, h, v0, problem.g, time_to_lip)


def guess_ride(problem: VariationalProblem) -> BaselineRide:
    """The baseline ride, or (when v0 does not reach the lip) the same circle ridden with
    1.25 times the least speed that does: a first guess, not a default end time."""
    try:
        return baseline_ride(problem)
    except InputError:
        x0, y0 = problem.start_feet()
        radius, h = problem.height - y0, float(problem.heights(y0)[0, 0])
        if radius - h <= 0:
            raise
        least = circle_ride(0.0, problem.g, radius, h, 0.0)["least_speed"][0]
        return baseline_ride(problem, speed=1.25 * float(least))


# --- compiled functions and state layout ----------------------------------------------


@dataclass(frozen=True)
class _Native:
    rhs: NativeFunction
    pencil: NativeFunction
    lagrangian: NativeFunction
    boundary: NativeFunction
    torque: NativeFunction
    taylor_data: NativeFunction
    taylor_el: NativeFunction
    baseline: NativeFunction
    feet_jet: NativeFunction


@functools.cache
def _native() -> _Native:
    model = load_model()
    return _Native(*(model.function(name) for name in (
        "var_rhs", "var_pencil", "var_lagrangian", "var_boundary", "torque", "taylor_data",
        "taylor_el_coefficients", "baseline_circle", "var_feet_jet")))


def pack_state(**components: np.ndarray | float) -> np.ndarray:
    """Stack the named components of the reduced state into ``y``, shape (6, n).

    Names (in order): ``alpha_x, alpha_y, theta, v, kappa, mu``.
    """
    missing = [name for name in STATE_NAMES if name not in components]
    if missing:
        raise InputError(f"pack_state: missing {', '.join(missing)}")
    arrays = np.broadcast_arrays(*(np.atleast_1d(np.asarray(components[k], dtype=float))
                                   for k in STATE_NAMES))
    return np.vstack(arrays)


def unpack_state(y: np.ndarray) -> dict[str, np.ndarray]:
    """The named components of a reduced state ``y`` of shape (6,) or (6, n)."""
    y = np.asarray(y, dtype=float)
    if y.shape[0] != 6:
        raise InputError(f"unpack_state: expected 6 rows, got shape {y.shape}")
    return dict(zip(STATE_NAMES, y))


def _inputs(problem: VariationalProblem, y: np.ndarray, rows: int, h_count: int) -> np.ndarray:
    """Rows ``y[:rows]`` and ``h0..h{h_count-1}`` at α_y, as a batch (n, rows + h_count)."""
    y = np.asarray(y, dtype=float)
    if y.ndim == 1:
        y = y[:, None]
    heights = problem.heights(y[1])
    return np.ascontiguousarray(np.column_stack([y[:rows].T, heights[:, :h_count]]))


def reduced_rhs(problem: VariationalProblem, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``f(y)`` (6, n) and ``∂f/∂y`` (6, 6, n) of the reduced Euler–Lagrange system."""
    y = np.asarray(y, dtype=float).reshape(6, -1)
    out = _native().rhs(_inputs(problem, y, 6, 4), problem.params)
    n = y.shape[1]
    return out[:, :6].T, out[:, 6:].reshape(n, 6, 6).transpose(1, 2, 0)


def reduced_pencil(problem: VariationalProblem, y: np.ndarray):
    """``M`` (2, 2, n), ``r`` (2, n), ``μ'`` (n) and ``∂(M, r, μ')/∂y`` (7, 6, n)."""
    y = np.asarray(y, float).reshape(6, -1)
    out = _native().pencil(_inputs(problem, y, 6, 4), problem.params).T
    return out[:4].reshape(2, 2, -1), out[4:6], out[6], out[7:].reshape(7, 6, -1)


def reduced_quantities(problem: VariationalProblem, y: np.ndarray) -> dict[str, np.ndarray]:
    """Λ, the free-end quantity, the momenta and the Legendre data along states y."""
    fn = _native().lagrangian
    out = fn(_inputs(problem, np.asarray(y, float).reshape(6, -1), 6, 2), problem.params)
    return dict(zip(fn.outputs, out.T))


def reduced_boundary(problem: VariationalProblem, y: np.ndarray):
    """``(p_x, p_y, p'_x, p'_y, free_end)`` and their derivatives in ``y[:5]`` (5, 5)."""
    fn = _native().boundary
    out = fn(_inputs(problem, np.asarray(y, float).reshape(6, 1), 5, 3), problem.params)[0]
    return out[:5], out[5:].reshape(5, 5)


# --- conditions -----------------------------------------------------------------------


@dataclass(frozen=True)
class Condition:
    """One condition of the paper's problem and what became of it.

    ``status`` is ``kept`` (imposed), ``implied`` (holds on every solution that meets
    the kept ones), ``dropped`` (not imposed; its value at the solution is reported) or
    ``added`` (imposed, not in the paper).
    """

    name: str
    status: str
    reason: str
    value: float | None = None

    def to_dict(self) -> dict[str, Any]:
        return {"condition": self.name, "status": self.status, "reason": self.reason,
                "value": self.value}


# --- the singular start ---------------------------------------------------------------


@dataclass(frozen=True)
class SingularStart:
    """The local solution of the reduced system at a singular start.

    When O lies on the vertical through the start (``α_x(0) = O_x``; the tangent there is
    horizontal), the lever ``ℓ`` vanishes at t = 0 for every κ, so ``M(y(0)) = 0``: the
    start is a singular point of ``M (v', κ')ᵀ = r``. A solution with finite v', κ'
    needs ``r(y(0)) = 0`` (two conditions: they fix κ(0), one of two roots, and μ(0));
    then ``y = y0 + y1 t + …`` with ``y1`` from ``M1(y1)·(v1, κ1) = r1(y1)``, and the
    perturbations behave as ``t^λ`` with λ the eigenvalues of
    ``K = M1⁻¹ (∂r/∂Y − (∂M/∂Y)·Y1)`` (Y = (v, κ)): modes with λ > 0 are free, those
    with λ ≤ 0 would be unbounded at t = 0 and are suppressed (docs/variational.md §5).
    """

    y0: np.ndarray
    y1: np.ndarray
    y2: np.ndarray
    exponents: np.ndarray
    suppressed: np.ndarray  # rows: left eigenvectors of the exponents λ ≤ 0
    free_modes: np.ndarray  # columns: right eigenvectors of the exponents λ > 0
    curvature_roots: tuple[float, ...]

    @property
    def suppressed_count(self) -> int:
        return int(self.suppressed.shape[0])

    def predict(self, t: float) -> np.ndarray:
        """The local solution's state at a small time t (its free modes set to zero)."""
        return self.y0 + self.y1 * t + 0.5 * self.y2 * t**2

    def predict_rate(self, t: float) -> np.ndarray:
        return self.y1 + self.y2 * t

    def to_dict(self) -> dict[str, Any]:
        return {"state": dict(zip(STATE_NAMES, self.y0.tolist())),
                "rate": dict(zip(STATE_NAMES, self.y1.tolist())),
                "exponents": [float(e) for e in self.exponents],
                "free_modes": int(self.free_modes.shape[1]),
                "suppressed_modes": self.suppressed_count,
                "curvature_roots": list(self.curvature_roots)}


def start_is_singular(problem: VariationalProblem) -> bool:
    """Whether O is on the vertical through the start (the lever vanishes there)."""
    x0, _ = problem.start_feet()
    scale = max(problem.height, abs(problem.origin[1]), 1.0)
    return abs(x0 - problem.origin[0]) <= 1e-9 * scale


def _start_curvatures(problem: VariationalProblem, speed_of: Callable[[np.ndarray], np.ndarray]
                      ) -> list[tuple[float, float, float]]:
    """Roots (κ, v, μ) of ``r(y(0)) = 0`` at the start, with ``v = speed_of(κ)``."""
    x0, y0 = problem.start_feet()
    h0 = float(problem.heights(y0)[0, 0])
    limit = 0.98 / h0

    def residual(kappa: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        kappa = np.atleast_1d(kappa)
        v = speed_of(kappa)
        zero = np.zeros_like(kappa)
        y = pack_state(alpha_x=x0 + zero, alpha_y=y0 + zero, theta=zero, v=v, kappa=kappa,
                       mu=zero)
        _, r, _, _ = reduced_pencil(problem, y)
        mu = r[0] / v  # r1 = (r1 at μ = 0) − μ v
        return r[1] + mu * v * kappa, v, mu

    grid = np.linspace(-limit, limit, 2001)
    values, _, _ = residual(grid)
    roots = []
    for i in np.flatnonzero(np.sign(values[:-1]) * np.sign(values[1:]) < 0):
        a, b = grid[i], grid[i + 1]
        fa = values[i]
        for _ in range(100):  # bisection: robust, and the bracket is narrow
            mid = 0.5 * (a + b)
            fm = residual(mid)[0][0]
            if np.sign(fm) == np.sign(fa):
                a, fa = mid, fm
            else:
                b = mid
            if b - a < 1e-15 * max(1.0, abs(a)):
                break
        kappa = 0.5 * (a + b)
        _, v, mu = residual(kappa)
        roots.append((float(kappa), float(v[0]), float(mu[0])))
    return roots


def _pencil_rate(d: np.ndarray, y1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """dM/dt and dr/dt at the singular start along the rate y1 (``d``: the pencil's
    derivatives in y there)."""
    return (d[:4] @ y1).reshape(2, 2), d[4:6] @ y1


def _first_order_rate(d: np.ndarray, base: np.ndarray) -> np.ndarray:
    """``Y1 = (v'(0), κ'(0))`` of the local solution at the singular start, the rate
    ``y1 = base + (0, 0, 0, Y1, 0)``: Newton on ``M1(Y1) Y1 − r1(Y1) = 0``."""
    big_y = np.zeros(2)
    for _ in range(60):
        m1, r1 = _pencil_rate(d, base + np.array([0, 0, 0, big_y[0], big_y[1], 0]))
        residual = m1 @ big_y - r1
        jac = m1 + np.column_stack([d[:4, 3 + k].reshape(2, 2) @ big_y for k in range(2)]) \
            - d[4:6, 3:5]
        step = np.linalg.solve(jac, residual)
        big_y = big_y - step
        if np.max(np.abs(step)) <= 1e-12 * (1 + np.max(np.abs(big_y))):
            return big_y
    raise SolverError("the local solution at the singular start does not exist "
                      "(no first-order rate solves M1 Y1 = r1)")


def singular_start(problem: VariationalProblem, branch: str = "up",
                   start_speed: float | None = None) -> SingularStart:
    """The local solution at a singular start (see :class:`SingularStart`).

    ``start_speed`` fixes the feet speed v(0); ``None`` imposes the paper's
    ``|p'(0)| = v0``, i.e. ``v(0)(1 − h κ(0)) = v0``.
    """
    x0, y0 = problem.start_feet()
    h0 = float(problem.heights(y0)[0, 0])
    if start_speed is None:
        def speed_of(kappa):
            return problem.v0 / (1 - h0 * np.asarray(kappa))
    else:
        def speed_of(kappa):
            return np.full_like(np.asarray(kappa, dtype=float), start_speed)
    roots = _start_curvatures(problem, speed_of)
    if not roots:
        raise SolverError("the start is a singular point of the Euler-Lagrange system "
                          "(O is on the vertical through it) and no initial curvature makes "
                          "the solution regular there (r(y(0)) = 0 has no root)")
    kappa0, v0, mu0 = max(roots) if branch == "up" else min(roots)
    state0 = np.array([x0, y0, 0.0, v0, kappa0, mu0])
    _, _, mu_dot, d = reduced_pencil(problem, state0)
    d = d[:, :, 0]
    mu_dot = float(mu_dot[0])
    base = np.array([v0, 0.0, v0 * kappa0, 0.0, 0.0, mu_dot])
    big_y = _first_order_rate(d, base)
    y1 = base + np.array([0, 0, 0, big_y[0], big_y[1], 0])
    m1, _ = _pencil_rate(d, y1)
    k_matrix = np.linalg.solve(m1, d[4:6, 3:5] - np.column_stack(
        [d[:4, 3 + j].reshape(2, 2) @ big_y for j in range(2)]))
    exponents, right = np.linalg.eig(k_matrix)
    if np.any(np.abs(exponents.imag) > 1e-12 * np.abs(exponents).max()):
        raise SolverError(f"the singular start has complex exponents {exponents}; this "
                          "case is not handled")
    exponents, right = exponents.real, right.real
    left = np.linalg.inv(right)
    order = np.argsort(exponents)[::-1]
    exponents, right, left = exponents[order], right[:, order], left[order]
    keep = exponents > 0
    # y'' for α, θ and μ (the (v, κ) part is first order only: its t² term is a free
    # mode's business when an exponent is near 2, and decays otherwise).
    v1, k1 = big_y
    y2 = np.zeros(6)
    y2[0], y2[1] = _feet_jet(0.0, v0, kappa0, v1)[2:, 0]
    y2[2] = v1 * kappa0 + v0 * k1
    y2[5] = float(d[6] @ y1)
    return SingularStart(state0, y1, y2, exponents, left[~keep], right[:, keep],
                         tuple(sorted(k for k, _, _ in roots)))


# --- the full integrand: boundary-value problem ---------------------------------------


@dataclass(frozen=True)
class _FullPlan:
    """What the full-integrand BVP imposes (rows of ``bc``) and what it solves for."""

    free_time: bool
    speed_kept: bool       # |p'(0)| = v0 imposed
    natural: bool          # p1_x(T) = 0 imposed (as μ(T) = 0, θ(T) = π/2 being imposed)
    transversality: bool   # free_end(T) = 0 imposed
    singular: SingularStart | None
    speed_param: bool      # v(0) is an unknown parameter (singular start, speed not kept)
    s0: float              # the scaled start time

    @property
    def parameter_names(self) -> tuple[str, ...]:
        return (("T",) if self.free_time else ()) + (("v_start",) if self.speed_param else ())


def _plan_full(problem: VariationalProblem, options: SolverOptions) -> tuple[_FullPlan, list]:
    """Count the conditions of the full-integrand problem and decide which to impose."""
    free = problem.free_end_time
    natural = problem.conditions == "natural"
    notes: list[str] = []
    if not start_is_singular(problem):
        plan = _FullPlan(free, not natural, natural, free, None, False, 0.0)
        return plan, notes
    local = singular_start(problem, options.branch)
    suppressed = local.suppressed_count
    # rows: 4 at the start (α, θ, μ) + suppressed modes + 2 at the end (+ natural);
    # unknowns: 6 + (T) + (v(0) when the speed condition is not imposed).
    rows = 6 + suppressed + int(natural)
    for speed_param in ((True,) if natural else (False, True)):
        if rows == 6 + int(free) + int(speed_param):
            if speed_param and not natural:
                notes.append("speed")
            return _FullPlan(free, not speed_param, natural, False, local, speed_param,
                             options.singular_offset), notes
    raise SolverError(
        f"the start is a singular point of the Euler-Lagrange system (O is on the vertical "
        f"through it): the local solution has {local.free_modes.shape[1]} free mode(s) "
        f"(exponents {', '.join(f'{e:.4g}' for e in local.exponents)}), so the "
        f"{'free' if free else 'fixed'}-end-time problem with the "
        f"{problem.conditions} conditions is {'over' if rows > 6 + free + 1 else 'under'}"
        f"-determined ({rows} conditions for {6 + int(free)} + 1 unknowns at most); "
        + ("give a free end time" if not free else "give a fixed end time"))


def _guess_full(problem: VariationalProblem, ride: BaselineRide, end_time: float,
                s: np.ndarray) -> np.ndarray:
    """The baseline ride, run in the time ``end_time``, as a first guess on the mesh s."""
    state = ride.state(s * ride.time_to_lip)
    state["v"] = np.maximum(state["v"] * ride.time_to_lip / end_time, 1e-3)
    y = pack_state(mu=np.zeros_like(s), **state)
    # μ from the θ equation along the guess: μ v = r1(μ = 0) − [M (v', κ')]_1.
    m, r, _, _ = reduced_pencil(problem, y)
    t = s * end_time
    dv, dk = np.gradient(y[3], t), np.gradient(y[4], t)
    with np.errstate(divide="ignore", invalid="ignore"):
        mu = (r[0] - m[0, 0] * dv - m[0, 1] * dk) / y[3]
    y[5] = np.where(np.isfinite(mu), mu, 0.0)
    return y


def _full_bvp(problem: VariationalProblem, plan: _FullPlan, end_time: float | None):
    """``fun, fun_jac, bc, bc_jac`` of the full-integrand BVP in scaled time s."""
    free = plan.free_time

    def times(p):
        return p[0] if free else end_time

    def fun(s, y, p):
        f, _ = reduced_rhs(problem, y)
        return times(p) * f

    def fun_jac(s, y, p):
        f, jac = reduced_rhs(problem, y)
        big_t = times(p)
        df_dp = np.zeros((6, len(p), y.shape[1]))
        if free:
            df_dp[:, 0, :] = f
        return big_t * jac, df_dp

    def start_rows(ya, p):
        if plan.singular is None:
            return _regular_start_rows(problem, plan, ya, len(p))
        return _singular_start_rows(problem, plan, ya, p, times)

    def bc(ya, yb, p):
        return np.concatenate([start_rows(ya, p)[0], _full_end_rows(problem, plan, yb, len(p))[0]])

    def bc_jac(ya, yb, p):
        a_rows, a_dya, a_dp = start_rows(ya, p)
        b_rows, b_dyb, b_dp = _full_end_rows(problem, plan, yb, len(p))
        d_ya = np.vstack([a_dya, np.zeros((len(b_rows), 6))])
        d_yb = np.vstack([np.zeros((len(a_rows), 6)), b_dyb])
        d_p = np.vstack([a_dp, b_dp])
        return (d_ya, d_yb, d_p) if len(p) else (d_ya, d_yb)

    return fun, fun_jac, bc, bc_jac


def _regular_start_rows(problem: VariationalProblem, plan: _FullPlan, ya: np.ndarray,
                        k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The start conditions off a singular start (p(0) = p_start, p_y'(0) = 0 and, if
    kept, |p'(0)| = v0): residuals and their derivatives in ya and the k parameters."""
    x_start, y_start = problem.start_com_point()
    values, jac = reduced_boundary(problem, ya)
    rows = [values[0] - x_start, values[1] - y_start, values[3]]
    d_rows = [jac[0], jac[1], jac[3]]
    if plan.speed_kept:
        rows.append(values[2] - problem.v0)
        d_rows.append(jac[2])
    d_ya = np.zeros((len(rows), 6))
    d_ya[:, :5] = np.array(d_rows)
    return np.array(rows), d_ya, np.zeros((len(rows), k))


def _local_solution(problem: VariationalProblem, plan: _FullPlan, p: np.ndarray
                    ) -> SingularStart:
    """The local solution at the singular start; recomputed for the start speed p[-1]
    when that speed is an unknown (on the branch of the plan's curvature)."""
    if not plan.speed_param:
        return plan.singular
    return singular_start(problem, "up" if plan.singular.y0[4] >= max(
        plan.singular.curvature_roots) else "down", start_speed=p[-1])


def _singular_start_rows(problem: VariationalProblem, plan: _FullPlan, ya: np.ndarray,
                         p: np.ndarray, times: Callable[[np.ndarray], float]
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The start conditions at t0 = s0 T after a singular start: α, θ, μ on the local
    solution and no suppressed mode; residuals and their derivatives in ya and p (d/dT
    through t0, d/dv(0) by a central difference)."""
    k = len(p)
    t0 = plan.s0 * times(p)

    def residual(p_local):
        loc = _local_solution(problem, plan, p_local)
        t_local = plan.s0 * times(p_local)
        predicted = loc.predict(t_local)
        diff = ya - predicted
        rows = [diff[0], diff[1], diff[2], diff[5]]
        big = ya[3:5] - (loc.y0[3:5] + loc.y1[3:5] * t_local)
        rows += list(loc.suppressed @ big)
        return np.array(rows), loc

    rows, loc = residual(p)
    n_rows = len(rows)
    d_ya = np.zeros((n_rows, 6))
    for i, j in enumerate((0, 1, 2, 5)):
        d_ya[i, j] = 1.0
    d_ya[4:, 3:5] = loc.suppressed
    d_p = np.zeros((n_rows, k))
    if plan.free_time:
        rate = loc.predict_rate(t0)
        d_t = -np.array([rate[0], rate[1], rate[2], rate[5]] + list(
            loc.suppressed @ loc.y1[3:5])) * plan.s0
        d_p[:, 0] = d_t
    if plan.speed_param:
        step = 1e-6 * max(1.0, abs(p[-1]))
        up, down = np.array(p, float), np.array(p, float)
        up[-1] += step
        down[-1] -= step
        d_p[:, -1] = (residual(up)[0] - residual(down)[0]) / (2 * step)
    return rows, d_ya, d_p


def _full_end_rows(problem: VariationalProblem, plan: _FullPlan, yb: np.ndarray, k: int
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The end conditions (α_y(T) = H, θ(T) = π/2, and μ(T) = 0 or the transversality
    condition where imposed): residuals and their derivatives in yb and the k parameters."""
    rows = [yb[1] - problem.height, yb[2] - HALF_PI]
    d_yb = np.zeros((2, 6))
    d_yb[0, 1] = d_yb[1, 2] = 1.0
    d_rows = list(d_yb)
    if plan.natural:
        rows.append(yb[5])
        d_rows.append(np.eye(6)[5])
    if plan.transversality:
        values, jac = reduced_boundary(problem, yb)
        rows.append(values[4])
        d_rows.append(np.concatenate([jac[4], [0.0]]))
    return np.array(rows), np.array(d_rows), np.zeros((len(rows), k))


def _solve_bvp(fun, fun_jac, bc, bc_jac, s, y, p, options: SolverOptions):
    """``solve_bvp`` with or without unknown parameters (scipy's calls differ)."""
    p = np.asarray(p, dtype=float)
    kwargs = dict(tol=options.tol, max_nodes=options.max_nodes,
                  bc_tol=options.bc_tol if options.bc_tol is not None else options.tol)
    with np.errstate(all="ignore"):
        if p.size:
            return solve_bvp(fun, bc, s, y, p=p, fun_jac=fun_jac, bc_jac=bc_jac, **kwargs)
        empty = np.zeros(0)
        return solve_bvp(lambda x, z: fun(x, z, empty), lambda a, b: bc(a, b, empty), s, y,
                         fun_jac=lambda x, z: fun_jac(x, z, empty)[0],
                         bc_jac=lambda a, b: bc_jac(a, b, empty), **kwargs)


# --- the Taylor integrand -------------------------------------------------------------


def default_expansion_point(problem: VariationalProblem, fraction: float = 0.5
                            ) -> tuple[float, ...]:
    """The baseline ride's feet position and velocity at ``fraction`` of its time, with
    the centripetal part v²κN of its acceleration: ``x1..x6 = (α, α', α'')``.

    The paper's expansion point is lost. Its natural reading, the start state (what
    ``halfpipe derive`` expands about), is degenerate here: with O above the start the
    lever vanishes there, so τ's Hessian has no α'' block and no α'α'' coupling and the
    Euler–Lagrange system drops to order 4 (docs/variational.md §4). Half-way through the
    baseline ride the system has order 6 with moderate exponents.

    α'' leaves out the ride's tangential v'T (v' = Rθ'' < 0 as the ride climbs), so the
    point is not quite on the ride; the Taylor results in docs/ are expanded here.
    """
    ride = guess_ride(problem)
    state = ride.state(np.array([fraction * ride.time_to_lip]))
    jet = _feet_jet(state["theta"], state["v"], state["kappa"], 0.0)[:, 0]
    return (float(state["alpha_x"][0]), float(state["alpha_y"][0]), *map(float, jet))


def _jet_map(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(α_x, α_y, θ, v, κ)`` from ``x = (α, α', α'')`` (6, n), and its Jacobian (5, 6, n)."""
    vx, vy, ax, ay = x[2], x[3], x[4], x[5]
    speed = np.hypot(vx, vy)
    theta = np.arctan2(vy, vx)
    cross = vx * ay - vy * ax
    kappa = cross / speed**3
    tx, ty = vx / speed, vy / speed
    nx, ny = -ty, tx
    jac = np.zeros((5, 6, x.shape[1]))
    jac[0, 0] = jac[1, 1] = 1.0
    jac[2, 2], jac[2, 3] = nx / speed, ny / speed            # dθ/dα' = N/v
    jac[3, 2], jac[3, 3] = tx, ty                            # dv/dα' = T
    jac[4, 2] = ay / speed**3 - 3 * cross * tx / speed**4    # dκ/dα'
    jac[4, 3] = -ax / speed**3 - 3 * cross * ty / speed**4
    jac[4, 4], jac[4, 5] = nx / speed**2, ny / speed**2      # dκ/dα'' = N/v²
    return np.vstack([x[0], x[1], theta, speed, kappa]), jac


@dataclass(frozen=True)
class TaylorSystem:
    """The Euler–Lagrange equations of the Taylor polynomial τ_T as ``Y' = A Y + c``.

    ``Σ A_n α^(n) + b = 0`` (``hp_taylor_el_coefficients``) projected on
    ``e_t = a'/|a'|`` and ``n = M e_t``: with ``u = α·e_t``, ``w = α·n``, ``A4 = k nnᵀ``
    and ``A3 = c M``, the t-row holds ``a_tt u'' − c w'''`` and lower terms, the n-row
    ``k w'''' + c u'''`` and lower. The t-row, its derivative and the n-row are solved
    either for (u'', u''', w'''') with the state ``Y = (u, u', w, w', w'', w''')`` (pivot
    ``a_tt = e_tᵀA2 e_t``), or for (w''', u''', w'''') with ``Y = (u, u', u'', w, w', w'')``
    (pivot c); both need ``k a_tt + c² ≠ 0`` (det P(s) of degree 6). The better
    conditioned choice is kept (:attr:`pivot`, :attr:`state_names`).

    ``jet`` maps ``(Y, 1)`` to ``(α, α', α'', α''')``: ``jet @ [Y; 1]`` has shape (8,).
    """

    point: np.ndarray
    value: float
    gradient: np.ndarray
    hessian: np.ndarray
    coefficients: np.ndarray  # (5, 2, 2): A0..A4
    constant_el: np.ndarray   # b
    basis: np.ndarray         # columns e_t, n
    matrix: np.ndarray        # A (6, 6)
    constant: np.ndarray      # c (6)
    jet: np.ndarray           # (8, 7)
    k: float
    c: float
    a_tt: float
    pivot: str = "a_tt"

    @property
    def state_names(self) -> tuple[str, ...]:
        """(u, u', w, w', w'', w''') for the pivot a_tt, (u, u', u'', w, w', w'') for c."""
        return TAYLOR_STATE_NAMES if self.pivot == "a_tt" else TAYLOR_STATE_NAMES_C

    @property
    def order(self) -> int:
        """The differential order of the system (6 when regular)."""
        return 6

    @property
    def exponents(self) -> np.ndarray:
        return np.linalg.eigvals(self.matrix)

    def augmented(self) -> np.ndarray:
        """``[[A, c], [0, 0]]``: ``[Y(t); 1] = expm(t · augmented) [Y(0); 1]``."""
        top = np.hstack([self.matrix, self.constant[:, None]])
        return np.vstack([top, np.zeros((1, 7))])

    def closed_form(self, y0: np.ndarray, t: np.ndarray) -> np.ndarray:
        """The solution from ``Y(0) = y0`` at times t by the matrix exponential: (6, n)."""
        base = self.augmented()
        start = np.append(np.asarray(y0, float), 1.0)
        return np.column_stack([(expm(base * ti) @ start)[:6] for ti in np.atleast_1d(t)])

    def alpha_jet(self, y: np.ndarray) -> np.ndarray:
        """``(α, α', α'', α''')`` (8, n) from states y (6, n)."""
        y = np.asarray(y, float).reshape(6, -1)
        return self.jet @ np.vstack([y, np.ones((1, y.shape[1]))])

    def integrand(self, x: np.ndarray) -> np.ndarray:
        """τ_T at points x = (α, α', α'') (6, n)."""
        delta = np.asarray(x, float).reshape(6, -1) - self.point[:, None]
        return (self.value + self.gradient @ delta
                + 0.5 * np.einsum("in,ij,jn->n", delta, self.hessian, delta))

    def momenta(self, y: np.ndarray) -> dict[str, np.ndarray]:
        """p1, p2 and the free-end quantity of τ_T along states y; with d(·)/dY (…, 6, n)."""
        y = np.asarray(y, float).reshape(6, -1)
        ext = np.vstack([y, np.ones((1, y.shape[1]))])
        jets = self.jet @ ext                       # (8, n)
        x, xdot = jets[:6], jets[2:8]
        dx, dxdot = self.jet[:6, :6], self.jet[2:8, :6]
        grad = self.gradient[:, None] + self.hessian @ (x - self.point[:, None])  # (6, n)
        hess = self.hessian
        p2 = grad[4:6]
        p1 = grad[2:4] - hess[4:6] @ xdot
        tau = self.integrand(x)
        free_end = tau - np.sum(p1 * x[2:4], axis=0) - np.sum(p2 * x[4:6], axis=0)
        d_tau = grad.T @ dx                          # (n, 6)
        d_p2 = hess[4:6] @ dx                        # (2, 6)
        d_p1 = hess[2:4] @ dx - hess[4:6] @ dxdot    # (2, 6)
        d_free = (d_tau - np.einsum("in,ij->nj", x[2:4], d_p1) - p1.T @ dx[2:4]
                  - np.einsum("in,ij->nj", x[4:6], d_p2) - p2.T @ dx[4:6])
        return {"p1": p1, "p2": p2, "free_end": free_end, "d_free_end": d_free.T,
                "d_p1": d_p1}


def taylor_system(problem: VariationalProblem, point: Sequence[float] | None = None
                  ) -> TaylorSystem:
    """Assemble :class:`TaylorSystem` from ``hp_taylor_data`` and
    ``hp_taylor_el_coefficients`` at the expansion point (default
    :func:`default_expansion_point`). Raises SolverError if the point is degenerate."""
    a = np.array(point if point is not None else (
        problem.expansion_point or default_expansion_point(problem)), dtype=float)
    speed = math.hypot(a[2], a[3])
    if speed < 1e-9:
        raise InputError("expansion point: the feet velocity (x3, x4) is zero there; tau is "
                         "singular where |alpha'| = 0")
    native = _native()
    heights = problem.heights(a[1])[0, :4]
    inputs = np.concatenate([a, heights])
    data = native.taylor_data(inputs, problem.params)
    el = native.taylor_el(inputs, problem.params)
    torque = native.torque(np.concatenate([a, heights[:2]]), problem.params)
    if not (np.all(np.isfinite(data)) and np.all(np.isfinite(el))):
        raise SolverError("the Taylor data of tau are not finite at the expansion point")
    denominator = torque[native.torque.outputs.index("curvature_denominator")]
    coefficients = el[:20].reshape(5, 2, 2)
    e_t = a[2:4] / speed
    e_n = np.array([-e_t[1], e_t[0]])
    basis = np.column_stack([e_t, e_n])
    hat = np.einsum("ji,njk,kl->nil", basis, coefficients, basis)
    k_value, c_value, a_tt = _taylor_leading_terms(hat, denominator)
    equations = _taylor_equations(hat, basis.T @ el[20:22], k_value, c_value)
    pivot, matrix_and_constant, jet = _first_order_form(equations, e_t, e_n)
    return TaylorSystem(a, float(data[0]), data[1:7].copy(), data[7:].reshape(6, 6).copy(),
                        coefficients, el[20:22].copy(), basis, matrix_and_constant[:, :6],
                        matrix_and_constant[:, 6], jet, float(k_value), float(c_value),
                        float(a_tt), pivot)


def _taylor_leading_terms(hat: np.ndarray, denominator: float) -> tuple[float, float, float]:
    """``k``, ``c`` and ``a_tt`` of the coefficients ``A0..A4`` in the (e_t, n) basis
    (``hat``, (5, 2, 2)); SolverError where the system has order < 6 (``k a_tt + c² = 0``)
    or τ's curvature denominator vanishes."""
    scale = max(np.abs(hat[2]).max(), 1e-300)
    k_value = hat[4, 1, 1]
    c_value = 0.5 * (hat[3, 1, 0] - hat[3, 0, 1])
    a_tt = hat[2, 0, 0]
    leading = k_value * a_tt + c_value**2
    if abs(leading) <= 1e-12 * scale**2 or abs(denominator) < 1e-9:
        raise SolverError(
            "the Taylor integrand is degenerate at this expansion point: "
            f"a_tt = {a_tt:.3g}, c = {c_value:.3g}, k a_tt + c^2 = {leading:.3g} "
            f"(|A2| = {scale:.3g}), 1 - h kappa - h_sigma^2/2 = {denominator:.3g}; its "
            "Euler-Lagrange system has order < 6 there and cannot take the problem's "
            "conditions (a start state below O is such a point: the lever of the "
            "centripetal force vanishes there)")
    return k_value, c_value, a_tt


#: Index of the constant 1 in the linear forms of :func:`_taylor_equations`.
_ONE = 10


def _taylor_equations(hat: np.ndarray, b_hat: np.ndarray, k_value: float, c_value: float
                      ) -> np.ndarray:
    """The t-row, its derivative and the n-row of ``Σ A_n α^(n) + b = 0`` as linear forms
    (3, 11) over u, u', ..., u'''', w, ..., w'''', 1, with the structure of A_n in the
    (e_t, n) basis imposed: A4 = diag(0, k), A3 = c M (A1 is antisymmetric already)."""
    hat = hat.copy()
    hat[4] = [[0.0, 0.0], [0.0, k_value]]
    hat[3] = [[0.0, -c_value], [c_value, 0.0]]

    def row(r: int) -> np.ndarray:
        form = np.zeros(11)
        form[0:5] = hat[:, r, 0]
        form[5:10] = hat[:, r, 1]
        form[_ONE] = b_hat[r]
        return form

    def derivative(form: np.ndarray) -> np.ndarray:
        out = np.zeros(11)
        out[1:5], out[6:10] = form[0:4], form[5:9]
        return out

    t_row, n_row = row(0), row(1)
    return np.array([t_row, derivative(t_row), n_row])


def _first_order_form(equations: np.ndarray, e_t: np.ndarray, e_n: np.ndarray
                      ) -> tuple[str, np.ndarray, np.ndarray]:
    """``Y' = A Y + c`` from the three equations: the pivot, ``[A | c]`` (6, 7) and the jet
    map (8, 7) to (α, α', α'', α''').

    Two choices of state: solve the t-row for u'' (pivot a_tt) or for w''' (pivot c); the
    one whose eigenvector matrix is better conditioned is kept (a_tt is tiny where the
    lever is small)."""
    choices = {"a_tt": ((0, 1, 5, 6, 7, 8), (2, 3, 9)), "c": ((0, 1, 2, 5, 6, 7), (8, 3, 9))}
    best = None
    for pivot, (state, unknown) in choices.items():
        block = equations[:, unknown]
        if np.linalg.cond(block) > 1e12:
            continue
        solved = -np.linalg.solve(block, equations[:, list(state) + [_ONE]])  # (3, 7)
        forms = {symbol: np.eye(7)[i] for i, symbol in enumerate(state)}
        forms.update({symbol: solved[i] for i, symbol in enumerate(unknown)})
        matrix_and_constant = np.array([forms[symbol + 1] for symbol in state])
        jet = np.zeros((8, 7))
        for order in range(4):
            jet[2 * order:2 * order + 2] = (np.outer(e_t, forms[order])
                                            + np.outer(e_n, forms[5 + order]))
        eigenvectors = np.linalg.eig(matrix_and_constant[:, :6])[1]
        conditioning = np.linalg.cond(eigenvectors)
        if best is None or conditioning < best[0]:
            best = (conditioning, pivot, matrix_and_constant, jet)
    if best is None:  # pragma: no cover - excluded by the degeneracy check
        raise SolverError("the Taylor system cannot be put in first-order form")
    _, pivot, matrix_and_constant, jet = best
    return pivot, matrix_and_constant, jet


def _taylor_guess(problem: VariationalProblem, system: TaylorSystem, ride: BaselineRide,
                  end_time: float, s: np.ndarray) -> np.ndarray:
    """The baseline ride, run in the time ``end_time``, in the Taylor state Y."""
    scale = ride.time_to_lip / end_time  # run faster by scale: alpha' by scale, alpha'' by scale²
    at = ride.at(ride.theta_at(s * ride.time_to_lip))
    alpha = np.vstack([at["feet_x"], at["feet_y"]])
    d1 = scale * np.vstack([at["feet_vx"], at["feet_vy"]])
    d2 = scale**2 * np.vstack([at["feet_ax"], at["feet_ay"]])
    d3 = np.gradient(d2, s * end_time, axis=1)
    e_t, e_n = system.basis[:, 0], system.basis[:, 1]
    if system.pivot == "a_tt":
        return np.vstack([e_t @ alpha, e_t @ d1, e_n @ alpha, e_n @ d1, e_n @ d2, e_n @ d3])
    return np.vstack([e_t @ alpha, e_t @ d1, e_t @ d2, e_n @ alpha, e_n @ d1, e_n @ d2])


def _taylor_bvp(problem: VariationalProblem, system: TaylorSystem, free: bool,
                natural: bool, end_time: float | None):
    """``fun, fun_jac, bc, bc_jac`` of the Taylor BVP in scaled time s."""
    x_start, y_start = problem.start_com_point()
    matrix, constant, jet = system.matrix, system.constant, system.jet

    def times(p):
        return p[0] if free else end_time

    def fun(s, y, p):
        return times(p) * (matrix @ y + constant[:, None])

    def fun_jac(s, y, p):
        m = y.shape[1]
        df_dy = np.repeat((times(p) * matrix)[:, :, None], m, axis=2)
        df_dp = np.zeros((6, len(p), m))
        if free:
            df_dp[:, 0, :] = matrix @ y + constant[:, None]
        return df_dy, df_dp

    def start_rows(ya):
        x = system.alpha_jet(ya)[:6]
        q, dq = _jet_map(x)
        values, jac = reduced_boundary(problem, np.append(q[:, 0], 0.0))
        d_values = jac @ dq[:, :, 0] @ jet[:6, :6]
        rows = [values[0] - x_start, values[1] - y_start, values[3]]
        d_rows = [d_values[0], d_values[1], d_values[3]]
        if not natural:
            rows.append(values[2] - problem.v0)
            d_rows.append(d_values[2])
        return np.array(rows), np.array(d_rows)

    def end_rows(yb):
        jets = system.alpha_jet(yb)[:, 0]
        rows = [jets[1] - problem.height, jets[2]]
        d_rows = [jet[1, :6], jet[2, :6]]
        if natural or free:
            mom = system.momenta(yb)
            if natural:
                rows.append(mom["p1"][0, 0])
                d_rows.append(mom["d_p1"][0])
            if free:
                rows.append(mom["free_end"][0])
                d_rows.append(mom["d_free_end"][:, 0])
        return np.array(rows), np.array(d_rows)

    def bc(ya, yb, p):
        return np.concatenate([start_rows(ya)[0], end_rows(yb)[0]])

    def bc_jac(ya, yb, p):
        a_rows, a_d = start_rows(ya)
        b_rows, b_d = end_rows(yb)
        d_ya = np.vstack([a_d, np.zeros((len(b_rows), 6))])
        d_yb = np.vstack([np.zeros((len(a_rows), 6)), b_d])
        d_p = np.zeros((len(a_rows) + len(b_rows), len(p)))
        return (d_ya, d_yb, d_p) if len(p) else (d_ya, d_yb)

    return fun, fun_jac, bc, bc_jac


# --- shooting from a singular start (initial guess and diagnosis) ---------------------


@dataclass(frozen=True)
class _Shot:
    amplitude: float
    start_speed: float
    end_time: float | None       # time of the first vertical tangent (None: not reached)
    end_height: float | None
    solution: Any = field(repr=False, default=None)


def _shoot(problem: VariationalProblem, local: SingularStart, amplitude: float,
           t_max: float, t0: float = 1e-3) -> _Shot:
    """Integrate the reduced system from the singular start with one free mode set.

    The free mode's amplitude is its (v, κ) displacement at t = 0.1 s.
    """
    y0 = local.predict(t0)
    if local.free_modes.shape[1]:
        y0[3:5] += amplitude * local.free_modes[:, 0] * (t0 / 0.1) ** local.exponents[0]

    def fun(_t, y):
        return reduced_rhs(problem, y[:, None])[0][:, 0]

    def jac(_t, y):
        return reduced_rhs(problem, y[:, None])[1][:, :, 0]

    def vertical(_t, y):
        return y[2] - HALF_PI

    def runaway(_t, y):
        return min(30 * problem.v0 - abs(y[3]), y[3] - 1e-2 * problem.v0, 100 - abs(y[4]))

    vertical.terminal = runaway.terminal = True
    with np.errstate(all="ignore"):
        sol = solve_ivp(fun, (t0, t_max), y0, method="Radau", jac=jac, rtol=1e-7, atol=1e-7,
                        events=[vertical, runaway], dense_output=True)
    if len(sol.t_events[0]):
        return _Shot(amplitude, float(local.y0[3]), float(sol.t_events[0][0]),
                     float(sol.y_events[0][0][1]), sol)
    return _Shot(amplitude, float(local.y0[3]), None, None, sol)


def _shooting_scan(problem: VariationalProblem, local: SingularStart, t_max: float
                   ) -> tuple[_Shot | None, list[_Shot]]:
    """Scan the free mode's amplitude; return the shot whose first vertical tangent is
    nearest to H (refined by bisection where H is bracketed or at the family's edge)."""
    side = np.logspace(-6, 4, 21)
    amplitudes = np.concatenate([-side[::-1], [0.0], side])
    if local.free_modes.shape[1] == 0:
        amplitudes = np.zeros(1)
    shots = [_shoot(problem, local, a, t_max) for a in amplitudes]
    reached = [s for s in shots if s.end_height is not None]
    if not reached:
        return None, shots

    def gap(shot):
        return abs(shot.end_height - problem.height)

    best = min(reached, key=gap)
    index = shots.index(best)
    for neighbour in (index - 1, index + 1):
        if not 0 <= neighbour < len(shots):
            continue
        inside, outside = best, shots[neighbour]
        if outside.end_height is not None and (outside.end_height - problem.height) * (
                inside.end_height - problem.height) > 0:
            continue  # both reach a vertical tangent on the same side of H
        for _ in range(40):  # bisection: onto H if bracketed, else onto the family's edge
            mid = _shoot(problem, local, 0.5 * (inside.amplitude + outside.amplitude), t_max)
            if mid.end_height is not None and gap(mid) < gap(best):
                best = mid
            if mid.end_height is None or (mid.end_height - problem.height) * (
                    inside.end_height - problem.height) <= 0:
                outside = mid
            else:
                inside = mid
            if gap(best) < 1e-3 * problem.height or abs(inside.amplitude - outside.amplitude) \
                    <= 1e-12 * max(1.0, abs(inside.amplitude)):
                break  # a guess: solve_bvp does the rest
    return best, shots


# --- results --------------------------------------------------------------------------


@dataclass(frozen=True)
class EulerLagrangeResult:
    """A converged Euler–Lagrange extremal of the paper's functional (or of its Taylor
    polynomial), with the conditions it meets and what it looks like.

    ``state(t)`` evaluates the solver's (C¹, piecewise cubic) solution at times t: the
    reduced state (6, n) for the full integrand, the Taylor state Y (6, n) otherwise.
    """

    problem: VariationalProblem
    message: str
    iterations: int
    nodes: int
    max_residual: float
    bc_residual: float
    end_time: float
    end_time_rule: str
    conditions: tuple[Condition, ...]
    t: np.ndarray
    feet: np.ndarray
    com: np.ndarray
    theta: np.ndarray
    speed: np.ndarray
    kappa: np.ndarray
    objective: float
    free_end: np.ndarray
    momenta_end: dict[str, list[float]]
    legendre: dict[str, Any]
    shape: dict[str, Any]
    details: dict[str, Any]
    seconds: float
    state: Callable[[np.ndarray], np.ndarray] = field(repr=False)
    start_time: float = 0.0

    method = "euler-lagrange"
    converged = True

    @property
    def integrand(self) -> str:
        return self.problem.integrand

    @property
    def x(self) -> np.ndarray:
        """Feet x at the times :attr:`t` (m)."""
        return self.feet[0]

    @property
    def y(self) -> np.ndarray:
        """Feet y at the times :attr:`t` (m)."""
        return self.feet[1]

    @property
    def start(self) -> dict[str, Any]:
        """Where the path starts against where a ramp starts (:func:`start_report`)."""
        return start_report(self.problem, self.feet[:, 0], float(self.theta[0]))

    @property
    def starts_at_start(self) -> bool:
        """Whether the feet start at the start feet, heading +x (see :attr:`start`)."""
        return self.start["at_start"]

    def to_dict(self) -> dict[str, Any]:
        """The JSON form (plain lists and numbers)."""
        def floats(a):
            return [float(v) for v in np.asarray(a).ravel()]

        return {
            "method": self.method,
            "integrand": self.integrand,
            "converged": self.converged,
            "message": self.message,
            "iterations": self.iterations,
            "nodes": self.nodes,
            "residual": {"collocation_max": self.max_residual, "boundary_max": self.bc_residual},
            "end_time": self.end_time,
            "end_time_rule": self.end_time_rule,
            "free_end_time": self.problem.free_end_time,
            "objective": self.objective,
            "conditions": {status: [c.to_dict() for c in self.conditions if c.status == status]
                           for status in ("kept", "implied", "dropped", "added")},
            "path": {"t": floats(self.t), "x": floats(self.feet[0]), "y": floats(self.feet[1]),
                     "theta": floats(self.theta), "speed": floats(self.speed),
                     "kappa": floats(self.kappa)},
            "com": {"x": floats(self.com[0]), "y": floats(self.com[1])},
            "ramp": {"x": floats(self.feet[0]), "y": floats(self.feet[1])},
            "free_end": {"start": float(self.free_end[0]), "end": float(self.free_end[-1]),
                         "spread": float(np.ptp(self.free_end))},
            "momenta_end": self.momenta_end,
            "legendre": self.legendre,
            "shape": self.shape,
            "start": self.start,
            "details": self.details,
            "parameters": self.problem.to_dict(),
            "seconds": self.seconds,
        }


#: The path starts at the start when its first feet point is within this distance of the
#: start feet (m, times max(1, H)) and its heading within this angle of +x (rad). The
#: conditions at the start are met to solve_bvp's tolerances, far inside these.
START_TOLERANCE = 1e-6


def start_report(problem: VariationalProblem, feet: Sequence[float], theta: float
                 ) -> dict[str, Any]:
    """Does a path with first feet point ``feet`` and heading ``theta`` start where a ramp
    starts: the feet at :meth:`VariationalProblem.start_feet`, heading +x?

    ``p(0) = p_start`` and ``p_y'(0) = 0`` do not say so on their own: they also hold with
    the heading reversed, theta(0) = pi, and the feet above the CoM (``N`` points down, the
    rider upside down), at the height y with ``y - h(y) = p_start_y``. A solver can converge
    to that root; such a path is an extremal, but not one that starts at the start.
    """
    expected = problem.start_feet()
    distance = float(math.hypot(feet[0] - expected[0], feet[1] - expected[1]))
    heading_error = float(math.atan2(math.sin(theta), math.cos(theta)))
    at_start = bool(distance <= START_TOLERANCE * max(1.0, problem.height)
                    and abs(heading_error) <= START_TOLERANCE)
    note = None
    if not at_start:
        shown = [v if abs(v) > 1e-9 else 0.0
                 for v in (*feet, math.degrees(heading_error), *expected)]
        note = (f"the path does not start at the start: its feet start at ({shown[0]:.4g}, "
                f"{shown[1]:.4g}) m heading {shown[2]:.4g} deg, a ramp at ({shown[3]:.4g}, "
                f"{shown[4]:.4g}) m heading 0 deg (+x)")
        if math.cos(heading_error) < 0:
            note += ("; heading -x with the CoM below the feet, the rider upside down: the "
                     "other root of p(0) = p_start, p_y'(0) = 0")
    return {"at_start": at_start, "feet": [float(feet[0]), float(feet[1])],
            "heading": float(theta), "expected_feet": [float(v) for v in expected],
            "expected_heading": 0.0, "distance": distance, "heading_error": heading_error,
            "note": note}


def _shape(t, feet, theta, speed, kappa, height) -> dict[str, Any]:
    """Is the path ramp-like? Monotone height and heading, range, speed, curvature."""
    dy = np.diff(feet[1])
    dtheta = np.diff(theta)
    return {
        "height_monotone": bool(np.all(dy >= -1e-9)),
        "theta_monotone": bool(np.all(dtheta >= -1e-9)),
        "x_range": [float(feet[0].min()), float(feet[0].max())],
        "y_range": [float(feet[1].min()), float(feet[1].max())],
        "end": {"x": float(feet[0, -1]), "y": float(feet[1, -1]),
                "theta": float(theta[-1]), "vertical": bool(abs(theta[-1] - HALF_PI) < 1e-6)},
        "speed_range": [float(speed.min()), float(speed.max())],
        "kappa_range": [float(kappa.min()), float(kappa.max())],
        "reaches_height": bool(abs(feet[1, -1] - height) < 1e-6 * max(1.0, height)),
    }


def _exact_torque(problem: VariationalProblem, x: np.ndarray) -> dict[str, np.ndarray]:
    """τ, the CoM and the paper's curvature denominator at x = (α, α', α'') (6, n)."""
    fn = _native().torque
    heights = problem.heights(x[1])
    out = fn(np.ascontiguousarray(np.column_stack([x.T, heights[:, :2]])), problem.params)
    return dict(zip(fn.outputs, out.T))


def _jet_from_reduced(problem: VariationalProblem, y: np.ndarray,
                      dv: np.ndarray | None = None) -> np.ndarray:
    """x = (α, α', α'') (6, n) from reduced states (the emitted ``var_feet_jet``:
    α'' = v' T + v² κ N); v' from the system unless given."""
    if dv is None:
        dv = reduced_rhs(problem, y)[0][3]
    return np.vstack([y[0], y[1], _feet_jet(y[2], y[3], y[4], dv)])


def _feet_jet(theta, speed, kappa, speed_rate) -> np.ndarray:
    """α' and α'' (4, n) of the feet at tangent angles θ, speeds v, curvatures κ and
    speed rates v' (the emitted ``var_feet_jet``; arguments broadcast)."""
    columns = np.broadcast_arrays(*(np.atleast_1d(np.asarray(c, dtype=float))
                                    for c in (theta, speed, kappa, speed_rate)))
    return _native().feet_jet(np.column_stack([c.ravel() for c in columns])).T


def _quadrature(t0: float, t1: float, fun: Callable[[np.ndarray], np.ndarray],
                breaks: np.ndarray) -> float:
    """∫ fun dt over [t0, t1] by 8-point Gauss–Legendre on each mesh interval."""
    nodes, weights = np.polynomial.legendre.leggauss(8)
    edges = np.unique(np.clip(breaks, t0, t1))
    left, right = edges[:-1], edges[1:]
    mids, halves = 0.5 * (left + right), 0.5 * (right - left)
    points = (mids[:, None] + halves[:, None] * nodes[None, :]).ravel()
    values = fun(points).reshape(len(left), len(nodes))
    return float(np.sum(halves[:, None] * weights[None, :] * values))


# --- the solvers ----------------------------------------------------------------------


@dataclass(frozen=True)
class _Attempt:
    """One ``solve_bvp`` run and what it needs to be read back."""

    res: Any
    end_time: float | None      # fixed T (None when free)
    rule: str
    plan: _FullPlan | None = None
    system: TaylorSystem | None = None
    notes: tuple[str, ...] = ()
    shooting: dict[str, Any] | None = None

    def times(self) -> float:
        return float(self.res.p[0]) if self.end_time is None else self.end_time


def _end_time(problem: VariationalProblem, options: SolverOptions
              ) -> tuple[float | None, float, str]:
    """(fixed T or None, a guess of T, the rule that gave it)."""
    if problem.end_time is not None:
        return problem.end_time, problem.end_time, "given"
    if problem.free_end_time:
        ride = guess_ride(problem)
        return None, options.end_time_fraction * ride.time_to_lip, (
            "free (transversality); first guess "
            f"{options.end_time_fraction:g} x the baseline time to the lip")
    ride = baseline_ride(problem)
    value = options.end_time_fraction * ride.time_to_lip
    return value, value, (
        f"default: {options.end_time_fraction:g} x the baseline ride's time to the lip "
        f"without pumping ({ride.time_to_lip:.6g} s; circle of radius {ride.radius:g} m, "
        f"constant h = {ride.h:.4g} m)")


def _solve_full_once(problem: VariationalProblem, options: SolverOptions,
                     guess: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
                     ) -> _Attempt:
    plan, notes = _plan_full(problem, options)
    fixed, t_guess, rule = _end_time(problem, options)
    fun, fun_jac, bc, bc_jac = _full_bvp(problem, plan, fixed)
    shooting = None
    if guess is not None:
        s, y, p = guess
    elif plan.singular is not None:
        ride = guess_ride(problem)
        best, shots = _shooting_scan(problem, plan.singular, 4 * ride.time_to_lip)
        heights = [sh.end_height for sh in shots if sh.end_height is not None]
        shooting = {
            "shots": len(shots), "reached_vertical": len(heights),
            "highest_vertical": max(heights + ([best.end_height] if best else []))
            if heights else None,
            "best": None if best is None else {"amplitude": best.amplitude,
                                               "time": best.end_time,
                                               "height": best.end_height}}
        if best is None:
            raise SolverError(
                "the start is a singular point of the Euler-Lagrange system (O is on the "
                "vertical through it); none of the extremals leaving it "
                f"({len(shots)} shots over the free mode) reaches a vertical tangent")
        best_height = max(best.end_height, max(heights))
        if best.end_height < problem.height - 1e-3 * problem.height and \
                best_height < problem.height:
            raise SolverError(
                "no extremal reaches the lip: the start is a singular point of the "
                "Euler-Lagrange system (O is on the vertical through it), the extremals "
                f"leaving it form a {plan.singular.free_modes.shape[1]}-parameter family, and "
                f"their first vertical tangent is at most at alpha_y = {best_height:.4g} m "
                f"< H = {problem.height:g} m ({len(shots)} shots and a bisection onto the "
                "family's edge)")
        t_shot = best.end_time
        t_guess = t_shot if fixed is None else fixed
        s = np.linspace(plan.s0, 1, options.nodes)
        y = best.solution.sol(np.clip(s * t_shot, best.solution.t[0], t_shot))
        p = ([t_shot] if plan.free_time else []) + (
            [plan.singular.y0[3]] if plan.speed_param else [])
        if fixed is not None and abs(fixed - t_shot) > 1e-12:
            y[3] *= t_shot / fixed
            y[5] *= t_shot / fixed
    else:
        ride = guess_ride(problem)
        s = np.linspace(0.0, 1.0, options.nodes)
        y = _guess_full(problem, ride, t_guess, s)
        p = [t_guess] if plan.free_time else []
    res = _solve_bvp(fun, fun_jac, bc, bc_jac, s, y, p, options)
    return _Attempt(res, fixed, rule, plan=plan, notes=tuple(notes), shooting=shooting)


def _solve_taylor_once(problem: VariationalProblem, options: SolverOptions,
                       guess: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
                       ) -> _Attempt:
    system = taylor_system(problem)
    fixed, t_guess, rule = _end_time(problem, options)
    natural = problem.conditions == "natural"
    fun, fun_jac, bc, bc_jac = _taylor_bvp(problem, system, problem.free_end_time, natural,
                                           fixed)
    if guess is not None:
        s, y, p = guess
    else:
        ride = guess_ride(problem)
        s = np.linspace(0.0, 1.0, options.nodes)
        y = _taylor_guess(problem, system, ride, t_guess, s)
        p = [t_guess] if problem.free_end_time else []
    res = _solve_bvp(fun, fun_jac, bc, bc_jac, s, y, p, options)
    return _Attempt(res, fixed, rule, system=system)


def _legendre_summary(quantities: Mapping[str, np.ndarray]) -> dict[str, Any]:
    """Where the reduced Legendre condition for a maximum holds, fails, or degenerates."""
    det, ww = quantities["legendre_det"], quantities["hess_ww"]
    maximum = (det > 0) & (ww < 0)
    minimum = (det > 0) & (ww > 0)
    return {
        "det_range": [float(det.min()), float(det.max())],
        "hess_ww_range": [float(ww.min()), float(ww.max())],
        "hess_vv_range": [float(quantities["hess_vv"].min()),
                          float(quantities["hess_vv"].max())],
        "fraction_maximum": float(np.mean(maximum)),
        "fraction_minimum": float(np.mean(minimum)),
        "fraction_indefinite": float(np.mean(det < 0)),
        "lever_range": [float(quantities["lever"].min()), float(quantities["lever"].max())],
        "meaning": "Hessian of tau in (v, theta'): a maximum needs it negative definite "
                   "(det > 0, hess_ww < 0) along the whole path; det < 0 is a saddle",
    }


def _full_result(problem: VariationalProblem, options: SolverOptions, attempt: _Attempt,
                 seconds: float, continuation: list[str]) -> EulerLagrangeResult:
    res, plan = attempt.res, attempt.plan
    big_t = attempt.times()
    t0 = plan.s0 * big_t
    local = plan.singular
    if local is not None and plan.speed_param:
        local = singular_start(problem, options.branch, start_speed=float(res.p[-1]))
    state = _full_state(res, big_t, plan.s0, local)
    t, y, x = _full_samples(problem, options, state, local, t0, big_t)
    torque = _exact_torque(problem, x)
    quantities = reduced_quantities(problem, y)
    breaks = res.x * big_t
    objective = _quadrature(t0, big_t, lambda tt: reduced_quantities(problem, state(tt))[
        "Lambda"], breaks)
    if t0 > 0:  # over [0, t0], the local solution: the trapezoid of its two samples
        objective += 0.5 * t0 * (quantities["Lambda"][0] + quantities["Lambda"][1])
    end = {k: float(v[-1]) for k, v in quantities.items()}
    bc = _full_bvp(problem, plan, attempt.end_time)[2]
    conditions = (_full_start_conditions(problem, plan, y[:, 0])
                  + _full_end_conditions(problem, plan, x, y, end)
                  + _singular_start_conditions(local))
    details = _full_details(problem, attempt, local, t0, torque, quantities, continuation)
    details["taylor_vs_full"] = _default_taylor_vs_full(problem, x, torque["tau"], state, t0,
                                                        big_t, breaks, objective)
    feet = y[:2]
    return EulerLagrangeResult(
        problem=problem, message=res.message, iterations=int(res.niter), nodes=len(res.x),
        max_residual=float(np.max(res.rms_residuals)), bc_residual=_bc_residual(bc, res),
        end_time=big_t, end_time_rule=attempt.rule, conditions=tuple(conditions), t=t,
        feet=feet, com=np.vstack([torque["com_x"], torque["com_y"]]), theta=y[2], speed=y[3],
        kappa=y[4], objective=objective, free_end=quantities["free_end"],
        momenta_end={"p1": [end["p1_x"], end["p1_y"]], "p2": [end["p2_x"], end["p2_y"]]},
        legendre=_legendre_summary(quantities),
        shape=_shape(t, feet, y[2], y[3], y[4], problem.height), details=details,
        seconds=seconds, state=state, start_time=t0)


def _bc_residual(bc: Callable, res: Any) -> float:
    """The largest boundary-condition residual of a ``solve_bvp`` solution."""
    return float(np.max(np.abs(bc(res.y[:, 0], res.y[:, -1],
                                  res.p if res.p is not None else np.zeros(0)))))


def _full_state(res: Any, big_t: float, s0: float, local: SingularStart | None
                ) -> Callable[[np.ndarray], np.ndarray]:
    """The reduced state at times t: the BVP solution (in s = t/T from s0), and before
    t0 = s0 T (a singular start) the local solution there."""
    t0 = s0 * big_t

    def state(t):
        t = np.atleast_1d(np.asarray(t, float))
        y = res.sol(np.clip(t / big_t, s0, 1.0))
        if local is not None:
            early = t < t0
            if np.any(early):
                y[:, early] = np.column_stack([local.predict(ti) for ti in t[early]])
        return y

    return state


def _full_samples(problem: VariationalProblem, options: SolverOptions,
                  state: Callable[[np.ndarray], np.ndarray], local: SingularStart | None,
                  t0: float, big_t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The sample times t (0, then t0 onwards after a singular start), the reduced states
    y there and the jets x = (α, α', α'')."""
    t = np.linspace(0.0, big_t, options.samples)
    if local is not None:
        t = np.concatenate([[0.0], np.linspace(t0, big_t, options.samples - 1)])
    y = state(t)
    dv = np.full(y.shape[1], np.nan)
    late = t >= t0 if local is not None else np.ones(len(t), bool)
    dv[late] = reduced_rhs(problem, y[:, late])[0][3]
    if local is not None:  # at the singular start f is 0/0: its local solution's rate
        dv[~late] = [local.predict_rate(ti)[3] for ti in t[~late]]
    return t, y, _jet_from_reduced(problem, y, dv)


def _full_start_conditions(problem: VariationalProblem, plan: _FullPlan, y_start: np.ndarray
                           ) -> list[Condition]:
    """The paper's start conditions for the full integrand, kept or dropped, with their
    values at the start state ``y_start``."""
    start_values, _ = reduced_boundary(problem, y_start)
    p_start = problem.start_com_point()
    conditions = [
        Condition("p(0) = p_start", "kept", "the paper's start position of the CoM",
                  float(math.hypot(start_values[0] - p_start[0], start_values[1] - p_start[1]))),
        Condition("p_y'(0) = 0", "kept", "the paper's start velocity is horizontal (it makes "
                  "theta(0) = 0 or pi, since p_y' = v sin(theta)(1 - h kappa + h' cos(theta)))",
                  float(start_values[3])),
    ]
    speed_value = float(start_values[2] - problem.v0)
    if plan.speed_kept:
        conditions.append(Condition("|p'(0)| = v0", "kept", "the paper's start speed",
                                    speed_value))
    elif problem.conditions == "natural":
        conditions.append(Condition(
            "|p'(0)| = v0", "dropped", "conditions='natural': the reduced problem is of first "
            "order, so a prescribed speed is one condition too many together with "
            "p1_x(T) = 0; the extremal chooses its own start speed", speed_value))
    else:
        conditions.append(Condition(
            "|p'(0)| = v0", "dropped", "over-determined at the singular start: the local "
            "solution there has one free mode, so a fixed-T problem takes one start condition "
            "fewer; the start speed becomes an unknown", speed_value))
    return conditions


def _full_end_conditions(problem: VariationalProblem, plan: _FullPlan, x: np.ndarray,
                         y: np.ndarray, end: Mapping[str, float]) -> list[Condition]:
    """The paper's end conditions and the free-end-time condition for the full integrand,
    kept, implied or dropped, with their values at the end."""
    conditions = [
        Condition("alpha_y(T) = H", "kept", "the paper's lip height",
                  float(y[1, -1] - problem.height)),
        Condition("alpha_x'(T) = 0", "kept", "the paper's vertical tangent, imposed as "
                  "theta(T) = pi/2 (alpha_x' = v cos(theta))", float(x[2, -1])),
        Condition("p2_y(T) = 0", "implied", "natural condition; p2 = (Lambda_kappa/v^2) N is "
                  "along N, which is horizontal at a vertical tangent", end["p2_y"]),
    ]
    if plan.natural:
        conditions.append(Condition("p1_x(T) = 0", "kept", "natural condition (alpha_x(T) "
                                    "free), imposed as mu(T) = 0 at the vertical tangent",
                                    end["p1_x"]))
    else:
        conditions.append(Condition(
            "p1_x(T) = 0", "dropped", "natural condition for a free alpha_x(T); with the start "
            "speed imposed it is one condition too many for the order-6 system. Its value is "
            "dJ/d alpha_x(T): the extremal is stationary only among paths whose lip is at this "
            "alpha_x(T)", end["p1_x"]))
    if problem.free_end_time:
        if plan.transversality:
            conditions.append(Condition("tau - p1.alpha' - p2.alpha'' = 0 at T", "kept",
                                        "transversality for the free end time",
                                        end["free_end"]))
        else:
            conditions.append(Condition(
                "tau - p1.alpha' - p2.alpha'' = 0 at T", "implied", "this quantity is "
                "constant along extremals and vanishes at the singular start (the lever "
                "and R_x are zero there), so every extremal meets it", end["free_end"]))
    else:
        conditions.append(Condition(
            "tau - p1.alpha' - p2.alpha'' = 0 at T", "dropped", "the end time is fixed (the "
            "paper's choice); the value is -dJ/dT", end["free_end"]))
    return conditions


def _singular_start_conditions(local: SingularStart | None) -> list[Condition]:
    """The conditions a singular start adds: regularity there, and no unbounded mode."""
    if local is None:
        return []
    roots = ", ".join(f"{k:.4g}" for k in local.curvature_roots)
    return [
        Condition("r(y(0)) = 0", "added", "regularity at the singular start (M(y(0)) = 0): "
                  f"fixes kappa(0) = {local.y0[4]:.6g} 1/m (roots {roots}) and mu(0)", None),
        Condition(f"no local mode t^lambda with lambda <= 0 ({local.suppressed_count})",
                  "added", "such modes are unbounded at t = 0", None),
    ]


def _full_details(problem: VariationalProblem, attempt: _Attempt, local: SingularStart | None,
                  t0: float, torque: Mapping[str, np.ndarray],
                  quantities: Mapping[str, np.ndarray], continuation: list[str]
                  ) -> dict[str, Any]:
    """The full-integrand result's ``details`` (without ``taylor_vs_full``)."""
    res, plan = attempt.res, attempt.plan
    return {
        "formulation": "reduced first-order system in (alpha_x, alpha_y, theta, v, kappa, mu)",
        "baseline": guess_ride(problem).to_dict(),
        "singular_start": None if local is None else local.to_dict(),
        "start_offset": t0,
        "shooting": attempt.shooting,
        "continuation": continuation,
        "parameters": dict(zip(plan.parameter_names,
                               [float(v) for v in (res.p if res.p is not None else [])])),
        "curvature_denominator_min": float(torque["curvature_denominator"].min()),
        "torque_regular": bool(np.all(torque["curvature_denominator"] > 0)),
        "exact_torque_check": float(np.max(np.abs(torque["tau"] - quantities["Lambda"]))),
    }


def _default_taylor_vs_full(problem: VariationalProblem, x: np.ndarray, tau: np.ndarray,
                            state: Callable[[np.ndarray], np.ndarray], t0: float, big_t: float,
                            breaks: np.ndarray, objective: float) -> dict[str, Any]:
    """How well the default Taylor polynomial approximates τ along a full extremal (its
    jets x, τ there): the largest difference and both integrals; a note where that
    polynomial cannot be formed."""
    try:
        system = taylor_system(replace(problem, integrand="taylor", expansion_point=None))
        tau_taylor = system.integrand(x)
        return {
            "expansion_point": [float(v) for v in system.point],
            "max_abs_difference": float(np.max(np.abs(tau_taylor - tau))),
            "max_abs_full": float(np.max(np.abs(tau))),
            "objective_taylor": _quadrature(t0, big_t, lambda tt: system.integrand(
                _jet_from_reduced(problem, state(tt))), breaks),
            "objective_full": objective}
    except (SolverError, InputError) as exc:
        return {"note": exc.message}


def _taylor_result(problem: VariationalProblem, options: SolverOptions, attempt: _Attempt,
                   seconds: float, continuation: list[str]) -> EulerLagrangeResult:
    res, system = attempt.res, attempt.system
    big_t = attempt.times()

    def state(t):
        return res.sol(np.clip(np.atleast_1d(np.asarray(t, float)) / big_t, 0.0, 1.0))

    t = np.linspace(0.0, big_t, options.samples)
    y = state(t)
    jets = system.alpha_jet(y)
    x = jets[:6]
    q, _ = _jet_map(x)
    torque = _exact_torque(problem, x)
    mom = system.momenta(y)
    breaks = res.x * big_t
    objective = _quadrature(0.0, big_t, lambda tt: system.integrand(
        system.alpha_jet(state(tt))[:6]), breaks)
    bc = _taylor_bvp(problem, system, problem.free_end_time,
                     problem.conditions == "natural", attempt.end_time)[2]
    details = _taylor_details(problem, system, res, continuation, torque)
    details["taylor_vs_full"] = _taylor_vs_exact(problem, system, x, torque, state, big_t,
                                                 breaks, objective)
    p1_end, p2_end = mom["p1"][:, -1], mom["p2"][:, -1]
    feet = jets[:2]
    return EulerLagrangeResult(
        problem=problem, message=res.message, iterations=int(res.niter), nodes=len(res.x),
        max_residual=float(np.max(res.rms_residuals)), bc_residual=_bc_residual(bc, res),
        end_time=big_t, end_time_rule=attempt.rule,
        conditions=tuple(_taylor_conditions(problem, jets, q, mom)), t=t,
        feet=feet, com=np.vstack([torque["com_x"], torque["com_y"]]), theta=q[2], speed=q[3],
        kappa=q[4], objective=objective, free_end=mom["free_end"],
        momenta_end={"p1": [float(v) for v in p1_end], "p2": [float(v) for v in p2_end]},
        legendre={"note": "the Taylor polynomial's alpha'' Hessian block is k n n^T with "
                          f"k = {system.k:.4g}"},
        shape=_shape(t, feet, q[2], q[3], q[4], problem.height), details=details,
        seconds=seconds, state=state)


def _taylor_conditions(problem: VariationalProblem, jets: np.ndarray, q: np.ndarray,
                       mom: Mapping[str, np.ndarray]) -> list[Condition]:
    """The paper's conditions and the free-end-time condition for the Taylor integrand,
    kept or dropped, with their values along the solution (jets α..α''', reduced q,
    momenta)."""
    start_values, _ = reduced_boundary(problem, np.append(q[:, 0], 0.0))
    p_start = problem.start_com_point()
    natural = problem.conditions == "natural"
    p1_end, p2_end = mom["p1"][:, -1], mom["p2"][:, -1]
    speed_value = float(start_values[2] - problem.v0)
    free = problem.free_end_time
    return [
        Condition("p(0) = p_start", "kept", "the paper's start position of the CoM",
                  float(math.hypot(start_values[0] - p_start[0], start_values[1] - p_start[1]))),
        Condition("p_y'(0) = 0", "kept", "the paper's start velocity is horizontal",
                  float(start_values[3])),
        Condition("|p'(0)| = v0", "dropped" if natural else "kept",
                  "conditions='natural': replaced by p1_x(T) = 0" if natural
                  else "the paper's start speed", speed_value),
        Condition("alpha_y(T) = H", "kept", "the paper's lip height",
                  float(jets[1, -1] - problem.height)),
        Condition("alpha_x'(T) = 0", "kept", "the paper's vertical tangent", float(jets[2, -1])),
        Condition("p1_x(T) = 0", "kept" if natural else "dropped",
                  "natural condition (alpha_x(T) free)" if natural else
                  "the Taylor system has order 6, so it takes six conditions; with the start "
                  "speed imposed this natural condition is dropped (value: dJ/d alpha_x(T))",
                  float(p1_end[0])),
        Condition("p2_y(T) = 0", "dropped", "natural condition (alpha_y'(T) free); for the "
                  "Taylor polynomial p2 is not along N (its Hessian couples alpha'' with "
                  "alpha, alpha'), so it is not implied, and the order-6 system has no room "
                  "for it", float(p2_end[1])),
        Condition("tau - p1.alpha' - p2.alpha'' = 0 at T", "kept" if free else "dropped",
                  "transversality for the free end time" if free else
                  "the end time is fixed (the paper's choice); the value is -dJ/dT",
                  float(mom["free_end"][-1])),
    ]


def _taylor_details(problem: VariationalProblem, system: TaylorSystem, res: Any,
                    continuation: list[str], torque: Mapping[str, np.ndarray]
                    ) -> dict[str, Any]:
    """The Taylor-integrand result's ``details`` (without ``taylor_vs_full``)."""
    return {
        "formulation": "Taylor polynomial about a: Y' = A Y + c, Y = (u, u', w, w', w'', w''')",
        "baseline": guess_ride(problem).to_dict(),
        "expansion_point": [float(v) for v in system.point],
        "expansion_rule": "given" if problem.expansion_point is not None else
        "default: the baseline ride's state at half its time to the lip",
        "taylor_system": {"k": system.k, "c": system.c, "a_tt": system.a_tt,
                          "order": system.order,
                          "exponents": [[float(e.real), float(e.imag)]
                                        for e in np.sort_complex(system.exponents)]},
        "continuation": continuation,
        "parameters": {"T": float(res.p[0])} if problem.free_end_time else {},
        "curvature_denominator_min": float(torque["curvature_denominator"].min()),
        "torque_regular": bool(np.all(torque["curvature_denominator"] > 0)),
    }


def _taylor_vs_exact(problem: VariationalProblem, system: TaylorSystem, x: np.ndarray,
                     torque: Mapping[str, np.ndarray],
                     state: Callable[[np.ndarray], np.ndarray], big_t: float,
                     breaks: np.ndarray, objective: float) -> dict[str, Any]:
    """τ_T against the exact τ along a Taylor extremal (jets x): both integrals and the
    largest difference, where the exact τ has no pole on the path."""
    regular = bool(np.all(torque["curvature_denominator"] > 0))
    objective_exact = _quadrature(0.0, big_t, lambda tt: _exact_torque(
        problem, system.alpha_jet(state(tt))[:6])["tau"], breaks) if regular else None
    difference = torque["tau"] - system.integrand(x) if regular else None
    return {
        "objective_taylor": objective,
        "objective_full": objective_exact,
        "max_abs_difference": None if difference is None
        else float(np.max(np.abs(difference))),
        "max_abs_full": float(np.max(np.abs(torque["tau"]))) if regular else None,
        "note": None if regular else "the exact tau has a pole on this path (the paper's "
        "curvature denominator 1 - h kappa - h_sigma^2/2 changes sign)",
    }


@one_blas_thread
def solve_euler_lagrange(problem: VariationalProblem, options: SolverOptions | None = None
                         ) -> EulerLagrangeResult:
    """Solve the paper's variational problem by its (reformulated) Euler–Lagrange equations.

    Raises
    ------
    SolverError
        When ``solve_bvp`` does not converge (directly and, if enabled, by continuation),
        with the solver's message; or when the problem has no admissible extremal.
    """
    options = options or SolverOptions()
    start = time.perf_counter()
    once = _solve_full_once if problem.integrand == "full" else _solve_taylor_once
    attempt = once(problem, options)
    continuation: list[str] = []
    if attempt.res.status != 0 and options.continuation:
        attempt, continuation = _continue(problem, options, once, attempt)
    if attempt.res.status != 0:
        raise SolverError(
            f"the Euler-Lagrange boundary-value problem ({problem.integrand} integrand, "
            f"{'free' if problem.free_end_time else 'fixed'} end time) did not converge: "
            f"{attempt.res.message} (solve_bvp status {attempt.res.status}, "
            f"{attempt.res.niter} iterations, {len(attempt.res.x)} nodes"
            + (f"; continuation: {'; '.join(continuation)}" if continuation else "") + ")"
            + _failure_hint(problem))
    seconds = time.perf_counter() - start
    build = _full_result if problem.integrand == "full" else _taylor_result
    return build(problem, options, attempt, seconds, continuation)


def _continue(problem: VariationalProblem, options: SolverOptions, once, failed: _Attempt):
    """Continuation in the lip height H from a fraction of it (docs/variational.md §6)."""
    log = [f"direct solve failed: {failed.res.message}"]
    steps = options.continuation_steps
    previous = None
    for k in range(1, steps + 1):
        fraction = 0.5 + 0.5 * k / steps
        step_problem = replace(problem, height=fraction * problem.height)
        guess = None
        if previous is not None:
            res = previous.res
            guess = (res.x, res.y.copy(), res.p if res.p is not None else np.zeros(0))
        try:
            attempt = once(step_problem, options, guess)
        except SolverError as exc:
            log.append(f"H = {step_problem.height:.4g}: {exc.message}")
            return failed, log
        if attempt.res.status != 0:
            log.append(f"H = {step_problem.height:.4g}: {attempt.res.message}")
            return failed, log
        log.append(f"H = {step_problem.height:.4g}: converged")
        previous = attempt
    return previous, log


def path_derivatives(problem: VariationalProblem, y: np.ndarray) -> np.ndarray:
    """``α, α', α'', α''', α''''`` (5, 2, n) along reduced states y (6, n) of an extremal.

    From ``y' = f``, ``y'' = J f`` and ``y''' = (∂J/∂y · f) f + J J f`` (the directional
    derivative of J by a central difference), then ``α' = v e^{iθ}`` differentiated three
    times: α'''' needs v''' and κ''.
    """
    y = np.asarray(y, float).reshape(6, -1)
    f, jac = reduced_rhs(problem, y)
    d2 = np.einsum("ijn,jn->in", jac, f)
    step = 1e-6 * (1.0 + np.linalg.norm(y, axis=0)) / np.maximum(
        np.linalg.norm(f, axis=0), 1e-300)
    _, jac_up = reduced_rhs(problem, y + step * f)
    _, jac_down = reduced_rhs(problem, y - step * f)
    jac_dot = (jac_up - jac_down) / (2 * step)
    d3 = np.einsum("ijn,jn->in", jac_dot, f) + np.einsum("ijn,jn->in", jac, d2)
    # Taylor coefficients of v and θ at each point: v_k = v^(k)/k!
    v = np.array([y[3], f[3], d2[3] / 2, d3[3] / 6])
    theta = np.array([y[2], f[2], d2[2] / 2, d3[2] / 6])
    # e^{iθ(t0+s)} = e^{iθ0} exp(i(θ1 s + θ2 s² + θ3 s³)) as a series to s³
    a1, a2, a3 = 1j * theta[1], 1j * theta[2], 1j * theta[3]
    phase = np.array([np.ones_like(a1), a1, a2 + a1**2 / 2, a3 + a1 * a2 + a1**3 / 6])
    phase = phase * np.exp(1j * y[2])
    velocity = np.array([sum(v[i] * phase[k - i] for i in range(k + 1)) for k in range(4)])
    factorial = np.array([1, 1, 2, 6])[:, None]
    derivs = velocity * factorial  # α^(k+1) = k! [s^k] α'
    out = np.empty((5, 2, y.shape[1]))
    out[0] = y[:2]
    out[1:, 0], out[1:, 1] = derivs.real, derivs.imag
    return out


def _failure_hint(problem: VariationalProblem) -> str:
    if problem.integrand == "full" and problem.free_end_time and not start_is_singular(problem):
        return ("; note: a free end time makes the first integral vanish, "
                "m v^2 G + m g R_x = 0, so an extremal needs v^2 = -g R_x / G > 0 all along "
                "(R_x and G of opposite signs), which a start off O's vertical rarely allows "
                "(docs/variational.md, section 3)")
    return ""
