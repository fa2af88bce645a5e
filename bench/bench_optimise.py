"""Optimisation benchmarks: ``halfpipe optimise`` on the default problem.

* direct: the whole :func:`halfpipe_cli.optimise` call (6 starts, 12 curvature
  coefficients, the baseline, the compiled check of every start's optimum and the
  re-simulation of the best with both models) -- target <= 30 s; the whole CLI process;
  what one SLSQP iteration and one inner-model ride cost, against one compiled ride.
* euler-lagrange, through the adapter: the solver alone and the whole call, Taylor
  (target <= 2 s) and full (target <= 20 s) integrands -- skipped with a note when the
  solver is not in this build.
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
        Row(GROUP, "direct, default problem: optimise() (6 starts, basis 12)", seconds, "s",
            "<= 30 s", f"air {candidate.check.exact.exit.air_height:.4f} m vs baseline "
            f"{result.baseline.exact.exit.air_height:.4f} m, peak "
            f"{candidate.check.exact.max_normal_load_g:.4f} g"),
        Row(GROUP, "direct: SLSQP starts and their compiled checks", solver_seconds, "s", "",
            f"{iterations} iterations, {evaluations} inner rides"),
        Row(GROUP, "direct: per SLSQP iteration", solver_seconds / max(iterations, 1) * 1e3,
            "ms", "", "one batched central-difference Jacobian (2n rides) + the QP"),
        Row(GROUP, "direct: gain over the baseline = extra work / mg",
            comparison["air_height_gain"], "m", "",
            f"ΔW/mg = {comparison['gain_from_work']:.6f} m"),
    ]
    rows += inner_versus_compiled()
    seconds_cli = run_command([sys.executable, "-m", "halfpipe_cli", "optimise", "--quiet"])
    rows.append(Row(GROUP, "direct: halfpipe optimise (whole process)", seconds_cli, "s",
                    "<= 30 s", "Python start-up included"))
    return rows


def inner_versus_compiled() -> list[Row]:
    """One ride of the same ramp: the arc-length model (batched) and RideProblem.run()."""
    from halfpipe_cli.batch import RideProblem
    from halfpipe_cli.direct import DirectOptions, DirectProblem
    from halfpipe_cli.pumping import Pumping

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
    from halfpipe_cli.errors import HalfpipeError
    from halfpipe_cli.optimisation import (
        Integrand,
        build_problem,
        load_euler_lagrange,
        merge,
        optimise,
    )
    from halfpipe_cli.scenario import resolve

    try:
        solve = load_euler_lagrange()
    except HalfpipeError as exc:
        note = f"skipped: {exc.message}"
        return [Row(GROUP, f"euler-lagrange, {name} integrand (default problem)", math.nan,
                    "s", target, note) for name, target in (("taylor", "<= 2 s"),
                                                            ("full", "<= 20 s"))]
    problem = build_problem(merge(resolve(None), {}))
    rows = []
    for integrand, target in ((Integrand.TAYLOR, "<= 2 s"), (Integrand.FULL, "<= 20 s")):
        try:
            started = time.perf_counter()
            solution = solve(height=problem.height, v0=problem.v0, mass=problem.mass,
                             g=problem.g, origin=problem.origin, pumping=problem.pumping,
                             integrand=integrand.value, end_time=None, free_end_time=False,
                             expand_at=None)
            solver = time.perf_counter() - started
            started = time.perf_counter()
            optimise(method="euler-lagrange", integrand=integrand.value)
            whole = time.perf_counter() - started
        except HalfpipeError as exc:
            rows.append(Row(GROUP, f"euler-lagrange, {integrand.value} integrand", math.nan,
                            "s", target, f"failed: {exc.message}"))
            continue
        rows.append(Row(GROUP, f"euler-lagrange, {integrand.value} integrand: the solver",
                        solver, "s", target, f"converged {solution.converged}, "
                        f"{solution.iterations} iterations"))
        rows.append(Row(GROUP, f"euler-lagrange, {integrand.value}: optimise() with checks",
                        whole, "s", "", "solver + spline ramp + exact and paper rides"))
    return rows


def run() -> list[Row]:
    return direct_rows() + euler_lagrange_rows()
