"""The symbols of ``docs/physics.md``, defined once and shared by every stage.

All symbols are real. Names follow physics.md: ``theta`` the feet path's tangent angle,
``kappa`` its signed curvature, ``kappa_s`` = dκ/dσ, ``h`` the centre-of-mass (CoM)
height above the feet along the normal, ``h_s`` = dh/dσ, ``h_ss`` = d²h/dσ².
"""

from __future__ import annotations

import sympy as sp


def real(name: str) -> sp.Symbol:
    """Return the real symbol called ``name`` (equal names give equal symbols)."""
    return sp.Symbol(name, real=True)


# Parameters
mass = real("m")
g = real("g")
origin_x, origin_y = real("O_x"), real("O_y")

# Local ramp geometry and pumping, at one point of the feet path (arc length σ)
x, y = real("x"), real("y")  # feet position
theta = real("theta")
kappa = real("kappa")
kappa_s = real("kappa_s")
h = real("h")
h_s = real("h_s")
h_ss = real("h_ss")
speed = real("ds_dt")  # σ' (feet arc-length speed)
accel = real("d2s_dt2")  # σ''

# Partial derivatives of a pumping law h(y, s): y the feet height, s the arc length
h_y, h_yy, h_ys, h_ss_partial = real("h_y"), real("h_yy"), real("h_ys"), real("h_ss_partial")
h_s_partial = real("h_s_partial")

# Derivatives h^(k)(α_y) of a pumping law of the feet height only, k = 0..4
h_derivs = tuple(real(f"h{k}") for k in range(5))

# The paper's x1..x6 = (α_x, α_y, α_x', α_y', α_x'', α_y'')
x_paper = tuple(real(f"x{i}") for i in range(1, 7))
# An expansion point a1..a6
a_paper = tuple(real(f"a{i}") for i in range(1, 7))

pump_y, pump_s = real("y"), real("s")

# Real snow (physics.md §5): Coulomb friction coefficient, drag per mass
# c = ρ C_dA / (2m) (1/m), the pipe's incline β below the horizontal (rad), the distance
# z along the pipe's axis (downhill) and its rate z', and the CoM velocity (flight)
mu = real("mu_f")
drag = real("c_drag")
incline = real("beta")
axial = real("z")
axial_speed = real("dz_dt")
velocity_x, velocity_y, velocity_z = real("vx"), real("vy"), real("vz")

# A carved line (physics.md §6): the feet's velocity on the snow keeps the angle α to the
# pipe's axis (sin α σ' = cos α z' ... written as z' = σ' cos α / sin α), and the edge
# force per mass ε along the snow, perpendicular to the board
line_cos, line_sin = real("cos_alpha"), real("sin_alpha")
edge = real("epsilon")
