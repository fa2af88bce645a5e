"""The forward problem in arc-length form: the exact model and the paper's eq. 3.

State: the feet arc length σ and its rate σ' (``ds_dt``). Both models take the local
geometry (θ, κ, κ_σ) of the feet path and the pumping (h, h_σ, h_σσ) at a point, so any
ramp and any pumping law can feed them.

Exact model (physics.md §3): a frictionless point mass pushed only by ``λN`` along the
*ramp* normal, ``m p'' = m g⃗ + λN``::

    (1 − hκ) σ'' = −g sin θ + (2 h_σ κ + h κ_σ) σ'²
    λ/m = (h_σσ + κ(1 − hκ)) σ'² + h_σ σ'' + g cos θ

The exact model is derived once, grown (physics.md §5: Coulomb friction μ against the
feet's motion on the snow, drag c|v|v with c = ρC_dA/(2m), the pipe's incline β, the
speed z' along it): :func:`grown_model` solves the 2×2 system for (σ'', λ/m), and the
frictionless expressions above are its μ = c = β = z' = 0 case (:data:`FRICTIONLESS`),
emitted as ``forward_exact`` (the fast path) beside the grown ``forward_snow``.

Paper model (its eq. 3, physics.md §2): angular momentum about a point O,
``R × F_g + R × F_c = m R × p''`` with ``F_c = m |p'|² κ_p N_p``. With
``p'' = P_σσ σ'² + P_σ σ''`` and ``MR·F = R × F``::

    (R × P_σ) σ'' = R × g⃗_used + σ'² |P_σ| κ_p (R · P_σ) − σ'² (R × P_σσ)

``g⃗_used`` is the whole gravity (eq. 3 as printed) or its component along the CoM
path (the text's reading); κ_p is the paper's approximation or the exact CoM curvature.
"""

from __future__ import annotations

import functools

import sympy as sp

from codegen import notation as n
from codegen.emit import CFunction, make_function
from codegen.geometry import (
    com_curvature_exact,
    com_curvature_paper,
    com_energy_per_mass,
    com_path_derivatives,
    com_position,
    com_speed_per_rate,
    com_velocity_per_rate,
    cross,
    dot,
    frame,
    height_along_path,
    paper_curvature_denominator,
    torque_radius,
)

CURVATURES = ("approx", "exact")
GRAVITIES = ("full", "tangential")

_LOCAL = [
    (n.theta, "tangent angle of the feet path (rad)"),
    (n.kappa, "signed curvature of the feet path (1/m)"),
    (n.kappa_s, "d kappa / d sigma (1/m^2)"),
    (n.h, "CoM height above the feet along the normal (m)"),
    (n.h_s, "dh/dsigma"),
    (n.h_ss, "d2h/dsigma2 (1/m)"),
    (n.speed, "feet arc-length speed dsigma/dt (m/s)"),
]
_POSITION = [(n.x, "feet x (m)"), (n.y, "feet y (m)")]
_G = [(n.g, "gravitational acceleration (m/s^2)")]
_O = [(n.origin_x, "x of the torque origin O (m)"), (n.origin_y, "y of the torque origin O (m)")]


#: The real-snow parameters set to zero: the grown model becomes the frictionless one.
FRICTIONLESS = {n.mu: 0, n.drag: 0, n.incline: 0, n.axial_speed: 0}


_V = n.real("v_com")        # |v| while solving the 2x2 system
_DIRECTION = n.real("s_f")  # σ'/|v_f| while solving it
_AXIAL_SHARE = n.real("s_z")  # z'/|v_f| while solving the carved line's system


def feet_speed() -> sp.Expr:
    """``|v_f| = √(σ'² + z'²)``: the feet's speed on the snow."""
    return sp.sqrt(n.speed**2 + n.axial_speed**2)


def com_speed_3d(per_rate: sp.Expr | None = None) -> sp.Expr:
    """``|v| = √(|P_σ|² σ'² + z'²)``: the CoM's speed in 3-D."""
    per_rate = com_speed_per_rate(n.kappa, n.h, n.h_s) if per_rate is None else per_rate
    return sp.sqrt(per_rate**2 * n.speed**2 + n.axial_speed**2)


def friction_direction() -> sp.Expr:
    """``σ'/|v_f|``, the tangential share of the feet's direction on the snow; 0 where the
    feet are at rest (|v_f| = 0: the friction direction is undefined, the ride stalls)."""
    speed = feet_speed()
    return sp.Piecewise((n.speed / speed, n.speed**2 + n.axial_speed**2 > 0), (0, True))


def _system_rows(com_speed: sp.Expr, direction: sp.Expr):
    """The cross-section equation ``P_σ σ'' − λ(N − μ s T) = −P_σσ σ'² − c|v|P_σ σ' +
    (0, −g cos β)`` (s = σ'/|v_f|) in the ramp's frame: for each of its T and N rows the
    coefficients of σ'' and of λ/m and the right-hand side; and Q of λ/m = h_σ σ'' + Q."""
    d = 1 - n.h * n.kappa
    gravity_t = -n.g * sp.cos(n.incline) * sp.sin(n.theta)   # (0, −g cos β) · T
    gravity_n = -n.g * sp.cos(n.incline) * sp.cos(n.theta)   # (0, −g cos β) · N
    drag = n.drag * com_speed * n.speed
    tangent_row = (d, n.mu * direction,
                   (2 * n.h_s * n.kappa + n.h * n.kappa_s) * n.speed**2 - drag * d + gravity_t)
    # The N row, h_σ σ'' − λ/m = −Q, solved for λ/m = h_σ σ'' + Q.
    rest = (n.h_ss + n.kappa * d) * n.speed**2 + drag * n.h_s - gravity_n
    return tangent_row, (n.h_s, -1, -rest), rest


@functools.cache
def grown_model(climb: bool = False) -> dict[str, sp.Expr]:
    """The exact model with friction, drag and the incline (physics.md §5), solved.

    The N row gives ``λ/m = h_σ σ'' + Q``; put into the T row it gives
    ``σ'' = (r_T − μ s Q)/(D + μ s h_σ)``, D = 1 − hκ. ``climb``: no speed along the pipe
    and σ' > 0 (|v| = |P_σ|σ', s = 1), the form of the arc-length equation. Returns
    ``accel`` σ'', ``normal_force`` λ/m, ``axial_accel`` z'', ``determinant`` D + μ s h_σ
    (the system is singular where it vanishes) and the energy rates per mass
    ``pumping_power``, ``friction_power``, ``drag_power`` (physics.md §5).
    """
    per_rate = com_speed_per_rate(n.kappa, n.h, n.h_s)
    if climb:
        com_speed, direction = per_rate * n.speed, sp.S.One
    else:
        com_speed, direction = com_speed_3d(per_rate), friction_direction()
    # Solved with |v| and s as plain symbols, then substituted.
    (a_t, l_t, r_t), (a_n, l_n, r_n), rest = _system_rows(_V, _DIRECTION)
    accel = (r_t - l_t * rest) / (a_t + l_t * a_n)  # the T row with λ/m = h_σ σ'' + Q
    force = a_n * accel + rest
    for a, l, r in ((a_t, l_t, r_t), (a_n, l_n, r_n)):
        if sp.cancel(a * accel + l * force - r) != 0:
            raise ArithmeticError("the solution does not satisfy the 2x2 system")
    values = {_V: com_speed, _DIRECTION: direction}
    accel, force = accel.xreplace(values), force.xreplace(values)
    determinant = (a_t + l_t * a_n).xreplace(values)
    if climb:
        axial_accel, axial_share = sp.S.Zero, sp.S.Zero
    else:
        axial_share = sp.Piecewise((n.axial_speed / feet_speed(),
                                    n.speed**2 + n.axial_speed**2 > 0), (0, True))
        axial_accel = (n.g * sp.sin(n.incline) - n.mu * force * axial_share
                       - n.drag * com_speed * n.axial_speed)
    d = 1 - n.h * n.kappa
    friction_power = (-n.mu * force * (d * n.speed * direction + n.axial_speed * axial_share))
    return {"accel": accel, "normal_force": force, "axial_accel": axial_accel,
            "determinant": determinant,
            "pumping_power": force * n.h_s * n.speed,
            "friction_power": friction_power,
            "drag_power": -n.drag * com_speed**3}


@functools.cache
def carve_model() -> dict[str, sp.Expr]:
    """The grown model on a carved line (physics.md §6), solved.

    The board holds the feet's velocity on the snow ``v_f = σ'T + z'Z`` at the angle α to
    the axis Z: ``sin α z' = cos α σ'`` at all times, so ``sin α z'' = cos α σ''``. The
    snow's edge force ε per mass lies in the surface, perpendicular to the board,
    ``ε (cos α T − sin α Z)``: none of its work goes into the feet. Newton's law along
    T, N and Z with the constraint is a 3x3 linear system in (σ'', λ/m, ε). Returns the
    keys of :func:`grown_model` (``pumping_power`` here the legs' power, λ h_σ σ' plus the
    edge force's power on the CoM, which moves along T at D σ', not σ'), and ``edge``
    ε and ``edge_power`` its power on the CoM, ``ε (cos α D σ' − sin α z')``.
    """
    d = 1 - n.h * n.kappa
    com_speed, direction = com_speed_3d(), friction_direction()
    axial_share = sp.Piecewise((n.axial_speed / feet_speed(),
                                n.speed**2 + n.axial_speed**2 > 0), (0, True))
    cos_a, sin_a = n.line_cos, n.line_sin
    (a_t, l_t, r_t), (a_n, l_n, r_n), _ = _system_rows(_V, _DIRECTION)
    # Z row times sin α, with z'' = σ'' cos α / sin α:
    # cos α σ'' + sin α μ (z'/|v_f|) λ + sin² α ε = sin α (g sin β − c|v| z').
    entries = {(0, 0): a_t, (0, 1): l_t, (0, 2): -cos_a, (1, 0): a_n, (1, 1): l_n,
               (2, 0): cos_a, (2, 1): sin_a * n.mu * _AXIAL_SHARE, (2, 2): sin_a**2}
    rights = (r_t, r_n, sin_a * (n.g * sp.sin(n.incline) - n.drag * _V * n.axial_speed))
    # Solved with a symbol per entry (fast and checked exactly), then substituted.
    generic = {key: n.real(f"a{key[0]}{key[1]}") for key in entries}
    rows = sp.Matrix(3, 3, lambda i, j: generic.get((i, j), 0))
    rhs = sp.Matrix([n.real(f"b{i}") for i in range(3)])
    solution = [sp.cancel(e) for e in rows.LUsolve(rhs)]
    if any(sp.cancel(e) != 0 for e in rows * sp.Matrix(solution) - rhs):
        raise ArithmeticError("the solution does not satisfy the 3x3 system")
    values = {generic[key]: value for key, value in entries.items()}
    values.update({rhs[i]: rights[i] for i in range(3)})
    physical = {_V: com_speed, _DIRECTION: direction, _AXIAL_SHARE: axial_share}
    accel, force, edge_force = (e.xreplace(values).xreplace(physical) for e in solution)
    # The determinant's sign made positive: D sin²α + cos²α + μ terms (D at α = 90°).
    determinant = (-rows.det()).xreplace(values).xreplace(physical)
    edge_power = edge_force * (cos_a * d * n.speed - sin_a * n.axial_speed)
    friction_power = -n.mu * force * (d * n.speed * direction + n.axial_speed * axial_share)
    return {"accel": accel, "normal_force": force, "axial_accel": accel * cos_a / sin_a,
            "determinant": determinant,
            "pumping_power": force * n.h_s * n.speed + edge_power,
            "friction_power": friction_power, "drag_power": -n.drag * com_speed**3,
            "edge": edge_force, "edge_power": edge_power}


def exact_acceleration() -> sp.Expr:
    """σ'' of the exact model: the grown model's with μ = c = β = 0 and z' = 0."""
    return grown_model()["accel"].xreplace(FRICTIONLESS)


def normal_force_per_mass(accel: sp.Expr) -> sp.Expr:
    """λ/m, the ramp's push along its normal per unit mass, for a given σ'' (the N row
    of the frictionless system)."""
    _, (a_n, _, _), rest = _system_rows(sp.S.Zero, sp.S.Zero)
    return (a_n * accel + rest).xreplace(FRICTIONLESS)


def paper_lever_terms() -> dict[str, sp.Expr]:
    """The paper's lever ``R × P_σ`` (eq. 3 is singular where it vanishes), its size
    relative to ``|R| |P_σ|`` (the sine of the angle between R and the CoM path) and the
    pieces of R and P_σ they are built from."""
    tangent, normal = frame(n.theta)
    p_s, p_ss = com_path_derivatives(n.theta, n.kappa, n.kappa_s, n.h, n.h_s, n.h_ss)
    feet = sp.Matrix([n.x, n.y])
    radius = torque_radius(com_position(feet, normal, n.h), n.origin_x, n.origin_y)
    lever = cross(radius, p_s)
    speed_of_com_per_rate = com_speed_per_rate(n.kappa, n.h, n.h_s)
    ratio = sp.Abs(lever) / (sp.sqrt(dot(radius, radius)) * speed_of_com_per_rate)
    return {"radius": radius, "p_s": p_s, "p_ss": p_ss, "lever": lever,
            "lever_ratio": ratio, "com_speed_per_rate": speed_of_com_per_rate}


def paper_terms(curvature: str, gravity: str) -> dict[str, sp.Expr]:
    """The pieces of the paper's eq. 3 for one variant (see the module docstring)."""
    if curvature not in CURVATURES or gravity not in GRAVITIES:
        raise ValueError(f"unknown variant {curvature!r}, {gravity!r}")
    geometry = paper_lever_terms()
    radius, p_s, p_ss = geometry["radius"], geometry["p_s"], geometry["p_ss"]
    gravity_vector = sp.Matrix([0, -n.g])
    if gravity == "full":
        gravity_torque = cross(radius, gravity_vector)
    else:  # only the component of gravity along the CoM path
        gravity_torque = dot(gravity_vector, p_s) * cross(radius, p_s) / dot(p_s, p_s)
    if curvature == "approx":
        com_curvature = com_curvature_paper(n.kappa, n.h, n.h_s)
    else:
        com_curvature = com_curvature_exact(n.kappa, n.kappa_s, n.h, n.h_s, n.h_ss)
    lever = geometry["lever"]
    centripetal_torque = (n.speed**2 * geometry["com_speed_per_rate"] * com_curvature
                          * dot(radius, p_s))
    accel = (gravity_torque + centripetal_torque - n.speed**2 * cross(radius, p_ss)) / lever
    return {
        "accel": accel,
        "lever": lever,
        "lever_ratio": geometry["lever_ratio"],
        "com_curvature": com_curvature,
        "gravity_torque": gravity_torque,
        "centripetal_torque": centripetal_torque,
    }


_LEVER_DOC = "R x P_sigma (m); eq. 3 is singular where it vanishes"
_LEVER_RATIO_DOC = "|R x P_sigma| / (|R| |P_sigma|): the sine of the angle between R and P_sigma"
_DENOMINATOR_DOC = "1 - h kappa - h_sigma^2/2: the approximation needs it > 0"


def functions() -> list[CFunction]:
    """Every forward-model function emitted to ``generated/forward.c``."""
    return (_exact_functions() + snow_functions() + [kink_function()] + _paper_functions()
            + _com_functions() + [_pumping_chain_function()])


def _exact_functions() -> list[CFunction]:
    """The exact frictionless model's sigma'' and normal force, and the normal force of any
    model's sigma''."""
    accel = exact_acceleration()
    return [
        make_function(
            "forward_exact",
            "exact frictionless point-mass model: sigma'' and the normal force (physics.md 3)",
            _LOCAL,
            _G,
            [
                ("d2s_dt2", accel, "sigma'' (m/s^2)"),
                ("normal_force_per_mass", normal_force_per_mass(accel),
                 "lambda/m along the ramp normal (m/s^2); the rider leaves the ramp where < 0"),
                ("pumping_power_per_mass", normal_force_per_mass(accel) * n.h_s * n.speed,
                 "dE/dt / m = (lambda/m) h_sigma sigma' (W/kg)"),
                ("com_denominator", 1 - n.h * n.kappa, "1 - h kappa (must stay > 0)"),
            ],
        ),
        make_function(
            "normal_force",
            "normal force per mass for a given sigma'' (any model's trajectory)",
            _LOCAL + [(n.accel, "sigma'' (m/s^2)")],
            _G,
            [("normal_force_per_mass", normal_force_per_mass(n.accel), "lambda/m (m/s^2)"),
             ("pumping_power_per_mass", normal_force_per_mass(n.accel) * n.h_s * n.speed,
              "dE/dt / m = (lambda/m) h_sigma sigma' (W/kg)")],
        ),
    ]


def _paper_functions() -> list[CFunction]:
    """The paper's eq. 3 for every curvature and gravity variant, and its lever at a state."""
    a = 1 - n.h * n.kappa
    denominator = paper_curvature_denominator(n.kappa, n.h, n.h_s)
    result = []
    for curvature in CURVATURES:
        for gravity in GRAVITIES:
            terms = paper_terms(curvature, gravity)
            result.append(
                make_function(
                    f"forward_paper_{curvature}_{gravity}",
                    f"the paper's eq. 3: curvature {curvature}, gravity {gravity}",
                    _POSITION + _LOCAL,
                    _G + _O,
                    [
                        ("d2s_dt2", terms["accel"], "sigma'' (m/s^2)"),
                        ("lever", terms["lever"], _LEVER_DOC),
                        ("com_curvature", terms["com_curvature"], "kappa_p used (1/m)"),
                        ("curvature_denominator", denominator, _DENOMINATOR_DOC),
                        ("com_denominator", a, "1 - h kappa (must stay > 0)"),
                        ("lever_ratio", terms["lever_ratio"], _LEVER_RATIO_DOC),
                    ],
                )
            )
    lever = paper_lever_terms()
    result.append(
        make_function(
            "paper_lever",
            "the paper's lever and curvature denominator at a state of any model's ride",
            _POSITION + [(n.theta, "tangent angle (rad)"), (n.kappa, "curvature (1/m)"),
                         (n.h, "CoM height (m)"), (n.h_s, "dh/dsigma")],
            _O,
            [("lever", lever["lever"], _LEVER_DOC),
             ("lever_ratio", lever["lever_ratio"], _LEVER_RATIO_DOC),
             ("curvature_denominator", denominator, _DENOMINATOR_DOC)],
        )
    )
    return result


def _com_functions() -> list[CFunction]:
    """The CoM state (position, velocity, energy, speed) and the feet path's centre of
    curvature."""
    _, normal = frame(n.theta)
    p_s, _ = com_path_derivatives(n.theta, n.kappa, n.kappa_s, n.h, n.h_s, n.h_ss)
    com = com_position(sp.Matrix([n.x, n.y]), normal, n.h)
    velocity = p_s * n.speed
    return [
        make_function(
            "com_state",
            "CoM position, velocity, energy per mass E/m = |p'|^2/2 + g p_y and speed",
            _POSITION + [(n.theta, "tangent angle (rad)"), (n.kappa, "curvature (1/m)"),
                         (n.h, "CoM height (m)"), (n.h_s, "dh/dsigma"),
                         (n.speed, "dsigma/dt (m/s)")],
            _G,
            [
                ("com_x", com[0], "CoM x (m)"),
                ("com_y", com[1], "CoM y (m)"),
                ("com_vx", velocity[0], "CoM vx (m/s)"),
                ("com_vy", velocity[1], "CoM vy (m/s)"),
                ("energy_per_mass", com_energy_per_mass(dot(velocity, velocity), com[1], n.g),
                 "E/m (J/kg)"),
                ("com_speed", com_speed_per_rate(n.kappa, n.h, n.h_s) * n.speed,
                 "|p'| = |P_sigma| sigma' (m/s)"),
            ],
        ),
        make_function(
            "centre_of_curvature",
            "centre of curvature of the feet path, phi + N/kappa (kappa != 0)",
            _POSITION + [(n.theta, "tangent angle (rad)"), (n.kappa, "curvature (1/m)")],
            [],
            [("centre_x", (sp.Matrix([n.x, n.y]) + normal / n.kappa)[0], "x (m)"),
             ("centre_y", (sp.Matrix([n.x, n.y]) + normal / n.kappa)[1], "y (m)")],
        ),
    ]


def _pumping_chain_function() -> CFunction:
    """The chain rule of a pumping law h(y, s) along the ramp."""
    tangent, _ = frame(n.theta)
    h_sigma, h_sigma_sigma = height_along_path(tangent, n.kappa, n.h_y, n.h_yy, n.h_ys,
                                               n.h_s_partial, n.h_ss_partial)
    return make_function(
        "pumping_chain",
        "chain rule: h(y, s) along the ramp -> dh/dsigma, d2h/dsigma2 (y feet height)",
        [(n.theta, "tangent angle (rad)"), (n.kappa, "curvature (1/m)"),
         (n.h_y, "dh/dy"), (n.h_yy, "d2h/dy2"), (n.h_ys, "d2h/dy ds"),
         (n.h_s_partial, "dh/ds (partial)"), (n.h_ss_partial, "d2h/ds2 (partial)")],
        [],
        [("h_s", h_sigma, "dh/dsigma"), ("h_ss", h_sigma_sigma, "d2h/dsigma2")],
    )

_H_S_BEFORE, _H_S_AFTER = n.real("h_s_before"), n.real("h_s_after")


def kink_impulse() -> dict[str, sp.Expr]:
    """The impulse per mass along the ramp normal and the energy per mass it puts in where
    h_σ jumps (a kink of h): the CoM velocity ``P_σ σ'`` jumps by ``Δh_σ σ' N`` with σ'
    kept (the tangential part ``(1 − hκ)σ'`` does not jump, so the impulse is normal).
    Both depend on σ' and the two slopes only."""
    tangent, normal = frame(n.theta)
    before, after = (com_velocity_per_rate(tangent, normal, n.kappa, n.h, h_s) * n.speed
                     for h_s in (_H_S_BEFORE, _H_S_AFTER))
    jump = after - before
    if sp.simplify(dot(jump, tangent)) != 0:
        raise ArithmeticError("a kink of h changes the CoM velocity along the ramp")
    out = {"impulse": sp.factor(sp.simplify(dot(jump, normal))),
           "energy": sp.factor(sp.simplify((dot(after, after) - dot(before, before)) / 2))}
    local = {n.theta, n.kappa, n.h}
    if any(value.free_symbols & local for value in out.values()):
        raise ArithmeticError("the kink's impulse depends on the ramp's local geometry")
    return out


def kink_function() -> CFunction:
    """``kink_impulse`` for C and Python."""
    kink = kink_impulse()
    return make_function(
        "kink_impulse",
        "where h_sigma jumps: the impulse per mass along the ramp normal and its work",
        [(n.speed, "dsigma/dt at the kink (m/s)"), (_H_S_BEFORE, "dh/dsigma before it"),
         (_H_S_AFTER, "dh/dsigma after it")],
        [],
        [("impulse_per_mass", kink["impulse"], "sigma' (h_s after - h_s before) (m/s)"),
         ("energy_per_mass", kink["energy"],
          "sigma'^2 (h_s after^2 - h_s before^2)/2 (J/kg)")],
    )


_SNOW = [
    (n.mu, "Coulomb friction coefficient of the board on the snow"),
    (n.drag, "drag per mass c = rho C_dA / (2 m) (1/m)"),
    (n.incline, "incline of the pipe's axis below the horizontal beta (rad)"),
]


def gravity_potential(com_y: sp.Expr, axial: sp.Expr) -> sp.Expr:
    """``g (p_y cos β − z sin β)``: the potential per mass on a pipe inclined by β (its axis
    z downhill), the CoM at height p_y in the cross-section."""
    return n.g * (com_y * sp.cos(n.incline) - axial * sp.sin(n.incline))


def snow_functions() -> list[CFunction]:
    """The grown model (physics.md §5): the ride, its energy and the flight."""
    grown = grown_model()
    tangent, normal = frame(n.theta)
    p_s, _ = com_path_derivatives(n.theta, n.kappa, n.kappa_s, n.h, n.h_s, n.h_ss)
    com = com_position(sp.Matrix([n.x, n.y]), normal, n.h)
    velocity = p_s * n.speed
    speed = com_speed_3d()
    energy = speed**2 / 2 + gravity_potential(com[1], n.axial)
    flight_speed = sp.sqrt(n.velocity_x**2 + n.velocity_y**2 + n.velocity_z**2)
    return [
        make_function(
            "forward_snow",
            "exact model with friction, drag and the incline: the 2x2 system solved "
            "(physics.md 5)",
            _LOCAL + [(n.axial_speed, "speed along the pipe dz/dt (m/s)")],
            _G + _SNOW,
            [("d2s_dt2", grown["accel"], "sigma'' (m/s^2)"),
             ("normal_force_per_mass", grown["normal_force"],
              "lambda/m along the ramp normal (m/s^2); the rider leaves the ramp where < 0"),
             ("d2z_dt2", grown["axial_accel"], "z'' (m/s^2)"),
             ("pumping_power_per_mass", grown["pumping_power"],
              "lambda/m h_sigma sigma' (W/kg)"),
             ("friction_power_per_mass", grown["friction_power"],
              "friction power on the CoM per mass (W/kg, <= 0)"),
             ("drag_power_per_mass", grown["drag_power"], "-c |v|^3 (W/kg, <= 0)"),
             ("com_denominator", 1 - n.h * n.kappa, "1 - h kappa (must stay > 0)"),
             ("determinant", grown["determinant"],
              "D + mu h_sigma sigma'/|v_f|: the 2x2 system is singular where it vanishes")],
        ),
        carve_function(),
        carve_junction_function(),
        make_function(
            "snow_state",
            "CoM speed in 3-D and energy per mass e = |v|^2/2 + g (p_y cos beta - z sin beta)",
            _POSITION + [(n.theta, "tangent angle (rad)"), (n.kappa, "curvature (1/m)"),
                         (n.h, "CoM height (m)"), (n.h_s, "dh/dsigma"),
                         (n.speed, "dsigma/dt (m/s)"), (n.axial, "z along the pipe (m)"),
                         (n.axial_speed, "dz/dt (m/s)")],
            _G + [_SNOW[2]],
            [("com_speed", speed, "|v| (m/s)"),
             ("energy_per_mass", energy, "e (J/kg)"),
             ("com_vx", velocity[0], "CoM vx (m/s)"),
             ("com_vy", velocity[1], "CoM vy (m/s)")],
        ),
        make_function(
            "flight_drag_power",
            "drag power per mass in the flight, p' . (-c |v| p') = -c |v|^3 (W/kg, <= 0)",
            [(n.velocity_x, "CoM vx (m/s)"), (n.velocity_y, "CoM vy (m/s)"),
             (n.velocity_z, "CoM vz, along the pipe (m/s)")],
            [_SNOW[1]],
            [("drag_power_per_mass", -n.drag * flight_speed**3, "-c |v|^3 (W/kg)")],
        ),
        landing_function(),
        make_function(
            "gravity_potential",
            "potential per mass g (p_y cos beta - z sin beta); minus its change is the work "
            "of gravity",
            [(n.real("com_y"), "CoM height in the cross-section (m)"),
             (n.axial, "z along the pipe (m)")],
            _G + [_SNOW[2]],
            [("potential_per_mass", gravity_potential(n.real("com_y"), n.axial), "(J/kg)")],
        ),
        make_function(
            "flight_rhs",
            "flight with drag: p'' = (0, -g cos beta, g sin beta) - c |v| p' (physics.md 5)",
            [(n.velocity_x, "CoM vx (m/s)"), (n.velocity_y, "CoM vy (m/s)"),
             (n.velocity_z, "CoM vz, along the pipe (m/s)")],
            _G + _SNOW[1:],
            [("ax", -n.drag * flight_speed * n.velocity_x, "x'' (m/s^2)"),
             ("ay", -n.g * sp.cos(n.incline) - n.drag * flight_speed * n.velocity_y,
              "y'' (m/s^2)"),
             ("az", n.g * sp.sin(n.incline) - n.drag * flight_speed * n.velocity_z,
              "z'' (m/s^2)")],
        ),
    ]


def landing_function() -> CFunction:
    """The landing on a wall (a run, physics.md §6): the snow's impulse along the wall's
    normal N stops the CoM's velocity along N and keeps the rest, so the CoM goes on with
    ``v·T`` along the wall and the same speed along the pipe, and ``½ (v·N)²`` per unit
    mass is lost (T = (cos θ, sin θ), N = (−sin θ, cos θ): the wall where the feet land)."""
    tangent, normal = frame(n.theta)
    velocity = sp.Matrix([n.velocity_x, n.velocity_y])
    along, across = dot(velocity, tangent), dot(velocity, normal)
    return make_function(
        "landing",
        "landing on a wall: the impulse along its normal stops v.N (physics.md 6)",
        [(n.velocity_x, "CoM vx in the wall's frame (m/s)"),
         (n.velocity_y, "CoM vy (m/s)"),
         (n.theta, "tangent angle of the wall where the feet land (rad)")],
        [],
        [("tangential_speed", along, "v.T, the CoM's speed along the wall after (m/s)"),
         ("normal_speed", across, "v.N, stopped by the landing (m/s)"),
         ("energy_loss_per_mass", -across**2 / 2, "-(v.N)^2/2 (J/kg, <= 0)")],
    )


def carve_function() -> CFunction:
    """``forward_carve``: the grown model on a carved line, its first eight outputs in the
    order of ``forward_snow`` (the ride driver takes either)."""
    carve = carve_model()
    return make_function(
        "forward_carve",
        "exact model with friction, drag and the incline on a carved line: the 3x3 "
        "system solved (physics.md 6)",
        _LOCAL + [(n.axial_speed, "speed along the pipe dz/dt (m/s)")],
        _G + _SNOW + [(n.line_cos, "cos of the line angle alpha to the axis"),
                      (n.line_sin, "sin of the line angle alpha (> 0)")],
        [("d2s_dt2", carve["accel"], "sigma'' (m/s^2)"),
         ("normal_force_per_mass", carve["normal_force"],
          "lambda/m along the ramp normal (m/s^2); the rider leaves the ramp where < 0"),
         ("d2z_dt2", carve["axial_accel"], "z'' = sigma'' cos alpha / sin alpha (m/s^2)"),
         ("legs_power_per_mass", carve["pumping_power"],
          "lambda/m h_sigma sigma' + the edge force's power on the CoM (W/kg)"),
         ("friction_power_per_mass", carve["friction_power"],
          "friction power on the CoM per mass (W/kg, <= 0)"),
         ("drag_power_per_mass", carve["drag_power"], "-c |v|^3 (W/kg, <= 0)"),
         ("com_denominator", 1 - n.h * n.kappa, "1 - h kappa (must stay > 0)"),
         ("determinant", carve["determinant"],
          "the 3x3 system's determinant: singular where it vanishes"),
         ("edge_force_per_mass", carve["edge"],
          "epsilon, the edge force along cos alpha T - sin alpha Z (m/s^2)"),
         ("edge_power_per_mass", carve["edge_power"],
          "the edge force's power on the CoM (W/kg)")],
    )


def carve_junction_function() -> CFunction:
    """``carve_junction``: where the curvature jumps (D = 1 − hκ jumps) on a carved line.
    The impulse is the snow's, along the normal N and the edge direction
    ``cos α T − sin α Z``: the CoM's momentum along T changes by the edge's J cos α, along
    Z by −J sin α, and the line holds after as before (z' = σ' cos α / sin α). Solved for
    σ'⁺ and z'⁺; on the free line (no edge) the rule is D⁻σ'⁻ = D⁺σ'⁺."""
    before, after, rate = n.real("D_minus"), n.real("D_plus"), n.real("ds_dt_minus")
    rate_after, impulse = n.real("ds_dt_plus"), n.real("J_edge")
    cot = n.line_cos / n.line_sin
    equations = [after * rate_after - before * rate - impulse * n.line_cos,
                 (rate_after - rate) * cot + impulse * n.line_sin]
    solved = sp.solve(equations, [rate_after, impulse], dict=True)[0]
    new_rate = sp.cancel(solved[rate_after])
    return make_function(
        "carve_junction",
        "a carved line across a curvature jump: the feet's speeds after it (physics.md 6)",
        [(before, "1 - h kappa before the junction"), (after, "1 - h kappa after it"),
         (rate, "sigma' before it (m/s)")],
        [(n.line_cos, "cos of the line angle alpha"), (n.line_sin, "sin of alpha (> 0)")],
        [("ds_dt_plus", new_rate, "sigma' after the junction (m/s)"),
         ("dz_dt_plus", new_rate * cot, "z' after it (m/s), on the line")],
    )
