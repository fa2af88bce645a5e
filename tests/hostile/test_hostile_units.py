"""Regression tests, one level below the CLI, for the bugs that the hostile inputs found.

Each test names the input that used to fail; the CLI-level rows are in
``tests/hostile/test_hostile_cli.py``.
"""

from __future__ import annotations

import errno
import math
import shutil

import numpy as np
import pytest
import sympy as sp

from codegen.emit import ccode
from halfpipe_cli.cli.options import parse_number
from halfpipe_cli.config.scenario import SCHEMA
from halfpipe_cli.errors import InputError
from halfpipe_cli.model.ramps import CurveRamp, QuarterPipe, SplineRamp
from halfpipe_cli.native.build import GENERATED_BANNER, generated_dir, model_spec
from halfpipe_cli.report.io import atomic_output

U = sp.Symbol("u", real=True)


# --- C emission -----------------------------------------------------------------------


@pytest.mark.parametrize("expr", [sp.diff(sp.Abs(U), U, 3), sp.diff(sp.Max(U, 1), U, 2),
                                  sp.diff(sp.Min(U, 2 * U), U, 4)])
def test_kinks_print_their_derivative_almost_everywhere(expr):
    assert expr.has(sp.DiracDelta)
    assert "DiracDelta" not in ccode(expr) and "0.0" in ccode(expr)


@pytest.mark.parametrize(("expr", "printed"), [
    (sp.Integer(10) ** 300 * U, "1e+300*u"),
    (-sp.Integer(10) ** 30 * U, "-1e+30*u"),
    (sp.Integer(2) ** 53 * U, "9007199254740992*u"),        # still exact as an integer
    (sp.Rational(10**400 + 1, 10**400) * U, "(1.0)*u"),      # was inf/inf in C
    (sp.Rational(1, 10**320) * U, "(1e-320)*u"),             # was 1/inf = 0
    (sp.Integer(10) ** 900 * U, "HUGE_VAL*u"),
    (sp.Rational(3, 7) * U, "(3.0/7.0)*u"),                  # small rationals unchanged
])
def test_exact_numbers_print_as_c_doubles(expr, printed):
    assert ccode(expr) == printed


@pytest.mark.parametrize("expr", [sp.pi / 2, sp.pi / 4 + U, sp.log(2) * U, U / sp.log(10),
                                  sp.atan2(1, 0)])
def test_no_posix_math_macros(expr):
    assert "M_" not in ccode(expr)


def test_a_curve_with_a_huge_constant_is_not_ridden_flat():
    # y = 1e300*u was emitted as a truncated integer literal and ridden as y = 0.
    with pytest.raises(InputError, match="not finite"):
        CurveRamp("u", "1e300*u", (0.0, 1.0))
    ramp = CurveRamp("u", "1e20*u/1e19 + 1e30*u**2/1e30", (0.0, 1.0))
    point = ramp.evaluate(0.5)
    assert point.y[0] == pytest.approx(10 * 0.5 + 0.25, rel=1e-15)


def test_formulas_with_kinks_and_macro_constants_compile_and_ride():
    from halfpipe_cli.forward.simulation import simulate

    # min() has a kink where the slope of h drops: that takes a pull from the ramp. The
    # kink is at feet height y = 2 on the 3.5 m circle: 3.5 (1 - cos(s/3.5)) = 2.
    kink = 3.5 * math.acos(3 / 7)
    with pytest.raises(InputError, match=f"has a kink at s = {kink:.4g} m.*unilateral contact"):
        simulate(h="min(0.9, 0.7 + 0.1*y)", integrator="native")
    result = simulate(h="min(0.9, 0.7 + 0.1*y)", integrator="native", contact="bilateral")
    assert {"pumping-kink", "exact-energy"} <= {w.code for w in result.ride.warnings}
    smooth = simulate(h="0.7 + 0.1*atan2(1, 0)*tanh(y)", integrator="native")["exact"]
    assert abs(smooth.energy_drift) < 1e-9
    assert not {"exact-energy", "pumping-kink"} & {w.code for w in smooth.warnings}


# --- outputs --------------------------------------------------------------------------


@pytest.mark.parametrize("code", [errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EIO])
def test_a_refused_write_inside_the_block_is_an_input_error(tmp_path, code):
    target = tmp_path / "ride.csv"
    target.write_text("old\n")
    with pytest.raises(InputError, match=r"^--csv: cannot write .*ride\.csv'"), \
            atomic_output(target, what="--csv") as stream:
        stream.write("partial")
        raise OSError(code, "the medium refused")
    assert target.read_text() == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["ride.csv"]


# --- ramps ----------------------------------------------------------------------------


def test_surveys_in_tiny_or_huge_units_get_the_right_message():
    k = np.arange(8.0)
    for scale in (1e-300, 1e300):
        try:
            SplineRamp.from_points(k * scale, k**2 / 10 * scale, source="s.csv")
        except InputError as error:
            assert "doubles back" not in error.message
    with pytest.raises(InputError, match="doubles back at point 4"):
        SplineRamp.from_points(np.array([0, 1, 2, 3, 2, 1, 0.0]) * 1e-300,
                               np.array([0, 0.1, 0.4, 1, 2, 3, 3.5]) * 1e-300, source="s.csv")


@pytest.mark.parametrize("key", ["flat", "vert", "blend"])
def test_quarter_pipe_pieces_too_short_to_exist_are_named(key):
    with pytest.raises(InputError, match=rf"^{key}: 1.4e-238 m is too short") as raised:
        QuarterPipe(1.0, **{"flat": 1.0, "vert": 1.0, key: 1.4e-238} if key == "blend"
                    else {key: 1.4e-238})
    assert raised.value.parameter == key and raised.value.code == "input"


def test_a_curve_from_a_file_is_named_by_its_key():
    from halfpipe_cli.model.ramps import ramp_from_section

    section = {"kind": "curve", "x": "u", "y": "u.real", "u_range": (0.0, 1.0)}
    with pytest.raises(InputError, match=r"^s\.toml: \[ramp\]\.y: attribute access"):
        ramp_from_section(section, "s.toml: [ramp]")
    with pytest.raises(InputError, match=r"^y: attribute access") as raised:
        ramp_from_section(section, "s.toml: [ramp]", overridden=("ramp.y",))
    assert raised.value.parameter == "y"  # an override is the API parameter (CLI: --y)


# --- native sources -------------------------------------------------------------------


def test_derive_out_compiles_only_what_codegen_emitted(tmp_path):
    out = tmp_path / "gen"
    shutil.copytree(generated_dir(), out)
    (out / "mine.c").write_text("int main(void) { return 0; } syntax error\n")
    (out / "binary.h").write_bytes(b"\xff\xfe\x00")
    names = [name for name, _ in model_spec(out).files]
    assert "mine.c" not in names and "binary.h" not in names
    assert names == [name for name, _ in model_spec(generated_dir()).files]
    assert all(GENERATED_BANNER in text[:400] for _, text in model_spec(out).files)


# --- option types ---------------------------------------------------------------------


@pytest.mark.parametrize(("text", "message"), [
    ("1e309", "got '1e309' (overflows a double)"),
    ("-1e999", "got '-1e999' (overflows a double)"),
    ("nan", "got 'nan' (not a number)"),
    ("-inf", "got '-inf' (infinite)"),
    ("Infinity", "got 'Infinity' (infinite)"),
    ("", "got ''"),
    ("0", "got '0'"),
    ("ten", "got 'ten'"),
    ("\udcff", "got '\\udcff'"),
    (True, "got 'True'"),
])
def test_finite_numbers_quote_what_was_typed(text, message):
    with pytest.raises(InputError) as caught:
        parse_number(text, SCHEMA["rider"]["mass"], "--mass")
    assert caught.value.message == f"--mass: expected a finite number > 0 (kg), {message}"


def test_finite_numbers_in_range_pass():
    assert parse_number(" 70 ", SCHEMA["rider"]["mass"], "--mass") == 70.0
    assert parse_number("1e-300", SCHEMA["solver"]["rtol"], "--rtol") == 1e-300
    assert parse_number(0, SCHEMA["ramp"]["flat"], "--flat") == 0.0
    with pytest.raises(InputError, match="strictly between 0 and 1"):
        parse_number("1", SCHEMA["solver"]["rtol"], "--rtol")
    assert parse_number("1e6", SCHEMA["rider"]["mass"], "--mass") == 1e6
    # Finite but far outside any halfpipe (and near overflow once squared): refused.
    for text, field in (("1.7976931348623157e308", SCHEMA["rider"]["mass"]),
                        ("1e-300", SCHEMA["rider"]["v0"]), ("-2e6", SCHEMA["pumping"]["y1"])):
        with pytest.raises(InputError, match="outside the range halfpipe handles"):
            parse_number(text, field, "--value")
