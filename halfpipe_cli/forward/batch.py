"""Rides prepared once and run many times: one C call per batch (``hp_ride_batch_run``).

:class:`RideProblem` is one ride (ramp, pumping law, model, tolerances) set up in C once;
:meth:`RideProblem.run` rides it again in a single C call and returns a small
:class:`RideSummary` (no trajectory, no warnings), and :meth:`RideProblem.run_many`
rides it for many start speeds and pumping parameters in one call. :class:`RideBatch`
is the general form behind both and behind ``halfpipe sweep``: several templates
(e.g. one per ramp radius) and, per ride, a template index, a start speed and the
pumping parameters.

The summaries are the same numbers as :func:`halfpipe_cli.forward.simulation.ride` with the
native integrator (the same C driver, bit for bit): exit state, air height, peak normal
load (located on the dense output), pumping work, energy drift and the loss of contact.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

import halfpipe_cli.defaults as defaults
from halfpipe_cli.errors import InputError, SolverError
from halfpipe_cli.forward.ride import (
    Contact,
    Model,
    NativeIntegrator,
    NativeRide,
    Outcome,
    fault_text,
    native_options,
)
from halfpipe_cli.forward.summary import (
    _energy_drift,
    _flight_closed,
    closed_flight_time,
    end_numbers,
)
from halfpipe_cli.model.pumping import Pumping
from halfpipe_cli.model.ramps import Ramp

#: Columns of a summary table (and of ``halfpipe sweep`` after its inputs).
SUMMARY_COLUMNS = ("outcome", "reached_lip", "time_to_lip", "exit_speed", "vertical_speed",
                   "air_height", "max_normal_load_g", "left_ramp", "left_time", "left_s",
                   "pumping_work", "energy_drift", "nfev", "nsteps", "axial_speed",
                   "air_time", "landing_speed", "distance_along_pipe", "friction_work",
                   "drag_work")
#: The ``HP_SUM_*`` columns a summary is made from.
_RAW = ("STATUS", "T_END", "WORK", "COM_Y", "COM_VX", "COM_VY", "ENERGY", "ENERGY_START",
        "LEFT", "T_LEFT", "S_LEFT", "PEAK", "NFEV", "NACCEPTED", "DZ_END", "WORK_FRICTION",
        "WORK_DRAG", "APEX", "AIR_TIME", "LANDING_SPEED", "AIR_DISTANCE", "BY_QUADRATURE")


def fault_message(row: Sequence[float], lib, ffi) -> str:
    """What went wrong in a faulted ride, from its summary row (``HP_SUM_*`` columns)."""
    outcome = Outcome.from_status(int(row[int(lib.HP_SUM_STATUS)]))
    code = int(row[int(lib.HP_SUM_ODE_STATUS)])
    what = fault_text(outcome, int(row[int(lib.HP_SUM_SINGULAR_REASON)]),
                      ffi.string(lib.hp_ode_status_message(code)).decode())
    return f"{what}; last good time t = {row[int(lib.HP_SUM_T_END)]:.6g} s"


def _summary_columns(lib) -> dict[str, int]:
    """The ``HP_SUM_*`` column of each name of :data:`_RAW` (read once per module)."""
    found = _COLUMNS.get(id(lib))
    if found is None or found[0] is not lib:
        found = _COLUMNS[id(lib)] = (lib, {name: int(getattr(lib, f"HP_SUM_{name}"))
                                           for name in _RAW})
    return found[1]


_COLUMNS: dict[int, tuple[Any, dict[str, int]]] = {}


@dataclass(frozen=True)
class RideSummary:
    """One ride's results, without the trajectory (see :data:`SUMMARY_COLUMNS`).

    ``outcome`` is an :class:`~halfpipe_cli.forward.ride.Outcome` (a string enumeration: it
    equals its value, ``"lip"``); ``air_height`` the CoM's apex above the lip's height
    (negative below it; None at the time limit); ``left_s`` where a thrown-off rider
    left the ramp (feet arc length, m).
    """

    outcome: Outcome
    reached_lip: bool
    time_to_lip: float | None
    exit_speed: float
    vertical_speed: float
    air_height: float | None
    max_normal_load_g: float
    left_ramp: bool
    left_time: float | None
    left_s: float | None
    pumping_work: float
    energy_drift: float
    nfev: int
    nsteps: int
    #: Real snow (physics.md §5): the exit's speed along the pipe (m/s), the flight from
    #: the lip (s, m/s, m; None without one) and the work of friction and drag (J).
    axial_speed: float | None = 0.0
    air_time: float | None = None
    landing_speed: float | None = None
    distance_along_pipe: float | None = None
    friction_work: float | None = 0.0
    drag_work: float | None = 0.0

    @property
    def thrown_off(self) -> bool:
        """True if the rider left the ramp before the lip."""
        return self.outcome is Outcome.LEFT

    def to_dict(self) -> dict[str, Any]:
        out = {name: getattr(self, name) for name in SUMMARY_COLUMNS}
        out["outcome"] = self.outcome.value
        return out


class SummaryTable:
    """The summaries of many rides as columns (numpy arrays), rows in ride order.

    ``raw`` holds the ``HP_SUM_*`` rows; ``mass``, ``g``, ``v0`` and ``lip_height`` (the
    feet's height at the lip, m) are per ride, and so are the real-snow ``incline`` (rad)
    and ``axial_speed_start`` (m/s), if any.
    """

    def __init__(self, raw: np.ndarray, lib, ffi, *, mass: np.ndarray, g: np.ndarray,
                 v0: np.ndarray, lip_height: np.ndarray, incline: np.ndarray | None = None,
                 axial_speed_start: np.ndarray | None = None) -> None:
        self.raw = raw
        c = _summary_columns(lib)
        status = raw[:, c["STATUS"]].astype(int)
        self.status = status
        found = {s: Outcome.from_status(s) for s in np.unique(status).tolist()}
        self.outcome = [found[s] for s in status.tolist()]
        fault = status < 0
        #: What went wrong, for each faulted ride ("" for the others).
        self.error = ([fault_message(row, lib, ffi) if bad else ""
                       for row, bad in zip(raw, fault)] if fault.any() else [""] * len(raw))
        self.reached_lip = status == 1
        self.time_to_lip = np.where(self.reached_lip, raw[:, c["T_END"]], np.nan)
        numbers = end_numbers(
            self.outcome, com_y=raw[:, c["COM_Y"]], com_vx=raw[:, c["COM_VX"]],
            com_vy=raw[:, c["COM_VY"]], work_per_mass=raw[:, c["WORK"]],
            energy_end=raw[:, c["ENERGY"]], energy_start=raw[:, c["ENERGY_START"]],
            peak_per_mass=raw[:, c["PEAK"]], mass=mass, g=g, v0=v0, lip_height=lip_height,
            losses_per_mass=raw[:, c["WORK_FRICTION"]] + raw[:, c["WORK_DRAG"]],
            incline=incline, flight_apex=np.where(self.reached_lip, raw[:, c["APEX"]], np.nan),
            axial_speed_start=axial_speed_start)
        for name, values in numbers.items():
            setattr(self, name, values)
        self.friction_work = np.asarray(mass, float) * raw[:, c["WORK_FRICTION"]]
        self.drag_work = np.asarray(mass, float) * raw[:, c["WORK_DRAG"]]
        self._snow(raw, c, g, incline, fault)
        self.left_ramp = raw[:, c["LEFT"]] == 1
        self.left_time = np.where(self.left_ramp, raw[:, c["T_LEFT"]], np.nan)
        self.left_s = np.where(self.left_ramp, raw[:, c["S_LEFT"]], np.nan)
        self.nfev = raw[:, c["NFEV"]].astype(np.int64)
        self.nsteps = raw[:, c["NACCEPTED"]].astype(np.int64)
        #: Which rides were ridden by quadrature along the ramp (the others in time).
        self.by_quadrature = raw[:, c["BY_QUADRATURE"]] == 1

    def _snow(self, raw: np.ndarray, c: dict[str, int], g: np.ndarray,
              incline: np.ndarray | None, fault: np.ndarray) -> None:
        """The real-snow columns: the flight from the lip, integrated with drag
        (``hp_ride_flight``) or, frictionless, its closed form (time 2 v_y/(g cos β), no
        distance); the exit's speed along the pipe; the work of friction and drag (J)."""
        integrated = self.reached_lip & np.isfinite(raw[:, c["APEX"]])
        closed = self.reached_lip & ~integrated
        self.air_time = np.full(len(raw), np.nan)
        self.landing_speed = np.full(len(raw), np.nan)
        self.distance_along_pipe = np.full(len(raw), np.nan)
        self.air_time[closed] = closed_flight_time(self.vertical_speed, g, incline)[closed]
        self.landing_speed[closed] = self.exit_speed[closed]
        self.distance_along_pipe[closed] = 0.0
        for name, key in (("air_time", "AIR_TIME"), ("landing_speed", "LANDING_SPEED"),
                          ("distance_along_pipe", "AIR_DISTANCE")):
            getattr(self, name)[integrated] = raw[integrated, c[key]]
        self.axial_speed = raw[:, c["DZ_END"]].copy()
        for name in ("axial_speed", "air_time", "landing_speed", "distance_along_pipe",
                     "friction_work", "drag_work"):
            getattr(self, name)[fault] = np.nan

    def __len__(self) -> int:
        return len(self.raw)

    def column(self, name: str) -> list[Any]:
        """One column as Python values (None for missing numbers; outcomes as strings)."""
        values = getattr(self, name)
        if name == "outcome":
            return [o.value for o in values]
        if isinstance(values, list):
            return list(values)
        if values.dtype == bool:
            return [bool(v) for v in values]
        if values.dtype.kind in "iu":
            return [int(v) for v in values]
        cells = values.astype(object)   # Python floats, the same numbers
        cells[np.isnan(values)] = None
        return cells.tolist()

    def value(self, name: str, i: int) -> Any:
        """Row ``i`` of one column as :meth:`column` gives it (outcomes as strings)."""
        values = getattr(self, name)
        if name == "outcome":
            return values[i].value
        if isinstance(values, list):
            return values[i]
        if values.dtype == bool:
            return bool(values[i])
        if values.dtype.kind in "iu":
            return int(values[i])
        number = values[i].item()
        return None if math.isnan(number) else number

    def summary(self, i: int) -> RideSummary:
        return RideSummary(**{name: self.value(name, i) if name != "outcome"
                              else self.outcome[i] for name in SUMMARY_COLUMNS})


def row_summary(row: Sequence[float], c: Mapping[str, int], *, mass: float, g: float,
                v0: float, lip_height: float, incline: float,
                axial_speed_start: float) -> RideSummary:
    """The summary of one ride that did not fault, from its ``HP_SUM_*`` row: the numbers
    of :class:`SummaryTable` (and :func:`~halfpipe_cli.forward.summary.end_numbers`) in
    the same operations on floats, bit for bit (tested), for a single ride, where a table's
    NumPy calls cost as much as the ride."""
    outcome = Outcome.from_status(int(row[c["STATUS"]]))
    reached, stalled = outcome is Outcome.LIP, outcome is Outcome.STALLED
    vx = 0.0 if stalled else row[c["COM_VX"]]
    vy = 0.0 if stalled else row[c["COM_VY"]]
    losses = row[c["WORK_FRICTION"]] + row[c["WORK_DRAG"]]
    work = row[c["WORK"]]
    exit_speed = math.hypot(vx, vy)
    # The emitted drag-free flight and energy drift, at one point (the table calls their
    # batch forms: the same operations).
    air_height: float | None
    air_height, closed_air_time = _flight_closed()(
        [row[c["COM_Y"]], vy, lip_height, g, incline]).tolist()
    drift = _energy_drift()([row[c["ENERGY"]], row[c["ENERGY_START"]], work, losses, v0,
                             axial_speed_start]).tolist()[0]
    apex = row[c["APEX"]] if reached else math.nan
    integrated = reached and math.isfinite(apex)
    if integrated:
        air_height = row[c["COM_Y"]] - lip_height + apex
    if outcome is Outcome.TIME_LIMIT:
        air_height = None
    flight: tuple[float | None, float | None, float | None] = (None, None, None)
    if integrated:
        flight = (row[c["AIR_TIME"]], row[c["LANDING_SPEED"]], row[c["AIR_DISTANCE"]])
    elif reached:
        flight = (closed_air_time, exit_speed, 0.0)
    left = row[c["LEFT"]] == 1
    numbers = (row[c["T_END"]] if reached else None, exit_speed, vy, air_height,
               row[c["PEAK"]] / g, row[c["T_LEFT"]] if left else None,
               row[c["S_LEFT"]] if left else None, mass * work, drift, row[c["DZ_END"]],
               *flight, mass * row[c["WORK_FRICTION"]], mass * row[c["WORK_DRAG"]])
    (time_to_lip, exit_speed, vy, air_height, load, left_time, left_s, pumping, drift, axial,
     air_time, landing, distance, friction, drag) = (
        None if v is None or math.isnan(v) else v for v in numbers)
    return RideSummary(
        outcome=outcome, reached_lip=reached, time_to_lip=time_to_lip, exit_speed=exit_speed,
        vertical_speed=vy, air_height=air_height, max_normal_load_g=load, left_ramp=left,
        left_time=left_time, left_s=left_s, pumping_work=pumping, energy_drift=drift,
        nfev=int(row[c["NFEV"]]), nsteps=int(row[c["NACCEPTED"]]), axial_speed=axial,
        air_time=air_time, landing_speed=landing, distance_along_pipe=distance,
        friction_work=friction, drag_work=drag)


class RideBatch:
    """Rides of several templates in one C call (``hp_ride_batch_run``).

    Parameters
    ----------
    templates
        The :class:`~halfpipe_cli.forward.ride.NativeRide` structs rides are made from (a ramp,
        a pumping law, a model and the constants each).
    integrator
        Tolerances and step limits (:class:`~halfpipe_cli.forward.ride.NativeIntegrator`).
    contact, t_max
        As for :func:`halfpipe_cli.forward.simulation.ride`.
    peak
        Locate the peak normal load (costs a few dense outputs per ride); without it
        ``max_normal_load_g`` is NaN.
    by_quadrature
        Ride by quadrature along the ramp (``hp_quad_batch_run``, docs/performance.md)
        every ride that qualifies (:meth:`qualifies`), the others in time as without it;
        the tolerances are the integrator's.
    """

    def __init__(self, templates: Sequence[NativeRide], *,
                 integrator: NativeIntegrator | None = None,
                 contact: Contact | str = Contact.UNILATERAL, t_max: float = defaults.T_MAX,
                 peak: bool = True, by_quadrature: bool = False) -> None:
        if not templates:
            raise InputError("a ride batch needs at least one template")
        integrator = integrator or NativeIntegrator()
        if not isinstance(integrator, NativeIntegrator):
            raise InputError("ride batches run the native integrator only")
        self.templates = list(templates)
        limit = int(self.templates[0].lib.HP_RIDE_MAX_SEGMENTS)
        for template in self.templates:
            if template.nsegments > limit:
                raise InputError(f"the native integrator handles ramps of at most {limit} "
                                 f"segments; one has {template.nsegments}")
        self.ffi, self.lib = self.templates[0].ffi, self.templates[0].lib
        self.ncols = int(self.lib.HP_SUMMARY_NCOLS)
        #: The feet's height at each template's lip (m), where air heights are measured.
        self.lip_heights = np.array([float(t.ramp.lip().y[0]) for t in self.templates])
        self._structs = self.ffi.new("hp_ride[]", len(self.templates))
        for i, template in enumerate(self.templates):
            self._structs[i] = template.struct[0]
        self._opt = native_options(self.ffi, integrator, t_max, Contact(contact), peak)
        self.integrator, self.contact, self.t_max = integrator, Contact(contact), float(t_max)
        self.by_quadrature = bool(by_quadrature)
        self._batch_run = (self.lib.hp_quad_batch_run if self.by_quadrature
                           else self.lib.hp_ride_batch_run)

    def qualifies(self) -> np.ndarray:
        """Per template, whether its rides can be ridden by quadrature: the exact model
        with no speed along the pipe and no incline (``hp_quad_qualifies``)."""
        return np.array([bool(self.lib.hp_quad_qualifies(self._structs + i))
                         for i in range(len(self.templates))])

    def prepare(self, template_index: Sequence[int] | np.ndarray | None = None,
                v0: Sequence[float] | np.ndarray | None = None,
                pump_parameters: np.ndarray | None = None, count: int | None = None):
        """The ``hp_ride_batch`` struct for these per-ride arrays (kept alive with it)."""
        ffi = self.ffi
        arrays = {}
        n = count
        if template_index is not None:
            arrays["index"] = np.ascontiguousarray(template_index, dtype=np.int32)
            n = len(arrays["index"])
        if v0 is not None:
            arrays["v0"] = np.ascontiguousarray(v0, dtype=float)
            n = len(arrays["v0"])
        if pump_parameters is not None:
            arrays["pump"] = np.ascontiguousarray(pump_parameters, dtype=float)
            if arrays["pump"].ndim != 2:
                raise InputError("pump_parameters: expected a 2-D array (rides, parameters)")
            n = len(arrays["pump"])
        if n is None:
            raise InputError("a ride batch needs its number of rides")
        for name, array in arrays.items():
            if len(array) != n:
                raise InputError(f"ride batch: {name} has {len(array)} rows, expected {n}")
        if "index" in arrays and n and (arrays["index"].min() < 0
                                        or arrays["index"].max() >= len(self.templates)):
            raise InputError("ride batch: a template index is out of range")
        batch = ffi.new("hp_ride_batch *")
        batch.templates = self._structs
        batch.ntemplates = len(self.templates)
        batch.nrides = n
        keep = [batch, arrays]
        if "index" in arrays:
            pointer = ffi.from_buffer("int[]", arrays["index"])
            keep.append(pointer)
            batch.template_index = pointer
        if "v0" in arrays:
            pointer = ffi.from_buffer("double[]", arrays["v0"])
            keep.append(pointer)
            batch.v0 = pointer
        if "pump" in arrays and arrays["pump"].shape[1] > 0:
            pointer = ffi.from_buffer("double[]", arrays["pump"])
            keep.append(pointer)
            batch.npump = arrays["pump"].shape[1]
            batch.pump_par = pointer
        return batch, keep, n

    def run_raw(self, batch, first: int, count: int, out: np.ndarray | None = None
                ) -> np.ndarray:
        """Ride rides ``first .. first+count-1`` of a prepared batch: the raw summary rows."""
        if out is None:
            out = np.empty((count, self.ncols))
        status = self._batch_run(batch, first, count, self._opt,
                                 self.ffi.from_buffer("double[]", out))
        if status != 0:
            raise InputError("the ride batch is invalid (bad sizes or indices)")
        return out

    def table(self, raw: np.ndarray, template_index: np.ndarray | None = None,
              v0: np.ndarray | None = None, mass: np.ndarray | None = None) -> SummaryTable:
        """Summaries of raw rows (mass per ride: default each template's)."""
        n = len(raw)
        index = (np.zeros(n, dtype=int) if template_index is None
                 else np.asarray(template_index, dtype=int))
        g = np.array([t.g for t in self.templates])[index]
        if mass is None:
            mass = np.array([t.mass for t in self.templates])[index]
        if v0 is None:
            v0 = np.array([t.v0 for t in self.templates])[index]
        incline = np.array([float(t.struct.incline) for t in self.templates])[index]
        axial = np.array([float(t.struct.axial_speed) for t in self.templates])[index]
        return SummaryTable(raw, self.lib, self.ffi, mass=np.asarray(mass, float), g=g,
                            v0=np.asarray(v0, float), lip_height=self.lip_heights[index],
                            incline=incline, axial_speed_start=axial)


class RideProblem:
    """One ride set up in C once; :meth:`run` rides it again in a single C call.

    Parameters are those of :func:`halfpipe_cli.forward.simulation.ride` (native integrator
    only); ``peak`` as for :class:`RideBatch`. The pumping law's parameters (named
    strategies) and the start speed can be changed per run.

    Examples
    --------
    >>> problem = RideProblem(QuarterPipe(3.5), Pumping.named("none"), v0=9.0)
    >>> problem.run().exit_speed  # doctest: +SKIP
    """

    def __init__(self, ramp: Ramp, pumping: Pumping, model: Model | str = "exact", *,
                 v0: float, mass: float = defaults.MASS, g: float = defaults.G,
                 integrator: NativeIntegrator | None = None,
                 contact: Contact | str = Contact.UNILATERAL, t_max: float = defaults.T_MAX,
                 peak: bool = True, check: bool = True) -> None:
        from halfpipe_cli.forward.simulation import _model_object, check_pumping

        for name, value in (("v0", v0), ("mass", mass), ("g", g), ("t_max", t_max)):
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise InputError(f"expected a finite number > 0, got {value!r}",
                                 parameter=name)
        if check:
            check_pumping(ramp, pumping, contact)
        self.ramp, self.pumping = ramp, pumping
        self.model = _model_object(model, ramp)
        self.native = NativeRide(ramp, pumping, self.model, g=g, mass=mass, v0=v0)
        self.batch = RideBatch([self.native], integrator=integrator, contact=contact,
                               t_max=t_max, peak=peak)
        self.mass, self.g, self.v0 = float(mass), float(g), float(v0)
        self._v0 = np.array([float(v0)])
        self._one, self._keep, _ = self.batch.prepare(v0=self._v0)
        self._row = np.empty((1, self.batch.ncols))
        self._row_ptr = self.batch.ffi.from_buffer("double[]", self._row)
        self._run = self.batch.lib.hp_ride_batch_run
        self._opt = self.batch._opt
        self._status = int(self.batch.lib.HP_SUM_STATUS)
        self._columns = _summary_columns(self.batch.lib)
        self._constants = {"mass": self.mass, "g": self.g,
                           "lip_height": float(self.batch.lip_heights[0]),
                           "incline": float(self.native.struct.incline),
                           "axial_speed_start": float(self.native.struct.axial_speed)}

    def run(self, v0: float | None = None) -> RideSummary:
        """Ride once (start speed ``v0``, default the problem's) and summarise.

        Raises
        ------
        SolverError
            If the ride ends in a fault (a singularity, a non-finite value, an
            integrator failure).
        """
        self._v0[0] = self.v0 if v0 is None else v0
        self._run(self._one, 0, 1, self._opt, self._row_ptr)
        if self._row[0, self._status] < 0:
            what = fault_message(self._row[0].tolist(), self.batch.lib, self.batch.ffi)
            raise SolverError(f"{what}; no result was produced")
        return row_summary(self._row[0].tolist(), self._columns, v0=float(self._v0[0]),
                           **self._constants)

    def run_many(self, v0: Sequence[float] | np.ndarray | None = None,
                 pump_parameters: np.ndarray | None = None,
                 count: int | None = None) -> SummaryTable:
        """Ride for many start speeds and/or pumping parameters in one C call.

        ``pump_parameters`` is ``(rides, k)`` in the order of the strategy's parameters
        (:data:`halfpipe_cli.model.pumping.PARAMETERS`); faults are rows, not exceptions.
        """
        if pump_parameters is not None:
            expected = len(self.pumping.native_parameters)
            if np.asarray(pump_parameters).shape[-1] != expected:
                raise InputError(f"pump_parameters: this pumping law takes {expected} "
                                 "parameters per ride")
        batch, keep, n = self.batch.prepare(v0=v0, pump_parameters=pump_parameters,
                                            count=count)
        raw = self.batch.run_raw(batch, 0, n)
        del keep
        v0_values = np.full(n, self.v0) if v0 is None else np.asarray(v0, float)
        return self.batch.table(raw, v0=v0_values)


__all__ = ["SUMMARY_COLUMNS", "RideBatch", "RideProblem", "RideSummary",
           "SummaryTable"]
