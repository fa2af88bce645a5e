"""``halfpipe sweep``: many rides -- a grid or a list of scenarios -- in batched C calls.

A sweep starts from a scenario (``--preset``/``--scenario``, as ``simulate``) and varies
some of its numbers per ride: ramp ``radius``, ``flat``, ``vert``, ``blend`` (quarter
pipes and superpipes), rider ``v0`` and ``mass``, ``g``, and the parameters of the named
pumping strategy (``h_const``; ``offset``, ``amplitude``, ``steepness``, ``y_mid``;
``h1``, ``h2``, ``y1``, ``y2``). The rides are

* a **grid**: ``NAME=START:STOP:COUNT`` (COUNT values from START to STOP inclusive) or
  ``NAME=V1,V2,...`` per parameter, all combinations, the first parameter varying
  slowest (``--grid`` options, or ``[sweep] grid = {radius = "3:5:11", v0 = [8, 9]}``);
* or a **list**: a CSV file whose header names the parameters, one ride per row, or a
  TOML file with one ``[[ride]]`` table per ride (``--rides FILE``, or
  ``[sweep] rides = "FILE"``).

Every ride is an independent call of the native ride driver; a ramp is built once per
distinct ramp, and the rides run in chunks of about :data:`CHUNK` through
``hp_ride_batch_run`` -- no Python per ride -- in an order that puts the rides of one ramp
and pumping law side by side (by quadrature they then share their panels), each chunk
ending where such a group ends. Chunks go to ``workers`` processes (default:
all cores) or to a Dask cluster (``scheduler``: an address or a ``distributed.Client``);
rows come back in input order and do not depend on how the work was split. One row per
ride: the inputs, then :data:`halfpipe_cli.forward.batch.SUMMARY_COLUMNS` and ``error`` (a ride
whose pumping law breaks 0 < h < 1/κ, or that ends in a fault, is a row with that
message, not a failed sweep).
How each ride is ridden (``ride_method``, ``--ride-method``): ``auto`` (the default) rides
every ride that qualifies -- the exact model with no incline and no speed along the pipe
at the start, friction and drag included -- by quadrature along the ramp
(``hp_quad_batch_run``, docs/performance.md), and the others in time; ``quadrature``
insists (a sweep with a ride that does not qualify is an input error); ``time`` rides
every ride with the native DOP853, each row then equal to ``simulate(...,
integrator="native")`` of the same scenario, bit for bit. By quadrature the rows agree
with the time-domain ride to within its tolerance (exit speeds to 1e-8 against a
converged DOP853; tests/forward/test_quadrature.py).
"""

from __future__ import annotations

import collections
import contextlib
import dataclasses
import functools
import hashlib
import math
import os
import pickle
import signal
import threading
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from halfpipe_cli.config.resolve import RideSpec, resolve_ride
from halfpipe_cli.config.scenario import (
    SCHEMA,
    Scenario,
    parse_toml,
    resolve,
    suggest,
    validate_value,
)
from halfpipe_cli.errors import InputError, called
from halfpipe_cli.forward.batch import SUMMARY_COLUMNS, RideBatch, SummaryTable
from halfpipe_cli.forward.ride import Outcome
from halfpipe_cli.model.pumping import PARAMETERS, Pumping, Strategy
from halfpipe_cli.report.io import csv_rows

#: Rides per chunk (one C call each), about: a chunk ends where the rides of one template
#: and law end if they end within as many rides (:func:`_group_chunks`); the chunks
#: depend on the plan only, never on the workers.
CHUNK = 250
#: Sweepable parameters: name -> (scenario section, key).
PARAMETER_SECTIONS: dict[str, tuple[str, str]] = {
    "radius": ("ramp", "radius"), "flat": ("ramp", "flat"), "vert": ("ramp", "vert"),
    "blend": ("ramp", "blend"), "v0": ("rider", "v0"), "mass": ("rider", "mass"),
    "g": ("model", "g"),
    "friction": ("model", "friction"), "drag_area": ("rider", "drag_area"),
    "air_density": ("model", "air_density"), "incline": ("model", "incline"),
    "axial_speed": ("rider", "axial_speed"),
    **{key: ("pumping", key) for params in PARAMETERS.values() for key, _ in params},
}
RAMP_PARAMETERS = ("radius", "flat", "vert", "blend")
#: Real snow (physics.md §5): each distinct combination is a template of its own.
SNOW_PARAMETERS = ("friction", "drag_area", "air_density", "incline", "axial_speed")
#: Columns of a sweep after its input columns.
RESULT_COLUMNS = (*SUMMARY_COLUMNS, "error")
#: The most rides one sweep may have.
MAX_RIDES = 10_000_000
#: How a sweep rides (module docstring): by quadrature where a ride qualifies, always by
#: quadrature, or always in time; the first is the default.
RIDE_METHODS = ("auto", "quadrature", "time")


# --- what to ride ---------------------------------------------------------------------


def check_parameter(name: str, where: str) -> str:
    """``name`` if it can be swept, else an InputError naming the known ones."""
    if name not in PARAMETER_SECTIONS:
        raise InputError(f"{where}: {name!r} is not a sweep parameter"
                         f"{suggest(name, PARAMETER_SECTIONS, cutoff=0.5)}; "
                         f"parameters: {', '.join(PARAMETER_SECTIONS)}")
    return name


def _value(name: str, value: Any, where: str, text: bool = True,
           named: bool = False) -> float:
    """One ride parameter, validated; ``text``: a string holding a number is accepted
    (CSV cells, grid specs), else only numbers are (TOML); ``named``: ``where`` names
    the parameter already (a grid axis), so messages do not name it twice."""
    section, key = PARAMETER_SECTIONS[name]
    what = where if named else f"{where}: {name}"
    if isinstance(value, str) and not text:
        raise InputError(f"{what} = {value!r} is a string; write the number without quotes")
    if isinstance(value, str):
        try:
            value = float(value)
        except ValueError:
            raise InputError(f"{what}: {value!r} is not a number") from None
    return validate_value(what, SCHEMA[section][key], value)


def parse_axis(text: str, where: str | None = None) -> tuple[str, list[float]]:
    """``NAME=START:STOP:COUNT`` or ``NAME=V1,V2,...`` -> (name, values); ``where`` names
    the axis's source in messages (default: ``grid_axes``, as the reader calls it)."""
    where = where or called("grid_axes")
    name, sep, spec = str(text).partition("=")
    name, spec = name.strip(), spec.strip()
    if not sep or not name or not spec:
        raise InputError(f"{where} {text!r}: expected NAME=START:STOP:COUNT or "
                         "NAME=V1,V2,...")
    return name, axis_values(check_parameter(name, where), spec, f"{where} {name}")


def axis_values(name: str, spec: Any, where: str) -> list[float]:
    """The values of one grid axis: a ``START:STOP:COUNT`` string, a ``V1,V2`` string,
    a number or a list of numbers."""
    if isinstance(spec, str) and ":" in spec:
        parts = spec.split(":")
        if len(parts) != 3:
            raise InputError(f"{where}: expected START:STOP:COUNT, got {spec!r}")
        try:
            start, stop = float(parts[0]), float(parts[1])
            count = int(parts[2])
        except ValueError:
            raise InputError(f"{where}: expected START:STOP:COUNT with numbers and a whole "
                             f"COUNT, got {spec!r}") from None
        if count < 1:
            raise InputError(f"{where}: COUNT must be at least 1, got {count}")
        if count > MAX_RIDES:
            raise InputError(f"{where}: COUNT {count} is more than {MAX_RIDES} rides")
        if not (math.isfinite(start) and math.isfinite(stop)):
            raise InputError(f"{where}: START and STOP must be finite, got {spec!r}")
        if count == 1 and start != stop:
            raise InputError(f"{where}: one value from {start:g} to {stop:g} is ambiguous; "
                             "give COUNT >= 2 or START = STOP")
        # Rounded to 15 significant digits, so that 0.9:1.1:5 gives 0.95, not
        # 0.9500000000000001 (a change of at most one unit in the last place).
        raw: list[Any] = [float(f"{v:.15g}") for v in np.linspace(start, stop, count)]
    elif isinstance(spec, str):
        raw = [p.strip() for p in spec.split(",", MAX_RIDES)]
        if len(raw) > MAX_RIDES:
            raise InputError(f"{where}: more than {MAX_RIDES} values")
        if not all(raw):
            raise InputError(f"{where}: an empty value in {spec!r}")
    elif isinstance(spec, list | tuple):
        raw = list(spec)
    else:
        raw = [spec]
    if not raw:
        raise InputError(f"{where}: no values")
    values = [_value(name, v, where, named=True) for v in raw]
    if len(set(values)) != len(values):
        raise InputError(f"{where}: repeated values in {spec!r}")
    return values


@dataclass(frozen=True)
class Rides:
    """The rides of a sweep: parameter names and one row of values per ride."""

    names: tuple[str, ...]
    values: np.ndarray  # (rides, len(names))
    source: str

    def __len__(self) -> int:
        return len(self.values)


def grid(axes: Sequence[tuple[str, Sequence[float]]], source: str | None = None) -> Rides:
    """All combinations of the axes (the first varies slowest)."""
    source = source or called("grid_axes")
    names = [name for name, _ in axes]
    if len(set(names)) != len(names):
        repeated = sorted({n for n in names if names.count(n) > 1})
        raise InputError(f"{source}: parameter(s) given twice: {', '.join(repeated)}")
    total = math.prod(len(values) for _, values in axes)
    if total > MAX_RIDES:
        raise InputError(f"{source}: {total} rides is more than {MAX_RIDES}")
    # Every combination, the first axis slowest: itertools.product's order, by arrays.
    mesh = np.meshgrid(*(np.asarray(v, dtype=float) for _, v in axes), indexing="ij")
    values = np.column_stack([m.reshape(-1) for m in mesh]) if mesh else np.zeros((1, 0))
    return Rides(tuple(names), values.reshape(total, len(names)), source)


def rides_from_table(names: Sequence[str], rows: Sequence[Sequence[Any]], source: str,
                     text: bool = True) -> Rides:
    """A list of rides (validated; every row must give every name; ``text``: cells may be
    numbers written as text, as in CSV)."""
    if not names:
        raise InputError(f"{source}: no parameters")
    for name in names:
        check_parameter(name, source)
    if len(set(names)) != len(names):
        raise InputError(f"{source}: a parameter appears twice in the header")
    if not rows:
        raise InputError(f"{source}: no rides")
    values = np.empty((len(rows), len(names)))
    for i, row in enumerate(rows):
        if len(row) != len(names):
            raise InputError(f"{source}: ride {i + 1} has {len(row)} values, expected "
                             f"{len(names)} ({', '.join(names)})")
        for j, (name, value) in enumerate(zip(names, row)):
            values[i, j] = _value(name, value, f"{source}: ride {i + 1}", text)
    return Rides(tuple(names), values, source)


def read_rides(path: str | Path, what: str | None = None) -> Rides:
    """A list of rides from CSV (header = parameter names) or TOML (``[[ride]]`` tables);
    ``what`` names where the path came from (default: ``rides``, as the reader calls it)."""
    what = what or called("rides")
    path = Path(path)
    source = str(path)
    try:
        text = path.read_text("utf-8")
    except OSError as exc:
        raise InputError(f"{what}: cannot read rides file {source}: "
                         f"{exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise InputError(f"{source}: not UTF-8 text (byte {exc.start})") from None
    if path.suffix.lower() == ".toml":
        data = parse_toml(text, source)
        extra = sorted(set(data) - {"ride"})
        if extra or not isinstance(data.get("ride"), list):
            raise InputError(f"{source}: expected only [[ride]] tables"
                             + (f", found {', '.join(extra)}" if extra else ""))
        tables = data["ride"]
        if not tables or not all(isinstance(t, dict) for t in tables):
            raise InputError(f"{source}: no rides")
        names = list(tables[0])
        for i, table in enumerate(tables):
            if set(table) != set(names):
                raise InputError(f"{source}: ride {i + 1} sets {sorted(table)}, the first "
                                 f"sets {sorted(names)}; every ride must set the same keys")
        return rides_from_table(names, [[t[n] for n in names] for t in tables], source,
                                text=False)
    if path.suffix.lower() != ".csv":
        raise InputError(f"{source}: a rides file must be .csv or .toml")
    lines = csv_rows(text, source)
    if not lines:
        raise InputError(f"{source}: empty file")
    return rides_from_table(lines[0], lines[1:], source)


# --- the plan: what every worker needs ------------------------------------------------


@dataclass(frozen=True)
class SweepPlan:
    """Everything needed to ride any chunk of a sweep, picklable for workers.

    ``scenario`` is the base scenario's data (validated); ``rides`` the varied values.
    """

    scenario: dict[str, dict[str, Any]]
    source: str
    rides: Rides
    model: str
    contact: str
    tolerances: tuple[float, float, float]  # rtol, atol, max_step (inf: none)
    t_max: float
    ride_method: str = RIDE_METHODS[0]
    key: str = field(default="", compare=False)


def make_plan(base: Scenario, rides: Rides, *, model: str | None = None,
              contact: str | None = None, rtol: float | None = None,
              atol: float | None = None, t_max: float | None = None,
              ride_method: str | None = None) -> SweepPlan:
    """Check the sweep against its scenario and fix everything the workers need."""
    spec = resolve_ride(scenario=base, partial=True, model=model, contact=contact, rtol=rtol,
                        atol=atol, t_max=t_max)
    data = spec.scenario.to_dict()
    model_name = spec.model
    if model_name not in ("exact", "paper"):
        raise InputError(f"a sweep rides one model, exact or paper, not {model_name!r}",
                         parameter="model")
    contact_value = spec.contact
    # Sweeps always ride the native DOP853; [solver].integrator/method apply to simulate.
    kind = base.get("ramp", "kind", "quarter-pipe")
    swept_ramp = [n for n in rides.names if n in RAMP_PARAMETERS]
    if swept_ramp and kind not in ("quarter-pipe", "superpipe"):
        raise InputError(f"{rides.source}: {', '.join(swept_ramp)} can be swept on quarter "
                         f"pipes and superpipes only; this scenario's ramp is {kind!r}")
    pumping = base.section("pumping")
    swept_pump = [n for n in rides.names if PARAMETER_SECTIONS[n][0] == "pumping"]
    if swept_pump:
        if "h" in pumping:
            raise InputError(f"{rides.source}: {', '.join(swept_pump)} are parameters of "
                             "named pumping strategies; this scenario's pumping is a formula")
        strategy = Strategy(pumping.get("strategy", "none"))
        own = {k for k, _ in PARAMETERS[strategy]}
        foreign = [n for n in swept_pump if n not in own]
        if foreign:
            raise InputError(f"{rides.source}: {', '.join(foreign)} do not apply to the "
                             f"pumping strategy {strategy.value!r} (it takes "
                             f"{', '.join(sorted(own))})")
    if "v0" not in rides.names and base.get("rider", "v0") is None:
        raise InputError("the CoM speed at the start is needed: give [rider].v0 or sweep v0")
    solver = spec.solver
    how = base.get("sweep", "ride_method", RIDE_METHODS[0]) if ride_method is None \
        else ride_method
    if how not in RIDE_METHODS:
        raise InputError(f"{how!r}: choose one of {', '.join(RIDE_METHODS)}",
                         parameter="ride_method")
    plan = SweepPlan(data, base.source, rides, model_name, contact_value,
                     (float(solver.rtol), float(solver.atol), float(solver.max_step)),
                     float(solver.t_max), how)
    digest = hashlib.sha256(pickle.dumps((plan.scenario, plan.rides.names,
                                          plan.rides.values.tobytes(), plan.model,
                                          plan.contact, plan.tolerances, plan.t_max,
                                          plan.ride_method)))
    object.__setattr__(plan, "key", digest.hexdigest())
    # Build once here: input errors (a bad ramp, a pumping law out of range) show now.
    _prepared(plan)
    return plan


class _Prepared:
    """A plan turned into native structs: templates, per-ride arrays, a RideBatch."""

    def __init__(self, plan: SweepPlan) -> None:
        from halfpipe_cli.forward.ride import NativeIntegrator

        spec = resolve_ride(scenario=Scenario(plan.scenario, plan.source), partial=True)
        pumping = spec.pumping
        names = plan.rides.names
        n = len(plan.rides.values)
        column = {name: plan.rides.values[:, j] for j, name in enumerate(names)}
        pumping_section = spec.scenario.section("pumping")
        named_law = pumping_section and "h" not in pumping_section
        pump_names = [k for k, _ in pumping.parameters] if named_law else []
        base_pump = dict(pumping.parameters)
        swept_pump = [nm for nm in names if nm in base_pump]
        v0_base = spec.v0 if spec.v0 is not None else math.nan
        self.index = self._build_templates(plan, spec, column, v0_base).astype(np.int32)
        self.v0 = column["v0"] if "v0" in column else np.full(n, float(v0_base))
        self.mass = column["mass"] if "mass" in column else np.full(n, float(spec.mass))
        if swept_pump:
            self.pump = np.column_stack([column[k] if k in column else np.full(n, base_pump[k])
                                         for k in pump_names])
        else:
            self.pump = None
        rtol, atol, max_step = plan.tolerances
        self.batch = RideBatch(self.templates,
                               integrator=NativeIntegrator(rtol=rtol, atol=atol,
                                                           max_step=max_step),
                               contact=plan.contact, t_max=plan.t_max, peak=True,
                               by_quadrature=plan.ride_method != "time")
        if plan.ride_method == "quadrature":
            _require_quadrature(self.batch, self.index)
        self.errors: dict[int, str] = self._input_errors(plan, pumping, pump_names)
        self._order_rides()

    def _order_rides(self) -> None:
        """The riding order and its batch struct: the rides with a result to come (not
        the input errors, whose rows are their messages), those of one template and law
        side by side (in input order among themselves) so that a chunk's rides share
        their profiles; ``parts`` are the chunks of positions in that order."""
        ridden = np.ones(len(self.index), dtype=bool)
        ridden[list(self.errors)] = False
        ridden = np.flatnonzero(ridden)
        within, starts = _riding_order(self.index[ridden],
                                       None if self.pump is None else self.pump[ridden])
        #: Input row of each position of the riding order.
        self.order = ridden[within]
        self.parts = _group_chunks(starts, len(self.order))
        order = self.order
        self.struct, self._keep, _ = self.batch.prepare(
            self.index[order], self.v0[order],
            None if self.pump is None else self.pump[order], count=len(order))

    def unridden_rows(self) -> np.ndarray:
        """The raw summary rows of rides not ridden (input errors): a bad-input row, as
        the C writes one (NaN, status ``HP_RIDE_BAD_INPUT``), no fault codes or counts."""
        lib = self.batch.lib
        rows = np.full((len(self.errors), self.batch.ncols), np.nan)
        rows[:, int(lib.HP_SUM_STATUS)] = int(lib.HP_RIDE_BAD_INPUT)
        for name in ("HP_SUM_ODE_STATUS", "HP_SUM_SINGULAR_REASON", "HP_SUM_BY_QUADRATURE",
                     "HP_SUM_NFEV", "HP_SUM_NACCEPTED"):
            rows[:, int(getattr(lib, name))] = 0
        return rows

    def _build_templates(self, plan: SweepPlan, spec: RideSpec,
                         column: dict[str, np.ndarray], v0_base: float) -> np.ndarray:
        """One native ride per distinct (ramp parameters, g, snow, mass if it drags): sets
        ``templates`` and ``ramps``, returns each ride's template index."""
        from halfpipe_cli.forward.ride import ExactModel, NativeRide
        from halfpipe_cli.model.ramps import ramp_from_section

        names = plan.rides.names
        ramp_names = [nm for nm in names if nm in RAMP_PARAMETERS]
        snow_names = [nm for nm in names if nm in SNOW_PARAMETERS]
        # The drag per mass c = rho C_dA/(2m) depends on the mass: then it is a template's.
        drags = ("drag_area" in names and np.any(column["drag_area"] != 0)) or (
            "drag_area" not in names and spec.drag_area != 0)
        template_names = (ramp_names + (["g"] if "g" in names else []) + snow_names
                          + (["mass"] if "mass" in names and drags else []))
        # Templates: one per distinct (ramp parameters, g).
        keys = (np.column_stack([column[nm] for nm in template_names]) if template_names
                else np.zeros((len(plan.rides.values), 0)))
        unique, index = _unique_rows(keys)
        self.templates = []
        self.ramps = []
        for row in unique:
            overrides = dict(zip(template_names, row.tolist()))
            ramp_section = spec.scenario.section("ramp")
            ramp_section.update({k: overrides[k] for k in ramp_names})
            ramp = ramp_from_section(ramp_section, f"{plan.source}: [ramp]")
            snow = dataclasses.replace(spec.snow(), **{k: overrides[k] for k in snow_names})
            if plan.model == "paper" and not snow.is_frictionless:
                raise InputError("the paper model has no friction, drag, incline or speed "
                                 "along the pipe: sweep them with the exact model",
                                 parameter="model")
            model = (spec.paper_model(ramp, how="[model].origin") if plan.model == "paper"
                     else ExactModel(snow))
            self.ramps.append(ramp)
            self.templates.append(NativeRide(ramp, spec.pumping, model,
                                             g=overrides.get("g", spec.g),
                                             mass=overrides.get("mass", spec.mass),
                                             v0=v0_base if math.isfinite(v0_base) else 1.0))
        return np.asarray(index).reshape(-1)

    def _input_errors(self, plan: SweepPlan, pumping: Pumping,
                      pump_names: list[str]) -> dict[int, str]:
        """0 < h < 1/kappa (and the paper model's origin), once per distinct (ramp,
        pumping parameters): a message per ride that breaks it."""
        pump_rows = self.pump if self.pump is not None else np.zeros((len(self.index), 0))
        combos, inverse = _unique_rows(np.column_stack([self.index, pump_rows]))
        messages = self._law_problems(plan, pumping, pump_names, combos)
        broken = np.array([m is not None for m in messages], dtype=bool)
        rides = np.flatnonzero(broken[np.asarray(inverse).reshape(-1)])
        return {int(i): messages[inverse[i]] for i in rides}

    def _law_problems(self, plan: SweepPlan, pumping: Pumping, pump_names: list[str],
                      combos: np.ndarray) -> list[str | None]:
        """Per distinct (template, pumping parameters) row of ``combos``: what is wrong
        with that law on that ramp, or None. The pumping bounds of the swept (smooth,
        named) laws of one ramp are checked together (``smooth_laws_pass``); a law that
        fails them gets :func:`check_pumping`'s message."""
        from halfpipe_cli.forward.ride import PaperModel
        from halfpipe_cli.forward.simulation import (
            check_pumping,
            origin_at_the_start,
            smooth_laws_pass,
        )

        messages: list[str | None] = [None] * len(combos)
        laws: list[Pumping | None] = []
        for k, combo in enumerate(combos):
            law = pumping
            if self.pump is not None:
                try:
                    law = Pumping.named(pumping.strategy.value,
                                        dict(zip(pump_names, combo[1:].tolist())))
                except InputError as exc:
                    law, messages[k] = None, exc.message
            laws.append(law)
        templates = combos[:, 0].astype(int)
        for t in np.unique(templates).tolist():
            ramp, model = self.ramps[t], self.templates[t].model
            members = [k for k in np.flatnonzero(templates == t).tolist()
                       if laws[k] is not None]
            smooth = [k for k in members if laws[k].smooth]
            passed = dict(zip(smooth, smooth_laws_pass(ramp, [laws[k] for k in smooth])
                              .tolist())) if len(smooth) > 1 else {}
            for k in members:
                try:
                    if not passed.get(k, False):
                        check_pumping(ramp, laws[k], plan.contact)
                    if isinstance(model, PaperModel):
                        messages[k] = origin_at_the_start(ramp, laws[k], model.origin)
                except InputError as exc:
                    messages[k] = exc.message
        return messages

    def run(self, first: int, count: int) -> np.ndarray:
        """Raw summary rows of positions ``first .. first+count-1`` of the riding order."""
        return self.batch.run_raw(self.struct, first, count)


def _unique_rows(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The distinct rows of a 2-D array in lexicographic order (the first column first)
    and each row's index among them: ``np.unique(rows, axis=0, return_inverse=True)``
    by a lexsort of the columns (much faster on many rows)."""
    if rows.shape[1] == 0:
        return rows[:1], np.zeros(len(rows), dtype=np.int64)
    order = np.lexsort(rows.T[::-1])
    ordered = rows[order]
    new = np.concatenate([[True], np.any(ordered[1:] != ordered[:-1], axis=1)])
    inverse = np.empty(len(rows), dtype=np.int64)
    inverse[order] = np.cumsum(new) - 1
    return ordered[new], inverse


def _riding_order(index: np.ndarray, pump: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """The permutation that puts rides of one template and pumping parameters next to
    each other (stable: input order within a group), and where each group starts in it."""
    keys = [index] if pump is None else [*pump.T[::-1], index]
    order = np.lexsort(keys)
    combos = np.column_stack([index[order], *(() if pump is None else pump[order].T)])
    changes = np.flatnonzero(np.any(combos[1:] != combos[:-1], axis=1)) + 1
    return order, np.concatenate([[0], changes]).astype(np.int64)


def _group_chunks(starts: np.ndarray, n: int, size: int = CHUNK) -> list[tuple[int, int]]:
    """Chunks ``(first, count)`` of the riding order of about ``size`` rides that end
    where a group of rides sharing a template and law ends, if one ends within ``size``
    rides of the cut (so at most ``2 size`` rides a chunk; a longer group is cut); they
    depend on the plan only, never on the workers."""
    targets = np.arange(size, n, size)
    nearest = starts[np.minimum(np.searchsorted(starts, targets), len(starts) - 1)]
    cuts = np.where((nearest >= targets) & (nearest < targets + size), nearest, targets)
    edges = np.unique(np.concatenate([[0], cuts, [n]]))
    return [(int(a), int(b - a)) for a, b in zip(edges[:-1], edges[1:]) if b > a]


def _require_quadrature(batch: RideBatch, index: np.ndarray) -> None:
    """``ride_method='quadrature'``: every ride must qualify (see the module docstring)."""
    refused = int(np.count_nonzero(~batch.qualifies()[index]))
    if refused:
        raise InputError(f"ride_method='quadrature': {refused} of the {len(index)} rides "
                         "cannot be ridden by quadrature (the paper model, an incline or speed "
                         "along the pipe need the time-domain ride); use ride_method='auto' "
                         "or ride_method='time'", mentions=("ride_method",))


_CACHE: dict[str, _Prepared] = {}
_CACHE_LOCK = threading.Lock()


def _prepared(plan: SweepPlan) -> _Prepared:
    with _CACHE_LOCK:
        found = _CACHE.get(plan.key)
        if found is None:
            if len(_CACHE) > 4:
                _CACHE.clear()
            found = _CACHE[plan.key] = _Prepared(plan)
        return found


def run_chunk(plan: SweepPlan, first: int, count: int) -> np.ndarray:
    """Ride positions ``first .. first+count-1`` of a plan's riding order (rides sorted by
    template and law; input rows ``_prepared(plan).order[first:first+count]``): raw
    summary rows (any process)."""
    return _prepared(plan).run(first, count)


_WORKER_PLAN: SweepPlan | None = None


def _worker_init(plan: SweepPlan) -> None:
    global _WORKER_PLAN
    _WORKER_PLAN = plan
    # Ctrl-C reaches the whole process group; the parent alone handles it (it ends the
    # workers), so a worker never dies with a traceback of its own.
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _worker_chunk(first: int, count: int) -> tuple[int, np.ndarray]:
    assert _WORKER_PLAN is not None
    return first, run_chunk(_WORKER_PLAN, first, count)


def chunks(n: int, size: int = CHUNK) -> list[tuple[int, int]]:
    """The fixed chunks ``(first, count)`` of n rides."""
    return [(start, min(size, n - start)) for start in range(0, n, size)]


# --- results --------------------------------------------------------------------------


def outcomes_line(outcomes: Sequence[str]) -> str:
    """``outcomes: lip 6392, stalled 705, ...``: how many rows ended each way, by name."""
    counts = collections.Counter(outcomes)
    return "outcomes: " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items()))


class SweepResult:
    """The table of a sweep: input columns, then :data:`RESULT_COLUMNS`, one row per ride.

    Held as columns (the inputs and the rides' :class:`~halfpipe_cli.forward.batch.SummaryTable`);
    a column as Python values, and ``rows``, are made when first asked for.
    """

    def __init__(self, parameters: tuple[str, ...], columns: tuple[str, ...],
                 inputs: np.ndarray, summaries: SummaryTable, errors: Mapping[int, str],
                 settings: dict[str, Any]) -> None:
        self.parameters, self.columns, self.settings = parameters, columns, settings
        self._inputs, self._summaries = inputs, summaries
        #: Rides without a result of their own (input errors): row index -> message.
        self._errors = {i: e for i, e in errors.items() if e}
        self._cells: dict[str, list[Any]] = {}

    def __len__(self) -> int:
        return len(self._inputs)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, SweepResult):
            return NotImplemented
        return (self.parameters, self.columns, self.settings, self.rows) == (
            other.parameters, other.columns, other.settings, other.rows)

    __hash__ = None  # type: ignore[assignment]

    @functools.cached_property
    def rows(self) -> tuple[tuple[Any, ...], ...]:
        """The rows as tuples, in :attr:`columns` order."""
        return tuple(zip(*(self.column(name) for name in self.columns)))

    def records(self) -> list[dict[str, Any]]:
        """The rows as dicts."""
        return [dict(zip(self.columns, row)) for row in self.rows]

    def column(self, name: str) -> list[Any]:
        """One column as Python values (None for missing numbers), row by row."""
        found = self._cells.get(name)
        if found is None:
            found = self._cells[name] = self._column(name)
        return list(found)

    def _column(self, name: str) -> list[Any]:
        if name not in self.columns:
            raise ValueError(f"{name!r} is not a column of this sweep")
        if name in self.parameters:
            return self._inputs[:, self.parameters.index(name)].tolist()
        values = (list(self._summaries.error) if name == "error"
                  else self._summaries.column(name))
        blank = {"error": None, "outcome": Outcome.INPUT_ERROR.value}.get(name)
        for i, error in self._errors.items():
            values[i] = error if name == "error" else blank
        return values

    def to_dict(self) -> dict[str, Any]:
        """The JSON of ``halfpipe sweep --json``."""
        return {"parameters": list(self.parameters), "columns": list(self.columns),
                "count": len(self), "settings": self.settings, "rows": self.records()}

    def write_csv(self, target: str | Path) -> None:
        """The table as CSV (``-`` for stdout; files atomically)."""
        from halfpipe_cli.report.io import write_rows_csv

        write_rows_csv(target, self.columns, self.rows)

    def table(self) -> str:
        """A short summary for the terminal."""
        speeds = [v for v in self.column("exit_speed") if v is not None]
        lines = [f"{len(self)} rides over {', '.join(self.parameters)} "
                 f"({self.settings['workers']})",
                 outcomes_line(self.column("outcome"))]
        if speeds:
            lines.append(f"exit speed: {min(speeds):.6g} .. {max(speeds):.6g} m/s")
        lines += self._air_lines()
        errors = sum(1 for v in self.column("error") if v)
        if errors:
            lines.append(f"{errors} rides without a result (input errors or faults; see the "
                         "error column)")
        return "\n".join(lines)


    def _air_lines(self) -> list[str]:
        """The air heights of the rides that reached the lip, and where the others were
        thrown off (their air heights are apexes above the lip from the take-off)."""
        rows = list(zip(self.column("outcome"), self.column("air_height"),
                        self.column("left_s")))
        at_lip = [air for outcome, air, _ in rows if outcome == Outcome.LIP and air is not None]
        thrown = [s for outcome, _, s in rows if outcome == Outcome.LEFT and s is not None]
        lines = []
        if at_lip:
            lines.append(f"air height at the lip: {min(at_lip):.6g} .. {max(at_lip):.6g} m")
        if thrown:
            lines.append(f"thrown off at s = {min(thrown):.4g} .. {max(thrown):.4g} m: "
                         f"{len(thrown)} rides (their air_height is the CoM's apex above the "
                         "lip's height after leaving the ramp)")
        return lines


def _result(plan: SweepPlan, raw: np.ndarray, how: str) -> SweepResult:
    prepared = _prepared(plan)
    table = prepared.batch.table(raw, prepared.index, prepared.v0, prepared.mass)
    settings = {"source": plan.source, "grid_or_list": plan.rides.source, "model": plan.model,
                "contact": plan.contact, "integrator": "native", "method": "DOP853",
                "rtol": plan.tolerances[0], "atol": plan.tolerances[1], "t_max": plan.t_max,
                "workers": how, "ride_method": plan.ride_method,
                "rides_by_quadrature": int(np.count_nonzero(table.by_quadrature))}
    return SweepResult(plan.rides.names, (*plan.rides.names, *RESULT_COLUMNS),
                       plan.rides.values, table, prepared.errors, settings)


# --- running --------------------------------------------------------------------------


def default_workers() -> int:
    """All the cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def execute(plan: SweepPlan, *, workers: int | None = None, scheduler: Any = None,
            progress: Callable[[int, int], None] | None = None) -> SweepResult:
    """Ride every chunk of a plan (in-process, a process pool or Dask); rows in order."""
    n = len(plan.rides)
    prepared = _prepared(plan)
    parts = prepared.parts
    ridden = np.empty((len(prepared.order), prepared.batch.ncols))  # in the riding order

    def done(first: int, rows: np.ndarray) -> None:
        ridden[first:first + len(rows)] = rows
        if progress is not None:
            progress(len(rows), n)

    if scheduler is None:
        workers = default_workers() if workers is None else workers
        workers = validate_value("workers", SCHEMA["sweep"]["workers"], workers, "workers")
    if progress is not None:
        progress(0, n)
        if prepared.errors:
            progress(len(prepared.errors), n)  # their rows are their messages: done

    if scheduler is not None:
        how = _run_dask(plan, parts, scheduler, done)
    else:
        workers = min(workers, max(1, len(parts)))
        if workers == 1:
            for first, count in parts:
                done(first, run_chunk(plan, first, count))
            how = "1 process"
        else:
            _run_pool(plan, parts, workers, done)
            how = f"{workers} processes"
    out = np.empty((n, prepared.batch.ncols))
    out[prepared.order] = ridden  # back in input order
    out[list(prepared.errors)] = prepared.unridden_rows()
    return _result(plan, out, how)


def _run_pool(plan: SweepPlan, parts: list[tuple[int, int]], workers: int, done) -> None:
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    methods = multiprocessing.get_all_start_methods()
    # fork: the workers inherit the built native structs (see _prepared); else spawn.
    context = multiprocessing.get_context("fork" if "fork" in methods else "spawn")
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=context,
                               initializer=_worker_init, initargs=(plan,))
    try:
        futures = [pool.submit(_worker_chunk, first, count) for first, count in parts]
        for future in as_completed(futures):
            first, rows = future.result()
            done(first, rows)
    except BaseException:
        # Ctrl-C or a failure: the chunks still queued or running are of no use; end the
        # workers now instead of waiting for them (a chunk is one C call of many rides).
        _end_workers(pool)
        raise
    pool.shutdown(wait=True)


def _end_workers(pool: Any) -> None:
    """Cancel what a process pool has queued and terminate its worker processes."""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        with contextlib.suppress(OSError, ValueError):
            process.terminate()  # SIGTERM: also ends a worker inside a C call
    for process in processes:
        with contextlib.suppress(OSError, ValueError, AssertionError):
            process.join(timeout=5)


def _run_dask(plan: SweepPlan, parts: list[tuple[int, int]], scheduler: Any, done) -> str:
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise InputError("needs dask.distributed: pip install 'halfpipe[dask]'",
                         parameter="scheduler") from None
    own = not isinstance(scheduler, Client)
    if own:
        try:
            # Dask's connect timeout (config distributed.comm.timeouts.connect, 30 s by
            # default; DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT=5s to shorten it).
            client = Client(str(scheduler))
        except (OSError, TimeoutError, ValueError) as exc:
            raise InputError(f"cannot connect to the Dask scheduler at {scheduler} ({exc})",
                             parameter="scheduler") from None
    else:
        client = scheduler
    try:
        [shared] = client.scatter([plan], broadcast=True, hash=False)
        futures = [client.submit(run_chunk, shared, first, count, pure=False,
                                 key=f"halfpipe-sweep-{plan.key[:12]}-{first}")
                   for first, count in parts]
        starts = {future.key: first for future, (first, _) in zip(futures, parts)}
        for future in as_completed(futures):
            done(starts[future.key], future.result())
        address = client.scheduler.address if client.scheduler else str(scheduler)
    finally:
        if own:
            client.close()
    return f"dask at {address}"


def sweep(spec: RideSpec | None = None, *, preset: str | None = None,
          scenario: str | Path | None = None,
          grid_axes: Sequence[str] | Mapping[str, Any] | None = None,
          rides: str | Path | Rides | None = None, model: str | None = None,
          contact: str | None = None, rtol: float | None = None, atol: float | None = None,
          t_max: float | None = None, pump: str | None = None,
          pump_params: Mapping[str, float] | Sequence[str] | None = None,
          friction: float | None = None, drag_area: float | None = None,
          air_density: float | None = None, incline: float | None = None,
          axial_speed: float | None = None, ride_method: str | None = None,
          workers: int | None = None, scheduler: Any = None,
          progress: Callable[[int, int], None] | None = None) -> SweepResult:
    """Ride a grid or a list of rides, like ``halfpipe sweep``.

    Parameters
    ----------
    spec
        A :class:`~halfpipe_cli.config.resolve.RideSpec` whose scenario is the base (instead
        of ``preset``/``scenario``).
    preset, scenario
        The base scenario (default: the ``default`` preset); its ``[sweep]`` section
        may give ``grid`` or ``rides`` (and ``workers``).
    grid_axes
        ``["radius=3:5:11", "v0=8,9"]`` or ``{"radius": "3:5:11", "v0": [8, 9]}``.
    rides
        A CSV or TOML file of rides, or a :class:`Rides`.
    model, contact, rtol, atol, t_max
        Override the scenario (one model: ``exact`` or ``paper``; always the native DOP853).
    pump, pump_params
        A named pumping strategy (``none|paper|stand-up``) and its parameters
        (``{"h1": 0.6}`` or ``["h1=0.6"]``), as :func:`~halfpipe_cli.forward.simulation.simulate`
        takes them; a grid may then sweep that strategy's parameters.
    friction, drag_area, air_density, incline, axial_speed
        Real snow for every ride (as :func:`~halfpipe_cli.forward.simulation.simulate`); each is
        also a grid axis.
    ride_method
        ``auto`` (default: the scenario's ``[sweep].ride_method``, else auto),
        ``quadrature`` or ``time`` (module docstring).
    workers
        Processes (default: the scenario's ``[sweep].workers``, else all cores).
    scheduler
        A Dask scheduler address or ``distributed.Client``: run the chunks there.
    progress
        ``progress(finished, total)``: called with the rides of each finished chunk.

    Returns
    -------
    SweepResult
        One row per ride, in input order, whatever ran it.
    """
    base = _sweep_base(spec, preset, scenario, pump, pump_params,
                       {"friction": friction, "drag_area": drag_area,
                        "air_density": air_density, "incline": incline,
                        "axial_speed": axial_speed})
    settings = base.section("sweep")
    table = _sweep_rides(base, settings, grid_axes, rides)
    if workers is None:
        workers = settings.get("workers")
    plan = make_plan(base, table, model=model, contact=contact, rtol=rtol, atol=atol,
                     t_max=t_max, ride_method=ride_method)
    return execute(plan, workers=workers, scheduler=scheduler, progress=progress)


def _sweep_base(spec: RideSpec | None, preset: str | None, scenario: str | Path | None,
                pump: str | None, pump_params: Mapping[str, float] | Sequence[str] | None,
                snow: Mapping[str, float | None]) -> Scenario:
    """The sweep's base scenario: the ride specification's or the preset/file's, with the
    pumping strategy and real-snow overrides merged in."""
    if spec is not None and (preset is not None or scenario is not None):
        raise InputError("give either a ride specification or preset/scenario, not both",
                         mentions=("preset", "scenario"))
    base = spec.scenario if spec is not None else resolve(preset, scenario)
    if pump is not None or pump_params or any(v is not None for v in snow.values()):
        from halfpipe_cli.config.resolve import merge

        base = merge(base, {"pump": pump, "pump_params": pump_params, **snow})
    return base


def _sweep_rides(base: Scenario, settings: Mapping[str, Any],
                 grid_axes: Sequence[str] | Mapping[str, Any] | None,
                 rides: str | Path | Rides | None) -> Rides:
    """The rides to sweep: a grid or a list of rides, given or from ``[sweep]``."""
    if grid_axes is None and rides is None:
        grid_axes = settings.get("grid")
        rides = settings.get("rides")
        if grid_axes is None and rides is None:
            raise InputError("nothing to sweep: give grid_axes NAME=START:STOP:COUNT or rides "
                             "FILE (or [sweep].grid or [sweep].rides in the scenario)",
                             mentions=("grid_axes", "rides"))
        if grid_axes is not None and rides is not None:
            raise InputError(f"{base.source}: [sweep] gives both grid and rides; choose one")
    if grid_axes is not None and rides is not None:
        raise InputError("give either grid_axes or rides, not both",
                         mentions=("grid_axes", "rides"))
    if rides is not None:
        what = (f"{base.source}: [sweep].rides" if rides is settings.get("rides")
                else None)
        return rides if isinstance(rides, Rides) else read_rides(rides, what)
    if isinstance(grid_axes, Mapping):
        where = f"{base.source}: [sweep].grid" if grid_axes is settings.get("grid") else "grid"
        return grid([(check_parameter(str(k), where),
                      axis_values(str(k), v, f"{where}.{k}")) for k, v in grid_axes.items()],
                    where)
    if isinstance(grid_axes, str):
        grid_axes = [grid_axes]
    if not grid_axes:
        raise InputError("no axes", parameter="grid_axes")
    return grid([parse_axis(a) for a in grid_axes])

__all__ = ["CHUNK", "PARAMETER_SECTIONS", "RESULT_COLUMNS", "RIDE_METHODS", "Rides", "SweepPlan",
           "SweepResult", "execute", "grid", "make_plan", "read_rides", "run_chunk", "sweep"]
