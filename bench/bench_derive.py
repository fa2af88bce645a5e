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
NumPy it is not met: 2-11× with `cse=True`, 4-300× without (220-300× for the 400-term
Taylor data; the figures vary from run to run and machine to machine). NumPy's
vectorised loops are C loops too; the gap left is what the emitted code saves by sharing
subexpressions and keeping intermediates in registers.

**Is the gap the compiler flags?** No. The rows "compiled with ..." build the same
emitted `forward.c` and `torque.c` with faster flags: `-O3`, `-fno-math-errno`,
`-march=native`, and even `-ffast-math` (forbidden in the product; timed only as a
ceiling). All land within about 15 % of `-O2`. To be 50× NumPy's vectorised torque the
C would need about 2 ns a point; the fastest build takes about 10. The kernels take one
point's inputs as a contiguous record and call scalar libm, so GCC does not vectorise
across points under any of these flags.

**Could any C reach 50× vectorised NumPy? Not for `forward_exact`, on this machine.**
That kernel is a few arithmetic operations around `sin θ` and `cos θ`. The rows "floor:
..." time those two calls alone with the fastest double-precision sin and cos glibc has,
its vector libm (libmvec, called directly; AVX2 where the CPU has it, four points a call):
about 2.4 ns a point. lambdify's whole vectorised `forward_exact` takes 44-46 ns, so
even a structure-of-arrays kernel whose arithmetic cost nothing would be at most 18-20×
faster on one core (the row "bound: ..."), 36-40× on both. The target read that
way cannot be met with glibc's sin and cos; it would take a faster vector libm than
glibc's, or more cores. Called one point per call it is met against lambdify as
written, and sits around it (42-54× from run to run) against lambdify with `cse=True`.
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
    from halfpipe_cli.native.build import load_model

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

    from halfpipe_cli.native.build import load_model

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


LIBM_FLOOR_SOURCE = r"""
#include <math.h>
#include <immintrin.h>
/* glibc's vector libm (libmvec): the x86-64 vector ABI names of sin and cos. */
__m128d _ZGVbN2v_sin(__m128d); __m128d _ZGVbN2v_cos(__m128d);
__m256d _ZGVdN4v_sin(__m256d); __m256d _ZGVdN4v_cos(__m256d);
double sink;
void sse2_sin_cos(long n, const double *x) {
    __m128d acc = _mm_setzero_pd();
    for (long i = 0; i + 2 <= n; i += 2) {
        __m128d v = _mm_loadu_pd(x + i);
        acc = _mm_add_pd(acc, _mm_add_pd(_ZGVbN2v_sin(v), _ZGVbN2v_cos(v)));
    }
    sink = _mm_cvtsd_f64(acc);
}
__attribute__((target("avx2,fma"))) void avx2_sin_cos(long n, const double *x) {
    __m256d acc = _mm256_setzero_pd();
    for (long i = 0; i + 4 <= n; i += 4) {
        __m256d v = _mm256_loadu_pd(x + i);
        acc = _mm256_add_pd(acc, _mm256_add_pd(_ZGVdN4v_sin(v), _ZGVdN4v_cos(v)));
    }
    sink = _mm256_cvtsd_f64(acc);
}
"""


def vector_libm_floor(lambdify_ns: float | None) -> list[Row]:
    """How fast can any C evaluate forward_exact's two libm calls, sin θ and cos θ?

    forward_exact is a handful of arithmetic operations around ``sin(theta)`` and
    ``cos(theta)``. The fastest double-precision sin and cos glibc offers are its vector
    ones (libmvec, AVX2: four points a call). Their time alone bounds what any C kernel
    could reach against lambdify's vectorised NumPy, even if all the arithmetic were free.
    """
    import ctypes
    import platform
    import shutil
    import sysconfig

    compiler = (sysconfig.get_config_var("CC") or "cc").split()[0]
    if shutil.which(compiler) is None or platform.machine() != "x86_64":
        return []
    flags = Path("/proc/cpuinfo").read_text() if Path("/proc/cpuinfo").exists() else ""
    variants = {"glibc libmvec, SSE2 (2 points a call)": "sse2_sin_cos"}
    if " avx2" in flags:
        variants["glibc libmvec, AVX2 (4 points a call)"] = "avx2_sin_cos"
    theta = np.random.default_rng(0).uniform(0.5, 2.0, size=100_000)  # as c_versus_lambdify
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        source, library = Path(tmp) / "floor.c", Path(tmp) / "floor.so"
        source.write_text(LIBM_FLOOR_SOURCE)
        built = subprocess.run([compiler, "-shared", "-fPIC", "-O2", str(source), "-o",
                                str(library), "-lmvec", "-lm"], capture_output=True)
        if built.returncode != 0:  # no libmvec (not glibc, or glibc < 2.22)
            return []
        lib = ctypes.CDLL(str(library))
        best = None
        for label, symbol in variants.items():
            kernel = getattr(lib, symbol)
            kernel.argtypes = [ctypes.c_long, ctypes.c_void_p]
            seconds = best_of(lambda k=kernel: k(theta.size, theta.ctypes.data), repeats=7)
            ns = seconds / theta.size * 1e9
            best = ns if best is None else min(best, ns)
            rows.append(Row(GROUP, f"floor: sin(theta) + cos(theta) alone, {label}", ns,
                            "ns/point", "", "forward_exact's two libm calls, nothing else"))
    if lambdify_ns is not None and best is not None:
        rows.append(Row(GROUP, "bound: lambdify (NumPy) forward_exact / the fastest floor",
                        lambdify_ns / best, "x", ">= 50x",
                        "the most any C calling glibc's sin and cos can reach on one core, "
                        "the arithmetic free; twice that on both cores"))
    return rows


def run() -> list[Row]:
    versus = c_versus_lambdify()
    lambdify_ns = next((r.value for r in versus
                        if r.name == "sympy.lambdify (NumPy), forward_exact"), None)
    return (cold_derivation() + warm_derive() + versus + flag_variants()
            + vector_libm_floor(lambdify_ns))
