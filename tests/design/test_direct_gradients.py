"""The direct method's exact gradients (emitted Jacobians + forward sensitivities) against
central differences of the inner model at random decision vectors, for a given law h(y),
a law depending on the arc length s and an optimised pumping law; and the emitted
Jacobians against SymPy's own derivatives of the arc-length form."""

from __future__ import annotations

import numpy as np
import pytest

from halfpipe_cli.design.direct import DirectOptions, DirectProblem, PumpBounds
from halfpipe_cli.design.direct_gradients import Sensitivities
from halfpipe_cli.model.pumping import Pumping
from halfpipe_cli.native.build import load_model

G = 9.81
STAND_UP = "0.5 + 0.5*(atan(2*(y - 1))/pi + 0.5)"
QUANTITIES = ("x", "y", "h", "h_sigma", "w", "load", "kh", "sigma", "kappa")


def _problem(law: str, pump: PumpBounds | None = None, basis: int = 12,
             break_at: float | tuple[float, ...] | None = None,
             free_breaks: int = 0) -> DirectProblem:
    return DirectProblem(Pumping.from_expression(law, "test law"), v0=9.0, mass=70.0, g=G,
                         height=3.5, options=DirectOptions(max_load=6.5, basis=basis,
                                                           pump=pump, pump_degree=4,
                                                           break_at=break_at,
                                                           free_breaks=free_breaks))


def _random_point(problem: DirectProblem, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    _, z = problem.start_points()[1 + seed % (len(problem.start_points()) - 1)]
    return z * (1 + 0.1 * rng.standard_normal(len(z)))


def _relative_error(exact: np.ndarray, differences: np.ndarray, scale: float) -> float:
    return float(np.max(np.abs(exact - differences)) / max(np.max(np.abs(exact)), scale))


@pytest.mark.parametrize(("law", "pump", "break_at", "free_breaks"), [
    (STAND_UP, None, None, 0),
    (STAND_UP, None, 0.62, 0),
    (STAND_UP, None, (0.2, 0.55, 0.8), 0),
    # Free breaks: their positions are unknowns, which move the nodes in σ.
    (STAND_UP, None, None, 2),
    ("0.9 + 0.1*sin(y) + 0.01*s**2", None, None, 2),
    ("0.9 + 0.1*sin(y) + 0.01*s**2", None, None, 0),
    ("0.9", PumpBounds(0.4, 1.2, 0.25), None, 0),
])
@pytest.mark.parametrize("seed", [0, 1])
def test_sensitivities_match_central_differences(law, pump, break_at, free_breaks, seed):
    problem = _problem(law, pump, basis=24 if break_at or free_breaks else 12,
                       break_at=break_at, free_breaks=free_breaks)
    z = _random_point(problem, seed)
    sens = Sensitivities(problem.model, z)
    ride = problem.model.evaluate(z)
    for key in QUANTITIES:
        np.testing.assert_allclose(sens.values[key], ride[key][0], rtol=1e-12, atol=1e-12)
    for j in range(len(z)):
        step = 1e-6 * max(1.0, abs(z[j]))
        up, down = z.copy(), z.copy()
        up[j] += step
        down[j] -= step
        r_up, r_down = problem.model.evaluate(up), problem.model.evaluate(down)
        for key in QUANTITIES:
            differences = (r_up[key][0] - r_down[key][0]) / (2 * step)
            # A derivative that is zero where the quantity is not (the last coefficients
            # move only the end) is compared on the quantity's own scale.
            scale = 1e-3 * float(np.max(np.abs(ride[key][0])))
            assert _relative_error(sens.tangents[key][j], differences, scale) < 1e-6, \
                (key, problem.layout.names()[j])


@pytest.mark.parametrize("free_breaks", [0, 2])
def test_constraint_jacobians_match_central_differences(free_breaks):
    problem = _problem(STAND_UP, basis=21 if free_breaks else 12, free_breaks=free_breaks)
    z = _random_point(problem, 3)
    jac_f, jac_eq, jac_ineq = problem._jacobian(z)
    for j in range(len(z)):
        step = 1e-6 * max(1.0, abs(z[j]))
        up, down = z.copy(), z.copy()
        up[j] += step
        down[j] -= step
        f_up, eq_up, ineq_up, _ = problem._values(up[None])
        f_down, eq_down, ineq_down, _ = problem._values(down[None])
        for exact, a, b in ((jac_f[j], f_up[0], f_down[0]), (jac_eq[:, j], eq_up[0], eq_down[0]),
                            (jac_ineq[:, j], ineq_up[0], ineq_down[0])):
            assert _relative_error(np.atleast_1d(exact), np.atleast_1d((a - b) / (2 * step)),
                                   1e-3) < 1e-6


def test_emitted_jacobians_are_sympys_derivatives():
    """Each emitted Jacobian entry against sympy.diff of the arc-length expressions."""
    import sympy as sp

    from codegen import arclength

    rng = np.random.default_rng(5)
    for function in arclength.functions():
        point = {p.symbol: float(rng.uniform(0.1, 0.5)) for p in function.inputs}
        params = {p.symbol: (G if p.name == "g" else 0.02) for p in function.params}
        inputs = np.array([[point[p.symbol] for p in function.inputs]])
        values = load_model().function(function.name + "_jacobian")(
            inputs, tuple(params[p.symbol] for p in function.params))[0]
        outputs = function.program.expand()
        expected = [float(sp.diff(out, p.symbol).subs({**point, **params}))
                    for out in outputs for p in function.inputs]
        np.testing.assert_allclose(values, expected, rtol=1e-12, atol=1e-12,
                                   err_msg=function.name)
