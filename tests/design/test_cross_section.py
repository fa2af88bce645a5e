"""A ramp's width W = x(lip) − x(start) and snow volume S = ∫ (y − y_start) dx: the
closed forms of a quarter circle (R and R² − πR²/4), SymPy's and both quadratures'; the
exact gradients in the direct optimiser's decision vector against central differences;
and a snow-volume limit that holds, and binds, at the optimum."""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp

from codegen.cross_section import quarter_circle
from halfpipe_cli.design import cross_section
from halfpipe_cli.design.direct import DirectOptions, DirectProblem
from halfpipe_cli.design.direct_gradients import Sensitivities
from halfpipe_cli.errors import InputError
from halfpipe_cli.model.pumping import Pumping
from halfpipe_cli.model.ramps import QuarterPipe

G = 9.81
HEIGHT = 3.5
STAND_UP = "0.5 + 0.5*(atan(2*(y - 1))/pi + 0.5)"


def _snow_of_quarter_circle(radius: float) -> float:
    """The square R × R less the quarter disc above the arc."""
    return radius**2 - math.pi * radius**2 / 4


def _problem(**options) -> DirectProblem:
    return DirectProblem(Pumping.from_expression(STAND_UP, "test law"), v0=9.0, mass=70.0,
                         g=G, height=HEIGHT, options=DirectOptions(max_load=6.5, **options))


def test_sympy_integrates_the_quarter_circle_to_its_closed_forms():
    radius = sp.Symbol("R", positive=True)
    measures = quarter_circle(radius)
    assert sp.simplify(measures["width"] - radius) == 0
    assert sp.simplify(measures["snow_volume"] - (radius**2 - sp.pi * radius**2 / 4)) == 0


@pytest.mark.parametrize(("radius", "flat", "vert"), [(1.0, 0.0, 0.0), (3.5, 0.0, 0.0),
                                                      (2.0, 1.5, 0.8)])
def test_quarter_pipe_width_and_snow_volume(radius, flat, vert):
    measures = cross_section.of_ramp(QuarterPipe(radius, flat=flat, vert=vert))
    # A flat before the arc widens the ramp but holds no snow above the start's level;
    # the vertical after it adds neither (dx = 0 along it).
    assert measures["width"] == pytest.approx(flat + radius, rel=1e-12)
    assert measures["snow_volume"] == pytest.approx(_snow_of_quarter_circle(radius),
                                                    rel=1e-10)


def test_inner_model_measures_the_circle_of_its_basis():
    problem = _problem(basis=12)
    # c_j = 1 for all j is a circle of radius 2L/π: with L = πH/2 the radius is H.
    c = np.ones(12) / (problem.model.omega @ np.ones(12))
    z = problem.layout.pack(math.pi / 2, c)
    measures = cross_section.along_model(problem.model, problem.model.evaluate(z))
    assert measures["width"][0] == pytest.approx(HEIGHT, rel=1e-12)
    assert measures["snow_volume"][0] == pytest.approx(_snow_of_quarter_circle(HEIGHT),
                                                       rel=1e-12)


def _random_point(problem: DirectProblem, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    _, z = problem.start_points()[1 + seed % (len(problem.start_points()) - 1)]
    return z * (1 + 0.1 * rng.standard_normal(len(z)))


@pytest.mark.parametrize("break_at", [None, 0.62])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_gradients_match_central_differences(break_at, seed):
    problem = _problem(basis=12, break_at=break_at)
    z = _random_point(problem, seed)
    exact = cross_section.gradients(Sensitivities(problem.model, z))
    for j in range(len(z)):
        step = 1e-6 * max(1.0, abs(z[j]))
        up, down = z.copy(), z.copy()
        up[j] += step
        down[j] -= step
        m_up = cross_section.along_model(problem.model, problem.model.evaluate(up))
        m_down = cross_section.along_model(problem.model, problem.model.evaluate(down))
        for name in cross_section.MEASURES:
            difference = (m_up[name][0] - m_down[name][0]) / (2 * step)
            scale = max(np.max(np.abs(exact[name])), 1e-3)
            assert abs(exact[name][j] - difference) / scale < 1e-6, (name, j)


def test_constraint_jacobian_rows_match_central_differences():
    problem = _problem(basis=10, width=4.0, snow_volume=3.0)
    z = _random_point(problem, 4)
    jac_ineq = problem._jacobian(z)[2]
    # The width and the snow volume are the last two inequalities (no pumping bounds).
    assert [name for name, _ in problem._families()][-2:] == ["width", "snow_volume"]
    for j in range(len(z)):
        step = 1e-6 * max(1.0, abs(z[j]))
        up, down = z.copy(), z.copy()
        up[j] += step
        down[j] -= step
        difference = (problem._values(up[None])[2][0, -2:]
                      - problem._values(down[None])[2][0, -2:]) / (2 * step)
        scale = np.maximum(np.max(np.abs(jac_ineq[-2:]), axis=1), 1e-3)
        assert np.all(np.abs(jac_ineq[-2:, j] - difference) / scale < 1e-6), j


def test_snow_volume_limit_binds_at_the_optimum():
    free = _problem(basis=8, refine=0, starts=1).solve()
    assert free.converged
    free_snow = cross_section.of_ramp(free.design.ramp())["snow_volume"]
    limit = 0.85 * free_snow
    limited = _problem(basis=8, refine=0, starts=1, snow_volume=limit).solve(
        warm=(free.design,))
    assert limited.converged, limited.message
    measured = cross_section.of_ramp(limited.design.ramp())["snow_volume"]
    # The ramp ridden holds the limit (measured by its own quadrature), and reaches it:
    # less snow than the free optimum's costs air, so the optimum uses all it may.
    assert measured <= limit * (1 + 1e-9)
    assert measured == pytest.approx(limit, rel=1e-6)
    assert limited.air_height < free.air_height


@pytest.mark.parametrize("bad", [0.0, -1.0, math.inf, math.nan])
def test_bad_snow_volume_is_an_input_error(bad):
    with pytest.raises(InputError, match="snow_volume"):
        DirectOptions(snow_volume=bad)
