"""``halfpipe optimise --tradeoff NAME=LO:HI:N``: the Pareto front of air height
against a requirement of a practical pipe.

The requirements (each an upper limit in the direct optimiser, with its exact gradient):

* ``max-load``: the normal-load limit λ/(mg) anywhere on the ramp (g);
* ``width``: the ramp's width W = x(lip) − x(start), the horizontal distance from the
  start of the transition to the lip (m);
* ``snow-volume``: the snow under the ramp per metre of pipe, S = ∫ (y − y_start) dx from
  the start to the lip's vertical, the cross-section area (m³/m = m²).

W and S are defined and derived in ``codegen/cross_section.py`` and integrated in
:mod:`halfpipe_cli.design.cross_section`.

Along the front the direct method is solved at each value of the requirement in turn
(N values from LO to HI, loosening), warm-started from the previous value's optimum,
which is feasible for the looser requirement too. The front is therefore monotone: if a
solve finds less air than the previous point's ramp, that ramp (still feasible) is kept
and the point says so. Every point is an optimum ridden again under exact physics
(:func:`halfpipe_cli.design.optimisation.direct_candidate`).
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from halfpipe_cli.errors import InputError, Parameter, SolverError

#: The requirements a front can be computed against: name -> (unit, what it limits).
TRADEOFFS = {"max-load": ("g", "normal-load limit"),
             "width": ("m", "largest width x(lip) - x(start)"),
             "snow-volume": ("m^3/m", "largest snow volume per metre of pipe")}
#: The option of the direct method that each requirement sets (and whether the
#: optimisation's Problem carries it too).
_OPTION = {"max-load": "max_load", "width": "width", "snow-volume": "snow_volume"}
_PROBLEM_FIELDS = ("max_load", "width")
#: The key of each point's measured value of the requirement (of the ramp ridden).
_MEASURED = {"max-load": "max_normal_load_g", "width": "width", "snow-volume": "snow_volume"}
#: A limit is active where the ramp ridden reaches it to this relative tolerance.
ACTIVE_TOLERANCE = 1e-6
#: What the measured columns of a front mean (codegen/cross_section.py).
DEFINITIONS = {
    "width": "W = x(lip) - x(start) (m): horizontal distance from the start of the "
             "transition to the lip",
    "snow_volume": "S = integral of (y - y_start) dx from the start to the lip's vertical "
                   "(m^3 per m of pipe = m^2): the cross-section area under the ramp"}
_RANGE = re.compile(r"^\s*([a-z-]+)\s*=\s*([^:]+):([^:]+):([^:]+)\s*$")
MAX_POINTS = 50


def parse_tradeoff(text: str) -> tuple[str, np.ndarray]:
    """``NAME=LO:HI:N`` -> (name, N increasing values from LO to HI); InputError else."""
    match = _RANGE.match(text or "")
    if match is None:
        raise InputError(f"expected NAME=LO:HI:N (e.g. max-load=4:7:7), got {text!r}",
                         parameter="tradeoff")
    name, low, high, count = match.groups()
    if name not in TRADEOFFS:
        raise InputError(f"unknown trade-off {name!r} (known: "
                         f"{', '.join(sorted(TRADEOFFS))})", parameter="tradeoff")
    try:
        low_value, high_value, points = float(low), float(high), int(count)
    except ValueError:
        raise InputError(f"{name}: LO and HI must be numbers and N a whole "
                         f"number, got {low!r}, {high!r}, {count!r}",
                         parameter="tradeoff") from None
    if not (math.isfinite(low_value) and math.isfinite(high_value) and low_value > 0):
        raise InputError(f"{name}: LO and HI must be finite and > 0", parameter="tradeoff")
    if not high_value > low_value:
        raise InputError(f"{name}: the range {low_value:g}:{high_value:g} is empty "
                         "or decreasing (need LO < HI)", parameter="tradeoff")
    if not 2 <= points <= MAX_POINTS:
        raise InputError(f"{name}: N must be 2 to {MAX_POINTS}, got {points}",
                         parameter="tradeoff")
    return name, np.linspace(low_value, high_value, points)


@dataclass(frozen=True)
class FrontPoint:
    """One point of the front: the requirement's value and the best ramp found for it."""

    value: float
    candidate: Any = dataclasses.field(repr=False)   # optimisation.Candidate
    kept_previous: bool = False

    @property
    def air_height(self) -> float:
        return float(self.candidate.check.exact.exit.air_height)

    @functools.cached_property
    def cross_section(self) -> dict[str, float]:
        """Width and snow volume of the ramp ridden (:func:`halfpipe_cli.design.cross_section.
        of_ramp`)."""
        from halfpipe_cli.design.cross_section import of_ramp

        return of_ramp(_design(self.candidate).ramp())

    def to_dict(self) -> dict[str, Any]:
        c = self.candidate
        exact = c.check.exact
        details = c.details
        measures = self.cross_section
        return {"value": self.value, "air_height": self.air_height,
                "air_height_inner_model": c.objective,
                "discretisation_error_estimate": details.get("discretisation_error_estimate"),
                "max_normal_load_g": float(exact.max_normal_load_g),
                "pumping_work": float(exact.pumping_work),
                "length": details["design"]["length"] if details.get("design") else None,
                "width": measures["width"], "snow_volume": measures["snow_volume"],
                "kept_previous": self.kept_previous}


@dataclass(frozen=True)
class Tradeoff:
    """The front: air height against one requirement (plain data; rendering apart)."""

    name: str
    points: tuple[FrontPoint, ...]
    parameters: dict[str, Any]

    def to_dict(self) -> dict[str, Any]:
        unit, what = TRADEOFFS[self.name]
        return {"tradeoff": self.name, "unit": unit, "definition": what,
                "definitions": DEFINITIONS,
                "model": "exact (frictionless point mass), re-simulated in time",
                "front": self.rows(), "parameters": self.parameters}

    def rows(self) -> list[dict[str, Any]]:
        """Each point's data, with ``limit_active``: whether the ramp ridden reaches the
        limit (else the limit does not bind and the point is a looser optimum)."""
        out = []
        for point in self.points:
            row = point.to_dict()
            measured = row[_MEASURED[self.name]]
            row["limit_active"] = bool(measured >= point.value * (1 - ACTIVE_TOLERANCE))
            out.append(row)
        return out

    def write_csv(self, path: str | Path) -> None:
        """One row per point of the front (``-`` for stdout; files atomically)."""
        from halfpipe_cli.report.io import output_text

        keys = ("value", "air_height", "air_height_inner_model",
                "discretisation_error_estimate", "max_normal_load_g", "pumping_work", "length",
                "width", "snow_volume", "limit_active", "kept_previous")
        with output_text(path, newline="", what=Parameter("csv")) as handle:
            writer = csv.writer(handle, lineterminator="\n")
            # The limit's column is headed by the trade-off's name (width_limit beside
            # the measured width).
            limit = self.name if self.name not in keys else f"{self.name}_limit"
            writer.writerow([limit if k == "value" else k for k in keys])
            for row in self.rows():
                writer.writerow([repr(row[k]) if isinstance(row[k], float) else row[k]
                                 for k in keys])

    def table(self) -> str:
        unit, what = TRADEOFFS[self.name]
        lines = [f"trade-off: air height against the {what} ({unit}), direct method"]
        key = _MEASURED[self.name]
        for p, row in zip(self.points, self.rows(), strict=True):
            note = " (the previous ramp: no better one found)" if p.kept_previous else ""
            reached = "" if row["limit_active"] else f" (not reached: {row[key]:.4g} {unit})"
            lines.append(f"  {self.name} {p.value:8.4g} {unit}: air {p.air_height:.5f} m"
                         f"{reached}{note}")
        return "\n".join(lines)

    def warnings(self) -> list[str]:
        return []


def tradeoff(text: str, **options: Any) -> Tradeoff:
    """The front of ``text`` (``NAME=LO:HI:N``) for the problem that ``options`` (as
    :func:`halfpipe_cli.design.optimisation.optimise` takes them, direct method) describe."""
    from halfpipe_cli.config.scenario import resolve
    from halfpipe_cli.design.optimisation import (
        build_problem,
        direct_candidate,
        direct_options,
        merge,
    )

    name, values = parse_tradeoff(text)
    option = _OPTION[name]
    if options.get(option) is not None:
        raise InputError(f"not with tradeoff {name} (the front sets it)", parameter=option,
                         mentions=("tradeoff",))
    if options.get("method") not in (None, "direct"):
        raise InputError("only for method direct", parameter="tradeoff",
                         mentions=("method",))
    progress = options.pop("progress", None)
    base = resolve(options.pop("preset", None), options.pop("scenario", None))
    merged = merge(base, {k: v for k, v in options.items() if v is not None})
    problem = build_problem(merged)
    settings = direct_options(merged, problem)
    points: list[FrontPoint] = []
    for value in values:
        limit = float(value)
        on_problem = {option: limit} if option in _PROBLEM_FIELDS else {}
        try:
            candidate = direct_candidate(
                dataclasses.replace(problem, **on_problem),
                dataclasses.replace(settings, **{option: limit}), progress,
                warm=(_design(points[-1].candidate),) if points else ())
        except SolverError as exc:
            unit = TRADEOFFS[name][0]
            raise SolverError(f"tradeoff {name} = {limit:g} {unit}: {exc.message}",
                              code=exc.code, mentions=("tradeoff",)) from None
        point = FrontPoint(limit, candidate)
        if points and point.air_height < points[-1].air_height:
            point = FrontPoint(limit, points[-1].candidate, kept_previous=True)
        points.append(point)
    parameters = {**problem.to_dict(), "direct": settings.to_dict(), "tradeoff": text}
    # The problem's own limit is the one the front sets (max_load_g or width).
    parameters.pop(option + "_g" if option == "max_load" else option, None)
    return Tradeoff(name, tuple(points), parameters)


def _design(candidate: Any):
    from halfpipe_cli.design.direct import DirectDesign

    d = candidate.details["design"]
    return DirectDesign(d["height"], d["length"], tuple(d["coefficients"]),
                        tuple(d["pump_bernstein"] or ()), d.get("break_at"),
                        tuple(d.get("breaks") or ()))


def plot_tradeoff(result: Tradeoff, path: str) -> None:
    """The front (air height against the requirement) beside the ramps along it."""
    from halfpipe_cli.report.plots import pyplot, save_figure

    plt = pyplot()
    unit, what = TRADEOFFS[result.name]
    figure, (front, ramps) = plt.subplots(1, 2, figsize=(11, 4.5))
    values = np.array([p.value for p in result.points])
    air = np.array([p.air_height for p in result.points])
    active = np.array([row["limit_active"] for row in result.rows()])
    front.plot(values, air, "-", color="C0")
    front.plot(values[active], air[active], "o", color="C0", label="limit reached")
    if not active.all():
        front.plot(values[~active], air[~active], "o", mfc="white", color="C0",
                   label="limit not reached (a looser optimum)")
    front.legend(fontsize=8, loc="lower right")
    front.set_xlabel(f"{what} ({unit})")
    front.set_ylabel("air height (m)")
    front.set_title("Pareto front (exact model)")
    colours = plt.cm.viridis(np.linspace(0, 1, len(result.points)))
    for p, colour in zip(result.points, colours, strict=True):
        path_xy = p.candidate.path
        ramps.plot(path_xy["x"], path_xy["y"], color=colour,
                   label=f"{p.value:.3g} {unit}: air {p.air_height:.3f} m")
        if result.name == "snow-volume":
            ramps.fill_between(path_xy["x"], path_xy["y"][0], path_xy["y"], color=colour,
                               alpha=0.08, linewidth=0)
    ramps.set_aspect("equal")
    ramps.set_xlabel("x (m)")
    ramps.set_ylabel("y (m)")
    ramps.set_title("ramps along the front" + (" (shaded: the snow under each)"
                                               if result.name == "snow-volume" else ""))
    ramps.legend(fontsize=7)
    figure.tight_layout()
    save_figure(figure, path, dpi=150)
