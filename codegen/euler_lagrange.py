"""Euler-Lagrange equations of higher-order integrands, in residual form.

For an integrand ``L(q, q', …, q^(r))`` of coordinates ``q_k(t)``, the Euler-Lagrange
residual of coordinate k is ``E_k = Σ_j (−d/dt)^j ∂L/∂q_k^(j)`` (the paper's (4) and
(5) for r = 2). For r = 2 the Ostrogradsky momenta are ``p1 = L_q' − d/dt L_q''`` and
``p2 = L_q''``; the boundary terms of the first variation are ``p1·δq + p2·δq'`` and,
when the end time is free, ``L − p1·q' − p2·q''`` (constant along an extremal of an
autonomous L).

Two builders give the same result: :func:`euler_lagrange_naive` (plain ``sympy.diff``,
for small integrands and tests) and :func:`euler_lagrange_program`, which differentiates
after CSE (see :mod:`codegen.program`) and is what the emitted code uses.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import sympy as sp

from codegen import notation as n
from codegen.emit import CFunction, make_function
from codegen.program import Program
from codegen.torque import PARAMS, replace_height_law, torque_expression


@dataclass(frozen=True)
class Jet:
    """Jet variables ``variables[k][j] = q_k^(j)`` for j = 0..top.

    ``extra`` gives d/dt of other symbols that vary along the path (for example the
    derivatives ``h_k`` of a pumping law, with d/dt h_k = h_{k+1} α_y').
    """

    variables: tuple[tuple[sp.Symbol, ...], ...]
    extra: Mapping[sp.Symbol, sp.Expr] = field(default_factory=dict)

    @property
    def top(self) -> int:
        return len(self.variables[0]) - 1

    def seed(self) -> dict[sp.Symbol, sp.Expr]:
        """d/dt of every jet variable below the top order, and of the extras."""
        mapping: dict[sp.Symbol, sp.Expr] = dict(self.extra)
        for chain in self.variables:
            for j in range(len(chain) - 1):
                mapping[chain[j]] = chain[j + 1]
        return mapping

    def total_derivative(self, expr: sp.Expr) -> sp.Expr:
        """d/dt of ``expr`` by plain differentiation."""
        seed = self.seed()
        total = sp.S.Zero
        for symbol in sp.ordered(expr.free_symbols):
            if symbol in seed:
                total += sp.diff(expr, symbol) * seed[symbol]
        return total


def euler_lagrange_naive(lagrangian: sp.Expr, jet: Jet, order: int) -> list[sp.Expr]:
    """``E_k = Σ_{j≤order} (−d/dt)^j ∂L/∂q_k^(j)`` by direct differentiation."""
    residuals = []
    for chain in jet.variables:
        total = sp.S.Zero
        for j in range(order + 1):
            term = sp.diff(lagrangian, chain[j])
            for _ in range(j):
                term = -jet.total_derivative(term)
            total += term
        residuals.append(total)
    return residuals


def _partials_program(lagrangian: sp.Expr, jet: Jet, order: int,
                      rename: Callable[[sp.Expr], sp.Expr]) -> Program:
    """CSE of ``[L, ∂L/∂q_0^(0..order), ∂L/∂q_1^(0..order), …]`` after ``rename``."""
    partials = [sp.diff(lagrangian, chain[j]) for chain in jet.variables for j in range(order + 1)]
    return Program.from_cse([rename(e) for e in (lagrangian, *partials)], prefix="w")


def _identity(expr: sp.Expr) -> sp.Expr:
    return expr


def euler_lagrange_program(lagrangian: sp.Expr, jet: Jet, order: int,
                           rename: Callable[[sp.Expr], sp.Expr] = _identity) -> Program:
    """The Euler-Lagrange residuals as a program, differentiating after CSE.

    ``rename`` is applied to L and its partial derivatives before d/dt is taken: it
    turns functions of the coordinates (such as ``h(α_y)``) into symbols whose time
    derivatives the jet's ``extra`` supplies. The outputs are ``E_k`` for every
    coordinate, in the order of ``jet.variables``.
    """
    base = _partials_program(lagrangian, jet, order, rename)
    stride = order + 1
    seed = jet.seed()
    coordinates = range(len(jet.variables))
    current = {(k, j): base.outputs[1 + k * stride + j] for k in coordinates
               for j in range(1, order + 1)}
    program = base
    # d/dt applied j times to ∂L/∂q^(j): one forward-mode pass per order.
    for level in range(1, order + 1):
        keys = [key for key in sorted(current) if key[1] >= level]
        program, results = program.differentiate(seed, prefix=f"d{level}_",
                                                 outputs=[current[key] for key in keys])
        current.update(zip(keys, results))
    residuals = []
    for k in coordinates:
        total = base.outputs[1 + k * stride]
        for j in range(1, order + 1):
            total += (-1) ** j * current[(k, j)]
        residuals.append(total)
    return program.with_outputs(residuals)


def boundary_program(lagrangian: sp.Expr, jet: Jet,
                     rename: Callable[[sp.Expr], sp.Expr] = _identity) -> Program:
    """For a second-order integrand: outputs ``p1_k``, ``p2_k``, then ``L − p1·q' − p2·q''``."""
    base = _partials_program(lagrangian, jet, 2, rename)
    count = len(jet.variables)
    second = [base.outputs[1 + 3 * k + 2] for k in range(count)]
    program, d_second = base.differentiate(jet.seed(), prefix="d1_", outputs=second)
    p1 = [base.outputs[1 + 3 * k + 1] - d_second[k] for k in range(count)]
    free_end = base.outputs[0] - sum(
        p1[k] * jet.variables[k][1] + second[k] * jet.variables[k][2] for k in range(count))
    return program.with_outputs([*p1, *second, free_end])


# --- the paper's functional -------------------------------------------------------------

ALPHA_JET_NAMES = [f"x{i}" for i in range(1, 11)]  # x1..x6 as the paper, x7..x10 higher


def paper_jet() -> Jet:
    """The jet of α = (α_x, α_y) up to α'''': x1, x3, x5, x7, x9 for α_x; x2, x4, … for α_y."""
    xs = [n.real(name) for name in ALPHA_JET_NAMES]
    chains = (tuple(xs[0::2]), tuple(xs[1::2]))
    extra = {n.h_derivs[k]: n.h_derivs[k + 1] * xs[3] for k in range(4)}
    return Jet(chains, extra)


def _name_height_law(expr: sp.Expr) -> sp.Expr:
    return replace_height_law(expr, n.x_paper[1])


def paper_el_program() -> Program:
    """Euler-Lagrange residuals (4), (5) of the full τ, in ``x1..x10`` and ``h0..h4``."""
    return euler_lagrange_program(torque_expression(n.x_paper), paper_jet(), 2,
                                  rename=_name_height_law)


def paper_boundary_program() -> Program:
    """p1, p2 and the free-end-time quantity of the full τ, in ``x1..x8`` and ``h0..h3``."""
    return boundary_program(torque_expression(n.x_paper), paper_jet(), rename=_name_height_law)


def functions() -> list[CFunction]:
    """The Euler-Lagrange functions emitted to ``generated/euler_lagrange.c``."""
    xs = [n.real(name) for name in ALPHA_JET_NAMES]
    docs = ["alpha_x", "alpha_y", "alpha_x'", "alpha_y'", "alpha_x''", "alpha_y''",
            "alpha_x'''", "alpha_y'''", "alpha_x''''", "alpha_y''''"]
    jet_inputs = list(zip(xs, docs))
    h_inputs = [(n.h_derivs[k], f"h^({k})(alpha_y)") for k in range(5)]
    return [
        make_function(
            "el_residual",
            "Euler-Lagrange residuals (4), (5) of the full torque: tau_q - (tau_q')' + "
            "(tau_q'')''",
            jet_inputs + h_inputs, PARAMS,
            program=paper_el_program(),
            output_ports=[("E_x", "residual of (4)"), ("E_y", "residual of (5)")],
        ),
        make_function(
            "el_boundary",
            "Ostrogradsky momenta p1 = tau_a' - (tau_a'')', p2 = tau_a'' and the free-end-"
            "time quantity tau - p1.a' - p2.a''",
            jet_inputs[:8] + h_inputs[:4], PARAMS,
            program=paper_boundary_program(),
            output_ports=[("p1_x", "p1 x"), ("p1_y", "p1 y"), ("p2_x", "p2 x"),
                          ("p2_y", "p2 y"), ("free_end", "tau - p1.alpha' - p2.alpha''")],
        ),
    ]
