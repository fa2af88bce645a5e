"""Deterministic C99 emission of :class:`CFunction` specifications.

Every emitted function has the same re-entrant signature (parameters by pointer, no
static state)::

    void hp_NAME(const double *in, const double *par, double *out);
    void hp_NAME_batch(long n, const double *in, const double *par, double *out);

``in`` holds the per-point inputs, ``par`` the shared parameters and ``out`` the
outputs, in the documented order; the batched form evaluates ``n`` points stored
row-major (``in + i*NIN``, ``out + i*NOUT``). Output is byte-identical for the same
inputs: symbols are ordered with ``sympy.ordered``, CSE runs in canonical order, and
nothing depends on the hash seed. Small integer powers are expanded into products.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from fractions import Fraction

import sympy as sp
from sympy.printing.c import C99CodePrinter
from sympy.printing.precedence import precedence

from codegen import CODEGEN_VERSION
from codegen.program import Program

PREFIX = "hp_"
MAX_EXPANDED_POWER = 8
#: Integers up to this size are exact as C integer literals and as doubles; larger exact
#: numbers are printed as their correctly rounded double (a C integer literal above 2**63
#: does not fit any integer type and is silently truncated).
MAX_EXACT_LITERAL = 2**53


@dataclass(frozen=True)
class Port:
    """One named input, parameter or output of an emitted function."""

    name: str
    symbol: sp.Symbol | None
    description: str


@dataclass(frozen=True)
class CFunction:
    """A function to emit: named inputs, parameters, and outputs given by a program."""

    name: str
    summary: str
    inputs: tuple[Port, ...]
    params: tuple[Port, ...]
    outputs: tuple[Port, ...]
    program: Program = field(repr=False)
    #: ``(callee, symbols)``: the function first calls ``callee`` (same inputs and
    #: parameters) and binds its outputs to ``symbols``, so that shared work is emitted once.
    precomputed: tuple[CFunction, tuple[sp.Symbol, ...]] | None = field(default=None,
                                                                          repr=False)

    @property
    def c_name(self) -> str:
        return PREFIX + self.name

    def signature_text(self) -> str:
        """A canonical text of the symbolic content, hashed into the file header."""
        parts = [self.name, self.summary]
        parts += [f"in:{p.name}:{sp.srepr(p.symbol)}" for p in self.inputs]
        parts += [f"par:{p.name}:{sp.srepr(p.symbol)}" for p in self.params]
        parts += [f"out:{p.name}" for p in self.outputs]
        if self.precomputed is not None:
            callee, symbols = self.precomputed
            parts.append(f"calls:{callee.name}:" + ",".join(sp.srepr(x) for x in symbols))
        parts += [f"{sp.srepr(w)}={sp.srepr(e)}" for w, e in self.program.assignments]
        parts += [sp.srepr(o) for o in self.program.outputs]
        return "\n".join(parts)


def make_function(
    name: str,
    summary: str,
    inputs: Sequence[tuple[sp.Symbol, str]],
    params: Sequence[tuple[sp.Symbol, str]],
    outputs: Sequence[tuple[str, sp.Expr, str]] | None = None,
    program: Program | None = None,
    output_ports: Sequence[tuple[str, str]] | None = None,
    precomputed: tuple[CFunction, Sequence[sp.Symbol]] | None = None,
) -> CFunction:
    """Build a :class:`CFunction` from plain output expressions or a ready program.

    ``precomputed = (callee, symbols)`` makes the function call ``callee`` first (it must
    take the same inputs and parameters) and use its outputs as ``symbols``.
    """
    if program is None:
        assert outputs is not None
        program = Program.from_cse([sp.sympify(e) for _, e, _ in outputs])
        ports = tuple(Port(n, None, d) for n, _, d in outputs)
    else:
        assert output_ports is not None and len(output_ports) == len(program.outputs)
        ports = tuple(Port(n, None, d) for n, d in output_ports)
    function = CFunction(
        name=name,
        summary=summary,
        inputs=tuple(Port(str(s), s, d) for s, d in inputs),
        params=tuple(Port(str(s), s, d) for s, d in params),
        outputs=ports,
        program=program.pruned(),
        precomputed=None if precomputed is None else (precomputed[0], tuple(precomputed[1])),
    )
    if precomputed is not None:
        callee, symbols = precomputed
        if (callee.inputs, callee.params) != (function.inputs, function.params):
            raise ValueError(f"{name}: {callee.name} takes other inputs or parameters")
        if len(symbols) != len(callee.outputs):
            raise ValueError(f"{name}: {callee.name} has {len(callee.outputs)} outputs")
    _check_closed(function)
    return function


def _check_closed(function: CFunction) -> None:
    known = {p.symbol for p in function.inputs + function.params}
    if function.precomputed is not None:
        known |= set(function.precomputed[1])
    for symbol, expr in function.program.assignments:
        missing = expr.free_symbols - known
        if missing:
            raise ValueError(f"{function.name}: {symbol} uses unknown {sorted(map(str, missing))}")
        known.add(symbol)
    for out in function.program.outputs:
        missing = out.free_symbols - known
        if missing:
            raise ValueError(f"{function.name}: output uses unknown {sorted(map(str, missing))}")


class _Printer(C99CodePrinter):
    """C99 printer that expands small integer powers and prints exact rationals."""

    def _print_Pow(self, expr: sp.Pow) -> str:  # noqa: N802 (SymPy's naming)
        base, exponent = expr.as_base_exp()
        prec = precedence(expr)
        if exponent.is_Integer and 1 <= abs(int(exponent)) <= MAX_EXPANDED_POWER:
            n = abs(int(exponent))
            factor = self.parenthesize(base, prec)
            product = "*".join([factor] * n)
            # Parenthesised: SymPy's Mul printer writes a/x**2 as "a/" + this.
            if exponent > 0:
                return f"({product})" if n > 1 else product
            return f"(1.0/({product}))"
        if exponent == sp.Rational(1, 2):
            return f"sqrt({self._print(base)})"
        if exponent == -sp.Rational(1, 2):
            return f"(1.0/sqrt({self._print(base)}))"
        if exponent.is_Rational and exponent.q == 2 and abs(exponent.p) <= 2 * MAX_EXPANDED_POWER:
            n = abs(int(exponent.p)) // 2
            factor = self.parenthesize(base, prec)
            text = "*".join([factor] * n + [f"sqrt({self._print(base)})"])
            return f"({text})" if exponent > 0 else f"(1.0/({text}))"
        return super()._print_Pow(expr)

    def _print_Integer(self, expr: sp.Integer) -> str:  # noqa: N802
        if abs(int(expr.p)) <= MAX_EXACT_LITERAL:
            return super()._print_Integer(expr)
        return _double_literal(Fraction(int(expr.p)))

    def _print_Rational(self, expr: sp.Rational) -> str:  # noqa: N802
        p, q = int(expr.p), int(expr.q)
        if abs(p) <= MAX_EXACT_LITERAL and q <= MAX_EXACT_LITERAL:
            return super()._print_Rational(expr)
        return _double_literal(Fraction(p, q))

    def _print_DiracDelta(self, expr: sp.Expr) -> str:  # noqa: N802
        # Derivatives of a kink (abs, min, max: sign and Heaviside already print) are zero
        # everywhere but at the kink itself, where no derivative exists: print the value
        # they have almost everywhere.
        return "0.0"

    def _print_Pi(self, expr: sp.Expr) -> str:  # noqa: N802 (M_PI is not ISO C99)
        return "3.14159265358979323846"

    def _print_Exp1(self, expr: sp.Expr) -> str:  # noqa: N802
        return "2.71828182845904523536"

    def _print_sign(self, expr: sp.Expr) -> str:  # noqa: N802
        arg = self._print(expr.args[0])
        return f"(double)((({arg}) > 0) - (({arg}) < 0))"

    def _print_Heaviside(self, expr: sp.Expr) -> str:  # noqa: N802
        arg = self._print(expr.args[0])
        return f"((({arg}) > 0) ? 1.0 : ((({arg}) < 0) ? 0.0 : 0.5))"


def _double_literal(value: Fraction) -> str:
    """The correctly rounded double of an exact number, as a C literal (HUGE_VAL beyond)."""
    try:
        return repr(float(value))
    except OverflowError:
        return "HUGE_VAL" if value > 0 else "(-HUGE_VAL)"


# No math_macros: M_LN2, M_PI_4, M_PI_2 ... are POSIX, not ISO C99 (-std=c99 hides them).
_PRINTER = _Printer({"precision": 17, "math_macros": {}})


def ccode(expr: sp.Expr) -> str:
    """Print one expression as C99."""
    return _PRINTER.doprint(expr)


def _comment(text: str) -> str:
    return text.replace("*/", "* /")


def function_prototypes(function: CFunction) -> list[str]:
    """The two C prototypes of ``function`` (cffi-parsable: no macros, no restrict)."""
    return [
        f"void {function.c_name}(const double *in, const double *par, double *out);",
        f"void {function.c_name}_batch(long n, const double *in, const double *par, double *out);",
    ]


def function_source(function: CFunction) -> str:
    """Return the C definition of ``function`` and its batched form."""
    nin, nout = len(function.inputs), len(function.outputs)
    lines = [f"/* {function.c_name}: {_comment(function.summary)}"]
    for i, port in enumerate(function.inputs):
        lines.append(f" *   in[{i}]  {port.name}: {_comment(port.description)}")
    for i, port in enumerate(function.params):
        lines.append(f" *   par[{i}] {port.name}: {_comment(port.description)}")
    for i, port in enumerate(function.outputs):
        lines.append(f" *   out[{i}] {port.name}: {_comment(port.description)}")
    lines.append(" */")
    lines.append(f"void {function.c_name}(const double *in, const double *par, double *out)")
    lines.append("{")
    used: set[sp.Symbol] = set()
    for _, expr in function.program.assignments:
        used |= expr.free_symbols
    for out in function.program.outputs:
        used |= out.free_symbols
    for array, ports in (("in", function.inputs), ("par", function.params)):
        declared = [(i, p) for i, p in enumerate(ports) if p.symbol in used]
        for i, port in declared:
            lines.append(f"    const double {ccode(port.symbol)} = {array}[{i}];")
        if not declared and function.precomputed is None:
            lines.append(f"    (void){array};")
    if function.precomputed is not None:
        callee, symbols = function.precomputed
        lines.append(f"    double pre[{len(symbols)}];")
        lines.append(f"    {callee.c_name}(in, par, pre);")
        for i, symbol in enumerate(symbols):
            if symbol in used:
                lines.append(f"    const double {ccode(symbol)} = pre[{i}];")
    for symbol, expr in function.program.assignments:
        lines.append(f"    const double {ccode(symbol)} = {ccode(expr)};")
    for i, out in enumerate(function.program.outputs):
        lines.append(f"    out[{i}] = {ccode(out)};")
    lines.append("}")
    lines.append("")
    lines.append(
        f"void {function.c_name}_batch(long n, const double *in, const double *par, double *out)"
    )
    lines.append("{")
    lines.append("    for (long i = 0; i < n; ++i) {")
    lines.append(f"        {function.c_name}(in + i * {nin}, par, out + i * {nout});")
    lines.append("    }")
    lines.append("}")
    return "\n".join(lines) + "\n"


def content_hash(functions: Sequence[CFunction]) -> str:
    """sha256 of the codegen version and the symbolic content of ``functions``."""
    digest = hashlib.sha256(f"halfpipe-codegen {CODEGEN_VERSION}\n".encode())
    for function in functions:
        digest.update(function.signature_text().encode())
        digest.update(b"\0")
    return digest.hexdigest()


def header_comment(title: str, input_hash: str, source_stamp: str) -> str:
    return (
        f"/* {title}\n"
        f" * Generated by halfpipe codegen {CODEGEN_VERSION} -- do not edit; "
        "run `make generated`.\n"
        f" * input-hash: sha256:{input_hash}\n"
        f" * source-stamp: sha256:{source_stamp}\n"
        " */\n"
    )


def source_file(group: str, functions: Sequence[CFunction], source_stamp: str) -> str:
    """Return the text of ``GROUP.c`` holding ``functions``."""
    parts = [
        header_comment(f"halfpipe: {group} functions", content_hash(functions), source_stamp),
        "#include <math.h>\n#include \"halfpipe_model.h\"\n",
    ]
    parts += [function_source(f) for f in functions]
    return "\n".join(parts)


def manifest(groups: dict[str, Sequence[CFunction]]) -> dict:
    """A machine-readable description of every emitted function."""
    functions = {}
    for group, members in groups.items():
        for f in members:
            functions[f.name] = {
                "group": group,
                "summary": f.summary,
                "inputs": [p.name for p in f.inputs],
                "params": [p.name for p in f.params],
                "outputs": [p.name for p in f.outputs],
            }
    return {"codegen_version": CODEGEN_VERSION, "functions": functions}


def header_file(groups: dict[str, Sequence[CFunction]], source_stamp: str) -> str:
    """Return ``halfpipe_model.h``: every prototype, between cffi-readable markers."""
    everything = [f for members in groups.values() for f in members]
    lines = [
        header_comment("halfpipe: generated model interface", content_hash(everything),
                       source_stamp),
        "#ifndef HALFPIPE_MODEL_H",
        "#define HALFPIPE_MODEL_H",
        "",
        "/* BEGIN CDEF */",
        "const char *hp_manifest(void);",
    ]
    for group, members in groups.items():
        lines.append(f"/* {group} */")
        for f in members:
            lines += function_prototypes(f)
    lines += ["/* END CDEF */", ""]
    for members in groups.values():
        for f in members:
            upper = f.c_name.upper()
            lines.append(f"#define {upper}_NIN {len(f.inputs)}")
            lines.append(f"#define {upper}_NPAR {len(f.params)}")
            lines.append(f"#define {upper}_NOUT {len(f.outputs)}")
    lines += ["", "#endif /* HALFPIPE_MODEL_H */", ""]
    return "\n".join(lines)


def manifest_file(groups: dict[str, Sequence[CFunction]], source_stamp: str) -> str:
    """Return ``manifest.c``: ``hp_manifest()`` returns the manifest as JSON text."""
    everything = [f for members in groups.values() for f in members]
    text = json.dumps(manifest(groups), sort_keys=True, separators=(",", ":"))
    chunks = [text[i:i + 96] for i in range(0, len(text), 96)]
    body = "\n".join(
        '        "' + c.replace("\\", "\\\\").replace('"', '\\"') + '"' for c in chunks)
    return (
        header_comment("halfpipe: manifest of the generated functions", content_hash(everything),
                       source_stamp)
        + "#include \"halfpipe_model.h\"\n\n"
        + "const char *hp_manifest(void)\n{\n    return\n"
        + body
        + ";\n}\n"
    )


def standalone_files(module: str, functions: Sequence[CFunction]) -> dict[str, str]:
    """A self-contained ``MODULE.h`` + ``MODULE.c`` pair (for user-expression modules)."""
    digest = content_hash(functions)
    prototypes = [line for f in functions for line in function_prototypes(f)]
    header = "\n".join([
        header_comment(f"halfpipe: {module}", digest, digest),
        f"#ifndef {module.upper()}_H",
        f"#define {module.upper()}_H",
        "/* BEGIN CDEF */",
        *prototypes,
        "/* END CDEF */",
        "#endif",
        "",
    ])
    source = "\n".join([
        header_comment(f"halfpipe: {module}", digest, digest),
        f'#include <math.h>\n#include "{module}.h"\n',
        *[function_source(f) for f in functions],
    ])
    return {f"{module}.h": header, f"{module}.c": source}
