"""A ride's summary numbers from its end state: one rule for single rides and batches.

:func:`end_numbers` turns the CoM at the end of the ride on the ramp (the lip, a take-off
or a stall), the pumping work, the energies and the peak load into the numbers every
verb reports: exit speed, vertical speed, air height, peak normal load (g), pumping work
(J) and the energy drift. :func:`halfpipe_cli.forward.simulation.ride` calls it with one ride,
:class:`halfpipe_cli.forward.batch.SummaryTable` with many; both give the same numbers.

The rules (``docs/forward.md``):

* ``air_height`` is the CoM's ballistic apex above the lip's height,
  ``y_exit + max(v_y, 0)^2/(2g) - H`` (the emitted ``flight_closed``, under g cos β on an
  inclined pipe): at a vertical lip the CoM is at the lip's height
  and this is ``v_y^2/(2g)``; a rider thrown off below the lip gets the apex of that
  flight above the lip (negative when it stays below). None (NaN) while the rider is
  still on the ramp at the time limit.
* a stalled ride's exit speed and vertical speed are 0 (the stall is ds/dt = 0, where
  the CoM's velocity vanishes; what the integrator reports there is rounding).
* on real snow (physics.md §5) the apex is that of the flight integrated with drag
  (``flight_apex``, from the lip) or ``v_y²/(2 g cos β)`` without it, the drift subtracts
  the work of friction and drag too, and is relative to ``½(v0² + w0²)`` (the emitted
  ``energy_drift``).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence

import numpy as np

from halfpipe_cli.forward.ride import Outcome
from halfpipe_cli.native.build import load_model


@functools.cache
def _flight_closed():
    return load_model().function("flight_closed")


@functools.cache
def _energy_drift():
    return load_model().function("energy_drift")


def closed_flight(com_y: np.ndarray, vertical_speed: np.ndarray, g: np.ndarray,
                  lip_height: np.ndarray, incline: np.ndarray | None = None
                  ) -> dict[str, np.ndarray]:
    """The CoM's drag-free flight from its exit state (the emitted ``flight_closed``, under
    g cos β): ``apex_above`` the lip's height (m) and ``air_time`` back to the exit height
    (s), one entry per ride (arguments broadcast); NaN where the vertical speed is NaN."""
    columns = np.broadcast_arrays(*(np.atleast_1d(np.asarray(v, float)) for v in (
        com_y, vertical_speed, lip_height, g, 0.0 if incline is None else incline)))
    inputs = np.column_stack([c.ravel() for c in columns])
    out = _flight_closed()(inputs) if len(inputs) else np.empty((0, 2))
    out[np.isnan(inputs[:, 1])] = np.nan  # C's fmax(0, NaN) is 0
    return {"apex_above": out[:, 0], "air_time": out[:, 1]}


def apex_above(com_y: np.ndarray, vertical_speed: np.ndarray, g: np.ndarray,
               lip_height: np.ndarray, incline: np.ndarray | None = None) -> np.ndarray:
    """The apex of the CoM's free flight from its exit state above the lip's height (m)."""
    return closed_flight(com_y, vertical_speed, g, lip_height, incline)["apex_above"]


def closed_flight_time(vertical_speed: np.ndarray, g: np.ndarray,
                       incline: np.ndarray | None = None) -> np.ndarray:
    """The drag-free flight's time from the lip back to its height, 2 v_y/(g cos β) (s)."""
    return closed_flight(0.0, vertical_speed, g, 0.0, incline)["air_time"]


def energy_book(energy_end: np.ndarray, energy_start: np.ndarray, work_per_mass: np.ndarray,
                losses_per_mass: np.ndarray | None, v0: np.ndarray,
                axial_speed_start: np.ndarray | None) -> dict[str, np.ndarray]:
    """A ride's energy book per mass, one entry per ride (the emitted ``energy_drift``'s
    outputs by name; no losses and w0 = 0 where None): ``energy_drift``
    ``(E_end − E_start − W − W_losses)/K0``, ``kinetic_start`` K0 = ½(v0² + w0²) and
    ``energy_change`` ``E_end − E_start − W − W_losses`` (J/kg)."""
    function = _energy_drift()
    columns = np.broadcast_arrays(*(np.atleast_1d(np.asarray(v, float)) for v in (
        energy_end, energy_start, work_per_mass,
        0.0 if losses_per_mass is None else losses_per_mass, v0,
        0.0 if axial_speed_start is None else axial_speed_start)))
    inputs = np.column_stack([c.ravel() for c in columns])
    out = function(inputs) if len(inputs) else np.empty((0, len(function.outputs)))
    return {name: out[:, k] for k, name in enumerate(function.outputs)}


def energy_drift(energy_end: np.ndarray, energy_start: np.ndarray, work_per_mass: np.ndarray,
                 losses_per_mass: np.ndarray | None, v0: np.ndarray,
                 axial_speed_start: np.ndarray | None) -> np.ndarray:
    """``(E_end − E_start − W − W_losses)/K0`` per ride, K0 = ½(v0² + w0²)
    (:func:`energy_book`)."""
    return energy_book(energy_end, energy_start, work_per_mass, losses_per_mass, v0,
                       axial_speed_start)["energy_drift"]


def end_numbers(outcomes: Sequence[Outcome], *, com_y: np.ndarray, com_vx: np.ndarray,
                com_vy: np.ndarray, work_per_mass: np.ndarray, energy_end: np.ndarray,
                energy_start: np.ndarray, peak_per_mass: np.ndarray, mass: np.ndarray,
                g: np.ndarray, v0: np.ndarray, lip_height: np.ndarray,
                losses_per_mass: np.ndarray | None = None, incline: np.ndarray | None = None,
                flight_apex: np.ndarray | None = None,
                axial_speed_start: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """The summary numbers of rides (arrays, one entry per ride; NaN where undefined).

    ``com_*`` is the CoM at the end of each ride on the ramp, ``work_per_mass`` W/m,
    ``energy_*`` the CoM energy per mass m(½|p'|² + g p_y)/m at the end and the start,
    ``peak_per_mass`` the largest λ/m, ``lip_height`` the feet's height at the lip.
    Real snow: ``losses_per_mass`` (W_friction + W_drag)/m, ``incline`` β (rad),
    ``flight_apex`` the integrated flight's apex above the lip (NaN: none) and
    ``axial_speed_start`` w0; None: frictionless. Faulted rides
    (:attr:`Outcome.is_fault`) get NaN throughout.
    """
    status = list(outcomes)
    # Per distinct outcome (a few), then looked up per ride.
    kinds = {o: k for k, o in enumerate(dict.fromkeys(status))}
    which = np.fromiter((kinds[o] for o in status), dtype=np.int64, count=len(status))
    stalled, on_ramp, fault = (np.array([test(o) for o in kinds], dtype=bool)[which]
                               for test in (lambda o: o is Outcome.STALLED,
                                            lambda o: o is Outcome.TIME_LIMIT,
                                            lambda o: o.is_fault))
    vx = np.where(stalled, 0.0, np.asarray(com_vx, float))
    vy = np.where(stalled, 0.0, np.asarray(com_vy, float))
    g = np.asarray(g, float)
    work = np.asarray(work_per_mass, float)
    out = {
        # math.hypot per ride, so that single rides and batches agree bit for bit.
        "exit_speed": np.array(list(map(math.hypot, vx.tolist(), vy.tolist())),
                               dtype=float),
        "vertical_speed": vy,
        "air_height": apex_above(com_y, vy, g, lip_height, incline),
        "max_normal_load_g": np.asarray(peak_per_mass, float) / g,
        "pumping_work": np.asarray(mass, float) * work,
        "energy_drift": energy_drift(energy_end, energy_start, work, losses_per_mass, v0,
                                     axial_speed_start),
    }
    if flight_apex is not None:
        apex = np.asarray(flight_apex, float)
        flown = np.isfinite(apex)
        out["air_height"][flown] = (np.asarray(com_y, float) - lip_height + apex)[flown]
    out["air_height"][on_ramp] = np.nan  # still on the ramp: no flight
    for values in out.values():
        values[fault] = np.nan
    return out


__all__ = ["apex_above", "closed_flight", "closed_flight_time", "end_numbers"]
