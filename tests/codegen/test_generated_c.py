"""Every emitted C function against SymPy, single and batched, at random points.

The reference evaluates each function's symbolic program with mpmath at 30 digits;
for the small functions it evaluates the *unreduced* expressions (before CSE) too.
"""

from __future__ import annotations

import functools

import mpmath
import numpy as np
import pytest
import sympy as sp
from sympy.printing.pycode import MpmathPrinter

from codegen import model as codegen_model

RELATIVE = 1e-12

# Sampling ranges by port name: physical values where the functions are regular.
RANGES = {
    "theta": (-1.4, 1.5), "kappa": (-0.3, 0.45), "kappa_s": (-0.2, 0.2), "h": (0.4, 1.2),
    "h_s": (-0.3, 0.3), "h_ss": (-0.5, 0.5), "ds_dt": (2.0, 12.0), "d2s_dt2": (-9.0, 9.0),
    "x": (-3.0, 3.0), "y": (0.0, 6.0), "s": (0.0, 8.0), "g": (9.0, 10.0), "m": (50.0, 90.0),
    "O_x": (-1.0, 1.0), "O_y": (4.0, 7.0), "h_y": (-0.5, 0.5), "h_yy": (-1.0, 1.0),
    "h_ys": (-0.3, 0.3), "h_s_partial": (-0.2, 0.2), "h_ss_partial": (-0.3, 0.3),
    "h0": (0.5, 1.1), "h1": (-0.2, 0.2), "h2": (-0.5, 0.5), "h3": (-1.0, 1.0), "h4": (-2.0, 2.0),
    "x1": (-2.0, 2.0), "x2": (0.0, 5.0), "x3": (3.0, 9.0), "x4": (-2.0, 4.0),
    "x5": (-3.0, 3.0), "x6": (2.0, 8.0), "x7": (-5.0, 5.0), "x8": (-5.0, 5.0),
    "x9": (-9.0, 9.0), "x10": (-9.0, 9.0),
    "a1": (-2.0, 2.0), "a2": (0.0, 5.0), "a3": (3.0, 9.0), "a4": (-2.0, 4.0),
    "a5": (-3.0, 3.0), "a6": (2.0, 8.0),
    "h_const": (0.5, 1.2), "offset": (0.8, 1.2), "amplitude": (0.5, 1.0),
    "steepness": (1.0, 6.0), "y_mid": (2.0, 5.0), "y1": (0.0, 1.0), "y2": (1.5, 3.0),
    "mu": (-1500.0, 1500.0),
    "mu_f": (0.0, 0.2), "c_drag": (0.0, 0.01), "beta": (0.0, 0.4), "z": (0.0, 50.0),
    "dz_dt": (-5.0, 10.0), "vx": (-3.0, 3.0), "vy": (-2.0, 12.0), "vz": (-5.0, 10.0),
    "w": (1.0, 100.0), "d_min": (0.01, 0.05), "com_speed": (1.0, 12.0), "length": (0.2, 2.0),
    "rise": (0.0, 6.0),
    "cos_alpha": (0.0, 0.9), "sin_alpha": (0.4, 1.0), "D_minus": (0.8, 1.0),
    "D_plus": (0.8, 1.0), "ds_dt_minus": (2.0, 12.0),
    "com_y": (0.5, 6.0), "lip_height": (3.0, 6.0), "t": (0.0, 3.0), "x0": (-1.0, 4.0),
    "y0": (0.5, 6.0), "v0": (5.0, 12.0), "com_y_start": (0.5, 1.2),
    "work_per_mass": (0.0, 20.0), "exit_vx": (-2.0, 2.0), "h_rise": (0.0, 0.6),
    "max_load": (2.0, 8.0), "h_s_before": (-0.5, 0.5), "h_s_after": (-0.5, 0.5),
    "radius": (3.0, 6.0), "centre_x": (-1.0, 1.0), "centre_y": (2.0, 6.0),
    "energy_end": (50.0, 120.0), "energy_start": (40.0, 100.0), "losses_per_mass": (-20.0, 0.0),
    "axial_speed_start": (-5.0, 5.0), "dv_dt": (-9.0, 9.0),
}
PUMP_PARAMETER_RANGES = {"h1": (0.5, 0.7), "h2": (0.9, 1.1)}  # clash with h-derivative names


def sample(names, rng, overrides=None):
    values = []
    for name in names:
        low, high = (overrides or {}).get(name, RANGES[name])
        values.append(rng.uniform(low, high))
    return np.array(values)


@functools.cache
def all_functions():
    return {f.name: f for builder in codegen_model.GROUPS.values() for f in builder()}


@functools.cache
def reference(name: str):
    """A Python function evaluating the function's program with mpmath."""
    function = all_functions()[name]
    printer = MpmathPrinter({"fully_qualified_modules": True})
    symbols = [p.symbol for p in function.inputs + function.params]
    arguments = ", ".join(printer.doprint(s) for s in symbols)
    lines = [f"def f({arguments}):"]
    namespace = {"mpmath": mpmath}
    if function.precomputed is not None:  # the callee's outputs, by its own reference
        callee, bound = function.precomputed
        namespace["callee"] = reference(callee.name)[0]
        lines.append(f"    [{', '.join(printer.doprint(b) for b in bound)}] = callee({arguments})")
    for symbol, expr in function.program.assignments:
        lines.append(f"    {printer.doprint(symbol)} = {printer.doprint(expr)}")
    lines.append(f"    return [{', '.join(printer.doprint(o) for o in function.program.outputs)}]")
    exec(compile("\n".join(lines), f"<reference {name}>", "exec"), namespace)  # noqa: S102
    return namespace["f"], [str(s) for s in symbols]


def evaluate_reference(name, inputs, params):
    f, _ = reference(name)
    with mpmath.workdps(30):
        args = [mpmath.mpf(float(v)) for v in (*inputs, *params)]
        return np.array([float(v) for v in f(*args)])


def assert_close(c_values, ref_values, where):
    scale = max(np.max(np.abs(ref_values)), 1e-300)
    for i, (c, r) in enumerate(zip(c_values, ref_values)):
        # Relative error; values far below the output vector's scale are held to the scale
        # (their digits cancel in any floating-point evaluation).
        tolerance = RELATIVE * max(abs(r), 1e-6 * scale)
        assert abs(c - r) <= tolerance, f"{where} out[{i}]: C {c!r} vs SymPy {r!r}"


FUNCTION_NAMES = sorted(all_functions())


def test_manifest_lists_every_function(model):
    assert sorted(model.manifest["functions"]) == FUNCTION_NAMES


@pytest.mark.parametrize("name", FUNCTION_NAMES)
def test_function_matches_sympy(model, rng, name):
    function = model.function(name)
    overrides = PUMP_PARAMETER_RANGES if name.startswith("pump_") else None
    inputs = np.array([sample(function.inputs, rng, overrides) for _ in range(6)])
    params = sample(function.params, rng, overrides)
    batched = function(inputs, params)
    assert batched.shape == (6, len(function.outputs))
    for row, point in enumerate(inputs):
        single = function(point, params)
        expected = evaluate_reference(name, point, params)
        assert_close(single, expected, f"{name} point {row}")
        np.testing.assert_array_equal(batched[row], single)


SMALL = ["forward_exact", "normal_force", "forward_paper_approx_full",
         "forward_paper_exact_tangential", "com_state", "pumping_chain", "pump_standup",
         "pump_arctan", "torque", "arc_length_coefficients", "arc_length_state",
         "arc_length_start", "paper_lever", "centre_of_curvature", "smoothstep7_coefficients"]


@pytest.mark.parametrize("name", SMALL)
def test_cse_preserves_expressions(model, rng, name):
    """For small functions: the unreduced expressions (no CSE) give the same values."""
    function = all_functions()[name]
    assert function.precomputed is None
    expanded = function.program.expand()
    symbols = [p.symbol for p in function.inputs + function.params]
    native = model.function(name)
    overrides = PUMP_PARAMETER_RANGES if name.startswith("pump_") else None
    point = sample(native.inputs, rng, overrides)
    params = sample(native.params, rng, overrides)
    values = dict(zip(symbols, [sp.Float(float(v), 30) for v in (*point, *params)]))
    expected = np.array([float(e.xreplace(values).evalf(30)) for e in expanded])
    assert_close(native(point, params), expected, name)


def test_small_powers_are_expanded_and_no_pow_of_integers():
    from pathlib import Path

    from halfpipe_cli.native.build import generated_dir

    for path in Path(generated_dir()).glob("*.c"):
        text = path.read_text()
        for exponent in range(2, 9):
            assert f", {exponent})" not in text, f"{path.name}: pow(..., {exponent}) emitted"
        assert "fast-math" not in text
