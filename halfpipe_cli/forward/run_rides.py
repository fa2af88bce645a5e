"""The rides of a run's phases (the climbs and the descents), prepared once per run.

A run rides the same two ramps (the climb and the descent) again and again from new
starting speeds. :class:`PhaseRider` keeps one compiled ride (``hp_ride``) per ramp and
only changes its start (the CoM's speed across the pipe and along it) from one phase to
the next; each phase is one ``hp_ride_run_dense`` call, sampled on a uniform grid and
observed in one ``hp_ride_observe`` call. It returns what the run reads of a phase
(:class:`PhaseRide`), nothing more: the warnings and summaries of ``simulate`` belong to
a single ride.

Any ride the lean path cannot vouch for is ridden again by
:func:`~halfpipe_cli.forward.simulation.ride`, which says what went wrong or repairs it:
a fault (a singularity, a non-finite value: its :class:`SolverError` names where), a
record overflow, or a loss of contact the leave event stepped over (the full ride
integrates again with short steps). The scipy integrator always takes that path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from halfpipe_cli.forward.ride import (
    NSTATE,
    Contact,
    ExactModel,
    NativeIntegrator,
    NativeRide,
    Outcome,
    Snow,
    _dense_samples,
    _native_dense_call,
    pad_state,
)
from halfpipe_cli.model.pumping import Pumping
from halfpipe_cli.model.ramps import Ramp

#: Points of each phase's uniform sample grid in the run's trajectory.
PHASE_SAMPLES = 201


@dataclass(frozen=True)
class PhaseRide:
    """What a run reads of one phase: how it ended, its samples (the last is the end
    state) and the end state's 8 values (ride.h; the works per mass included)."""

    outcome: Outcome
    t: np.ndarray
    s: np.ndarray
    feet_y: np.ndarray
    com_x: np.ndarray
    com_y: np.ndarray
    com_vx: np.ndarray
    com_vy: np.ndarray
    z: np.ndarray
    axial_speed: np.ndarray
    normal_force_per_mass: np.ndarray
    h: np.ndarray
    y_end: np.ndarray
    max_normal_load_g: float
    left_s: float | None

    @classmethod
    def from_ride(cls, result: Any) -> PhaseRide:
        """The phase of a full :class:`~halfpipe_cli.forward.simulation.RideResult`."""
        tr = result.trajectory
        mass = result.parameters["rider"]["mass"]
        y_end = np.array([tr.s[-1], tr.s[-1], tr.ds_dt[-1], tr.pumping_work[-1] / mass,
                          tr.z[-1], tr.axial_speed[-1], tr.friction_work[-1] / mass,
                          tr.drag_work[-1] / mass], dtype=float)
        return cls(result.outcome, tr.t, tr.s, tr.feet_y, tr.com_x, tr.com_y, tr.com_vx,
                   tr.com_vy, tr.z, tr.axial_speed, tr.normal_force / mass, tr.h, y_end,
                   result.max_normal_load_g,
                   None if result.left_ramp is None else result.left_ramp.s)


class PhaseRider:
    """One ramp of a run (its climb or its descent) with its pumping law, ready to ride
    from any start: the run's snow, line, constants and solver."""

    def __init__(self, ramp: Ramp, pumping: Pumping, snow: Snow, line_angle: float | None, *,
                 g: float, mass: float, integrator: Any, t_max: float, contact: str) -> None:
        self.ramp, self.pumping, self.snow, self.line_angle = ramp, pumping, snow, line_angle
        self.g, self.mass, self.integrator, self.t_max = g, mass, integrator, t_max
        self.contact = Contact(contact)
        self.native = NativeRide(ramp, pumping, ExactModel(snow, line_angle), g=g,
                                 mass=mass, v0=1.0)
        self.lean = isinstance(integrator, NativeIntegrator)
        self.checked = False

    def per_rate(self) -> float:
        """|P_σ| at the start: the CoM's speed across the pipe per unit σ' (the start's
        σ' is v0/|P_σ|)."""
        return float(self.native.struct.v0) / float(self.native.initial_state()[2])

    def ride(self, v0: float, axial: float) -> PhaseRide:
        """The phase from CoM speed ``v0`` across the pipe and ``axial`` along it (the
        first checks 0 < h < 1/κ along the ramp before riding)."""
        if not self.checked:
            from halfpipe_cli.forward.simulation import check_pumping

            check_pumping(self.ramp, self.pumping, self.contact)
            self.checked = True
        if self.lean and v0 > 0 and math.isfinite(v0) and math.isfinite(axial):
            found = self._lean_ride(v0, axial)
            if found is not None:
                return found
        return self._full_ride(v0, axial)

    def _full_ride(self, v0: float, axial: float) -> PhaseRide:
        from halfpipe_cli.forward.simulation import ride

        s = self.snow
        snow = Snow(s.friction, s.drag_area, s.air_density, s.incline, axial)
        return PhaseRide.from_ride(ride(
            self.ramp, self.pumping, ExactModel(snow, self.line_angle), v0=v0,
            mass=self.mass, g=self.g, integrator=self.integrator, contact=self.contact,
            t_max=self.t_max, check=False))

    def _lean_ride(self, v0: float, axial: float) -> PhaseRide | None:
        """One native ride from this start, or None if the full ride must judge it."""
        native = self.native
        native.struct.v0, native.struct.axial_speed = float(v0), float(axial)
        native.dimension = int(native.lib.hp_ride_dimension(native.struct))
        status, result, record, record_t, record_y, dense = _native_dense_call(
            native, self.integrator, self.t_max, self.contact)
        t_end = float(result.t)
        if status < 0 or record.overflow or not t_end > 0:
            return None
        grid = np.linspace(0.0, t_end, PHASE_SAMPLES)
        found = _dense_samples(native, dense, grid, int(result.nsegments))
        if found is None:
            return None
        samples, starts = found
        segments = np.repeat(np.arange(len(starts) - 1), np.diff(starts))
        y_end = np.array(list(result.y), dtype=float)
        states = pad_state(samples)
        states[-1] = y_end
        segments[-1] = int(result.segment)
        steps = int(record.count)
        step_segments = np.repeat(np.arange(int(result.nsegments)), np.diff(
            [int(result.record_start[k]) for k in range(int(result.nsegments))] + [steps]))
        obs = native.observe(np.vstack([states, pad_state(record_y[:steps])]),
                             np.concatenate([segments, step_segments]))
        outcome = Outcome.from_status(status)
        if self._missed_loss_of_contact(outcome, obs["normal_force_per_mass"]):
            return None
        n = PHASE_SAMPLES
        peak = (float(result.peak_lambda) if result.have_peak
                else float(np.max(obs["normal_force_per_mass"])))
        left = float(result.y_left[1]) if result.left else None
        return PhaseRide(outcome, grid, states[:, 1], obs["feet_y"][:n], obs["com_x"][:n],
                         obs["com_y"][:n], obs["com_vx"][:n], obs["com_vy"][:n], states[:, 4],
                         states[:, 5], obs["normal_force_per_mass"][:n], obs["h"][:n], y_end,
                         peak / self.g, left)

    def _missed_loss_of_contact(self, outcome: Outcome, load_per_mass: np.ndarray) -> bool:
        """Unilateral contact, a ride that did not end by leaving, and a sample or step end
        below the leave tolerance: the leave event stepped over a loss of contact."""
        if self.contact is not Contact.UNILATERAL or outcome is Outcome.LEFT:
            return False
        tolerance = self.native.lib.hp_ride_leave_tolerance * (1 + 1e-3)
        return bool(np.any(load_per_mass / self.g < -tolerance))


def flight_start(phase: PhaseRide) -> np.ndarray:
    """The 8-value state the flight starts from (ride.h): the phase's end with its works
    set to 0, so that the flight's drag work is the flight's alone."""
    state = np.array(pad_state(phase.y_end[:NSTATE]), dtype=float)
    state[[3, 6, 7]] = 0.0
    return state


__all__ = ["PHASE_SAMPLES", "PhaseRide", "PhaseRider", "flight_start"]
