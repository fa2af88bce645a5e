"""The CoM's flight after it leaves the ramp, sampled along its path (for figures).

Without drag it is the emitted ``flight_position`` (the parabola under g cos β) up to
the time ``flight_closed`` gives; with drag it is the emitted ``flight_rhs`` integrated
over the air time the native flight (``hp_ride_flight``) found, so that the path's top
is the reported air height. A rider thrown off before the lip flies the drag-free
parabola whose apex is its reported air height.
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from halfpipe_cli.errors import SolverError
from halfpipe_cli.forward.ride import Snow
from halfpipe_cli.forward.summary import closed_flight_time
from halfpipe_cli.native.build import load_model

#: Tolerances of the sampled flight with drag (a smooth 6-value ODE; as hp_ride_flight's).
FLIGHT_RTOL = FLIGHT_ATOL = 1e-12


@functools.cache
def _function(name: str):
    return load_model().function(name)


def flight_path(ride: Any, samples: int = 100) -> tuple[np.ndarray, np.ndarray]:
    """x and y (m) of the CoM's flight from where ``ride`` (a
    :class:`~halfpipe_cli.forward.simulation.RideResult`) left the ramp, up to its apex
    and back to that height, at ``samples`` equally spaced times."""
    (x0, y0), (vx, vy) = ride.exit.position, ride.exit.velocity
    model = ride.parameters["model"]
    snow = Snow(**model["snow"]) if model.get("snow") else Snow()
    incline = math.radians(snow.incline)
    drag = snow.drag_per_mass(ride.parameters["rider"]["mass"])
    if ride.flight is not None and drag > 0:
        return _path_with_drag(ride, model["g"], drag, incline, samples)
    duration = float(closed_flight_time(vy, model["g"], incline)[0])
    t = np.linspace(0.0, duration, samples)
    out = _function("flight_position")(t[:, None], [x0, y0, vx, vy, model["g"], incline])
    return out[:, 0], out[:, 1]


def _path_with_drag(ride: Any, g: float, drag: float, incline: float,
                    samples: int) -> tuple[np.ndarray, np.ndarray]:
    """The flight with drag p'' = (0, −g cos β, g sin β) − c|v|p' from the lip."""
    rhs, params = _function("flight_rhs"), np.array([g, drag, incline])

    def derivative(_t: float, q: np.ndarray) -> np.ndarray:
        return np.concatenate([q[3:], rhs(q[3:], params)])

    (x0, y0), (vx, vy) = ride.exit.position, ride.exit.velocity
    if not ride.flight.time > 0:  # the CoM does not rise: no flight
        return np.full(samples, x0), np.full(samples, y0)
    start = [x0, y0, 0.0, vx, vy, ride.exit.axial_speed]
    t = np.linspace(0.0, ride.flight.time, samples)
    solution = solve_ivp(derivative, (0.0, ride.flight.time), start, method="DOP853",
                         t_eval=t, rtol=FLIGHT_RTOL, atol=FLIGHT_ATOL)
    if not solution.success:
        raise SolverError(f"the flight with drag after the lip failed: {solution.message}")
    return solution.y[0], solution.y[1]


__all__ = ["flight_path"]
