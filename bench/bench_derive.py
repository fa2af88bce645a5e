"""Derivation benchmarks: cold derivation + compile, warm `halfpipe derive`, C vs lambdify."""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from bench.common import ROOT, Row, best_of, run_command

GROUP = "derive"

NOTES = """
**derive, batched C against `sympy.lambdify`.** The issue's target, batched C ≥ 50×
lambdify, depends on how lambdify is called. Called one point per call, as an ODE
right-hand side calls it, it is met: against lambdify as written
(`sympy.lambdify(args, exprs, "numpy")`, no CSE) by about 100× for the small
`forward_exact` and 400× or more for the torque and its Taylor data; against lambdify
with `cse=True` by 100-250× for the torque, its Taylor data and the Euler-Lagrange
residual, while `forward_exact` sits at the target (42-54× from run to run: its cost is
two libm calls, `sin` and `cos`). Against lambdify vectorised over 100,000 points with
NumPy it is not met: 3-11× with `cse=True`, 4-220× without (220× for the 400-term Taylor
data). NumPy's vectorised loops are C loops too; the gap left is what the emitted code
saves by sharing subexpressions and keeping intermediates in registers.

**Is the gap the compiler flags?** No. The rows "compiled with ..." build the same
emitted `forward.c` and `torque.c` with faster flags: `-O3`, `-fno-math-errno`,
`-march=native`, and even `-ffast-math` (forbidden in the product; timed only as a
ceiling). All land within about 15 % of `-O2`. To be 50× NumPy's vectorised torque the
C would need about 2 ns a point; the fastest build takes about 10. The kernels take one
point's inputs as a contiguous record and call scalar libm, so GCC does not vectorise
across points under any of these flags; doing so would need a structure-of-arrays batch
layout and a vector libm, and glibc's (`libmvec`) is reached only through `-ffast-math`.
"""


def cold_derivation() -> list[Row]:
    """The whole symbolic pipeline and the compile, in fresh processes and a cold cache."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "generated"
        env = {"PYTHONPATH": str(ROOT)}
        derive_s = run_command([sys.executable, "-m", "codegen", "--out", str(out)], env=env)
        compile_s = run_command(
            [sys.executable, "-m", "halfpipe_cli", "derive", "--quiet", "--out", str(out)],
            env={**env, "HALFPIPE_CACHE_DIR": str(Path(tmp) / "cache")})
    return [
        Row(GROUP, "cold: derive all (python -m codegen)", derive_s, "s"),
        Row(GROUP, "cold: halfpipe derive (compile, cold cache)", compile_s, "s"),
        Row(GROUP, "cold: total", derive_s + compile_s, "s", "<= 15 s"),
    ]


def warm_derive() -> list[Row]:
    args = [sys.executable, "-m", "halfpipe_cli", "derive", "--quiet"]
    run_command(args)
    seconds = min(run_command(args) for _ in range(5))
    return [Row(GROUP, "warm: halfpipe derive (inputs unchanged)", seconds, "s", "<= 1 s",
                "whole process, Python start-up included")]


def _lambdified(function):
    import sympy as sp

    symbols = [p.symbol for p in function.inputs + function.params]
    if len(function.program.assignments) < 400:
        expressions = function.program.expand()
        return sp.lambdify(symbols, expressions, modules="numpy", cse=True)
    # Large programs: lambdify each assignment in sequence (SymPy's own printer).
    from sympy.printing.numpy import NumPyPrinter

    printer = NumPyPrinter()
    lines = [f"def f({', '.join(printer.doprint(s) for s in symbols)}):"]
    for symbol, expr in function.program.assignments:
        lines.append(f"    {printer.doprint(symbol)} = {printer.doprint(expr)}")
    lines.append(f"    return [{', '.join(printer.doprint(o) for o in function.program.outputs)}]")
    namespace: dict = {}
    exec("\n".join(lines), {"numpy": np}, namespace)  # noqa: S102 - our own generated text
    return namespace["f"]


def c_versus_lambdify() -> list[Row]:
    from codegen import model as codegen_model
    from halfpipe_cli.native import load_model

    functions = {f.name: f for builder in codegen_model.GROUPS.values() for f in builder()}
    native_model = load_model()
    rng = np.random.default_rng(0)
    rows = []
    count = 100_000
    for name in ("forward_exact", "torque", "taylor_data", "el_residual"):
        native = native_model.function(name)
        inputs = rng.uniform(0.5, 2.0, size=(count, len(native.inputs)))
        params = rng.uniform(0.5, 2.0, size=len(native.params))
        c_seconds = best_of(lambda f=native, x=inputs, p=params: f(x, p), repeats=5)
        lam = _lambdified(functions[name])
        columns = [inputs[:, i] for i in range(inputs.shape[1])] + list(params)
        lam_seconds = best_of(lambda f=lam, c=columns: f(*c), repeats=3)
        rows.append(Row(GROUP, f"batched C, {name}", c_seconds / count * 1e9, "ns/point"))
        rows.append(Row(GROUP, f"sympy.lambdify (NumPy), {name}", lam_seconds / count * 1e9,
                        "ns/point"))
        rows.append(Row(GROUP, f"ratio lambdify/C, {name}", lam_seconds / c_seconds, "x",
                        ">= 50x", "lambdify vectorised over all points"))
        if name != "el_residual":  # expanded, el_residual has ~430,000 operations
            import sympy as sp

            function = functions[name]
            plain = sp.lambdify([p.symbol for p in function.inputs + function.params],
                                function.program.expand(), modules="numpy")
            few = [c[:10_000] if isinstance(c, np.ndarray) else c for c in columns]
            plain_seconds = best_of(lambda f=plain, c=few: f(*c), repeats=2) / 10_000
            rows.append(Row(GROUP, f"ratio lambdify/C, {name}, lambdify's default (no CSE)",
                            plain_seconds / (c_seconds / count), "x", ">= 50x",
                            "the expanded expressions, vectorised"))
        scalars = [[float(v) for v in row] + [float(v) for v in params] for row in inputs[:200]]
        if name != "el_residual":
            plain_call = best_of(lambda f=plain, rows_=scalars: [f(*r) for r in rows_],
                                 repeats=3) / len(scalars)
            rows.append(Row(GROUP, f"ratio lambdify/C, {name}, one point per call, "
                            "lambdify's default (no CSE)", plain_call / (c_seconds / count),
                            "x", ">= 50x", "sympy.lambdify(args, exprs, 'numpy') as written"))
        per_call = best_of(lambda f=lam, rows_=scalars: [f(*r) for r in rows_], repeats=3)
        per_call /= len(scalars)
        rows.append(Row(GROUP, f"ratio lambdify/C, {name}, one point per call",
                        per_call / (c_seconds / count), "x", ">= 50x",
                        "as an ODE right-hand side calls it"))
    return rows


FLAG_VARIANTS = {
    "-O2 (the module's flags)": ["-O2"],
    "-O3 -fno-math-errno": ["-O3", "-fno-math-errno"],
    "-O3 -fno-math-errno -march=native": ["-O3", "-fno-math-errno", "-march=native"],
    # Never used by the product; timed only to show that it does not close the gap either.
    "-O3 -ffast-math -march=native (forbidden, ceiling only)":
        ["-O3", "-ffast-math", "-march=native"],
}


def flag_variants() -> list[Row]:
    """The same emitted kernels compiled with faster flags: is the gap to NumPy the flags?"""
    import ctypes
    import shutil
    import sysconfig

    from halfpipe_cli.native import load_model

    compiler = (sysconfig.get_config_var("CC") or "cc").split()[0]
    if shutil.which(compiler) is None:
        return []
    native_model = load_model()
    generated = ROOT / "generated"
    rng = np.random.default_rng(1)
    count = 100_000
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for label, flags in FLAG_VARIANTS.items():
            library = Path(tmp) / f"variant{len(rows)}.so"
            subprocess.run([compiler, "-shared", "-fPIC", "-std=c99", *flags, "-I", str(generated),
                            str(generated / "forward.c"), str(generated / "torque.c"),
                            "-o", str(library), "-lm"], check=True, capture_output=True)
            lib = ctypes.CDLL(str(library))
            for name in ("forward_exact", "torque"):
                native = native_model.function(name)
                inputs = rng.uniform(0.5, 2.0, size=(count, len(native.inputs)))
                params = rng.uniform(0.5, 2.0, size=len(native.params))
                out = np.empty((count, len(native.outputs)))
                kernel = getattr(lib, f"hp_{name}_batch")
                kernel.argtypes = [ctypes.c_long] + [ctypes.c_void_p] * 3
                pointers = (inputs.ctypes.data, params.ctypes.data, out.ctypes.data)
                seconds = best_of(lambda k=kernel, a=pointers: k(count, *a), repeats=7)
                rows.append(Row(GROUP, f"batched C, {name}, compiled {label}",
                                seconds / count * 1e9, "ns/point", "",
                                "plain shared library through ctypes"))
    return rows


def run() -> list[Row]:
    return cold_derivation() + warm_derive() + c_versus_lambdify() + flag_variants()
