"""Exact derivatives of the arc-length form's local quantities (for the direct optimiser).

Every function of :func:`codegen.arclength.functions` (the coefficients A, B, D of
``dw/dσ = A w + B``; σ'², σ'', λ/m, hκ and the air height at a known w; the start value
of w; the same of the grown model with friction, drag and the incline) and the pumping
chain rule (:mod:`codegen.forward` ``pumping_chain``: h_σ, h_σσ of a law h(y, s) along
the ramp) is emitted again as its Jacobian with respect to its
per-point inputs: ``NAME_jacobian`` has the same inputs and parameters and the outputs
``d out_i / d in_j`` row-major (output i, then input j). The derivatives are taken after
CSE on the function's own straight-line program (:meth:`codegen.program.Program.
differentiate`, one forward-mode seed per input), so whatever the arc-length form
derives (a friction or drag force added to the forward model, a new input or
parameter) is differentiated with it: nothing here names a physical quantity.

The floor ``D = max(1 − hκ, d_min)`` differentiates to a step: its derivative is that of
``1 − hκ`` where ``1 − hκ > d_min`` and 0 below (the iterates there are infeasible).
The numerics (``halfpipe_cli/design/direct_gradients.py``) assemble these local Jacobians into
the gradient with respect to the decision vector (forward sensitivities through the
integrating factor and the quadrature).
"""

from __future__ import annotations

import sympy as sp

from codegen import arclength, forward
from codegen.emit import CFunction, make_function
from codegen.program import Program

SUFFIX = "_jacobian"


def _step(argument: sp.Expr) -> sp.Expr:
    """The derivative of ``max(·)``'s active branch: 1 where ``argument > 0``, else 0."""
    return sp.Piecewise((sp.S.One, sp.StrictGreaterThan(argument, 0)), (sp.S.Zero, True))


def _without_heaviside(expr: sp.Expr) -> sp.Expr:
    """``expr`` with SymPy's Heaviside (from d Max) written as a C-printable step."""
    return expr.replace(lambda e: isinstance(e, sp.Heaviside), lambda e: _step(e.args[0]))


def jacobian_of(function: CFunction) -> CFunction:
    """``function``'s Jacobian with respect to its inputs, as a new emitted function."""
    program = function.program
    base = len(program.assignments)
    assignments = list(program.assignments)
    by_input: list[list[sp.Expr]] = []
    for index, port in enumerate(function.inputs):
        differentiated, derivatives = program.differentiate({port.symbol: sp.S.One},
                                                            prefix=f"d{index}_")
        assignments.extend(differentiated.assignments[base:])
        by_input.append(derivatives)
    entries, ports = [], []
    for i, out in enumerate(function.outputs):
        for j, port in enumerate(function.inputs):
            entries.append(_without_heaviside(by_input[j][i]))
            ports.append((f"d_{out.name}_d_{port.name}", f"d {out.name} / d {port.name}"))
    assignments = [(s, _without_heaviside(e)) for s, e in assignments]
    jacobian = Program(tuple(assignments), tuple(entries)).pruned()
    return make_function(
        function.name + SUFFIX,
        f"Jacobian of {function.name} in its inputs (row-major: output, then input)",
        [(p.symbol, p.description) for p in function.inputs],
        [(p.symbol, p.description) for p in function.params],
        program=jacobian, output_ports=ports)


def differentiated_functions() -> list[CFunction]:
    """The functions whose Jacobians the direct optimiser needs."""
    chain = [f for f in forward.functions() if f.name == "pumping_chain"]
    return list(arclength.functions()) + chain


def functions() -> list[CFunction]:
    """The Jacobians emitted to ``generated/arclength_gradients.c``."""
    return [jacobian_of(f) for f in differentiated_functions()]
