"""The direct optimiser: its inner model against the compiled ride, and the physics of its
optima re-simulated (beats the circle, honours the constraints, gains exactly ΔW/mg)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from halfpipe_cli.design.direct import (
    ArcLengthRide,
    DirectDesign,
    DirectOptions,
    DirectProblem,
    Layout,
    PumpBounds,
)
from halfpipe_cli.design.optimisation import optimise
from halfpipe_cli.errors import InputError, SolverError
from halfpipe_cli.forward.batch import RideProblem
from halfpipe_cli.model.pumping import Pumping

G = 9.81
STAND_UP = {"h1": 0.7, "h2": 1.0, "y1": 0.0, "y2": 3.0}


@pytest.fixture(scope="module")
def default_result():
    """The default preset, direct method, three starts (the circle and two random)."""
    return optimise(starts=3, seed=0)


def test_layout_pack_unpack_round_trip():
    layout = Layout(curvature=7, pump_degree=3)
    assert layout.size == 1 + 7 + 3
    z = layout.pack(1.7, np.arange(7.0), [0.8, 0.9, 1.0])
    ell, c, b = layout.unpack(z)
    assert ell == 1.7 and c.tolist() == list(range(7)) and b.tolist() == [0.8, 0.9, 1.0]
    assert layout.names()[:2] == ["ell", "c0"] and layout.names()[-1] == "b3"
    with pytest.raises(InputError, match=r"expected 7 curvature coefficients, got \(6,\)"):
        layout.pack(1.0, np.ones(6))
    with pytest.raises(InputError, match="basis needs 6 to 40 coefficients, got 5"):
        Layout(curvature=5)


@pytest.mark.parametrize("coefficients", [
    np.ones(8),                                            # a circle of radius 2L/pi
    np.array([0.5, 1.5, 1.2, 0.2, 0.9, 1.6, 1.0, 0.6]),   # a wavy transition
])
def test_inner_model_matches_the_compiled_ride(coefficients):
    """The arc-length model (linear ODE for w = v_T^2) is the exact model: same air height,
    peak load and lip as the native DOP853 in time."""
    pumping = Pumping.named("stand-up", STAND_UP)
    layout = Layout(curvature=len(coefficients))
    model = ArcLengthRide(layout, pumping, 0.7, v0=9.0, g=G, height=4.0)
    c = coefficients / (model.omega @ coefficients)
    unit = model.evaluate(layout.pack(0.25, c))
    ell = 1.0 / unit["lip_y"][0]
    r = model.evaluate(layout.pack(ell, c))
    design = DirectDesign(4.0, ell * 4.0, tuple(c))
    ramp = design.ramp()
    lip = ramp.lip()
    assert lip.y[0] == pytest.approx(4.0, abs=1e-9)
    assert lip.theta[0] == pytest.approx(math.pi / 2, abs=1e-12)
    assert r["lip_x"][0] == pytest.approx(lip.x[0], abs=1e-9)
    summary = RideProblem(ramp, pumping, v0=9.0, mass=70.0, g=G).run()
    assert summary.outcome == "lip"
    assert r["air"][0] == pytest.approx(summary.air_height, rel=1e-7)
    # The load at the quadrature nodes; the located peak lies between them, a little higher.
    assert r["load"].max() == pytest.approx(summary.max_normal_load_g, rel=2e-4)
    assert r["load"].max() <= summary.max_normal_load_g * (1 + 1e-9)


def test_direct_optimum_beats_the_circle_and_honours_the_constraints(default_result):
    result = default_result
    direct = result["direct"]
    exact, base = direct.check.exact, result.baseline.exact
    problem = result.problem
    assert problem.height == 4.0 and problem.max_load == 5.0
    assert exact.reached_lip and base.reached_lip
    # More air than the baseline quarter pipe (R 3.5 m + 0.5 m vert, 1.754 m of air): the
    # same ride solved independently (the arc in polar coordinates about its centre, then
    # free fall up the vert; measured agreement 3e-12 m).
    from tests.forward.test_oracles_more import baseline_air_height, stand_up

    independent = baseline_air_height(3.5, 0.5, stand_up(**STAND_UP), 9.0, G)
    assert base.exit.air_height == pytest.approx(independent, rel=1e-9)
    assert exact.exit.air_height > base.exit.air_height + 0.25
    # The load limit, the lip height and a vertical lip, re-simulated.
    assert exact.max_normal_load_g <= 5.0 * (1 + 1e-9)
    # The limit is what binds: within 0.1 % (the constraints hold at the nodes; where the
    # compiled ride locates a higher peak between them, near the break where κ jumps, the
    # limit inside the optimiser is lowered by that overshoot).
    assert exact.max_normal_load_g > 5.0 * (1 - 1e-3)
    lip = direct.ramp.lip()
    assert lip.y[0] == pytest.approx(4.0, abs=1e-8)
    assert lip.theta[0] == pytest.approx(math.pi / 2, abs=1e-8)
    # Exit straight up: all the exit speed is vertical (h is constant above y = 3 m).
    assert abs(exact.exit.velocity[0]) < 1e-9 * exact.exit.speed
    # The CoM stays inside every centre of curvature with the margin: h kappa <= 0.8.
    u = np.linspace(direct.ramp.u_start, direct.ramp.u_end, 4001)
    points = direct.ramp.evaluate(u)
    h = direct.check.pumping.evaluate(points.y, u)[:, 0]
    assert np.max(h * points.kappa) <= 0.8 + 1e-6
    assert np.all(points.kappa >= -1e-12)              # convex: no bumps
    # The inner model's optimum is what the time integration gives.
    assert direct.objective == pytest.approx(exact.exit.air_height, abs=1e-6)


def test_the_gain_is_the_extra_pumping_work(default_result):
    """Constant h gives every vertical lip of height H the same exit speed (energy), so the
    shape helps only through W = integral of lambda dh: the gain is exactly dW/(mg), and W is
    bounded by the load limit times the rise of h."""
    comparison = default_result.comparison(default_result["direct"])
    mg = 70.0 * G
    assert comparison["air_height_gain"] > 0.25
    assert comparison["air_height_gain"] == pytest.approx(comparison["pumping_work_gain"] / mg,
                                                          abs=1e-6)
    assert abs(comparison["gain_not_from_work"]) < 1e-6
    assert comparison["air_height_from_energy"] == pytest.approx(comparison["air_height"],
                                                                 abs=1e-6)
    bound = 5.0 * mg * 0.3
    assert comparison["work_bound"] == pytest.approx(bound, rel=1e-6)
    assert comparison["pumping_work"] < bound
    # Without pumping every ramp gives the same air: v0^2/2g + h0 - H.
    problem = DirectProblem(Pumping.named("none", {"h_const": 0.8}), v0=9.0, mass=70.0,
                            g=G, height=4.0, options=DirectOptions(starts=1, basis=8))
    for _, z in problem.start_points()[:1]:
        air = problem.model.evaluate(z)["air"][0]
        assert air == pytest.approx(81 / (2 * G) + 0.8 - 4.0, abs=1e-9)


def test_result_json_has_the_issue_keys(default_result):
    data = default_result.to_dict()
    for key in ("method", "converged", "objective", "end_time", "residual", "ramp",
                "exact_check", "paper_check", "parameters", "baseline", "comparison"):
        assert key in data, key
    assert data["method"] == "direct" and data["converged"] is True
    assert len(data["ramp"]["x"]) == len(data["ramp"]["y"]) == 201
    assert data["ramp"]["x"][0] == 0.0 and data["ramp"]["y"][0] == 0.0
    assert data["ramp"]["y"][-1] == pytest.approx(4.0, abs=1e-8)
    assert data["exact_check"]["model"] == "exact"
    assert data["paper_check"]["model"] == "paper"
    assert data["end_time"] == data["exact_check"]["time_to_lip"]
    assert data["residual"] < 1e-7
    assert data["parameters"]["v0"] == 9.0 and data["parameters"]["max_load_g"] == 5.0
    assert data["parameters"]["direct"]["seed"] == 0
    from tests.forward.test_oracles_more import baseline_air_height, stand_up

    independent = baseline_air_height(3.5, 0.5, stand_up(**STAND_UP), 9.0, G)
    assert data["baseline"]["exact_check"]["exit"]["air_height"] == pytest.approx(
        independent, rel=1e-9)
    assert len(data["direct"]["starts"]) == 3


def test_same_seed_same_result():
    pumping = Pumping.named("stand-up", STAND_UP)
    options = DirectOptions(starts=2, basis=8, seed=7)

    def solve():
        return DirectProblem(pumping, v0=9.0, mass=70.0, g=G, height=4.0,
                             options=options).solve()

    first, second = solve(), solve()
    assert first.converged and second.converged
    assert first.z == second.z
    assert [s.z for s in first.starts] == [s.z for s in second.starts]
    other = DirectProblem(pumping, v0=9.0, mass=70.0, g=G, height=4.0,
                          options=DirectOptions(starts=2, basis=8, seed=8)).start_points()
    assert not np.array_equal(other[1][1], DirectProblem(
        pumping, v0=9.0, mass=70.0, g=G, height=4.0, options=options).start_points()[1][1])


def test_width_limit_is_honoured():
    result = optimise(starts=2, basis=8, width=4.0)
    lip = result["direct"].ramp.lip()
    assert lip.x[0] <= 4.0 + 1e-6
    assert result["direct"].check.exact.max_normal_load_g <= 5.0 * (1 + 1e-9)


def test_loss_of_contact_between_nodes_is_polished_away():
    """At 20 g the optimum presses the contact constraint; the compiled ride finds lambda < 0
    between the quadrature nodes, and the start is polished with a larger contact margin
    until the ride stays on the ramp."""
    pumping = Pumping.named("stand-up", STAND_UP)
    problem = DirectProblem(pumping, v0=9.0, mass=70.0, g=G, height=4.0,
                            options=DirectOptions(starts=1, basis=12, max_load=20.0))
    margins = []
    solve_start = problem.solve_start

    def spy(*args, **kwargs):
        margins.append(kwargs.get("contact_margin"))
        return solve_start(*args, **kwargs)

    problem.solve_start = spy
    solution = problem.solve()
    assert solution.converged
    assert len(margins) >= 2 and margins[-1] > 1e-3       # it was polished
    summary = problem.check(solution.design)
    assert summary.outcome == "lip" and not summary.left_ramp
    assert summary.max_normal_load_g <= 20.0 * (1 + 1e-9)
    # Energy: a vertical lip at H = 4 m, h = 0.7 m at the start and constant above y = 3 m,
    # so air = v0^2/2g + h1 - H + W/mg. W = integral of lambda dh with 0 <= dh (h rises
    # 0.3 m) is at most (load limit) mg 0.3 m: no ramp held to 5 g gets more than
    # 0.828 + 1.5 m of air, and the 20 g optimum must use loads beyond that.
    mg, rise = 70.0 * G, 0.3
    without_pumping = 81 / (2 * G) + 0.7 - 4.0
    assert summary.air_height == pytest.approx(without_pumping + summary.pumping_work / mg,
                                               abs=1e-6)
    assert summary.pumping_work <= 20.0 * mg * rise
    assert summary.air_height > without_pumping + 5.0 * rise + 0.45  # measured: +0.58 m


def test_co_optimised_pumping_stays_in_its_bounds():
    bounds = PumpBounds(0.7, 1.0, 0.25)
    options = DirectOptions(starts=1, basis=8, pump=bounds, pump_degree=5)
    pumping = Pumping.named("stand-up", STAND_UP)
    solution = DirectProblem(pumping, v0=9.0, mass=70.0, g=G, height=4.0,
                             options=options).solve()
    assert solution.converged
    law = solution.design.pumping()
    assert law.depends_on_arc_length
    ramp = solution.design.ramp()
    s = np.linspace(0, ramp.length, 2001)
    values = law.evaluate(np.zeros_like(s), s)
    assert values[0, 0] == pytest.approx(0.7, abs=1e-9)          # arrives crouched
    assert np.all(values[:, 0] >= 0.7 - 1e-9) and np.all(values[:, 0] <= 1.0 + 1e-9)
    assert np.max(np.abs(values[:, 5])) <= 0.25 * (1 + 1e-5)
    summary = RideProblem(ramp, law, v0=9.0, mass=70.0, g=G).run()
    assert summary.outcome == "lip" and summary.max_normal_load_g <= 5.0 * (1 + 1e-9)
    assert summary.air_height == pytest.approx(solution.air_height, abs=1e-6)
    # Standing up 0.3 m where the load is 5 g bounds the gain: air <= v0^2/2g + h0 - H + 1.5.
    assert summary.air_height <= 81 / (2 * G) + 0.7 - 4.0 + 5.0 * 0.3 + 1e-9
    assert summary.air_height > 2.0


def test_infeasible_problem_is_a_solver_error():
    """Below 1 g nothing can hold a rider at the bottom of a transition."""
    with pytest.raises(SolverError, match="did not converge") as info:
        optimise(starts=2, basis=8, max_load=0.9)
    assert "load" in str(info.value)


@pytest.mark.parametrize(("options", "match"), [
    ({"max_load": -1.0}, "^max_load: "),
    ({"integrand": "full"}, "^integrand: only for method='euler-lagrange'"),
    ({"seed": -3}, "seed"),
    ({"starts": 0}, "starts"),
    ({"radius_margin": 1.5}, "radius_margin"),  # the API names its keyword
    ({"method": "simplex"}, "method"),
    ({"optimise_pumping": True, "h_min": 1.2, "h_max": 0.8}, "h_min"),
])
def test_bad_options_are_input_errors(options, match):
    with pytest.raises(InputError, match=match) as raised:
        optimise(**options)
    assert "--" not in raised.value.message  # the API names keywords, not flags


def test_summary_says_how_each_paper_ride_ended(default_result):
    """The paper-model row gives the air height at a lip and the outcome otherwise, with
    the energy its eq. 3 gained or lost: a stall is explained, not shown as '-'."""
    table = default_result.table()
    row = next(line for line in table.splitlines() if line.startswith("  paper model: air"))
    checks = [("baseline", default_result.baseline)] + [
        (c.method, c.check) for c in default_result.candidates]
    cells = row.split()[-len(checks):]
    for (name, check), cell in zip(checks, cells):
        ride = check.paper
        if ride.reached_lip:
            assert float(cell) == pytest.approx(ride.exit.air_height, rel=1e-5)
        else:
            assert cell == ride.outcome.value
            assert f"paper model, {name}: {ride.outcome.value}; its eq. 3 changes E - W by " \
                   f"{ride.energy_drift:+.3g}" in table
            # E - W must have changed: the exact model reaches the lip on the same ramp.
            assert check.exact.reached_lip and abs(ride.energy_drift) > 1e-3


def test_optimisers_run_blas_on_one_thread():
    """optimise() and solve_euler_lagrange() limit the BLAS pools to one thread (so the API
    and the CLI agree to the last bit whatever the core count), and restore them after."""
    import scipy.linalg  # noqa: F401 - load SciPy's BLAS as the optimisers do
    from threadpoolctl import threadpool_info

    from halfpipe_cli.design.optimisation import optimise as decorated
    from halfpipe_cli.design.variational import solve_euler_lagrange
    from halfpipe_cli.native.blas import one_blas_thread

    def blas_threads() -> set[int]:
        return {p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas"}

    before = blas_threads()
    assert one_blas_thread(blas_threads)() == {1}
    assert blas_threads() == before
    for function in (decorated, solve_euler_lagrange):
        assert function.__wrapped__.__name__ == function.__name__
