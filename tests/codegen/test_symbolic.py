"""The symbolic stage: Euler-Lagrange builder, derivatives after CSE, Taylor algebra."""

from __future__ import annotations

import sympy as sp
from sympy.calculus.euler import euler_equations

from codegen import notation as n
from codegen.euler_lagrange import (
    Jet,
    boundary_program,
    euler_lagrange_naive,
    euler_lagrange_program,
)
from codegen.program import Program
from codegen.torque import (
    kinematics,
    polynomial_coefficients,
    taylor_el_coefficients,
    taylor_polynomial,
)


def _jet(order: int):
    t = sp.Symbol("t")
    q = [sp.Function("q1")(t), sp.Function("q2")(t)]
    names = [[sp.Symbol(f"q{k}_{j}") for j in range(order + 1)] for k in (1, 2)]
    to_functions = {names[k][j]: sp.diff(q[k], t, j) for k in range(2) for j in range(order + 1)}
    return t, q, Jet(tuple(tuple(c) for c in names)), to_functions


SMALL_INTEGRANDS = [
    lambda a, b: a[2] ** 2 * sp.sin(b[0]) + a[1] * b[1] ** 3 + sp.exp(a[0]) * b[2],
    lambda a, b: sp.sqrt(1 + a[1] ** 2 + b[1] ** 2) * (a[2] * b[1] - b[2] * a[1]),
    lambda a, b: (a[0] * b[2] - a[2]) ** 2 / (1 + b[0] ** 2) + sp.cos(a[1] * b[1]),
]


def test_euler_lagrange_builders_match_sympy_euler_equations():
    t, q, jet, to_functions = _jet(4)
    for build in SMALL_INTEGRANDS:
        lagrangian = build(jet.variables[0], jet.variables[1])
        reference = euler_equations(lagrangian.xreplace(to_functions), q, t)
        naive = euler_lagrange_naive(lagrangian, jet, 2)
        program = euler_lagrange_program(lagrangian, jet, 2).expand()
        for k in range(2):
            expected = reference[k].lhs
            assert sp.simplify(naive[k].xreplace(to_functions) - expected) == 0
            assert sp.simplify(program[k].xreplace(to_functions) - expected) == 0


def test_third_order_integrand():
    t, q, jet, to_functions = _jet(6)
    lagrangian = jet.variables[0][3] ** 2 * jet.variables[1][0] + jet.variables[1][3] * \
        jet.variables[0][1] ** 2
    reference = euler_equations(lagrangian.xreplace(to_functions), q, t)
    program = euler_lagrange_program(lagrangian, jet, 3).expand()
    for k in range(2):
        assert sp.simplify(program[k].xreplace(to_functions) - reference[k].lhs) == 0


def test_boundary_program_momenta():
    t, q, jet, to_functions = _jet(4)
    lagrangian = SMALL_INTEGRANDS[0](jet.variables[0], jet.variables[1])
    p1x, p1y, p2x, p2y, free_end = boundary_program(lagrangian, jet).expand()
    for k, (p1, p2) in enumerate(((p1x, p2x), (p1y, p2y))):
        chain = jet.variables[k]
        assert sp.simplify(p2 - sp.diff(lagrangian, chain[2])) == 0
        expected = sp.diff(lagrangian, chain[1]) - jet.total_derivative(
            sp.diff(lagrangian, chain[2]))
        assert sp.simplify(p1 - expected) == 0
    expected_h = lagrangian - sum(
        p * jet.variables[k][j] for k, (p, j) in enumerate(((p1x, 1), (p1y, 1))))
    expected_h -= p2x * jet.variables[0][2] + p2y * jet.variables[1][2]
    assert sp.simplify(free_end - expected_h) == 0


def test_free_end_quantity_is_conserved_on_extremals():
    """d/dt (L − p1·q' − p2·q'') = Σ E_k q_k' for an autonomous L (an identity)."""
    _, _, jet, _ = _jet(4)
    lagrangian = SMALL_INTEGRANDS[1](jet.variables[0], jet.variables[1])
    free_end = boundary_program(lagrangian, jet).expand()[-1]
    residuals = euler_lagrange_naive(lagrangian, jet, 2)
    identity = jet.total_derivative(free_end) - sum(
        residuals[k] * jet.variables[k][1] for k in range(2))
    assert sp.simplify(sp.expand(identity)) == 0


def test_program_differentiate_equals_plain_diff():
    x, y = sp.symbols("x y", real=True)
    exprs = [sp.sin(x * y) / (1 + x**2) + sp.sqrt(x**2 + y**2) * sp.sin(x * y),
             sp.exp(sp.sin(x * y)) * y]
    program = Program.from_cse(exprs)
    _, derivatives = program.differentiate({x: sp.Integer(1)}, prefix="dx")
    assert len(derivatives) == len(exprs)
    full, _ = program.differentiate({x: sp.Integer(1)}, prefix="dx")
    for got, expr in zip(full.expand(), exprs):
        assert sp.simplify(got - sp.diff(expr, x)) == 0


def test_taylor_el_coefficients_match_the_builder_on_a_generic_quadratic():
    """EL of c + gᵀ(x−a) + ½(x−a)ᵀH(x−a) equals Σ A_n α^(n) + b, for symbolic g, H."""
    _, _, jet, _ = _jet(4)
    chains = jet.variables
    xs = [chains[0][0], chains[1][0], chains[0][1], chains[1][1], chains[0][2], chains[1][2]]
    value = sp.Symbol("c")
    gradient = [sp.Symbol(f"g{i}") for i in range(6)]
    hessian = [[sp.Symbol(f"H{min(i, j)}{max(i, j)}") for j in range(6)] for i in range(6)]
    point = [sp.Symbol(f"a{i}") for i in range(6)]
    polynomial = taylor_polynomial(value, gradient, hessian, point, xs)
    quadratic = value + sum(gradient[i] * (xs[i] - point[i]) for i in range(6)) + sum(
        hessian[i][j] * (xs[i] - point[i]) * (xs[j] - point[j])
        for i in range(6) for j in range(6)) / 2
    assert sp.expand(polynomial - quadratic) == 0
    assert len(polynomial_coefficients(value, gradient, hessian, point)) == 28
    residuals = euler_lagrange_naive(polynomial, jet, 2)
    matrices, constant = taylor_el_coefficients(gradient, hessian, point)
    for r in range(2):
        expected = constant[r] + sum(
            matrices[order][r][c] * chains[c][order] for order in range(5) for c in range(2))
        assert sp.expand(residuals[r] - expected) == 0


def test_torque_sees_alpha_second_only_through_curvature():
    """∂²τ/∂α''² has rank one with null direction α' (physics.md §4)."""
    xs = n.x_paper
    h_law = 0.7 + sp.Rational(1, 10) * sp.atan(xs[1])
    tau = kinematics(xs, h_law)["tau"]
    block = sp.Matrix(2, 2, lambda i, j: sp.diff(tau, xs[4 + i], xs[4 + j]))
    R = sp.Rational
    point = {xs[0]: R(3, 10), xs[1]: R(11, 10), xs[2]: 4, xs[3]: R(5, 2), xs[4]: -1,
             xs[5]: 3, n.mass: 70, n.g: R(981, 100), n.origin_x: R(1, 10), n.origin_y: 5}
    numeric = block.xreplace(point).evalf(30)
    assert abs(numeric.det()) < 1e-20 * max(abs(v) for v in numeric) ** 2
    velocity = sp.Matrix([point[xs[2]], point[xs[3]]])
    assert max(abs(v) for v in numeric * velocity) < 1e-20
    assert max(abs(v) for v in numeric) > 1e-3
