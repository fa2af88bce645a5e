"""``halfpipe optimise``: design a better ramp, and check every design against exact physics.

:func:`optimise` mirrors the command. Two methods (``method``):

* ``direct`` (:mod:`halfpipe_cli.design.direct`): the ramp's curvature in a small basis,
  chosen to maximise the **exact** model's air height under a load limit;
* ``euler-lagrange``: the paper's variational problem, solved by
  :func:`halfpipe_cli.design.variational.solve_euler_lagrange` (another module; this one only
  adapts it, see :func:`solve_euler_lagrange_candidate`);
* ``both``: the two, one after the other.

Whatever produced a ramp, it is ridden again with :func:`halfpipe_cli.forward.simulation.ride`
under the exact model and the paper's, beside a baseline circular quarter pipe of the
same lip height; the result says what each really achieves. :meth:`Optimisation.to_dict`
is the JSON of ``halfpipe optimise --json``. Physics and decisions: ``docs/optimise.md``.
"""

from __future__ import annotations

import csv
import enum
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from halfpipe_cli.config.resolve import RideSpec, resolve_ride
from halfpipe_cli.config.resolve import merge as resolve_merge
from halfpipe_cli.config.scenario import SCHEMA, Scenario, parse_numbers, resolve, validate_value
from halfpipe_cli.design.direct import (
    DEFAULT_BASIS,
    DEFAULT_MAX_ITERATIONS,
    DEFAULT_MAX_LOAD,
    DEFAULT_PUMP_DEGREE,
    DEFAULT_RADIUS_MARGIN,
    DEFAULT_RATE_LIMIT,
    DEFAULT_REFINE,
    DEFAULT_STARTS,
    DirectOptions,
    DirectProblem,
    DirectSolution,
    Progress,
    PumpBounds,
    inner_model_snow,
)
from halfpipe_cli.design.variational import (
    START_TOLERANCE,
    SolverOptions,
    VariationalProblem,
    solve_euler_lagrange,
)
from halfpipe_cli.errors import HalfpipeError, InputError, Parameter, SolverError
from halfpipe_cli.forward.ride import (
    FRICTIONLESS,
    Contact,
    ExactModel,
    NativeIntegrator,
    PaperModel,
    ScipyIntegrator,
    Snow,
    native_segment_limit,
)
from halfpipe_cli.model.pumping import Pumping
from halfpipe_cli.model.ramps import (
    RAMP_SAMPLES,
    QuarterPipe,
    Ramp,
    SplineRamp,
    ramp_from_section,
    ramp_samples,
)
from halfpipe_cli.native.blas import one_blas_thread
from halfpipe_cli.native.build import load_model
from halfpipe_cli.report.text import table_row


class Method(enum.Enum):
    """How the ramp is designed."""

    EULER_LAGRANGE = "euler-lagrange"
    DIRECT = "direct"
    BOTH = "both"


class Integrand(enum.Enum):
    """The functional of the Euler–Lagrange method."""

    TAYLOR = "taylor"
    FULL = "full"


# --- the problem ----------------------------------------------------------------------


@dataclass(frozen=True)
class Problem:
    """The rider and the requirements every method is given (SI units).

    ``origin`` is the paper model's torque origin O in the feet frame of the ramps (feet
    start at (0, 0)); ``baseline`` the circular quarter pipe of lip height ``height``;
    ``snow`` the real snow of the exact model (physics.md §5; frictionless by default),
    in the direct method's inner model and in every exact re-simulation.
    """

    height: float
    v0: float
    mass: float
    g: float
    origin: tuple[float, float]
    pumping: Pumping
    max_load: float
    width: float | None
    baseline: QuarterPipe = field(repr=False)
    source: str = "<defaults>"
    overridden: tuple[str, ...] = ()
    snow: Snow = FRICTIONLESS

    @property
    def h_start(self) -> float:
        return float(self.pumping.evaluate(0.0, 0.0)[0, 0])

    def to_dict(self) -> dict[str, Any]:
        return {"height": self.height, "v0": self.v0, "mass": self.mass, "g": self.g,
                "origin": list(self.origin), "pumping": self.pumping.to_dict(),
                "max_load_g": self.max_load, "width": self.width,
                "baseline": self.baseline.to_dict(), "source": self.source,
                "overridden": list(self.overridden), "snow": self.snow.to_dict()}


# --- results --------------------------------------------------------------------------


@dataclass(frozen=True)
class Unrideable:
    """Why a model cannot ride a designed ramp: the JSON of ``exact_check`` /
    ``paper_check`` when there is no ride (a ride, whatever its outcome, is the
    ``halfpipe simulate`` JSON instead).

    Attributes
    ----------
    model
        ``exact`` or ``paper``.
    condition
        Which requirement fails: ``path-is-a-ramp`` (the feet path cannot be fitted as a
        ramp: it doubles back, repeats a point or has a cusp), ``path-starts-at-start``
        (the path does not start at the feet start (0, 0) heading +x), ``h-below-radius`` (the
        CoM would be at or beyond the ramp's centre of curvature, h ≥ 1/κ),
        ``h-positive`` (h ≤ 0), ``h-finite`` (h or its derivatives not finite) or
        ``ride`` (the model's integrator stops at a singular point, e.g. the paper
        model's eq. 3).
    reason
        A plain sentence: what fails, and where.
    where
        The first place it fails: feet arc length ``s``, feet ``x``, ``y`` (m), and for
        the pumping conditions ``h`` and ``radius`` = 1/κ (m); ``t`` (s) for a ride that
        stops; the path sample ``point`` for a path that is not a ramp. ``None`` when
        unknown; for a path that does not start at the start, its first sample
        (``point`` 0, ``t``, ``s`` = 0, ``x``, ``y``, ``theta``).
    message
        The ride code's own message (what ``halfpipe simulate`` would print).
    before
        Exact model, pumping conditions only: the ride up to that place.
        ``{"reaches_it": false, "outcome", "s", "time", "feet", "speed",
        "max_normal_load_g", "pumping_work"}`` when the rider stalls or leaves the ramp
        before it gets there (the real outcome for this rider), ``{"reaches_it": true,
        "message", "place"}`` when the ride gets there (``place``: where a ride that
        stops did, ``{t, s, x, y}``, else None).
    """

    model: str
    condition: str
    reason: str
    where: Mapping[str, Any] | None = None
    message: str = ""
    before: Mapping[str, Any] | None = None

    def to_dict(self) -> dict[str, Any]:
        return {"model": self.model, "rideable": False, "condition": self.condition,
                "reason": self.reason,
                "where": dict(self.where) if self.where is not None else None,
                "message": self.message,
                "before": dict(self.before) if self.before is not None else None}


@dataclass(frozen=True)
class Check:
    """A ramp ridden again under the exact model and the paper's.

    ``exact`` / ``paper`` are the rides (:class:`~halfpipe_cli.forward.simulation.RideResult`),
    or ``None`` when that model cannot ride the ramp; ``exact_failure`` /
    ``paper_failure`` (:class:`Unrideable`) then say why. ``ramp`` is ``None`` when the
    feet path could not even be made a ramp. ``partial``: the exact ride up to the place
    where the ramp stops being rideable, when the rider stalls or leaves it before.
    Only Euler–Lagrange candidates can be unrideable under the exact model; the
    baseline and the direct optimum are ridden or are errors.
    """

    ramp: Ramp | None = field(repr=False)
    pumping: Pumping = field(repr=False)
    exact: Any = field(repr=False)  # RideResult | None
    paper: Any = field(repr=False)  # RideResult | None
    paper_failure: Unrideable | None = None
    exact_failure: Unrideable | None = None
    partial: Any = field(default=None, repr=False)  # RideResult | None

    @property
    def rideable(self) -> bool:
        """Whether the exact model rides the ramp (to whatever outcome)."""
        return self.exact is not None

    @property
    def paper_error(self) -> str | None:
        return None if self.paper_failure is None else self.paper_failure.message

    def exact_dict(self) -> dict[str, Any]:
        if self.exact is not None:
            return self.exact.to_dict()
        return self.exact_failure.to_dict()

    def paper_dict(self) -> dict[str, Any]:
        if self.paper is not None:
            return self.paper.to_dict()
        return self.paper_failure.to_dict()


@dataclass(frozen=True)
class Candidate:
    """One designed ramp, with what the method said and what physics says.

    Attributes
    ----------
    method
        ``direct`` or ``euler-lagrange``.
    converged, iterations, residual, message
        The solver's report (residual: the largest constraint violation for ``direct``,
        the largest ODE/boundary residual for ``euler-lagrange``).
    objective, objective_definition
        What the method maximised, at its optimum.
    end_time
        ``euler-lagrange``: its t_α; ``direct``: the exact ride's time to the lip (s).
    path
        The feet path against time α(t): ``t``, ``x``, ``y`` (the solver's samples for
        ``euler-lagrange``, where the solver put them, with its ``theta`` and
        ``kappa``; the exact ride's for ``direct``).
    check
        The re-simulation (:class:`Check`).
    details
        The solver's own result (``DirectSolution.to_dict()`` or the EL ``to_dict()``).
    translation
        ``euler-lagrange``: the move applied to the solver's path, always (0, 0): a path
        is reported where the solver put it (the JSON key ``translation`` stays).
    """

    method: str
    converged: bool
    objective: float
    objective_definition: str
    end_time: float | None
    residual: float
    iterations: int
    message: str
    path: Mapping[str, np.ndarray] = field(repr=False)
    check: Check = field(repr=False)
    details: Mapping[str, Any] = field(repr=False)
    model: str = ""
    seconds: float = 0.0
    translation: tuple[float, float] | None = None

    @property
    def ramp(self) -> Ramp | None:
        return self.check.ramp

    @property
    def rideable(self) -> bool:
        return self.check.rideable

    def samples(self) -> dict[str, list[float]]:
        """The feet path at :data:`RAMP_SAMPLES` points (``s, x, y, theta, kappa``): the
        ramp's, or the solver's path where it is no ramp."""
        if self.ramp is not None:
            return ramp_samples(self.ramp)
        return path_samples(self.path)

    def lip(self) -> dict[str, float]:
        if self.ramp is not None:
            return lip_report(self.ramp)
        theta = float(np.asarray(self.path["theta"])[-1])
        return {"x": float(np.asarray(self.path["x"])[-1]),
                "y": float(np.asarray(self.path["y"])[-1]), "theta": theta,
                "from_vertical": theta - math.pi / 2}

    def warning(self) -> str | None:
        """The warning for a converged candidate that the exact model cannot ride."""
        if self.rideable:
            return None
        failure = self.check.exact_failure
        text = (f"{self.method}: the solver converged, but its candidate cannot be ridden "
                f"under exact physics: {failure.reason}")
        before = failure.before
        if before is not None and not before.get("reaches_it", True):
            text += f"; {before['summary']}"
        return text

    def to_dict(self) -> dict[str, Any]:
        out = {"method": self.method, "model": self.model, "converged": self.converged,
               "rideable": self.rideable,
               "objective": self.objective, "objective_definition": self.objective_definition,
               "end_time": self.end_time, "residual": self.residual,
               "iterations": self.iterations, "message": self.message,
               "seconds": self.seconds,
               "ramp": {**self.samples(),
                        "definition": self.ramp.to_dict() if self.ramp is not None else None,
                        "lip": self.lip()},
               "pumping": self.check.pumping.to_dict(),
               "exact_check": self.check.exact_dict(),
               "paper_check": self.check.paper_dict()}
        if self.translation is not None:
            out["translation"] = list(self.translation)
        out[self.method.replace("-", "_")] = dict(self.details)
        return out


@dataclass(frozen=True)
class Optimisation:
    """The result of :func:`optimise`: the candidates, the baseline and the problem."""

    method: Method
    problem: Problem
    baseline: Check
    candidates: tuple[Candidate, ...]
    parameters: Mapping[str, Any]

    def __getitem__(self, method: str) -> Candidate:
        for candidate in self.candidates:
            if candidate.method == method:
                return candidate
        raise KeyError(method)

    def comparison(self, candidate: Candidate) -> dict[str, Any]:
        """Candidate against the baseline under the exact model, and the energy budget."""
        return compare(candidate.check, self.baseline, self.problem)

    def to_dict(self) -> dict[str, Any]:
        """The JSON of ``halfpipe optimise``: one candidate's keys at the top level (for
        ``both``, one object per method under ``candidates``), plus ``baseline``,
        ``comparison`` and ``parameters``."""
        baseline = {"ramp": {**ramp_samples(self.baseline.ramp),
                             "definition": self.baseline.ramp.to_dict(),
                             "lip": lip_report(self.baseline.ramp)},
                    "exact_check": self.baseline.exact.to_dict(),
                    "paper_check": self.baseline.paper_dict()}
        if len(self.candidates) == 1:
            candidate = self.candidates[0]
            out = candidate.to_dict()
            out["comparison"] = self.comparison(candidate)
        else:
            out = {"method": self.method.value,
                   "converged": all(c.converged for c in self.candidates),
                   "candidates": {c.method: {**c.to_dict(), "comparison": self.comparison(c)}
                                  for c in self.candidates}}
        out["baseline"] = baseline
        out["parameters"] = dict(self.parameters)
        return out

    def table(self) -> str:
        """A short summary for the terminal."""
        columns = [("baseline", self.baseline, None)] + [(c.method, c.check, c)
                                                         for c in self.candidates]
        lines = self._setting_lines() + self._candidate_lines()
        lines += ["", "  exact model" + " " * 14 + "".join(f"{n:>16}" for n, _, _ in columns)]
        lines += _comparison_rows(columns) + self._gain_lines()
        if any(check.exact is None and check.partial is not None for _, check, _ in columns):
            lines.append("  * unrideable ramp: the exact ride until the rider stalls or leaves "
                         "it,\n    before the place where it stops being rideable")
        warnings = self.warnings()
        if warnings:
            lines.append("")
            lines += [f"WARNING: {w}" for w in warnings]
        return "\n".join(lines)

    def _setting_lines(self) -> list[str]:
        """The table's head: the lip, rider, pumping law, snow and baseline ramp."""
        p = self.problem
        lines = [f"optimise ({self.method.value}): lip height H = {p.height:g} m, rider m = "
                 f"{p.mass:g} kg, v0 = {p.v0:g} m/s (CoM), load limit {p.max_load:g} g",
                 f"pumping h = {p.pumping.formula()}",
                 f"baseline: quarter pipe R = {p.baseline.radius:g} m, vert "
                 f"{p.baseline.vert:g} m, flat {p.baseline.flat:g} m"]
        if not p.snow.is_frictionless:
            lines.insert(2, f"snow (exact model): friction mu = {p.snow.friction:g}, drag area "
                            f"C_dA = {p.snow.drag_area:g} m^2, air density "
                            f"{p.snow.air_density:g} kg/m^3, incline {p.snow.incline:g} deg")
        return lines

    def _candidate_lines(self) -> list[str]:
        """How each method's solve ended (iterations, residual, message, its pumping law)."""
        lines = []
        for c in self.candidates:
            what = ("largest ODE/boundary residual" if c.method == "euler-lagrange"
                    else "constraint violation")
            end = f", T = {c.end_time:.4g} s" if c.end_time is not None else ""
            lines.append(f"{c.method}: {c.iterations} iterations, {what} {c.residual:.2g}"
                         f"{end}: {c.message}")
            if c.check.pumping is not self.problem.pumping:
                lines.append(f"{c.method} pumping: h(s) = {c.check.pumping.formula()}")
            if c.method == "direct" and c.details.get("refinement"):
                lines.append(direct_discretisation_line(c.details))
        return lines

    def _gain_lines(self) -> list[str]:
        """Each candidate's air-height gain over the baseline, split into work and the rest."""
        lines = []
        for c in self.candidates:
            comp = self.comparison(c)
            if comp.get("air_height_gain") is not None:
                lines.append("")
                lines.append(
                    f"  {c.method}: air height {comp['air_height_gain']:+.4g} m over the "
                    f"baseline; extra pumping work {comp['pumping_work_gain']:+.4g} J = "
                    f"{comp['gain_from_work']:+.4g} m of air (ΔW/mg); the rest "
                    f"{comp['gain_not_from_work']:+.2g} m")
                if comp.get("work_bound") is not None:
                    lines.append(f"  bound on the work at {self.problem.max_load:g} g: "
                                 f"{comp['work_bound']:.4g} J (this ramp uses "
                                 f"{100 * comp['work_efficiency']:.1f} %)")
        return lines

    def warnings(self) -> list[str]:
        """One line per converged candidate that the exact model cannot ride."""
        return [w for w in (c.warning() for c in self.candidates) if w is not None]

    def write_csv(self, path: str | Path) -> None:
        """The ramps' points (``-`` for stdout; files atomically): ``ramp, s, x, y, theta,
        kappa``."""
        from halfpipe_cli.report.io import output_text

        ramps = [("baseline", ramp_samples(self.baseline.ramp))] + [
            (c.method, c.samples()) for c in self.candidates]
        with output_text(path, newline="", what=Parameter("csv")) as handle:
            writer = csv.writer(handle, lineterminator="\n")
            writer.writerow(["ramp", "s", "x", "y", "theta", "kappa"])
            for name, samples in ramps:
                for values in zip(*(samples[k] for k in ("s", "x", "y", "theta", "kappa"))):
                    writer.writerow([name, *(repr(float(v)) for v in values)])

    def design(self) -> Candidate:
        """The candidate whose ramp ``--ramp-csv`` writes: the direct optimum, else the
        Euler-Lagrange extremal if it is a ramp; SolverError if there is none."""
        for method in ("direct", "euler-lagrange"):
            for candidate in self.candidates:
                if candidate.method == method and candidate.ramp is not None:
                    return candidate
        raise SolverError("no designed ramp to write: the Euler-Lagrange extremal is no "
                          "ramp (see the table)", parameter="ramp_csv")

    def write_ramp_csv(self, path: str | Path, spacing: float) -> int:
        """The designed ramp's feet path as a survey (``x_m, y_m`` in ride order, a point
        every ``spacing`` m of arc length) that ``simulate --ramp csv --path`` rides;
        ``#`` lines first state the problem and the result. Returns the points written."""
        from halfpipe_cli.model.ramps import write_points_csv

        candidate, p = self.design(), self.problem
        exact = candidate.check.exact
        outcome = (f"air height {exact.exit.air_height:.6g} m, exit speed "
                   f"{exact.exit.speed:.6g} m/s" if exact is not None and exact.reached_lip
                   else "the exact model does not reach the lip")
        comments = [
            f"halfpipe optimise ({candidate.method}): the designed ramp's feet path, x and y "
            f"in metres, in ride order, a point every {spacing:g} m of arc length or closer",
            f"lip height H = {p.height:g} m, rider m = {p.mass:g} kg, v0 = {p.v0:g} m/s "
            f"(CoM), g = {p.g:g} m/s^2, load limit {p.max_load:g} g",
            f"pumping h = {candidate.check.pumping.formula()}",
            f"exact model: {outcome}",
            "ride it: halfpipe simulate --ramp csv --path FILE (with the same rider and "
            "pumping)"]
        return write_points_csv(path, candidate.ramp, spacing, comments)


TableColumn = tuple[str, Check, Candidate | None]


def _comparison_rows(columns: Sequence[TableColumn]) -> list[str]:
    """The table's body: one row per quantity, one column per ramp (baseline first)."""
    def row(label: str, values: Sequence[Any]) -> str:
        return table_row(label, values, 25, 16)

    def exact(attribute: Callable[[Any], Any]) -> list[Any]:
        return [attribute(_ridden(check)) if _ridden(check) is not None else None
                for _, check, _ in columns]

    lines = [row("outcome", [_outcome_cell(check) for _, check, _ in columns]),
             row("air height (m)", exact(lambda r: r.exit.air_height if r.reached_lip else None)),
             row("exit speed (m/s)", exact(lambda r: r.exit.speed)),
             row("pumping work (J)", exact(lambda r: r.pumping_work)),
             row("max normal load (g)", exact(lambda r: r.max_normal_load_g)),
             row("time to lip (s)", exact(lambda r: r.time_to_lip)),
             row("width x(lip) (m)", [_lip_x(check, c) for _, check, c in columns]),
             row("length (m)", [_ramp_length(check, c) for _, check, c in columns]),
             row("paper model: air (m)", [_paper_air(check) for _, check, _ in columns])]
    for name, check, _ in columns:
        if check.paper is None and check.paper_failure is not None:
            lines.append(f"  paper model, {name}: {check.paper_failure.message}")
        elif check.paper is not None and not check.paper.reached_lip:
            lines.append(f"  paper model, {name}: {check.paper.outcome.value}; its eq. 3 "
                         f"changes E - W by {check.paper.energy_drift:+.3g} of the "
                         "initial kinetic energy")
    return lines


def _ridden(check: Check) -> Any:
    # An unrideable ramp: the exact ride up to where it stops being rideable
    # (marked * in the outcome row), if the rider stalled or left it before.
    return check.exact if check.exact is not None else check.partial


def _outcome_cell(check: Check) -> str:
    if check.exact is not None:
        return check.exact.outcome.value
    return f"{check.partial.outcome.value}*" if check.partial is not None \
        else "not ridden"


def _lip_x(check: Check, candidate: Candidate | None) -> float:
    return (candidate.lip() if candidate is not None else lip_report(check.ramp))["x"]


def _ramp_length(check: Check, candidate: Candidate | None) -> float:
    if check.ramp is not None:
        return check.ramp.length
    return candidate.samples()["s"][-1]


def _paper_air(check: Check) -> Any:
    # The air height when the paper's model reaches the lip, else its outcome.
    if check.paper is None:
        return "not ridden"
    return (check.paper.exit.air_height if check.paper.reached_lip
            else check.paper.outcome.value)


def path_samples(path: Mapping[str, Any], count: int = RAMP_SAMPLES) -> dict[str, list[float]]:
    """A solver's feet path (``x, y, theta, kappa`` at its own samples) at ``count``
    points equally spaced in its chord length (for a path that is not a ramp)."""
    x, y = np.asarray(path["x"], float), np.asarray(path["y"], float)
    s = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
    grid = np.linspace(0.0, s[-1], count)
    return {"s": grid.tolist(), **{k: np.interp(grid, s, np.asarray(path[k], float)).tolist()
                                   for k in ("x", "y", "theta", "kappa")}}


def lip_report(ramp: Ramp) -> dict[str, float]:
    """Where the ramp ends: x, y (m), tangent angle θ (rad) and its miss of vertical."""
    lip = ramp.lip()
    theta = float(lip.theta[0])
    return {"x": float(lip.x[0]), "y": float(lip.y[0]), "theta": theta,
            "from_vertical": theta - math.pi / 2}


def energy_books(problem: Problem, rides: Sequence[Any]) -> list[list[float]]:
    """Each ride's energy book (the emitted ``energy_book``): the apex above its lip's
    height that E_end − E_start = W predicts (m), W/(mg) (m) and the bound λ_max Σdh⁺ on
    W per mass (J/kg); one row per ride (a
    :class:`~halfpipe_cli.forward.simulation.RideResult`)."""
    rows = []
    for ride in rides:
        rises = np.diff(ride.trajectory.h)
        rows.append([problem.v0, float(ride.trajectory.com_y[0]), ride.exit.lip_height,
                     ride.pumping_work / problem.mass, ride.exit.velocity[0],
                     float(np.sum(rises[rises > 0])), problem.max_load])
    return load_model().function("energy_book")(np.array(rows), [problem.g]).tolist()


def compare(check: Check, baseline: Check, problem: Problem) -> dict[str, Any]:
    """Air height and pumping work against the baseline, and the energy budget.

    With E the CoM energy and W the pumping work, E − W is constant (exact model), so

        air = v0²/(2g) + p_y(0) − H + W/(mg) − vx²/(2g),

    with p_y(0) = h(0) (flat start) and H the lip's height (at a vertical lip the CoM is
    at height H; ``vx``: the CoM's horizontal exit speed). At any lip this is the apex
    of the flight above H, which is how ``air_height`` is measured. Between two rides
    that start alike and end at the same lip height, the air gained is
    ΔW/(mg) − Δ(vx²)/(2g). The work is bounded: W = ∫λ dh ≤ λ_max Σ dh⁺ (the rises of h
    along the ride).
    """
    ride, base = check.exact, baseline.exact
    mass = problem.mass
    out: dict[str, Any] = {"model": "exact"}
    if ride is None:
        out.update({key: None for key in (
            "air_height", "pumping_work", "air_height_from_energy", "work_bound",
            "work_efficiency", "air_height_gain", "pumping_work_gain", "gain_from_work",
            "gain_not_from_work")})
        out.update({"reached_lip": False,
                    "baseline_air_height": base.exit.air_height if base.reached_lip else None,
                    "baseline_pumping_work": base.pumping_work if base.reached_lip else None,
                    "note": "the candidate cannot be ridden under the exact model (see "
                            "exact_check.reason): no gain is defined"})
        return out
    # The apex above the lip's height, as air_height is measured (at any lip).
    (predicted, work_height, bound_per_mass), (_, base_work_height, _) = energy_books(
        problem, (ride, base))
    bound = mass * bound_per_mass
    # On real snow E − W also loses the work of friction and drag, and the flight has
    # drag: the budget is exact_check.work, and no air height follows from W alone.
    frictionless = problem.snow.is_frictionless
    if not frictionless:
        out["note_energy"] = ("real snow: friction and drag also change the energy "
                              "(exact_check.work); air_height_from_energy is frictionless only")
    out.update({
        "reached_lip": ride.reached_lip, "air_height": ride.exit.air_height,
        "baseline_air_height": base.exit.air_height if base.reached_lip else None,
        "pumping_work": ride.pumping_work,
        "baseline_pumping_work": base.pumping_work if base.reached_lip else None,
        "air_height_from_energy": predicted if ride.reached_lip and frictionless else None,
        "work_bound": bound if ride.reached_lip else None,
        "work_efficiency": ride.pumping_work / bound if ride.reached_lip and bound > 0
        else None,
    })
    if ride.reached_lip and base.reached_lip:
        gain = ride.exit.air_height - base.exit.air_height
        work_gain = ride.pumping_work - base.pumping_work
        out.update({"air_height_gain": gain, "pumping_work_gain": work_gain,
                    "gain_from_work": work_height - base_work_height,
                    "gain_not_from_work": gain - (work_height - base_work_height)})
    else:
        out.update({"air_height_gain": None, "pumping_work_gain": None,
                    "gain_from_work": None, "gain_not_from_work": None,
                    "note": "the baseline or the candidate does not reach the lip (see "
                            "exact_check.left_ramp / stalled): no gain is defined"})
    return out


# --- re-simulation --------------------------------------------------------------------


def _ride_kwargs(problem: Problem, what: str, ramp: Ramp | None = None) -> dict[str, Any]:
    """The check rides' settings: scipy's DOP853; for a path's spline (``ramp``) the
    compiled one if it takes that many segments (the ride restarts at each knot, which
    costs scipy a Python-level restart and peak search each)."""
    native = ramp is not None and ramp.segments <= native_segment_limit()
    return {"v0": problem.v0, "mass": problem.mass, "g": problem.g,
            "integrator": NativeIntegrator() if native else ScipyIntegrator(),
            "contact": Contact.UNILATERAL,
            "parameters": {"source": problem.source, "checked": what}}


def _ride_failure(model: str, error: HalfpipeError) -> Unrideable:
    """A ride that stopped with ``error``, and where (its place: t, s, feet x, y)."""
    return Unrideable(model, "ride", f"the {model} model's ride stops: {error.message}",
                      error.place.to_dict() if error.place else None, error.message)


def _paper_ride(ramp: Ramp, pumping: Pumping, problem: Problem,
                kwargs: Mapping[str, Any]) -> tuple[Any, Unrideable | None]:
    from halfpipe_cli.forward.simulation import ride

    try:
        return ride(ramp, pumping, PaperModel(problem.origin), check=False, **kwargs), None
    except (SolverError, InputError) as exc:
        return None, _ride_failure("paper", exc)


def check_ramp(ramp: Ramp, pumping: Pumping, problem: Problem, *, what: str) -> Check:
    """Ride ``ramp`` under the exact model and the paper's (scipy DOP853, the defaults of
    ``halfpipe simulate``). A ramp the exact model cannot ride is a :class:`SolverError`
    here (the baseline, the direct optimum); :func:`check_path` reports it instead."""
    from halfpipe_cli.forward.simulation import ride

    kwargs = _ride_kwargs(problem, what)
    try:
        exact = ride(ramp, pumping, ExactModel(problem.snow), **kwargs)
    except InputError as exc:
        raise SolverError(f"{what} cannot be ridden: {exc.message}") from None
    paper, failure = _paper_ride(ramp, pumping, problem, kwargs)
    return Check(ramp, pumping, exact, paper, failure)


_PUMPING_REASONS = {
    "h-below-radius": "the CoM height h = {h:.4g} m is not below the radius of curvature "
                      "1/kappa = {radius:.4g} m at s = {s:.4g} m (feet at ({x:.4g}, {y:.4g}) "
                      "m): the CoM would be at or beyond the ramp's centre of curvature",
    "h-positive": "the CoM height h = {h:.4g} m is not positive at s = {s:.4g} m (feet at "
                  "({x:.4g}, {y:.4g}) m)",
    "h-finite": "the pumping law h or its derivatives are not finite at s = {s:.4g} m "
                "(feet at ({x:.4g}, {y:.4g}) m)",
    "h-continuous": "the pumping law h jumps at s = {s:.4g} m (feet at ({x:.4g}, {y:.4g}) "
                    "m): the CoM cannot jump",
    "h-kink-pull": "the pumping law h has a kink at s = {s:.4g} m (feet at ({x:.4g}, "
                   "{y:.4g}) m) where its slope drops at once, which takes a pull from the "
                   "ramp: the rider would be thrown off there",
}


def _path_defect(x: np.ndarray, y: np.ndarray, t: np.ndarray | None) -> dict[str, Any] | None:
    """The first sample where a path repeats a point or turns back (the tests of
    :meth:`SplineRamp.from_points`), as ``{point, t, s, x, y}``; ``None`` if neither."""
    chords = np.hypot(np.diff(x), np.diff(y))
    scale = max(float(np.ptp(x)), float(np.ptp(y)), 1e-300)
    duplicate = np.flatnonzero(chords <= 1e-9 * scale)
    with np.errstate(divide="ignore", invalid="ignore"):
        dx, dy = np.diff(x) / chords, np.diff(y) / chords
        back = np.flatnonzero(dx[:-1] * dx[1:] + dy[:-1] * dy[1:] <= 0) + 1
    found = [int(i) for i in (duplicate[:1].tolist() + back[:1].tolist())]
    if not found:
        return None
    i = min(found)
    s = float(np.sum(chords[:i]))
    return {"point": i, "t": None if t is None else float(t[i]), "s": s, "x": float(x[i]),
            "y": float(y[i])}


def check_path(x: np.ndarray, y: np.ndarray, pumping: Pumping, problem: Problem, *,
               what: str, t: np.ndarray | None = None) -> Check:
    """Make the feet path ``(x, y)`` a ramp (a quintic spline through the points) and ride
    it under the exact model and the paper's; where that is impossible, say why.

    Unlike :func:`check_ramp` this never raises for the ramp itself: a path that is no
    ramp, a pumping law that breaks 0 < h < 1/κ on it, or a ride that stops at a
    singular point become :class:`Unrideable` reports. For the pumping conditions the
    exact rider is also sent along the ramp without that check, to see whether they get
    to the first such place at all (``before``).
    """
    from halfpipe_cli.forward.simulation import pumping_violations, ride

    try:
        ramp = SplineRamp.from_points(x, y, source="points")
    except InputError as exc:
        defect = _path_defect(np.asarray(x, float), np.asarray(y, float), t)
        reason = f"{what}'s feet path is not a ramp: {exc.message}"
        failure = Unrideable("exact", "path-is-a-ramp", reason, defect, exc.message)
        return Check(None, pumping, None, None, replace(failure, model="paper"), failure)
    kwargs = _ride_kwargs(problem, what, ramp)
    paper, paper_failure = _paper_ride(ramp, pumping, problem, kwargs)
    violations = pumping_violations(ramp, pumping)
    if not violations:
        try:
            exact = ride(ramp, pumping, ExactModel(problem.snow), check=False, **kwargs)
        except SolverError as exc:
            return Check(ramp, pumping, None, paper, paper_failure,
                         _ride_failure("exact", exc))
        return Check(ramp, pumping, exact, paper, paper_failure)
    first = min(violations, key=lambda v: v.s)
    reason = _PUMPING_REASONS[first.condition].format(
        **{**first.where(), "radius": first.radius if first.radius is not None else math.inf})
    before, partial = _ride_before(ramp, pumping, problem.snow, kwargs, first.s)
    return Check(ramp, pumping, None, paper, paper_failure,
                 Unrideable("exact", first.condition, reason, first.where(), first.message,
                            before), partial)


def _ride_before(ramp: Ramp, pumping: Pumping, snow: Snow, kwargs: Mapping[str, Any],
                 s_bad: float) -> tuple[dict[str, Any], Any]:
    """Does the exact rider get to feet arc length ``s_bad`` (where the ramp stops being
    rideable)? Ride without the 0 < h < 1/κ check: a ride that stalls or leaves the ramp
    before ``s_bad`` is physics up to there; any other ending means they get there."""
    from halfpipe_cli.forward.simulation import ride

    try:
        result = ride(ramp, pumping, ExactModel(snow), check=False, **kwargs)
    except (SolverError, InputError) as exc:
        return {"reaches_it": True, "message": exc.message,
                "place": exc.place.to_dict() if exc.place else None}, None
    s_end = float(np.max(result.trajectory.s))
    if result.reached_lip or s_end >= s_bad:
        return {"reaches_it": True, "message": f"the ride passes s = {s_bad:.4g} m"}, None
    tr = result.trajectory
    how = {"left-ramp": "leaves the ramp (the normal load would turn negative)",
           "stalled": "stalls (the speed along the ramp falls to zero)"}.get(
        result.outcome.value, f"stops ({result.outcome.value})")
    summary = (f"the exact rider never gets there: the ride {how} at s = {s_end:.4g} m (feet "
               f"at ({float(tr.feet_x[-1]):.4g}, {float(tr.feet_y[-1]):.4g}) m, t = "
               f"{float(tr.t[-1]):.4g} s) after a peak load of {result.max_normal_load_g:.3g} g")
    return {"reaches_it": False, "outcome": result.outcome.value, "s": s_end,
            "time": float(tr.t[-1]),
            "feet": [float(tr.feet_x[-1]), float(tr.feet_y[-1])],
            "speed": float(result.exit.speed),
            "max_normal_load_g": float(result.max_normal_load_g),
            "pumping_work": float(result.pumping_work),
            "left_ramp": result.left_ramp.to_dict() if result.left_ramp is not None else None,
            "summary": summary}, result


# --- the direct method ----------------------------------------------------------------


def direct_discretisation_line(details: Mapping[str, Any]) -> str:
    """The direct optimum's air height per basis and its estimated discretisation error."""
    levels = ", ".join(f"{r['basis']}: {r['air_height_inner_model']:.5f} m"
                       for r in details["refinement"])
    error = details["discretisation_error_estimate"]
    estimate = (f"estimated discretisation error {error * 1e3:.3g} mm" if math.isfinite(error)
                else "no estimate (one basis)")
    return f"direct discretisation: air height by basis {levels}; {estimate}"



def direct_candidate(problem: Problem, options: DirectOptions,
                     progress: Callable[[Progress], None] | None = None,
                     warm: tuple[Any, ...] = ()) -> Candidate:
    """Run the direct optimiser (also from the designs ``warm``) and ride its optimum
    again.

    Raises
    ------
    SolverError
        No start converged to a feasible ramp that the compiled ride confirms.
    """
    started = time.perf_counter()
    solver = DirectProblem(problem.pumping, v0=problem.v0, mass=problem.mass, g=problem.g,
                           height=problem.height, options=options, snow=problem.snow)
    solution: DirectSolution = solver.solve(progress, warm)
    if not solution.converged or solution.design is None:
        raise SolverError(f"the direct optimiser did not converge: {solution.message}")
    design = solution.design
    ramp = design.ramp()
    pumping = design.pumping() or problem.pumping
    check = check_ramp(ramp, pumping, problem, what="the direct optimum")
    exact = check.exact
    if not exact.reached_lip:
        raise SolverError("the direct optimum does not reach the lip when ridden again "
                          f"({exact.outcome.value}); no result")
    if exact.max_normal_load_g > options.max_load * (1 + 1e-6):
        raise SolverError(f"the direct optimum exceeds the load limit when ridden again "
                          f"({exact.max_normal_load_g:.6g} g > {options.max_load:g} g)")
    tr = exact.trajectory
    best = next(s for s in solution.starts + tuple(r for _, r in solution.refinement)
                if s.accepted and tuple(s.z) == tuple(solution.z))
    details = solution.to_dict()
    details["inner_vs_exact_air_height"] = solution.air_height - exact.exit.air_height
    details["snow"] = problem.snow.to_dict()
    # The relative agreement the compiled check asked of the inner model's air height.
    details["inner_model_agreement"] = solver.agreement
    frictionless = problem.snow.is_frictionless
    return Candidate(
        method=Method.DIRECT.value, converged=True, objective=solution.air_height,
        objective_definition=("air height p'_y^2/(2g) at the lip (m), maximised; the exact "
                              "model integrated in arc length" if frictionless else
                              "air height at the lip (m), maximised: the apex of the CoM's "
                              "vertical flight with drag, ln(1 + c p'_y^2/g_c)/(2c); the "
                              "exact model with friction and drag integrated in arc length"),
        end_time=exact.time_to_lip, residual=solution.violation,
        iterations=best.iterations, message=solution.message,
        path={"t": tr.t, "x": tr.feet_x, "y": tr.feet_y}, check=check, details=details,
        model=("exact (frictionless point mass), re-simulated in time" if frictionless else
               "exact (point mass with Coulomb friction and quadratic drag, no speed along "
               "the pipe), re-simulated in time"),
        seconds=time.perf_counter() - started)


# --- the Euler–Lagrange method (adapter) ----------------------------------------------


#: Path samples asked of the Euler–Lagrange solver. The ramp ridden is a quintic spline
#: through them; the candidates' speeds reach 100-260 m/s, and with 201 samples the
#: spline's peak load is off by a third (default preset, fixed T: 28.5 g against 42.0 g
#: with 801 and 42.3 g with 3201 samples).
EL_SAMPLES = 801


def solve_euler_lagrange_candidate(problem: Problem, *, integrand: Integrand,
                                   end_time: float | None, free_end_time: bool,
                                   expand_at: tuple[float, ...] | None) -> Candidate:
    """Solve the paper's Euler–Lagrange problem and ride its candidate again.

    :func:`~halfpipe_cli.design.variational.solve_euler_lagrange` is given a
    ``VariationalProblem`` (height, v0, mass, g, origin, pumping, integrand, end time or
    free end time, expansion point) and ``SolverOptions(samples=EL_SAMPLES)``. Its frame
    puts the feet start at (0, 0), like every ramp here. The feet path is fitted by a
    quintic spline through the samples (:meth:`SplineRamp.from_points`) and ridden by
    :func:`check_path`, unless it does not start at the start (feet at (0, 0), heading
    +x): such a path is reported where the solver put it, never moved, and not ridden
    (:func:`check_start`).

    A converged extremal is a result even when exact physics cannot ride it: the
    candidate then has ``check.exact is None`` and ``check.exact_failure`` says why and
    where (:class:`Unrideable`).

    Raises
    ------
    SolverError
        The solver did not converge or found no extremal (its reason), or returned no
        usable path.
    """
    if problem.pumping.depends_on_arc_length:
        raise InputError("the Euler-Lagrange method's torque functional takes h as a "
                         "function of the feet height y only; this pumping law uses s",
                         parameter="method")
    started = time.perf_counter()
    variational = VariationalProblem(
        height=problem.height, v0=problem.v0, mass=problem.mass, g=problem.g,
        origin=tuple(problem.origin), pumping=problem.pumping, integrand=integrand.value,
        end_time=end_time, free_end_time=bool(free_end_time),
        expansion_point=None if expand_at is None else tuple(expand_at))
    solution = solve_euler_lagrange(variational, SolverOptions(samples=EL_SAMPLES))
    if not solution.converged:
        raise SolverError(f"the Euler-Lagrange solver did not converge ({integrand.value} "
                          f"integrand): {solution.message}")
    path = {key: np.asarray(getattr(solution, key), dtype=float)
            for key in ("t", "x", "y", "theta", "kappa")}
    t, x, y = path["t"], path["x"], path["y"]
    if not (t.ndim == 1 and len(t) >= 6 and all(v.shape == t.shape and np.all(np.isfinite(v))
                                                for v in path.values())):
        raise SolverError("the Euler-Lagrange solver returned no usable feet path (t, x, y, "
                          "theta, kappa must be finite arrays of one length, at least 6 "
                          "points)")
    what = "the Euler-Lagrange candidate"
    check = check_start(path, problem, what=what) or check_path(
        x, y, problem.pumping, problem, what=what, t=t)
    return Candidate(
        method=Method.EULER_LAGRANGE.value, converged=True,
        objective=float(solution.objective),
        objective_definition="J = integral of the paper's torque tau dt (N m s): the gain of "
                             "angular momentum about O (physics.md section 4), "
                             f"{integrand.value} integrand",
        end_time=float(solution.end_time), residual=float(solution.max_residual),
        iterations=int(solution.iterations), message=str(solution.message),
        path=path, check=check, details=solution.to_dict(),
        model=f"paper torque functional ({integrand.value}); re-simulated exactly",
        seconds=time.perf_counter() - started, translation=(0.0, 0.0))


def check_start(path: Mapping[str, np.ndarray], problem: Problem, *, what: str
                ) -> Check | None:
    """``None`` when the feet path starts at the start, (0, 0) heading +x (to
    :data:`~halfpipe_cli.design.variational.START_TOLERANCE`); otherwise a check that rides
    nothing and says where the path starts (condition ``path-starts-at-start``)."""
    x0, y0 = float(path["x"][0]), float(path["y"][0])
    theta = float(path["theta"][0])
    heading = math.atan2(math.sin(theta), math.cos(theta))
    if (math.hypot(x0, y0) <= START_TOLERANCE * max(1.0, problem.height)
            and abs(heading) <= START_TOLERANCE):
        return None
    shown = [v if abs(v) > 1e-9 else 0.0 for v in (x0, y0, math.degrees(heading))]
    reason = (f"{what}'s feet path does not start at the start: it starts at ({shown[0]:.4g}, "
              f"{shown[1]:.4g}) m heading {shown[2]:.4g} deg, where a ramp starts at (0, 0) "
              "heading +x")
    if math.cos(heading) < 0:
        reason += (" (heading -x with the CoM below the feet, the rider upside down: the "
                   "other root of p(0) = p_start, p_y'(0) = 0)")
    where = {"point": 0, "t": float(path["t"][0]), "s": 0.0, "x": x0, "y": y0,
             "theta": theta}
    message = "not ridden: the path is reported where the solver put it, not moved"
    failure = Unrideable("exact", "path-starts-at-start", reason, where, message)
    return Check(None, problem.pumping, None, None, replace(failure, model="paper"), failure)


# --- options --------------------------------------------------------------------------


def _check(section: str, key: str, value: Any, parameter: str) -> Any:
    """``value`` of the API parameter ``parameter`` checked against ``[section].key``."""
    return validate_value(parameter, SCHEMA[section][key], value, parameter)


_EL_ONLY = ("integrand", "end_time", "free_end_time", "expand_at")
#: Real snow (physics.md §5) of the exact model: validated as simulate's options are
#: (:func:`halfpipe_cli.config.resolve.merge`), and within what the direct method's inner model
#: takes (:func:`halfpipe_cli.design.direct.inner_model_snow`: no speed along the pipe).
SNOW_KEYWORDS = ("friction", "drag_area", "air_density", "incline")
_DIRECT_ONLY = ("radius_margin", "seed", "starts", "max_iterations", "basis", "refine",
                "optimise_pumping",
                "h_min", "h_max", "rate_limit", "pump_degree", "width")


def build_problem(merged: Scenario) -> Problem:
    """The :class:`Problem` of a merged scenario (:func:`merge`): rider, pumping and
    origin as :func:`~halfpipe_cli.config.resolve.resolve_ride` resolves them."""
    spec = resolve_ride(scenario=merged, partial=True)
    v0, mass, g, pumping = spec.require_v0(), spec.mass, spec.g, spec.pumping
    scenario_ramp = None
    ramp_section = {k: v for k, v in merged.section("ramp").items() if k != "width"}
    if ramp_section.get("kind", "quarter-pipe") in ("quarter-pipe", "superpipe") and (
            "radius" in ramp_section or ramp_section.get("kind") == "superpipe"):
        scenario_ramp = ramp_from_section(ramp_section, f"{merged.source}: [ramp]")
    height = merged.get("variational", "height")
    if height is None:
        if scenario_ramp is None:
            raise InputError("the lip height is needed: give height=H (the scenario has no "
                             "quarter pipe to take it from)", mentions=("height",))
        height = float(scenario_ramp.lip().y[0])
    if scenario_ramp is not None and abs(float(scenario_ramp.lip().y[0]) - height) <= \
            1e-9 * height:
        baseline = scenario_ramp
    else:
        baseline = QuarterPipe(height)
    origin = spec.paper_origin(baseline)
    return Problem(height=float(height), v0=float(v0), mass=float(mass), g=float(g),
                   origin=(float(origin[0]), float(origin[1])), pumping=pumping,
                   max_load=float(merged.get("variational", "max_load", DEFAULT_MAX_LOAD)),
                   width=merged.get("ramp", "width"), baseline=baseline,
                   source=merged.source, overridden=tuple(merged.overridden),
                   snow=spec.snow())


def direct_options(merged: Scenario, problem: Problem) -> DirectOptions:
    """The :class:`DirectOptions` of a merged scenario."""
    v = merged.section("variational")
    pump = None
    if v.get("optimise_pumping", False):
        p = merged.section("pumping")
        h_min, h_max = p.get("h_min"), p.get("h_max")
        if h_min is None or h_max is None:
            y = np.linspace(0.0, problem.height, 401)
            h = problem.pumping.evaluate(y, 0.0)[:, 0]
            h_min = float(np.min(h)) if h_min is None else h_min
            h_max = float(np.max(h)) if h_max is None else h_max
        if not h_max > h_min:
            raise InputError(f"h must be allowed to change: h_min = {h_min:g} m, h_max = "
                             f"{h_max:g} m (give h_min below h_max)",
                             parameter="optimise_pumping", mentions=("h_min", "h_max"))
        pump = PumpBounds(float(h_min), float(h_max),
                          float(p.get("rate_limit", DEFAULT_RATE_LIMIT)))
    return DirectOptions(
        max_load=problem.max_load,
        radius_margin=float(v.get("radius_margin", DEFAULT_RADIUS_MARGIN)),
        width=problem.width, starts=int(v.get("starts", DEFAULT_STARTS)),
        seed=int(v.get("seed", 0)), max_iterations=int(v.get("max_iterations",
                                                               DEFAULT_MAX_ITERATIONS)),
        basis=int(v.get("basis", DEFAULT_BASIS)), refine=int(v.get("refine", DEFAULT_REFINE)),
        pump=pump,
        pump_degree=int(v.get("pump_degree", DEFAULT_PUMP_DEGREE)))


def merge(base: Scenario, options: Mapping[str, Any]) -> Scenario:
    """Apply :func:`optimise`'s keyword options over a scenario (validated)."""
    forward = {k: options.get(k) for k in ("v0", "mass", "g", "h", "pump", "pump_params",
                                           "origin", *SNOW_KEYWORDS)}
    merged = resolve_merge(base, forward)
    overrides: dict[str, dict[str, Any]] = {"variational": {}, "ramp": {}, "pumping": {}}
    v = overrides["variational"]
    for key in ("method", "height", "integrand", "end_time", "max_load", "seed",
                "radius_margin", "starts", "max_iterations", "basis", "refine", "pump_degree"):
        value = options.get(key)
        if value is not None:
            v[key] = _check("variational", key, value, key)
    for key in ("free_end_time", "optimise_pumping"):
        if options.get(key):
            v[key] = _check("variational", key, bool(options[key]), key)
    if options.get("expand_at") is not None:
        point = parse_numbers(options["expand_at"], 6, "expand_at", "expand_at")
        v["expand_at"] = _check("variational", "expand_at", point, "expand_at")
    if options.get("width") is not None:
        overrides["ramp"]["width"] = _check("ramp", "width", options["width"], "width")
    for key in ("h_min", "h_max", "rate_limit"):
        if options.get(key) is not None:
            overrides["pumping"][key] = _check("pumping", key, options[key], key)
    return merged.with_overrides(overrides)


@one_blas_thread
def optimise(spec: RideSpec | None = None, *, method: str | Method | None = None,
             preset: str | None = None, scenario: str | Path | None = None,
             height: float | None = None, v0: float | None = None, mass: float | None = None,
             g: float | None = None, h: str | None = None, pump: str | None = None,
             pump_params: Mapping[str, float] | Sequence[str] | None = None,
             origin: str | Sequence[float] | None = None, integrand: str | None = None,
             end_time: float | None = None, free_end_time: bool | None = None,
             expand_at: str | Sequence[float] | None = None, max_load: float | None = None,
             width: float | None = None, radius_margin: float | None = None,
             seed: int | None = None, starts: int | None = None, max_iterations: int | None = None,
             basis: int | None = None, refine: int | None = None,
             optimise_pumping: bool | None = None, h_min: float | None = None,
             h_max: float | None = None, rate_limit: float | None = None,
             pump_degree: int | None = None, friction: float | None = None,
             drag_area: float | None = None, air_density: float | None = None,
             incline: float | None = None,
             progress: Callable[[Progress], None] | None = None) -> Optimisation:
    """Design a ramp, like ``halfpipe optimise``; every option overrides the scenario.

    Parameters
    ----------
    spec
        A :class:`~halfpipe_cli.config.resolve.RideSpec` to start from (its scenario: rider,
        pumping, origin, ramp); the keyword options below override it.
    method
        ``direct`` (default), ``euler-lagrange`` or ``both``.
    preset, scenario
        Where the parameters come from (default: the ``default`` preset).
    height
        Lip height H of the feet path (m; default: the scenario quarter pipe's lip).
    v0, mass, g
        CoM speed at the start (m/s), rider mass (kg), gravity (m/s²).
    h, pump, pump_params
        The pumping law: a formula in ``y`` (and ``s``, direct only), or a strategy
        ``none|paper|stand-up`` with parameters.
    origin
        The paper model's torque origin O ``"X,Y"`` (m; default: the baseline circle's
        centre).
    integrand, end_time, free_end_time, expand_at
        Euler–Lagrange only: ``taylor|full``, a fixed t_α (s), a free t_α, the Taylor
        expansion point x1..x6.
    max_load
        Normal-load limit (g), default 5.
    width, radius_margin, seed, starts, max_iterations, basis, refine
        Direct only: largest width x(L) (m), κh ≤ 1 − margin, the random starts' seed,
        the number of starts, SLSQP iterations per start, curvature coefficients, the
        basis's refinements (:class:`~halfpipe_cli.design.direct.DirectOptions`).
    optimise_pumping, h_min, h_max, rate_limit, pump_degree
        Direct only: optimise h(σ) too, within [h_min, h_max] (default: the given law's
        range over 0 ≤ y ≤ H), |dh/dσ| ≤ rate_limit (default 0.25), as a polynomial of
        this degree (default 8).
    friction, drag_area, air_density, incline
        Real snow (physics.md §5; g cos β in the cross-section), as for
        :func:`~halfpipe_cli.forward.simulation.simulate` (units, ranges, defaults: there),
        in the direct method's inner model and in every exact re-simulation.
    progress
        Called with a :class:`~halfpipe_cli.design.direct.Progress` after every SLSQP iteration.

    Raises
    ------
    InputError
        Bad options (exit 2).
    SolverError
        A method did not converge or is not available, or the direct optimum fails its
        re-simulation (exit 1; nothing is returned). A converged Euler–Lagrange
        candidate that exact physics cannot ride is returned, not raised: its
        ``check.exact_failure`` says why (:meth:`Optimisation.warnings`).
    """
    base = _optimise_base(spec, preset, scenario)
    options = {"method": method.value if isinstance(method, Method) else method,
               "height": height, "v0": v0, "mass": mass, "g": g, "h": h, "pump": pump,
               "pump_params": pump_params, "origin": origin, "integrand": integrand,
               "end_time": end_time, "free_end_time": free_end_time, "expand_at": expand_at,
               "max_load": max_load, "width": width, "radius_margin": radius_margin, "seed": seed,
               "starts": starts, "max_iterations": max_iterations, "basis": basis, "refine": refine,
               "optimise_pumping": optimise_pumping, "h_min": h_min, "h_max": h_max,
               "rate_limit": rate_limit, "pump_degree": pump_degree, "friction": friction,
               "drag_area": drag_area, "air_density": air_density, "incline": incline}
    return _run_methods(merge(base, options), options, progress)


def _optimise_base(spec: RideSpec | None, preset: str | None,
                   scenario: str | Path | None) -> Scenario:
    """The scenario the options override: the ride specification's or the preset/file's."""
    if spec is not None and (preset is not None or scenario is not None):
        raise InputError("give either a ride specification or preset/scenario, not both",
                         mentions=("preset", "scenario"))
    return spec.scenario if spec is not None else resolve(preset, scenario)


def _chosen_method(merged: Scenario, options: Mapping[str, Any]) -> Method:
    """The method to run; an option given for the other method only is an input error."""
    chosen = Method(merged.get("variational", "method", Method.DIRECT.value))
    given = {k for k, v in options.items() if v not in (None, False)}
    for method, only in ((Method.DIRECT, _EL_ONLY), (Method.EULER_LAGRANGE, _DIRECT_ONLY)):
        if chosen is method and given & set(only):
            names = sorted(given & set(only))
            other = Method.EULER_LAGRANGE if method is Method.DIRECT else Method.DIRECT
            raise InputError(f"{', '.join(names)}: only for method='{other.value}' (or "
                             "both)", mentions=(*names, "method"))
    return chosen


def _run_methods(merged: Scenario, options: Mapping[str, Any],
                 progress: Callable[[Progress], None] | None) -> Optimisation:
    """Check the options, ride the baseline, run the chosen methods and check their ramps."""
    chosen = _chosen_method(merged, options)
    problem = build_problem(merged)
    if chosen is not Method.EULER_LAGRANGE:
        inner_model_snow(problem.snow, problem.mass)
    v = merged.section("variational")
    integrand_value = Integrand(v.get("integrand", Integrand.TAYLOR.value))
    el_settings = {"integrand": integrand_value, "end_time": v.get("end_time"),
                   "free_end_time": bool(v.get("free_end_time", False)),
                   "expand_at": v.get("expand_at")}
    settings = direct_options(merged, problem) if chosen is not Method.EULER_LAGRANGE else None
    # The baseline first: bad pumping laws are input errors before any optimisation.
    baseline = _baseline(problem)
    candidates: list[Candidate] = []
    if chosen in (Method.EULER_LAGRANGE, Method.BOTH):
        candidates.append(solve_euler_lagrange_candidate(problem, **el_settings))
    if chosen in (Method.DIRECT, Method.BOTH):
        candidates.append(direct_candidate(problem, settings, progress))
    parameters = {"method": chosen.value, **problem.to_dict(),
                  "euler_lagrange": {"integrand": integrand_value.value,
                                     "end_time": el_settings["end_time"],
                                     "free_end_time": el_settings["free_end_time"],
                                     "expand_at": list(el_settings["expand_at"])
                                     if el_settings["expand_at"] else None}
                  if chosen is not Method.DIRECT else None,
                  "direct": settings.to_dict() if settings is not None else None}
    return Optimisation(chosen, problem, baseline, tuple(candidates), parameters)

def _baseline(problem: Problem) -> Check:
    try:
        return check_ramp(problem.baseline, problem.pumping, problem,
                          what="the baseline quarter pipe")
    except SolverError as exc:
        # A pumping law that breaks 0 < h < 1/kappa on the baseline is the user's input.
        raise InputError(exc.detail, parameter=exc.parameter, place=exc.place,
                         mentions=exc.mentions) from None


__all__ = ["Candidate", "Check", "Integrand", "Method", "Optimisation", "Problem",
           "Unrideable", "build_problem", "check_path", "check_ramp", "check_start",
           "compare", "direct_candidate", "optimise", "path_samples",
           "ramp_samples", "solve_euler_lagrange_candidate"]
