"""The C event searches of ride.c (``hp_ride_segment_peak``) on a solution given by
Python, as the scipy integrator hands them solve_ivp's dense output."""

from __future__ import annotations

import math

import numpy as np
import pytest

from halfpipe_cli.forward.ride import ExactModel, NativeRide
from halfpipe_cli.model.pumping import Pumping
from halfpipe_cli.model.ramps import QuarterPipe


def _ride() -> NativeRide:
    return NativeRide(QuarterPipe(radius=3.0), Pumping.from_expression("0.9"), ExactModel(),
                      g=9.81, mass=70.0, v0=8.0)


def _states(t):
    """A made-up interpolant on the arc: feet at s = t, speed with a hump at t = 0.41 s
    (the search needs a smooth state, not a solution of the ride ODE)."""
    t = np.asarray(t, dtype=float)
    speed = 8.0 + 2.0 * np.cos(2.0 * math.pi * (t - 0.41))
    return np.stack([t, t, speed, np.zeros_like(t)], axis=-1)


def _load(ride: NativeRide, t) -> np.ndarray:
    states = _states(t).reshape(-1, 4)
    return ride.observe(states, np.zeros(len(states), dtype=np.int32))["normal_force_per_mass"]


def test_the_peak_inside_a_step_is_located_on_the_interpolant():
    ride = _ride()
    ends = np.array([0.0, 0.3, 0.5, 0.8, 1.0])
    grid = np.linspace(0.0, 1.0, 200_001)
    load = _load(ride, grid)
    best = int(np.argmax(load))
    # The step ends alone miss the hump by far more than the search may.
    assert np.max(_load(ride, ends)) < load[best] * (1 - 1e-3)
    peak, t_peak = ride.segment_peak(0, ends, _states(ends), _states)
    assert peak == pytest.approx(load[best], rel=1e-10)
    assert peak >= load[best] * (1 - 1e-12)  # the grid's best is no better
    assert t_peak == pytest.approx(grid[best], abs=1e-4)


def test_a_single_point_is_its_own_peak():
    ride = _ride()
    peak, t_peak = ride.segment_peak(0, [0.2], _states([0.2]), None)
    assert (peak, t_peak) == (pytest.approx(_load(ride, [0.2])[0], rel=1e-15), 0.2)


def test_what_the_interpolant_raises_is_raised_again():
    def broken(t):
        raise ZeroDivisionError("no state here")

    ends = np.array([0.0, 0.3, 0.5, 0.8, 1.0])
    with pytest.raises(ZeroDivisionError, match="no state here"):
        _ride().segment_peak(0, ends, _states(ends), broken)
