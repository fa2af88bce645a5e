"""The one safe parser for the formulas users type (``--h``, ``ramp.x``, ...).

A formula is parsed with :func:`ast.parse` (``mode="eval"``) and then validated against a
small whitelist *before anything is evaluated or built*:

* numbers: ``int`` and ``float`` literals (not ``bool``, not complex), finite as doubles;
* names: the variables of the context (e.g. ``y``, ``s``) and the constants ``pi`` and ``e``;
* operators: ``+ - * / **`` and unary ``-``/``+``;
* calls of the functions in :data:`FUNCTIONS` with positional arguments and the right arity.

Everything else (attribute access, subscripts, strings, lambdas, comparisons, keywords, ...)
is rejected with an :class:`~halfpipe_cli.errors.InputError` that names the problem and the
column where it is. The validated tree is converted into a small immutable tree of our own;
:meth:`Expression.to_sympy` builds the SymPy expression from it and
:meth:`Expression.evaluate` evaluates it with NumPy. Neither uses ``eval``, ``exec``,
``compile`` (other than through :func:`ast.parse`), ``sympify`` or ``lambdify``.

Numbers are exact: an ``int`` literal becomes :class:`sympy.Integer`, a ``float`` literal the
:class:`sympy.Rational` of its decimal text (``0.02`` is ``1/50``). Variables are
``sympy.Symbol(name, real=True)`` -- build them with :func:`symbol` so that symbols made by
other modules compare equal.

Parsing and validating import neither SymPy nor NumPy, so the CLI starts fast; both are
imported lazily by the methods that need them.
"""

from __future__ import annotations

import ast
import difflib
import functools
import hashlib
import keyword
import math
import re
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from types import ModuleType
from typing import TYPE_CHECKING, Any, Union

from halfpipe_cli.errors import InputError, Parameter

if TYPE_CHECKING:
    import numpy
    import sympy

__all__ = [
    "CONSTANTS",
    "FUNCTIONS",
    "MAX_DEPTH",
    "MAX_EXACT_BITS",
    "MAX_NODES",
    "MAX_SYMBOLIC_EXPONENT",
    "MAX_TEXT_LENGTH",
    "Expression",
    "check_finite_on",
    "parse_expression",
    "symbol",
]

#: Longest formula accepted, in characters (after stripping surrounding whitespace).
MAX_TEXT_LENGTH = 500
#: Deepest nesting accepted. Calls, unary operators, powers and parentheses that change the
#: operator each add a level; a flat chain such as ``a + b - c + d`` or ``a * b / c`` counts
#: as one level, so long sums stay legal.
MAX_DEPTH = 40
#: Most expression nodes (numbers, names, operators, calls) accepted in one formula.
MAX_NODES = 256
#: Largest ``|exponent|`` accepted when a non-constant base has a constant exponent.
MAX_SYMBOLIC_EXPONENT = 64
#: Budget, in bits, for the exact rational arithmetic SymPy does on constant sub-expressions
#: (``(1 + 1e-9)**10**9`` is a small number but has a billion-digit exact form).
MAX_EXACT_BITS = 20_000

#: Whitelisted functions: name -> (fewest arguments, most arguments or ``None`` for any).
FUNCTIONS: Mapping[str, tuple[int, int | None]] = {
    "sin": (1, 1),
    "cos": (1, 1),
    "tan": (1, 1),
    "asin": (1, 1),
    "acos": (1, 1),
    "atan": (1, 1),
    "atan2": (2, 2),
    "sinh": (1, 1),
    "cosh": (1, 1),
    "tanh": (1, 1),
    "exp": (1, 1),
    "log": (1, 1),
    "sqrt": (1, 1),
    "abs": (1, 1),
    "min": (2, None),
    "max": (2, None),
}
#: Whitelisted constants: name -> value as a double.
CONSTANTS: Mapping[str, float] = {"pi": math.pi, "e": math.e}

_LARGEST_DOUBLE = 1.7976931348623157e308
_SIGNATURE = "halfpipe-expr/1"

# Well-known spellings from other languages, and characters pasted from documents.
_NAME_HINTS = {
    "ln": "log",
    "arcsin": "asin",
    "arccos": "acos",
    "arctan": "atan",
    "arctan2": "atan2",
    "fabs": "abs",
    "pow": "**",
    "PI": "pi",
    "Pi": "pi",
    "E": "e",
}
_CHARACTER_HINTS = {
    "\u2212": "-",
    "\u2013": "-",
    "\u00d7": "*",
    "\u00b7": "*",
    "\u22c5": "*",
    "\u00f7": "/",
    "\u03c0": "pi",
    "\u00b2": "**2",
    "\u00b3": "**3",
}
_BINARY_SYMBOLS: dict[type[ast.operator], str] = {
    ast.Add: "+",
    ast.Sub: "-",
    ast.Mult: "*",
    ast.Div: "/",
    ast.Pow: "**",
    ast.MatMult: "@",
    ast.FloorDiv: "//",
    ast.Mod: "%",
    ast.LShift: "<<",
    ast.RShift: ">>",
    ast.BitOr: "|",
    ast.BitXor: "^",
    ast.BitAnd: "&",
}
_ALLOWED_BINARY = frozenset({"+", "-", "*", "/", "**"})
_CHAIN_GROUP = {"+": "sum", "-": "sum", "*": "product", "/": "product"}
_COMPARE_SYMBOLS: dict[type[ast.cmpop], str] = {
    ast.Eq: "==",
    ast.NotEq: "!=",
    ast.Lt: "<",
    ast.LtE: "<=",
    ast.Gt: ">",
    ast.GtE: ">=",
    ast.Is: "is",
    ast.IsNot: "is not",
    ast.In: "in",
    ast.NotIn: "not in",
}
# Node types that are never allowed, with the message for each.
_FORBIDDEN_NODES: dict[type[ast.AST], str] = {
    ast.Subscript: "indexing or slicing ('[...]') is not allowed",
    ast.Slice: "slicing is not allowed",
    ast.Lambda: "lambda functions are not allowed",
    ast.ListComp: "comprehensions are not allowed",
    ast.SetComp: "comprehensions are not allowed",
    ast.DictComp: "comprehensions are not allowed",
    ast.GeneratorExp: "generator expressions are not allowed",
    ast.List: "lists ('[...]') are not allowed",
    ast.Tuple: "tuples (commas outside a function call) are not allowed",
    ast.Set: "sets ('{...}') are not allowed",
    ast.Dict: "dicts ('{...}') are not allowed",
    ast.JoinedStr: "f-strings are not allowed",
    ast.FormattedValue: "f-strings are not allowed",
    ast.BoolOp: "boolean operators ('and', 'or') are not allowed",
    ast.IfExp: "conditional expressions ('... if ... else ...') are not allowed",
    ast.NamedExpr: "assignment expressions (':=') are not allowed",
    ast.Await: "'await' is not allowed",
    ast.Yield: "'yield' is not allowed",
    ast.YieldFrom: "'yield from' is not allowed",
    ast.Starred: "starred expressions ('*...') are not allowed",
}


# --------------------------------------------------------------------------------------
# The validated tree: small immutable nodes of our own, built only by the validator.


@dataclass(frozen=True, slots=True)
class _Number:
    value: int | Fraction  # int literal, or the exact value of a float literal's text


@dataclass(frozen=True, slots=True)
class _Variable:
    name: str


@dataclass(frozen=True, slots=True)
class _Constant:
    name: str  # "pi" or "e"


@dataclass(frozen=True, slots=True)
class _Unary:
    op: str  # "-" or "+"
    operand: _Node


@dataclass(frozen=True, slots=True)
class _Binary:
    op: str  # one of + - * / **
    left: _Node
    right: _Node


@dataclass(frozen=True, slots=True)
class _Call:
    function: str
    args: tuple[_Node, ...]


_Node = Union[_Number, _Variable, _Constant, _Unary, _Binary, _Call]  # noqa: UP007


#: Functions smooth wherever they are finite (tan and log have poles, no kinks).
SMOOTH_FUNCTIONS = frozenset({"sin", "cos", "tan", "sinh", "cosh", "tanh", "exp", "log",
                              "atan"})


def _smooth(node: _Node) -> bool:
    if isinstance(node, _Number | _Variable | _Constant):
        return True
    if isinstance(node, _Unary):
        return _smooth(node.operand)
    if isinstance(node, _Binary):
        if node.op == "**":
            exponent = node.right.operand if isinstance(node.right, _Unary) else node.right
            if not (isinstance(exponent, _Number) and isinstance(exponent.value, int)):
                return False
        return _smooth(node.left) and _smooth(node.right)
    return node.function in SMOOTH_FUNCTIONS and all(_smooth(arg) for arg in node.args)


def _canonical(node: _Node) -> str:
    """Serialise a validated tree as an unambiguous S-expression (stable across Pythons)."""
    if isinstance(node, _Number):
        if isinstance(node.value, Fraction):
            return f"(rational {node.value.numerator} {node.value.denominator})"
        return f"(integer {node.value})"
    if isinstance(node, _Variable):
        return f"(variable {node.name})"
    if isinstance(node, _Constant):
        return f"(constant {node.name})"
    if isinstance(node, _Unary):
        return f"(unary{node.op} {_canonical(node.operand)})"
    if isinstance(node, _Binary):
        return f"({node.op} {_canonical(node.left)} {_canonical(node.right)})"
    return f"(call {node.function} {' '.join(_canonical(arg) for arg in node.args)})"


# --------------------------------------------------------------------------------------
# Public API


def _fail(what: str, detail: str, separator: str = ": ") -> InputError:
    """The error about the formula called ``what``: about the parameter if ``what`` is a
    :class:`~halfpipe_cli.errors.Parameter`, else ``"WHAT: DETAIL"``."""
    if isinstance(what, Parameter):
        return InputError(detail, parameter=str(what))
    return InputError(f"{what}{separator}{detail}")


def symbol(name: str) -> sympy.Symbol:
    """Return the SymPy symbol halfpipe uses for the variable ``name``.

    Every variable is ``sympy.Symbol(name, real=True)``; symbols built through this function
    by different modules therefore compare equal (SymPy symbols with different assumptions
    do not).

    Parameters
    ----------
    name
        The variable name, e.g. ``"y"``.

    Returns
    -------
    sympy.Symbol
        The real symbol called ``name``.
    """
    import sympy

    return sympy.Symbol(name, real=True)


@dataclass(frozen=True)
class Expression:
    """A validated formula; build it with :func:`parse_expression`.

    Attributes
    ----------
    text
        The user's text, stripped of surrounding whitespace.
    variables
        The variables the context allows, in the given order.
    used
        The variables that occur in the formula, sorted.
    key
        SHA-256 hex digest of a canonical form of the validated tree plus ``variables``: the
        same formula modulo whitespace, comments and redundant parentheses gives the same
        key, and equal keys mean the same exact formula. Computed without SymPy.
    what
        What the formula is called in messages: an API parameter, e.g.
        ``Parameter("h")`` (the CLI names its flag, ``--h``), or a label.
    """

    text: str
    variables: tuple[str, ...]
    used: tuple[str, ...]
    key: str
    what: str = field(default="expression", compare=False)
    _root: _Node = field(default=_Number(0), repr=False, compare=False)

    def __str__(self) -> str:
        return self.text

    @functools.cached_property
    def smooth(self) -> bool:
        """Whether the formula is smooth wherever it is finite, from its form alone: only
        +, −, ×, /, integer powers and smooth functions. False means only *maybe* not:
        ``abs``, ``min``, ``max``, ``atan2``, ``sqrt``, ``asin``, ``acos`` or a fractional
        power may have a kink, a jump or an infinite slope (``sqrt((y - 1)**2)``), which
        the ramp and pumping checks then look for."""
        return _smooth(self._root)

    def symbols(self) -> dict[str, sympy.Symbol]:
        """Return the symbols of *all* context variables, in context order.

        Returns
        -------
        dict
            ``{name: symbol(name)}`` for every name in :attr:`variables`, so that generated
            code has the same signature whichever variables a formula happens to use.
        """
        return {name: symbol(name) for name in self.variables}

    def to_sympy(self) -> sympy.Expr:
        """Build the exact SymPy expression of the formula.

        Returns
        -------
        sympy.Expr
            The expression, with real symbols, exact numbers, ``sympy.pi`` and ``sympy.E``.

        Raises
        ------
        InputError
            If SymPy finds the formula undefined or not real (e.g. ``tan(pi/2)`` is complex
            infinity, ``1/(0.3 - 0.1*3)`` divides by an exact zero) although it is finite in
            double precision.
        """
        import sympy

        try:
            expression = _build_sympy(self._root, sympy)
        except RecursionError:  # pragma: no cover - MAX_NODES keeps trees far shallower
            raise _fail(self.what, "is too complex for SymPy") from None
        undefined = (sympy.nan, sympy.zoo, sympy.oo, -sympy.oo)
        if expression.has(*undefined):
            raise _fail(self.what, "is undefined (infinite or NaN) in exact arithmetic")
        if expression.has(sympy.I):
            raise _fail(self.what, "is not real-valued")
        return expression

    def evaluate(self, **values: float | numpy.ndarray) -> numpy.ndarray:
        """Evaluate the formula with NumPy by walking the validated tree.

        Parameters
        ----------
        **values
            A number or array for each variable the formula uses (others of the context may
            be given too). Arrays broadcast against each other.

        Returns
        -------
        numpy.ndarray
            Float64 array with the broadcast shape of all given values (0-d if all are
            scalars). Domain errors give NaN and overflow gives inf, silently; use
            :func:`check_finite_on` to turn them into errors.

        Raises
        ------
        InputError
            If a used variable has no value, a name is not a variable of the context, a value
            is not real numeric, or the shapes do not broadcast.
        """
        import numpy as np

        unknown = [name for name in values if name not in self.variables]
        if unknown:
            raise _fail(
                self.what, f"no variable named {unknown[0]!r}; "
                f"allowed variables: {_list_or_none(self.variables)}"
            )
        missing = [name for name in self.used if name not in values]
        if missing:
            raise _fail(self.what, f"needs a value for variable {missing[0]!r}")
        arrays = {
            name: _as_float_array(self.what, name, value, np) for name, value in values.items()
        }
        try:
            shape = np.broadcast_shapes(*(array.shape for array in arrays.values()))
            with np.errstate(all="ignore"):
                result = _evaluate_numpy(self._root, arrays, np)
                return np.array(np.broadcast_to(np.asarray(result, dtype=float), shape))
        except ValueError as error:
            raise _fail(self.what, f"values of different shapes: {error}") from None

    def check_finite_on(self, **arrays: float | numpy.ndarray) -> None:
        """Check that the formula is finite on sample values; see :func:`check_finite_on`."""
        check_finite_on(self, **arrays)


def check_finite_on(expression: Expression, **arrays: float | numpy.ndarray) -> None:
    """Raise if the formula is NaN or infinite at any of the sample values.

    Parameters
    ----------
    expression
        The parsed formula.
    **arrays
        Sample values for the variables, as for :meth:`Expression.evaluate`.

    Raises
    ------
    InputError
        Naming the first sample (in C order) where the value is not finite, e.g.
        ``h: is not finite at y = 1.5 (value: nan)``.
    """
    import numpy as np

    result = expression.evaluate(**arrays)
    finite = np.isfinite(result)
    if finite.all():
        return
    index = np.unravel_index(int(np.argmin(finite)), result.shape)
    where = []
    for name in expression.variables:
        if name in expression.used:
            sample = np.broadcast_to(np.asarray(arrays[name], dtype=float), result.shape)[index]
            where.append(f"{name} = {float(sample)!r}")
    at = f" at {', '.join(where)}" if where else ""
    raise _fail(expression.what, f"is not finite{at} (value: {float(result[index])!r})",
                separator=" ")


def parse_expression(
    text: object, variables: Sequence[str], *, what: str = "expression"
) -> Expression:
    """Parse and validate a user formula.

    Parameters
    ----------
    text
        The formula, e.g. ``"0.5 + 0.5*(atan(400*(y - 0.02))/pi + 0.5)"``. ``bytes`` are
        accepted if they are valid UTF-8.
    variables
        The variables the formula may use, e.g. ``("y", "s")``.
    what
        What the formula is called in messages: an API parameter
        (``Parameter("h")``, which the CLI names by its flag) or a label (``"ramp.x"``).

    Returns
    -------
    Expression
        The validated formula.

    Raises
    ------
    InputError
        For every problem, with a message ``"<what>: <problem> at column <n>; ..."``.
    """
    try:
        key = (text, tuple(variables), what, isinstance(what, Parameter))
        found = _PARSED.get(key)
    except TypeError:  # unhashable input: parsed (and refused) below
        key, found = None, None
    if found is not None:
        return found
    context = _check_variables(variables, what)
    source = _check_text(text, what)
    expression = _Validator(source, context, what).run()
    if key is not None:
        if len(_PARSED) >= _PARSED_LIMIT:
            _PARSED.clear()
        _PARSED[key] = expression
    return expression


#: Validated formulas by (text, variables, what): an expression is immutable, so a formula
#: given again (simulate called in a loop) is not parsed and validated again.
_PARSED: dict[tuple[Any, tuple[str, ...], str], Expression] = {}
_PARSED_LIMIT = 256


# --------------------------------------------------------------------------------------
# Checks of the inputs before parsing


def _list_or_none(names: Sequence[str]) -> str:
    return ", ".join(names) if names else "(none)"


def _check_variables(variables: object, what: str) -> tuple[str, ...]:
    if isinstance(variables, (str, bytes)) or not isinstance(variables, Sequence):
        raise _fail(what, f"the variables must be a sequence of names, got {variables!r}")
    names = tuple(variables)
    for name in names:
        if not isinstance(name, str) or not name.isascii() or not name.isidentifier():
            raise _fail(what, f"invalid variable name {name!r}")
        if keyword.iskeyword(name) or name.startswith("__"):
            raise _fail(what, f"invalid variable name {name!r}")
        if name in FUNCTIONS or name in CONSTANTS:
            raise _fail(what, f"variable name {name!r} clashes with a function or constant")
    if len(set(names)) != len(names):
        raise _fail(what, f"duplicate variable names in {names!r}")
    return names


@dataclass(frozen=True)
class _Source:
    """The stripped text and how to map its positions back to the text as given."""

    text: str
    lead_lines: int  # newlines stripped from the front
    lead_columns: int  # characters stripped from the front of the first line
    multiline: bool

    def where(self, line: int, column: int) -> str:
        """Describe 1-based ``line``/0-based ``column`` of the stripped text for the user."""
        column += 1 + (self.lead_columns if line == 1 else 0)
        if not self.multiline:
            return f"column {column}"
        return f"line {line + self.lead_lines}, column {column}"

    def where_index(self, index: int) -> str:
        """Describe the 0-based character ``index`` of the stripped text."""
        line = self.text.count("\n", 0, index) + 1
        return self.where(line, index - (self.text.rfind("\n", 0, index) + 1))


def _check_text(text: object, what: str) -> _Source:
    if isinstance(text, (bytes, bytearray)):
        try:
            text = bytes(text).decode("utf-8")
        except UnicodeDecodeError as error:
            raise _fail(
                what, f"is not valid UTF-8 (byte 0x{text[error.start]:02x} at "
                f"position {error.start + 1})"
            ) from None
    if not isinstance(text, str):
        raise _fail(what, f"expected the formula as text, got {type(text).__name__}")
    stripped = text.strip()
    lead = text[: len(text) - len(text.lstrip())]
    source = _Source(
        text=stripped,
        lead_lines=lead.count("\n"),
        lead_columns=len(lead) - (lead.rfind("\n") + 1),
        multiline="\n" in stripped,
    )
    if not stripped:
        raise _fail(what, "is empty; expected a formula such as '0.5 + 0.1*y'")
    if len(stripped) > MAX_TEXT_LENGTH:
        raise _fail(
            what, f"is too long ({len(stripped)} characters; at most {MAX_TEXT_LENGTH})"
        )
    for index, character in enumerate(stripped):
        if " " <= character <= "~" or character in "\t\n\r":
            continue
        at = source.where_index(index)
        code = ord(character)
        if character == "\x00":
            raise _fail(what, f"NUL character at {at}")
        if 0xDC80 <= code <= 0xDCFF:  # how Python decodes undecodable bytes (surrogateescape)
            raise _fail(what, f"is not valid UTF-8 (byte 0x{code - 0xDC00:02x} at {at})")
        if 0xD800 <= code <= 0xDFFF:
            raise _fail(what, f"is not valid UTF-8 (lone surrogate U+{code:04X} at {at})")
        if code < 0x20 or 0x7F <= code < 0xA0:
            raise _fail(what, f"control character U+{code:04X} at {at}")
        hint = _CHARACTER_HINTS.get(character)
        advice = f" (did you mean {hint!r}?)" if hint else ""
        raise _fail(
            what, f"character {character!r} (U+{code:04X}) at {at} is not allowed; "
            f"formulas are plain ASCII{advice}"
        )
    return source


# --------------------------------------------------------------------------------------
# Validation: ast tree -> our own tree, with every limit checked before anything is built


@dataclass(frozen=True, slots=True)
class _Folded:
    """What is known about a constant sub-expression before anything is built."""

    value: float  # its value in double precision (always finite and real)
    bits: int  # estimated size of its exact form in SymPy, in bits


class _Validator:
    def __init__(self, source: _Source, variables: tuple[str, ...], what: str) -> None:
        self.source = source
        self.lines = source.text.split("\n")
        self.variables = variables
        self.what = what
        self.used: set[str] = set()

    # -- helpers ------------------------------------------------------------------------

    def fail(self, problem: str, node: ast.AST | None = None, *, column: int | None = None,
             line: int | None = None, advice: str = "") -> InputError:
        """Build the error for ``problem`` at ``node`` (or the given position)."""
        if node is not None and hasattr(node, "col_offset"):
            line, column = node.lineno, node.col_offset
        at = f" at {self.source.where(line or 1, column)}" if column is not None else ""
        return _fail(self.what, f"{problem}{at}{advice}")

    def names_advice(self) -> str:
        return (
            f"; allowed variables: {_list_or_none(self.variables)}; "
            f"functions: {', '.join(FUNCTIONS)}; constants: {', '.join(CONSTANTS)}"
        )

    def hint(self, name: str, candidates: Sequence[str]) -> str:
        if name in _NAME_HINTS:
            return f" (did you mean {_NAME_HINTS[name]!r}?)"
        same_letters = [candidate for candidate in candidates if candidate.lower() == name.lower()]
        close = same_letters or difflib.get_close_matches(name, candidates, n=1, cutoff=0.75)
        return f" (did you mean {close[0]!r}?)" if close else ""

    def operator_position(self, left: ast.AST, right: ast.AST, symbol_text: str,
                          fallback: ast.AST) -> tuple[int, int]:
        """Find where the operator between ``left`` and ``right`` is in the text."""
        if left.end_lineno == right.lineno:
            line = self.lines[left.end_lineno - 1]
            found = line.find(symbol_text, left.end_col_offset, right.col_offset)
            if found >= 0:
                return left.end_lineno, found
        return fallback.lineno, fallback.col_offset

    # -- driver -------------------------------------------------------------------------

    def run(self) -> Expression:
        text = self.source.text
        try:
            with warnings.catch_warnings():  # e.g. "invalid decimal literal" for "1if"
                warnings.simplefilter("ignore")
                tree = ast.parse(text, mode="eval")
        except SyntaxError as error:
            message = error.msg or "invalid syntax"
            if error.offset == 0:  # the parser ran out of text: point just past its end
                lines = text.split("\n")
                raise self.fail(f"syntax error: {message} (the formula ends too early)",
                                column=len(lines[-1].rstrip()), line=len(lines)) from None
            if error.offset is not None:
                line = error.lineno or 1
                # Python puts an error at the end of the text (an operator with nothing
                # after it: '0.5+') at offset 0 or past the line: name the column after
                # the last character, and say the formula ended there.
                end = len(text.split("\n")[line - 1]) if line <= text.count("\n") + 1 else 0
                column = error.offset - 1
                if not 0 <= column < end:
                    column, message = end, f"{message} (the formula ends too early)"
                raise self.fail(f"syntax error: {message}", column=column,
                                line=line) from None
            raise self.fail(f"syntax error: {message}") from None
        except (ValueError, RecursionError, MemoryError, OverflowError) as error:
            raise self.fail(f"cannot be parsed: {error}") from None
        count = sum(1 for node in ast.walk(tree.body) if isinstance(node, ast.expr))
        if count > MAX_NODES:
            raise self.fail(f"is too complex ({count} terms; at most {MAX_NODES})")
        root, _ = self.convert(tree.body, 1)
        digest = hashlib.sha256(
            f"{_SIGNATURE}\nvariables={','.join(self.variables)}\n{_canonical(root)}".encode()
        ).hexdigest()
        return Expression(
            text=text,
            variables=self.variables,
            used=tuple(sorted(self.used)),
            key=digest,
            what=self.what,
            _root=root,
        )

    def convert(self, node: ast.AST, depth: int) -> tuple[_Node, _Folded | None]:
        """Validate ``node`` and return our node plus its folded value if it is constant."""
        if depth > MAX_DEPTH:
            raise self.fail(f"is nested too deeply (more than {MAX_DEPTH} levels)", node)
        if isinstance(node, ast.Constant):
            return self.convert_constant(node)
        if isinstance(node, ast.Name):
            return self.convert_name(node)
        if isinstance(node, ast.UnaryOp):
            return self.convert_unary(node, depth)
        if isinstance(node, ast.BinOp):
            return self.convert_binary(node, depth)
        if isinstance(node, ast.Call):
            return self.convert_call(node, depth)
        raise self.forbidden(node)

    def forbidden(self, node: ast.AST) -> InputError:
        if isinstance(node, ast.Attribute):  # point at the dot, not at the start of the value
            return self.fail(f"attribute access ('.{node.attr}') is not allowed",
                             line=node.value.end_lineno, column=node.value.end_col_offset)
        if isinstance(node, ast.Subscript):
            return self.fail(_FORBIDDEN_NODES[ast.Subscript], line=node.value.end_lineno,
                             column=node.value.end_col_offset)
        if isinstance(node, ast.Compare):
            symbols = _COMPARE_SYMBOLS.get(type(node.ops[0]), "?")
            line, column = self.operator_position(node.left, node.comparators[0], symbols, node)
            return self.fail(f"comparisons ('{symbols}') are not allowed", column=column,
                             line=line)
        problem = _FORBIDDEN_NODES.get(type(node), f"'{type(node).__name__}' is not allowed")
        return self.fail(problem, node)

    # -- leaves -------------------------------------------------------------------------

    def convert_constant(self, node: ast.Constant) -> tuple[_Node, _Folded]:
        value = node.value
        if isinstance(value, bool):
            raise self.fail(f"booleans ({value}) are not allowed", node)
        if value is None:
            raise self.fail("'None' is not allowed", node)
        if isinstance(value, str):
            raise self.fail("strings are not allowed", node)
        if isinstance(value, bytes):
            raise self.fail("bytes literals are not allowed", node)
        if isinstance(value, complex):
            raise self.fail("complex numbers are not allowed", node)
        if isinstance(value, int):
            if abs(value) > _LARGEST_DOUBLE:
                raise self.fail("number is too large (overflows a double)", node)
            return _Number(value), _Folded(float(value), max(1, value.bit_length()))
        if isinstance(value, float):
            exact = self.exact_float(node, value)
            bits = exact.numerator.bit_length() + exact.denominator.bit_length()
            return _Number(exact), _Folded(value, max(1, bits))
        raise self.fail(f"the literal {value!r} is not allowed", node)

    def exact_float(self, node: ast.Constant, value: float) -> Fraction:
        """The exact value of a float literal's decimal text (guarding huge exponents)."""
        if not math.isfinite(value):
            raise self.fail("number is too large (overflows a double)", node)
        digits = (ast.get_source_segment(self.source.text, node) or repr(value)).replace("_", "")
        if value == 0.0:
            # 1e-999999 is 0.0 as a double: do not let Fraction compute 10**999999.
            mantissa = re.split("[eE]", digits, maxsplit=1)[0]
            if re.search("[1-9]", mantissa):
                raise self.fail("number is too small (underflows a double)", node)
            return Fraction(0)
        # A finite non-zero double of at most MAX_TEXT_LENGTH characters has a modest exponent.
        return Fraction(digits)

    def convert_name(self, node: ast.Name) -> tuple[_Node, _Folded | None]:
        name = node.id
        if name in self.variables:
            self.used.add(name)
            return _Variable(name), None
        if name in CONSTANTS:
            return _Constant(name), _Folded(CONSTANTS[name], 1)
        if name in FUNCTIONS:
            raise self.fail(f"function '{name}' must be called, e.g. {name}(...)", node)
        if name.startswith("__"):
            raise self.fail(f"names with double underscores ('{name}') are not allowed", node)
        candidates = [*self.variables, *FUNCTIONS, *CONSTANTS]
        raise self.fail(
            f"unknown name '{name}'", node,
            advice=self.hint(name, candidates) + self.names_advice(),
        )

    # -- operators ----------------------------------------------------------------------

    def convert_unary(self, node: ast.UnaryOp, depth: int) -> tuple[_Node, _Folded | None]:
        if isinstance(node.op, ast.Not):
            raise self.fail("'not' is not allowed", node)
        if isinstance(node.op, ast.Invert):
            raise self.fail("operator '~' is not supported", node)
        op = "-" if isinstance(node.op, ast.USub) else "+"
        operand, folded = self.convert(node.operand, depth + 1)
        if folded is not None and op == "-":
            folded = _Folded(-folded.value, folded.bits)
        return _Unary(op, operand), folded

    def convert_binary(self, node: ast.BinOp, depth: int) -> tuple[_Node, _Folded | None]:
        op = _BINARY_SYMBOLS.get(type(node.op), "?")
        if op not in _ALLOWED_BINARY:
            line, column = self.operator_position(node.left, node.right, op, node)
            advice = " (use ** for powers)" if op == "^" else ""
            raise self.fail(
                f"operator '{op}' is not supported{advice}; allowed: + - * / **",
                column=column, line=line,
            )
        chained = (
            isinstance(node.left, ast.BinOp)
            and op in _CHAIN_GROUP
            and _CHAIN_GROUP.get(_BINARY_SYMBOLS.get(type(node.left.op), "")) == _CHAIN_GROUP[op]
        )
        left, left_folded = self.convert(node.left, depth if chained else depth + 1)
        right, right_folded = self.convert(node.right, depth + 1)
        position = self.operator_position(node.left, node.right, op, node)
        if (
            op == "**"
            and left_folded is None
            and right_folded is not None
            and abs(right_folded.value) > MAX_SYMBOLIC_EXPONENT
        ):
            raise self.fail(
                f"exponent {right_folded.value:g} is too large for a non-constant base "
                f"(|exponent| must be at most {MAX_SYMBOLIC_EXPONENT})",
                column=position[1], line=position[0],
            )
        folded = None
        if left_folded is not None and right_folded is not None:
            folded = self.fold_binary(op, left_folded, right_folded, position)
        return _Binary(op, left, right), folded

    def fold_binary(self, op: str, left: _Folded, right: _Folded,
                    position: tuple[int, int]) -> _Folded:
        """Evaluate a constant operation in double precision, refusing unsafe results."""
        a, b = left.value, right.value
        line, column = position
        try:
            if op == "+":
                value = a + b
            elif op == "-":
                value = a - b
            elif op == "*":
                value = a * b
            elif op == "/":
                value = a / b
            else:
                value = a**b
        except ZeroDivisionError:
            raise self.fail("division by zero", column=column, line=line) from None
        except OverflowError:
            raise self.fail("constant overflows a double", column=column, line=line) from None
        factors = (a, b) if op in ("*", "/", "**") else ()
        if op == "**":
            # SymPy computes rational powers exactly: the double may be fine while the exact
            # form is huge, e.g. (1 + 1e-9)**(10**9) is about e but has 10**10 digits.
            bits = left.bits * max(1, math.ceil(abs(b))) + right.bits
        else:
            bits = left.bits + right.bits + 1
        return self.checked(_Folded(value, bits), factors, column, line)

    def checked(self, folded: _Folded, factors: tuple[float, ...], column: int,
                line: int) -> _Folded:
        """Refuse complex, non-finite and underflowing constant values."""
        value = folded.value
        if isinstance(value, complex):
            raise self.fail("constant is not a real number", column=column, line=line)
        if not math.isfinite(value):
            raise self.fail("constant overflows a double", column=column, line=line)
        if value == 0.0 and factors and all(factor != 0.0 for factor in factors):
            raise self.fail("constant underflows a double", column=column, line=line)
        if folded.bits > MAX_EXACT_BITS:
            raise self.fail("constant is too large to compute exactly (its exact form has more "
                            f"than {MAX_EXACT_BITS} bits)", column=column, line=line)
        return folded

    # -- calls --------------------------------------------------------------------------

    def convert_call(self, node: ast.Call, depth: int) -> tuple[_Node, _Folded | None]:
        function = node.func
        if not isinstance(function, ast.Name):
            if isinstance(function, (ast.Attribute, ast.Subscript)):
                raise self.forbidden(function)
            raise self.fail(
                "only the whitelisted functions can be called, not an expression", node,
                advice=f"; functions: {', '.join(FUNCTIONS)}",
            )
        name = function.id
        if name not in FUNCTIONS:
            if name in CONSTANTS:
                raise self.fail(f"'{name}' is a constant, not a function", node)
            if name in self.variables:
                raise self.fail(f"'{name}' is a variable, not a function (write '*' to multiply)",
                                node)
            if name.startswith("__"):
                raise self.fail(f"names with double underscores ('{name}') are not allowed",
                                node)
            raise self.fail(
                f"unknown function '{name}'", node,
                advice=self.hint(name, list(FUNCTIONS)) + f"; functions: {', '.join(FUNCTIONS)}",
            )
        for argument in node.keywords:
            if argument.arg is None:
                raise self.fail(f"'**' arguments are not allowed in {name}()", argument)
            raise self.fail(f"keyword arguments ('{argument.arg}=') are not allowed in {name}()",
                            argument)
        for argument in node.args:
            if isinstance(argument, ast.Starred):
                raise self.fail(f"starred arguments ('*...') are not allowed in {name}()",
                                argument)
        fewest, most = FUNCTIONS[name]
        given = len(node.args)
        if given < fewest or (most is not None and given > most):
            if most == fewest:
                plural = "argument" if fewest == 1 else "arguments"
                expected = f"exactly {fewest} {plural}"
            else:
                expected = f"at least {fewest} arguments"
            raise self.fail(f"{name}() takes {expected} ({given} given)", node)
        converted = [self.convert(argument, depth + 1) for argument in node.args]
        args = tuple(argument for argument, _ in converted)
        folded_args = [folded for _, folded in converted]
        folded = None
        if all(item is not None for item in folded_args):
            folded = self.fold_call(name, folded_args, node)  # type: ignore[arg-type]
        return _Call(name, args), folded

    def fold_call(self, name: str, args: list[_Folded], node: ast.Call) -> _Folded:
        values = [arg.value for arg in args]
        bits = sum(arg.bits for arg in args) + 1
        if name == "atan2" and values[0] == 0.0 and values[1] == 0.0:
            raise self.fail("atan2(0, 0) is undefined", node)
        if name == "atan2":
            values[0] += 0.0  # no -0.0 in exact arithmetic, see _evaluate_numpy
        try:
            value = _MATH_FUNCTIONS[name](*values)
        except ValueError:
            raise self.fail(f"{name}() is undefined for this constant argument", node) from None
        except OverflowError:
            raise self.fail("constant overflows a double", node) from None
        factors = tuple(values) if name == "exp" else ()
        return self.checked(_Folded(value, bits), factors, node.col_offset, node.lineno)


_MATH_FUNCTIONS: dict[str, Callable[..., float]] = {
    "sin": math.sin,
    "cos": math.cos,
    "tan": math.tan,
    "asin": math.asin,
    "acos": math.acos,
    "atan": math.atan,
    "atan2": math.atan2,
    "sinh": math.sinh,
    "cosh": math.cosh,
    "tanh": math.tanh,
    "exp": math.exp,
    "log": math.log,
    "sqrt": math.sqrt,
    "abs": abs,
    "min": min,
    "max": max,
}


# --------------------------------------------------------------------------------------
# Builders: validated tree -> SymPy, validated tree -> NumPy values


def _build_sympy(node: _Node, sp: ModuleType) -> sympy.Expr:
    if isinstance(node, _Number):
        if isinstance(node.value, Fraction):
            return sp.Rational(node.value.numerator, node.value.denominator)
        return sp.Integer(node.value)
    if isinstance(node, _Variable):
        return symbol(node.name)
    if isinstance(node, _Constant):
        return sp.pi if node.name == "pi" else sp.E
    if isinstance(node, _Unary):
        operand = _build_sympy(node.operand, sp)
        return -operand if node.op == "-" else operand
    if isinstance(node, _Binary):
        left = _build_sympy(node.left, sp)
        right = _build_sympy(node.right, sp)
        if node.op == "+":
            return left + right
        if node.op == "-":
            return left - right
        if node.op == "*":
            return left * right
        if node.op == "/":
            return left / right
        return left**right
    functions = {
        "sin": sp.sin,
        "cos": sp.cos,
        "tan": sp.tan,
        "asin": sp.asin,
        "acos": sp.acos,
        "atan": sp.atan,
        "atan2": sp.atan2,
        "sinh": sp.sinh,
        "cosh": sp.cosh,
        "tanh": sp.tanh,
        "exp": sp.exp,
        "log": sp.log,
        "sqrt": sp.sqrt,
        "abs": sp.Abs,
        "min": sp.Min,
        "max": sp.Max,
    }
    return functions[node.function](*(_build_sympy(arg, sp) for arg in node.args))


def _as_float_array(what: str, name: str, value: object, np: ModuleType) -> numpy.ndarray:
    try:
        array = np.asarray(value)
    except (TypeError, ValueError) as error:  # e.g. ragged nested lists
        raise _fail(what, f"the value of {name!r} is not an array: {error}") from None
    if array.dtype.kind not in "iuf":
        raise _fail(
            what, f"the value of {name!r} must be real numbers, got {array.dtype} data"
        )
    return array.astype(float, copy=False)


def _evaluate_numpy(node: _Node, values: dict[str, numpy.ndarray], np: ModuleType) -> object:
    if isinstance(node, _Number):
        return float(node.value)
    if isinstance(node, _Variable):
        return values[node.name]
    if isinstance(node, _Constant):
        return CONSTANTS[node.name]
    if isinstance(node, _Unary):
        operand = _evaluate_numpy(node.operand, values, np)
        return np.negative(operand) if node.op == "-" else operand
    if isinstance(node, _Binary):
        left = _evaluate_numpy(node.left, values, np)
        right = _evaluate_numpy(node.right, values, np)
        operations = {
            "+": np.add,
            "-": np.subtract,
            "*": np.multiply,
            "/": np.divide,
            "**": np.power,
        }
        return operations[node.op](left, right)
    args = [_evaluate_numpy(arg, values, np) for arg in node.args]
    if node.function == "min":
        return _reduce(np.minimum, args)
    if node.function == "max":
        return _reduce(np.maximum, args)
    if node.function == "atan2":
        # Follow the exact meaning (SymPy), not IEEE: there is no -0.0, so atan2(-0.0, -1) is
        # pi, not -pi; and atan2(0, 0) is undefined (NaN), not 0.
        opposite, adjacent = np.add(args[0], 0.0), args[1]
        angle = np.arctan2(opposite, adjacent)
        return np.where((opposite == 0) & (adjacent == 0), np.nan, angle)
    functions = {
        "sin": np.sin,
        "cos": np.cos,
        "tan": np.tan,
        "asin": np.arcsin,
        "acos": np.arccos,
        "atan": np.arctan,
        "atan2": np.arctan2,
        "sinh": np.sinh,
        "cosh": np.cosh,
        "tanh": np.tanh,
        "exp": np.exp,
        "log": np.log,
        "sqrt": np.sqrt,
        "abs": np.abs,
    }
    return functions[node.function](*args)


def _reduce(function: Callable[[object, object], object], args: list[object]) -> object:
    result = args[0]
    for arg in args[1:]:
        result = function(result, arg)
    return result
