"""Property tests of hostile input through the CLI.

* Random formulas, valid and hostile, through every place a user writes one (``simulate
  --h``, ``derive --h``, the curve ``--x``/``--y``, a scenario's ``h = "..."``): nothing is
  ever executed (a canary file that any successful injection would create never appears,
  and no eval/exec/compile sees the canary's name), no run ends in a traceback or an
  internal error, a formula the parser refuses gets the parser's own message, and a
  formula it accepts compiles.
* Random scenario files built from :data:`halfpipe_cli.config.scenario.SCHEMA`, inside the valid
  ranges or with one key made invalid: a result or a clear error (exit 0, 1 or 2), and an
  invalid key is named in the message.

Runs are in-process (:func:`tests._hostile.run`); example counts are modest so that the
file costs seconds, and ``README.md`` quotes them (:data:`FORMULA_EXAMPLES`,
:data:`SCENARIO_EXAMPLES`).
"""

from __future__ import annotations

import math
import tempfile
import tomllib
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from halfpipe_cli.config.expr import FUNCTIONS, parse_expression
from halfpipe_cli.config.scenario import SCHEMA, Field
from halfpipe_cli.errors import InputError
from tests._hostile import CANARY, INJECTIONS, run

FORMULA_EXAMPLES = 25  # per path
SCENARIO_EXAMPLES = 100  # per verb
SETTINGS = {"deadline": None, "suppress_health_check": [HealthCheck.too_slow]}

# --- random formulas ------------------------------------------------------------------

HOSTILE_LEAVES = [
    *INJECTIONS, "__class__", "().__class__", "y.real", "u.__dict__", "z", "'s'", "b'x'",
    "True", "None", "1j", "...", "1e309", "1e-999", "9**9**9", "lambda: 1", "[1]", "{}",
    "(1, 2)", "nan", "inf", "\udcff", "\u2212", "\u03c0", "", " ", "#", "\\", ";", "\n",
    "__import__", "globals()", "x", "Y", "sin", "atan2(0, 0)", "log(0)", "1/0", "0**-1",
]
HOSTILE_OPERATORS = ["//", "%", "@", "<", " and ", " or ", "^", "|", "&", "<<", " if 1 else ",
                     " == ", ",", " not in ", ":="]
FORBIDDEN_CALLS = ["open", "eval", "exec", "__import__", "getattr", "print", "Sin", "pow"]
UNARY = [name for name, (fewest, _) in FUNCTIONS.items() if fewest == 1]


def formulas(variables: tuple[str, ...]) -> st.SearchStrategy[str]:
    """Formulas over ``variables``: mostly hostile trees, some valid ones, some noise."""
    numbers = st.one_of(st.sampled_from(["0.5", "2", "0.25", "1e-3", "3", "10", "0.1"]),
                        st.floats(allow_nan=False, allow_infinity=False).map(repr),
                        st.integers(-(10**30), 10**30).map(str))
    valid_leaves = st.one_of(st.sampled_from([*variables, "pi", "e"]), numbers)

    def valid_extend(children: st.SearchStrategy[str]) -> st.SearchStrategy[str]:
        return st.one_of(
            st.tuples(children, st.sampled_from(["+", "-", "*", "/"]), children)
            .map(lambda t: f"({t[0]}) {t[1]} ({t[2]})"),
            st.tuples(children, st.sampled_from(["2", "3", "-1", "0.5"]))
            .map(lambda t: f"({t[0]})**{t[1]}"),
            st.tuples(st.sampled_from(UNARY), children).map(lambda t: f"{t[0]}({t[1]})"),
            st.tuples(st.sampled_from(["min", "max", "atan2"]), children, children)
            .map(lambda t: f"{t[0]}({t[1]}, {t[2]})"),
        )

    valid = st.recursive(valid_leaves, valid_extend, max_leaves=6)

    def hostile_extend(children: st.SearchStrategy[str]) -> st.SearchStrategy[str]:
        return st.one_of(
            valid_extend(children),
            st.tuples(children, st.sampled_from(HOSTILE_OPERATORS), children)
            .map(lambda t: f"({t[0]}){t[1]}({t[2]})"),
            st.tuples(st.sampled_from(FORBIDDEN_CALLS), children).map(lambda t: f"{t[0]}({t[1]})"),
            st.tuples(children, st.sampled_from([".real", "[0]", "()", ".__class__", "**99"]))
            .map(lambda t: f"({t[0]}){t[1]}"),
            st.tuples(st.sampled_from(list(FUNCTIONS)), children,
                      st.sampled_from([", k=1", ", *y", ", **{}", ", 1, 2, 3"]))
            .map(lambda t: f"{t[0]}({t[1]}{t[2]})"),
        )

    hostile = st.recursive(st.one_of(valid_leaves, st.sampled_from(HOSTILE_LEAVES)),
                           hostile_extend, max_leaves=8)
    # Valid trees are wrapped, half of the time, to keep h and the curve plausible, so that
    # they are ridden (and the ride checked), not only refused by the range checks.
    plausible = valid.map(lambda text: f"0.8 + 0.1*tanh({text})")
    return st.one_of(hostile, hostile, valid, plausible, st.text(max_size=40))


#: path -> (variables of the formula, what the parser calls it, command-line builder)
PATHS: dict[str, tuple[tuple[str, ...], str]] = {
    "simulate --h": (("y", "s"), "--h"),
    "derive --h": (("y", "s"), "--h"),
    "simulate --x": (("u",), "--x"),
    "simulate --y": (("u",), "--y"),
    "scenario h": (("y", "s"), "[pumping].h"),
}


def command(path: str, text: str, directory: Path) -> list[str]:
    if path == "simulate --h":
        return ["simulate", "--quiet", "--integrator", "native", "--h", text]
    if path == "derive --h":
        return ["derive", "--quiet", "--h", text]
    if path in ("simulate --x", "simulate --y"):
        x, y = (text, "u**2/4") if path == "simulate --x" else ("u", text)
        return ["simulate", "--quiet", "--integrator", "native", "--ramp", "curve", "--x", x,
                "--y", y, "--u-range", "0.2,3", "--v0", "8", "--pump", "none"]
    scenario = directory / "s.toml"
    scenario.write_text('[ramp]\nkind = "quarter-pipe"\nradius = 3.5\n[rider]\nv0 = 9.0\n'
                        f"[pumping]\nh = {toml_string(text)}\n[solver]\nintegrator = \"native\"\n",
                        encoding="utf-8")
    return ["simulate", "--quiet", "--scenario", str(scenario)]


def toml_string(text: str) -> str:
    """``text`` as a TOML basic string; a lone surrogate stays an (invalid) escape."""
    out = []
    for char in text:
        code = ord(char)
        if char in '"\\':
            out.append("\\" + char)
        elif code < 0x20 or code == 0x7F or 0xD800 <= code <= 0xDFFF:
            out.append(f"\\u{code:04x}")
        else:
            out.append(char)
    return '"' + "".join(out) + '"'


def _is_toml(text: str) -> bool:
    try:
        tomllib.loads(f"h = {toml_string(text)}")
    except tomllib.TOMLDecodeError:
        return False
    return True


@pytest.mark.parametrize("path", sorted(PATHS))
@settings(max_examples=FORMULA_EXAMPLES, **SETTINGS)
@given(data=st.data())
def test_random_formulas_never_execute_and_never_end_in_a_traceback(path, data):
    text = data.draw(formulas(PATHS[path][0]), label="formula")
    variables, what = PATHS[path]
    try:
        parse_expression(text, variables, what=what)
        refusal = None
    except InputError as error:
        refusal = error.message
    with tempfile.TemporaryDirectory() as directory:
        result = run(*command(path, text, Path(directory)), cwd=directory)
        assert sorted(p.name for p in Path(directory).iterdir()) in ([], ["s.toml"])
    result.assert_clean()
    assert not CANARY.exists()
    assert "compiling the native module" not in result.err  # accepted formulas compile
    if path == "scenario h" and not _is_toml(text):
        refusal = "not valid TOML"  # e.g. a lone surrogate or DEL: the file is refused first
    if refusal is not None:
        # Refused by the parser: the CLI says exactly what the parser said, and exits 2.
        assert result.code == 2, (text, result.err)
        assert refusal in result.err, (refusal, result.err)
    event("refused by the parser" if refusal else f"accepted, exit {result.code}")


# --- random scenarios from the schema ---------------------------------------------------

#: Valid values for the keys a ride depends on, in ranges where a ride is quick and the
#: ramp can be built (a mutated key must be the first thing that is wrong).
VALID: dict[tuple[str, str], st.SearchStrategy[Any]] = {
    ("ramp", "radius"): st.floats(1.0, 12.0),
    ("ramp", "flat"): st.one_of(st.just(0.0), st.floats(0.5, 3.0)),
    ("ramp", "vert"): st.one_of(st.just(0.0), st.floats(0.5, 2.0)),
    ("ramp", "blend"): st.sampled_from([0.0, 0.1, 0.3]),
    ("rider", "mass"): st.floats(20.0, 150.0),
    ("rider", "v0"): st.floats(1.0, 15.0),
    ("model", "g"): st.floats(1.0, 25.0),
    ("model", "friction"): st.one_of(st.just(0.0), st.floats(0.0, 0.3)),
    ("model", "incline"): st.one_of(st.just(0.0), st.floats(0.0, 40.0)),
    ("model", "air_density"): st.floats(0.5, 1.5),
    ("model", "origin"): st.lists(st.floats(-3.0, 8.0), min_size=2, max_size=2),
    ("solver", "integrator"): st.sampled_from(["native", "native", "scipy"]),
    ("solver", "method"): st.just("DOP853"),
    ("solver", "rtol"): st.sampled_from([1e-10, 1e-8, 1e-6]),
    ("solver", "atol"): st.sampled_from([1e-12, 1e-9, 1e-6]),
    ("solver", "max_step"): st.sampled_from([0.01, 0.1, 1.0]),
    ("solver", "t_max"): st.floats(0.2, 5.0),
    ("pumping", "h_const"): st.floats(0.3, 1.2),
    ("pumping", "offset"): st.floats(0.6, 1.2),
    ("pumping", "amplitude"): st.floats(0.0, 0.5),
    ("pumping", "steepness"): st.floats(0.5, 10.0),
    ("pumping", "y_mid"): st.floats(0.0, 5.0),
    ("pumping", "h1"): st.floats(0.5, 0.9),
    ("pumping", "h2"): st.floats(0.8, 1.2),
    ("pumping", "y1"): st.floats(0.0, 1.0),
    ("pumping", "y2"): st.floats(1.5, 4.0),
    ("pumping", "h"): st.sampled_from(["0.8 + 0.1*tanh(y - 1)", "0.9", "0.7 + 0.05*y",
                                       "0.8 + 0.2*atan(s)/pi"]),
}
STRATEGY_KEYS = {"none": ("h_const",), "paper": ("offset", "amplitude", "steepness", "y_mid"),
                 "stand-up": ("h1", "h2", "y1", "y2")}


def schema_value(section: str, key: str) -> st.SearchStrategy[Any]:
    """A valid value of ``[section].key``: from :data:`VALID`, else from its schema kind."""
    if (section, key) in VALID:
        return VALID[section, key]
    spec = SCHEMA[section][key]
    return {
        "number": st.floats(-10.0, 10.0),
        "positive": st.floats(0.01, 10.0),
        "nonnegative": st.floats(0.0, 10.0),
        "fraction": st.floats(0.01, 0.99),
        "interval": st.floats(spec.limits[0], spec.limits[1], exclude_max=spec.open_high),
        "integer": st.integers(*(spec.bounds or (-10**6, 10**6))),
        "boolean": st.booleans(),
        "text": st.text(max_size=20),
        "choice": st.sampled_from(spec.choices),
        "point": st.lists(st.floats(-10.0, 10.0), min_size=2, max_size=2),
        "numbers": st.lists(st.floats(-10.0, 10.0), min_size=spec.length or 1,
                            max_size=spec.length or 4),
        "expression": st.just("0.5"),
    }[spec.kind]


def invalid_value(spec: Field) -> st.SearchStrategy[Any]:
    """A value of the wrong type or outside the range of ``spec``."""
    wrong_type = st.sampled_from(["text", True, [1.0, 2.0], {"a": 1}])
    kind = spec.kind
    if kind in ("number", "positive", "nonnegative", "fraction"):
        out_of_range = {"number": [], "positive": [0.0, -1.0], "nonnegative": [-1e-9, -5.0],
                        "fraction": [0.0, 1.0, 2.0, -0.5]}[kind]
        return st.one_of(wrong_type, st.sampled_from([math.nan, math.inf, -math.inf,
                                                      *out_of_range]))
    if kind == "interval":
        low, high = spec.limits
        beyond = [low - 0.5, high + 0.5] + ([high] if spec.open_high else [])
        return st.one_of(wrong_type, st.sampled_from([math.nan, math.inf, *beyond]))
    if kind == "integer":
        beyond = [spec.bounds[0] - 1, spec.bounds[1] + 1] if spec.bounds else []
        return st.sampled_from([1.5, "1", True, math.nan, *beyond])
    if kind == "boolean":
        return st.sampled_from([1, "true", 0.0])
    if kind in ("text", "expression"):
        hostile = st.sampled_from([INJECTIONS[0], "().__class__", "lambda: 1"])
        return st.one_of(st.sampled_from([3, 1.5, True, [1]]),
                         hostile if kind == "expression" else st.nothing())
    if kind == "choice":
        return st.one_of(st.sampled_from([3, True]), st.text(min_size=1, max_size=8).filter(
            lambda text: text not in spec.choices))
    if kind == "point":
        return st.sampled_from([[1.0], [1.0, "a"], [math.nan, 0.0], "1,2", [1, 2, 3]])
    return st.sampled_from([[1.0] * (spec.length + 1), ["x"] * spec.length, 1.0])


@st.composite
def scenarios(draw, invalid: bool) -> tuple[dict[str, dict[str, Any]], str | None]:
    """(scenario, the needle an error must contain or None if it is valid)."""
    data: dict[str, dict[str, Any]] = {}
    kind = draw(st.sampled_from(["quarter-pipe", "quarter-pipe", "superpipe"]))
    ramp = {"kind": kind}
    for key in ("radius", "flat", "vert", "blend"):
        if kind == "quarter-pipe" and key == "radius" or draw(st.booleans()):
            ramp[key] = draw(schema_value("ramp", key))
    data["ramp"] = ramp
    data["rider"] = {"v0": draw(schema_value("rider", "v0"))}
    if draw(st.booleans()):
        data["rider"]["mass"] = draw(schema_value("rider", "mass"))
    strategy = draw(st.sampled_from([*STRATEGY_KEYS, "expression"]))
    if strategy == "expression":
        data["pumping"] = {"h": draw(schema_value("pumping", "h"))}
    else:
        data["pumping"] = {"strategy": strategy}
        for key in STRATEGY_KEYS[strategy]:
            if draw(st.booleans()):
                data["pumping"][key] = draw(schema_value("pumping", key))
    for section in ("model", "solver", "variational", "meta"):
        keys = draw(st.lists(st.sampled_from(sorted(SCHEMA[section])), unique=True,
                             max_size=4))
        if keys:
            data[section] = {key: draw(schema_value(section, key)) for key in keys}
    needle = None
    # A uniform pick (sampled_from favours its first element): a value of the wrong type
    # or range, an unknown key, an unknown section.
    choose = draw(st.randoms(use_true_random=False)).choice
    mutation = choose(["value", "value", "key", "section"]) if invalid else "none"
    if mutation == "value":
        section = draw(st.sampled_from(sorted(data)))
        key = draw(st.sampled_from(sorted(data[section])))
        data[section][key] = draw(invalid_value(SCHEMA[section][key]))
        needle = f"[{section}].{key}"
    elif mutation == "key":
        section = draw(st.sampled_from(sorted(data)))
        key = draw(st.sampled_from(sorted(SCHEMA[section]))) + draw(st.sampled_from(
            ["s", "_", "x"]))
        data[section][key] = 1.0
        needle = f"unknown key [{section}].{key}"
    elif mutation == "section":
        section = draw(st.sampled_from(sorted(SCHEMA))) + "s"
        data[section] = {"key": 1.0}
        needle = f"unknown section [{section}]"
    return data, needle


def toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return toml_string(value)
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {toml_value(v)}" for k, v in value.items()) + "}"
    return "[" + ", ".join(toml_value(item) for item in value) + "]"


def to_toml(data: dict[str, dict[str, Any]]) -> str:
    return "".join(f"[{section}]\n" + "".join(f"{key} = {toml_value(value)}\n"
                                              for key, value in table.items())
                   for section, table in data.items())


@pytest.mark.parametrize("verb", ["simulate", "derive"])
@settings(max_examples=SCENARIO_EXAMPLES, **SETTINGS)
@given(st.booleans().flatmap(lambda invalid: scenarios(invalid)))
def test_random_scenarios_give_a_result_or_a_clear_error(verb, case):
    data, needle = case
    with tempfile.TemporaryDirectory() as directory:
        path = Path(directory) / "scenario.toml"
        path.write_text(to_toml(data), encoding="utf-8")
        result = run(verb, "--quiet", "--scenario", str(path), cwd=directory)
    result.assert_clean()
    if needle is not None:
        assert result.code == 2, (to_toml(data), result.err)
        assert needle in result.err, (needle, result.err)
    else:
        _check_valid_outcome(verb, result, to_toml(data))
    event(f"{verb}: {'invalid' if needle else 'valid'} scenario, exit {result.code}")


#: What a valid scenario may still run into (the schema checks each value, not whether a
#: ride or a Taylor expansion with them exists), by verb and exit code. simulate: the
#: pumping law leaving 0 < h < 1/kappa somewhere on the ramp or the paper's origin at the
#: CoM's start, real snow asked of the paper model (2), a ride that faults (1; the paper
#: model can run away or meet its singularities). derive (2): an h that uses s (the
#: torque functional takes h(y)); a ramp with no transition circle to take the default
#: expansion point from; a start height outside (0, R); an expansion point with zero feet
#: velocity (tau is singular there) or where h is not finite.
VALID_BUT_REFUSED = {
    "simulate": {2: ("pumping: ", "torque origin O = ", "the paper model is frictionless"),
                 1: ("no result was produced",)},
    "derive": {2: ("takes h as a function of the feet height y only",
                   "no expansion point: give --expand-at",
                   "must be between 0 and the radius",
                   "the feet velocity (x3, x4) is zero there",
                   "h and its derivatives are not finite at y =")},
}


def _check_valid_outcome(verb: str, result, scenario: str) -> None:
    """A valid scenario (run with --quiet) gives a result, with at most warnings, or
    one of the refusals above with its exit code, never another code or reason."""
    if result.code == 0:
        assert "halfpipe: error" not in result.err, result.err
        return
    reasons = VALID_BUT_REFUSED[verb].get(result.code)
    assert reasons is not None, (result.code, scenario, result.err)
    assert any(reason in result.err for reason in reasons), (scenario, result.err)
