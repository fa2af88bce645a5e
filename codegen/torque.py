"""The paper's torque functional and its second-order Taylor data (physics.md §4).

In ``x = (x1..x6) = (α_x, α_y, α_x', α_y', α_x'', α_y'')`` for the feet path α(t)::

    v = |α'|,  T = α'/v,  N = M T,  κ = (α' × α'')/v³,
    h = h(α_y),  h_σ = h'(α_y) α_y'/v,
    p = α + h N,  p' = v[(1 − hκ) T + h_σ N],  R = p − O,
    κ_p = κ / (1 − hκ − ½h_σ²)            (the paper's eq. 2, as a curvature)
    τ = (MR, F_g + F_c) = −m g R_x + m |p'| κ_p (R · p')

using ``F_c = m |p'|² κ_p N_p = m |p'| κ_p M p'`` and ``(MR, Mp') = R · p'``.
α'' enters only through κ, so ``∂²τ/∂α''²`` has rank one (null direction α').

The pumping law is kept symbolic as ``h(α_y)``; emitted code takes its derivatives
``h0..h4`` = h, h', h'', h''', h'''' at α_y as inputs, so one compiled model serves
every pumping law.
"""

from __future__ import annotations

import functools

import sympy as sp

from codegen import notation as n
from codegen.emit import CFunction, make_function
from codegen.geometry import (
    com_curvature_paper,
    com_position,
    com_speed_per_rate,
    com_velocity_per_rate,
    curvature_of,
    dot,
    frame_of_velocity,
    height_along_path,
    paper_curvature_denominator,
    torque_radius,
)
from codegen.program import Program

height_law = sp.Function("h", real=True)

PARAMS = [
    (n.mass, "rider mass (kg)"),
    (n.g, "gravitational acceleration (m/s^2)"),
    (n.origin_x, "x of the torque origin O (m)"),
    (n.origin_y, "y of the torque origin O (m)"),
]
X_DOC = ["alpha_x (m)", "alpha_y (m)", "alpha_x' (m/s)", "alpha_y' (m/s)",
         "alpha_x'' (m/s^2)", "alpha_y'' (m/s^2)"]


def kinematics(xs=n.x_paper, h_of_y=None) -> dict[str, sp.Expr | sp.Matrix]:
    """Return the intermediate quantities of τ as expressions in ``xs``."""
    x1, x2, x3, x4, x5, x6 = xs
    h = height_law(x2) if h_of_y is None else h_of_y
    velocity = sp.Matrix([x3, x4])
    tangent, normal, speed = frame_of_velocity(velocity)
    curvature = curvature_of(velocity, sp.Matrix([x5, x6]))
    h_sigma, _ = height_along_path(tangent, curvature, sp.diff(h, x2))
    com = com_position(sp.Matrix([x1, x2]), normal, h)
    com_velocity = speed * com_velocity_per_rate(tangent, normal, curvature, h, h_sigma)
    radius = torque_radius(com, n.origin_x, n.origin_y)
    com_speed = speed * com_speed_per_rate(curvature, h, h_sigma)
    com_curvature = com_curvature_paper(curvature, h, h_sigma)
    tau = -n.mass * n.g * radius[0] + n.mass * com_speed * com_curvature * dot(radius, com_velocity)
    return {
        "speed": speed,
        "curvature": curvature,
        "h": h,
        "h_sigma": h_sigma,
        "com": com,
        "com_velocity": com_velocity,
        "radius": radius,
        "com_curvature": com_curvature,
        "tau": tau,
    }


def torque_expression(xs=n.x_paper, h_of_y=None) -> sp.Expr:
    """τ(x1..x6) with the pumping law ``h(α_y)`` (an undefined function by default)."""
    return kinematics(xs, h_of_y)["tau"]


def replace_height_law(expr: sp.Expr, argument: sp.Symbol, order: int = 4) -> sp.Expr:
    """Replace ``h(arg)`` and its derivatives by the symbols ``h0..h{order}``."""
    mapping = {}
    for k in range(order, 0, -1):
        mapping[sp.Derivative(height_law(argument), (argument, k))] = n.h_derivs[k]
    mapping[height_law(argument)] = n.h_derivs[0]
    return expr.xreplace(mapping)


@functools.cache
def taylor_data() -> tuple[sp.Expr, list[sp.Expr], list[list[sp.Expr]]]:
    """Value, gradient and Hessian of τ at the expansion point ``a1..a6``.

    Expressions in ``a1..a6`` and ``h0..h3`` (derivatives of h at ``a2``).
    """
    xs = n.x_paper
    tau = torque_expression(xs)
    gradient = [sp.diff(tau, xi) for xi in xs]
    hessian = [[sp.diff(gradient[i], xs[j]) if j >= i else None for j in range(6)]
               for i in range(6)]
    for i in range(6):
        for j in range(i):
            hessian[i][j] = hessian[j][i]
    at_a = dict(zip(xs, n.a_paper))

    def at_point(e: sp.Expr) -> sp.Expr:
        return replace_height_law(e, xs[1]).xreplace(at_a)

    return at_point(tau), [at_point(e) for e in gradient], [[at_point(e) for e in row]
                                                             for row in hessian]


def polynomial_coefficients(value, gradient, hessian,
                            point) -> list[tuple[tuple[int, ...], sp.Expr]]:
    """Expand ``value + g·(x−a) + ½(x−a)ᵀH(x−a)`` into monomials of ``x1..x6``.

    Returns 28 pairs ``(exponents, coefficient)``: the constant, the six ``x_i`` and the
    21 products ``x_i x_j`` (i ≤ j), in that order.
    """
    a = list(point)
    constant = value - sum(gradient[i] * a[i] for i in range(6)) + sum(
        hessian[i][j] * a[i] * a[j] for i in range(6) for j in range(6)) / 2
    result: list[tuple[tuple[int, ...], sp.Expr]] = [((0,) * 6, constant)]
    for i in range(6):
        linear = gradient[i] - sum(hessian[i][j] * a[j] for j in range(6))
        exps = [0] * 6
        exps[i] = 1
        result.append((tuple(exps), linear))
    for i in range(6):
        for j in range(i, 6):
            exps = [0] * 6
            exps[i] += 1
            exps[j] += 1
            coefficient = hessian[i][i] / 2 if i == j else hessian[i][j]
            result.append((tuple(exps), coefficient))
    return result


def monomial_name(exponents: tuple[int, ...]) -> str:
    """Name a monomial in the paper's notation: ``1``, ``x3``, ``x1*x3``, ``x6^2``."""
    factors = []
    for i, e in enumerate(exponents):
        if e == 1:
            factors.append(f"x{i + 1}")
        elif e == 2:
            factors.append(f"x{i + 1}^2")
    return "*".join(factors) if factors else "1"


def taylor_polynomial(value, gradient, hessian, point, xs=n.x_paper) -> sp.Expr:
    """The Taylor polynomial as an expression in ``xs``."""
    total = sp.S.Zero
    for exponents, coefficient in polynomial_coefficients(value, gradient, hessian, point):
        monomial = sp.Mul(*[xi**e for xi, e in zip(xs, exponents)])
        total += coefficient * monomial
    return total


def taylor_el_coefficients(gradient, hessian, point):
    """Coefficient matrices of the Euler-Lagrange equations of the Taylor polynomial.

    For ``τ_T = c + gᵀ(x−a) + ½(x−a)ᵀH(x−a)`` with blocks ``H_jk`` (j, k = 0, 1, 2 for
    α, α', α''), ``Σ_j (−d/dt)^j ∂τ_T/∂α^(j) = Σ_n A_n α^(n) + b`` with
    ``A_n = Σ_{j+k=n} (−1)^j H_jk`` and ``b = g_0 − Σ_k H_0k a_k``.
    Returns ``[A0..A4]`` (2×2 nested lists) and ``b`` (2).
    """
    def block(j, k):
        return [[hessian[2 * j + r][2 * k + c] for c in range(2)] for r in range(2)]

    matrices = []
    for order in range(5):
        total = [[sp.S.Zero, sp.S.Zero], [sp.S.Zero, sp.S.Zero]]
        for j in range(3):
            k = order - j
            if 0 <= k <= 2:
                b_jk = block(j, k)
                for r in range(2):
                    for c in range(2):
                        total[r][c] += (-1) ** j * b_jk[r][c]
        matrices.append(total)
    constant = [gradient[r] - sum(hessian[r][k] * point[k] for k in range(6)) for r in range(2)]
    return matrices, constant


def functions() -> list[CFunction]:
    """The torque functions emitted to ``generated/torque.c``."""
    xs = n.x_paper
    kin = kinematics(xs)
    inputs_x = [(xi, doc) for xi, doc in zip(xs, X_DOC)]
    h_inputs = [(n.h_derivs[0], "h(alpha_y) (m)"), (n.h_derivs[1], "h'(alpha_y)")]
    torque_outputs = [
        ("tau", kin["tau"], "the paper's torque about O (N m)"),
        ("com_x", kin["com"][0], "CoM x = p_x (m)"),
        ("com_y", kin["com"][1], "CoM y = p_y (m)"),
        ("com_vx", kin["com_velocity"][0], "p_x' (m/s)"),
        ("com_vy", kin["com_velocity"][1], "p_y' (m/s)"),
        ("curvature", kin["curvature"], "kappa of the feet path (1/m)"),
        ("curvature_denominator",
         paper_curvature_denominator(kin["curvature"], kin["h"], kin["h_sigma"]),
         "1 - h kappa - h_sigma^2/2 (tau is singular where it vanishes)"),
    ]
    torque_outputs = [(name, replace_height_law(e, xs[1]), d) for name, e, d in torque_outputs]

    value, gradient, hessian = taylor_data()
    a_inputs = [(ai, f"expansion point: {doc}") for ai, doc in zip(n.a_paper, X_DOC)]
    h_at_a = [(n.h_derivs[k], f"h^({k}) at a2") for k in range(4)]
    taylor_program = Program.from_cse([value, *gradient, *[e for row in hessian for e in row]])
    names = ["value"] + [f"gradient_{i + 1}" for i in range(6)] + [
        f"hessian_{i + 1}{j + 1}" for i in range(6) for j in range(6)]

    v_sym = sp.Symbol("T0", real=True)
    g_syms = [sp.Symbol(f"T{1 + i}", real=True) for i in range(6)]
    h_syms = [[sp.Symbol(f"T{7 + 6 * i + j}", real=True) for j in range(6)] for i in range(6)]
    coefficients = polynomial_coefficients(v_sym, g_syms, h_syms, n.a_paper)
    matrices, constant = taylor_el_coefficients(g_syms, h_syms, n.a_paper)
    data_symbols = [v_sym, *g_syms, *[s for row in h_syms for s in row]]
    poly_program = Program.from_cse([c for _, c in coefficients])
    el_outputs = [m[r][c] for m in matrices for r in range(2) for c in range(2)] + constant
    el_program = Program.from_cse(el_outputs)
    el_names = [(f"A{k}_{'xy'[r]}{'xy'[c]}", f"coefficient of alpha^({k}) in EL row {'xy'[r]}")
                for k in range(5) for r in range(2) for c in range(2)]
    el_names += [("b_x", "constant of EL row x"), ("b_y", "constant of EL row y")]
    data = make_function(
        "taylor_data",
        "value, gradient (6) and Hessian (6x6, row-major) of tau at a",
        a_inputs + h_at_a, PARAMS, program=taylor_program,
        output_ports=[(nm, "Taylor datum of tau at a") for nm in names],
    )
    return [
        make_function("torque", "the paper's torque tau(x1..x6) and the CoM kinematics",
                      inputs_x + h_inputs, PARAMS, torque_outputs),
        data,
        make_function(
            "taylor_polynomial",
            "the 28 coefficients of the expanded Taylor polynomial in x1..x6",
            a_inputs + h_at_a, PARAMS, program=poly_program,
            output_ports=[(monomial_name(e), "coefficient") for e, _ in coefficients],
            precomputed=(data, data_symbols),
        ),
        make_function(
            "taylor_el_coefficients",
            "Euler-Lagrange equations of the Taylor polynomial: sum_k A_k alpha^(k) + b = 0",
            a_inputs + h_at_a, PARAMS, program=el_program, output_ports=el_names,
            precomputed=(data, data_symbols),
        ),
    ]
