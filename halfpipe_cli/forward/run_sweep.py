"""``halfpipe sweep --run``: a grid of whole runs, one row per run, hit by hit.

The grid is the ride sweep's (``NAME=START:STOP:COUNT`` or ``NAME=V1,V2,...`` per axis,
all combinations, the first axis slowest; or ``[sweep].grid`` of the scenario) over the
run's ride parameters -- the walls' ``radius``, ``vert``, ``blend``, the rider's ``v0``,
``axial_speed``, ``mass``, ``g``, real snow (``friction``, ``drag_area``, ``air_density``,
``incline``) and the climb's pumping parameters (``h1``, ``h2``, ...) -- and its own
(:data:`RUN_AXES`: ``flat_width``, ``line_angle``, ``length``, ``hits``; a single value
sets one for every run). Every run is :func:`halfpipe_cli.forward.runs.run` of the base
scenario with the row's values, ridden in this process one after another (about 10 ms a
run of 6 hits).

A row holds the inputs, then :data:`RESULT_COLUMNS` (how the run ended, its hits, time and
distance) and, for hit k = 1 .. the most hits of any run, ``air_height_k`` and
``air_time_k`` (empty after a run's last hit), then ``error``: a run refused for its
inputs (a pumping law that breaks 0 < h < 1/κ on its walls) has the outcome
``input-error``, one the solver could not ride ``solver-error``, with the message.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from halfpipe_cli.config.resolve import RideSpec, resolve_ride
from halfpipe_cli.config.scenario import SCHEMA, validate_value
from halfpipe_cli.errors import InputError, SolverError, called
from halfpipe_cli.forward.sweep import (
    MAX_RIDES,
    PARAMETER_SECTIONS,
    axis_values,
    outcomes_line,
)

#: The run's own grid axes ([run] keys).
RUN_AXES = ("flat_width", "line_angle", "length", "hits")
#: The ride parameters a run sweep may vary (``flat``: a run's flat is ``flat_width``).
RIDE_AXES = tuple(name for name in PARAMETER_SECTIONS if name != "flat")
#: Columns of a run after its inputs, before the per-hit columns and ``error``.
RESULT_COLUMNS = ("outcome", "hit_count", "total_time", "distance_along_pipe")
#: How a run that produced no result is marked in its row's outcome.
INPUT_ERROR, SOLVER_ERROR = "input-error", "solver-error"


def run_axis(text: str, where: str | None = None) -> tuple[str, list[Any]]:
    """``NAME=START:STOP:COUNT`` or ``NAME=V1,V2,...`` of a run sweep -> (name, values);
    ``where`` names the axis's source in messages (default: ``grid_axes``, as the reader
    calls it)."""
    where = where or called("grid_axes")
    name, sep, spec = str(text).partition("=")
    name, spec = name.strip(), spec.strip()
    if not sep or not name or not spec:
        raise InputError(f"{where} {text!r}: expected NAME=START:STOP:COUNT or "
                         "NAME=V1,V2,...")
    return name, run_axis_values(name, spec, f"{where} {name}")


def run_axis_values(name: str, spec: Any, where: str) -> list[Any]:
    """The values of one axis: a ride parameter's as the ride sweep reads them, or one of
    :data:`RUN_AXES` against its ``[run]`` field (``hits`` whole numbers)."""
    if name in RIDE_AXES:
        return axis_values(name, spec, where)
    if name not in RUN_AXES:
        raise InputError(f"{where}: {name!r} is not a run sweep parameter; parameters: "
                         f"{', '.join(RIDE_AXES + RUN_AXES)}")
    field = SCHEMA["run"][name]
    if isinstance(spec, str) and ":" in spec:
        raise InputError(f"{where}: give the values of {name} as V1,V2,... (a list)")
    raw = spec.split(",") if isinstance(spec, str) else list(spec) \
        if isinstance(spec, list | tuple) else [spec]
    values = [validate_value(where, field, _number(v.strip() if isinstance(v, str) else v,
                                                   field.kind == "integer", where))
              for v in raw]
    if len(set(values)) != len(values):
        raise InputError(f"{where}: repeated values in {spec!r}")
    return values


def _number(value: Any, whole: bool, where: str) -> Any:
    """A grid value written as text read as a number (a whole one for ``hits``)."""
    if not isinstance(value, str):
        return value
    try:
        return int(value, 10) if whole else float(value)
    except ValueError:
        raise InputError(f"{where}: {value!r} is not a {'whole ' * whole}number") from None


@dataclass(frozen=True)
class RunSweepResult:
    """The table of a run sweep: the axes, then the result columns, one row per run."""

    parameters: tuple[str, ...]
    columns: tuple[str, ...]
    rows: tuple[tuple[Any, ...], ...]
    settings: dict[str, Any]

    def __len__(self) -> int:
        return len(self.rows)

    def records(self) -> list[dict[str, Any]]:
        return [dict(zip(self.columns, row)) for row in self.rows]

    def column(self, name: str) -> list[Any]:
        j = self.columns.index(name)
        return [row[j] for row in self.rows]

    def to_dict(self) -> dict[str, Any]:
        """The JSON of ``halfpipe sweep --run --json``."""
        return {"parameters": list(self.parameters), "columns": list(self.columns),
                "count": len(self.rows), "settings": self.settings, "rows": self.records()}

    def warnings(self) -> list[str]:
        return []

    def write_csv(self, target: str | Path) -> None:
        """The table as CSV (``-`` for stdout; files atomically)."""
        from halfpipe_cli.report.io import write_rows_csv

        write_rows_csv(target, self.columns, self.rows)

    def table(self) -> str:
        """A short summary for the terminal."""
        first = [v for v in self.column("air_height_1") if v is not None] \
            if "air_height_1" in self.columns else []
        counts = self.column("hit_count")
        lines = [f"{len(self.rows)} runs over {', '.join(self.parameters)}",
                 outcomes_line(self.column("outcome")),
                 f"hits per run: {min(counts)} .. {max(counts)}"]
        if first:
            lines.append(f"first hit's air: {min(first):.4g} .. {max(first):.4g} m")
        return "\n".join(lines)


def _grid(axes: Sequence[tuple[str, Sequence[Any]]], source: str) -> list[tuple[Any, ...]]:
    names = [name for name, _ in axes]
    if len(set(names)) != len(names):
        repeated = sorted({n for n in names if names.count(n) > 1})
        raise InputError(f"{source}: parameter(s) given twice: {', '.join(repeated)}")
    total = math.prod(len(values) for _, values in axes)
    if total > MAX_RIDES:
        raise InputError(f"{source}: {total} runs is more than {MAX_RIDES}")
    return list(itertools.product(*(values for _, values in axes)))


def _axes(base: Any, grid_axes: Sequence[str] | Mapping[str, Any] | None
          ) -> tuple[list[tuple[str, list[Any]]], str]:
    """The grid's axes, given or from the scenario's ``[sweep].grid``, and where from."""
    if grid_axes is None:
        grid_axes = base.section("sweep").get("grid")
        if grid_axes is None:
            raise InputError("nothing to sweep: give grid_axes NAME=START:STOP:COUNT (or "
                             "[sweep].grid in the scenario)", parameter="grid_axes")
        where = f"{base.source}: [sweep].grid"
        return [(str(k), run_axis_values(str(k), v, f"{where}.{k}"))
                for k, v in grid_axes.items()], where
    if isinstance(grid_axes, Mapping):
        return [(str(k), run_axis_values(str(k), v, f"grid.{k}"))
                for k, v in grid_axes.items()], "grid"
    if isinstance(grid_axes, str):
        grid_axes = [grid_axes]
    if not grid_axes:
        raise InputError("no axes", parameter="grid_axes")
    return [run_axis(a) for a in grid_axes], called("grid_axes")


def _run_options(options: Mapping[str, Any], names: Sequence[str],
                 values: Sequence[Any]) -> dict[str, Any]:
    """The keyword options of :func:`~halfpipe_cli.forward.runs.run` for one row: the
    sweep's, with the row's values over them (its pumping parameters added to theirs)."""
    merged = dict(options)
    pump_params = list(_pump_list(options.get("pump_params")))
    for name, value in zip(names, values):
        if name in RUN_AXES or PARAMETER_SECTIONS[name][0] != "pumping":
            merged[name] = value
        else:
            pump_params.append(f"{name}={value!r}")
    if pump_params:
        merged["pump_params"] = pump_params
    return merged


def _pump_list(given: Mapping[str, float] | Sequence[str] | None) -> list[str]:
    """``pump_params`` as a list of ``NAME=VALUE`` (as run() takes either)."""
    if given is None:
        return []
    if isinstance(given, Mapping):
        return [f"{k}={v!r}" for k, v in given.items()]
    return [str(item) for item in given]


def _check_options(spec: RideSpec, options: Mapping[str, Any]) -> None:
    """Refuse what would fail every run alike, before riding any: keyword options
    :func:`~halfpipe_cli.forward.runs.run` does not take or whose values it refuses, a
    model other than the exact one, walls other than quarter pipes."""
    import inspect

    from halfpipe_cli.forward.runs import RUN_OPTIONS, run, run_options

    known = set(inspect.signature(run).parameters) - {"spec", "preset", "scenario"}
    unknown = sorted(set(options) - known)
    if unknown:
        raise InputError(f"not options of a run: {', '.join(unknown)}; options: "
                         f"{', '.join(sorted(known))}")
    run_options(spec.scenario, {key: options.get(key) for key in RUN_OPTIONS})
    ride = spec.replace(partial=True, **{k: v for k, v in options.items()
                                         if k not in RUN_OPTIONS})
    if ride.model != "exact":
        raise InputError(f"a run rides the exact model only, not {ride.model!r}",
                         parameter="model")
    kind = ride.scenario.get("ramp", "kind", "quarter-pipe")
    if kind not in ("quarter-pipe", "superpipe"):
        raise InputError(f"a run needs walls of kind quarter-pipe or superpipe, not {kind!r}",
                         parameter="ramp")


def _row(spec: RideSpec, options: Mapping[str, Any]) -> dict[str, Any]:
    """One run's results (or its error), keyed by column."""
    from halfpipe_cli.forward.runs import run

    try:
        result = run(spec, **options)
    except InputError as exc:
        return {"outcome": INPUT_ERROR, "hit_count": 0, "error": str(exc), "hits": ()}
    except SolverError as exc:
        return {"outcome": SOLVER_ERROR, "hit_count": 0, "error": str(exc), "hits": ()}
    return {"outcome": result.outcome, "hit_count": len(result.hits),
            "total_time": result.total_time,
            "distance_along_pipe": result.distance_along_pipe, "error": "",
            "hits": tuple((hit.air_height, hit.air_time) for hit in result.hits)}


def sweep_runs(spec: RideSpec | None = None, *, preset: str | None = None,
               scenario: str | Path | None = None,
               grid_axes: Sequence[str] | Mapping[str, Any] | None = None,
               progress: Callable[[int, int], None] | None = None,
               **options: Any) -> RunSweepResult:
    """Ride a grid of whole runs, like ``halfpipe sweep --run`` (module docstring).

    ``spec`` or ``preset``/``scenario`` is the base (default: the ``superpipe-run``
    preset); ``grid_axes`` as :func:`~halfpipe_cli.forward.sweep.sweep`'s
    (``["v0=12:16:5", "incline=0,18"]``), over the parameters of :data:`RIDE_AXES` and
    :data:`RUN_AXES`; ``options`` are :func:`~halfpipe_cli.forward.runs.run`'s for every
    run (``friction=0.03``, ``line="carve"``, ``rtol=1e-12``, ...). ``progress(finished,
    total)`` is called after each run. Returns a :class:`RunSweepResult`.
    """
    if spec is not None and (preset is not None or scenario is not None):
        raise InputError("give either a ride specification or preset/scenario, not both",
                         mentions=("preset", "scenario"))
    if spec is None:
        spec = resolve_ride(preset or (None if scenario else "superpipe-run"), scenario,
                            partial=True)
    axes, source = _axes(spec.scenario, grid_axes)
    names = tuple(name for name, _ in axes)
    overlap = sorted(set(names) & {k for k, v in options.items() if v is not None})
    if overlap:
        raise InputError(f"{', '.join(overlap)}: both a grid axis and an option; give one",
                         mentions=tuple(overlap))
    _check_options(spec, options)
    points = _grid(axes, source)
    found = []
    for i, values in enumerate(points):
        found.append(_row(spec, _run_options(options, names, values)))
        if progress is not None:
            progress(i + 1, len(points))
    settings = {"what": "run", "source": spec.scenario.source, "grid": source,
                "options": {k: _plain(v) for k, v in options.items() if v is not None},
                "scenario": _plain(spec.scenario.to_dict())}
    return _table(names, points, found, settings)


def _table(names: tuple[str, ...], points: list[tuple[Any, ...]],
           found: list[dict[str, Any]], settings: dict[str, Any]) -> RunSweepResult:
    """The rows: the inputs, the run's columns, each hit's air height and time, error."""
    most = max((len(row["hits"]) for row in found), default=0)
    per_hit = [f"air_height_{k}" for k in range(1, most + 1)] + \
        [f"air_time_{k}" for k in range(1, most + 1)]
    rows = []
    for values, row in zip(points, found):
        heights = [h for h, _ in row["hits"]] + [None] * (most - len(row["hits"]))
        times = [t for _, t in row["hits"]] + [None] * (most - len(row["hits"]))
        rows.append(tuple(_plain(v) for v in values)
                    + tuple(row.get(c) for c in RESULT_COLUMNS)
                    + tuple(heights) + tuple(times) + (row["error"],))
    return RunSweepResult(names, (*names, *RESULT_COLUMNS, *per_hit, "error"), tuple(rows),
                          settings)


def _plain(value: Any) -> Any:
    """A value as plain JSON data (numpy scalars to Python numbers, tuples to lists)."""
    if isinstance(value, tuple | list):
        return [_plain(v) for v in value]
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    return value.item() if isinstance(value, np.generic) else value


__all__ = ["RESULT_COLUMNS", "RIDE_AXES", "RUN_AXES", "RunSweepResult", "run_axis",
           "sweep_runs"]
