"""``halfpipe simulate``: the forward problem -- ride a ramp, report the exit and the air.

:func:`simulate` mirrors the command (keyword arguments for its options, a scenario or
preset underneath, flags overriding the file, or a ride specification of
:mod:`halfpipe_cli.config.resolve`) and returns a :class:`Simulation`, whose
:meth:`~Simulation.to_dict` is the JSON the command writes. :func:`ride` runs one model
on a ramp object directly (for designed ramps: the variational problem re-simulates its
candidates with it).

Physics: ``docs/physics.md`` §1–3; models, junctions, events and the paper model's
departures from exact physics: ``docs/forward.md``.
"""

from __future__ import annotations

import csv
import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

import halfpipe_cli.defaults as defaults
from halfpipe_cli.config.resolve import RideSpec, paper_model, resolve_ride, section_origin
from halfpipe_cli.config.scenario import Scenario, parse_numbers
from halfpipe_cli.errors import InputError, Parameter, as_read
from halfpipe_cli.forward.ride import (
    Contact,
    Curvature,
    ExactModel,
    Integrator,
    Model,
    NativeRide,
    Outcome,
    PaperModel,
    RawRide,
    default_integrator,
)
from halfpipe_cli.forward.summary import closed_flight, end_numbers, energy_book
from halfpipe_cli.model.pumping import Pumping
from halfpipe_cli.model.ramps import Jump, QuarterPipe, Ramp, SplineRamp, find_jumps
from halfpipe_cli.native.build import load_model
from halfpipe_cli.report.text import describe_ramp, table_row

DEFAULT_MASS = defaults.MASS
DEFAULT_G = defaults.G
DEFAULT_T_MAX = defaults.T_MAX
#: The CoM must stay this far (relative) from the centre of curvature: 1 − hκ ≥ this.
CENTRE_MARGIN = 1e-6
#: Validity thresholds of the paper model's approximation (warnings, docs/forward.md).
PAPER_DENOMINATOR_WARNING = 0.1   # 1 − hκ − ½h_σ² below this: approximate ρ_p near 0
PAPER_H_SIGMA_WARNING = 0.3       # |h_σ| above this is not small (½h_σ² > 0.045)
PAPER_LEVER_WARNING = 0.05        # |R × P_σ|/(|R||P_σ|) below this: eq. 3 nearly singular
JUNCTION_CORNER_TOLERANCE = 1e-9  # |h_σ| at a junction above this: the CoM path has a corner
KAPPA_JUMP_TOLERANCE = 1e-9  # 1/m: a smaller change of κ across a junction is no jump
EXACT_DRIFT_WARNING = 1e-6        # |E − W drift| of the exact model above this: warn
H_JUMP_TOLERANCE = 1e-9           # m: h jumping by more than this is not continuous
KINK_TOLERANCE = 1e-6             # a jump of h_σ above this is a kink of h (abs, min, max)
#: What a human rider can do (plausibility warnings): the CoM's height above the feet from
#: a deep crouch to standing tall (m), and the normal load a rider can hold (g).
HUMAN_H_RANGE = (0.3, 1.3)
HUMAN_MAX_LOAD = 8.0


@dataclass(frozen=True)
class RiderLimits:
    """What a rider can do; a ride beyond it is warned about (a result all the same).

    ``h_range`` is the range of the CoM height h (m) a human can take, ``max_load`` the
    normal load (g) a rider can hold.
    """

    h_range: tuple[float, float] = HUMAN_H_RANGE
    max_load: float = HUMAN_MAX_LOAD

    def __post_init__(self) -> None:
        low, high = (float(v) for v in self.h_range)
        if not (math.isfinite(low) and math.isfinite(high) and 0 <= low < high):
            raise InputError(f"expected MIN,MAX with 0 <= MIN < MAX (m), got {low:g},{high:g}",
                             parameter="h_range")
        if not (math.isfinite(self.max_load) and self.max_load > 0):
            raise InputError(f"expected a number of g > 0, got {self.max_load!r}",
                             parameter="max_load_warning")
        object.__setattr__(self, "h_range", (low, high))
        object.__setattr__(self, "max_load", float(self.max_load))

    def to_dict(self) -> dict[str, Any]:
        return {"h_range": list(self.h_range), "max_load_warning": self.max_load}


# --- results --------------------------------------------------------------------------


@dataclass(frozen=True)
class RideWarning:
    """A warning with where it applies (feet arc length, time and feet position) and the
    parameters its message names by their API names (``mentions``: a hint such as "lower
    max_step", which the CLI reads as "lower --max-step")."""

    code: str
    message: str
    s: tuple[float, float] | None = None
    time: tuple[float, float] | None = None
    position: tuple[float, float] | None = None
    mentions: tuple[str, ...] = ()

    def text(self) -> str:
        """The message as its reader calls the parameters (the CLI: by their flags)."""
        return as_read(self.message, self.mentions)

    def to_dict(self) -> dict[str, Any]:
        return {"code": self.code, "message": self.message,
                "s": list(self.s) if self.s else None,
                "time": list(self.time) if self.time else None,
                "position": list(self.position) if self.position else None,
                "mentions": list(self.mentions)}


@dataclass(frozen=True)
class ExitState:
    """The CoM at the end of the ride on the ramp (the lip, a take-off or a stall).

    ``air_height`` is the apex of the CoM's flight from here above the lip's height
    ``lip_height`` (the feet's height at the lip): negative when the apex stays below
    it, None while the rider is still on the ramp (time limit). A stalled rider's
    velocity is 0.
    """

    position: tuple[float, float]
    velocity: tuple[float, float]
    speed: float
    vertical_speed: float
    air_height: float | None
    lip_height: float = math.nan
    #: The speed along the pipe (m/s) and the flight's time (s; None: no flight from a lip).
    axial_speed: float = 0.0
    air_time: float | None = None

    def to_dict(self) -> dict[str, Any]:
        return {"position": list(self.position), "velocity": list(self.velocity),
                "speed": self.speed, "vertical_speed": self.vertical_speed,
                "air_height": self.air_height, "lip_height": self.lip_height,
                "axial_speed": self.axial_speed, "air_time": self.air_time}


@dataclass(frozen=True)
class Flight:
    """The flight from the lip with drag (physics.md §5) until the CoM is back at the
    lip's height: apex above the lip in the cross-section plane (m), time (s), landing
    speed (m/s) and distance along the pipe (m)."""

    apex: float
    time: float
    landing_speed: float
    distance_along_pipe: float

    def to_dict(self) -> dict[str, Any]:
        return {"apex": self.apex, "time": self.time, "landing_speed": self.landing_speed,
                "distance_along_pipe": self.distance_along_pipe}


@dataclass(frozen=True)
class WorkBudget:
    """Work done on the CoM over the ride (J): by the legs (pumping, with the junctions'
    energy changes), by friction and drag (both <= 0) and by gravity."""

    pumping: float
    friction: float
    drag: float
    gravity: float

    def to_dict(self) -> dict[str, Any]:
        return {"pumping": self.pumping, "friction": self.friction, "drag": self.drag,
                "gravity": self.gravity}


@dataclass(frozen=True)
class LeftRamp:
    """Where the rider first lost contact (λ < 0): time, feet arc length, feet position."""

    time: float
    s: float
    position: tuple[float, float]

    def to_dict(self) -> dict[str, Any]:
        return {"time": self.time, "s": self.s, "position": list(self.position)}


#: CSV columns of a trajectory, with units.
CSV_COLUMNS = (("t", "s"), ("s", "m"), ("ds_dt", "m/s"), ("feet_x", "m"), ("feet_y", "m"),
               ("com_x", "m"), ("com_y", "m"), ("com_vx", "m/s"), ("com_vy", "m/s"),
               ("h", "m"), ("normal_force", "N"), ("energy", "J"), ("z", "m"),
               ("axial_speed", "m/s"))


@dataclass(frozen=True)
class Trajectory:
    """The ride sampled at the integrator's steps and a uniform time grid (arrays).

    ``normal_force`` is λ (N), ``energy`` the CoM energy ``m(½|p'|² + g p_y)`` (J),
    ``pumping_work`` the running W (J). At a junction two rows share a time.
    """

    t: np.ndarray
    s: np.ndarray
    ds_dt: np.ndarray
    feet_x: np.ndarray
    feet_y: np.ndarray
    com_x: np.ndarray
    com_y: np.ndarray
    com_vx: np.ndarray
    com_vy: np.ndarray
    h: np.ndarray
    normal_force: np.ndarray
    energy: np.ndarray
    pumping_work: np.ndarray
    segment: np.ndarray
    extras: Mapping[str, np.ndarray] = field(default_factory=dict, repr=False)
    #: Position and speed along the pipe (m, m/s); running work of friction and drag (J).
    z: np.ndarray | None = None
    axial_speed: np.ndarray | None = None
    friction_work: np.ndarray | None = None
    drag_work: np.ndarray | None = None

    @property
    def speed(self) -> np.ndarray:
        """CoM speed |p'| (m/s)."""
        return np.hypot(self.com_vx, self.com_vy)

    def rows(self) -> np.ndarray:
        return np.column_stack([getattr(self, name) for name, _ in CSV_COLUMNS])


@dataclass(frozen=True)
class RideResult:
    """One model's ride: the JSON keys of ``halfpipe simulate`` and the trajectory."""

    model: str
    reached_lip: bool
    time_to_lip: float | None
    left_ramp: LeftRamp | None
    stalled: bool
    exit: ExitState
    pumping_work: float
    max_normal_load_g: float
    energy_drift: float
    warnings: tuple[RideWarning, ...]
    parameters: dict[str, Any]
    outcome: Outcome
    trajectory: Trajectory = field(repr=False)
    statistics: dict[str, int] = field(default_factory=dict, repr=False)
    flight: Flight | None = None
    work: WorkBudget | None = None

    @property
    def thrown_off(self) -> bool:
        """True if the rider left the ramp before the lip (``left_ramp`` says where;
        ``exit.air_height`` is then the apex of that flight above the lip's height)."""
        return self.outcome is Outcome.LEFT

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of this ride."""
        return {
            "model": self.model,
            "reached_lip": self.reached_lip,
            "time_to_lip": self.time_to_lip,
            "left_ramp": self.left_ramp.to_dict() if self.left_ramp else None,
            "stalled": self.stalled,
            "exit": self.exit.to_dict(),
            "pumping_work": self.pumping_work,
            "flight": self.flight.to_dict() if self.flight else None,
            "work": self.work.to_dict() if self.work else None,
            "max_normal_load_g": self.max_normal_load_g,
            "energy_drift": self.energy_drift,
            "warnings": [w.to_dict() for w in self.warnings],
            "parameters": self.parameters,
        }


_DIFFERENCES = (
    ("exit_speed", lambda r: r.exit.speed),
    ("vertical_speed", lambda r: r.exit.vertical_speed),
    ("air_height", lambda r: r.exit.air_height),
    ("time_to_lip", lambda r: r.time_to_lip),
    ("pumping_work", lambda r: r.pumping_work),
    ("max_normal_load_g", lambda r: r.max_normal_load_g),
)


@dataclass(frozen=True)
class Simulation:
    """The result of :func:`simulate`: one ride per model asked for."""

    rides: tuple[RideResult, ...]
    ramp: Ramp | None = field(default=None, repr=False, compare=False)

    def __getitem__(self, model: str) -> RideResult:
        for ride_result in self.rides:
            if ride_result.model == model:
                return ride_result
        raise KeyError(model)

    @property
    def models(self) -> tuple[str, ...]:
        return tuple(r.model for r in self.rides)

    @property
    def ride(self) -> RideResult:
        """The ride, when one model was asked for (else index by model: ``result["exact"]``)."""
        if len(self.rides) != 1:
            raise AttributeError(f"this simulation has {len(self.rides)} rides "
                                 f"({', '.join(self.models)}): use result['exact'] or "
                                 "result['paper']")
        return self.rides[0]

    def differences(self) -> dict[str, Any]:
        """Paper minus exact, for ``--model both``."""
        exact, paper = self["exact"], self["paper"]
        out: dict[str, Any] = {"definition": "paper minus exact"}
        for name, get in _DIFFERENCES:
            a, b = get(paper), get(exact)
            out[name] = None if a is None or b is None else a - b
        out["exit_position"] = [paper.exit.position[0] - exact.exit.position[0],
                                paper.exit.position[1] - exact.exit.position[1]]
        return out

    def to_dict(self) -> dict[str, Any]:
        """The JSON of ``halfpipe simulate``: one ride object, or one per model plus
        ``differences`` for ``--model both``."""
        if len(self.rides) == 1:
            return self.rides[0].to_dict()
        out: dict[str, Any] = {r.model: r.to_dict() for r in self.rides}
        out["differences"] = self.differences()
        return out

    def table(self) -> str:
        """A short summary table."""
        first = self.rides[0].parameters
        lines = [f"ramp: {describe_ramp(first['ramp'])}",
                 f"rider: m = {first['rider']['mass']:g} kg, v0 = {first['rider']['v0']:g} m/s"
                 f" (CoM); pumping h = {first['pumping']['h']}"]
        snow = first["model"].get("snow")
        if snow:
            lines.append(f"snow: friction mu = {snow['friction']:g}, drag area C_dA = "
                         f"{snow['drag_area']:g} m^2, air density {snow['air_density']:g} kg/m^3, "
                         f"incline {snow['incline']:g} deg, speed along the pipe "
                         f"{snow['axial_speed']:g} m/s at the start; g = {first['model']['g']:g}"
                         " m/s^2")
        for r in self.rides:
            if r.model == "paper":
                m = r.parameters["model"]
                lines.append(f"paper model: O = ({m['origin'][0]:g}, {m['origin'][1]:g}) m, "
                             f"curvature {m['curvature']}, gravity {m['gravity']}")
        header = f"  {'':<24}" + "".join(f"{r.model:>14}" for r in self.rides)
        lines += ["", header]

        def row(label: str, values: Sequence[Any]) -> str:
            return table_row(label, values, 24, 14)

        lines.append(row("outcome", [r.outcome.value for r in self.rides]))
        lines.append(row("time to lip (s)", [r.time_to_lip for r in self.rides]))
        lines.append(row("left ramp at s (m)",
                         [r.left_ramp.s if r.left_ramp else None for r in self.rides]))
        lines.append(row("exit speed (m/s)", [r.exit.speed for r in self.rides]))
        lines.append(row("vertical speed (m/s)", [r.exit.vertical_speed for r in self.rides]))
        lines.append(row("air height (m)", [r.exit.air_height for r in self.rides]))
        lines.append(row("pumping work (J)", [r.pumping_work for r in self.rides]))
        if any(r.parameters["model"].get("snow") for r in self.rides):
            lines.append(row("air time (s)", [r.exit.air_time for r in self.rides]))
            lines.append(row("speed along pipe (m/s)", [r.exit.axial_speed for r in self.rides]))
            lines.append(row("friction work (J)",
                             [r.work.friction if r.work else None for r in self.rides]))
            lines.append(row("drag work (J)",
                             [r.work.drag if r.work else None for r in self.rides]))
        lines.append(row("max normal load (g)", [r.max_normal_load_g for r in self.rides]))
        lines.append(row("energy drift", [r.energy_drift for r in self.rides]))
        lines += [f"  {r.model}: {sentence}" for r in self.rides
                  if (sentence := thrown_off_sentence(r))]
        # A warning both models give (one about the ramp) is printed once, for both.
        models: dict[str, list[str]] = {}
        for r in self.rides:
            for w in r.warnings:
                models.setdefault(w.text(), []).append(r.model)
        lines += [f"  warning ({', '.join(m)}): {message}" for message, m in models.items()]
        return "\n".join(lines)

    def warnings(self) -> list[str]:
        """Every ride's warnings, one line each: ``MODEL model: message``."""
        return [f"{r.model} model: {w.text()}" for r in self.rides for w in r.warnings]

    def write_csv(self, path: str | Path) -> None:
        """The trajectories as CSV (``-`` for stdout; files atomically): a ``model``
        column, then :data:`CSV_COLUMNS`."""
        from halfpipe_cli.report.io import output_text

        with output_text(path, newline="", what=Parameter("csv")) as handle:
            writer = csv.writer(handle, lineterminator="\n")
            writer.writerow(["model", *(name for name, _ in CSV_COLUMNS)])
            for r in self.rides:
                for values in r.trajectory.rows():
                    writer.writerow([r.model, *(repr(float(v)) for v in values)])

def thrown_off_sentence(result: RideResult) -> str | None:
    """``thrown off at s = …`` for a ride that left the ramp before the lip (else None),
    with what its air height then means."""
    if not result.thrown_off or result.left_ramp is None:
        return None
    left, exit_state = result.left_ramp, result.exit
    apex = exit_state.air_height
    text = (f"thrown off at s = {left.s:.4g} m (t = {left.time:.4g} s, feet at "
            f"({left.position[0]:.4g}, {left.position[1]:.4g}) m), before the lip")
    if apex is None:
        return text
    side = "above" if apex >= 0 else "below"
    return (text + f"; the CoM's apex after it is {abs(apex):.4g} m {side} the lip's "
            f"height ({exit_state.lip_height:.4g} m)")


# --- checks before integrating --------------------------------------------------------


@dataclass(frozen=True)
class PumpingViolation:
    """Where a pumping law breaks 0 < h < 1/κ (or is not finite) on a ramp.

    ``condition``: ``h-finite``, ``h-positive``, ``h-below-radius``, ``h-continuous`` or
    ``h-kink-pull`` (see :func:`pumping_violations`); ``s`` the feet arc
    length, ``x``, ``y`` the feet, ``h`` the CoM height and ``radius`` 1/κ there (None
    where κ ≤ 0 or h is not finite); ``message`` the text :func:`check_pumping` raises,
    which names the parameters ``mentions`` by their API names.
    """

    condition: str
    message: str
    s: float
    x: float
    y: float
    h: float
    radius: float | None
    mentions: tuple[str, ...] = ()

    def where(self) -> dict[str, Any]:
        return {"s": self.s, "x": self.x, "y": self.y, "h": self.h, "radius": self.radius}


def pumping_violations(ramp: Ramp, pumping: Pumping,
                       contact: Contact = Contact.UNILATERAL) -> list[PumpingViolation]:
    """Every kind of violation of 0 < h < 1/κ on each segment, the first of each kind
    (in :func:`check_pumping`'s order: not finite, not positive, not below 1/κ), then
    h jumping (``h-continuous``) and, with unilateral ``contact``, a kink of h that takes
    a pull from the ramp (``h-kink-pull``).

    Found once per (ramp object, law, contact): a ramp is not changed after it is built,
    and a law is a value (equal laws give the same violations).
    """
    contact = Contact(contact)
    memo = ramp.__dict__.setdefault("_pumping_violations", {})
    try:
        key = (pumping, contact)
        found = memo.get(key)
    except TypeError:  # a law that cannot be a key: checked every time
        key, found = None, None
    if found is None:
        found = _pumping_violations(ramp, pumping, contact)
        if key is not None:
            if len(memo) >= 256:
                memo.clear()
            memo[key] = tuple(found)
    return list(found)


def smooth_laws_pass(ramp: Ramp, laws: Sequence[Pumping], block: int = 64) -> np.ndarray:
    """Per law, True if :func:`pumping_violations` finds nothing for it on ``ramp``
    (either contact): the checks of :func:`_pumping_violations` -- h and its derivatives
    finite, h > 0, 1 - hκ at least the margin -- on the same points, for many laws at
    once. Only for smooth laws (no jumps or kinks to look for); a False means the law
    breaks one, and :func:`check_pumping` says which and where."""
    if not all(law.smooth for law in laws):
        raise ValueError("smooth_laws_pass checks smooth laws only")
    parts = _check_points(ramp)
    points = np.column_stack([np.concatenate([p.y for _, p in parts]),
                              np.concatenate([s for s, _ in parts])])
    kappa = np.concatenate([p.kappa for _, p in parts])
    passes = np.empty(len(laws), dtype=bool)
    for start in range(0, len(laws), block):
        chunk = laws[start:start + block]
        values = np.stack([law.native()(points, law.native_parameters) for law in chunk])
        h = values[:, :, 0]
        finite = np.all(np.isfinite(values[:, :, [0, 1, 2, 5, 6, 7]]), axis=(1, 2))
        inside = np.all(h > 0, axis=1) & np.all(~(1 - h * kappa < CENTRE_MARGIN), axis=1)
        passes[start:start + len(chunk)] = finite & inside
    return passes


def _check_points(ramp: Ramp) -> tuple[tuple[np.ndarray, Any], ...]:
    """Per segment, the feet arc lengths and the ramp's points on its check grid; once per
    ramp object (a ramp is not changed after it is built), whatever the law checked."""
    found = ramp.__dict__.get("_check_points")
    if found is None:
        grids = [ramp.check_grid(segment) for segment in range(ramp.segments)]
        lengths = np.split(ramp.arc_length(np.concatenate(grids)),  # one quadrature for all
                           np.cumsum([len(u) for u in grids])[:-1])
        found = tuple((s, ramp.evaluate(u, segment))
                      for segment, (u, s) in enumerate(zip(grids, lengths)))
        ramp.__dict__["_check_points"] = found
    return found


def _pumping_violations(ramp: Ramp, pumping: Pumping,
                        contact: Contact) -> list[PumpingViolation]:
    found: list[PumpingViolation] = []
    for segment, (s, points) in enumerate(_check_points(ramp)):
        values = pumping.evaluate(points.y, s)
        h = values[:, 0]

        def where(i: int, s=s, points=points) -> str:
            return f"at s = {s[i]:.4g} m (feet at ({points.x[i]:.4g}, {points.y[i]:.4g}) m)"

        def record(condition: str, i: int, message: str, s=s, points=points,
                   h=h) -> PumpingViolation:
            kappa = float(points.kappa[i])
            radius = 1 / kappa if kappa > 0 and math.isfinite(kappa) else None
            return PumpingViolation(condition, message, float(s[i]), float(points.x[i]),
                                    float(points.y[i]), float(h[i]), radius)

        bad = np.flatnonzero(~np.all(np.isfinite(values[:, [0, 1, 2, 5, 6, 7]]), axis=1))
        if bad.size:
            found.append(record("h-finite", bad[0], f"pumping: h = {pumping.formula()} or "
                                f"its derivatives are not finite {where(bad[0])}"))
        low = np.flatnonzero(h <= 0)
        if low.size:
            i = low[0]
            found.append(record("h-positive", i, f"pumping: the CoM height h = {h[i]:.4g} m "
                                f"{where(i)} is not positive; h must satisfy 0 < h < 1/kappa "
                                "along the whole ramp"))
        margin = 1 - h * points.kappa
        high = np.flatnonzero(margin < CENTRE_MARGIN)
        if high.size:
            i = high[0]
            found.append(record("h-below-radius", i, f"pumping: the CoM height h = "
                                f"{h[i]:.4g} m {where(i)} is not below the radius of "
                                f"curvature 1/kappa = {1 / points.kappa[i]:.4g} m there; h "
                                "must satisfy 0 < h < 1/kappa along the whole ramp"))
        if bad.size or pumping.smooth:
            continue  # jumps and kinks: only in a formula that may have them, if finite
        steps = find_jumps(ramp, segment, lambda p, s_: pumping.along(p, s_)[:, :2].T,
                           H_JUMP_TOLERANCE, limit=1)
        for step in steps:
            if _found_at(found, "h-continuous", step.s):
                continue  # the previous segment's, at a junction
            found.append(_jump_violation(
                "h-continuous", step, pumping.evaluate(step.y, step.s)[0, 0],
                f"pumping: h = {pumping.formula()} jumps from {step.before:.4g} to "
                f"{step.after:.4g} m at s = {step.s:.4g} m (feet at ({step.x:.4g}, "
                f"{step.y:.4g}) m): the CoM cannot jump; h must be continuous along the "
                "ramp"))
        if contact is Contact.UNILATERAL and not steps:
            pulls = [k for k in pumping_kinks(ramp, pumping, segment)
                     if k.size < 0 and not _found_at(found, "h-kink-pull", k.s)]
            if pulls:
                kink = pulls[0]
                found.append(_jump_violation(
                    "h-kink-pull", kink, pumping.evaluate(kink.y, kink.s)[0, 0],
                    f"pumping: h = {pumping.formula()} has a kink at s = {kink.s:.4g} m "
                    f"(feet at ({kink.x:.4g}, {kink.y:.4g}) m) where its slope along the "
                    f"ramp drops at once from {kink.before:.4g} to {kink.after:.4g}: "
                    "stopping the CoM's motion along the normal at once takes a pull from "
                    "the ramp (an impulse m*ds/dt*(jump) < 0), which a unilateral contact "
                    "cannot give, so a real rider is thrown off there; smooth h (the "
                    "stand-up strategy is C3) or use contact='bilateral'", ("contact",)))
    return found


def pumping_kinks(ramp: Ramp, pumping: Pumping, segment: int | None = None) -> list[Jump]:
    """Where h has a kink along the ramp (``abs``, ``min``, ``max`` in a formula): points
    of a segment (or of all) where h_σ jumps; ``before``/``after`` are h_σ either side."""
    if pumping.smooth:
        return []
    segments = range(ramp.segments) if segment is None else (segment,)
    return _distinct([kink for k in segments for kink in find_jumps(
        ramp, k, lambda p, s: pumping.along(p, s)[:, 1:].T, KINK_TOLERANCE)])


def _same_place(a: float, b: float) -> bool:
    return abs(a - b) <= 1e-9 * max(1.0, abs(a))


def _found_at(found: list[PumpingViolation], condition: str, s: float) -> bool:
    return any(v.condition == condition and _same_place(s, v.s) for v in found)


def _distinct(jumps: list[Jump]) -> list[Jump]:
    """``jumps`` without repeats: one exactly at a junction is found by the segments on
    both sides (a spline has one at each survey point)."""
    kept: list[Jump] = []
    for jump in jumps:
        if not any(_same_place(jump.s, k.s) for k in kept):
            kept.append(jump)
    return kept


def _jump_violation(condition: str, jump: Jump, h: float, message: str,
                    mentions: tuple[str, ...] = ()) -> PumpingViolation:
    return PumpingViolation(condition, message, jump.s, jump.x, jump.y, float(h), None,
                            mentions)


def check_pumping(ramp: Ramp, pumping: Pumping,
                  contact: Contact | str = Contact.UNILATERAL) -> None:
    """Require 0 < h < 1/κ (and finite h, h_σ) along the whole ramp, h continuous and,
    with unilateral ``contact``, no kink of h that would need the ramp to pull; before
    integrating."""
    found = pumping_violations(ramp, pumping, Contact(contact))
    if found:
        raise InputError(found[0].message, mentions=found[0].mentions)


# --- one ride -------------------------------------------------------------------------


def ride(ramp: Ramp, pumping: Pumping, model: Model | str = "exact", *, v0: float,
         mass: float = DEFAULT_MASS, g: float = DEFAULT_G,
         integrator: Integrator | None = None, contact: Contact | str = Contact.UNILATERAL,
         t_max: float = DEFAULT_T_MAX, parameters: Mapping[str, Any] | None = None,
         check: bool = True, limits: RiderLimits | None = None) -> RideResult:
    """Ride ``ramp`` with ``pumping`` under one model; return its :class:`RideResult`.

    Parameters
    ----------
    ramp, pumping
        The feet path (:mod:`halfpipe_cli.model.ramps`) and the CoM height law.
    model
        :class:`~halfpipe_cli.forward.ride.ExactModel`,
        :class:`~halfpipe_cli.forward.ride.PaperModel` or ``"exact"`` / ``"paper"`` (the
        paper model then takes the ramp's default origin, its approximate curvature and
        full gravity).
    v0, mass, g
        CoM speed at the start (m/s), rider mass (kg), gravity (m/s²).
    integrator
        :class:`~halfpipe_cli.forward.ride.NativeIntegrator` (default; scipy's for a ramp
        of more segments than it takes) or
        :class:`~halfpipe_cli.forward.ride.ScipyIntegrator` (the cross-check).
    contact
        ``unilateral`` (leaving the ramp ends the ride) or ``bilateral``.
    t_max
        Time limit (s).
    parameters
        Extra entries for the result's ``parameters`` (e.g. the scenario source).
    check
        Check 0 < h < 1/κ along the ramp first.
    limits
        What the rider can do (:class:`RiderLimits`; default a human's): h outside its
        range, or a normal load above its limit, gets a warning.

    Raises
    ------
    InputError
        Bad parameters, or a pumping law that violates 0 < h < 1/κ.
    SolverError
        A singularity, a non-finite value or an integrator failure (no result).
    """
    for name, value in (("v0", v0), ("mass", mass), ("g", g), ("t_max", t_max)):
        if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
            raise InputError(f"expected a finite number > 0, got {value!r}", parameter=name)
    model = _model_object(model, ramp)
    integrator = integrator or default_integrator(ramp)
    contact = Contact(contact)
    limits = limits or RiderLimits()
    if check:
        check_pumping(ramp, pumping, contact)
    native = NativeRide(ramp, pumping, model, g=g, mass=mass, v0=v0)
    if isinstance(model, PaperModel) and (
            problem := origin_at_the_start(ramp, pumping, model.origin)):
        raise InputError(problem, parameter="origin")
    raw, obs, integrator, missed, again = _integrate(native, integrator, t_max, contact)
    used = {
        "ramp": ramp.to_dict(),
        "rider": {"mass": float(mass), "v0": float(v0)},
        "rider_limits": limits.to_dict(),
        "pumping": pumping.to_dict(),
        "model": {**model.to_dict(), "g": float(g), "contact": contact.value,
                  "junctions": [float(j) for j in ramp.junctions]},
        "solver": {**integrator.to_dict(), "t_max": float(t_max)},
    }
    used.update(parameters or {})
    result = _result(native, raw, obs, model, contact, used)
    return dataclasses.replace(result, warnings=result.warnings + tuple(
        plausibility_warnings(result, limits)) + _resolved_warning(missed, again))


def _integrate(native: NativeRide, integrator: Integrator, t_max: float, contact: Contact):
    """Integrate and observe a ride: ``(raw, obs, integrator, missed, again)``. A loss of
    contact its samples show but the leave event missed (``missed``: when and how low)
    has it ridden again with short steps (``integrator`` then says so; ``again``: what
    that ride still missed)."""
    raw = integrator.run(native, t_max, contact)
    obs = native.observe(raw.y, raw.segment)
    missed = _missed_loss_of_contact(native, raw, obs, contact)
    again = None
    if missed is not None:
        # The leave event's search inside steps missed it (a dip from above 2 g at both
        # ends of one step): the samples show it, so ride again with short steps.
        integrator = dataclasses.replace(
            integrator, max_step=min(integrator.max_step, RESOLVE_MAX_STEP))
        raw = integrator.run(native, t_max, contact)
        obs = native.observe(raw.y, raw.segment)
        again = _missed_loss_of_contact(native, raw, obs, contact)
    return raw, obs, integrator, missed, again


def _resolved_warning(missed: tuple[float, float] | None,
                      again: tuple[float, float] | None) -> tuple[RideWarning, ...]:
    """The ``contact-resolved`` warning of a ride integrated again (none otherwise)."""
    if missed is None:
        return ()
    t_missed, lowest = missed
    text = (f"the first integration stepped over a loss of contact (lambda down to "
            f"{lowest:.3g} g at t = {t_missed:.4g} s between its event checks) and was "
            f"repeated with steps of at most {RESOLVE_MAX_STEP:g} s")
    if again is not None:
        text += (f"; lambda still reaches {again[1]:.3g} g at t = {again[0]:.4g} s unseen: "
                 "the outcome is not reliable, lower max_step")
    return (RideWarning("contact-resolved", text, None, (t_missed, t_missed),
                        mentions=("max_step",)),)


#: The step bound of a ride integrated again because its samples show a loss of contact
#: that the leave event did not see (s).
RESOLVE_MAX_STEP = 1e-3


def _missed_loss_of_contact(native: NativeRide, raw: RawRide,
                            obs: Mapping[str, np.ndarray], contact: Contact
                            ) -> tuple[float, float] | None:
    """With unilateral contact, the first sample of a ride that did not end by leaving
    the ramp where lambda/(mg) is below the leave tolerance: ``(t, lambda/(mg))``
    (``obs``: the ride's observed samples)."""
    if contact is not Contact.UNILATERAL or raw.outcome is Outcome.LEFT or not len(raw.t):
        return None
    load = obs["normal_force_per_mass"] / native.g
    below = np.flatnonzero(load < -native.lib.hp_ride_leave_tolerance * (1 + 1e-3))
    return None if not below.size else (float(raw.t[below[0]]), float(load[below].min()))


#: An interpolating spline whose curvature changes sign this often is probably following
#: survey noise (a kicker or an S-bend changes sign once or twice).
SPLINE_WIGGLES = 3


def _spline_wiggles(ramp: Ramp) -> RideWarning | None:
    """A hint for a spline through the points (no smoothing) that turns left and right
    :data:`SPLINE_WIGGLES` times or more along its check grid (None otherwise)."""
    if not isinstance(ramp, SplineRamp) or ramp.smoothing != 0.0:
        return None
    kappa = ramp.evaluate(ramp.check_grid_all()).kappa
    # Straight is below a radius of 1000 ramp lengths: on a straight survey kappa is
    # rounding noise that changes sign at random.
    floor = max(1e-9 * float(np.max(np.abs(kappa))), 1e-3 / ramp.length)
    turns = int(np.count_nonzero(np.diff(np.sign(kappa[np.abs(kappa) > floor]))))
    if turns < SPLINE_WIGGLES:
        return None
    return RideWarning(
        "spline-wiggles", f"the spline through the points turns left and right {turns} times "
        f"(curvature from {kappa.min():.3g} to {kappa.max():.3g} 1/m); a spline through "
        "points follows any noise in them and rings where the surveyed shape's curvature "
        "jumps: if that is not the ramp, smoothing=S fits one within S m^2 (sum of squared "
        "residuals) of them instead of through them; where the ramp's curvature does jump "
        "(a flat into an arc), mark that point with 1 in a 'break' column of the survey",
        mentions=("smoothing",))


def _junction_hint(ramp: Ramp) -> str:
    """How to smooth a curvature jump of ``ramp``, as the end of a warning ('' if the
    ramp has no setting for it)."""
    if isinstance(ramp, QuarterPipe):
        return "; smooth the junction with blend=L (a curvature blend L m long)"
    if isinstance(ramp, SplineRamp):
        return "; the survey marks a curvature break there (its break column)"
    return ""


def _model_object(model: Model | str, ramp: Ramp) -> Model:
    if isinstance(model, ExactModel | PaperModel):
        return model
    if model == "exact":
        return ExactModel()
    if model == "paper":
        return paper_model(ramp)
    raise InputError(f"expected 'exact' or 'paper', got {model!r}", parameter="model")


def _result(native: NativeRide, raw: RawRide, obs: Mapping[str, np.ndarray], model: Model,
            contact: Contact, parameters: dict[str, Any]) -> RideResult:
    mass, g, v0 = native.mass, native.g, native.v0
    trajectory = Trajectory(
        t=raw.t, s=raw.y[:, 1], ds_dt=raw.y[:, 2], feet_x=obs["feet_x"], feet_y=obs["feet_y"],
        com_x=obs["com_x"], com_y=obs["com_y"], com_vx=obs["com_vx"], com_vy=obs["com_vy"],
        h=obs["h"], normal_force=mass * obs["normal_force_per_mass"],
        energy=mass * obs["energy_per_mass"], pumping_work=mass * raw.y[:, 3],
        segment=raw.segment, extras=obs, z=raw.y[:, 4], axial_speed=raw.y[:, 5],
        friction_work=mass * raw.y[:, 6], drag_work=mass * raw.y[:, 7])
    end = len(raw.t) - 1
    energy = obs["energy_per_mass"]
    peak = (raw.peak[0] if raw.peak is not None
            else float(np.max(obs["normal_force_per_mass"])))
    lip_height = float(native.ramp.lip().y[0])
    speed = math.hypot(float(obs["com_vx"][end]), float(obs["com_vy"][end]))
    flight = _flight(native, raw, speed, float(obs["com_vy"][end]))
    snow = {} if native.dimension == 4 else {
        "losses_per_mass": raw.y[end:, 6] + raw.y[end:, 7],
        "incline": np.array([float(native.struct.incline)]),
        "flight_apex": np.array([flight.apex if flight else math.nan]),
        "axial_speed_start": raw.y[:1, 5]}
    numbers = {name: float(values[0]) for name, values in end_numbers(
        [raw.outcome], com_y=obs["com_y"][end:], com_vx=obs["com_vx"][end:],
        com_vy=obs["com_vy"][end:], work_per_mass=raw.y[end:, 3], energy_end=energy[end:],
        energy_start=energy[:1], peak_per_mass=np.array([peak]), mass=np.array([mass]),
        g=np.array([g]), v0=np.array([v0]), lip_height=np.array([lip_height]),
        **snow).items()}
    stalled = raw.outcome is Outcome.STALLED
    exit_state = ExitState(
        position=(float(obs["com_x"][end]), float(obs["com_y"][end])),
        velocity=(0.0, 0.0) if stalled else (float(obs["com_vx"][end]),
                                             float(obs["com_vy"][end])),
        speed=numbers["exit_speed"], vertical_speed=numbers["vertical_speed"],
        air_height=None if math.isnan(numbers["air_height"]) else numbers["air_height"],
        lip_height=lip_height, axial_speed=float(raw.y[end, 5]),
        air_time=flight.time if flight else None)
    left = None
    if raw.left is not None:
        t_left, y_left, segment_left = raw.left
        point = native.observe(y_left[None, :], np.array([segment_left]))
        left = LeftRamp(time=float(t_left), s=float(y_left[1]),
                        position=(float(point["feet_x"][0]), float(point["feet_y"][0])))
    drift = numbers["energy_drift"]
    change = mass * float(energy_book(
        energy[end:], energy[:1], raw.y[end:, 3], snow.get("losses_per_mass"), np.array([v0]),
        snow.get("axial_speed_start"))["energy_change"][0])
    warnings = (_warnings(native, raw, obs, model, contact, drift, change)
                + _stall_warning(raw, obs, model))
    reached = raw.outcome is Outcome.LIP
    return RideResult(
        model=model.name, reached_lip=reached, time_to_lip=raw.t_end if reached else None,
        left_ramp=left, stalled=raw.outcome is Outcome.STALLED, exit=exit_state,
        pumping_work=numbers["pumping_work"],
        max_normal_load_g=numbers["max_normal_load_g"], energy_drift=drift,
        warnings=tuple(warnings), parameters=parameters,
        outcome=raw.outcome, trajectory=trajectory, statistics=raw.statistics,
        flight=flight, work=_work_budget(native, raw, obs))


def _flight(native: NativeRide, raw: RawRide, speed: float, vertical: float) -> Flight | None:
    """The flight from the lip (None: the ride did not reach it): integrated with drag
    (``hp_ride_flight``) on real snow; a frictionless ride's is the parabola (the emitted
    ``flight_closed``, as the sweep's: apex v_y²/(2g), time 2v_y/g)."""
    if raw.outcome is not Outcome.LIP:
        return None
    if native.dimension != 4:
        return Flight(**native.flight(raw.segment_end, raw.y_end))
    parabola = closed_flight(0.0, vertical, native.g, 0.0)
    return Flight(apex=float(parabola["apex_above"][0]), time=float(parabola["air_time"][0]),
                  landing_speed=speed, distance_along_pipe=0.0)


def _stall_warning(raw: RawRide, obs: Mapping[str, np.ndarray],
                   model: Model) -> list[RideWarning]:
    """Where a ride with friction or drag stopped short of the lip (σ' = 0: the friction
    direction is undefined there, and the rider would slide back)."""
    if (raw.outcome is not Outcome.STALLED or not isinstance(model, ExactModel)
            or model.snow.is_frictionless):
        return []
    end = len(raw.t) - 1
    s, t = float(raw.y[end, 1]), float(raw.t[end])
    x, y = float(obs["feet_x"][end]), float(obs["feet_y"][end])
    return [RideWarning("stalled", f"the rider stopped at s = {s:.4g} m, feet at ({x:.4g}, "
                        f"{y:.4g}) m, t = {t:.4g} s, before the lip: friction and drag took "
                        "the energy", (s, s), (t, t), (x, y))]


def _work_budget(native: NativeRide, raw: RawRide, obs: Mapping[str, np.ndarray]) -> WorkBudget:
    """The work of each force over the ride (J); gravity's is minus the change of the
    potential ``g (p_y cos β − z sin β)`` (the emitted ``gravity_potential``)."""
    mass, end = native.mass, len(raw.t) - 1
    potential = load_model().function("gravity_potential")(
        np.column_stack([obs["com_y"][[0, end]], raw.y[[0, end], 4]]),
        [native.g, float(native.struct.incline)])[:, 0]  # at the start and the end
    return WorkBudget(pumping=mass * float(raw.y[end, 3]), friction=mass * float(raw.y[end, 6]),
                      drag=mass * float(raw.y[end, 7]),
                      gravity=-mass * (float(potential[1]) - float(potential[0])))


@dataclass(frozen=True)
class KinkWarning(RideWarning):
    """A ``pumping-kink`` warning, with the energy the kink's impulse put in (J)."""

    energy: float = 0.0


def _where(s: tuple[float, float], t: tuple[float, float]) -> str:
    return (f"at s = {s[0]:.4g} m (t = {t[0]:.4g} s)" if s[0] == s[1]
            else f"for s in [{s[0]:.4g}, {s[1]:.4g}] m (t in [{t[0]:.4g}, {t[1]:.4g}] s)")


def plausibility_warnings(result: RideResult, limits: RiderLimits) -> list[RideWarning]:
    """Warnings for a ride no human could ride: h outside ``limits.h_range`` on the ramp,
    or a normal load above ``limits.max_load``; each says where (s, t, feet position)."""
    tr = result.trajectory
    out = []
    low, high = limits.h_range
    outside = (tr.h < low) | (tr.h > high)
    if outside.any():
        s, t, position = _sample_extent(outside, tr)
        out.append(RideWarning(
            "rider-h-range", f"the CoM height h goes from {tr.h.min():.4g} to "
            f"{tr.h.max():.4g} m, "
            f"outside the range a rider can take ({low:g} to {high:g} m, h_range), "
            f"{_where(s, t)}: no human rides this pumping law", s, t, position, ("h_range",)))
    load = tr.normal_force / (result.parameters["rider"]["mass"] * result.parameters[
        "model"]["g"])
    if result.max_normal_load_g > limits.max_load:
        above = load > limits.max_load
        if not above.any():  # a peak between samples: the sample nearest to it
            above = load == load.max()
        s, t, position = _sample_extent(above, tr)
        out.append(RideWarning(
            "rider-max-load", f"the normal load reaches {result.max_normal_load_g:.4g} g, "
            f"more than a rider can hold ({limits.max_load:g} g, max_load_warning), "
            f"{_where(s, t)}", s, t, position, ("max_load_warning",)))
    return out


def _sample_extent(mask: np.ndarray, tr: Trajectory):
    """The s and t range of the samples in ``mask`` and the feet at the first of them."""
    where = np.flatnonzero(mask)
    s, t = tr.s[where], tr.t[where]
    first = where[np.argmin(t)]
    return ((float(s.min()), float(s.max())), (float(t.min()), float(t.max())),
            (float(tr.feet_x[first]), float(tr.feet_y[first])))


def _kink_warnings(native: NativeRide, raw: RawRide, contact: Contact) -> list[KinkWarning]:
    """One warning per kink of h the ride passed: h_σ jumps there, so the CoM velocity
    jumps, which takes an impulse along the ramp normal. The tangential momentum, hence
    σ', is unchanged (the integration is right); the impulse m σ' Δh_σ and its work
    ½ m σ'² (h_σ+² − h_σ−²) (the emitted ``kink_impulse``) are outside the normal load
    and W."""
    out = []
    s_path, rate = raw.y[:, 1], raw.y[:, 2]
    for kink in pumping_kinks(native.ramp, native.pumping):
        after = np.flatnonzero(s_path >= kink.s)
        if not after.size or after[0] == 0:
            continue  # not reached
        i = after[0]
        weight = (kink.s - s_path[i - 1]) / (s_path[i] - s_path[i - 1])
        speed = float(rate[i - 1] + weight * (rate[i] - rate[i - 1]))
        time = float(raw.t[i - 1] + weight * (raw.t[i] - raw.t[i - 1]))
        per_mass = load_model().function("kink_impulse")([speed, kink.before, kink.after])
        impulse, energy = native.mass * float(per_mass[0]), native.mass * float(per_mass[1])
        pull = (" (a pull: contact = bilateral lets the ramp give it)"
                if impulse < 0 and contact is Contact.BILATERAL else "")
        out.append(KinkWarning(
            "pumping-kink", f"h has a kink at s = {kink.s:.4g} m (t = {time:.4g} s): its "
            f"slope along the ramp jumps from {kink.before:.4g} to {kink.after:.4g}, so the "
            f"CoM velocity jumps; that takes an impulse of {impulse:.4g} N s along the ramp "
            f"normal{pull} (an unbounded load for an instant, not in the max normal load) "
            f"and changes the energy by {energy:.4g} J (not in the pumping work); smooth h "
            "to ride it with finite forces", (kink.s, kink.s), (time, time),
            (kink.x, kink.y), energy=energy))
    return out


def _extent(mask: np.ndarray, raw: RawRide, obs: Mapping[str, np.ndarray]):
    where = np.flatnonzero(mask)
    first = where[0]
    s = raw.y[where, 1]
    t = raw.t[where]
    return ((float(s.min()), float(s.max())), (float(t.min()), float(t.max())),
            (float(obs["feet_x"][first]), float(obs["feet_y"][first])))


def _span_warning(code: str, mask: np.ndarray, text: str, raw: RawRide,
                  obs: Mapping[str, np.ndarray]) -> RideWarning:
    """A warning about the samples in ``mask``, saying where they are."""
    s, t, position = _extent(mask, raw, obs)
    where = (f"at s = {s[0]:.4g} m (t = {t[0]:.4g} s, one sample)" if s[0] == s[1]
             else f"for s in [{s[0]:.4g}, {s[1]:.4g}] m (t in [{t[0]:.4g}, {t[1]:.4g}] s)")
    return RideWarning(code, f"{text} {where}", s, t, position)


def _warnings(native: NativeRide, raw: RawRide, obs: Mapping[str, np.ndarray], model: Model,
              contact: Contact, drift: float, change: float) -> list[RideWarning]:
    """The ride's warnings; ``drift`` is its energy book relative to the start's kinetic
    energy, ``change`` the book in J (``energy_book``: w0's kinetic energy included)."""
    out: list[RideWarning] = []
    if isinstance(model, PaperModel):
        out += _paper_warnings(native, raw, obs, model, drift, change)
    kinks = _kink_warnings(native, raw, contact)
    out += kinks
    if not isinstance(model, PaperModel) and abs(drift) > EXACT_DRIFT_WARNING:
        from_kinks = sum(k.energy for k in kinks)
        cause = (f"{from_kinks:.4g} J of it is the work of the impulses at the kinks of h "
                 "(pumping-kink), which W leaves out" if kinks else
                 "the tolerances are too loose, or the integration is not resolved")
        out.append(RideWarning(
            "exact-energy", f"the exact model conserves E - W, but it changed by "
            f"{change:.4g} J ({drift:.3g} of the initial kinetic energy): {cause}"))
    out += _junction_warnings(native, raw)
    if raw.left is not None and contact is Contact.BILATERAL:
        mask = obs["normal_force_per_mass"] < 0
        if mask.any():
            out.append(_span_warning(
                "bilateral", mask, "the ramp had to pull on the rider (lambda < 0); with "
                "contact = bilateral the ride went on as if the rider were held to it",
                raw, obs))
    out += _ramp_warnings(native, obs)
    if raw.outcome is Outcome.TIME_LIMIT:
        out.append(RideWarning("time-limit", f"the time limit t_max = {raw.t_end:g} s was "
                               "reached before the lip"))
    return out


def _paper_warnings(native: NativeRide, raw: RawRide, obs: Mapping[str, np.ndarray],
                    model: PaperModel, drift: float, change: float) -> list[RideWarning]:
    """Where the paper model's approximations do not hold, and its energy book."""
    out: list[RideWarning] = []
    if model.curvature is Curvature.APPROX:
        den = obs["curvature_denominator"]
        mask = den < PAPER_DENOMINATOR_WARNING
        if mask.any():
            out.append(_span_warning(
                "paper-rho-p", mask,
                "the paper's approximate CoM radius of curvature rho_p = rho(1 - h*kappa"
                f" - h_sigma^2/2) is near or below zero (1 - h*kappa - h_sigma^2/2 down "
                f"to {den[mask].min():.3g} < {PAPER_DENOMINATOR_WARNING:g}): its eq. 2 is "
                "not valid there", raw, obs))
        h_sigma = np.abs(obs["h_s"])
        mask = h_sigma > PAPER_H_SIGMA_WARNING
        if mask.any():
            out.append(_span_warning(
                "paper-h-sigma", mask,
                f"|h_sigma| reaches {h_sigma.max():.3g} (> {PAPER_H_SIGMA_WARNING:g}): the "
                "paper's eq. 2 assumes h changes slowly along the ramp", raw, obs))
    lever = obs["lever_ratio"]
    mask = lever < PAPER_LEVER_WARNING
    if mask.any():
        out.append(_span_warning(
            "paper-lever", mask,
            f"R x P_sigma is near zero (|R x P_sigma|/(|R||P_sigma|) down to "
            f"{lever[mask].min():.3g} < {PAPER_LEVER_WARNING:g}): eq. 3 is nearly singular "
            "there (the CoM moves almost along the line to the origin O)", raw, obs))
    if abs(drift) > 1e-6:
        out.append(RideWarning(
            "paper-energy", f"the paper model does not keep E - W constant: E_end - "
            f"E_start - W = {change:.4g} J "
            f"({drift:.3g} of the initial kinetic energy): eq. 3 is not a force balance "
            "(it adds the whole gravity torque to the centripetal one, and its "
            "centripetal torque is not a real torque once h varies)"))
    return out


def _junction_warnings(native: NativeRide, raw: RawRide) -> list[RideWarning]:
    """A corner of the CoM path at each junction where the curvature jumps while h
    changes along the ramp."""
    out = []
    for t_junction, segment, y_minus, y_plus in raw.junctions:
        before = native.observe(y_minus[None, :], np.array([segment]))
        after = native.observe(y_plus[None, :], np.array([segment + 1]))
        h_sigma = float(before["h_s"][0])
        kappa_jump = float(after["kappa"][0]) - float(before["kappa"][0])
        # A corner needs both: a curvature jump (not at the ends of a blend, where kappa is
        # continuous) and h changing along the ramp there.
        if abs(h_sigma) > JUNCTION_CORNER_TOLERANCE and abs(kappa_jump) > KAPPA_JUMP_TOLERANCE:
            speed_before = math.hypot(before["com_vx"][0], before["com_vy"][0])
            speed_after = math.hypot(after["com_vx"][0], after["com_vy"][0])
            jump = (float(after["energy_per_mass"][0]) - float(before["energy_per_mass"][0]))
            out.append(RideWarning(
                "junction-corner",
                f"the curvature jumps at s = {y_minus[1]:.4g} m while h changes (h_sigma = "
                f"{h_sigma:.3g}): the CoM path has a corner there and the CoM speed jumps "
                f"from {speed_before:.6g} to {speed_after:.6g} m/s (energy change "
                f"{jump * native.mass:.4g} J, counted in the pumping work)"
                f"{_junction_hint(native.ramp)}",
                (float(y_minus[1]), float(y_minus[1])), (t_junction, t_junction),
                (float(before["feet_x"][0]), float(before["feet_y"][0])), ("blend",)))
    return out


def _ramp_warnings(native: NativeRide, obs: Mapping[str, np.ndarray]) -> list[RideWarning]:
    """What is odd about the ramp itself: a start under it, a survey's wiggles and hints."""
    out = []
    theta0 = float(obs["theta"][0])
    if math.cos(theta0) < 0:  # the normal N = (-sin, cos) points down: under the ramp
        out.append(RideWarning(
            "under-the-ramp", f"the ramp starts heading {math.degrees(theta0):.0f} degrees "
            "from +x, so its normal (to the left of the direction of travel) points down "
            "and the rider starts under it, as on a ceiling (the rider is always on the "
            "left of the direction of travel); for a ramp that rises to the left, mirror "
            "it (x -> -x)", (0.0, 0.0),
            (0.0, 0.0), (float(obs["feet_x"][0]), float(obs["feet_y"][0]))))
    wiggles = _spline_wiggles(native.ramp)
    if wiggles is not None:
        out.append(wiggles)
    if isinstance(native.ramp, SplineRamp):
        out += [RideWarning(code, text, mentions=("units",))
                for code, text in native.ramp.survey_hints()]
    return out


# --- the verb -------------------------------------------------------------------------


def origin_at_the_start(ramp: Ramp, pumping: Pumping, origin: Sequence[float]) -> str | None:
    """A message if the paper model's torque origin O is the CoM's start point (where its
    lever R = P - O vanishes, so that eq. 3 is 0/0 at t = 0), else None."""
    start = ramp.evaluate(ramp.u_start)
    x, y, theta = float(start.x[0]), float(start.y[0]), float(start.theta[0])
    h = float(pumping.evaluate(y, 0.0)[0, 0])
    # com_state's position (feet + h N); curvature, h_sigma, speed and g do not enter it.
    state = load_model().function("com_state")([x, y, theta, 0.0, h, 0.0, 0.0], [1.0])
    com = (float(state[0]), float(state[1]))
    if math.dist(com, origin) <= 1e-9 * max(1.0, math.hypot(*com)):
        return (f"the torque origin O = ({origin[0]:g}, {origin[1]:g}) m is the CoM's start "
                "point, where the paper's lever R = P - O vanishes; choose another origin "
                "([model].origin in a scenario)")
    return None


def rider_limits(merged: Scenario, h_range: str | Sequence[float] | None,
                 max_load_warning: float | None) -> RiderLimits:
    """The rider's limits for warnings: the arguments, else ``[rider]`` of the scenario,
    else a human's."""
    if h_range is not None:
        try:
            h_range = parse_numbers(h_range, 2, "h_range")
        except InputError as error:
            raise InputError(error.message.removeprefix("h_range: "),
                             parameter="h_range") from None
    else:
        h_range = merged.get("rider", "h_range", HUMAN_H_RANGE)
    if max_load_warning is None:
        max_load_warning = merged.get("rider", "max_load_warning", HUMAN_MAX_LOAD)
    return RiderLimits(tuple(h_range), max_load_warning)


def simulate(spec: RideSpec | None = None, *, preset: str | None = None,
             scenario: str | Path | None = None, ramp: str | Ramp | None = None,
             radius: float | None = None, flat: float | None = None, vert: float | None = None,
             blend: float | None = None, x: str | None = None, y: str | None = None,
             u_range: str | Sequence[float] | None = None, path: str | Path | None = None,
             smoothing: float | None = None, units: str | None = None,
             ramp_name: str | None = None, v0: float | None = None, mass: float | None = None,
             g: float | None = None, h: str | Pumping | None = None, pump: str | None = None,
             pump_params: Mapping[str, float] | Sequence[str] | None = None,
             model: str | None = None, origin: str | Sequence[float] | None = None,
             curvature: str | None = None, gravity: str | None = None,
             contact: str | None = None, integrator: str | Integrator | None = None,
             method: str | None = None, rtol: float | None = None, atol: float | None = None,
             max_step: float | None = None, t_max: float | None = None,
             h_range: str | Sequence[float] | None = None, max_load_warning: float | None = None,
             friction: float | None = None, drag_area: float | None = None,
             air_density: float | None = None, incline: float | None = None,
             axial_speed: float | None = None) -> Simulation:
    """Simulate a ride, like ``halfpipe simulate``; every option overrides the scenario.

    Parameters
    ----------
    spec
        A :class:`~halfpipe_cli.config.resolve.RideSpec`
        (:func:`~halfpipe_cli.config.resolve.resolve_ride`);
        the keyword options below override it.
    preset, scenario
        Where the parameters come from (default: the ``default`` preset), without ``spec``.
    ramp
        ``quarter-pipe``, ``superpipe``, ``curve``, ``csv``, or a
        :class:`~halfpipe_cli.model.ramps.Ramp` object.
    radius, flat, vert, blend
        Quarter-pipe geometry (m).
    x, y, u_range
        A curve ramp: formulas in ``u`` and the interval ``"A,B"`` or ``(A, B)``.
    path, smoothing
        A csv ramp: the file of surveyed points and the spline smoothing (m²).
    units, ramp_name
        A csv ramp: the unit of its x and y (``m``, ``cm``, ``mm``; default m, or the one
        its header names) and, for a file of several ramps, the one to ride (its ``ramp``
        column, as ``optimise --csv`` writes).
    v0, mass, g
        CoM speed at the start (m/s), rider mass (kg), gravity (m/s²).
    h, pump, pump_params
        The CoM height: a formula in ``y`` and ``s`` (or a
        :class:`~halfpipe_cli.model.pumping.Pumping`), or a strategy ``none|paper|stand-up``
        with parameters (``{"h1": 0.6}`` or ``["h1=0.6"]``).
    model
        ``exact``, ``paper`` or ``both``.
    origin, curvature, gravity
        The paper model: torque origin ``"X,Y"`` (default: the transition circle's
        centre), ``approx|exact``, ``full|tangential``.
    contact
        ``unilateral`` (default; leaving the ramp ends the ride) or ``bilateral``.
    integrator, method, rtol, atol, max_step, t_max
        ``native`` (default: the compiled DOP853) or ``scipy`` (solve_ivp, the
        cross-check; ``method`` as solve_ivp, default DOP853: naming another method
        without an integrator chooses scipy); tolerances, largest step (s) and time
        limit (s). A ramp of more segments than the native integrator takes is ridden by
        scipy unless ``integrator`` names one.
    h_range, max_load_warning
        What a rider can do (default 0.3 to 1.3 m of CoM height, 8 g; ``[rider]``
        ``h_range``, ``max_load_warning``): a ride beyond it gets a warning.
    friction, drag_area, air_density, incline, axial_speed
        Real snow (physics.md §5; the exact model only): Coulomb friction μ (0..1), the
        rider's drag area C_dA (m²), the air density ρ (kg/m³, default 1.0), the pipe's
        incline β (degrees, 0 ≤ β < 90) and the speed along the pipe at the start (m/s);
        all 0 by default (frictionless).

    Returns
    -------
    Simulation
        Its ``to_dict()`` is the JSON of ``halfpipe simulate --json``.
    """
    options = {name: value for name, value in locals().items() if name in _OVERRIDES}
    spec = _specification(spec, preset, scenario, options)
    return _simulation(spec, h_range, max_load_warning)


#: The keyword options of :func:`simulate` that override its scenario (as
#: :func:`~halfpipe_cli.config.resolve.resolve_ride` takes them).
_OVERRIDES = ("ramp", "radius", "flat", "vert", "blend", "x", "y", "u_range", "path",
              "smoothing", "units", "ramp_name", "v0", "mass", "h", "pump", "pump_params",
              "model", "origin", "g", "curvature", "gravity", "contact", "integrator",
              "method", "rtol", "atol", "max_step", "t_max", "friction", "drag_area",
              "air_density", "incline", "axial_speed")


def _specification(spec: RideSpec | None, preset: str | None, scenario: str | Path | None,
                   options: Mapping[str, Any]) -> RideSpec:
    """The ride specification of :func:`simulate`: ``spec`` or the preset or scenario,
    with the keyword options over it."""
    if spec is None:
        return resolve_ride(preset, scenario, **options)
    if preset is not None or scenario is not None:
        raise InputError("give either a ride specification or preset/scenario, not both",
                         mentions=("preset", "scenario"))
    return spec.replace(partial=False, **options)


def _simulation(spec: RideSpec, h_range: str | Sequence[float] | None,
                max_load_warning: float | None) -> Simulation:
    """Check the pumping law on the ramp, then ride each model of ``spec`` (the rider's
    limits: :func:`rider_limits`)."""
    models = spec.models()
    try:
        check_pumping(spec.ramp, spec.pumping, spec.contact)
    except InputError as error:
        raise InputError(f"{error.detail} ({_origins(spec)})", parameter=error.parameter,
                         mentions=error.mentions) from None
    extra = {"source": spec.scenario.source, "overridden": list(spec.scenario.overridden)}
    integrator_object = spec.integrator()
    limits = rider_limits(spec.scenario, h_range, max_load_warning)
    rides = tuple(ride(spec.ramp, spec.pumping, m, v0=spec.v0, mass=spec.mass, g=spec.g,
                       integrator=integrator_object, contact=spec.contact,
                       t_max=spec.solver.t_max, parameters=extra, check=False,
                       limits=limits)
                  for m in models)
    return Simulation(rides, spec.ramp)


def _origins(spec: RideSpec) -> str:
    """Where the pumping law and the ramp of a specification came from, for messages."""
    return "; ".join(f"{section}: {where}" for section, where in (
        ("pumping", "a Pumping object" if "h" in spec.given
         else section_origin(spec.scenario, "pumping")),
        ("ramp", "a Ramp object" if "ramp" in spec.given
         else section_origin(spec.scenario, "ramp"))))


__all__ = ["CSV_COLUMNS", "ExitState", "LeftRamp", "RideResult", "RideWarning", "RiderLimits",
           "Simulation",
           "PumpingViolation", "Trajectory", "check_pumping", "pumping_violations", "ride",
           "simulate"]
