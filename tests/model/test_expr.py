"""Tests of the safe expression parser :mod:`halfpipe_cli.config.expr`."""

from __future__ import annotations

import ast
import builtins
import cmath
import contextlib
import functools
import importlib
import io
import math
import os
import random
import subprocess
import sys
import tempfile
import tokenize
import warnings
import zlib
from collections.abc import Callable, Iterator
from pathlib import Path
from unittest import mock

import numpy as np
import pytest
import sympy
import sympy.parsing.sympy_parser
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from halfpipe_cli.config import expr as expr_module
from halfpipe_cli.config.expr import (
    MAX_DEPTH,
    MAX_TEXT_LENGTH,
    Expression,
    check_finite_on,
    parse_expression,
    symbol,
)
from halfpipe_cli.errors import InputError
from tests.conftest import watchdog

LAMBDIFY_MODULE = importlib.import_module("sympy.utilities.lambdify")  # the attribute of
# sympy.utilities with that name is the function, which shadows the module
REPO_ROOT = Path(__file__).resolve().parents[2]
VARIABLES = ("y", "s")
Y, S = sympy.Symbol("y", real=True), sympy.Symbol("s", real=True)
Y_VALUE, S_VALUE = 0.3, 0.7

# A file that any successful injection in these tests would create.
CANARY = Path(tempfile.mkdtemp(prefix="halfpipe-canary-")) / "CANARY"


def parse(text: object, variables: tuple[str, ...] = VARIABLES, what: str = "--h") -> Expression:
    return parse_expression(text, variables, what=what)


# --------------------------------------------------------------------------------------
# Valid formulas: (text, SymPy meaning, numeric meaning at y=0.3, s=0.7)

R = sympy.Rational
VALID: list[tuple[str, sympy.Expr, Callable[[float, float], float]]] = [
    ("1", sympy.Integer(1), lambda y, s: 1.0),
    ("0.02", R(1, 50), lambda y, s: 0.02),
    ("0.1 + 0.2", R(3, 10), lambda y, s: 0.1 + 0.2),
    ("y", Y, lambda y, s: y),
    ("-y", -Y, lambda y, s: -y),
    ("+y", Y, lambda y, s: y),
    ("y + s", Y + S, lambda y, s: y + s),
    ("y - s", Y - S, lambda y, s: y - s),
    ("y * s", Y * S, lambda y, s: y * s),
    ("y / s", Y / S, lambda y, s: y / s),
    ("y ** 2", Y**2, lambda y, s: y**2),
    ("y ** -2", Y**-2, lambda y, s: y**-2),
    ("y ** 0.5", sympy.sqrt(Y), lambda y, s: math.sqrt(y)),
    ("y ** 64", Y**64, lambda y, s: y**64),
    ("s ** y", S**Y, lambda y, s: s**y),
    ("2 ** y", 2**Y, lambda y, s: 2**y),
    ("e ** y", sympy.exp(Y), lambda y, s: math.e**y),
    ("pi * y", sympy.pi * Y, lambda y, s: math.pi * y),
    ("sin(y)", sympy.sin(Y), lambda y, s: math.sin(y)),
    ("cos(y)", sympy.cos(Y), lambda y, s: math.cos(y)),
    ("tan(y)", sympy.tan(Y), lambda y, s: math.tan(y)),
    ("asin(y)", sympy.asin(Y), lambda y, s: math.asin(y)),
    ("acos(y)", sympy.acos(Y), lambda y, s: math.acos(y)),
    ("atan(y)", sympy.atan(Y), lambda y, s: math.atan(y)),
    ("atan2(y, s)", sympy.atan2(Y, S), lambda y, s: math.atan2(y, s)),
    ("atan2(-y, -s)", sympy.atan2(-Y, -S), lambda y, s: math.atan2(-y, -s)),
    ("sinh(y)", sympy.sinh(Y), lambda y, s: math.sinh(y)),
    ("cosh(y)", sympy.cosh(Y), lambda y, s: math.cosh(y)),
    ("tanh(y)", sympy.tanh(Y), lambda y, s: math.tanh(y)),
    ("exp(y)", sympy.exp(Y), lambda y, s: math.exp(y)),
    ("log(y)", sympy.log(Y), lambda y, s: math.log(y)),
    ("sqrt(y)", sympy.sqrt(Y), lambda y, s: math.sqrt(y)),
    ("abs(y - s)", sympy.Abs(Y - S), lambda y, s: abs(y - s)),
    ("abs(-3)", sympy.Integer(3), lambda y, s: 3.0),
    ("min(y, s)", sympy.Min(Y, S), lambda y, s: min(y, s)),
    ("max(y, s)", sympy.Max(Y, S), lambda y, s: max(y, s)),
    ("min(y, s, 0.5)", sympy.Min(Y, S, R(1, 2)), lambda y, s: min(y, s, 0.5)),
    ("max(y, s, 0.5, 1)", sympy.Max(Y, S, 1), lambda y, s: max(y, s, 0.5, 1)),
    (
        "0.5 + 0.5*(atan(400*(y - 0.02))/pi + 0.5)",
        R(1, 2) + R(1, 2) * (sympy.atan(400 * (Y - R(1, 50))) / sympy.pi + R(1, 2)),
        lambda y, s: 0.5 + 0.5 * (math.atan(400 * (y - 0.02)) / math.pi + 0.5),
    ),
    ("1e-3 * y", R(1, 1000) * Y, lambda y, s: 1e-3 * y),
    ("1_000 * y", 1000 * Y, lambda y, s: 1000 * y),
    ("0x10 + y", 16 + Y, lambda y, s: 16 + y),
    (".5 * y", Y / 2, lambda y, s: 0.5 * y),
    ("5. * y", 5 * Y, lambda y, s: 5.0 * y),
    ("1.5e2", sympy.Integer(150), lambda y, s: 150.0),
    ("2.5E-1", R(1, 4), lambda y, s: 0.25),
    ("2**10", sympy.Integer(1024), lambda y, s: 1024.0),
    ("10**-6", R(1, 10**6), lambda y, s: 1e-6),
    ("2**1000 / 2**999", sympy.Integer(2), lambda y, s: 2.0),
    ("-2**2", sympy.Integer(-4), lambda y, s: -4.0),
    ("(-2)**2", sympy.Integer(4), lambda y, s: 4.0),
    ("2**3**2", sympy.Integer(512), lambda y, s: 512.0),
    ("y - s - 1", Y - S - 1, lambda y, s: y - s - 1),
    ("y / s / 2", Y / S / 2, lambda y, s: y / s / 2),
    ("((((y))))", Y, lambda y, s: y),
    ("1/3", R(1, 3), lambda y, s: 1 / 3),
    ("sin(y)**2 + cos(y)**2", sympy.sin(Y) ** 2 + sympy.cos(Y) ** 2, lambda y, s: 1.0),
    (
        "exp(-y**2/2)/sqrt(2*pi)",
        sympy.exp(-(Y**2) / 2) / sympy.sqrt(2 * sympy.pi),
        lambda y, s: math.exp(-(y**2) / 2) / math.sqrt(2 * math.pi),
    ),
    ("sqrt(y**2 + s**2)", sympy.sqrt(Y**2 + S**2), lambda y, s: math.hypot(y, s)),
    ("log(exp(y))", Y, lambda y, s: y),
    ("3*y**2 - 2*y + 1", 3 * Y**2 - 2 * Y + 1, lambda y, s: 3 * y**2 - 2 * y + 1),
    ("y ** y ** y ** 2", Y ** (Y ** (Y**2)), lambda y, s: y ** (y ** (y**2))),
    ("9 ** (9 ** y)", 9 ** (9**Y), lambda y, s: 9 ** (9**y)),
    ("  y  +  1  ", Y + 1, lambda y, s: y + 1),
    ("y  # a comment", Y, lambda y, s: y),
    ("(y +\n s)", Y + S, lambda y, s: y + s),
    ("1e-300 * 1e300 * y", Y, lambda y, s: y),
    ("pi", sympy.pi, lambda y, s: math.pi),
    ("e", sympy.E, lambda y, s: math.e),
]


@pytest.mark.parametrize(("text", "meaning", "numeric"), VALID, ids=[v[0] for v in VALID])
def test_valid_expression_has_the_expected_meaning(
    text: str, meaning: sympy.Expr, numeric: Callable[[float, float], float]
) -> None:
    expression = parse(text)
    built = expression.to_sympy()
    assert built == meaning or sympy.simplify(built - meaning) == 0, (built, meaning)
    value = expression.evaluate(y=Y_VALUE, s=S_VALUE)
    assert value.shape == ()
    assert value.dtype == np.float64
    assert math.isclose(float(value), numeric(Y_VALUE, S_VALUE), rel_tol=1e-12, abs_tol=1e-15)
    assert expression.text == text.strip()
    assert expression.variables == VARIABLES
    assert expression.used == tuple(sorted(str(x) for x in meaning.free_symbols))


def test_there_are_enough_valid_cases() -> None:
    assert len(VALID) >= 40


def test_float_literals_are_exact_rationals_of_their_text() -> None:
    assert parse("0.02").to_sympy() == R(1, 50)
    assert isinstance(parse("0.02").to_sympy(), sympy.Rational)
    assert parse("1.25e-2").to_sympy() == R(1, 80)
    # The same double, different decimal text: a different exact number and key.
    short, long = parse("0.1"), parse("0.1000000000000000055511151231257827")
    assert float(short.evaluate()) == float(long.evaluate())
    assert short.to_sympy() != long.to_sympy()
    assert short.key != long.key


def test_integer_literals_become_sympy_integers() -> None:
    built = parse("12345678901234567890").to_sympy()
    assert isinstance(built, sympy.Integer)
    assert built == 12345678901234567890


def test_big_exact_constants_stay_exact() -> None:
    assert parse("2**1000").to_sympy() == sympy.Integer(2) ** 1000
    assert parse("9**9").to_sympy() == 387420489


def test_used_is_sorted_and_variables_keep_their_order() -> None:
    expression = parse_expression("s + y*t", ("y", "t", "s"))
    assert expression.variables == ("y", "t", "s")
    assert expression.used == ("s", "t", "y")
    assert parse_expression("pi + 1", ("y",)).used == ()


def test_bytes_in_utf8_are_accepted() -> None:
    assert parse(b"y + 1").to_sympy() == Y + 1


def test_deep_but_legal_nesting_and_long_sums_are_accepted() -> None:
    nested = "sin(" * (MAX_DEPTH - 1) + "y" + ")" * (MAX_DEPTH - 1)
    assert parse(nested).used == ("y",)
    long_sum = " + ".join(f"{k}*y" for k in range(1, 60))  # a flat chain is one level
    assert len(long_sum) <= MAX_TEXT_LENGTH
    assert parse(long_sum).to_sympy() == sum(range(1, 60)) * Y


# --------------------------------------------------------------------------------------
# Hostile or broken inputs: (text, regex the message must match)

HOSTILE: list[tuple[object, str]] = [
    ("__import__('os').system('touch CANARY')", r"attribute access \('\.system'\)"),
    ("__import__('os')", r"double underscores \('__import__'\)"),
    ("__builtins__", r"double underscores \('__builtins__'\)"),
    ("().__class__.__bases__[0].__subclasses__()", r"attribute access \('\.__subclasses__'\)"),
    ("open('x','w')", r"unknown function 'open'"),
    ("exec('1')", r"unknown function 'exec'"),
    ("eval('1')", r"unknown function 'eval'"),
    ("globals()", r"unknown function 'globals'"),
    ("lambda: 1", r"lambda functions are not allowed"),
    ("[x for x in ()]", r"comprehensions are not allowed"),
    ("{x: 1 for x in ()}", r"comprehensions are not allowed"),
    ("(x for x in ())", r"generator expressions are not allowed"),
    ("y if y else 1", r"conditional expressions .* are not allowed"),
    ("1 if True else __import__('os')", r"conditional expressions"),
    ("f'{y}'", r"f-strings are not allowed"),
    ("y.real", r"attribute access \('\.real'\) is not allowed at column 2"),
    ("sin.__call__(y)", r"attribute access \('\.__call__'\)"),
    ("y[0]", r"indexing or slicing .* at column 2"),
    ("y[0:1]", r"indexing or slicing"),
    ("(y:=1)", r"assignment expressions \(':='\)"),
    ("sin(y, key=1)", r"keyword arguments \('key='\) are not allowed in sin\(\) at column 8"),
    ("sin(**{})", r"'\*\*' arguments are not allowed"),
    ("*y", r"syntax error"),
    ("sin(*y)", r"starred arguments"),
    ("9**9**9", r"overflows a double"),
    ("10**400", r"overflows a double at column 3"),
    ("2**(2**20)", r"overflows a double"),
    ("(1.0000001**1000)**1000", r"too large to compute exactly"),
    ("1e309", r"number is too large \(overflows a double\) at column 1"),
    ("-1e309", r"overflows a double\) at column 2"),
    ("1" + "0" * 309, r"number is too large"),
    ("1e-400", r"underflows a double"),
    ("exp(-1000)", r"underflows a double"),
    ("exp(1000)", r"overflows a double"),
    ("1/0", r"division by zero at column 2"),
    ("log(0)", r"log\(\) is undefined"),
    ("sqrt(-1)", r"sqrt\(\) is undefined"),
    ("acos(2)", r"acos\(\) is undefined"),
    ("atan2(0, 0)", r"atan2\(0, 0\) is undefined"),
    ("(-8)**(1/3)", r"not a real number"),
    ('"y"', r"strings are not allowed"),
    ("y + 'a'", r"strings are not allowed at column 5"),
    ('b"y"', r"bytes literals are not allowed"),
    ("''", r"strings are not allowed"),
    ("", r"is empty"),
    ("   ", r"is empty"),
    ("\t\n", r"is empty"),
    ("y+" * 5000 + "y", r"too long \(10001 characters; at most 500\)"),
    ("(" * 1000 + "y" + ")" * 1000, r"too long"),
    ("(" * 201 + "y" + ")" * 201, r"syntax error: too many nested parentheses"),
    ("sin(" * (MAX_DEPTH + 1) + "y" + ")" * (MAX_DEPTH + 1), r"nested too deeply"),
    ("-" * (MAX_DEPTH + 1) + "y", r"nested too deeply"),
    ("y+" * 249 + "y", r"too complex \(499 terms; at most 256\)"),
    ("\x00", r"NUL character at column 1"),
    ("y\x00", r"NUL character at column 2"),
    (b"y\xff\xfe", r"not valid UTF-8 \(byte 0xff at position 2\)"),
    ("y + \udcff", r"not valid UTF-8 \(byte 0xff at column 5\)"),
    ("y\x07", r"control character U\+0007 at column 2"),
    ("y \u2212 1", r"'\u2212' \(U\+2212\) at column 3 .*did you mean '-'"),
    ("2\u03c0", r"U\+03C0.*did you mean 'pi'"),
    ("True", r"booleans \(True\) are not allowed"),
    ("False", r"booleans \(False\) are not allowed"),
    ("None", r"'None' is not allowed"),
    ("1j", r"complex numbers are not allowed"),
    ("...", r"the literal Ellipsis is not allowed"),
    ("sin", r"function 'sin' must be called"),
    ("sin()", r"sin\(\) takes exactly 1 argument \(0 given\)"),
    ("sin(y, s)", r"sin\(\) takes exactly 1 argument \(2 given\)"),
    ("atan2(y)", r"atan2\(\) takes exactly 2 arguments \(1 given\)"),
    ("min(y)", r"min\(\) takes at least 2 arguments \(1 given\)"),
    ("e(y)", r"'e' is a constant, not a function"),
    ("pi(1)", r"'pi' is a constant, not a function"),
    ("y(2)", r"'y' is a variable, not a function"),
    ("sin(y)(2)", r"only the whitelisted functions can be called"),
    ("y @ y", r"operator '@' is not supported.* at column 3"),
    ("y // 2", r"operator '//' is not supported"),
    ("y % 2", r"operator '%' is not supported"),
    ("y ^ 2", r"operator '\^' is not supported \(use \*\* for powers\)"),
    ("y << 1", r"operator '<<' is not supported"),
    ("y & 1", r"operator '&' is not supported"),
    ("y | 1", r"operator '\|' is not supported"),
    ("y < 1", r"comparisons \('<'\) are not allowed at column 3"),
    ("y == 1", r"comparisons \('=='\)"),
    ("y and 1", r"boolean operators"),
    ("y or 1", r"boolean operators"),
    ("not y", r"'not' is not allowed"),
    ("~y", r"operator '~' is not supported"),
    ("y ** y ** y ** 999", r"exponent 999 is too large for a non-constant base"),
    ("y ** 65", r"exponent 65 is too large"),
    ("sin(y) ** -100", r"exponent -100 is too large"),
    ("z", r"unknown name 'z' at column 1; allowed variables: y, s; functions: .*; constants: pi"),
    ("Y + 1", r"unknown name 'Y' .*did you mean 'y'"),
    ("ln(y)", r"unknown function 'ln' .*did you mean 'log'"),
    ("arctan(y)", r"unknown function 'arctan' .*did you mean 'atan'"),
    ("y; 1", r"syntax error"),
    ("y = 1", r"syntax error"),
    ("import os", r"syntax error"),
    ("(1, 2)", r"tuples"),
    ("[1]", r"lists"),
    ("{1}", r"sets"),
    ("{}", r"dicts"),
    ("await y", r"'await' is not allowed"),
    ("(yield)", r"'yield' is not allowed"),
    ("0.5.real", r"attribute access"),
]


@pytest.mark.parametrize(("text", "pattern"), HOSTILE, ids=[repr(h[0])[:40] for h in HOSTILE])
def test_hostile_input_is_rejected_with_a_clear_message(
    text: object, pattern: str, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    monkeypatch.chdir(tmp_path)  # the relative 'CANARY' of the injection attempts goes here
    with watchdog(30, f"parsing {text!r:.40}"), forbid_code_execution() as calls, \
            pytest.raises(InputError) as raised:
        parse(text)
    message = str(raised.value)
    assert message.startswith("--h: ")
    assert raised.value.message == message
    assert raised.value.exit_code == 2
    assert_matches(pattern, message)
    assert calls == []
    assert list(tmp_path.iterdir()) == []


def assert_matches(pattern: str, message: str) -> None:
    import re

    assert re.search(pattern, message), f"{pattern!r} not in {message!r}"


def test_there_are_enough_hostile_cases() -> None:
    assert len(HOSTILE) >= 40


@pytest.mark.parametrize("value", [42, 3.5, None, ["y"], object(), Path("y")])
def test_non_text_input_is_rejected(value: object) -> None:
    with pytest.raises(InputError, match=r"^--h: expected the formula as text, got "):
        parse(value)


def test_message_names_the_option_the_problem_and_the_column() -> None:
    with pytest.raises(InputError) as raised:
        parse("y + z")
    assert str(raised.value).startswith(
        "--h: unknown name 'z' at column 5; allowed variables: y, s; functions: sin, cos, "
    )
    with pytest.raises(InputError, match="allowed variables: \\(none\\)"):
        parse_expression("y", (), what="ramp.x")


def test_columns_count_in_the_text_as_given() -> None:
    with pytest.raises(InputError, match=r"unknown name 'z' at column 7;"):
        parse("  y + z")
    with pytest.raises(InputError, match=r"unknown name 'z' at line 2, column 3;"):
        parse("(y\n+ z)")


@pytest.mark.parametrize(
    ("variables", "pattern"),
    [
        ("ys", "sequence of names"),
        (("y", "y"), "duplicate"),
        (("pi",), "clashes"),
        (("sin",), "clashes"),
        (("__x",), "invalid variable name"),
        (("lambda",), "invalid variable name"),
        (("x-1",), "invalid variable name"),
        ((1,), "invalid variable name"),
    ],
)
def test_invalid_variable_lists_are_rejected(variables: object, pattern: str) -> None:
    with pytest.raises(InputError, match=pattern):
        parse_expression("1", variables)  # type: ignore[arg-type]


# --------------------------------------------------------------------------------------
# Keys, symbols, evaluation


def test_key_ignores_whitespace_comments_and_redundant_parentheses() -> None:
    key = parse("0.5 + 0.5*(atan(400*(y - 0.02))/pi + 0.5)").key
    assert len(key) == 64 and int(key, 16) >= 0
    assert parse("  0.5+0.5*( atan( 400*(y-0.02) )/pi+0.5 )  # h").key == key
    assert parse("(0.5 + (0.5*((atan(400*(y - 0.020))/pi) + 0.5)))").key == key
    assert parse("0.5 + 0.5*(atan(400*(y - 0.03))/pi + 0.5)").key != key
    assert parse_expression("0.5 + 0.5*(atan(400*(y - 0.02))/pi + 0.5)", ("y",)).key != key
    assert parse("y + s").key != parse("s + y").key  # the tree, not the meaning


def test_key_is_stable_across_versions() -> None:
    # A change here invalidates every cache built on keys: bump _SIGNATURE deliberately.
    assert parse_expression("sin(y) + 0.5", ("y",)).key == STABLE_KEY


STABLE_KEY = "e38e8786464cab59a54f1a9bf51581c2c909ddb86e2bc817a6aa6fa8e08d6e7d"


def test_expression_is_frozen_and_compares_by_value() -> None:
    first, second = parse("y + 1"), parse("y + 1")
    assert first == second and hash(first) == hash(second)
    with pytest.raises(AttributeError):
        first.text = "y"  # type: ignore[misc]
    assert str(first) == "y + 1"


def test_symbols_are_real_and_shared() -> None:
    assert symbol("y") == Y
    assert symbol("y").is_real
    assert symbol("y") != sympy.Symbol("y")
    expression = parse_expression("2*y", ("s", "y"))
    assert expression.symbols() == {"s": S, "y": Y}
    assert list(expression.symbols()) == ["s", "y"]
    assert expression.to_sympy().free_symbols == {symbol("y")}


def test_evaluate_broadcasts_arrays() -> None:
    expression = parse("y * s + 1")
    ys = np.array([0.0, 1.0, 2.0])
    assert np.array_equal(expression.evaluate(y=ys, s=2.0), ys * 2.0 + 1)
    grid = expression.evaluate(y=ys[:, None], s=np.array([1.0, 10.0]))
    assert grid.shape == (3, 2)
    assert np.array_equal(parse("2").evaluate(y=ys), np.full(3, 2.0))
    assert np.array_equal(parse("y").evaluate(y=[1, 2]), np.array([1.0, 2.0]))


def test_evaluate_errors_are_input_errors() -> None:
    expression = parse("y + s")
    with pytest.raises(InputError, match="--h: needs a value for variable 's'"):
        expression.evaluate(y=1.0)
    with pytest.raises(InputError, match="no variable named 'z'"):
        expression.evaluate(y=1.0, s=1.0, z=1.0)
    with pytest.raises(InputError, match="must be real numbers"):
        expression.evaluate(y="1", s=1.0)
    with pytest.raises(InputError, match="must be real numbers"):
        expression.evaluate(y=1j, s=1.0)
    with pytest.raises(InputError, match="not an array"):
        expression.evaluate(y=[[1.0], [1.0, 2.0]], s=1.0)
    with pytest.raises(InputError, match="different shapes"):
        expression.evaluate(y=np.zeros(3), s=np.zeros(4))


def test_evaluate_gives_nan_and_inf_silently() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        values = parse("log(y) + 1/s").evaluate(y=np.array([-1.0, 1.0]), s=np.array([1.0, 0.0]))
    assert math.isnan(values[0]) and math.isinf(values[1])


def test_check_finite_on_names_the_first_bad_sample() -> None:
    expression = parse("sqrt(1 - y)")
    check_finite_on(expression, y=np.linspace(0, 1, 11))
    with pytest.raises(InputError) as raised:
        check_finite_on(expression, y=np.array([0.0, 0.5, 1.5, 2.0]))
    assert str(raised.value) == "--h is not finite at y = 1.5 (value: nan)"
    expected = r"^--h is not finite at y = 1\.0, s = 0\.0 \(value: inf\)$"
    with pytest.raises(InputError, match=expected):
        parse("y / s").check_finite_on(y=np.array([[1.0], [2.0]]), s=np.array([0.0, 1.0]))
    with pytest.raises(InputError, match=r"^--h is not finite at y = -2\.0 \(value: nan\)$"):
        parse("log(y)").check_finite_on(y=np.array([1.0, -2.0]), s=np.array([5.0, 6.0]))


def test_atan2_follows_the_exact_meaning_at_zero() -> None:
    # IEEE atan2(-0.0, -1) is -pi; exact arithmetic (SymPy, the meaning) has no -0.0: pi.
    expression = parse("atan2(-(0*y), -1)")
    assert float(expression.evaluate(y=0.5)) == math.pi
    assert expression.to_sympy() == sympy.pi
    assert parse("atan2(-0.0, -1)").to_sympy() == sympy.pi
    assert float(parse("atan2(-0.0, -1)").evaluate()) == math.pi
    # atan2(0, 0) is undefined: refused as a constant, NaN when it depends on variables.
    assert math.isnan(float(parse("atan2(0*y, y - y)").evaluate(y=1.0)))
    assert np.isnan(parse("atan2(y, s)").evaluate(y=np.zeros(2), s=np.array([0.0, 1.0]))[0])


def test_to_sympy_rejects_what_is_undefined_exactly() -> None:
    with pytest.raises(InputError, match="undefined"):
        parse("tan(pi/2)").to_sympy()  # finite as a double, complex infinity exactly
    with pytest.raises(InputError, match="undefined"):
        parse("y / (0.3 - 0.1*3)").to_sympy()


def test_pathological_constants_are_refused_without_being_computed() -> None:
    # Computed exactly, each of these would run for hours or exhaust memory.
    for text in ("9**9**9**9", "(1 + 1e-9)**(10**9)", "2**2**2**2**2**2", "10**10**10"):
        with watchdog(30, f"parsing {text}"), pytest.raises(InputError):
            parse(text)
    with watchdog(30, "a constant within the budget"):
        assert float(parse("1.0001**600 + 2**1000").to_sympy()) == pytest.approx(
            1.0001**600 + 2.0**1000, rel=1e-12)


def test_parsing_imports_neither_sympy_nor_numpy() -> None:
    code = (
        "import sys\n"
        "from halfpipe_cli.config.expr import parse_expression\n"
        "e = parse_expression('0.5 + 0.5*(atan(400*(y - 0.02))/pi + 0.5)', ['y', 's'])\n"
        "assert len(e.key) == 64 and e.used == ('y',)\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('sympy', 'numpy')))\n"
    )
    environment = {**os.environ, "PYTHONPATH": str(REPO_ROOT)}
    result = subprocess.run(
        [sys.executable, "-c", code], cwd=REPO_ROOT, env=environment,
        capture_output=True, text=True, timeout=60, check=True,
    )
    assert result.stdout.strip() == "[]"


def test_module_has_no_dynamic_code_execution() -> None:
    """The parser's own source calls none of the functions that run text as code."""
    tree = ast.parse(Path(expr_module.__file__).read_text(encoding="utf-8"))
    called = {
        node.func.id if isinstance(node.func, ast.Name) else getattr(node.func, "attr", "")
        for node in ast.walk(tree)
        if isinstance(node, ast.Call)
    }
    assert called.isdisjoint({"eval", "exec", "compile", "sympify", "parse_expr", "lambdify",
                              "S", "__import__"})


# --------------------------------------------------------------------------------------
# Property tests


@contextlib.contextmanager
def forbid_code_execution() -> Iterator[list[str]]:
    """Make eval/exec/compile-to-bytecode/sympify/parse_expr/lambdify fail and record calls."""
    calls: list[str] = []
    real_compile = builtins.compile

    def refuse(name: str) -> Callable[..., object]:
        def refused(*args: object, **kwargs: object) -> object:
            calls.append(name)
            raise AssertionError(f"{name} was called")

        return refused

    def compile_only_to_ast(source: object, filename: object, mode: str, flags: int = 0,
                            *args: object, **kwargs: object) -> object:
        if not flags & ast.PyCF_ONLY_AST:  # ast.parse passes this flag; code objects never
            calls.append("compile")
            raise AssertionError("compile was called")
        return real_compile(source, filename, mode, flags, *args, **kwargs)

    patches = [
        mock.patch.object(builtins, "eval", refuse("eval")),
        mock.patch.object(builtins, "exec", refuse("exec")),
        mock.patch.object(builtins, "compile", compile_only_to_ast),
        mock.patch.object(sympy, "sympify", refuse("sympify")),
        mock.patch.object(sympy, "parse_expr", refuse("parse_expr"), create=True),
        mock.patch.object(sympy.parsing.sympy_parser, "parse_expr", refuse("parse_expr")),
        mock.patch.object(sympy, "lambdify", refuse("lambdify")),
        mock.patch.object(LAMBDIFY_MODULE, "lambdify", refuse("lambdify")),
    ]
    with contextlib.ExitStack() as stack:
        for patch in patches:
            stack.enter_context(patch)
        yield calls


def parse_safely(text: object) -> Expression | None:
    """Parse under the guards; only InputError may escape, and nothing may run."""
    with forbid_code_execution() as calls:
        try:
            expression = parse(text)
        except InputError as error:
            assert error.message.startswith("--h: ") and len(error.message) > 6
            expression = None
    assert calls == []
    assert not CANARY.exists()
    return expression


canary = repr(str(CANARY))
HOSTILE_LEAVES = [
    f"__import__('os').system('touch {CANARY}')",
    f"open({canary}, 'w')",
    f"exec(\"open({canary}, 'w')\")",
    f"eval(\"open({canary}, 'w')\")",
    "compile('1', '', 'eval')",
    "().__class__.__bases__[0].__subclasses__()",
    "__builtins__",
    "breakpoint()",
    "globals()",
    "'s'",
    "b'x'",
    "True",
    "None",
    "1j",
    "...",
    "sin",
    "lambda: 1",
    "[1]",
    "(1, 2)",
    "{}",
    "y.real",
    "y[0]",
    "f'{y}'",
    "9**9**9",
    "1e309",
    "1e-999",
    "z",
    "(y := 1)",
    "[x for x in (1,)]",
]
VALID_LEAVES = ["y", "s", "pi", "e", "0.5", "2", "3", "0.25", "1.5", "0.1", "10", "0.02"]
HOSTILE_BINARY = ["+", "-", "*", "/", "**", "//", "%", "@", "<", " and ", " or ", "^", "|", "&",
                  "<<", " if y else ", " == ", ","]
FUNCTION_NAMES = [*expr_module.FUNCTIONS, "open", "eval", "exec", "__import__", "getattr",
                  "pi", "e", "y", "Sin"]


def hostile_text() -> st.SearchStrategy[str]:
    leaves = st.one_of(
        st.sampled_from(VALID_LEAVES + HOSTILE_LEAVES),
        st.integers(-(10**6), 10**6).map(str),
        st.floats(allow_nan=False, allow_infinity=False).map(repr),
    )

    def extend(children: st.SearchStrategy[str]) -> st.SearchStrategy[str]:
        return st.one_of(
            st.tuples(children, st.sampled_from(HOSTILE_BINARY), children).map(
                lambda t: f"({t[0]}){t[1]}({t[2]})"
            ),
            st.tuples(st.sampled_from(["-", "+", "not ", "~", "*", "**", "await "]), children)
            .map(lambda t: f"{t[0]}({t[1]})"),
            st.tuples(
                st.sampled_from(FUNCTION_NAMES),
                st.lists(children, max_size=3),
                st.sampled_from(["", ", key=1", ", *y", ", **{}"]),
            ).map(lambda t: f"{t[0]}({', '.join(t[1])}{t[2]})"),
            st.tuples(children, st.sampled_from([".real", "[0]", "()", ".__class__"]))
            .map(lambda t: f"({t[0]}){t[1]}"),
        )

    return st.recursive(leaves, extend, max_leaves=12)


def python_asts() -> st.SearchStrategy[ast.expr]:
    """Random Python expression trees of every kind, unparsed to text by the test."""
    names = st.sampled_from(["y", "s", "pi", "e", "sin", "atan2", "min", "__import__", "open",
                             "x", "__class__", "True"])
    constants = st.one_of(
        st.integers(-(10**400), 10**400), st.floats(), st.booleans(), st.none(),
        st.complex_numbers(), st.text(max_size=5), st.binary(max_size=5), st.just(...),
    )
    leaves = st.one_of(names.map(lambda n: ast.Name(n, ast.Load())), constants.map(ast.Constant))
    binary_ops = st.sampled_from([ast.Add, ast.Sub, ast.Mult, ast.Div, ast.Pow, ast.MatMult,
                                  ast.FloorDiv, ast.Mod, ast.BitXor, ast.LShift])
    unary_ops = st.sampled_from([ast.USub, ast.UAdd, ast.Not, ast.Invert])

    def extend(children: st.SearchStrategy[ast.expr]) -> st.SearchStrategy[ast.expr]:
        return st.one_of(
            st.builds(lambda a, op, b: ast.BinOp(a, op(), b), children, binary_ops, children),
            st.builds(lambda op, a: ast.UnaryOp(op(), a), unary_ops, children),
            st.builds(lambda f, args: ast.Call(ast.Name(f, ast.Load()), args, []),
                      st.sampled_from(FUNCTION_NAMES), st.lists(children, max_size=3)),
            st.builds(lambda f, a: ast.Call(f, [a], [ast.keyword("k", a)]), children, children),
            st.builds(lambda a, n: ast.Attribute(a, n, ast.Load()), children,
                      st.sampled_from(["real", "__class__", "system"])),
            st.builds(lambda a, b: ast.Subscript(a, b, ast.Load()), children, children),
            st.builds(lambda a, b: ast.Compare(a, [ast.Lt()], [b]), children, children),
            st.builds(lambda a, b: ast.BoolOp(ast.And(), [a, b]), children, children),
            st.builds(ast.IfExp, children, children, children),
            st.builds(lambda a: ast.Lambda(ast.arguments([], [], None, [], [], None, []), a),
                      children),
            st.builds(lambda a, b: ast.Tuple([a, b], ast.Load()), children, children),
            st.builds(lambda a: ast.List([a], ast.Load()), children),
            st.builds(lambda a: ast.NamedExpr(ast.Name("y", ast.Store()), a), children),
            st.builds(lambda f, a: ast.Call(ast.Name(f, ast.Load()),
                                            [ast.Starred(a, ast.Load())], []),
                      st.sampled_from(FUNCTION_NAMES), children),
        )

    return st.recursive(leaves, extend, max_leaves=10)


@settings(max_examples=300, deadline=None)
@given(st.one_of(st.text(max_size=60), st.binary(max_size=60)))
def test_random_text_only_ever_raises_input_error(text: str | bytes) -> None:
    event("accepted" if parse_safely(text) is not None else "refused")


@settings(max_examples=300, deadline=None)
@given(hostile_text())
def test_random_hostile_formulas_never_execute_anything(text: str) -> None:
    expression = parse_safely(text)
    event("accepted" if expression is not None else "refused")
    if expression is not None:
        assert expression.used == tuple(sorted(set(expression.used)))


@settings(max_examples=300, deadline=None)
@given(python_asts())
def test_random_python_trees_never_execute_anything(tree: ast.expr) -> None:
    try:
        text = ast.unparse(ast.fix_missing_locations(ast.Expression(tree)))
    except (ValueError, TypeError, AttributeError, RecursionError, OverflowError):
        event("not unparsable")
        return  # not every random tree can be written as text
    event("accepted" if parse_safely(text) is not None else "refused")


NUMBERS = ["0.5", "2", "3", "0.25", "1.5", "0.1", "10", "0.02", "7", "1e-3", "2.75"]
UNARY_FUNCTIONS = [name for name, (fewest, _) in expr_module.FUNCTIONS.items() if fewest == 1]


def valid_text() -> st.SearchStrategy[str]:
    """Random well-formed formulas in y and s (some may still be refused, e.g. overflow)."""
    leaves = st.one_of(st.sampled_from(["y", "s", "pi", "e", *NUMBERS]),
                       st.integers(0, 20).map(str))

    def extend(children: st.SearchStrategy[str]) -> st.SearchStrategy[str]:
        return st.one_of(
            st.tuples(children, st.sampled_from(["+", "-", "*", "/"]), children)
            .map(lambda t: f"({t[0]}) {t[1]} ({t[2]})"),
            st.tuples(children, st.sampled_from(["2", "3", "-1", "0.5", "-2", "1.5", "4"]))
            .map(lambda t: f"({t[0]}) ** {t[1]}"),
            st.tuples(children, children).map(lambda t: f"({t[0]}) ** ({t[1]})"),
            children.map(lambda c: f"-({c})"),
            st.tuples(st.sampled_from(UNARY_FUNCTIONS), children)
            .map(lambda t: f"{t[0]}({t[1]})"),
            st.tuples(children, children).map(lambda t: f"atan2({t[0]}, {t[1]})"),
            st.tuples(st.sampled_from(["min", "max"]), st.lists(children, min_size=2, max_size=3))
            .map(lambda t: f"{t[0]}({', '.join(t[1])})"),
        )

    return st.recursive(leaves, extend, max_leaves=8)


NUMPY_FUNCTIONS: dict[str, Callable[..., object]] = {
    "sin": np.sin, "cos": np.cos, "tan": np.tan, "asin": np.arcsin, "acos": np.arccos,
    "atan": np.arctan,
    "atan2": lambda a, b: math.nan if a == 0 == b else np.arctan2(a + 0.0, b),
    "sinh": np.sinh, "cosh": np.cosh, "tanh": np.tanh,
    "exp": np.exp, "log": np.log, "sqrt": np.sqrt, "abs": np.abs,
    "min": lambda *args: functools.reduce(np.minimum, args),
    "max": lambda *args: functools.reduce(np.maximum, args),
}
NUMPY_OPERATORS: dict[str, Callable[..., object]] = {
    "+": np.add, "-": np.subtract, "*": np.multiply, "/": np.divide, "**": np.power,
}


def noisy_values(expression: Expression, y: float, s: float, seed: int) -> list[float]:
    """Evaluate with a random relative error of 1e-12 in every operation (three times).

    Returns ``[nan]`` if an intermediate value is not finite. The spread of the results
    estimates how much rounding can move the value: where it is large (cancellation, branch
    cuts, ties of min/max) a double result cannot be compared with the exact one, and the
    comparison is skipped.
    """
    generator = random.Random(seed)
    nodes = expr_module

    def walk(node: object) -> float:
        if isinstance(node, nodes._Number):
            value = float(node.value)
        elif isinstance(node, nodes._Variable):
            value = {"y": y, "s": s}[node.name]
        elif isinstance(node, nodes._Constant):
            value = expr_module.CONSTANTS[node.name]
        elif isinstance(node, nodes._Unary):
            value = -walk(node.operand) if node.op == "-" else walk(node.operand)
        elif isinstance(node, nodes._Binary):
            value = NUMPY_OPERATORS[node.op](walk(node.left), walk(node.right))
        else:
            value = NUMPY_FUNCTIONS[node.function](*(walk(arg) for arg in node.args))
        if not math.isfinite(value):
            # IEEE arithmetic can come back from infinity (atan2(y, 0**-1) is finite), exact
            # arithmetic cannot: such points are not comparable.
            raise ArithmeticError
        return float(value) * (1 + generator.uniform(-1e-12, 1e-12))

    with np.errstate(all="ignore"):
        try:
            return [walk(expression._root) for _ in range(3)]
        except ArithmeticError:
            return [math.nan]


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(valid_text(), st.sampled_from([(0.375, 0.625), (0.3, 0.7), (-0.75, 1.25), (2.5, 0.1)]))
def test_numpy_and_sympy_agree_on_random_formulas(text: str, point: tuple[float, float]) -> None:
    expression = parse_safely(text)
    if expression is None:
        event("skipped: refused by the parser")
        return
    y, s = point
    numeric = float(expression.evaluate(y=y, s=s))
    if not math.isfinite(numeric):
        event("skipped: not finite in double precision")
        return
    with forbid_code_execution() as calls:
        try:
            exact = expression.to_sympy()
        except InputError:
            exact = None
    assert calls == []
    if exact is None:
        event("skipped: undefined in exact arithmetic")
        return
    spread = noisy_values(expression, y, s, seed=zlib.crc32(text.encode()))
    if not all(math.isfinite(v) for v in spread) or max(
        abs(v - numeric) for v in spread
    ) > 1e-6 * max(1.0, abs(numeric)):
        event("skipped: ill-conditioned")
        return  # rounding alone moves the value a lot here
    value = complex(exact.evalf(30, subs={symbol("y"): y, symbol("s"): s}))
    event("compared")
    assert cmath.isclose(value, numeric, rel_tol=1e-9, abs_tol=1e-12), (text, point, value,
                                                                         numeric)


@settings(max_examples=100, deadline=None)
@given(valid_text(), st.data())
def test_key_is_the_same_modulo_whitespace(text: str, data: st.DataObject) -> None:
    expression = parse_safely(text)
    if expression is None:
        return
    tokens = [t.string for t in tokenize.generate_tokens(io.StringIO(text).readline)]
    spaces = data.draw(st.lists(st.sampled_from(["", " ", "  ", "\t"]), min_size=len(tokens),
                                max_size=len(tokens)))
    padded = "".join(token + space for token, space in zip(tokens, spaces, strict=True))
    assert parse(padded).key == expression.key
    unparsed = ast.unparse(ast.parse(text, mode="eval"))  # drops redundant parentheses
    assert parse(unparsed).key == expression.key


# --- formulas whose derivatives have no closed form -------------------------------------


def test_a_law_whose_derivative_sympy_leaves_unevaluated_is_refused_by_name():
    from codegen.pumping import NoClosedFormDerivativeError, derivative_outputs

    y = symbol("y")
    with pytest.raises(NoClosedFormDerivativeError, match="h_yy in closed form"):
        derivative_outputs(sympy.Abs(y ** sympy.Rational(1, 10)))
    outputs = dict((name, value) for name, value, _ in derivative_outputs(sympy.Abs(y)))
    assert outputs["h_y"] == sympy.sign(y)  # abs itself differentiates in closed form


def test_such_a_law_exits_2_through_the_cli():
    from tests.conftest import run_cli

    done = run_cli("simulate", "--h", "abs((y)**.1)", "--quiet")
    err = done.stderr.decode()
    assert done.returncode == 2, err
    assert "h = abs((y)**.1)" in err and "closed form" in err and "Traceback" not in err
