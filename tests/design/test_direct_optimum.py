"""The direct method's optimum: the KKT conditions hold there (with the exact gradients),
and the discretisation error it reports bounds the change on a finer basis."""

from __future__ import annotations

import math

import numpy as np
import pytest

from halfpipe_cli.design.direct import (
    DirectOptions,
    DirectProblem,
    discretisation_error,
    refined_coefficients,
)
from halfpipe_cli.model.pumping import Pumping

G = 9.81
LAW = "0.5 + 0.5*(atan(2*(y - 1))/pi + 0.5)"


def _problem(**options) -> DirectProblem:
    return DirectProblem(Pumping.from_expression(LAW, "test law"), v0=9.0, mass=70.0, g=G,
                         height=3.5, options=DirectOptions(max_load=6.5, **options))


@pytest.fixture(scope="module")
def local_optimum():
    problem = _problem(basis=10, starts=1, refine=0)
    kind, z0 = problem.start_points()[0]
    result = problem.solve_start(0, kind, z0)
    assert result.success
    return problem, np.array(result.z), z0


def test_kkt_conditions_hold_at_the_optimum(local_optimum):
    problem, z, _ = local_optimum
    kkt = problem.kkt(z)
    assert kkt["violation"] < 1e-8
    # ∇f lies in the cone of the active constraints' gradients (multipliers ≥ 0).
    assert kkt["stationarity"] < 1e-6
    assert kkt["complementarity"] < 1e-6
    assert kkt["active"] >= 2


def test_kkt_conditions_fail_away_from_the_optimum(local_optimum):
    """The same check rejects the start (not an optimum): the test can fail."""
    problem, z, z0 = local_optimum
    # The start and a point halfway to the optimum: neither is stationary.
    for point in (z0, (z0 + z) / 2):
        kkt = problem.kkt(point)
        assert kkt["stationarity"] > 1e-3 or kkt["violation"] > 1e-6


def test_refined_coefficients_represent_the_same_curvature():
    from halfpipe_cli.design.direct import _basis_matrices

    rng = np.random.default_rng(2)
    c = rng.uniform(0.2, 2.0, 9)
    fine = refined_coefficients(c, 5 + 2 * 4)
    s = np.linspace(0.0, 1.0, 577)
    np.testing.assert_allclose(_basis_matrices(13, s)[0] @ fine, _basis_matrices(9, s)[0] @ c,
                               atol=1e-12)


def test_discretisation_error_is_the_geometric_tail():
    # Errors 1/2^k of a limit of 1: a_k = 1 - 2^-k; the tail from a_3 is exactly 2^-3.
    air = tuple(1 - 2.0**-k for k in (1, 2, 3))
    assert discretisation_error(air) == pytest.approx(2.0**-3, rel=1e-12)
    assert math.isnan(discretisation_error((1.0,)))
    assert discretisation_error((1.0, 1.5)) == 0.5


def test_reported_error_bounds_the_change_on_a_finer_basis():
    """Solved on bases 13 → 21 (a break where κ falls fastest) → 32, error reported; the
    optimum of the inner model on the next basis (54, same break, from the 32 optimum)
    differs by less than the reported estimate."""
    solution = _problem(basis=13, starts=1, refine=2).solve()
    assert solution.converged
    assert [n for n, _ in solution.air_by_basis] == [13, 21, 32]
    break_at = solution.layout.break_at
    assert break_at is not None
    estimate = solution.discretisation_error
    assert math.isfinite(estimate) and estimate > 0
    # Two levels changing by millimetres: not converged to 0.1 mm, and the result says so.
    assert estimate > 1e-4 and solution.to_dict()["discretisation_converged"] is False
    finer = _problem(basis=54, starts=1, refine=0, break_at=break_at)
    ell, c, b = solution.layout.unpack(np.array(solution.z))
    z0 = finer.layout.pack(ell, refined_coefficients(c, 54, break_at, break_at), b)
    result = finer.solve_start(0, "from basis 32", z0)
    assert result.success and result.violation < 1e-7
    assert abs(result.air_height - solution.air_height) <= estimate
    # The refinement converges: each doubling of the intervals shrinks the change of the
    # air height by more than 4 (second order or better), so the geometric tail of the
    # three levels is below the last change.
    (_, a21), (_, a32) = solution.air_by_basis[1:]
    assert abs(result.air_height - a32) < abs(a32 - a21) / 4
    assert discretisation_error((a21, a32, result.air_height)) < abs(result.air_height - a32)


def test_a_break_lets_the_curvature_jump():
    """With a break, the basis holds a curvature that jumps there (a step), which the
    smooth basis cannot: the fit error of a step is at rounding level with the break."""
    from halfpipe_cli.design.direct import _basis_matrices

    s = np.linspace(0.0, 1.0, 2001)
    step = np.where(s < 0.6, 2.0, 0.1)
    inside = np.abs(s - 0.6) > 1e-9
    for break_at, tolerance in ((0.6, 1e-10), (None, None)):
        basis = _basis_matrices(16, s[inside], break_at)[0]
        fit = np.linalg.lstsq(basis, step[inside], rcond=None)[0]
        error = np.max(np.abs(basis @ fit - step[inside]))
        if tolerance is not None:
            assert error < tolerance
        else:
            assert error > 0.1


def test_free_breaks_move_the_segments_and_the_ride_agrees():
    """With free breaks, κ on each segment is its basis stretched to the segment's
    length: the design's curvature is the inner model's at the nodes, the segments end
    where z says, and the compiled ride of the design (in time) has the inner model's
    air height."""
    problem = _problem(basis=35, free_breaks=4, starts=1)
    rng = np.random.default_rng(4)
    c = rng.uniform(0.8, 1.2, 35)
    c /= problem.model.omega @ c
    positions = np.array([0.1, 0.3, 0.7, 0.9])
    z = problem.layout.pack(1.9, c, None, positions)
    ride = problem.model.evaluate(z)
    design = problem.design(z)
    inside = (slice(None), slice(1, -1))  # panel ends take one-sided limits at breaks
    sigma, kappa = ride["sigma"][0][inside], ride["kappa"][0][inside]
    np.testing.assert_allclose(design.kappa_spline()(sigma), kappa, rtol=1e-12, atol=1e-12)
    knots = np.unique(design.kappa_spline().t) / design.length
    assert all(np.min(np.abs(knots - p)) < 1e-12 for p in positions)
    assert ride["lip_theta"][0] == pytest.approx(math.pi / 2, abs=1e-12)
    summary = problem.check(design)
    assert summary.outcome == "lip"
    assert summary.air_height == pytest.approx(float(ride["air"][0]), rel=1e-6)
