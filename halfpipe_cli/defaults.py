"""Every default of a ride specification, written once (SI units).

A value here applies when neither the scenario (preset or file) nor a flag gives one;
:mod:`halfpipe_cli.config.resolve` reads them, and so do the keyword defaults of the Python API
(:func:`halfpipe_cli.forward.simulation.ride`, the integrators, ride batches). The defaults of
the named pumping strategies' parameters are :data:`halfpipe_cli.model.pumping.PARAMETERS`.
"""

from __future__ import annotations

import math

#: The scenario a verb starts from when no ``--preset`` or ``--scenario`` is given.
PRESET = "default"
#: ``halfpipe derive``'s: the paper's own parameters.
DERIVE_PRESET = "paper"

#: Rider mass with equipment (kg).
MASS = 70.0
#: Gravitational acceleration (m/s²).
G = 9.81

#: The force model (``exact``, ``paper`` or ``both``) and the paper model's options.
MODEL = "exact"
CURVATURE = "approx"
GRAVITY = "full"
#: Real snow (physics.md §5): friction coefficient, the rider's drag area (m²), the air
#: density (kg/m³; 1.0 is about 2,000 m altitude), the pipe's incline (degrees) and the
#: speed along the pipe at the start (m/s). All but the density 0: frictionless.
FRICTION = 0.0
DRAG_AREA = 0.0
AIR_DENSITY = 1.0
INCLINE = 0.0
AXIAL_SPEED = 0.0
#: ``unilateral``: leaving the ramp ends the ride.
CONTACT = "unilateral"
#: The pumping strategy of a scenario without a ``[pumping]`` section.
PUMPING = "none"

#: The integrator (``native``: the compiled DOP853; ``scipy``: solve_ivp, the cross-check,
#: also taken when a scipy method other than DOP853 is named), scipy's method, the
#: tolerances, the largest step (s; ``inf``: none beyond what the events need) and the
#: time limit (s).
INTEGRATOR = "native"
METHOD = "DOP853"
RTOL = 1e-10
ATOL = 1e-12
MAX_STEP = math.inf
T_MAX = 60.0
