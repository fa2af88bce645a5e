"""A whole run down the pipe (``halfpipe run``): hit after hit, wall to wall.

The pipe is two mirrored walls of one quarter-pipe cross-section (``quarter-pipe`` or
``superpipe``) either side of a flat of ``flat_width``; its axis falls at the incline.
The rider starts on the flat's centre line heading for the right wall, or (a drop-in,
``start="drop-in"``) at the left wall's lip heading down it, which is that wall's descent
(phase 4 below) before the first hit. Each hit is four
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

The climb's and the descent's rides are prepared once and restarted hit after hit
(:mod:`halfpipe_cli.forward.run_rides`); the pipe's walls are built once per shape.

The run ends at the pipe's end (``length`` along the axis), after ``hits`` hits, at a
stall on a climb (the rider turns back below the lip) or at a loss of contact below the
lip. Results are plain data: :class:`RunResult` ``to_dict()`` is the JSON; figures live
in :mod:`halfpipe_cli.report.run_plots`.
"""

from __future__ import annotations

import csv
import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from halfpipe_cli.errors import InputError, Parameter, SolverError
from halfpipe_cli.forward.ride import ExactModel, Outcome, Snow
from halfpipe_cli.forward.run_rides import PhaseRide, PhaseRider, flight_start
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
#: Where a run can start (``--start``).
STARTS = ("centre", "drop-in")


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


#: The phases of a run's trajectory rows.
PHASES = ("climb", "flight", "descent")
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
        return _pipe(wall.kind, wall.radius, wall.vert, wall.blend, width)

    def to_dict(self) -> dict[str, Any]:
        wall = self.climb
        return {"kind": wall.kind, "radius": wall.radius, "vert": wall.vert,
                "blend": wall.blend, "flat_width": 2 * wall.flat,
                "width_lip_to_lip": 2 * self.lip_x, "lip_height": self.lip_y}


@functools.lru_cache(maxsize=32)
def _pipe(kind: str, radius: float, vert: float, blend: float, width: float) -> Pipe:
    """The pipe of these walls, built once: its ramps are immutable, and building the
    descent's reversed pieces costs more than a hit's rides."""
    climb = QuarterPipe(radius, width / 2, vert, blend, name=kind)
    lip = climb.lip()
    return Pipe(climb, descent_ramp(climb), float(lip.x[0]), float(lip.y[0]),
                float(lip.theta[0]))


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
    speed_check: float = 0.0

    def work(self) -> dict[str, float]:
        return {"pumping": self.pumping, "friction": self.friction, "drag": self.drag,
                "landing": self.landing, "speed_check": self.speed_check}


@dataclass
class _Pieces:
    """The trajectory's rows, phase by phase, in the pipe's frame."""

    columns: dict[str, list[np.ndarray]] = field(default_factory=lambda: {
        name: [] for name in ("t", "hit", "phase", "x", "y", "z", "vx", "vy", "vz",
                              "normal_load_g", "h")})

    def add(self, **values: Any) -> None:
        count = len(values["t"])
        values["phase"] = PHASES.index(values["phase"])
        for name, column in self.columns.items():
            value = values[name]
            column.append(np.full(count, value, dtype=float) if np.ndim(value) == 0
                          else np.asarray(value, dtype=float))

    def build(self) -> RunTrajectory:
        joined = {name: (np.concatenate(parts) if parts else np.array([]))
                  for name, parts in self.columns.items()}
        joined["phase"] = np.array(PHASES)[joined["phase"].astype(int)]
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
    #: Where the run starts (:data:`STARTS`): ``centre``, on the flat's centre line heading
    #: for the right wall, or ``drop-in``, at the left wall's lip heading down it.
    start: str = "centre"
    #: The rider's speed check (physics.md §6): at each centre line after the first climb's
    #: start, a skid back to the CoM's speed there, if faster.
    speed_check: bool = False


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
        self.load_since_exit = 0.0
        self.end: dict[str, Any] = {}
        s = settings
        constants = {"g": s.g, "mass": s.mass, "integrator": s.integrator, "t_max": s.t_max,
                     "contact": s.contact}
        self.climb = PhaseRider(pipe.climb, s.pumping, s.snow, s.line_angle, **constants)
        descent_pumping = Pumping.named("none", {"h_const": self._crouch()})
        self.descent = PhaseRider(pipe.descent, descent_pumping, s.snow, s.line_angle,
                                  **constants)
        #: The CoM at the start in the pipe's frame: on the centre line, or at the left
        #: wall's lip for a drop-in (set by its descent).
        self.start_position = (0.0, self._crouch(), 0.0)
        #: The CoM's speed at the first climb's start (the speed check's target).
        self.reference_speed: float | None = None

    def _crouch(self) -> float:
        """The descent law's height: the climb law's on the flat at the centre line."""
        return float(self.settings.pumping.evaluate(0.0, 0.0)[0, 0])

    def _ride(self, rider: PhaseRider, v0: float, axial: float) -> PhaseRide:
        if self.settings.line_angle is not None:
            v0, axial = self._onto_line(rider, v0, axial)
        return rider.ride(v0, axial)

    def _onto_line(self, rider: PhaseRider, v0: float, axial: float) -> tuple[float, float]:
        """A carved line's start of a phase: the CoM's speed kept, its velocity turned onto
        the line, z' = σ' cos α / sin α (the edge turns it; no energy changes). Returns
        the CoM's speed across the pipe and its speed along it."""
        s = self.settings
        per_rate = rider.per_rate()
        alpha = math.radians(s.line_angle)
        cot = math.cos(alpha) / math.sin(alpha)
        rate = math.sqrt((v0 * v0 + axial * axial) / (per_rate**2 + cot**2))
        return per_rate * rate, rate * cot

    def _record_ride(self, tr: PhaseRide, hit: int, phase: str, sign: float,
                     descent: bool) -> None:
        x = sign * (self.pipe.lip_x - tr.com_x) if descent else sign * tr.com_x
        vx = -sign * tr.com_vx if descent else sign * tr.com_vx
        self.pieces.add(t=self.books.t + tr.t, hit=hit, phase=phase, x=x, y=tr.com_y,
                        z=self.books.z + tr.z, vx=vx, vy=tr.com_vy, vz=tr.axial_speed,
                        normal_load_g=tr.normal_force_per_mass / self.settings.g, h=tr.h)
        mass, b = self.settings.mass, self.books
        b.pumping += mass * float(tr.y_end[3])
        b.friction += mass * float(tr.y_end[6])
        b.drag += mass * float(tr.y_end[7])
        b.t += float(tr.t[-1])
        b.z += float(tr.z[-1])
        self.load_since_exit = max(self.load_since_exit, tr.max_normal_load_g)

    def _ended(self, tr: PhaseRide, hit: int, phase: str) -> str | None:
        """The run's outcome if this ride ended it (a stall, a loss of contact, the time
        limit), with where; None if it went on to the end of its ramp."""
        if tr.outcome is Outcome.LIP:
            return None
        where = {"hit": hit, "phase": phase, "time": self.books.t, "z": self.books.z,
                 "feet_height": float(tr.feet_y[-1]), "s": float(tr.s[-1])}
        if tr.outcome is Outcome.LEFT and tr.left_s is not None:
            where["s"] = tr.left_s
        self.end = where
        return tr.outcome.value

    def run(self) -> str:
        s = self.settings
        v, w = s.v0, s.snow.axial_speed
        if s.start == "drop-in":  # down the left wall to the centre line first
            ended, v, w = self._descend(1, -1.0, v, w, first=True)
            if ended is not None:
                return ended
        limit = s.hits if s.hits is not None else MAX_HITS
        for k in range(1, limit + 1):
            sign = 1.0 if k % 2 else -1.0
            v, w = self._check_speed(v, w)
            climb = self._ride(self.climb, v, w)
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
            ended, v, w = self._descend(k + 1, sign, *self._landing(state))
            if ended is not None:
                return ended
        raise AssertionError("unreachable")  # pragma: no cover

    def _descend(self, hit: int, sign: float, v: float, w: float,
                 first: bool = False) -> tuple[str | None, float, float]:
        """Ride down the wall of ``sign`` from its lip with CoM speed ``v`` down the wall
        and ``w`` along the pipe, to the centre line (leading to ``hit``; ``first``: the
        drop-in that starts the run): the run's outcome if that ended it (else None), and
        the CoM's speeds across and along the pipe there."""
        descent = self._ride(self.descent, v, w)
        if first:
            self.start_position = (sign * (self.pipe.lip_x - float(descent.com_x[0])),
                                   float(descent.com_y[0]), 0.0)
        self._record_ride(descent, hit, "descent", sign, descent=True)
        if (ended := self._ended(descent, hit, "descent")) is not None:
            return ended, v, w
        if self.books.z > self.settings.length:
            return self._past_end(hit), v, w
        return (None, float(math.hypot(descent.com_vx[-1], descent.com_vy[-1])),
                float(descent.axial_speed[-1]))

    def _check_speed(self, v: float, w: float) -> tuple[float, float]:
        """The speed check at a centre line (``settings.speed_check``): the CoM's velocity
        scaled back to its speed at the first climb's start if it is faster, the kinetic
        energy taken booked as ``speed_check`` work; the first centre line sets that speed.
        Returns the CoM's speeds across and along the pipe after it."""
        speed = math.hypot(v, w)
        if self.reference_speed is None:
            self.reference_speed = speed
        if not self.settings.speed_check or speed <= self.reference_speed:
            return v, w
        scale = self.reference_speed / speed
        self.books.speed_check += 0.5 * self.settings.mass * (self.reference_speed**2
                                                               - speed**2)
        return v * scale, w * scale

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

    def _flight(self, climb: PhaseRide, k: int, sign: float) -> np.ndarray:
        """Fly from the climb's lip exit; book the hit; return the landing state (x, y, z
        relative to the exit's z, vx, vy, vz in the climb's frame, drag work per mass)."""
        s, lib, ffi = self.settings, self.model.lib, self.model.ffi
        native = self.climb.native
        end_state = flight_start(climb)
        out = np.empty(int(lib.HP_FLIGHT_LANDING_NOUT))
        times = np.empty(FLIGHT_SAMPLES)
        path = np.empty((FLIGHT_SAMPLES, 7))
        status = lib.hp_ride_flight_landing(
            native.struct, self.pipe.climb.segments - 1, ffi.from_buffer("double[]", end_state),
            ffi.from_buffer("double[]", out), FLIGHT_SAMPLES,
            ffi.from_buffer("double[]", times), ffi.from_buffer("double[]", path))
        if status != 0:
            raise SolverError(f"the flight of hit {k} failed (integrator status {status})")
        vx, vy, vz = (float(climb.com_vx[-1]), float(climb.com_vy[-1]),
                      float(climb.axial_speed[-1]))
        z_exit = self.books.z
        landing = out[2:]
        self.hits.append(Hit(
            index=k, wall="right" if sign > 0 else "left", time=self.books.t,
            position=(sign * float(climb.com_x[-1]), float(climb.com_y[-1]), z_exit),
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


# --- the entry point --------------------------------------------------------------------

#: Keyword options of :func:`run` that are its own ([run] keys), beside the ride's.
RUN_OPTIONS = ("flat_width", "length", "hits", "line", "line_angle", "start",
               "speed_check")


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
    """The carved line's angle to the axis (degrees): ``line_angle``, else the heading
    atan2(v0, w0) of the start on the centre line (``v0``: the CoM's speed across the
    pipe there; see :func:`drop_in_speed` for a drop-in); None on the free line (where
    ``line_angle`` is refused)."""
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


def drop_in_speed(pipe: Pipe, v0: float, crouch: float, g: float, incline: float) -> float:
    """A drop-in's CoM speed across the pipe on the centre line without friction or drag,
    for its default line angle: √(v0² + 2 g cos β (y_lip − h)), the CoM falling from the
    lip's height (the lip is vertical) to the crouch's height ``h`` above the flat
    (energy, physics.md §6); ``incline`` in degrees."""
    drop = max(pipe.lip_y - crouch, 0.0)
    return math.sqrt(v0**2 + 2 * g * math.cos(math.radians(incline)) * drop)


def run(spec: Any = None, *, preset: str | None = None, scenario: str | Path | None = None,
        ramp: str | None = None, radius: float | None = None, vert: float | None = None,
        blend: float | None = None, flat_width: float | None = None,
        v0: float | None = None, axial_speed: float | None = None,
        mass: float | None = None, g: float | None = None, h: str | Pumping | None = None,
        pump: str | None = None, pump_params: Mapping[str, float] | list[str] | None = None,
        friction: float | None = None, drag_area: float | None = None,
        air_density: float | None = None, incline: float | None = None,
        length: float | None = None, hits: int | None = None, line: str | None = None,
        line_angle: float | None = None, start: str | None = None,
        speed_check: bool | None = None, integrator: str | None = None, method: str | None = None,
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
    default the start's heading, physics.md §6) and ``start`` (``centre``: ``v0`` across
    the pipe on the centre line; ``drop-in``: ``v0`` down the left wall from its lip, the
    default line angle then the heading on the centre line that the drop's energy gives,
    :func:`drop_in_speed`), ``speed_check`` (True: at each centre line after the first
    climb's start the rider skids back to the speed it had there, physics.md §6).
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
                                      "hits": hits, "line": line, "line_angle": line_angle,
                                      "start": start, "speed_check": speed_check})
    pipe = Pipe.build(spec.ramp, own.get("flat_width"))
    start_kind = own.get("start", STARTS[0])
    across = spec.require_v0() if start_kind == "centre" else drop_in_speed(
        pipe, spec.require_v0(), float(spec.pumping.evaluate(0.0, 0.0)[0, 0]), spec.g,
        spec.snow().incline)
    angle = carve_angle(own, across, spec.axial_speed)
    settings = RunSettings(
        pumping=spec.pumping, snow=spec.snow(), v0=spec.require_v0(), mass=spec.mass,
        g=spec.g, integrator=spec.integrator(), t_max=spec.solver.t_max,
        contact=spec.contact, length=own.get("length", DEFAULT_LENGTH),
        hits=own.get("hits"), line_angle=angle, start=start_kind,
        speed_check=bool(own.get("speed_check", False)))
    return ride_run(pipe, settings, _parameters(spec, pipe, settings, own.get("line", "free")))


def _parameters(spec: Any, pipe: Pipe, settings: RunSettings, line: str) -> dict[str, Any]:
    """The ``parameters`` of a run's JSON: everything that produced it."""
    return {"source": spec.scenario.source, "overridden": list(spec.scenario.overridden),
            "pipe": pipe.to_dict(), "rider": {"mass": spec.mass, "v0": spec.v0,
                                              "axial_speed": spec.axial_speed},
            "pumping": {"climb": spec.pumping.to_dict(),
                        "descent": "crouched at the climb law's height on the flat "
                                   "(constant h), set in the air after each landing"},
            "model": {**ExactModel(spec.snow(), settings.line_angle).to_dict(),
                      "snow": spec.snow().to_dict(), "g": spec.g, "contact": spec.contact,
                      "line": line, "line_angle": settings.line_angle,
                      "landing": "the impulse along the wall's normal stops the CoM's "
                                 "velocity across the wall (physics.md 6)"},
            "run": {"length": settings.length, "hits": settings.hits,
                    "flat_width": 2 * pipe.climb.flat, "start": settings.start,
                    "speed_check": settings.speed_check},
            "solver": spec.solver.to_dict()}


def ride_run(pipe: Pipe, settings: RunSettings, parameters: Mapping[str, Any]) -> RunResult:
    """The run of ``settings`` down ``pipe`` (see the module docstring)."""
    runner = _Run(pipe, settings)
    outcome = runner.run()
    trajectory = runner.pieces.build()
    if outcome == "end-of-pipe":
        keep = trajectory.z <= settings.length
        trajectory = RunTrajectory(**{name: getattr(trajectory, name)[keep]
                                      for name in RunTrajectory.__dataclass_fields__})
    return RunResult(
        start_speed=math.hypot(settings.v0, settings.snow.axial_speed),
        start_position=runner.start_position, hits=tuple(runner.hits), outcome=outcome,
        total_time=runner.books.t, distance_along_pipe=runner.books.z,
        end=runner.end, parameters=parameters, trajectory=trajectory,
        warnings_list=tuple(runner.warnings))


__all__ = ["CSV_COLUMNS", "DEFAULT_LENGTH", "Hit", "MAX_HITS", "Pipe", "RunResult",
           "RunSettings", "RunTrajectory", "descent_ramp", "parse_hits", "ride_run", "run"]
