"""Integrating one ride: the compiled right-hand side, the two integrators, the events.

The ride ODE (state ``u, σ, σ', W/m``; see ``halfpipe_cli/native/csrc/ride.h``) is evaluated by
one C call per right-hand-side evaluation: ramp, pumping law and force model together.
Two integrators drive it, with the same events and the same junction rule:

* :class:`ScipyIntegrator` -- :func:`scipy.integrate.solve_ivp` (default DOP853), one
  call per segment between junctions;
* :class:`NativeIntegrator` -- the compiled DOP853 of ``csrc/dop853.c`` driven by
  ``hp_ride_run`` in C (junctions, events and recording included).

Both return a :class:`RawRide`; faults (a singularity, a NaN, an integrator failure)
raise :class:`~halfpipe_cli.errors.SolverError` saying what, when and where, and no
result is returned.
"""

from __future__ import annotations

import enum
import functools
import math
import threading
from dataclasses import dataclass, field
from typing import Any

import numpy as np

import halfpipe_cli.defaults as defaults
from halfpipe_cli.errors import InputError, Place, SolverError
from halfpipe_cli.model.pumping import Pumping
from halfpipe_cli.model.ramps import Ramp
from halfpipe_cli.native.build import load_model

#: State values (ride.h): u, σ, σ', W/m, z, z', W_friction/m, W_drag/m. A frictionless
#: ride integrates the first :data:`FRICTIONLESS_NSTATE` only (the rest stay 0).
NSTATE = 8
FRICTIONLESS_NSTATE = 4
#: Observation columns of ``hp_ride_observe`` (ride.h ``HP_OBS_*``), in order.
OBSERVATIONS = ("feet_x", "feet_y", "theta", "kappa", "kappa_s", "h", "h_s", "h_ss",
                "com_x", "com_y", "com_vx", "com_vy", "accel", "normal_force_per_mass",
                "energy_per_mass", "pumping_power_per_mass", "one_minus_hk",
                "curvature_denominator", "lever", "lever_ratio", "z", "axial_speed",
                "friction_power_per_mass", "drag_power_per_mass", "com_speed")
EVENT_SEGMENT_END, EVENT_LEAVE, EVENT_STALL, EVENT_SINGULAR = range(4)
#: Points of the uniform time grid added to the step ends for outputs.
SAMPLES = 801
RECORD_CAPACITY = 200_000


class Curvature(enum.Enum):
    """The CoM-path curvature in the paper's centripetal force."""

    APPROX = "approx"  #: its eq. 2: κ_p ≈ κ/(1 − hκ − ½h_σ²)
    EXACT = "exact"    #: the exact curvature of the CoM path


class Gravity(enum.Enum):
    """Which gravity torque the paper model uses."""

    FULL = "full"              #: eq. 3 as printed: the whole gravity
    TANGENTIAL = "tangential"  #: the text's reading: gravity along the CoM path only


class Contact(enum.Enum):
    """What happens when the ramp would have to pull (λ < 0)."""

    UNILATERAL = "unilateral"  #: the rider leaves the ramp; the ride ends there
    BILATERAL = "bilateral"    #: the ramp may pull (what-if / oracle runs); a warning


@dataclass(frozen=True)
class Snow:
    """Real snow (physics.md §5): friction, drag, the pipe's incline, speed along it.

    ``friction`` μ (0..1), ``drag_area`` C_dA (m²), ``air_density`` ρ (kg/m³),
    ``incline`` β (degrees, 0 ≤ β < 90), ``axial_speed`` the speed along the pipe at the
    start (m/s). All zero (the default): the frictionless exact model.
    """

    friction: float = 0.0
    drag_area: float = 0.0
    air_density: float = 1.0
    incline: float = 0.0
    axial_speed: float = 0.0

    def __post_init__(self) -> None:
        checks = (("friction", lambda v: 0 <= v <= 1, "a number in [0, 1]"),
                  ("drag_area", lambda v: v >= 0, "a number >= 0 (m^2)"),
                  ("air_density", lambda v: v > 0, "a number > 0 (kg/m^3)"),
                  ("incline", lambda v: 0 <= v < 90, "an angle in [0, 90) degrees"),
                  ("axial_speed", lambda v: True, "a finite speed (m/s)"))
        for name, ok, what in checks:
            value = getattr(self, name)
            if (isinstance(value, bool) or not isinstance(value, int | float)
                    or not math.isfinite(value) or not ok(value)):
                raise InputError(f"expected {what}, got {value!r}", parameter=name)
            object.__setattr__(self, name, float(value))

    @property
    def is_frictionless(self) -> bool:
        return (self.friction == 0 and self.drag_area == 0 and self.incline == 0
                and self.axial_speed == 0)

    def drag_per_mass(self, mass: float) -> float:
        """c = ρ C_dA / (2m) (1/m)."""
        return self.air_density * self.drag_area / (2 * mass)

    def to_dict(self) -> dict[str, Any]:
        return {"friction": self.friction, "drag_area": self.drag_area,
                "air_density": self.air_density, "incline": self.incline,
                "axial_speed": self.axial_speed}


FRICTIONLESS = Snow()


@dataclass(frozen=True)
class ExactModel:
    """The exact point-mass model (physics.md §3), with real snow (§5) if ``snow`` says."""

    snow: Snow = FRICTIONLESS
    #: A carved line (physics.md §6, a run's ``--line carve``): the angle (degrees, in
    #: (0, 90]) at which the board holds the feet's velocity on the snow to the pipe's
    #: axis; None, the free line.
    line_angle: float | None = None
    name: str = field(default="exact", init=False)

    def __post_init__(self) -> None:
        angle = self.line_angle
        if angle is not None and (isinstance(angle, bool) or not isinstance(angle, int | float)
                                  or not math.isfinite(angle) or not 0 < angle <= 90):
            raise InputError(f"expected an angle in (0, 90] degrees, got {angle!r}",
                             parameter="line_angle")

    def to_dict(self) -> dict[str, Any]:
        if self.line_angle is not None:
            return {"name": self.name,
                    "description": "point mass on an inclined pipe with Coulomb friction and "
                                   "quadratic air drag, on a carved line: the board holds the "
                                   "feet's velocity at the line angle to the axis "
                                   "(physics.md 6)",
                    "snow": self.snow.to_dict(), "line_angle": float(self.line_angle)}
        if self.snow.is_frictionless:
            return {"name": self.name,
                    "description": "frictionless point mass pushed only along the ramp normal"}
        return {"name": self.name,
                "description": "point mass on an inclined pipe with Coulomb friction against "
                               "the feet's motion and quadratic air drag (physics.md 5)",
                "snow": self.snow.to_dict()}


@dataclass(frozen=True)
class PaperModel:
    """The paper's eq. 3: angular momentum about ``origin`` (physics.md §2)."""

    origin: tuple[float, float]
    curvature: Curvature = Curvature.APPROX
    gravity: Gravity = Gravity.FULL
    name: str = field(default="paper", init=False)

    def __post_init__(self) -> None:
        if len(self.origin) != 2 or not all(math.isfinite(v) for v in self.origin):
            raise InputError(f"expected two finite numbers, got {self.origin}",
                             parameter="origin")
        object.__setattr__(self, "origin", (float(self.origin[0]), float(self.origin[1])))
        object.__setattr__(self, "curvature", Curvature(self.curvature))
        object.__setattr__(self, "gravity", Gravity(self.gravity))

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "origin": list(self.origin),
                "curvature": self.curvature.value, "gravity": self.gravity.value,
                "description": "the paper's eq. 3 (angular momentum about O)"}


Model = ExactModel | PaperModel


@dataclass(frozen=True)
class ScipyIntegrator:
    """:func:`scipy.integrate.solve_ivp` on the compiled right-hand side."""

    method: str = defaults.METHOD
    rtol: float = defaults.RTOL
    atol: float = defaults.ATOL
    max_step: float = defaults.MAX_STEP
    name: str = field(default="scipy", init=False)

    def to_dict(self) -> dict[str, Any]:
        return {"integrator": self.name, "method": self.method, "rtol": self.rtol,
                "atol": self.atol, **_step_bounds(self.max_step)}

    def run(self, ride: NativeRide, t_max: float, contact: Contact) -> RawRide:
        return _run_scipy(ride, self, t_max, contact)


@dataclass(frozen=True)
class NativeIntegrator:
    """The compiled DOP853 (``hp_dop853``) driven by ``hp_ride_run``, all in C."""

    rtol: float = defaults.RTOL
    atol: float = defaults.ATOL
    max_step: float = defaults.MAX_STEP
    max_steps: int = 1_000_000
    name: str = field(default="native", init=False)
    method: str = field(default="DOP853", init=False)

    def to_dict(self) -> dict[str, Any]:
        return {"integrator": self.name, "method": self.method, "rtol": self.rtol,
                "atol": self.atol, **_step_bounds(self.max_step)}

    def run(self, ride: NativeRide, t_max: float, contact: Contact) -> RawRide:
        limit = native_segment_limit()
        if ride.nsegments > limit:
            pieces = (" (a spline ramp has one segment per piece, about one per surveyed point)"
                      if ride.ramp.kind == "spline" else "")
            raise InputError(f"the native integrator handles ramps of at most {limit} "
                             f"segments; this one has {ride.nsegments}{pieces} (use "
                             "the scipy integrator)")
        return _run_native(ride, self, t_max, contact)


Integrator = ScipyIntegrator | NativeIntegrator


def default_integrator(ramp: Ramp, *, rtol: float = defaults.RTOL, atol: float = defaults.ATOL,
                       max_step: float = defaults.MAX_STEP) -> Integrator:
    """The integrator of a ride that names none: the compiled DOP853, or scipy's DOP853
    (at the same tolerances) for a ramp of more segments than the compiled one takes (a
    spline through more than about a thousand surveyed points)."""
    if ramp.segments > native_segment_limit():
        return ScipyIntegrator(rtol=rtol, atol=atol, max_step=max_step)
    return NativeIntegrator(rtol=rtol, atol=atol, max_step=max_step)


def native_segment_limit() -> int:
    """The most segments of a ramp that :class:`NativeIntegrator` takes."""
    return int(load_model().lib.HP_RIDE_MAX_SEGMENTS)


class Outcome(enum.StrEnum):
    """How a ride ended, for single rides and batches alike.

    A single ride ends in one of the first four; a fault of a single ride is a
    :class:`~halfpipe_cli.errors.SolverError`, of a ride in a batch a row with one of the
    fault outcomes (and ``input-error`` for a ride a sweep refused before riding it).
    """

    LIP = "lip"
    LEFT = "left-ramp"
    STALLED = "stalled"
    TIME_LIMIT = "time-limit"
    SINGULAR = "singular"
    NONFINITE = "non-finite"
    INTEGRATOR_FAILURE = "integrator-failure"
    BAD_INPUT = "bad-input"
    INPUT_ERROR = "input-error"

    @classmethod
    def from_status(cls, status: int) -> Outcome:
        """The outcome of a native ride driver's ``HP_RIDE_*`` status (ride.h)."""
        return _BY_STATUS[int(status)]

    @property
    def is_fault(self) -> bool:
        """True for a ride that produced no result."""
        return self not in (Outcome.LIP, Outcome.LEFT, Outcome.STALLED, Outcome.TIME_LIMIT)


#: The outcome of each ``HP_RIDE_*`` status of ride.h.
_BY_STATUS = {1: Outcome.LIP, 2: Outcome.LEFT, 3: Outcome.STALLED, 4: Outcome.TIME_LIMIT,
              -1: Outcome.SINGULAR, -2: Outcome.NONFINITE, -3: Outcome.INTEGRATOR_FAILURE,
              -4: Outcome.BAD_INPUT}


def fault_text(outcome: Outcome, singular_reason: int, ode_message: str) -> str:
    """What went wrong in a faulted native ride (the start of its message)."""
    if outcome is Outcome.SINGULAR:
        return SINGULAR_REASONS.get(singular_reason, "the model became singular")
    if outcome is Outcome.NONFINITE:
        return "the right-hand side became non-finite"
    if outcome is Outcome.INTEGRATOR_FAILURE:
        return f"the native DOP853 failed ({ode_message})"
    return f"the native ride driver rejected its input ({outcome.value})"


@dataclass
class RawRide:
    """What an integrator returns: the end, the events and the solution points.

    ``t``, ``y`` (n, 4) and ``segment`` are sorted in time; both sides of every
    junction are present (same time, different segment).
    """

    outcome: Outcome
    t_end: float
    y_end: np.ndarray
    segment_end: int
    left: tuple[float, np.ndarray, int] | None
    junctions: list[tuple[float, int, np.ndarray, np.ndarray]]
    t: np.ndarray
    y: np.ndarray
    segment: np.ndarray
    statistics: dict[str, int]
    #: The largest normal force per mass λ/m of the ride and when (``ride.c``'s rule of
    #: ``hp_ride_options.track_peak``, for both integrators).
    peak: tuple[float, float] | None = None


class NativeRide:
    """An ``hp_ride`` struct: ramp, pumping law, model and constants, ready for C."""

    def __init__(self, ramp: Ramp, pumping: Pumping, model: Model, *, g: float, mass: float,
                 v0: float) -> None:
        native_model = load_model()
        self.ffi, self.lib = native_model.ffi, native_model.lib
        _define_python_state(native_model.module)
        self.ramp, self.pumping, self.model = ramp, pumping, model
        self.native_ramp = ramp.native()
        self.struct = self.ffi.new("hp_ride *")
        s = self.struct
        s.ramp = self.native_ramp.struct[0]
        pump = pumping.native()
        address = int(pump.module.ffi.cast("uintptr_t", pump.pointer))
        s.pump = self.ffi.cast("hp_point_fn", address)
        self._pump_module = pump.module
        self._pump_par = np.ascontiguousarray(pumping.native_parameters, dtype=float)
        if self._pump_par.size:
            self._pump_par_ptr = self.ffi.from_buffer("double[]", self._pump_par)
            s.pump_par = self._pump_par_ptr
        breaks = pumping.break_parameters
        s.npump_breaks = len(breaks)
        for k, index in enumerate(breaks):
            s.pump_break[k] = index
        s.g, s.mass, s.v0 = float(g), float(mass), float(v0)
        if isinstance(model, PaperModel):
            s.model = self.lib.HP_MODEL_PAPER
            s.curvature = (self.lib.HP_CURVATURE_APPROX if model.curvature is Curvature.APPROX
                           else self.lib.HP_CURVATURE_EXACT)
            s.gravity = (self.lib.HP_GRAVITY_FULL if model.gravity is Gravity.FULL
                         else self.lib.HP_GRAVITY_TANGENTIAL)
            s.origin_x, s.origin_y = model.origin
        else:
            s.model = self.lib.HP_MODEL_EXACT
            origin = ramp.default_origin() or (0.0, 0.0)
            s.origin_x, s.origin_y = origin
            snow = model.snow
            s.mu, s.drag = snow.friction, snow.drag_per_mass(mass)
            s.incline, s.axial_speed = math.radians(snow.incline), snow.axial_speed
            if model.line_angle is not None:
                s.line, s.line_angle = self.lib.HP_LINE_CARVE, math.radians(model.line_angle)
        self.g, self.mass, self.v0 = float(g), float(mass), float(v0)
        self.nsegments = ramp.segments
        #: State values the integrators integrate (hp_ride_dimension: 4 frictionless).
        self.dimension = int(self.lib.hp_ride_dimension(self.struct))

    # -- single calls (the scipy path and checks) --------------------------------------

    def _ptr(self, array: np.ndarray):
        return self.ffi.from_buffer("double[]", array)

    def initial_state(self) -> np.ndarray:
        y0 = np.empty(NSTATE)
        status = self.lib.hp_ride_initial_state(self.struct, self._ptr(y0))
        if status != 0:
            raise SolverError("the start state is not finite: check v0 and the pumping "
                              "law at the start of the ramp")
        return y0

    def rhs(self, segment: int, t: float, y: np.ndarray) -> np.ndarray:
        """dy/dt at a state of :attr:`dimension` (or :data:`NSTATE`) values, as many."""
        given = len(y)
        state = pad_state(y)
        out = np.empty(NSTATE)
        status = self.lib.hp_ride_rhs(self.struct, segment, t, self._ptr(state), self._ptr(out))
        if status != 0:
            raise _NonFiniteError(t, state)
        return out[:given]

    def flight(self, segment: int, y: np.ndarray) -> dict[str, float]:
        """The flight from the end state ``y`` of a ride at the lip (``hp_ride_flight``):
        apex above the lip (m), air time (s), landing speed (m/s), distance along the
        pipe (m)."""
        state = pad_state(y)
        out = np.empty(4)
        status = self.lib.hp_ride_flight(self.struct, segment, self._ptr(state), self._ptr(out))
        if status != 0:
            raise SolverError(f"the flight after the lip failed (integrator status {status})")
        return {"apex": float(out[0]), "time": float(out[1]), "landing_speed": float(out[2]),
                "distance_along_pipe": float(out[3])}

    def event_values(self, segment: int, t: float, y: np.ndarray) -> np.ndarray:
        state = np.ascontiguousarray(y, dtype=float)
        state = pad_state(state)
        out = np.empty(4)
        self.lib.hp_ride_event_values(self.struct, segment, t, self._ptr(state), self._ptr(out))
        return out

    def singular_reason(self, segment: int, y: np.ndarray) -> int:
        state = pad_state(y)
        return int(self.lib.hp_ride_singular_reason(self.struct, segment, self._ptr(state)))

    def segment_max_step(self, segment: int, y: np.ndarray) -> float:
        """The step bound on ``segment`` from its start state ``y`` (inf: none; a spline's
        pieces, ``hp_ride_segment_max_step``)."""
        state = pad_state(y)
        return float(self.lib.hp_ride_segment_max_step(self.struct, segment, self._ptr(state)))

    def junction(self, segment: int, y_minus: np.ndarray) -> tuple[int, np.ndarray]:
        state = pad_state(y_minus)
        out = np.empty(NSTATE)
        status = self.lib.hp_ride_junction(self.struct, segment, self._ptr(state), self._ptr(out))
        return int(status), out

    def observe(self, y: np.ndarray, segment: np.ndarray) -> dict[str, np.ndarray]:
        """The :data:`OBSERVATIONS` at states ``y`` (n, 4) on ``segment`` (n,)."""
        states = pad_state(np.asarray(y, dtype=float).reshape(len(segment), -1))
        segments = np.ascontiguousarray(segment, dtype=np.int32)
        out = np.empty((len(states), len(OBSERVATIONS)))
        self.lib.hp_ride_observe(self.struct, len(states),
                                 self.ffi.from_buffer("int[]", segments), self._ptr(states),
                                 self._ptr(out))
        return {name: out[:, i] for i, name in enumerate(OBSERVATIONS)}

    # -- the C event searches on another integrator's solution -------------------------

    def segment_peak(self, segment: int, t: np.ndarray, y: np.ndarray,
                     solution) -> tuple[float, float] | None:
        """The largest λ/m along one segment of a solution and when, or None
        (``hp_ride_segment_peak``): ``t``, ``y`` (n, 4) are its step ends and
        ``solution(t)`` its interpolant."""
        times, states = _step_ends(t, y)
        state = _PythonState(self.ffi, solution)
        out = self.ffi.new("double[2]")
        found = self.lib.hp_ride_segment_peak(self.struct, segment, len(times),
                                              self._ptr(times), self._ptr(states),
                                              self.lib.hp_python_state, state.handle, out,
                                              out + 1)
        state.raise_error()
        return (float(out[0]), float(out[1])) if found else None

    def leave_inside(self, segment: int, t: np.ndarray, y: np.ndarray, t_seen: float,
                     solution) -> tuple[float, np.ndarray] | None:
        """The first loss of contact along one segment of a solution that its own leave
        event (first at ``t_seen``; NaN: never) did not report, as ``(t, y)``, or None
        (``hp_ride_leave_inside``; ``t``, ``y``, ``solution`` as :meth:`segment_peak`)."""
        times, states = _step_ends(t, y)
        state = _PythonState(self.ffi, solution)
        t_cross = self.ffi.new("double *")
        y_cross = np.empty(NSTATE)
        found = self.lib.hp_ride_leave_inside(self.struct, segment, len(times),
                                              self._ptr(times), self._ptr(states),
                                              float(t_seen), self.lib.hp_python_state,
                                              state.handle, t_cross, self._ptr(y_cross))
        state.raise_error()
        return (float(t_cross[0]), y_cross) if found else None

    # -- messages -----------------------------------------------------------------------

    def place(self, t: float, y: np.ndarray, segment: int) -> Place:
        """Where the state ``y`` on ``segment`` at time ``t`` is: t, s and the feet."""
        obs = self.observe(np.asarray(y)[None, :], np.array([segment]))
        return Place(float(t), float(y[1]), float(obs["feet_x"][0]), float(obs["feet_y"][0]))

    def where(self, t: float, y: np.ndarray, segment: int) -> str:
        """``at t = …, s = …, feet at (x, y)`` for messages."""
        return self.place(t, y, segment).describe()

    def singular_message(self, reason: int, t: float, y: np.ndarray, segment: int) -> str:
        what = SINGULAR_REASONS.get(reason, "the model became singular")
        return f"{what} {self.where(t, y, segment)}; no result was produced"


def pad_state(y: np.ndarray) -> np.ndarray:
    """States of fewer than :data:`NSTATE` values (a frictionless ride's 4) padded with
    zeros to :data:`NSTATE` (one state, or one per row)."""
    y = np.asarray(y, dtype=float)
    if y.shape[-1] == NSTATE:
        return np.ascontiguousarray(y)
    padded = np.zeros((*y.shape[:-1], NSTATE))
    padded[..., :y.shape[-1]] = y
    return padded


def _step_ends(t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    times = np.ascontiguousarray(t, dtype=float)
    states = pad_state(np.asarray(y, dtype=float)).reshape(-1, NSTATE)
    if len(states) != len(times) or not len(times):
        raise ValueError("expected as many states as times, at least one")
    return times, states


class _PythonState:
    """A solution ``y(t)`` handed to the C searches as ``hp_python_state``'s context. What
    it raises is kept (C sees a failed point) and raised again by :meth:`raise_error`."""

    def __init__(self, ffi, solution) -> None:
        self.solution = solution
        self.error: BaseException | None = None
        self.handle = ffi.new_handle(self)

    def raise_error(self) -> None:
        if self.error is not None:
            raise self.error


@functools.cache
def _define_python_state(module) -> None:
    """Define ``hp_python_state`` (ride.h: ``extern "Python"``) in the loaded module."""
    ffi = module.ffi

    @ffi.def_extern(name="hp_python_state")
    def python_state(handle, t, y):
        state = ffi.from_handle(handle)
        if state.error is not None:
            return 1
        try:
            values = pad_state(np.asarray(state.solution(t), dtype=float))
            if values.shape != (NSTATE,):
                raise ValueError(f"a solution gave a state of shape {values.shape}")
            ffi.memmove(y, values, values.nbytes)
        except BaseException as exc:  # noqa: BLE001 - raised again after the C call
            state.error = exc
            return 1
        return 0


#: The longest integrator step (s), whatever --max-step says. The lip and junction events
#: (ride.c: u - u_end + 1 s * max(0, -sigma')) see a step that passes the end, turns and
#: slides back below it only if the slide within the step lasts less than 1 s (the slid
#: distance is then below 1 s times the speed). Free fall on a vertical has no truncation
#: error, so without a cap DOP853's steps grow to seconds there.
EVENT_MAX_STEP = 1.0


def event_safe_max_step(max_step: float) -> float:
    """``max_step`` capped at :data:`EVENT_MAX_STEP`."""
    return min(max_step, EVENT_MAX_STEP)


def _step_bounds(max_step: float) -> dict[str, float | None]:
    """``max_step`` as given (None: unbounded) and the bound the integrator applies."""
    return {"max_step": None if math.isinf(max_step) else max_step,
            "max_step_applied": event_safe_max_step(max_step)}


#: What each ``HP_SINGULAR_*`` reason means.
SINGULAR_REASONS = {
    1: "the CoM reached the centre of curvature of the ramp (1 - h*kappa -> 0)",
    2: "the paper model became singular: R x P_sigma -> 0 (the CoM moves along the line "
       "through the torque origin O; choose another origin=X,Y)",
    3: "the paper model became singular: its approximate rho_p = "
       "rho*(1 - h*kappa - h_sigma^2/2) reached 0",
}
#: The parameters each reason's text names (the CLI spells them as flags).
SINGULAR_MENTIONS = {2: ("origin",)}


class _NonFiniteError(Exception):
    def __init__(self, t: float, y: np.ndarray) -> None:
        super().__init__(t)
        self.t, self.y = t, y


class _StepLimitError(Exception):
    """The scipy integration exceeded its step budget (t, y: where it had got to)."""

    def __init__(self, t: float, y: np.ndarray) -> None:
        super().__init__(t)
        self.t, self.y = t, y


def sample_times(t_end: float) -> np.ndarray:
    """The uniform output grid over [0, t_end]."""
    return np.linspace(0.0, t_end, SAMPLES) if t_end > 0 else np.zeros(1)


def _sorted_points(t: list[np.ndarray], y: list[np.ndarray], segment: list[np.ndarray]):
    times = np.concatenate(t)
    states = np.zeros((len(times), NSTATE))
    row = 0
    for tv, v in zip(t, y):
        if len(tv):
            block = np.asarray(v, dtype=float).reshape(len(tv), -1)
            states[row:row + len(tv), :block.shape[1]] = block
            row += len(tv)
    segments = np.concatenate(segment).astype(np.int32)
    order = np.lexsort((segments, times))
    times, states, segments = times[order], states[order], segments[order]
    keep = np.ones(len(times), dtype=bool)
    keep[1:] = (np.diff(times) > 0) | (np.diff(segments) != 0)
    return times[keep], states[keep], segments[keep]


# --- scipy ----------------------------------------------------------------------------


@dataclass
class _Piece:
    """One segment of a scipy ride: its step ends ``t``, ``y`` (n, 4) over [start, stop]
    and its interpolant ``solution(t)`` (None: the segment is its start point alone)."""

    solution: Any
    start: float
    stop: float
    segment: int
    t: np.ndarray
    y: np.ndarray


@dataclass
class _End:
    """How and where a scipy ride ended."""

    outcome: Outcome
    t: float
    y: np.ndarray


#: Which terminal event wins when several end one step at the same time.
_EVENT_PRIORITY = (EVENT_SINGULAR, EVENT_STALL, EVENT_LEAVE, EVENT_SEGMENT_END)


class _ScipyRide:
    """One ride with :func:`scipy.integrate.solve_ivp`: one call per segment, the junction
    rule between them, and the C searches of ``ride.c`` (a loss of contact inside a step,
    the peak load) on its dense output."""

    def __init__(self, ride: NativeRide, options: ScipyIntegrator, t_max: float,
                 contact: Contact) -> None:
        self.ride, self.options, self.t_max = ride, options, t_max
        self.stop_on_leave = contact is Contact.UNILATERAL
        self.left: tuple[float, np.ndarray, int] | None = None
        self.junctions: list[tuple[float, int, np.ndarray, np.ndarray]] = []
        self.pieces: list[_Piece] = []
        self.statistics = {"nfev": 0, "nsteps": 0}
        self.steps = 0  # over all segments, counted by the segment-end event (once a step)

    def run(self) -> RawRide:
        t0, y, segment = 0.0, self.ride.initial_state(), 0
        while True:
            end = self._start_segment(segment, t0, y)
            if end is None:
                end = self._finish_segment(segment, self._integrate(segment, t0, y))
            if end is not None:
                return self._result(end, segment)
            t0, y = self._junction(segment)
            segment += 1

    def _mark_left(self, t: float, y: np.ndarray, segment: int) -> None:
        self.left = self.left or (float(t), np.array(y, dtype=float), segment)

    def _start_segment(self, segment: int, t0: float, y: np.ndarray) -> _End | None:
        """Conditions at the segment start that no sign change would reveal: a fault
        raises; a loss of contact ends the ride where leaving ends it."""
        ride = self.ride
        values = ride.event_values(segment, t0, y)
        if not np.all(np.isfinite(values)):
            raise SolverError(f"a non-finite value {ride.where(t0, y, segment)}; no result "
                              "was produced", place=ride.place(t0, y, segment))
        if values[EVENT_SINGULAR] <= 0:
            reason = ride.singular_reason(segment, y)
            raise SolverError(ride.singular_message(reason, t0, y, segment),
                              place=ride.place(t0, y, segment),
                              mentions=SINGULAR_MENTIONS.get(reason, ()))
        if values[EVENT_LEAVE] < 0:
            self._mark_left(t0, y, segment)
            if self.stop_on_leave:
                self.pieces.append(_Piece(None, t0, t0, segment, np.array([t0]),
                                          y[None, :].copy()))
                return _End(Outcome.LEFT, t0, y.copy())
        return None

    def _events(self, segment: int) -> list:
        """solve_ivp's event functions, in the order of ``hp_ride_event_values``; the
        four share one evaluation per point."""
        memo: dict[tuple[float, bytes], np.ndarray] = {}

        def values_at(t, state):
            key = (t, np.asarray(state).tobytes())
            found = memo.get(key)
            if found is None:
                if len(memo) > 64:
                    memo.clear()
                found = memo[key] = self.ride.event_values(segment, t, state)
            return found

        def make_event(index: int, terminal: bool, direction: float):
            def event(t, point):
                if index == EVENT_SEGMENT_END:
                    self.steps += 1
                    if self.steps > RECORD_CAPACITY:  # the native driver's limit too
                        raise _StepLimitError(t, np.array(point, dtype=float))
                return values_at(t, point)[index]

            event.terminal = terminal
            event.direction = direction
            return event

        return [make_event(EVENT_SEGMENT_END, True, 1.0),
                make_event(EVENT_LEAVE, self.stop_on_leave, -1.0),
                make_event(EVENT_STALL, True, -1.0),
                make_event(EVENT_SINGULAR, True, -1.0)]

    def _integrate(self, segment: int, t0: float, y: np.ndarray) -> Any:
        """solve_ivp over one segment, from (t0, y) until an event or t_max; a fault
        raises SolverError."""
        from scipy.integrate import solve_ivp

        ride, options = self.ride, self.options
        max_step = min(event_safe_max_step(options.max_step), ride.segment_max_step(segment, y))
        try:
            solution = solve_ivp(lambda t, state: ride.rhs(segment, t, state), (t0, self.t_max),
                                 y[:ride.dimension], method=options.method, rtol=options.rtol,
                                 atol=options.atol, max_step=max_step,
                                 events=self._events(segment), dense_output=True)
        except _NonFiniteError as fault:
            place = ride.place(fault.t, _last_finite(fault.y, y), segment)
            raise SolverError(f"the right-hand side is not finite {place.describe()}; "
                              "no result was produced", place=place) from None
        except _StepLimitError as fault:
            place = ride.place(fault.t, fault.y, segment)
            raise SolverError(f"scipy {options.method} took more than {RECORD_CAPACITY} steps "
                              f"(reached {place.describe()}); no result "
                              "was produced: raise the tolerances or max_step, or lower "
                              "t_max", place=place, mentions=("max_step", "t_max")) from None
        _pad_solution(solution)
        self.statistics["nfev"] += int(solution.nfev)
        self.statistics["nsteps"] += len(solution.t) - 1
        if solution.status < 0:
            place = ride.place(float(solution.t[-1]), solution.y[:, -1], segment)
            raise SolverError(f"scipy {options.method} failed ({solution.message}) "
                              f"{place.describe()}; no result was produced", place=place)
        if not np.all(np.isfinite(solution.y)):
            place = ride.place(t0, y, segment)
            raise SolverError(f"the solution became non-finite {place.describe()}; "
                              "no result was produced", place=place)
        return solution

    def _finish_segment(self, segment: int, solution: Any) -> _End | None:
        """Record the segment's piece; how the ride ended on it, or None at a junction."""
        leave_times = solution.t_events[EVENT_LEAVE]
        if self.stop_on_leave:  # only where leaving ends the ride, as the native driver
            t_seen = float(leave_times[0]) if len(leave_times) else math.nan
            inside = self.ride.leave_inside(segment, solution.t, solution.y.T, t_seen,
                                            solution.sol)
            if inside is not None:
                t_cross, y_cross = inside
                self._mark_left(t_cross, y_cross, segment)
                keep = solution.t < t_cross
                self.pieces.append(_Piece(solution.sol, float(solution.t[0]), t_cross, segment,
                                          np.append(solution.t[keep], t_cross),
                                          np.vstack([solution.y.T[keep], y_cross])))
                return _End(Outcome.LEFT, t_cross, y_cross.copy())
        if len(leave_times):
            self._mark_left(leave_times[0], solution.y_events[EVENT_LEAVE][0], segment)
        t_end, y_end = float(solution.t[-1]), solution.y[:, -1].copy()
        self.pieces.append(_Piece(solution.sol, float(solution.t[0]), t_end, segment,
                                  solution.t.copy(), solution.y.T.copy()))
        if solution.status == 0:
            return _End(Outcome.TIME_LIMIT, t_end, y_end)
        return self._terminal_end(segment, solution, t_end, y_end)

    def _terminal_end(self, segment: int, solution: Any, t_end: float,
                      y_end: np.ndarray) -> _End | None:
        """The end by the terminal event that stopped ``solution``; None at a junction."""
        fired = {i for i in range(4) if (i != EVENT_LEAVE or self.stop_on_leave)
                 and len(solution.t_events[i]) and solution.t_events[i][-1] == t_end}
        which = next((i for i in _EVENT_PRIORITY if i in fired), EVENT_SEGMENT_END)
        if which == EVENT_SINGULAR:
            reason = self.ride.singular_reason(segment, y_end)
            raise SolverError(self.ride.singular_message(reason, t_end, y_end, segment),
                              place=self.ride.place(t_end, y_end, segment),
                              mentions=SINGULAR_MENTIONS.get(reason, ()))
        if which == EVENT_STALL:
            return _End(Outcome.STALLED, t_end, y_end)
        if which == EVENT_LEAVE:
            return _End(Outcome.LEFT, t_end, y_end)
        if segment == self.ride.nsegments - 1:
            return _End(Outcome.LIP, t_end, y_end)
        return None

    def _junction(self, segment: int) -> tuple[float, np.ndarray]:
        """The jump rule at the end of ``segment``: where and in what state the next
        segment starts."""
        ride, piece = self.ride, self.pieces[-1]
        t_end, y_end = float(piece.t[-1]), piece.y[-1].copy()
        status, y_plus = ride.junction(segment, y_end)
        if status != 0:
            reason = 2 if isinstance(ride.model, PaperModel) else 1
            raise SolverError(ride.singular_message(reason, t_end, y_end, segment),
                              place=ride.place(t_end, y_end, segment),
                              mentions=SINGULAR_MENTIONS.get(reason, ()))
        self.junctions.append((t_end, segment, y_end, y_plus))
        return t_end, y_plus

    def _peak(self) -> tuple[float, float] | None:
        """The largest λ/m of the ride and when (``hp_ride_segment_peak`` per segment)."""
        peak = None
        for piece in self.pieces:
            found = self.ride.segment_peak(piece.segment, piece.t, piece.y, piece.solution)
            if found is not None and (peak is None or found[0] > peak[0]):
                peak = found
        return peak

    def _result(self, end: _End, segment: int) -> RawRide:
        grid = sample_times(end.t)
        ts, ys, ss = [], [], []
        for piece in self.pieces:
            ts.append(piece.t)
            ys.append(piece.y)
            ss.append(np.full(len(piece.t), piece.segment))
            if piece.solution is not None:
                inside = grid[(grid > piece.start) & (grid < piece.stop)]
                if inside.size:
                    ts.append(inside)
                    ys.append(piece.solution(inside).T)
                    ss.append(np.full(inside.size, piece.segment))
        t, states, segments = _sorted_points(ts, ys, ss)
        return RawRide(end.outcome, end.t, end.y, segment, self.left, self.junctions, t,
                       states, segments, self.statistics, self._peak())


class _PaddedInterpolant:
    """A solve_ivp interpolant of fewer than :data:`NSTATE` values, padded with zeros."""

    def __init__(self, solution) -> None:
        self.solution = solution

    def __call__(self, t):
        values = np.asarray(self.solution(t))
        return pad_state(values.T).T


def _pad_solution(solution) -> None:
    """A frictionless ride's solve_ivp result (4 values) as :data:`NSTATE` values."""
    if solution.y.shape[0] == NSTATE:
        return
    solution.y = pad_state(solution.y.T).T
    solution.y_events = [pad_state(np.asarray(v).reshape(len(v), -1)) if len(v) else v
                         for v in solution.y_events]
    if solution.sol is not None:
        solution.sol = _PaddedInterpolant(solution.sol)


def _run_scipy(ride: NativeRide, options: ScipyIntegrator, t_max: float,
               contact: Contact) -> RawRide:
    return _ScipyRide(ride, options, t_max, contact).run()


def _last_finite(candidate: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    return candidate if np.all(np.isfinite(candidate)) else fallback


# --- native ---------------------------------------------------------------------------


def native_options(ffi, options: NativeIntegrator, t_max: float, contact: Contact,
                   peak: bool = True):
    """The ``hp_ride_options`` of a native ride (single or batched)."""
    opt = ffi.new("hp_ride_options *")
    opt.ode.rtol, opt.ode.atol = options.rtol, options.atol
    opt.ode.first_step = 0.0
    opt.ode.max_step = event_safe_max_step(options.max_step)
    opt.ode.max_steps = options.max_steps
    opt.t_max = float(t_max)
    opt.stop_on_leave = 1 if Contact(contact) is Contact.UNILATERAL else 0
    opt.track_peak = 1 if peak else 0
    return opt


def _native_call(ride: NativeRide, options: NativeIntegrator, t_max: float, contact: Contact,
                 grid: np.ndarray | None):
    ffi, lib = ride.ffi, ride.lib
    opt = native_options(ffi, options, t_max, contact)
    result = ffi.new("hp_ride_result *")
    record_t = np.empty(RECORD_CAPACITY)
    record_y = np.empty((RECORD_CAPACITY, ride.dimension))
    record = ffi.new("hp_ode_record *")
    record.t = ffi.from_buffer("double[]", record_t)
    record.y = ffi.from_buffer("double[]", record_y)
    record.capacity = RECORD_CAPACITY
    samples = ffi.NULL
    sample_y = None
    if grid is not None:
        grid = np.ascontiguousarray(grid)
        sample_y = np.empty((len(grid), ride.dimension))
        samples = ffi.new("hp_ode_samples *")
        samples.t = ffi.from_buffer("double[]", grid)
        samples.y = ffi.from_buffer("double[]", sample_y)
        samples.count = len(grid)
        status = lib.hp_ride_run(ride.struct, opt, result, record, samples)
    else:
        status = lib.hp_ride_run(ride.struct, opt, result, record, ffi.NULL)
    return status, result, record, record_t, record_y, samples, sample_y


#: Steps whose dense outputs a native ride keeps for its output samples; a ride of more
#: steps is ridden a second time with the samples instead.
DENSE_CAPACITY = 4096


class _Scratch(threading.local):
    """The buffers of a native ride, one set per thread and state size, kept between rides:
    fresh ones cost their page faults again on every ride. What a ride returns is copied
    out of them (``_sorted_points``, ``np.array``) before the next ride reuses them."""

    def __init__(self) -> None:
        self.sets: dict[tuple[int, int, int], dict[str, Any]] = {}

    def get(self, ffi, lib, dimension: int) -> dict[str, Any]:
        key = (dimension, RECORD_CAPACITY, DENSE_CAPACITY)
        found = self.sets.get(key)
        if found is None:
            record_t = np.empty(RECORD_CAPACITY)
            record_y = np.empty((RECORD_CAPACITY, dimension))
            record = ffi.new("hp_ode_record *")
            record.t = ffi.from_buffer("double[]", record_t)
            record.y = ffi.from_buffer("double[]", record_y)
            record.capacity = RECORD_CAPACITY
            rows = np.empty((DENSE_CAPACITY, int(lib.HP_RIDE_DENSE_COLS)))
            dense = ffi.new("hp_ride_dense_record *")
            dense.rows = ffi.from_buffer("double[]", rows)
            dense.capacity = DENSE_CAPACITY
            found = self.sets[key] = {
                "record_t": record_t, "record_y": record_y, "record": record, "rows": rows,
                "dense": dense, "result": ffi.new("hp_ride_result *"),
                "keep": (record.t, record.y, dense.rows)}
        return found


_SCRATCH = _Scratch()


def _native_dense_call(ride: NativeRide, options: NativeIntegrator, t_max: float,
                       contact: Contact):
    """One ``hp_ride_run_dense``: the ride with its step ends recorded and every step's
    dense output kept for the samples (in this thread's scratch buffers)."""
    ffi, lib = ride.ffi, ride.lib
    opt = native_options(ffi, options, t_max, contact)
    scratch = _SCRATCH.get(ffi, lib, ride.dimension)
    result, record, dense = scratch["result"], scratch["record"], scratch["dense"]
    status = lib.hp_ride_run_dense(ride.struct, opt, result, record, dense)
    return status, result, record, scratch["record_t"], scratch["record_y"], dense


def _dense_samples(ride: NativeRide, dense, grid: np.ndarray, nsegments: int):
    """The samples at ``grid`` from a dense record, and where each segment's start (None:
    the record is incomplete)."""
    ffi = ride.ffi
    sample_y = np.empty((len(grid), ride.dimension))
    starts = np.empty(nsegments, dtype=f"i{ffi.sizeof('long')}")
    filled = ride.lib.hp_ride_dense_samples(
        dense, ride.dimension, len(grid), ffi.from_buffer("double[]", grid),
        ffi.from_buffer("double[]", sample_y), nsegments, ffi.from_buffer("long[]", starts))
    if filled < 0:
        return None
    return sample_y, [int(v) for v in starts] + [int(filled)]


def _run_native(ride: NativeRide, options: NativeIntegrator, t_max: float,
                contact: Contact) -> RawRide:
    status, result, record, record_t, record_y, dense = _native_dense_call(
        ride, options, t_max, contact)
    y_end = np.array(list(result.y))
    if status < 0:
        outcome = Outcome.from_status(status)
        if outcome is Outcome.BAD_INPUT:
            raise SolverError(fault_text(outcome, 0, ""))
        place = ride.place(result.t, y_end, int(result.segment))
        message = ride.ffi.string(ride.lib.hp_ode_status_message(result.ode_status)).decode()
        what = fault_text(outcome, int(result.singular_reason), message)
        if outcome is Outcome.NONFINITE:
            where = f"at t = {result.t_fault:.6g} s (last good state {place.describe()})"
        else:
            where = place.describe()
        mentions = (SINGULAR_MENTIONS.get(int(result.singular_reason), ())
                    if outcome is Outcome.SINGULAR else ())
        raise SolverError(f"{what} {where}; no result was produced", place=place,
                          mentions=mentions)
    if record.overflow:
        raise SolverError(f"the ride took more than {RECORD_CAPACITY} steps; raise the "
                          "tolerances or lower t_max", mentions=("t_max",))
    t_end = float(result.t)
    grid = sample_times(t_end)
    nseg = int(result.nsegments)
    from_dense = _dense_samples(ride, dense, grid, nseg)
    if from_dense is not None:
        sample_y, sample_start = from_dense
    else:
        sample_y, sample_start = _samples_by_riding_again(ride, options, t_max, contact,
                                                          grid, status, t_end)
    record_start = [int(result.record_start[k]) for k in range(nseg)] + [int(record.count)]
    ts, ys, ss = [], [], []
    for k in range(nseg):
        a, b = record_start[k], record_start[k + 1]
        ts.append(record_t[a:b])
        ys.append(record_y[a:b])
        ss.append(np.full(b - a, k))
        a, b = sample_start[k], sample_start[k + 1]
        ts.append(grid[a:b])
        ys.append(sample_y[a:b])
        ss.append(np.full(b - a, k))
    t, states, segments = _sorted_points(ts, ys, ss)
    outcome = Outcome.from_status(status)
    left = None
    if result.left:
        left = (float(result.t_left), np.array(list(result.y_left)), int(result.left_segment))
    junctions = []
    for k in range(1, nseg):
        junctions.append((float(result.t_segment[k]), k - 1,
                          np.array(list(result.y_before[k - 1])),
                          np.array(list(result.y_segment[k]))))
    statistics = {"nfev": int(result.nfev), "nsteps": int(result.naccepted)}
    peak = (float(result.peak_lambda), float(result.t_peak)) if result.have_peak else None
    return RawRide(outcome, t_end, y_end, int(result.segment), left, junctions, t, states,
                   segments, statistics, peak)


def _samples_by_riding_again(ride: NativeRide, options: NativeIntegrator, t_max: float,
                             contact: Contact, grid: np.ndarray, status: int, t_end: float):
    """The samples at ``grid`` by a second ride that fills them (a ride of more steps
    than the dense record holds): its samples and where each segment's start."""
    _, result, _, _, _, samples, sample_y = _native_call(ride, options, t_max, contact, grid)
    if int(result.status) != status or float(result.t) != t_end:
        raise SolverError("the native integrator is not deterministic (a second run with "
                          "output samples ended elsewhere)")
    nseg = int(result.nsegments)
    return sample_y, [int(result.sample_start[k]) for k in range(nseg)] + [int(samples.filled)]
