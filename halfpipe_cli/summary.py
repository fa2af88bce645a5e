"""A ride's summary numbers from its end state: one rule for single rides and batches.

:func:`end_numbers` turns the CoM at the end of the ride on the ramp (the lip, a take-off
or a stall), the pumping work, the energies and the peak load into the numbers every
verb reports: exit speed, vertical speed, air height, peak normal load (g), pumping work
(J) and the energy drift. :func:`halfpipe_cli.simulation.ride` calls it with one ride,
:class:`halfpipe_cli.batch.SummaryTable` with many; both give the same numbers.

The rules (``docs/forward.md``):

* ``air_height`` is the CoM's ballistic apex above the lip's height,
  ``y_exit + max(v_y, 0)^2/(2g) - H``: at a vertical lip the CoM is at the lip's height
  and this is ``v_y^2/(2g)``; a rider thrown off below the lip gets the apex of that
  flight above the lip (negative when it stays below). None (NaN) while the rider is
  still on the ramp at the time limit.
* a stalled ride's exit speed and vertical speed are 0 (the stall is ds/dt = 0, where
  the CoM's velocity vanishes; what the integrator reports there is rounding).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from halfpipe_cli.ride import Outcome


def apex_above(com_y: np.ndarray, vertical_speed: np.ndarray, g: np.ndarray,
               lip_height: np.ndarray) -> np.ndarray:
    """The apex of the CoM's free flight from its exit state above the lip's height (m)."""
    return (np.asarray(com_y, float) - lip_height) + np.maximum(vertical_speed, 0.0) ** 2 / (
        2 * np.asarray(g, float))


def end_numbers(outcomes: Sequence[Outcome], *, com_y: np.ndarray, com_vx: np.ndarray,
                com_vy: np.ndarray, work_per_mass: np.ndarray, energy_end: np.ndarray,
                energy_start: np.ndarray, peak_per_mass: np.ndarray, mass: np.ndarray,
                g: np.ndarray, v0: np.ndarray, lip_height: np.ndarray
                ) -> dict[str, np.ndarray]:
    """The summary numbers of rides (arrays, one entry per ride; NaN where undefined).

    ``com_*`` is the CoM at the end of each ride on the ramp, ``work_per_mass`` W/m,
    ``energy_*`` the CoM energy per mass m(½|p'|² + g p_y)/m at the end and the start,
    ``peak_per_mass`` the largest λ/m, ``lip_height`` the feet's height at the lip.
    Faulted rides (:attr:`Outcome.is_fault`) get NaN throughout.
    """
    status = list(outcomes)
    stalled = np.array([o is Outcome.STALLED for o in status], dtype=bool)
    on_ramp = np.array([o is Outcome.TIME_LIMIT for o in status], dtype=bool)
    fault = np.array([o.is_fault for o in status], dtype=bool)
    vx = np.where(stalled, 0.0, np.asarray(com_vx, float))
    vy = np.where(stalled, 0.0, np.asarray(com_vy, float))
    g = np.asarray(g, float)
    work = np.asarray(work_per_mass, float)
    out = {
        # math.hypot per ride, so that single rides and batches agree bit for bit.
        "exit_speed": np.array([math.hypot(a, b) for a, b in zip(vx.tolist(), vy.tolist())],
                               dtype=float),
        "vertical_speed": vy,
        "air_height": apex_above(com_y, vy, g, lip_height),
        "max_normal_load_g": np.asarray(peak_per_mass, float) / g,
        "pumping_work": np.asarray(mass, float) * work,
        "energy_drift": (np.asarray(energy_end, float) - energy_start - work)
        / (0.5 * np.asarray(v0, float) ** 2),
    }
    out["air_height"][on_ramp] = np.nan  # still on the ramp: no flight
    for values in out.values():
        values[fault] = np.nan
    return out


__all__ = ["apex_above", "end_numbers"]
