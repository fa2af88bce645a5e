"""The paper's variational problem in speed-and-heading form (physics.md §4).

The torque τ(α, α', α'') sees α'' only through the curvature κ, so its Euler-Lagrange
equations (4), (5) cannot be solved for α''''. Writing the feet velocity as
``α' = v (cos θ, sin θ)`` and ``κ = θ'/v`` turns τ into a function of the *reduced*
variables (docs/variational.md §2)::

    Λ(α, θ, v, κ) = −m g R_x + m v² G(α, θ, κ),
    G = S κ ℓ / D,  S = √((1 − hκ)² + h_σ²),  D = 1 − hκ − ½h_σ²,
    ℓ = (1 − hκ) R·T + h_σ R·N  (the lever: R·p' = v ℓ),
    h = h(α_y),  h_σ = h'(α_y) sin θ,  R = α + hN − O.

With ``q = (α_x, α_y, θ)`` as coordinates, the velocity constraint ``α'·N(θ) = 0``
(multiplier μ) and ``A = Λ_κ/v``, ``P = Λ_v − κA``, the Euler-Lagrange equations are the
first-order system in ``y = (α_x, α_y, θ, v, κ, μ)``::

    α' = v T,   θ' = v κ,
    A' = Λ_θ − μ v,              (θ equation)
    P' = μ v κ + Λ_α·T,          (α equation, along T)
    μ' = Λ_α·N − P v κ,          (α equation, along N)

where the middle two are linear in ``(v', κ')``: ``M (v', κ')ᵀ = r`` with
``M = ∂(A, P)/∂(v, κ)`` (the *pencil*; ``det M = −v · det ∂²Λ/∂(v, θ')²``, minus v
times the reduced Legendre determinant). The momenta of the original problem are
``p1 = P T + μ N`` and ``p2 = (Λ_κ/v²) N``; its free-end quantity ``τ − p1·α' − p2·α''``
is ``Λ − vΛ_v = −m g R_x − m v² G``.

h depends on α_y only: derivatives in α_y run through ``h0..h4`` (``dh_k/dα_y = h_{k+1}``).
Jacobians are taken after CSE by forward mode (:meth:`codegen.program.Program.differentiate`).
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

import sympy as sp

from codegen import notation as n
from codegen.emit import CFunction, make_function
from codegen.forward import exact_acceleration
from codegen.geometry import (
    along_com_path,
    com_curvature_paper,
    com_position,
    com_speed_per_rate,
    com_velocity_per_rate,
    frame,
    height_along_path,
    torque_radius,
)
from codegen.program import Program
from codegen.torque import PARAMS

mu = n.real("mu")
#: The reduced state y, in order.
STATE = (n.x, n.y, n.theta, n.speed, n.kappa, mu)
STATE_NAMES = ("alpha_x", "alpha_y", "theta", "v", "kappa", "mu")
STATE_DOC = (
    "feet x = alpha_x (m)",
    "feet y = alpha_y (m)",
    "tangent angle theta of the feet path (rad)",
    "feet speed v = |alpha'| (m/s)",
    "curvature kappa of the feet path (1/m)",
    "multiplier mu of the constraint alpha'.N = 0 (N s)",
)
H = n.h_derivs


def _h_inputs(count: int) -> list[tuple[sp.Symbol, str]]:
    return [(H[k], f"h^({k})(alpha_y)") for k in range(count)]


def _state_inputs(count: int = 6) -> list[tuple[sp.Symbol, str]]:
    return list(zip(STATE[:count], STATE_DOC[:count]))


def seed_for(symbol: sp.Symbol) -> dict[sp.Symbol, sp.Expr]:
    """Forward-mode seed of ∂/∂symbol; for α_y it carries the chain h_k → h_{k+1}."""
    if symbol == n.y:
        return {n.y: sp.S.One, **{H[k]: H[k + 1] for k in range(4)}}
    return {symbol: sp.S.One}


def partial(expr: sp.Expr, symbol: sp.Symbol) -> sp.Expr:
    """∂expr/∂symbol with h0..h3 following α_y (plain ``sympy.diff`` otherwise)."""
    return sum((sp.diff(expr, s) * d for s, d in seed_for(symbol).items()), sp.S.Zero)


@functools.cache
def lagrangian() -> dict[str, sp.Expr]:
    """Λ and its ingredients in the reduced variables (x, y, θ, v, κ) and h0, h1."""
    x, y, theta, v, kappa = STATE[:5]
    h, dh = H[0], H[1]
    tangent, normal = frame(theta)
    h_sigma, _ = height_along_path(tangent, kappa, dh)
    com = com_position(sp.Matrix([x, y]), normal, h)
    radius = torque_radius(com, n.origin_x, n.origin_y)
    lever = along_com_path(radius, tangent, normal, kappa, h, h_sigma)
    g_factor = (com_speed_per_rate(kappa, h, h_sigma) * com_curvature_paper(kappa, h, h_sigma)
                * lever)
    lam = -n.mass * n.g * radius[0] + n.mass * v**2 * g_factor
    com_velocity = v * com_velocity_per_rate(tangent, normal, kappa, h, h_sigma)
    return {"Lambda": lam, "G": g_factor, "lever": lever, "com_x": com[0], "com_y": com[1],
            "com_vx": com_velocity[0], "com_vy": com_velocity[1],
            "cos": tangent[0], "sin": tangent[1]}


@functools.cache
def reduced_equations() -> dict[str, object]:
    """The pencil ``M``, the right side ``r``, μ', and the momenta, symbolically.

    Uses ``Λ = −m g R_x + m v² G`` so that every power of v is explicit:
    ``A = m v G_κ``, ``P = m v (2G − κG_κ)``,
    ``M = m [[G_κ, v G_κκ], [2G − κG_κ, v (G_κ − κG_κκ)]]``.
    """
    parts = lagrangian()
    lam, g_factor = parts["Lambda"], parts["G"]
    x, y, theta, v, kappa, _ = STATE
    cos, sin = parts["cos"], parts["sin"]
    m = n.mass
    g_k = sp.diff(g_factor, kappa)
    g_kk = sp.diff(g_k, kappa)
    b_factor = 2 * g_factor - kappa * g_k  # P = m v b

    def along_path(expr):  # ∇_z expr · (cos θ, sin θ, κ) = (d/dt expr at fixed v, κ)/v
        return sum((partial(expr, s) * d for s, d in zip((x, y, theta), (cos, sin, kappa))),
                   sp.S.Zero)

    lam_x, lam_y = partial(lam, x), partial(lam, y)
    pencil = [[m * g_k, m * v * g_kk], [m * b_factor, m * v * (g_k - kappa * g_kk)]]
    r = [partial(lam, theta) - mu * v - m * v**2 * along_path(g_k),
         mu * v * kappa + lam_x * cos + lam_y * sin - m * v**2 * along_path(b_factor)]
    mu_dot = -lam_x * sin + lam_y * cos - m * v**2 * kappa * b_factor
    lam_k = m * v**2 * g_k
    hess_ww = m * g_kk
    hess_vw = m * (g_k - kappa * g_kk)
    hess_vv = m * (2 * g_factor - 2 * kappa * g_k + kappa**2 * g_kk)
    return {
        "z_dot": (v * cos, v * sin, v * kappa), "pencil": pencil, "r": r, "mu_dot": mu_dot,
        "A": m * v * g_k, "P": m * v * b_factor, "Lambda_kappa": lam_k,
        "p1": (m * v * b_factor * cos - mu * sin, m * v * b_factor * sin + mu * cos),
        "p2": (-m * g_k * sin, m * g_k * cos),
        "free_end": -n.mass * n.g * (parts["com_x"] - n.origin_x) - m * v**2 * g_factor,
        "hessian": (hess_vv, hess_vw, hess_ww),
        "legendre_det": m**2 * (2 * g_factor * g_kk - g_k**2),
        "pencil_det": m**2 * v * (g_k**2 - 2 * g_factor * g_kk),
    }


def with_jacobian(outputs: Sequence[sp.Expr], variables: Sequence[sp.Symbol],
                  prefix: str = "w", symbolic: Sequence[sp.Symbol] = ()) -> Program:
    """A program computing ``outputs`` then ``∂outputs_i/∂variables_j`` (row-major).

    Columns of the variables in ``symbolic`` are differentiated before CSE with
    ``sympy.diff`` (which cancels structurally equal terms exactly: the κ-derivatives
    of the pencil would otherwise carry avoidable round-off); the others by one
    forward-mode pass each over the common subexpressions; α_y carries the chain rule
    through h0..h3.
    """
    exact = {(i, j): sp.diff(out, variable) for j, variable in enumerate(variables)
             if variable in symbolic for i, out in enumerate(outputs)}
    keys = sorted(exact)
    base = Program.from_cse(list(outputs) + [exact[k] for k in keys], prefix=prefix)
    values = dict(zip(keys, base.outputs[len(outputs):]))
    originals = base.outputs[:len(outputs)]
    assignments = list(base.assignments)
    for j, variable in enumerate(variables):
        if variable in symbolic:
            continue
        derived, column = base.differentiate(seed_for(variable), prefix=f"{prefix}d{j}_",
                                             outputs=originals)
        assignments += derived.assignments[len(base.assignments):]
        values.update({(i, j): c for i, c in enumerate(column)})
    jacobian = [values[(i, j)] for i in range(len(outputs)) for j in range(len(variables))]
    return Program(tuple(assignments), tuple(originals) + tuple(jacobian)).pruned()


def _jacobian_ports(names: Sequence[str], variables: Sequence[str]) -> list[tuple[str, str]]:
    return [(f"d_{o}_d_{v}", f"d {o} / d {v}") for o in names for v in variables]


PENCIL_NAMES = ("M11", "M12", "M21", "M22", "r1", "r2", "dmu_dt")


@functools.cache
def pencil_program() -> Program:
    """M, r, μ' and their derivatives in y: 7 values, then 7×6 (row-major)."""
    eq = reduced_equations()
    (m11, m12), (m21, m22) = eq["pencil"]
    return with_jacobian([m11, m12, m21, m22, *eq["r"], eq["mu_dot"]], list(STATE),
                         symbolic=(n.speed, n.kappa, mu))


def rhs_program() -> Program:
    """f and ∂f/∂y from the pencil program, by the chain rule on ``Y = M⁻¹ r``.

    ``∂Y/∂y_j = M⁻¹ (∂r/∂y_j − (∂M/∂y_j) Y)``; the kinematic rows are differentiated
    directly.
    """
    base = pencil_program()
    names = sp.numbered_symbols("q", real=True)
    assignments = list(base.assignments)

    def name(expr: sp.Expr) -> sp.Symbol:
        symbol = next(names)
        assignments.append((symbol, expr))
        return symbol

    out = [name(e) for e in base.outputs]
    m11, m12, m21, m22, r1, r2, mu_dot = out[:7]
    d = {(i, j): out[7 + 6 * i + j] for i in range(7) for j in range(6)}
    inverse_det = name(1 / (m11 * m22 - m12 * m21))
    dv = name((m22 * r1 - m12 * r2) * inverse_det)
    dk = name((m11 * r2 - m21 * r1) * inverse_det)
    _, _, theta, v, kappa, _ = STATE
    cos, sin = name(sp.cos(theta)), name(sp.sin(theta))
    f = [v * cos, v * sin, v * kappa, dv, dk, mu_dot]
    jac: list[sp.Expr] = []
    kinematic = [[0, 0, -v * sin, cos, 0, 0], [0, 0, v * cos, sin, 0, 0],
                 [0, 0, 0, kappa, v, 0]]
    for row in kinematic:
        jac += [sp.sympify(e) for e in row]
    rows_v, rows_k = [], []
    for j in range(6):
        s1 = name(d[(4, j)] - d[(0, j)] * dv - d[(1, j)] * dk)
        s2 = name(d[(5, j)] - d[(2, j)] * dv - d[(3, j)] * dk)
        rows_v.append((m22 * s1 - m12 * s2) * inverse_det)
        rows_k.append((m11 * s2 - m21 * s1) * inverse_det)
    jac += rows_v + rows_k + [d[(6, j)] for j in range(6)]
    return Program(tuple(assignments), tuple(f + jac)).pruned()


RHS_NAMES = tuple(f"d{name}_dt" for name in STATE_NAMES)

#: The feet speed's rate v' = dv/dt, an input of the feet jet.
SPEED_RATE = n.real("dv_dt")


def feet_jet() -> dict[str, sp.Matrix]:
    """The feet velocity α' = v T(θ) and acceleration α'' = dα'/dt of a reduced state,
    by the chain rule with θ' = vκ (κ = θ'/v) and v' given: ``α'' = v' T + v² κ N``."""
    _, _, theta, v, kappa, _ = STATE
    tangent, _ = frame(theta)
    velocity = v * tangent
    rates = {theta: v * kappa, v: SPEED_RATE}
    acceleration = velocity.applyfunc(
        lambda e: sum((sp.diff(e, s) * r for s, r in rates.items()), sp.S.Zero))
    return {"velocity": velocity, "acceleration": acceleration}


def feet_jet_function() -> CFunction:
    """``feet_jet`` for Python: x = (α, α', α'') from the reduced state and v'."""
    jet = feet_jet()
    velocity, acceleration = jet["velocity"], jet["acceleration"]
    return make_function(
        "var_feet_jet",
        "the feet velocity alpha' = v T and acceleration alpha'' = v' T + v^2 kappa N of a "
        "reduced state",
        [(n.theta, STATE_DOC[2]), (n.speed, STATE_DOC[3]), (n.kappa, STATE_DOC[4]),
         (SPEED_RATE, "rate dv/dt of the feet speed (m/s^2)")],
        [],
        [("feet_vx", velocity[0], "feet velocity x (m/s)"),
         ("feet_vy", velocity[1], "feet velocity y (m/s)"),
         ("feet_ax", acceleration[0], "feet acceleration x (m/s^2)"),
         ("feet_ay", acceleration[1], "feet acceleration y (m/s^2)")])


def baseline_circle() -> dict[str, sp.Expr]:
    """The unpumped ride on the baseline quarter pipe: feet on the circle of radius R about
    (centre_x, centre_y), tangent angle θ from its bottom, h constant (0 < h < R), CoM
    speed v0 at θ = 0, under the exact model (the paper's coincides there).

    The forward model's σ'' with κ = 1/R, h_σ = 0 and σ = Rθ gives θ''(θ); its first
    integral θ'² = θ'(0)² + 2∫₀^θ θ'' dθ the speeds (CoM speed (1 − h/R)σ', the CoM path's
    |P_σ| on the circle); ``least_speed`` is the v0 whose kinetic energy the climb to the
    lip θ = π/2 takes (θ' vanishes there).
    """
    radius, v0 = n.real("radius"), n.real("v0")
    centre = sp.Matrix([n.real("centre_x"), n.real("centre_y")])
    circle = {n.kappa: 1 / radius, n.kappa_s: 0, n.h_s: 0, n.h_ss: 0}
    tangent, normal = frame(n.theta)
    per_rate = sp.trigsimp(com_velocity_per_rate(tangent, normal, 1 / radius, n.h, 0)
                           .dot(tangent))  # |P_σ| along T: the CoM moves along T
    theta_accel = sp.simplify(exact_acceleration().xreplace(circle) / radius)
    angle = sp.Dummy("angle", real=True)
    rate_squared = ((v0 / (radius * per_rate)) ** 2
                    + 2 * sp.integrate(theta_accel.xreplace({n.theta: angle}), (angle, 0, n.theta)))
    # v0² less the factored loss of kinetic energy: no cancellation of large terms.
    loss = sp.factor(sp.expand((radius * per_rate) ** 2 * rate_squared - v0**2))
    com_speed_squared = v0**2 + loss
    com_speed = sp.sqrt(sp.Max(com_speed_squared, 0))
    if v0 in loss.free_symbols:
        raise ArithmeticError("the circle's loss of kinetic energy depends on v0")
    arm = sp.expand(radius * per_rate)  # R − h: the CoM's distance from the centre
    feet_speed = radius * com_speed / arm
    return {
        "feet": centre - radius * normal,
        "theta_accel": theta_accel, "com_speed": com_speed, "feet_speed": feet_speed,
        "least_speed": sp.sqrt(-loss.subs(n.theta, sp.pi / 2)),
        "params": (n.g, radius, n.h, v0, centre[0], centre[1]),
    }


def baseline_function() -> CFunction:
    """``baseline_circle`` for Python (the variational solver's default end time and
    first guess)."""
    ride = baseline_circle()
    docs = ("gravitational acceleration (m/s^2)", "radius R of the circle (m)",
            "CoM height h, constant (m), 0 < h < R", "CoM speed at the bottom (m/s)",
            "centre x (m)", "centre y (m)")
    tangent, normal = frame(n.theta)
    radius, feet_speed = ride["params"][1], ride["feet_speed"]
    feet_acceleration = (radius * ride["theta_accel"] * tangent
                         + feet_speed**2 / radius * normal)
    return make_function(
        "baseline_circle",
        "the unpumped exact ride on a circular quarter pipe at tangent angle theta",
        [(n.theta, "tangent angle from the bottom of the circle (rad)")],
        list(zip(ride["params"], docs)),
        [("feet_x", ride["feet"][0], "feet x (m)"), ("feet_y", ride["feet"][1], "feet y (m)"),
         ("theta_rate", feet_speed / radius, "dtheta/dt (1/s)"),
         ("theta_accel", ride["theta_accel"], "d2theta/dt2 (1/s^2)"),
         ("com_speed", ride["com_speed"], "CoM speed (m/s); 0 where the ride turned back"),
         ("feet_speed", feet_speed, "dsigma/dt (m/s)"),
         ("feet_vx", feet_speed * tangent[0], "feet velocity x (m/s)"),
         ("feet_vy", feet_speed * tangent[1], "feet velocity y (m/s)"),
         ("feet_ax", feet_acceleration[0], "feet acceleration x (m/s^2)"),
         ("feet_ay", feet_acceleration[1], "feet acceleration y (m/s^2)"),
         ("least_speed", ride["least_speed"], "the least v0 that reaches theta = pi/2 (m/s)")])


def functions() -> list[CFunction]:
    """The variational functions emitted to ``generated/variational.c``."""
    eq = reduced_equations()
    parts = lagrangian()
    state, names = list(STATE), list(STATE_NAMES)

    hess_vv, hess_vw, hess_ww = eq["hessian"]
    lagrangian_outputs = [
        ("Lambda", parts["Lambda"], "tau in reduced variables (N m)"),
        ("free_end", eq["free_end"], "tau - p1.alpha' - p2.alpha'' = Lambda - v Lambda_v"),
        ("p1_x", eq["p1"][0], "momentum p1 = P T + mu N, x"),
        ("p1_y", eq["p1"][1], "momentum p1, y"),
        ("p2_x", eq["p2"][0], "momentum p2 = (Lambda_kappa / v^2) N, x"),
        ("p2_y", eq["p2"][1], "momentum p2, y"),
        ("hess_vv", hess_vv, "d2 Lambda / dv2 at fixed theta'"),
        ("hess_vw", hess_vw, "d2 Lambda / dv dtheta'"),
        ("hess_ww", hess_ww, "d2 Lambda / dtheta'2"),
        ("legendre_det", eq["legendre_det"],
         "det of the Hessian in (v, theta'); the system is singular where it vanishes"),
        ("pencil_det", eq["pencil_det"], "det M = -v * legendre_det"),
        ("lever", parts["lever"], "(1 - h kappa) R.T + h_sigma R.N, so that R.p' = v lever"),
        ("G", parts["G"], "Lambda = -m g R_x + m v^2 G"),
    ]
    boundary_exprs = [parts["com_x"], parts["com_y"], parts["com_vx"], parts["com_vy"],
                      eq["free_end"]]
    boundary_names = ["com_x", "com_y", "com_vx", "com_vy", "free_end"]
    return [
        make_function(
            "var_lagrangian",
            "reduced torque Lambda(alpha, theta, v, kappa), momenta, free-end quantity, "
            "Legendre data",
            _state_inputs() + _h_inputs(2), PARAMS, lagrangian_outputs),
        make_function(
            "var_rhs",
            "Euler-Lagrange equations of tau as the first-order system y' = f(y) in "
            "y = (alpha_x, alpha_y, theta, v, kappa, mu), and df/dy (row-major)",
            _state_inputs() + _h_inputs(4), PARAMS,
            program=rhs_program(),
            output_ports=[(nm, f"component of f: {doc}") for nm, doc in zip(RHS_NAMES, STATE_DOC)]
            + _jacobian_ports(RHS_NAMES, names)),
        make_function(
            "var_pencil",
            "the pencil M (v', kappa')^T = r of the reduced system, mu', and their "
            "derivatives in y (row-major), for its singular points",
            _state_inputs() + _h_inputs(4), PARAMS,
            program=pencil_program(),
            output_ports=[(nm, "pencil entry") for nm in PENCIL_NAMES]
            + _jacobian_ports(PENCIL_NAMES, names)),
        make_function(
            "var_boundary",
            "CoM position and velocity, free-end quantity, and their derivatives in "
            "(alpha_x, alpha_y, theta, v, kappa) (row-major)",
            _state_inputs(5) + _h_inputs(3), PARAMS,
            program=with_jacobian(boundary_exprs, state[:5], symbolic=(n.speed, n.kappa)),
            output_ports=[(nm, "boundary quantity") for nm in boundary_names]
            + _jacobian_ports(boundary_names, names[:5])),
        baseline_function(),
        feet_jet_function(),
    ]
