"""Straight-line programs: the form in which derived expressions are kept and emitted.

A :class:`Program` is an ordered list of assignments ``w_i = f_i(inputs, w_<i)`` and a
list of output expressions. Building one with :func:`Program.from_cse` runs SymPy's
common-subexpression elimination; :meth:`Program.total_derivative` then differentiates
*after* CSE by forward-mode chain rule over the intermediates, so that derivatives of
large expressions (the Euler-Lagrange equations of the full torque) stay as compact
as the expressions themselves instead of being expanded and re-factored.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass

import sympy as sp


def ordered_symbols(expr: sp.Expr) -> list[sp.Symbol]:
    """Return the free symbols of ``expr`` in a fixed, hash-independent order."""
    return list(sp.ordered(expr.free_symbols))


@dataclass(frozen=True)
class Program:
    """Assignments evaluated in order, then outputs in terms of inputs and intermediates."""

    assignments: tuple[tuple[sp.Symbol, sp.Expr], ...]
    outputs: tuple[sp.Expr, ...]

    @classmethod
    def from_cse(cls, outputs: Sequence[sp.Expr], prefix: str = "w") -> Program:
        """Build a program from ``outputs`` by common-subexpression elimination."""
        names = sp.numbered_symbols(prefix, real=True)
        replacements, reduced = sp.cse(list(outputs), symbols=names, order="canonical")
        return cls(tuple(replacements), tuple(reduced))

    @property
    def intermediates(self) -> tuple[sp.Symbol, ...]:
        """The assigned symbols, in order."""
        return tuple(w for w, _ in self.assignments)

    def with_outputs(self, outputs: Sequence[sp.Expr]) -> Program:
        """Return the same assignments with new outputs (pruned to what they need)."""
        return Program(self.assignments, tuple(outputs)).pruned()

    def pruned(self) -> Program:
        """Drop assignments that no output depends on."""
        needed: set[sp.Symbol] = set()
        for out in self.outputs:
            needed |= out.free_symbols
        kept = []
        for symbol, expr in reversed(self.assignments):
            if symbol in needed:
                kept.append((symbol, expr))
                needed |= expr.free_symbols
        return Program(tuple(reversed(kept)), self.outputs)

    def expand(self) -> list[sp.Expr]:
        """Return the outputs with every intermediate substituted (for tests, small only)."""
        values: dict[sp.Symbol, sp.Expr] = {}
        for symbol, expr in self.assignments:
            values[symbol] = expr.xreplace(values)
        return [out.xreplace(values) for out in self.outputs]

    def differentiate(
        self,
        seed: Mapping[sp.Symbol, sp.Expr] | Callable[[sp.Symbol], sp.Expr],
        prefix: str,
        outputs: Iterable[sp.Expr] | None = None,
    ) -> tuple[Program, list[sp.Expr]]:
        """Forward-mode derivative along a direction given on the inputs.

        Parameters
        ----------
        seed
            The derivative of each input symbol (missing symbols have derivative 0);
            a mapping or a function of the symbol. For a partial derivative ∂/∂x the
            seed is ``{x: 1}``; for a total time derivative it maps each jet variable
            to the next one.
        prefix
            Name prefix of the new intermediates (must not clash with existing ones).
        outputs
            Expressions (in the program's symbols) to differentiate; default: the
            program's outputs.

        Returns
        -------
        program, derivatives
            A program holding the old assignments followed by the derivative
            assignments (its outputs are the derivatives), and the derivatives.
        """
        lookup = seed if callable(seed) else (lambda s, _m=dict(seed): _m.get(s, sp.S.Zero))
        tangent: dict[sp.Symbol, sp.Expr] = {}
        names = sp.numbered_symbols(prefix, real=True)
        assigned = {w for w, _ in self.assignments}

        def derivative_of(symbol: sp.Symbol) -> sp.Expr:
            if symbol in tangent:
                return tangent[symbol]
            if symbol in assigned:
                return sp.S.Zero
            return sp.sympify(lookup(symbol))

        def chain(expr: sp.Expr) -> sp.Expr:
            total = sp.S.Zero
            for symbol in ordered_symbols(expr):
                d_symbol = derivative_of(symbol)
                if d_symbol != 0:
                    total += sp.diff(expr, symbol) * d_symbol
            return total

        new_assignments = list(self.assignments)
        for symbol, expr in self.assignments:
            d_expr = chain(expr)
            if d_expr.is_Atom or (d_expr.is_Mul and len(d_expr.args) == 2
                                  and any(a.is_Number for a in d_expr.args)):
                tangent[symbol] = d_expr
            else:
                d_symbol = next(names)
                new_assignments.append((d_symbol, d_expr))
                tangent[symbol] = d_symbol
        targets = self.outputs if outputs is None else tuple(outputs)
        derivatives = [chain(out) for out in targets]
        return Program(tuple(new_assignments), tuple(derivatives)), derivatives
