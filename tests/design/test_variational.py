"""The paper's variational problem by its Euler-Lagrange equations (docs/variational.md).

What is asserted is mathematics, each with an oracle independent of the code under test:

* every boundary condition at the solution, recomputed from the feet path by a plain
  NumPy transcription of p = α + hN and p' (not the emitted ``var_boundary``);
* the paper's equations (4), (5) themselves along the solution: their residual from a
  fresh SymPy transcription of τ (physics.md §2, §4), with d/dt and d²/dt² taken at 30
  digits along the path's Taylor polynomial built from α … α'''' (test_variational_el);
* the Taylor case against its closed form (matrix exponential), and the first-order form
  against the Euler-Lagrange coefficients it was built from;
* the transversality condition and the constancy of the free-end quantity;
* the reduced system against the emitted original-form ``hp_el_residual``/``hp_el_boundary``;
* impossible problems raise SolverError.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm
from scipy.optimize import fsolve

from halfpipe_cli.design import variational as var
from halfpipe_cli.errors import InputError, SolverError
from halfpipe_cli.model.pumping import Pumping

GENTLE = Pumping.named("paper", {"offset": 0.8, "amplitude": 0.3, "steepness": 1.0,
                                 "y_mid": 3.0})
PAPER = Pumping.named("paper")
#: A regular problem: O off the vertical through the start, h varying along the path.
REGULAR = dict(height=6.7, v0=12.0, origin=(-3.0, -2.0), pumping=GENTLE)
#: The paper preset's geometry (O above the start: a singular start), a lower lip.
SINGULAR = dict(height=4.0, v0=12.0, origin=(0.0, 6.7), pumping=PAPER)


@pytest.fixture(scope="module")
def regular_fixed():
    return var.solve_euler_lagrange(var.VariationalProblem(**REGULAR))


@pytest.fixture(scope="module")
def singular_free():
    return var.solve_euler_lagrange(var.VariationalProblem(**SINGULAR, free_end_time=True))


@pytest.fixture(scope="module")
def taylor_fixed():
    return var.solve_euler_lagrange(var.VariationalProblem(height=6.7, v0=12.0,
                                                       integrand="taylor"))


@pytest.fixture(scope="module")
def taylor_free():
    return var.solve_euler_lagrange(var.VariationalProblem(height=6.7, v0=12.0, integrand="taylor",
                                                       free_end_time=True))


#: A problem that solve_bvp does not solve from its first guess (the mesh grows past its
#: limit) but does by continuation in H from H/2 (found by a search over presets).
RESCUED = dict(height=6.7, v0=15.0, origin=(0.0, 6.7), pumping=GENTLE, integrand="taylor",
               free_end_time=True)


@pytest.fixture(scope="module")
def taylor_free_by_continuation():
    return var.solve_euler_lagrange(var.VariationalProblem(**RESCUED), var.SolverOptions(nodes=11))


def com_numpy(problem, x):
    """p and p' from x = (α, α', α'') by physics.md §1 (NumPy, no generated code)."""
    alpha, velocity, acceleration = x[0:2], x[2:4], x[4:6]
    speed = np.hypot(*velocity)
    tangent = velocity / speed
    normal = np.array([-tangent[1], tangent[0]])
    kappa = (velocity[0] * acceleration[1] - velocity[1] * acceleration[0]) / speed**3
    h, dh = problem.heights(alpha[1])[0, :2]
    h_sigma = dh * velocity[1] / speed
    return alpha + h * normal, velocity + h_sigma * speed * normal - h * kappa * speed * tangent


def start_and_end_jets(result):
    """x = (α, α', α'') at t = 0 and t = T from the result's own state.

    For the full integrand α'' = v²κN is enough: p and p' see α'' only through κ (the
    tangential part would need v', which is 0/0 at a singular start).
    """
    problem = result.problem
    if problem.integrand == "taylor":
        system = var.taylor_system(problem)
        jets = system.alpha_jet(result.state(np.array([0.0, result.end_time])))
        return jets[:6, 0], jets[:6, 1]
    y = result.state(np.array([0.0, result.end_time]))
    theta, v, kappa = y[2], y[3], y[4]
    x = np.vstack([y[0], y[1], v * np.cos(theta), v * np.sin(theta),
                   -v**2 * kappa * np.sin(theta), v**2 * kappa * np.cos(theta)])
    return x[:, 0], x[:, 1]


# --- (a) boundary conditions ----------------------------------------------------------


@pytest.mark.parametrize("name", ["regular_fixed", "singular_free", "taylor_fixed",
                                  "taylor_free", "taylor_free_by_continuation"])
def test_every_kept_boundary_condition_holds(request, name):
    result = request.getfixturevalue(name)
    problem = result.problem
    start, end = start_and_end_jets(result)
    p0, dp0 = com_numpy(problem, start)
    scale = problem.height
    np.testing.assert_allclose(p0, problem.start_com_point(), atol=1e-7 * scale)
    assert abs(dp0[1]) <= 1e-7 * problem.v0
    assert end[1] == pytest.approx(problem.height, abs=1e-8 * scale)
    assert abs(end[2]) <= 1e-7 * problem.v0  # vertical tangent: α_x'(T) = 0
    kept = {c.name: c for c in result.conditions if c.status == "kept"}
    if "|p'(0)| = v0" in kept:
        assert dp0[0] == pytest.approx(problem.v0, rel=1e-7)
    for condition in result.conditions:
        if condition.status in ("kept", "implied") and condition.value is not None:
            size = abs(result.objective) / result.end_time + problem.mass * problem.g
            assert abs(condition.value) <= 1e-5 * size, condition
    assert result.bc_residual <= 1e-6 * max(1.0, problem.mass * problem.g)


def test_what_becomes_of_the_papers_conditions(regular_fixed, singular_free, taylor_fixed):
    def statuses(result):
        return {c.name: c.status for c in result.conditions}

    regular = statuses(regular_fixed)
    assert regular["|p'(0)| = v0"] == "kept"
    assert regular["p2_y(T) = 0"] == "implied"
    assert regular["p1_x(T) = 0"] == "dropped"
    singular = statuses(singular_free)
    assert singular["tau - p1.alpha' - p2.alpha'' = 0 at T"] == "implied"
    assert singular["r(y(0)) = 0"] == "added"
    taylor = statuses(taylor_fixed)
    assert taylor["p1_x(T) = 0"] == "dropped" and taylor["p2_y(T) = 0"] == "dropped"
    scalars = sum(2 if c.name == "p(0) = p_start" else 1 for c in taylor_fixed.conditions
                  if c.status == "kept")
    assert scalars == 6  # the Taylor system has order 6
    # fixed T on the singular start: the start speed must give way (docs §5)
    plan, notes = var._plan_full(var.VariationalProblem(**SINGULAR), var.SolverOptions())
    assert plan.speed_param and not plan.speed_kept and notes == ["speed"]


# --- (d) transversality ---------------------------------------------------------------


@pytest.mark.parametrize("name", ["singular_free", "taylor_free",
                                  "taylor_free_by_continuation"])
def test_free_end_time_meets_transversality_and_the_quantity_is_conserved(request, name):
    result = request.getfixturevalue(name)
    size = result.problem.mass * result.problem.g * result.problem.height
    assert abs(result.free_end[-1]) <= 1e-6 * size
    assert np.ptp(result.free_end) <= 1e-5 * size


def test_free_end_quantity_is_conserved_at_fixed_time_too(regular_fixed):
    """τ is autonomous: Λ − vΛ_v is a first integral of the reduced system."""
    quantity = regular_fixed.free_end
    assert abs(quantity[0]) > 1.0  # not trivially zero here
    assert np.ptp(quantity) <= 1e-7 * abs(quantity).max()


# --- (e) the reduced system against the emitted original-form equations ---------------


def test_reduced_system_satisfies_the_emitted_original_equations(model, rng):
    """At random regular states, α…α'''' of the reduced flow make E_x = E_y = 0."""
    problem = var.VariationalProblem(**REGULAR)
    states = np.vstack([rng.uniform(0.5, 4.0, 12), rng.uniform(0.0, 5.0, 12),
                        rng.uniform(0.1, 1.4, 12), rng.uniform(6.0, 14.0, 12),
                        rng.uniform(0.05, 0.3, 12), rng.uniform(-800.0, 800.0, 12)])
    derivs = var.path_derivatives(problem, states)
    jets = np.column_stack([derivs[k, c] for k in range(5) for c in range(2)])
    heights = problem.heights(states[1])
    residual = model.function("el_residual")(np.column_stack([jets, heights]), problem.params)
    # the size of the terms that cancel: τ_α ~ m g, (τ_α'')'' ~ m v² |R| κ / v² ...
    terms = problem.mass * (problem.g + states[3] ** 2 * states[4]) * 10
    assert np.all(np.abs(residual) <= 1e-8 * terms[:, None])
    # the momenta and the free-end quantity agree with the Ostrogradsky ones
    boundary = model.function("el_boundary")(np.column_stack([jets[:, :8], heights[:, :4]]),
                                             problem.params)
    reduced = var.reduced_quantities(problem, states)
    for k, name in enumerate(["p1_x", "p1_y", "p2_x", "p2_y", "free_end"]):
        np.testing.assert_allclose(boundary[:, k], reduced[name], rtol=1e-8,
                                   atol=1e-8 * np.abs(reduced[name]).max())


def test_the_feet_jet_has_the_reduced_state_s_speed_heading_curvature_and_rate(rng):
    """x = (α, α', α'') from (α, θ, v, κ) and v' inverts the reduced variables' definitions:
    |α'| = v along (cos θ, sin θ), κ = (α' × α'')/v³ and v' = α'·α''/v (the rate of |α'|)."""
    problem = var.VariationalProblem(**REGULAR)
    states = np.vstack([rng.uniform(-2, 4, 9), rng.uniform(0, 6, 9), rng.uniform(-3, 3, 9),
                        rng.uniform(0.5, 14, 9), rng.uniform(-0.5, 0.5, 9), np.zeros(9)])
    rate = rng.uniform(-9, 9, 9)
    x = var._jet_from_reduced(problem, states, rate)
    velocity, acceleration = x[2:4], x[4:6]
    speed = np.hypot(*velocity)
    np.testing.assert_array_equal(x[:2], states[:2])
    np.testing.assert_allclose(speed, states[3], rtol=1e-14)
    np.testing.assert_allclose(velocity / speed, [np.cos(states[2]), np.sin(states[2])],
                               rtol=1e-14, atol=1e-15)
    cross = velocity[0] * acceleration[1] - velocity[1] * acceleration[0]
    np.testing.assert_allclose(cross / speed**3, states[4], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose((velocity * acceleration).sum(axis=0) / speed, rate,
                               rtol=1e-12, atol=1e-12)


def test_reduced_lagrangian_is_the_paper_torque(model, rng):
    problem = var.VariationalProblem(**REGULAR)
    states = np.vstack([rng.uniform(-2, 4, 8), rng.uniform(0, 6, 8), rng.uniform(-1, 1.5, 8),
                        rng.uniform(3, 14, 8), rng.uniform(-0.3, 0.4, 8), np.zeros(8)])
    x = var._jet_from_reduced(problem, states)
    torque = model.function("torque")(
        np.column_stack([x.T, problem.heights(states[1])[:, :2]]), problem.params)[:, 0]
    np.testing.assert_allclose(var.reduced_quantities(problem, states)["Lambda"], torque,
                               rtol=1e-11, atol=1e-9)


def test_el_residual_along_the_solutions(model, regular_fixed, singular_free):
    for result in (regular_fixed, singular_free):
        problem = result.problem
        t = np.linspace(result.start_time, result.end_time, 12)[1:-1]
        derivs = var.path_derivatives(problem, result.state(t))
        jets = np.column_stack([derivs[k, c] for k in range(5) for c in range(2)])
        residual = model.function("el_residual")(
            np.column_stack([jets, problem.heights(jets[:, 1])]), problem.params)
        assert np.abs(residual).max() <= 1e-6 * problem.mass * problem.g


# --- the Legendre condition and the shape of the answer -------------------------------


def test_constant_h_lagrangian_is_linear_in_the_speed(rng):
    """h constant: Λ = −m g R_x + m c θ'(v − h θ'), c = (α − O)·T; so ∂²Λ/∂v² = 0 and the
    Hessian in (v, θ') has det −m²c² < 0: a saddle wherever the system is regular."""
    problem = var.VariationalProblem(height=6.7, v0=12.0, origin=(-3.0, -2.0),
                                   pumping=Pumping.named("none", {"h_const": 0.9}))
    states = np.vstack([rng.uniform(-2, 4, 10), rng.uniform(0, 6, 10),
                        rng.uniform(-1, 1.5, 10), rng.uniform(3, 14, 10),
                        rng.uniform(-0.3, 0.4, 10), np.zeros(10)])
    q = var.reduced_quantities(problem, states)
    lever = (states[0] - problem.origin[0]) * np.cos(states[2]) + (
        states[1] - problem.origin[1]) * np.sin(states[2])
    np.testing.assert_allclose(q["hess_vv"], 0.0, atol=1e-9 * problem.mass)
    np.testing.assert_allclose(q["legendre_det"], -problem.mass**2 * lever**2, rtol=1e-10)


def test_extremals_are_saddles_not_maxima(regular_fixed, singular_free):
    for result in (regular_fixed, singular_free):
        assert result.legendre["fraction_maximum"] == 0.0
        assert result.legendre["fraction_indefinite"] > 0.99


def test_the_regular_extremal_is_ramp_like(regular_fixed):
    shape = regular_fixed.shape
    assert shape["height_monotone"] and shape["theta_monotone"]
    assert shape["end"]["vertical"] and shape["reaches_height"]
    assert shape["kappa_range"][0] > 0


# --- (c) the Taylor integrand: closed form ----------------------------------------------


def test_taylor_solution_is_its_closed_form(taylor_fixed):
    problem = taylor_fixed.problem
    system = var.taylor_system(problem)
    t = np.linspace(0.0, taylor_fixed.end_time, 9)
    y = taylor_fixed.state(t)
    augmented = np.zeros((7, 7))
    augmented[:6, :6], augmented[:6, 6] = system.matrix, system.constant
    closed = np.column_stack([(expm(augmented * ti) @ np.append(y[:, 0], 1.0))[:6]
                              for ti in t])
    scale = np.abs(y).max(axis=1, keepdims=True)
    assert np.abs(closed - y).max() <= 1e-4 * scale.max()
    np.testing.assert_allclose(closed, y, atol=1e-4 * scale.max())


def test_taylor_conditions_solved_through_the_closed_form(taylor_fixed):
    """Newton on the six conditions for Y(0), with Y(T) = expm(T·[[A, c], [0, 0]])[Y(0); 1]:
    the same Y(0) as solve_bvp's."""
    problem = taylor_fixed.problem
    system = var.taylor_system(problem)
    big_t = taylor_fixed.end_time
    augmented = np.zeros((7, 7))
    augmented[:6, :6], augmented[:6, 6] = system.matrix, system.constant
    flow = expm(augmented * big_t)
    start = problem.start_com_point()

    def conditions(y0):
        jets0 = system.jet @ np.append(y0, 1.0)
        jets1 = system.jet @ flow @ np.append(y0, 1.0)
        p, dp = com_numpy(problem, jets0[:6])
        return [p[0] - start[0], p[1] - start[1], dp[1], dp[0] - problem.v0,
                jets1[1] - problem.height, jets1[2]]

    bvp_start = taylor_fixed.state(np.array([0.0]))[:, 0]
    guess = bvp_start * (1 + 1e-3)
    solution, info, ier, message = fsolve(conditions, guess, full_output=True, xtol=1e-13)
    assert ier == 1, message
    np.testing.assert_allclose(solution, bvp_start, rtol=1e-5,
                               atol=1e-6 * np.abs(bvp_start).max())


def test_taylor_first_order_form_solves_the_el_coefficients(rng):
    """α…α'''' from any state Y satisfy Σ A_n α^(n) + b = 0 (hp_taylor_el_coefficients)."""
    problem = var.VariationalProblem(height=6.7, v0=12.0, integrand="taylor")
    system = var.taylor_system(problem)
    y = rng.normal(size=(6, 5)) * 3
    jets = system.alpha_jet(y)                      # α, α', α'', α'''
    fourth = system.jet[6:8] @ np.vstack([system.matrix @ y + system.constant[:, None],
                                          np.zeros((1, 5))])   # d/dt α''' = jet(Y')
    derivs = [jets[0:2], jets[2:4], jets[4:6], jets[6:8], fourth]
    residual = sum(system.coefficients[n] @ derivs[n] for n in range(5)) \
        + system.constant_el[:, None]
    size = sum(np.abs(system.coefficients[n]).max() * np.abs(derivs[n]).max() for n in range(5))
    assert np.abs(residual).max() <= 1e-9 * size


def test_taylor_at_the_start_state_is_degenerate():
    """O above the start: the lever vanishes there, so the expansion about the start
    state (halfpipe derive's default) has no α'' terms and order 4 < 6."""
    from halfpipe_cli.config.scenario import load_preset
    from halfpipe_cli.design.derivation import baseline_expansion_point

    scenario = load_preset("paper")
    point = baseline_expansion_point(scenario, PAPER)
    problem = var.VariationalProblem(height=6.7, v0=12.0, integrand="taylor",
                                   expansion_point=point)
    with pytest.raises(SolverError, match="degenerate"):
        var.solve_euler_lagrange(problem)


# --- (f) impossible problems ------------------------------------------------------------


def test_paper_preset_full_integrand_has_no_extremal_to_the_lip():
    problem = var.VariationalProblem(height=6.7, v0=12.0)
    with pytest.raises(SolverError, match="first vertical tangent is at most"):
        var.solve_euler_lagrange(problem)


def test_free_end_time_off_the_singular_start_is_impossible():
    """Transversality makes Λ's energy vanish: m v² G + m g R_x = 0, i.e.
    v² = −g R_x / G. Here R_x > 0 and G > 0 along every candidate: no real speed."""
    problem = var.VariationalProblem(**REGULAR, free_end_time=True)
    with pytest.raises(SolverError, match="did not converge"):
        var.solve_euler_lagrange(problem, var.SolverOptions(continuation_steps=2))


def test_continuation_in_h_solves_what_the_direct_solve_does_not(
        taylor_free_by_continuation):
    problem = var.VariationalProblem(**RESCUED)
    with pytest.raises(SolverError, match="maximum number of mesh nodes"):
        var.solve_euler_lagrange(problem, var.SolverOptions(nodes=11, continuation=False))
    result = taylor_free_by_continuation
    log = result.to_dict()["details"]["continuation"]
    assert log[0].startswith("direct solve failed") and log[-1] == "H = 6.7: converged"
    heights = [float(line.split()[2].rstrip(":")) for line in log[1:]]
    assert heights[0] == pytest.approx(0.5 * 6.7 + 0.5 * 6.7 / 8, abs=1e-3)  # "H = 3.769"
    assert np.all(np.diff(heights) > 0)
    assert result.converged and result.problem.height == 6.7


def test_non_convergence_reports_the_solvers_reason():
    problem = var.VariationalProblem(**REGULAR)
    with pytest.raises(SolverError, match="maximum number of mesh nodes"):
        var.solve_euler_lagrange(problem, var.SolverOptions(max_nodes=20, nodes=11,
                                                        continuation=False))


# --- the default end time, layout, API --------------------------------------------------


def test_baseline_time_agrees_with_the_equation_of_motion():
    """(1 − hκ)σ'' = −g sin θ on the circle, integrated to the lip."""
    problem = var.VariationalProblem(height=6.7, v0=12.0)
    ride = var.baseline_ride(problem)
    radius, h = ride.radius, ride.h

    def rhs(_t, z):
        sigma, rate = z
        return [rate, -problem.g * math.sin(sigma / radius) / (1 - h / radius)]

    def lip(_t, z):
        return z[0] - 0.5 * math.pi * radius

    lip.terminal = True
    feet_speed = problem.v0 / (1 - h / radius)
    sol = solve_ivp(rhs, (0, 5), [0.0, feet_speed], events=lip, rtol=1e-12, atol=1e-12)
    assert ride.time_to_lip == pytest.approx(sol.t_events[0][0], rel=1e-9)


def test_the_baseline_circle_is_the_pendulum_s_energy_book(rng):
    """On the circle the CoM moves on radius R − h about the centre, at height
    c_y − (R − h) cos θ: ½u² + g p_y is kept, so u² = v0² − 2g(R − h)(1 − cos θ); the feet
    (radius R) move R/(R − h) times as fast, θ' = u/(R − h), and the feet acceleration
    is σ'' T + σ'²/R N with σ'' = R θ'' = R dθ'/dθ θ'."""
    for _ in range(10):
        g, radius, h = rng.uniform(1.6, 25.0), rng.uniform(2.0, 8.0), rng.uniform(0.4, 1.2)
        arm, centre = radius - h, (rng.uniform(-1, 1), rng.uniform(2, 8))
        v0 = math.sqrt(2 * g * arm) * rng.uniform(1.05, 2.0)  # reaches the lip
        theta = rng.uniform(0.0, 0.5 * math.pi, 7)
        at = var.circle_ride(theta, g, radius, h, v0, centre)
        u = np.sqrt(v0**2 - 2 * g * arm * (1 - np.cos(theta)))
        np.testing.assert_allclose(at["com_speed"], u, rtol=1e-13)
        np.testing.assert_allclose(at["theta_rate"], u / arm, rtol=1e-13)
        np.testing.assert_allclose(at["feet_speed"], u * radius / arm, rtol=1e-13)
        np.testing.assert_allclose(at["feet_x"], centre[0] + radius * np.sin(theta), rtol=1e-14)
        np.testing.assert_allclose(at["feet_y"], centre[1] - radius * np.cos(theta), rtol=1e-14)
        tangent = np.array([np.cos(theta), np.sin(theta)])
        normal = np.array([-tangent[1], tangent[0]])
        np.testing.assert_allclose([at["feet_vx"], at["feet_vy"]], at["feet_speed"] * tangent,
                                   rtol=1e-13, atol=1e-13)
        step = 1e-6  # dθ'/dθ by central differences
        slope = (var.circle_ride(theta + step, g, radius, h, v0)["theta_rate"]
                 - var.circle_ride(theta - step, g, radius, h, v0)["theta_rate"]) / (2 * step)
        np.testing.assert_allclose(at["theta_accel"], slope * at["theta_rate"], rtol=1e-6,
                                   atol=1e-8)
        np.testing.assert_allclose(at["theta_accel"], -g * np.sin(theta) / arm, rtol=1e-13,
                                   atol=1e-14)
        accel = radius * at["theta_accel"] * tangent + at["feet_speed"]**2 / radius * normal
        np.testing.assert_allclose([at["feet_ax"], at["feet_ay"]], accel, rtol=1e-12, atol=1e-12)
        least = var.circle_ride(0.5 * math.pi, g, radius, h, v0)["least_speed"]
        assert least[0] == pytest.approx(math.sqrt(2 * g * arm), rel=1e-14)
        assert var.circle_ride(0.5 * math.pi, g, radius, h, least[0])["com_speed"][0] < 1e-6


def test_derive_s_default_point_is_the_start_of_the_baseline_ride():
    """Feet at (0, 0) heading +x at v0/(1 − h/R) (the CoM, at h on the normal, moves at
    v0), accelerating only centripetally, v_feet²/R straight up."""
    from halfpipe_cli.config.scenario import load_preset
    from halfpipe_cli.design.derivation import baseline_expansion_point

    scenario = load_preset("paper")
    radius, v0 = scenario.get("ramp", "radius"), scenario.get("rider", "v0")
    h = float(PAPER.height_derivatives(0.0)[0])
    feet_speed = v0 / (1 - h / radius)
    expected = (0.0, 0.0, feet_speed, 0.0, 0.0, feet_speed**2 / radius)
    assert baseline_expansion_point(scenario, PAPER) == pytest.approx(expected, rel=1e-14)


def test_default_end_time_is_the_stated_fraction(regular_fixed):
    ride = var.baseline_ride(regular_fixed.problem)
    assert regular_fixed.end_time == pytest.approx(0.95 * ride.time_to_lip, rel=1e-14)
    assert "0.95" in regular_fixed.end_time_rule


def test_state_layout_round_trip():
    y = var.pack_state(alpha_x=[0.0, 1.0], alpha_y=[0.0, 2.0], theta=0.5, v=[10, 11],
                     kappa=0.1, mu=[1.0, 2.0])
    assert y.shape == (6, 2)
    back = var.unpack_state(y)
    assert list(back) == list(var.STATE_NAMES)
    np.testing.assert_array_equal(back["v"], [10, 11])
    with pytest.raises(InputError, match="missing alpha_y, theta, v, kappa, mu"):
        var.pack_state(alpha_x=1.0)


def test_result_is_json(regular_fixed, taylor_free):
    for result in (regular_fixed, taylor_free):
        data = json.loads(json.dumps(result.to_dict()))
        assert data["method"] == "euler-lagrange" and data["converged"] is True
        assert len(data["path"]["x"]) == len(data["path"]["t"])
        assert set(data["conditions"]) == {"kept", "implied", "dropped", "added"}


def test_problem_validation():
    with pytest.raises(InputError, match=r"height.*expected a finite number > 0, got -1"):
        var.VariationalProblem(height=-1.0, v0=12.0)
    with pytest.raises(InputError, match="fixed end time or a free end time, not both"):
        var.VariationalProblem(height=6.7, v0=12.0, end_time=1.0, free_end_time=True)
    with pytest.raises(InputError, match="expansion point applies to the Taylor integrand"):
        var.VariationalProblem(height=6.7, v0=12.0, expansion_point=(0,) * 6)


# --- (b) the paper's equations (4), (5) from an independent SymPy transcription -------


def paper_tau_gradient(offset, amplitude, steepness, y_mid):
    """∂τ/∂x1..x6 of τ(α, α', α'') transcribed afresh from physics.md §2 and §4, for the
    arctan pumping law, as mpmath functions of (x1..x6, m, g, O_x, O_y)."""
    import sympy as sp

    x = sp.symbols("x1:7", real=True)
    m, g, ox, oy = sp.symbols("m g O_x O_y", real=True)
    px_, py_, vx, vy, ax, ay = x
    h = offset + amplitude * sp.atan(steepness * (py_ - y_mid)) / sp.pi
    speed = sp.sqrt(vx**2 + vy**2)
    tx, ty = vx / speed, vy / speed
    nx, ny = -ty, tx
    kappa = (vx * ay - vy * ax) / speed**3
    h_sigma = sp.diff(h, py_) * vy / speed
    com_vx = vx + h_sigma * speed * nx - h * kappa * speed * tx
    com_vy = vy + h_sigma * speed * ny - h * kappa * speed * ty
    rx, ry = px_ + h * nx - ox, py_ + h * ny - oy
    com_speed = sp.sqrt(com_vx**2 + com_vy**2)
    kappa_p = kappa / (1 - h * kappa - h_sigma**2 / 2)
    # F_c = m |p'|² κ_p N_p with N_p = M p'/|p'|; τ = (MR, F_g + F_c), MR = (−R_y, R_x)
    fcx, fcy = -m * com_speed * kappa_p * com_vy, m * com_speed * kappa_p * com_vx
    tau = rx * (-m * g) + (-ry * fcx + rx * fcy)
    return sp.lambdify(x + (m, g, ox, oy), [sp.diff(tau, xi) for xi in x], "mpmath")


def test_the_papers_equations_4_and_5_hold_along_the_solutions(regular_fixed, singular_free):
    """E_q = τ_q − d/dt τ_q' + d²/dt² τ_q'' = 0, the time derivatives taken at 30 digits
    along the path's Taylor polynomial through α … α'''' (exact for these orders)."""
    import mpmath

    for result, (offset, amplitude, steepness, y_mid) in (
            (regular_fixed, (0.8, 0.3, 1.0, 3.0)), (singular_free, (1.0, 1.0, 5.0, 5.0))):
        problem = result.problem
        assert dict(problem.pumping.parameters) == dict(
            offset=offset, amplitude=amplitude, steepness=steepness, y_mid=y_mid)
        gradient = paper_tau_gradient(*(mpmath.mpf(v) for v in (offset, amplitude,
                                                                 steepness, y_mid)))
        t = np.linspace(result.start_time, result.end_time, 7)[1:-1]
        derivs = var.path_derivatives(problem, result.state(t))
        params = [mpmath.mpf(float(v)) for v in problem.params]
        scale = problem.mass * problem.g
        with mpmath.workdps(30):
            for i in range(len(t)):
                jets = [[mpmath.mpf(float(derivs[k, c, i])) for c in range(2)]
                        for k in range(5)]
                for q in range(2):
                    residual = el_residual(gradient, params, jets, q)
                    assert abs(float(residual)) <= 1e-6 * scale, (result.problem, t[i], q)


def el_residual(gradient, params, jets, q):
    """τ_q − d/ds τ_q' + d²/ds² τ_q'' along the quartic through the jets α ... α''''."""
    import mpmath

    def alpha(s, order, c):  # d^order/ds^order of the quartic
        return sum(jets[k][c] * s ** (k - order) / mpmath.factorial(k - order)
                   for k in range(order, 5))

    def partial(index, s):
        x = [alpha(s, 0, 0), alpha(s, 0, 1), alpha(s, 1, 0), alpha(s, 1, 1), alpha(s, 2, 0),
             alpha(s, 2, 1)]
        return gradient(*x, *params)[index]

    return (partial(q, 0) - mpmath.diff(lambda s: partial(q + 2, s), 0)
            + mpmath.diff(lambda s: partial(q + 4, s), 0, 2))
