"""The Euler–Lagrange adapter of ``halfpipe optimise``: against a fake solver, the narrow
interface, the re-simulation, a path that is no ramp, a path that does not start at the
start (reported where it is, never moved), and the exit when the solver does not converge;
with the real solver, the paper's candidate reported as converged but not rideable, a ridden
candidate whose checks are the simulate JSON, a candidate that starts upside down, and real
failures (exit 1, nothing written)."""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, field, replace

import numpy as np
import pytest

from halfpipe_cli.config.scenario import load_preset
from halfpipe_cli.design import optimisation
from halfpipe_cli.design.optimisation import optimise
from halfpipe_cli.design.variational import (
    VariationalProblem,
    default_expansion_point,
    solve_euler_lagrange,
)
from halfpipe_cli.errors import InputError, SolverError
from halfpipe_cli.forward.simulation import ride
from halfpipe_cli.model.pumping import Pumping
from halfpipe_cli.model.ramps import QuarterPipe
from halfpipe_cli.report.optimise_plots import plot_optimisation


@dataclass
class FakeSolution:
    converged: bool
    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    theta: np.ndarray
    kappa: np.ndarray
    iterations: int = 7
    max_residual: float = 3e-9
    end_time: float = 0.61
    objective: float = 1234.5
    message: str = "converged (fake)"
    received: dict = field(default_factory=dict)

    def to_dict(self):
        return {"solver": "fake", "converged": self.converged, "iterations": self.iterations,
                "max_residual": self.max_residual, "end_time": self.end_time,
                "objective": self.objective}


def circle_path(height: float, count: int = 60, doubles_back=False,
                offset=(0.0, 0.0)):
    """A quarter circle of radius H from the feet start (0, 0), moved by ``offset``:
    ``t, x, y, theta, kappa``."""
    phi = np.linspace(0.0, math.pi / 2, count)
    x = height * np.sin(phi) + offset[0]
    y = height * (1 - np.cos(phi)) + offset[1]
    kappa = np.full(count, 1.0 / height)
    if doubles_back:
        x[count // 2:] = x[count // 2] - (x[count // 2:] - x[count // 2])
        y[count // 2:] = y[count // 2]
    return phi * 0.4, x, y, phi, kappa


@pytest.fixture
def fake_solver(monkeypatch):
    """Replace the adapter's solver by a fake; return the list of calls it gets and the
    switches of its behaviour."""
    calls: list[dict] = []
    behaviour = {"converged": True, "doubles_back": False, "offset": (0.0, 0.0)}

    def solve(problem, options=None):
        calls.append(problem)
        path = circle_path(problem.height, doubles_back=behaviour["doubles_back"],
                           offset=behaviour["offset"])
        message = "converged (fake)" if behaviour["converged"] else "singular Jacobian (fake)"
        return FakeSolution(behaviour["converged"], *path, message=message)

    monkeypatch.setattr(optimisation, "solve_euler_lagrange", solve)
    calls_and_behaviour = (calls, behaviour)
    return calls_and_behaviour


def test_adapter_calls_the_solver_through_the_narrow_interface(fake_solver):
    calls, _ = fake_solver
    result = optimise(method="euler-lagrange")
    (problem,) = calls
    assert type(problem).__name__ == "VariationalProblem"
    assert problem.height == 4.0 and problem.v0 == 9.0 and problem.mass == 70.0
    assert problem.g == 9.81 and problem.origin == (0.0, 3.5)
    assert isinstance(problem.pumping, Pumping)
    assert problem.integrand == "taylor" and problem.end_time is None
    assert problem.free_end_time is False and problem.expansion_point is None
    assert problem.start_com is None  # the feet start at (0, 0), as every ramp here
    candidate = result["euler-lagrange"]
    assert candidate.objective == 1234.5 and candidate.iterations == 7
    assert candidate.residual == 3e-9 and candidate.end_time == 0.61
    assert candidate.path["x"][0] == 0.0 and candidate.path["y"][0] == 0.0
    assert candidate.rideable and candidate.translation == (0.0, 0.0)


def test_adapter_passes_the_options_through(fake_solver):
    calls, _ = fake_solver
    optimise(method="euler-lagrange", expand_at="0,0,10,0,0,25", end_time=0.5)
    problem = calls[-1]
    assert problem.integrand == "taylor" and problem.end_time == 0.5
    assert problem.expansion_point == (0.0, 0.0, 10.0, 0.0, 0.0, 25.0)
    optimise(method="euler-lagrange", integrand="full", free_end_time=True)
    problem = calls[-1]
    assert problem.integrand == "full" and problem.free_end_time is True


def test_candidate_is_ridden_again_exactly(fake_solver):
    """The fake returns a circle of radius H: re-simulated, it rides like QuarterPipe(H)."""
    result = optimise(method="euler-lagrange")
    check = result["euler-lagrange"].check
    pumping = result.problem.pumping
    reference = ride(QuarterPipe(4.0), pumping, "exact", v0=9.0)
    assert check.exact.reached_lip
    assert check.exact.exit.air_height == pytest.approx(reference.exit.air_height, abs=2e-4)
    assert check.paper is not None and check.paper.model == "paper"
    data = result.to_dict()
    for key in ("method", "converged", "objective", "end_time", "residual", "ramp",
                "exact_check", "paper_check", "parameters", "baseline", "euler_lagrange",
                "translation"):
        assert key in data, key
    assert data["method"] == "euler-lagrange"
    assert data["euler_lagrange"]["solver"] == "fake"
    assert data["parameters"]["euler_lagrange"]["integrand"] == "taylor"
    assert data["parameters"]["direct"] is None
    assert data["ramp"]["lip"]["y"] == pytest.approx(4.0, abs=1e-9)
    json.dumps(data)


def test_both_methods_overlay(fake_solver, tmp_path):
    result = optimise(method="both", starts=1, basis=8)
    assert [c.method for c in result.candidates] == ["euler-lagrange", "direct"]
    data = result.to_dict()
    assert data["method"] == "both" and data["converged"] is True
    assert set(data["candidates"]) == {"euler-lagrange", "direct"}
    assert data["candidates"]["direct"]["comparison"]["air_height_gain"] > 0
    plot_optimisation(result, tmp_path / "both.png")
    result.write_csv(tmp_path / "both.csv")
    assert (tmp_path / "both.png").stat().st_size > 10_000
    names = {line.split(",")[0] for line in (tmp_path / "both.csv").read_text().splitlines()[1:]}
    assert names == {"baseline", "euler-lagrange", "direct"}


def test_non_convergence_is_a_solver_error_with_the_reason(fake_solver):
    _, behaviour = fake_solver
    behaviour["converged"] = False
    with pytest.raises(SolverError, match="did not converge.*singular Jacobian"):
        optimise(method="euler-lagrange")


def test_a_path_that_is_no_ramp_is_reported_not_raised(fake_solver, tmp_path):
    """A converged extremal that cannot be made a ramp is a result whose checks say why
    and where; the figure and the CSV still show its path."""
    _, behaviour = fake_solver
    behaviour["doubles_back"] = True
    result = optimise(method="euler-lagrange")
    candidate = result["euler-lagrange"]
    assert candidate.converged and not candidate.rideable and candidate.ramp is None
    data = result.to_dict()
    assert data["converged"] is True and data["rideable"] is False
    for key, model in (("exact_check", "exact"), ("paper_check", "paper")):
        check = data[key]
        assert check["model"] == model and check["rideable"] is False
        assert check["condition"] == "path-is-a-ramp"
        assert "doubles back" in check["reason"] and "doubles back" in check["message"]
        assert check["where"]["point"] == 30  # the fake turns back at its middle sample
    assert data["ramp"]["definition"] is None and len(data["ramp"]["x"]) == 201
    assert data["comparison"]["air_height_gain"] is None
    assert "cannot be ridden" in data["comparison"]["note"]
    (warning,) = result.warnings()
    assert "converged" in warning and "cannot be ridden" in warning
    assert "WARNING: " + warning in result.table()
    plot_optimisation(result, tmp_path / "el.png")
    result.write_csv(tmp_path / "el.csv")
    assert (tmp_path / "el.png").stat().st_size > 10_000
    rows = [line.split(",")[0] for line in (tmp_path / "el.csv").read_text().splitlines()]
    assert rows.count("euler-lagrange") == 201
    json.dumps(data)


def test_direct_options_are_refused_for_euler_lagrange(fake_solver):
    with pytest.raises(InputError, match="^starts: only for method='direct'"):
        optimise(method="euler-lagrange", starts=3)


@pytest.mark.parametrize("offset", [(0.0, -0.7), (0.3, 0.0), (0.0, 1e-4)])
def test_a_path_that_does_not_start_at_the_start_is_reported_where_it_is(fake_solver,
                                                                          offset):
    """A path whose feet do not start at (0, 0) is not moved there: the ramp reported is
    the solver's path, its lip where the solver put it, and nothing rides it."""
    _, behaviour = fake_solver
    behaviour["offset"] = offset
    result = optimise(method="euler-lagrange")
    candidate = result["euler-lagrange"]
    assert candidate.converged and not candidate.rideable and candidate.ramp is None
    data = result.to_dict()
    assert data["translation"] == [0.0, 0.0]
    lip = data["ramp"]["lip"]
    assert lip["x"] == pytest.approx(4.0 + offset[0], abs=1e-12)
    assert lip["y"] == pytest.approx(4.0 + offset[1], abs=1e-12)
    assert data["ramp"]["x"][0] == pytest.approx(offset[0], abs=1e-15)
    assert data["ramp"]["y"][0] == pytest.approx(offset[1], abs=1e-15)
    for key, model in (("exact_check", "exact"), ("paper_check", "paper")):
        check = data[key]
        assert check["model"] == model and check["rideable"] is False
        assert check["condition"] == "path-starts-at-start"
        assert check["where"]["point"] == 0 and check["where"]["s"] == 0.0
        assert (check["where"]["x"], check["where"]["y"]) == pytest.approx(offset, abs=1e-15)
        assert "does not start at the start" in check["reason"]
    (warning,) = result.warnings()
    assert "does not start at the start" in warning
    assert "upside down" not in warning  # heading +x: only moved


# --- with the real solver (halfpipe_cli.design.variational) ------------------------------------


def _upside_down_feet_height(problem: VariationalProblem) -> float:
    """The other root of p(0) = p_start with a horizontal start: heading -x, N = (0, -1),
    the feet a height h(y) above the CoM: y - h(y) = h(0), by bisection."""
    h0 = float(problem.heights(0.0)[0, 0])
    low, high = h0, h0 + 2.0
    for _ in range(200):
        mid = 0.5 * (low + high)
        if mid - problem.heights(mid)[0, 0] < h0:
            low = mid
        else:
            high = mid
    return 0.5 * (low + high)


def _paper_at_fraction(fraction: float) -> tuple[VariationalProblem, tuple[float, ...]]:
    """The paper preset's Taylor problem expanded at ``fraction`` of the baseline ride's
    time to the lip, and that expansion point."""
    problem = VariationalProblem.from_scenario(load_preset("paper"), integrand="taylor")
    point = tuple(float(v) for v in default_expansion_point(problem, fraction))
    return replace(problem, expansion_point=point), point


def test_real_extremal_that_starts_upside_down_is_reported_as_such(capsys, tmp_path):
    """Expanded at 0.3 of the baseline ride, the paper preset's Taylor extremal meets
    p(0) = p_start and p_y'(0) = 0 at their other root: heading -x, the feet above the CoM.
    The solver says so; optimise reports the path where it is (lip at H, not H minus the
    feet's height) and rides nothing; the CLI warns and exits 0."""
    problem, point = _paper_at_fraction(0.3)
    solution = solve_euler_lagrange(problem)
    start = solution.start
    feet_y = _upside_down_feet_height(problem)
    assert start["at_start"] is False and solution.starts_at_start is False
    assert start["feet"] == pytest.approx([0.0, feet_y], abs=1e-6)
    assert abs(math.cos(start["heading"]) + 1) < 1e-9
    assert "upside down" in start["note"]
    assert solution.to_dict()["start"] == start
    # The CoM is at the start all the same: the condition p(0) = p_start is met.
    assert solution.com[:, 0] == pytest.approx(problem.start_com_point(), abs=1e-6)

    result = optimise(preset="paper", method="euler-lagrange", expand_at=point)
    candidate = result["euler-lagrange"]
    assert candidate.converged and not candidate.rideable
    data = result.to_dict()
    assert data["exact_check"]["condition"] == "path-starts-at-start"
    assert data["ramp"]["definition"] is None
    assert data["ramp"]["y"][0] == pytest.approx(feet_y, abs=1e-6)
    assert data["ramp"]["lip"]["y"] == pytest.approx(problem.height, abs=1e-6)
    assert data["ramp"]["lip"]["x"] == pytest.approx(solution.x[-1], abs=1e-9)

    target = tmp_path / "el.json"
    code, out, _ = _cli(["optimise", "--preset", "paper", "--method", "euler-lagrange",
                         "--expand-at", ",".join(repr(v) for v in point), "--json",
                         str(target)], capsys)
    assert code == 0
    data = json.loads(target.read_text())
    assert data["converged"] is True and data["rideable"] is False
    assert data["euler_lagrange"]["start"]["at_start"] is False
    assert data["exact_check"]["condition"] == "path-starts-at-start"
    assert data["ramp"]["lip"]["y"] == pytest.approx(problem.height, abs=1e-6)
    assert data["translation"] == [0.0, 0.0]
    assert "does not start at the start" in out and "upside down" in out


def test_real_default_extremals_start_at_the_start():
    """At the default expansion point (half the baseline ride) the paper preset's
    extremal starts at the start feet, heading +x."""
    problem, _ = _paper_at_fraction(0.5)
    start = solve_euler_lagrange(problem).start
    assert start["at_start"] is True and start["note"] is None
    assert start["distance"] < 1e-8 and abs(start["heading_error"]) < 1e-8


def _cli(args: list[str], capsys) -> tuple[int, str, str]:
    from halfpipe_cli.cli.commands import main

    with pytest.raises(SystemExit) as info:
        main(args)
    captured = capsys.readouterr()
    return info.value.code, captured.out, captured.err


UNRIDEABLE_KEYS = {"model", "rideable", "condition", "reason", "where", "message", "before"}


def test_real_paper_taylor_fixed_t_is_a_result_that_cannot_be_ridden(tmp_path, capsys):
    """The paper's way (Taylor, fixed T) converges; exact physics cannot ride the
    extremal (h > 1/kappa 0.4 m into it): exit 0, the candidate, why and where."""
    files = {name: tmp_path / f"el.{name}" for name in ("json", "png", "csv")}
    code, out, _ = _cli(["optimise", "--method", "euler-lagrange", "--preset", "paper",
                         "--json", str(files["json"]), "--plot", str(files["png"]),
                         "--csv", str(files["csv"])], capsys)
    assert code == 0
    data = json.loads(files["json"].read_text())
    assert data["method"] == "euler-lagrange" and data["converged"] is True
    assert data["rideable"] is False
    el = data["euler_lagrange"]
    assert el["converged"] is True and el["integrand"] == "taylor"
    assert el["free_end_time"] is False and el["end_time_rule"].startswith("default: 0.95 x")
    names = {status: {c["condition"] for c in el["conditions"][status]}
             for status in ("kept", "implied", "dropped", "added")}
    assert {"p(0) = p_start", "p_y'(0) = 0", "|p'(0)| = v0", "alpha_y(T) = H",
            "alpha_x'(T) = 0"} == names["kept"]
    assert {"p1_x(T) = 0", "p2_y(T) = 0"} <= names["dropped"]
    assert all(abs(c["value"]) < 1e-8 for c in el["conditions"]["kept"])
    exact = data["exact_check"]
    assert set(exact) == UNRIDEABLE_KEYS and exact["model"] == "exact"
    assert exact["rideable"] is False and exact["condition"] == "h-below-radius"
    where = exact["where"]
    assert 0.3 < where["s"] < 0.5 and where["h"] >= where["radius"] > 0
    assert "centre of curvature" in exact["reason"] and "1/kappa" in exact["message"]
    assert exact["before"]["reaches_it"] is True
    paper = data["paper_check"]
    assert paper["model"] == "paper" and (paper.get("rideable") is False or "outcome" in paper)
    assert data["ramp"]["lip"]["y"] == pytest.approx(6.7, abs=1e-6)
    assert data["ramp"]["lip"]["x"] < -40          # the lip 48 m behind the start
    assert data["comparison"]["air_height_gain"] is None
    assert ("WARNING: euler-lagrange: the solver converged, but its candidate cannot be "
            "ridden under exact physics") in out
    assert "not ridden" in out
    assert files["png"].stat().st_size > 10_000
    assert "euler-lagrange" in files["csv"].read_text()


def test_real_default_taylor_candidates(capsys):
    """Default preset: fixed T, h > 1/kappa only at the end of its 109 m, and the exact
    rider stalls long before (reported in ``before``, a warning on stderr with ``--json
    -``); free T is ridden, and its checks are exactly the simulate JSON."""
    from halfpipe_cli.forward.ride import ExactModel, NativeIntegrator

    code, out, err = _cli(["optimise", "--method", "euler-lagrange", "--json", "-"], capsys)
    assert code == 0
    data = json.loads(out)
    exact = data["exact_check"]
    assert exact["rideable"] is False and exact["condition"] == "h-below-radius"
    assert exact["where"]["s"] > 100
    before = exact["before"]
    assert before["reaches_it"] is False and before["outcome"] == "stalled"
    assert 5 < before["s"] < exact["where"]["s"] and before["max_normal_load_g"] > 5
    assert "halfpipe: warning: euler-lagrange: the solver converged" in err
    assert "never gets there" in err

    result = optimise(method="euler-lagrange", free_end_time=True)
    candidate = result["euler-lagrange"]
    assert candidate.rideable and candidate.check.exact.outcome.value == "left-ramp"
    assert result.warnings() == []
    problem = result.problem
    # The candidate's spline restarts at each of its knots: checked by the compiled driver.
    again = ride(candidate.ramp, problem.pumping, ExactModel(), v0=problem.v0,
                 mass=problem.mass, g=problem.g, integrator=NativeIntegrator(),
                 parameters={"source": problem.source,
                             "checked": "the Euler-Lagrange candidate"})
    data = result.to_dict()
    assert data["rideable"] is True and "rideable" not in data["exact_check"]
    assert json.dumps(data["exact_check"]) == json.dumps(again.to_dict())
    conditions = data["euler_lagrange"]["conditions"]
    assert "tau - p1.alpha' - p2.alpha'' = 0 at T" in {c["condition"]
                                                         for c in conditions["kept"]}


def test_real_solver_failures_exit_1_and_write_nothing(tmp_path, capsys):
    """No extremal (the full integrand on the default problem) and a degenerate
    expansion point: the solver's reason, exit 1, no output file."""
    for args, reason in (
            (["--integrand", "full", "--free-end-time"], "none of the extremals"),
            (["--preset", "paper", "--expand-at", "0,0,12.9944,0,0,25.2022"], "degenerate")):
        files = [tmp_path / "el.json", tmp_path / "el.png", tmp_path / "el.csv"]
        code, out, err = _cli(["optimise", "--method", "euler-lagrange", *args, "--json",
                               str(files[0]), "--plot", str(files[1]), "--csv",
                               str(files[2])], capsys)
        assert code == 1, err
        assert reason in err and err.startswith("halfpipe: error:")
        assert out == ""
        assert not any(f.exists() for f in files)


def test_every_pumping_violation_has_an_unrideable_reason():
    """check_path turns each condition pumping_violations can report into a reason."""
    import inspect

    from halfpipe_cli.design import optimisation
    from halfpipe_cli.forward import simulation
    conditions = set(re.findall(r'"(h-[a-z-]+)"', inspect.getsource(simulation)))
    assert {"h-finite", "h-positive", "h-below-radius", "h-continuous", "h-kink-pull"} <= \
        conditions
    assert conditions <= set(optimisation._PUMPING_REASONS)
