"""A whole run down the pipe (``halfpipe run``): hit after hit, wall to wall.

The pipe is two mirrored walls of one quarter-pipe cross-section (``quarter-pipe`` or
``superpipe``) either side of a flat of ``flat_width``; its axis falls at the incline.
The rider starts on the flat's centre line heading for the right wall. Each hit is four
phases, every one ridden with the exact model of physics.md §5 (friction, drag, the
incline, the speed along the pipe):

1. the climb from the centre line to the lip: the ride of ``simulate`` on the wall with
   half the flat before it, with the climb's pumping law;
2. the flight from the lip with drag in 3-D until the CoM is back at the lip's height
   (``hp_ride_flight_landing``: its landing state and the drag work);
3. the landing on the same wall (the emitted ``landing``: the snow's impulse stops the
   CoM's velocity along the wall's normal; what it carried is booked as ``landing`` work);
4. the descent from the lip to the centre line, on the wall's mirror image ridden forward
   (:func:`descent_ramp`), crouched at the climb law's height on the flat (the descent
   law, physics.md §6: h changes freely in the air, where λ = 0).

The run ends at the pipe's end (``length`` along the axis), after ``hits`` hits, at a
stall on a climb (the rider turns back below the lip) or at a loss of contact below the
lip. Results are plain data: :class:`RunResult` ``to_dict()`` is the JSON; figures live
in :mod:`halfpipe_cli.report.run_plots`.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from halfpipe_cli.errors import InputError, Parameter, SolverError
from halfpipe_cli.forward.ride import ExactModel, Outcome, Snow
from halfpipe_cli.model.pumping import Pumping
from halfpipe_cli.model.ramps import CurvatureRamp, QuarterPipe, Ramp

#: The run's end when no ``length`` is given (m): FIS pipes are 120-170 m long.
DEFAULT_LENGTH = 150.0
#: Most hits of one run: the end of a run that neither reaches its length nor is given
#: ``hits`` (a level pipe ridden straight across never ends).
MAX_HITS = 200
#: Points of each flight's path in the trajectory.
FLIGHT_SAMPLES = 41
#: The lines a rider can take (``--line``).
LINES = ("free", "carve")


# --- results --------------------------------------------------------------------------


@dataclass(frozen=True)
class Hit:
    """One hit: the CoM at the lip exit and its flight, landing and the work so far.

    ``position`` is the CoM at the exit in the pipe's frame: x across (0 on the centre
    line, right wall at +x), y up in the cross-section, z along the axis (downhill) from
    the start. ``work`` sums each force's work (J) from the start to this exit.
    """

    index: int
    wall: str
    time: float
    position: tuple[float, float, float]
    speed: float
    vertical_speed: float
    axial_speed: float
    air_height: float
    air_time: float
    landing_speed: float
    landing_position: tuple[float, float, float]
    max_normal_load_g: float
    work: Mapping[str, float]

    def to_dict(self) -> dict[str, Any]:
        return {"index": self.index, "wall": self.wall, "time": self.time,
                "position": list(self.position),
                "exit": {"speed": self.speed, "vertical_speed": self.vertical_speed,
                         "axial_speed": self.axial_speed},
                "air_height": self.air_height, "air_time": self.air_time,
                "landing": {"speed": self.landing_speed,
                            "position": list(self.landing_position)},
                "max_normal_load_g": self.max_normal_load_g, "work": dict(self.work)}


#: CSV columns of a run's trajectory, with units (``phase``: climb, flight or descent).
CSV_COLUMNS = (("t", "s"), ("hit", ""), ("phase", ""), ("x", "m"), ("y", "m"), ("z", "m"),
               ("vx", "m/s"), ("vy", "m/s"), ("vz", "m/s"), ("speed", "m/s"),
               ("normal_load_g", "g"), ("h", "m"))


@dataclass(frozen=True)
class RunTrajectory:
    """The CoM through the run in the pipe's frame (arrays; ``phase`` of each row:
    ``climb``, ``flight`` or ``descent``; ``hit`` the hit the row leads to or belongs to;
    ``h`` is NaN in the air, the normal load 0)."""

    t: np.ndarray
    hit: np.ndarray
    phase: np.ndarray
    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    vx: np.ndarray
    vy: np.ndarray
    vz: np.ndarray
    normal_load_g: np.ndarray
    h: np.ndarray

    @property
    def speed(self) -> np.ndarray:
        return np.sqrt(self.vx**2 + self.vy**2 + self.vz**2)


@dataclass(frozen=True)
class RunResult:
    """A run: its start, its hits, how it ended and what produced it."""

    start_speed: float
    start_position: tuple[float, float, float]
    hits: tuple[Hit, ...]
    outcome: str
    total_time: float
    distance_along_pipe: float
    end: Mapping[str, Any]
    parameters: Mapping[str, Any]
    trajectory: RunTrajectory = field(repr=False)
    warnings_list: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """The JSON of ``halfpipe run --json``."""
        return {"start": {"speed": self.start_speed, "position": list(self.start_position)},
                "hits": [hit.to_dict() for hit in self.hits], "outcome": self.outcome,
                "end": dict(self.end), "total_time": self.total_time,
                "distance_along_pipe": self.distance_along_pipe,
                "warnings": list(self.warnings_list), "parameters": dict(self.parameters)}

    def warnings(self) -> list[str]:
        return list(self.warnings_list)

    def table(self) -> str:
        """The summary printed by ``halfpipe run``: one line per hit, then the end."""
        from halfpipe_cli.report.run_plots import run_table

        return run_table(self)

    def write_csv(self, path: str | Path) -> None:
        """The trajectory as CSV (``-`` for stdout; files atomically)."""
        from halfpipe_cli.report.io import output_text

        tr = self.trajectory
        columns = {"t": tr.t, "hit": tr.hit, "phase": tr.phase, "x": tr.x, "y": tr.y,
                   "z": tr.z, "vx": tr.vx, "vy": tr.vy, "vz": tr.vz, "speed": tr.speed,
                   "normal_load_g": tr.normal_load_g, "h": tr.h}
        with output_text(path, newline="", what=Parameter("csv")) as handle:
            writer = csv.writer(handle, lineterminator="\n")
            writer.writerow([name for name, _ in CSV_COLUMNS])
            for i in range(len(tr.t)):
                writer.writerow([columns["phase"][i] if name == "phase"
                                 else str(int(columns[name][i])) if name == "hit"
                                 else repr(float(columns[name][i]))
                                 for name, _ in CSV_COLUMNS])


# --- the pipe ---------------------------------------------------------------------------


def _reversed_piece(coefficients: np.ndarray, length: float) -> np.ndarray:
    """Ascending coefficients of ``p(length − t)`` for those of ``p(t)``."""
    flipped = np.polynomial.Polynomial(coefficients)(
        np.polynomial.Polynomial([length, -1.0]))
    return np.asarray(flipped.coef, dtype=float)


def descent_ramp(wall: CurvatureRamp) -> CurvatureRamp:
    """The wall ridden down, as a ramp ridden forward: its mirror image traversed from
    the lip to the start, ``κ_d(σ) = κ(L − σ)``, ``θ_d(σ) = −θ(L − σ)`` (the centre of
    curvature stays on the rider's side, κ_d > 0 on a valley). The feet start at (0, lip
    height); in the pipe's frame ``x = x_lip − x_d`` on the right wall."""
    breaks = wall.breaks
    total = float(breaks[-1])
    lengths = np.diff(breaks)
    pieces = [_reversed_piece(c, float(ell))
              for c, ell in zip(wall.coefficients[::-1], lengths[::-1])]
    new_breaks = total - breaks[::-1]
    lip = wall.lip()
    return CurvatureRamp(new_breaks - new_breaks[0], pieces, -float(lip.theta[0]),
                         (0.0, float(lip.y[0])))


@dataclass(frozen=True)
class Pipe:
    """The two walls and what the phases need of them: the climb (centre line to lip),
    the descent (lip to centre line), the lip's x and height and its tangent angle."""

    climb: QuarterPipe
    descent: CurvatureRamp
    lip_x: float
    lip_y: float
    lip_theta: float

    @classmethod
    def build(cls, wall: Ramp, flat_width: float | None) -> Pipe:
        if not isinstance(wall, QuarterPipe):
            raise InputError(f"a run needs walls of kind quarter-pipe or superpipe, not "
                             f"{wall.kind!r}", parameter="ramp")
        width = 2 * wall.flat if flat_width is None else float(flat_width)
        if not (math.isfinite(width) and width >= 0):
            raise InputError(f"expected a finite width >= 0 (m), got {flat_width!r}",
                             parameter="flat_width")
        climb = QuarterPipe(wall.radius, width / 2, wall.vert, wall.blend, name=wall.kind)
        lip = climb.lip()
        return cls(climb, descent_ramp(climb), float(lip.x[0]), float(lip.y[0]),
                   float(lip.theta[0]))

    def to_dict(self) -> dict[str, Any]:
        wall = self.climb
        return {"kind": wall.kind, "radius": wall.radius, "vert": wall.vert,
                "blend": wall.blend, "flat_width": 2 * wall.flat,
                "width_lip_to_lip": 2 * self.lip_x, "lip_height": self.lip_y}


# --- the run ----------------------------------------------------------------------------


@dataclass
class _Books:
    """The run's clock, position along the pipe and the work of each force so far (J)."""

    t: float = 0.0
    z: float = 0.0
    pumping: float = 0.0
    friction: float = 0.0
    drag: float = 0.0
    landing: float = 0.0

    def work(self) -> dict[str, float]:
        return {"pumping": self.pumping, "friction": self.friction, "drag": self.drag,
                "landing": self.landing}


@dataclass
class _Pieces:
    """The trajectory's rows, phase by phase, in the pipe's frame."""

    columns: dict[str, list[np.ndarray]] = field(default_factory=lambda: {
        name: [] for name in ("t", "hit", "phase", "x", "y", "z", "vx", "vy", "vz",
                              "normal_load_g", "h")})

    def add(self, **values: np.ndarray) -> None:
        count = len(values["t"])
        for name, column in self.columns.items():
            value = values[name]
            column.append(np.full(count, value, dtype=object if name == "phase" else float)
                          if np.ndim(value) == 0 else np.asarray(value))

    def build(self) -> RunTrajectory:
        joined = {name: (np.concatenate(parts) if parts else np.array([]))
                  for name, parts in self.columns.items()}
        joined["phase"] = joined["phase"].astype(str)
        joined["hit"] = joined["hit"].astype(int)
        return RunTrajectory(**joined)


@dataclass(frozen=True)
class RunSettings:
    """Everything a run needs beside the pipe: the rider, the physics, the solver."""

    pumping: Pumping
    snow: Snow
    v0: float
    mass: float
    g: float
    integrator: Any
    t_max: float
    contact: str
    length: float
    hits: int | None
    #: The carved line's angle to the axis (degrees; physics.md §6), None: the free line.
    line_angle: float | None = None


class _Run:
    """One run, phase by phase (see the module docstring)."""

    def __init__(self, pipe: Pipe, settings: RunSettings) -> None:
        from halfpipe_cli.native.build import load_model

        self.pipe, self.settings = pipe, settings
        self.model = load_model()
        self.books = _Books()
        self.pieces = _Pieces()
        self.hits: list[Hit] = []
        self.warnings: list[str] = []
        self.descent_pumping = Pumping.named("none", {"h_const": self._crouch()})
        self.load_since_exit = 0.0
        self.end: dict[str, Any] = {}
        self._native: dict[int, Any] = {}

    def _native_ride(self, ramp: Ramp, pumping: Pumping):
        """The ``hp_ride`` of a ramp (the climb or the descent) for the C calls outside a
        ride (the flight, the start's |P_σ|): the run's snow, line and constants."""
        from halfpipe_cli.forward.ride import NativeRide

        if id(ramp) not in self._native:
            s = self.settings
            self._native[id(ramp)] = NativeRide(ramp, pumping, ExactModel(s.snow, s.line_angle),
                                                g=s.g, mass=s.mass, v0=1.0)
        return self._native[id(ramp)]

    def _crouch(self) -> float:
        """The descent law's height: the climb law's on the flat at the centre line."""
        return float(self.settings.pumping.evaluate(0.0, 0.0)[0, 0])

    def _ride(self, ramp: Ramp, pumping: Pumping, v0: float, axial: float, check: bool):
        from halfpipe_cli.forward.simulation import ride

        s = self.settings
        if s.line_angle is not None:
            v0, axial = self._onto_line(ramp, pumping, v0, axial)
        snow = Snow(s.snow.friction, s.snow.drag_area, s.snow.air_density, s.snow.incline,
                    axial)
        return ride(ramp, pumping, ExactModel(snow, s.line_angle), v0=v0, mass=s.mass,
                    g=s.g, integrator=s.integrator, contact=s.contact, t_max=s.t_max,
                    check=check)

    def _onto_line(self, ramp: Ramp, pumping: Pumping, v0: float,
                   axial: float) -> tuple[float, float]:
        """A carved line's start of a phase: the CoM's speed kept, its velocity turned onto
        the line, z' = σ' cos α / sin α (the edge turns it; no energy changes). Returns
        the CoM's speed across the pipe and its speed along it."""
        s = self.settings
        per_rate = 1.0 / float(self._native_ride(ramp, pumping).initial_state()[2])  # |P_σ|
        alpha = math.radians(s.line_angle)
        cot = math.cos(alpha) / math.sin(alpha)
        rate = math.sqrt((v0 * v0 + axial * axial) / (per_rate**2 + cot**2))
        return per_rate * rate, rate * cot

    def _record_ride(self, result, hit: int, phase: str, sign: float, descent: bool) -> None:
        tr = result.trajectory
        x = sign * (self.pipe.lip_x - tr.com_x) if descent else sign * tr.com_x
        vx = -sign * tr.com_vx if descent else sign * tr.com_vx
        self.pieces.add(t=self.books.t + tr.t, hit=hit, phase=phase, x=x, y=tr.com_y,
                        z=self.books.z + tr.z, vx=vx, vy=tr.com_vy, vz=tr.axial_speed,
                        normal_load_g=tr.normal_force / (self.settings.mass * self.settings.g),
                        h=tr.h)
        work = result.work
        b = self.books
        b.pumping += work.pumping
        b.friction += work.friction
        b.drag += work.drag
        b.t += float(tr.t[-1])
        b.z += float(tr.z[-1])
        self.load_since_exit = max(self.load_since_exit, result.max_normal_load_g)

    def _ended(self, result, hit: int, phase: str) -> str | None:
        """The run's outcome if this ride ended it (a stall, a loss of contact, the time
        limit), with where; None if it went on to the end of its ramp."""
        outcome = result.outcome
        if outcome is Outcome.LIP:
            return None
        tr = result.trajectory
        where = {"hit": hit, "phase": phase, "time": self.books.t, "z": self.books.z,
                 "feet_height": float(tr.feet_y[-1]), "s": float(tr.s[-1])}
        if outcome is Outcome.LEFT and result.left_ramp is not None:
            where["s"] = result.left_ramp.s
        self.end = where
        return outcome.value

    def run(self) -> str:
        s = self.settings
        v, w = s.v0, s.snow.axial_speed
        limit = s.hits if s.hits is not None else MAX_HITS
        for k in range(1, limit + 1):
            sign = 1.0 if k % 2 else -1.0
            climb = self._ride(self.pipe.climb, s.pumping, v, w, check=k <= 1)
            self._record_ride(climb, k, "climb", sign, descent=False)
            if (ended := self._ended(climb, k, "climb")) is not None:
                return ended
            if self.books.z > s.length:
                return self._past_end(k)
            state = self._flight(climb, k, sign)
            if self.books.z > s.length:
                return self._past_end(k)
            if k == limit:
                if s.hits is None:
                    self.warnings.append(f"the run was stopped after {MAX_HITS} hits without "
                                         f"reaching its length ({s.length:g} m)")
                self.end = {"hit": k, "phase": "flight", "time": self.books.t,
                            "z": self.books.z}
                return "hits"
            v, w = self._landing(state)
            descent = self._ride(self.pipe.descent, self.descent_pumping, v, w,
                                 check=k <= 1)
            self._record_ride(descent, k + 1, "descent", sign, descent=True)
            if (ended := self._ended(descent, k + 1, "descent")) is not None:
                return ended
            if self.books.z > s.length:
                return self._past_end(k + 1)
            end = descent.trajectory
            v = float(math.hypot(end.com_vx[-1], end.com_vy[-1]))
            w = float(end.axial_speed[-1])
        raise AssertionError("unreachable")  # pragma: no cover

    def _past_end(self, hit: int) -> str:
        """The rider passed the pipe's end: the run ends there (its hits before it)."""
        self.hits = [h for h in self.hits if h.position[2] <= self.settings.length]
        tr = self.pieces.build()
        past = np.flatnonzero(tr.z > self.settings.length)
        t_end = float(np.interp(self.settings.length, tr.z[past[0] - 1: past[0] + 1],
                                tr.t[past[0] - 1: past[0] + 1])) if past[0] > 0 else 0.0
        self.books.t = t_end
        self.books.z = self.settings.length
        self.end = {"hit": hit, "phase": str(tr.phase[past[0]]), "time": t_end,
                    "z": self.settings.length}
        return "end-of-pipe"

    def _flight(self, climb, k: int, sign: float) -> np.ndarray:
        """Fly from the climb's lip exit; book the hit; return the landing state (x, y, z
        relative to the exit's z, vx, vy, vz in the climb's frame, drag work per mass)."""
        s, lib, ffi = self.settings, self.model.lib, self.model.ffi
        native = self._native_ride(self.pipe.climb, s.pumping)
        end_state = _end_state(climb)
        out = np.empty(int(lib.HP_FLIGHT_LANDING_NOUT))
        times = np.empty(FLIGHT_SAMPLES)
        path = np.empty((FLIGHT_SAMPLES, 7))
        status = lib.hp_ride_flight_landing(
            native.struct, self.pipe.climb.segments - 1, ffi.from_buffer("double[]", end_state),
            ffi.from_buffer("double[]", out), FLIGHT_SAMPLES,
            ffi.from_buffer("double[]", times), ffi.from_buffer("double[]", path))
        if status != 0:
            raise SolverError(f"the flight of hit {k} failed (integrator status {status})")
        exit_row = climb.trajectory
        vx, vy, vz = (float(exit_row.com_vx[-1]), float(exit_row.com_vy[-1]),
                      float(exit_row.axial_speed[-1]))
        z_exit = self.books.z
        landing = out[2:]
        self.hits.append(Hit(
            index=k, wall="right" if sign > 0 else "left", time=self.books.t,
            position=(sign * float(exit_row.com_x[-1]), float(exit_row.com_y[-1]), z_exit),
            speed=math.sqrt(vx * vx + vy * vy + vz * vz), vertical_speed=vy, axial_speed=vz,
            air_height=float(out[0]), air_time=float(out[1]),
            landing_speed=float(np.sqrt(np.sum(landing[3:6] ** 2))),
            landing_position=(sign * float(landing[0]), float(landing[1]),
                              z_exit + float(landing[2]) - float(end_state[4])),
            max_normal_load_g=self.load_since_exit, work=self.books.work()))
        self.load_since_exit = 0.0
        self.pieces.add(t=self.books.t + times, hit=k, phase="flight", x=sign * path[:, 0],
                        y=path[:, 1], z=z_exit + path[:, 2] - end_state[4], vx=sign * path[:, 3],
                        vy=path[:, 4], vz=path[:, 5], normal_load_g=0.0, h=math.nan)
        self.books.t += float(out[1])
        self.books.z += float(landing[2]) - float(end_state[4])
        self.books.drag += s.mass * float(landing[6])
        return landing

    def _landing(self, state: np.ndarray) -> tuple[float, float]:
        """The landing's impulse (the emitted ``landing`` on the wall at the lip): the
        CoM's speed down the wall and along the pipe after it; its loss is booked."""
        along, _, loss = self.model.function("landing")(
            [float(state[3]), float(state[4]), self.pipe.lip_theta])
        self.books.landing += self.settings.mass * float(loss)
        return -float(along), float(state[5])


def _end_state(result) -> np.ndarray:
    """The 8-value ride state at the end of a ride (ride.h), from its trajectory."""
    tr = result.trajectory
    state = np.zeros(8)
    state[0] = state[1] = float(tr.s[-1])
    state[2] = float(tr.ds_dt[-1])
    state[4] = float(tr.z[-1])
    state[5] = float(tr.axial_speed[-1])
    return state


# --- the entry point --------------------------------------------------------------------

#: Keyword options of :func:`run` that are its own ([run] keys), beside the ride's.
RUN_OPTIONS = ("flat_width", "length", "hits", "line", "line_angle")


def parse_hits(text: str | int | None) -> int | None:
    """``--hits N`` as a whole number (None if not given); the range is the scenario
    key's ([run].hits, 1 to 1000)."""
    from halfpipe_cli.config.scenario import SCHEMA, validate_value

    if text is None:
        return None
    try:
        value = int(str(text).strip(), 10)
    except ValueError:
        raise InputError(f"expected {SCHEMA['run']['hits'].describe()}, got {text!r}",
                         parameter="hits") from None
    return validate_value("hits", SCHEMA["run"]["hits"], value, "hits")


def run_options(scenario: Any, options: Mapping[str, Any]) -> dict[str, Any]:
    """The ``[run]`` settings: the scenario's, with the keyword options over them, each
    validated (errors name the parameter)."""
    from halfpipe_cli.config.scenario import SCHEMA, validate_value

    merged = dict(scenario.section("run"))
    for key in RUN_OPTIONS:
        if options.get(key) is not None:
            merged[key] = validate_value(key, SCHEMA["run"][key], options[key], key)
    return merged


def carve_angle(own: Mapping[str, Any], v0: float, axial_speed: float) -> float | None:
    """The carved line's angle to the axis (degrees): ``line_angle``, else the start's
    heading atan2(v0, w0); None on the free line (where ``line_angle`` is refused)."""
    line = own.get("line", "free")
    angle = own.get("line_angle")
    if line == "free":
        if angle is not None:
            raise InputError("applies to line carve", parameter="line_angle",
                             mentions=("line",))
        return None
    if angle is None:
        angle = math.degrees(math.atan2(v0, axial_speed))
    ExactModel(line_angle=angle)  # validates it: (0, 90] degrees
    return float(angle)


def run(spec: Any = None, *, preset: str | None = None, scenario: str | Path | None = None,
        ramp: str | None = None, radius: float | None = None, vert: float | None = None,
        blend: float | None = None, flat_width: float | None = None,
        v0: float | None = None, axial_speed: float | None = None,
        mass: float | None = None, g: float | None = None, h: str | Pumping | None = None,
        pump: str | None = None, pump_params: Mapping[str, float] | list[str] | None = None,
        friction: float | None = None, drag_area: float | None = None,
        air_density: float | None = None, incline: float | None = None,
        length: float | None = None, hits: int | None = None, line: str | None = None,
        line_angle: float | None = None,
        integrator: str | None = None, method: str | None = None,
        rtol: float | None = None, atol: float | None = None,
        max_step: float | None = None, t_max: float | None = None) -> RunResult:
    """Ride a whole run down the pipe, like ``halfpipe run``.

    The ride's options are those of :func:`~halfpipe_cli.forward.simulation.simulate` (the walls'
    ``radius``, ``vert``, ``blend`` of a ``quarter-pipe`` or ``superpipe``; ``v0`` across
    the pipe and ``axial_speed`` along it at the start, on the centre line; the climb's
    pumping law ``h`` or ``pump``; real snow; the solver). The run's own:
    ``flat_width`` (m, the whole flat; default twice the scenario's ``[ramp].flat``),
    ``length`` (m along the axis; default 150) and ``hits`` (stop after this many),
    ``line`` (``free``: the snow exerts the normal force and friction only; ``carve``:
    the board also holds the feet's velocity at ``line_angle`` degrees to the axis,
    default the start's heading, physics.md §6).
    Returns a :class:`RunResult`; its ``to_dict()`` is the JSON of ``halfpipe run``.
    """
    from halfpipe_cli.config.resolve import resolve_ride

    ride_options = {"ramp": ramp, "radius": radius, "vert": vert, "blend": blend,
                    "v0": v0, "axial_speed": axial_speed, "mass": mass, "g": g, "h": h,
                    "pump": pump, "pump_params": pump_params, "friction": friction,
                    "drag_area": drag_area, "air_density": air_density, "incline": incline,
                    "integrator": integrator, "method": method, "rtol": rtol, "atol": atol,
                    "max_step": max_step, "t_max": t_max}
    if spec is None:
        spec = resolve_ride(preset, scenario, **ride_options)
    else:
        spec = spec.replace(partial=False, **ride_options)
    if spec.model != "exact":
        raise InputError(f"a run rides the exact model only, not {spec.model!r}",
                         parameter="model")
    own = run_options(spec.scenario, {"flat_width": flat_width, "length": length,
                                      "hits": hits, "line": line, "line_angle": line_angle})
    angle = carve_angle(own, spec.require_v0(), spec.axial_speed)
    pipe = Pipe.build(spec.ramp, own.get("flat_width"))
    settings = RunSettings(
        pumping=spec.pumping, snow=spec.snow(), v0=spec.require_v0(), mass=spec.mass,
        g=spec.g, integrator=spec.integrator(), t_max=spec.solver.t_max,
        contact=spec.contact, length=own.get("length", DEFAULT_LENGTH),
        hits=own.get("hits"), line_angle=angle)
    parameters = {"source": spec.scenario.source, "overridden": list(spec.scenario.overridden),
                  "pipe": pipe.to_dict(), "rider": {"mass": spec.mass, "v0": spec.v0,
                                                    "axial_speed": spec.axial_speed},
                  "pumping": {"climb": spec.pumping.to_dict(),
                              "descent": "crouched at the climb law's height on the flat "
                                         "(constant h), set in the air after each landing"},
                  "model": {**ExactModel(spec.snow(), angle).to_dict(),
                            "snow": spec.snow().to_dict(), "g": spec.g,
                            "contact": spec.contact, "line": own.get("line", "free"),
                            "line_angle": angle,
                            "landing": "the impulse along the wall's normal stops the CoM's "
                                       "velocity across the wall (physics.md 6)"},
                  "run": {"length": settings.length, "hits": settings.hits,
                          "flat_width": 2 * pipe.climb.flat},
                  "solver": spec.solver.to_dict()}
    return ride_run(pipe, settings, parameters)


def ride_run(pipe: Pipe, settings: RunSettings, parameters: Mapping[str, Any]) -> RunResult:
    """The run of ``settings`` down ``pipe`` (see the module docstring)."""
    runner = _Run(pipe, settings)
    outcome = runner.run()
    trajectory = runner.pieces.build()
    if outcome == "end-of-pipe":
        keep = trajectory.z <= settings.length
        trajectory = RunTrajectory(**{name: getattr(trajectory, name)[keep]
                                      for name in RunTrajectory.__dataclass_fields__})
    h0 = float(settings.pumping.evaluate(0.0, 0.0)[0, 0])
    return RunResult(
        start_speed=math.hypot(settings.v0, settings.snow.axial_speed),
        start_position=(0.0, h0, 0.0), hits=tuple(runner.hits), outcome=outcome,
        total_time=runner.books.t, distance_along_pipe=runner.books.z,
        end=runner.end, parameters=parameters, trajectory=trajectory,
        warnings_list=tuple(runner.warnings))


__all__ = ["CSV_COLUMNS", "DEFAULT_LENGTH", "Hit", "MAX_HITS", "Pipe", "RunResult",
           "RunSettings", "RunTrajectory", "descent_ramp", "parse_hits", "ride_run", "run"]
