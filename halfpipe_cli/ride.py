"""Integrating one ride: the compiled right-hand side, the two integrators, the events.

The ride ODE (state ``u, σ, σ', W/m``; see ``halfpipe_cli/csrc/ride.h``) is evaluated by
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
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from halfpipe_cli.errors import InputError, Place, SolverError
from halfpipe_cli.native import load_model
from halfpipe_cli.pumping import Pumping
from halfpipe_cli.ramps import Ramp

NSTATE = 4
#: Observation columns of ``hp_ride_observe`` (ride.h ``HP_OBS_*``), in order.
OBSERVATIONS = ("feet_x", "feet_y", "theta", "kappa", "kappa_s", "h", "h_s", "h_ss",
                "com_x", "com_y", "com_vx", "com_vy", "accel", "normal_force_per_mass",
                "energy_per_mass", "pumping_power_per_mass", "one_minus_hk",
                "curvature_denominator", "lever", "lever_ratio")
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
class ExactModel:
    """The exact frictionless point-mass model (physics.md §3)."""

    name: str = field(default="exact", init=False)

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name,
                "description": "frictionless point mass pushed only along the ramp normal"}


@dataclass(frozen=True)
class PaperModel:
    """The paper's eq. 3: angular momentum about ``origin`` (physics.md §2)."""

    origin: tuple[float, float]
    curvature: Curvature = Curvature.APPROX
    gravity: Gravity = Gravity.FULL
    name: str = field(default="paper", init=False)

    def __post_init__(self) -> None:
        if len(self.origin) != 2 or not all(math.isfinite(v) for v in self.origin):
            raise InputError(f"--origin: expected two finite numbers, got {self.origin}")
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

    method: str = "DOP853"
    rtol: float = 1e-10
    atol: float = 1e-12
    max_step: float = math.inf
    name: str = field(default="scipy", init=False)

    def to_dict(self) -> dict[str, Any]:
        return {"integrator": self.name, "method": self.method, "rtol": self.rtol,
                "atol": self.atol, **_step_bounds(self.max_step)}

    def run(self, ride: NativeRide, t_max: float, contact: Contact) -> RawRide:
        return _run_scipy(ride, self, t_max, contact)


@dataclass(frozen=True)
class NativeIntegrator:
    """The compiled DOP853 (``hp_dop853``) driven by ``hp_ride_run``, all in C."""

    rtol: float = 1e-10
    atol: float = 1e-12
    max_step: float = math.inf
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
                             "--integrator scipy)")
        return _run_native(ride, self, t_max, contact)


Integrator = ScipyIntegrator | NativeIntegrator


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
    #: The largest normal force per mass λ/m of the ride and when (see :func:`locate_peak`).
    peak: tuple[float, float] | None = None


class NativeRide:
    """An ``hp_ride`` struct: ramp, pumping law, model and constants, ready for C."""

    def __init__(self, ramp: Ramp, pumping: Pumping, model: Model, *, g: float, mass: float,
                 v0: float) -> None:
        native_model = load_model()
        self.ffi, self.lib = native_model.ffi, native_model.lib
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
        self.g, self.mass, self.v0 = float(g), float(mass), float(v0)
        self.nsegments = ramp.segments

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
        state = np.ascontiguousarray(y, dtype=float)
        out = np.empty(NSTATE)
        status = self.lib.hp_ride_rhs(self.struct, segment, t, self._ptr(state), self._ptr(out))
        if status != 0:
            raise _NonFiniteError(t, state)
        return out

    def event_values(self, segment: int, t: float, y: np.ndarray) -> np.ndarray:
        state = np.ascontiguousarray(y, dtype=float)
        out = np.empty(4)
        self.lib.hp_ride_event_values(self.struct, segment, t, self._ptr(state), self._ptr(out))
        return out

    def singular_reason(self, segment: int, y: np.ndarray) -> int:
        state = np.ascontiguousarray(y, dtype=float)
        return int(self.lib.hp_ride_singular_reason(self.struct, segment, self._ptr(state)))

    def segment_max_step(self, segment: int, y: np.ndarray) -> float:
        """The step bound on ``segment`` from its start state ``y`` (inf: none; a spline's
        pieces, ``hp_ride_segment_max_step``)."""
        state = np.ascontiguousarray(y, dtype=float)
        return float(self.lib.hp_ride_segment_max_step(self.struct, segment, self._ptr(state)))

    def junction(self, segment: int, y_minus: np.ndarray) -> tuple[int, np.ndarray]:
        state = np.ascontiguousarray(y_minus, dtype=float)
        out = np.empty(NSTATE)
        status = self.lib.hp_ride_junction(self.struct, segment, self._ptr(state), self._ptr(out))
        return int(status), out

    def observe(self, y: np.ndarray, segment: np.ndarray) -> dict[str, np.ndarray]:
        """The :data:`OBSERVATIONS` at states ``y`` (n, 4) on ``segment`` (n,)."""
        states = np.ascontiguousarray(y, dtype=float).reshape(-1, NSTATE)
        segments = np.ascontiguousarray(segment, dtype=np.int32)
        out = np.empty((len(states), len(OBSERVATIONS)))
        self.lib.hp_ride_observe(self.struct, len(states),
                                 self.ffi.from_buffer("int[]", segments), self._ptr(states),
                                 self._ptr(out))
        return {name: out[:, i] for i, name in enumerate(OBSERVATIONS)}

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
       "through the torque origin O; choose another --origin)",
    3: "the paper model became singular: its approximate rho_p = "
       "rho*(1 - h*kappa - h_sigma^2/2) reached 0",
}


class _NonFiniteError(Exception):
    def __init__(self, t: float, y: np.ndarray) -> None:
        super().__init__(t)
        self.t, self.y = t, y


class _StepLimitError(Exception):
    """The scipy integration exceeded its step budget (t, y: where it had got to)."""

    def __init__(self, t: float, y: np.ndarray) -> None:
        super().__init__(t)
        self.t, self.y = t, y


_GOLDEN = 0.61803398874989484820


def _golden_maximum(function, a: float, b: float, iterations: int) -> tuple[float, float]:
    """The largest of the two last golden-section points on [a, b], as ride.c does."""
    x1, x2 = b - _GOLDEN * (b - a), a + _GOLDEN * (b - a)
    f1, f2 = function(x1), function(x2)
    for _ in range(iterations):
        if f1 >= f2:
            b, x2, f2 = x2, x1, f1
            x1 = b - _GOLDEN * (b - a)
            f1 = function(x1)
        else:
            a, x1, f1 = x1, x2, f2
            x2 = a + _GOLDEN * (b - a)
            f2 = function(x2)
    return (f1, x1) if f1 >= f2 else (f2, x2)


def locate_peak(t: np.ndarray, lam: np.ndarray, dense_lambda,
                iterations: int) -> tuple[float, float]:
    """The largest λ of one segment: λ at its step ends ``t``, each local maximum of
    those refined on the steps on both sides by golden-section search of
    ``dense_lambda(t)`` with ``iterations`` steps (the same rule as ``ride.c``,
    ``hp_ride_options.track_peak``, and its ``hp_ride_peak_iterations``)."""
    best, when = -math.inf, math.nan

    def offer(value: float, at: float) -> None:
        nonlocal best, when
        if math.isfinite(value) and value > best:
            best, when = value, at

    def refine(j: int) -> None:
        if t[j] > t[j - 1]:
            offer(*_golden_maximum(dense_lambda, float(t[j - 1]), float(t[j]), iterations))

    offer(float(lam[0]), float(t[0]))
    rising = True
    last = len(t) - 1
    for j in range(1, last + 1):
        offer(float(lam[j]), float(t[j]))
        if lam[j] > lam[j - 1]:
            if j == last:
                refine(j)
            rising = True
        else:
            if rising:
                if j >= 2 and lam[j - 1] > lam[j - 2]:
                    refine(j - 1)
                refine(j)
            rising = False
    return best, when


def sample_times(t_end: float) -> np.ndarray:
    """The uniform output grid over [0, t_end]."""
    return np.linspace(0.0, t_end, SAMPLES) if t_end > 0 else np.zeros(1)


def _sorted_points(t: list[np.ndarray], y: list[np.ndarray], segment: list[np.ndarray]):
    times = np.concatenate(t)
    states = np.concatenate(y).reshape(-1, NSTATE)
    segments = np.concatenate(segment).astype(np.int32)
    order = np.lexsort((segments, times))
    times, states, segments = times[order], states[order], segments[order]
    keep = np.ones(len(times), dtype=bool)
    keep[1:] = (np.diff(times) > 0) | (np.diff(segments) != 0)
    return times[keep], states[keep], segments[keep]


# --- scipy ----------------------------------------------------------------------------


def _run_scipy(ride: NativeRide, options: ScipyIntegrator, t_max: float,
               contact: Contact) -> RawRide:
    from scipy.integrate import solve_ivp

    y = ride.initial_state()
    t0 = 0.0
    segment = 0
    last = ride.nsegments - 1
    stop_on_leave = contact is Contact.UNILATERAL
    left = None
    junctions: list[tuple[float, int, np.ndarray, np.ndarray]] = []
    pieces: list[tuple[Any, float, float, int, np.ndarray, np.ndarray]] = []
    statistics = {"nfev": 0, "nsteps": 0}
    steps = [0]  # steps over all segments, counted by the first event (once per step)
    outcome = None
    while True:
        values = ride.event_values(segment, t0, y)
        if not np.all(np.isfinite(values)):
            raise SolverError(f"a non-finite value {ride.where(t0, y, segment)}; no result "
                              "was produced", place=ride.place(t0, y, segment))
        if values[EVENT_SINGULAR] <= 0:
            reason = ride.singular_reason(segment, y)
            raise SolverError(ride.singular_message(reason, t0, y, segment),
                              place=ride.place(t0, y, segment))
        if values[EVENT_LEAVE] < 0:
            left = left or (t0, y.copy(), segment)
            if stop_on_leave:
                pieces.append((None, t0, t0, segment, np.array([t0]), y[None, :].copy()))
                outcome, t_end, y_end = Outcome.LEFT, t0, y.copy()
                break
        memo: dict[tuple[float, bytes], np.ndarray] = {}

        def values_at(t, state, _segment=segment, _memo=memo):
            key = (t, np.asarray(state).tobytes())
            found = _memo.get(key)
            if found is None:
                if len(_memo) > 64:
                    _memo.clear()
                found = _memo[key] = ride.event_values(_segment, t, state)
            return found

        def make_event(index: int, terminal: bool, direction: float):
            def event(t, point):
                if index == EVENT_SEGMENT_END:
                    steps[0] += 1
                    if steps[0] > RECORD_CAPACITY:  # the native driver's limit too
                        raise _StepLimitError(t, np.array(point, dtype=float))
                return values_at(t, point)[index]

            event.terminal = terminal
            event.direction = direction
            return event

        events = [make_event(EVENT_SEGMENT_END, True, 1.0),
                  make_event(EVENT_LEAVE, stop_on_leave, -1.0),
                  make_event(EVENT_STALL, True, -1.0),
                  make_event(EVENT_SINGULAR, True, -1.0)]

        def fun(t, state, _segment=segment):
            return ride.rhs(_segment, t, state)

        try:
            solution = solve_ivp(fun, (t0, t_max), y, method=options.method, rtol=options.rtol,
                                 atol=options.atol,
                                 max_step=min(event_safe_max_step(options.max_step),
                                              ride.segment_max_step(segment, y)),
                                 events=events,
                                 dense_output=True)
        except _NonFiniteError as fault:
            place = ride.place(fault.t, _last_finite(fault.y, y), segment)
            raise SolverError(f"the right-hand side is not finite {place.describe()}; "
                              "no result was produced", place=place) from None
        except _StepLimitError as fault:
            place = ride.place(fault.t, fault.y, segment)
            raise SolverError(f"scipy {options.method} took more than {RECORD_CAPACITY} steps "
                              f"(reached {place.describe()}); no result "
                              "was produced: raise the tolerances or --max-step, or lower "
                              "--t-max", place=place) from None
        statistics["nfev"] += int(solution.nfev)
        statistics["nsteps"] += len(solution.t) - 1
        if solution.status < 0:
            state = solution.y[:, -1]
            place = ride.place(float(solution.t[-1]), state, segment)
            raise SolverError(f"scipy {options.method} failed ({solution.message}) "
                              f"{place.describe()}; no result was produced", place=place)
        if not np.all(np.isfinite(solution.y)):
            raise SolverError(f"the solution became non-finite "
                              f"{ride.where(t0, y, segment)}; no result was produced",
                              place=ride.place(t0, y, segment))
        # Only where leaving ends the ride, as the native driver does.
        inside = _leave_inside(ride, segment, solution) if stop_on_leave else None
        if inside is not None:
            t_cross, y_cross = inside
            left = left or (t_cross, y_cross.copy(), segment)
            keep = solution.t < t_cross
            pieces.append((solution.sol, t0, t_cross, segment,
                           np.append(solution.t[keep], t_cross),
                           np.vstack([solution.y.T[keep], y_cross])))
            outcome, t_end, y_end = Outcome.LEFT, t_cross, y_cross.copy()
            break
        leave_times = solution.t_events[EVENT_LEAVE]
        if len(leave_times) and left is None:
            left = (float(leave_times[0]), solution.y_events[EVENT_LEAVE][0].copy(), segment)
        t_seg_end = float(solution.t[-1])
        y_seg_end = solution.y[:, -1].copy()
        pieces.append((solution.sol, t0, t_seg_end, segment, solution.t.copy(),
                       solution.y.T.copy()))
        if solution.status == 0:
            outcome, t_end, y_end = Outcome.TIME_LIMIT, t_seg_end, y_seg_end
            break
        fired = {i for i in range(4) if events[i].terminal and len(solution.t_events[i])
                 and solution.t_events[i][-1] == t_seg_end}
        priority = (EVENT_SINGULAR, EVENT_STALL, EVENT_LEAVE, EVENT_SEGMENT_END)
        which = next((i for i in priority if i in fired), EVENT_SEGMENT_END)
        if which == EVENT_SINGULAR:
            reason = ride.singular_reason(segment, y_seg_end)
            raise SolverError(ride.singular_message(reason, t_seg_end, y_seg_end, segment),
                              place=ride.place(t_seg_end, y_seg_end, segment))
        if which == EVENT_STALL:
            outcome, t_end, y_end = Outcome.STALLED, t_seg_end, y_seg_end
            break
        if which == EVENT_LEAVE:
            outcome, t_end, y_end = Outcome.LEFT, t_seg_end, y_seg_end
            break
        if segment == last:
            outcome, t_end, y_end = Outcome.LIP, t_seg_end, y_seg_end
            break
        status, y_plus = ride.junction(segment, y_seg_end)
        if status != 0:
            raise SolverError(ride.singular_message(2 if isinstance(ride.model, PaperModel)
                                                    else 1, t_seg_end, y_seg_end, segment),
                              place=ride.place(t_seg_end, y_seg_end, segment))
        junctions.append((t_seg_end, segment, y_seg_end, y_plus))
        t0, y = t_seg_end, y_plus
        segment += 1
    peak = (-math.inf, math.nan)
    for sol, _, _, seg, step_t, step_y in pieces:
        lam = ride.observe(step_y, np.full(len(step_t), seg))["normal_force_per_mass"]

        def dense_lambda(time: float, _sol=sol, _seg=seg) -> float:
            state = _sol(time)
            return float(ride.observe(state[None, :], np.array([_seg]))
                         ["normal_force_per_mass"][0])

        found = locate_peak(step_t, lam, dense_lambda, ride.lib.hp_ride_peak_iterations)
        if found[0] > peak[0]:
            peak = found
    grid = sample_times(t_end)
    ts, ys, ss = [], [], []
    for sol, start, stop, seg, step_t, step_y in pieces:
        ts.append(step_t)
        ys.append(step_y)
        ss.append(np.full(len(step_t), seg))
        if sol is not None:
            inside = grid[(grid > start) & (grid < stop)]
            if inside.size:
                ts.append(inside)
                ys.append(sol(inside).T)
                ss.append(np.full(inside.size, seg))
    t, states, segments = _sorted_points(ts, ys, ss)
    return RawRide(outcome, t_end, y_end, segment, left, junctions, t, states, segments,
                   statistics, peak if math.isfinite(peak[0]) else None)


def _leave_inside(ride: NativeRide, segment: int, solution: Any
                  ) -> tuple[float, np.ndarray] | None:
    """The first loss of contact of ``solution`` that solve_ivp's own event did not see:
    inside a step whose ends show none, or at the end of a last step that another event
    cut short (solve_ivp judged the whole step); ``(t, y)`` or None."""
    from scipy.optimize import brentq

    def value(t: float) -> float:
        return float(ride.event_values(segment, t, solution.sol(t))[EVENT_LEAVE])

    def root(a: float, b: float) -> tuple[float, np.ndarray]:
        t_cross = brentq(value, a, b, xtol=1e-15, rtol=4 * np.finfo(float).eps)
        return t_cross, np.asarray(solution.sol(t_cross), dtype=float)

    # The native driver's in-step search, with its constants (ride.h).
    lib = ride.lib
    samples, below, spacing = (lib.hp_ride_leave_samples, lib.hp_ride_leave_samples_below,
                               lib.hp_ride_leave_sample_dt)
    seen = solution.t_events[EVENT_LEAVE]
    ends = solution.t
    g_start = value(float(ends[0]))
    if g_start < 0:
        return None  # off at the start: the caller's check
    for a, b in zip(ends[:-1], ends[1:]):
        a, b = float(a), float(b)
        g_end = value(b)
        if g_end <= 0:  # the step's ends show it
            return None if len(seen) and a <= seen[0] <= b else root(a, b)
        if min(g_start, g_end) < below:
            count = max(samples, min(lib.HP_ODE_MAX_INSIDE, math.ceil((b - a) / spacing) - 1))
            t_a = a
            for j in range(1, count + 1):
                t_b = a + (b - a) * j / (count + 1)
                if value(t_b) <= 0:
                    return root(t_a, t_b)
                t_a = t_b
        g_start = g_end
    return None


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
    record_y = np.empty((RECORD_CAPACITY, NSTATE))
    record = ffi.new("hp_ode_record *")
    record.t = ffi.from_buffer("double[]", record_t)
    record.y = ffi.from_buffer("double[]", record_y)
    record.capacity = RECORD_CAPACITY
    samples = ffi.NULL
    sample_y = None
    if grid is not None:
        grid = np.ascontiguousarray(grid)
        sample_y = np.empty((len(grid), NSTATE))
        samples = ffi.new("hp_ode_samples *")
        samples.t = ffi.from_buffer("double[]", grid)
        samples.y = ffi.from_buffer("double[]", sample_y)
        samples.count = len(grid)
        status = lib.hp_ride_run(ride.struct, opt, result, record, samples)
    else:
        status = lib.hp_ride_run(ride.struct, opt, result, record, ffi.NULL)
    return status, result, record, record_t, record_y, samples, sample_y


def _run_native(ride: NativeRide, options: NativeIntegrator, t_max: float,
                contact: Contact) -> RawRide:
    status, result, record, record_t, record_y, _, _ = _native_call(ride, options, t_max,
                                                                    contact, None)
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
        raise SolverError(f"{what} {where}; no result was produced", place=place)
    if record.overflow:
        raise SolverError(f"the ride took more than {RECORD_CAPACITY} steps; raise the "
                          "tolerances or lower t_max")
    t_end = float(result.t)
    grid = sample_times(t_end)
    _, result2, record2, record_t2, record_y2, samples, sample_y = _native_call(
        ride, options, t_max, contact, grid)
    if int(result2.status) != status or float(result2.t) != t_end:
        raise SolverError("the native integrator is not deterministic (a second run with "
                          "output samples ended elsewhere)")
    nseg = int(result.nsegments)
    record_start = [int(result.record_start[k]) for k in range(nseg)] + [int(record.count)]
    sample_start = [int(result2.sample_start[k]) for k in range(nseg)] + [int(samples.filled)]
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
