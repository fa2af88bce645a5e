"""Optimisation benchmarks: ``halfpipe optimise`` on the default problem.

* direct: the whole :func:`halfpipe_cli.optimise` call (6 starts, 13 curvature
  coefficients refined with a break to 21 and 32, the baseline, the compiled check of
  every start's optimum and the re-simulation of the best with both models) -- target
  <= 30 s; the whole CLI process; what one SLSQP iteration and one inner-model ride
  cost, against one compiled ride.
* direct vs CasADi: the direct method with its defaults against CasADi + IPOPT
  (trapezoidal collocation, N = 300, :mod:`bench.casadi_collocation`) on the exact-model
  problem H = 3.5 m, v0 = 9 m/s, h = 0.5 + 0.5 (atan(2(y - 1))/pi + 0.5), 6.5 g: time
  and air height side by side (skipped with a note without CasADi).
* euler-lagrange, the real solver on the default problem: the solver alone and the whole
  ``optimise()`` call, Taylor (target <= 2 s) and full (target <= 20 s) integrands, fixed
  and free T -- a case without an extremal is reported with the solver's reason instead
  of a time.
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np

from bench.common import Row, best_of, run_command

GROUP = "optimise"


def direct_rows() -> list[Row]:
    from halfpipe_cli import optimise
    optimise(starts=1, basis=8)                      # warm: native module, pumping law
    started = time.perf_counter()
    result = optimise()
    seconds = time.perf_counter() - started
    candidate = result["direct"]
    details = candidate.details
    iterations = sum(s["iterations"] for s in details["starts"])
    evaluations = details["evaluations"]
    solver_seconds = details["seconds"]
    comparison = result.comparison(candidate)
    rows = [
        Row(GROUP, "direct, default problem: optimise() (6 starts, basis 13 -> 21 -> 32)",
            seconds, "s", "<= 30 s",
            f"air {candidate.check.exact.exit.air_height:.4f} m vs baseline "
            f"{result.baseline.exact.exit.air_height:.4f} m, peak "
            f"{candidate.check.exact.max_normal_load_g:.4f} g"),
        Row(GROUP, "direct: SLSQP starts and their compiled checks", solver_seconds, "s", "",
            f"{iterations} iterations, {evaluations} inner rides"),
        Row(GROUP, "direct: per SLSQP iteration", solver_seconds / max(iterations, 1) * 1e3,
            "ms", "", "one exact Jacobian (forward sensitivities) + the QP"),
        Row(GROUP, "direct: gain over the baseline = extra work / mg",
            comparison["air_height_gain"], "m", "",
            f"ΔW/mg = {comparison['gain_from_work']:.6f} m"),
    ]
    rows += blas_threads_rows(seconds)
    rows += inner_versus_compiled()
    seconds_cli = run_command([sys.executable, "-m", "halfpipe_cli", "optimise", "--quiet"])
    rows.append(Row(GROUP, "direct: halfpipe optimise (whole process)", seconds_cli, "s",
                    "<= 30 s", "Python start-up included"))
    return rows


def blas_threads_rows(one_thread_seconds: float) -> list[Row]:
    """optimise() as shipped (BLAS on one thread) against BLAS on every core."""
    import os

    from halfpipe_cli import optimise
    from halfpipe_cli.native import blas
    cores = os.cpu_count() or 1
    blas.BLAS_THREADS = cores
    try:
        started = time.perf_counter()
        optimise()
        seconds = time.perf_counter() - started
    finally:
        blas.BLAS_THREADS = 1
    return [
        Row(GROUP, f"direct: optimise() with BLAS on {cores} threads", seconds, "s", "",
            "NumPy's and SciPy's default; halfpipe limits BLAS to one thread"),
        Row(GROUP, "direct: ratio BLAS on all cores / one thread", seconds / one_thread_seconds,
            "x", "", "small dense problems: threads cost more than they save"),
    ]


def inner_versus_compiled() -> list[Row]:
    """One ride of the same ramp: the arc-length model (batched) and RideProblem.run()."""
    from halfpipe_cli.design.direct import DirectOptions, DirectProblem
    from halfpipe_cli.forward.batch import RideProblem
    from halfpipe_cli.model.pumping import Pumping

    pumping = Pumping.named("stand-up", {"h1": 0.7, "h2": 1.0, "y1": 0.0, "y2": 3.0})
    problem = DirectProblem(pumping, v0=9.0, mass=70.0, g=9.81, height=4.0,
                            options=DirectOptions())
    _, z = problem.start_points()[0]
    batch = np.vstack([z] * (2 * len(z)))
    one = best_of(lambda: problem.model.evaluate(z[None, :]), repeats=20, number=20)
    many = best_of(lambda: problem.model.evaluate(batch), repeats=10, number=5) / len(batch)
    design = problem.design(z)
    ramp = design.ramp()
    build = best_of(lambda: RideProblem(design.ramp(), pumping, v0=9.0), repeats=3)
    ride = RideProblem(ramp, pumping, v0=9.0)
    compiled = best_of(ride.run, repeats=20, number=20)
    return [
        Row(GROUP, "direct: inner arc-length ride, one", one * 1e3, "ms", "",
            f"{int(problem.model.unique.sum())} quadrature nodes, numpy"),
        Row(GROUP, "direct: inner arc-length ride, in a batch of 2n", many * 1e3, "ms", "",
            "how the Jacobians are taken"),
        Row(GROUP, "direct: compiled ride, RideProblem.run()", compiled * 1e3, "ms", "",
            "native DOP853 in time, peak located"),
        Row(GROUP, "direct: building a CurvatureRamp + RideProblem", build * 1e3, "ms", "",
            "why the compiled ride only checks optima"),
    ]


def euler_lagrange_rows() -> list[Row]:
    """The paper's method on the default problem through the real solver: the solver
    alone (``solve_euler_lagrange``, as the adapter calls it) and ``optimise()`` with the
    spline ramp and the exact and paper rides. A case without an extremal is reported
    with the solver's reason instead of a time."""
    from halfpipe_cli.config.scenario import resolve
    from halfpipe_cli.design import variational as solver
    from halfpipe_cli.design.optimisation import EL_SAMPLES, build_problem, merge, optimise
    from halfpipe_cli.errors import HalfpipeError

    cases = [("taylor", False, "<= 2 s"), ("taylor", True, ""), ("full", False, "<= 20 s"),
             ("full", True, "")]
    problem = build_problem(merge(resolve(None), {}))
    options = solver.SolverOptions(samples=EL_SAMPLES)
    rows = []
    for integrand, free, target in cases:
        label = f"euler-lagrange, {integrand}, {'free' if free else 'fixed'} T"
        variational = solver.VariationalProblem(
            height=problem.height, v0=problem.v0, mass=problem.mass, g=problem.g,
            origin=tuple(problem.origin), pumping=problem.pumping, integrand=integrand,
            free_end_time=free)
        started = time.perf_counter()
        try:
            solution = solver.solve_euler_lagrange(variational, options)
        except HalfpipeError as exc:
            seconds = time.perf_counter() - started
            rows.append(Row(GROUP, f"{label}: the solver", math.nan, "s", target,
                            f"failed after {seconds:.2f} s: {exc.message}"))
            continue
        seconds = time.perf_counter() - started
        if integrand == "taylor":  # fast: the best of a few
            seconds = min(seconds, best_of(
                lambda v=variational: solver.solve_euler_lagrange(v, options), repeats=3))
        started = time.perf_counter()
        result = optimise(method="euler-lagrange", integrand=integrand,
                          free_end_time=free or None)
        whole = time.perf_counter() - started
        candidate = result["euler-lagrange"]
        check = candidate.check
        outcome = (f"exact: {check.exact.outcome.value}, peak "
                   f"{check.exact.max_normal_load_g:.3g} g" if check.rideable else
                   f"exact: cannot be ridden ({check.exact_failure.condition} at s = "
                   f"{check.exact_failure.where['s']:.3g} m)")
        rows.append(Row(GROUP, f"{label}: the solver", seconds, "s", target,
                        f"converged, {solution.iterations} iterations, {solution.nodes} "
                        f"nodes, T = {solution.end_time:.4g} s"))
        rows.append(Row(GROUP, f"{label}: optimise() with the checks", whole, "s", "",
                        f"solver + spline ramp + exact and paper rides; {outcome}"))
    # Where the full integrand has extremals: the paper preset with the lip below the
    # pole of its torque (docs/variational.md section 7) -- not the default problem.
    started = time.perf_counter()
    try:
        result = optimise(method="euler-lagrange", preset="paper", height=4.0,
                          integrand="full", free_end_time=True)
        candidate = result["euler-lagrange"]
        rows.append(Row(GROUP, "euler-lagrange, full, free T, paper preset with H = 4 m: "
                        "optimise()", time.perf_counter() - started, "s", "",
                        f"not the default problem; solver {candidate.details['seconds']:.2f} s"
                        f", {candidate.iterations} iterations"))
    except HalfpipeError as exc:
        rows.append(Row(GROUP, "euler-lagrange, full, free T, paper preset with H = 4 m",
                        math.nan, "s", "", f"no result: {exc.message}"))
    return rows


#: The exact-model problem of the optimiser comparison: H = 3.5 m, v0 = 9 m/s, 6.5 g.
SIDE_BY_SIDE_LAW = "0.5 + 0.5*(atan(2*(y - 1))/pi + 0.5)"
SIDE_BY_SIDE = {"height": 3.5, "v0": 9.0, "max_load": 6.5}
COLLOCATION_NODES = 300


def direct_versus_casadi_rows() -> list[Row]:
    """The direct method with its defaults against CasADi + IPOPT (trapezoidal
    collocation, N = 300) on the same exact-model problem; skipped with a note when
    CasADi is not installed (``pip install .[bench]``)."""
    import sympy as sp

    from halfpipe_cli import optimise
    from halfpipe_cli.config.expr import symbol

    label = "direct vs CasADi: "
    optimise(starts=1, basis=8, refine=0)            # warm: native module, pumping law
    started = time.perf_counter()
    result = optimise(h=SIDE_BY_SIDE_LAW, **SIDE_BY_SIDE)
    seconds = time.perf_counter() - started
    direct = result["direct"]
    air, error = direct.objective, direct.details["discretisation_error_estimate"]
    rows = [Row(GROUP, label + "halfpipe optimise() with its defaults", seconds, "s", "",
                f"air {air:.5f} m (inner model), estimated discretisation error "
                f"{error * 1e3:.3g} mm, bases "
                + ", ".join(str(r["basis"]) for r in direct.details["refinement"]))]
    from bench.casadi_collocation import solve

    try:
        import casadi  # noqa: F401
    except ImportError:
        return rows + [Row(GROUP, label + "CasADi + IPOPT", math.nan, "s", "",
                           "skipped: casadi is not installed (pip install .[bench])")]
    y = symbol("y")
    law = sp.Rational(1, 2) + sp.Rational(1, 2) * (sp.atan(2 * (y - 1)) / sp.pi
                                                   + sp.Rational(1, 2))
    started = time.perf_counter()
    reference = solve(law, y, g=9.81, nodes=COLLOCATION_NODES, **SIDE_BY_SIDE)
    casadi_seconds = time.perf_counter() - started
    rows += [
        Row(GROUP, label + f"CasADi + IPOPT, trapezoidal N = {COLLOCATION_NODES}",
            casadi_seconds, "s", "", f"air {reference.air_height:.5f} m, "
            f"{reference.iterations} iterations ({reference.status}); IPOPT alone "
            f"{reference.seconds:.3g} s"),
        Row(GROUP, label + "air height, direct / CasADi", 100 * air / reference.air_height,
            "%", ">= 99.5 %", "the collocation optimum as the best achievable"),
        Row(GROUP, label + "time, direct / CasADi", seconds / casadi_seconds, "x", "<= 0.5 x",
            "CasADi's time includes building the NLP"),
    ]
    return rows


def run() -> list[Row]:
    return direct_rows() + direct_versus_casadi_rows() + euler_lagrange_rows()
