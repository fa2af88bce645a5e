"""The Euler–Lagrange adapter of ``halfpipe optimise`` against a fake solver: the narrow
interface, the translation of the path, the re-simulation, and the exits when the solver
is missing or does not converge."""

from __future__ import annotations

import json
import math
import sys
import types
from dataclasses import dataclass, field

import numpy as np
import pytest

from halfpipe_cli import optimisation
from halfpipe_cli.errors import InputError, SolverError
from halfpipe_cli.optimisation import EL_MODULE, EL_UNAVAILABLE, optimise
from halfpipe_cli.pumping import Pumping
from halfpipe_cli.ramps import QuarterPipe
from halfpipe_cli.simulation import ride
from halfpipe_cli.variational import VariationalProblem


@dataclass
class FakeSolution:
    converged: bool
    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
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


def circle_path(height: float, pumping: Pumping, count: int = 60, doubles_back=False):
    """A quarter circle of radius H in the solver's frame (CoM at the origin at t = 0)."""
    h0 = float(pumping.evaluate(0.0, 0.0)[0, 0])
    phi = np.linspace(0.0, math.pi / 2, count)
    x = height * np.sin(phi)
    y = height * (1 - np.cos(phi)) - h0
    if doubles_back:
        x[count // 2:] = x[count // 2] - (x[count // 2:] - x[count // 2])
        y[count // 2:] = y[count // 2]
    return phi * 0.4, x, y


@pytest.fixture
def fake_solver(monkeypatch):
    """Install a fake halfpipe_cli.variational; return the list of calls it gets."""
    calls: list[dict] = []
    behaviour = {"converged": True, "doubles_back": False}

    def solve_euler_lagrange(problem, options=None):
        calls.append(problem)
        t, x, y = circle_path(problem.height, problem.pumping,
                              doubles_back=behaviour["doubles_back"])
        message = "converged (fake)" if behaviour["converged"] else "singular Jacobian (fake)"
        return FakeSolution(behaviour["converged"], t, x, y, message=message)

    module = types.ModuleType(EL_MODULE)
    module.solve_euler_lagrange = solve_euler_lagrange
    module.VariationalProblem = VariationalProblem
    monkeypatch.setitem(sys.modules, EL_MODULE, module)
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
    # The CoM started at the origin; the feet, h0 = 0.7 m below it, are moved to (0, 0).
    assert candidate.translation == (0.0, pytest.approx(0.7))
    assert candidate.path["x"][0] == 0.0 and candidate.path["y"][0] == 0.0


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
    assert data["ramp"]["lip"]["y"] == pytest.approx(4.0 + 0.7 - 0.7, abs=1e-9)
    json.dumps(data)


def test_both_methods_overlay(fake_solver, tmp_path):
    result = optimise(method="both", starts=1, basis=8)
    assert [c.method for c in result.candidates] == ["euler-lagrange", "direct"]
    data = result.to_dict()
    assert data["method"] == "both" and data["converged"] is True
    assert set(data["candidates"]) == {"euler-lagrange", "direct"}
    assert data["candidates"]["direct"]["comparison"]["air_height_gain"] > 0
    result.plot(tmp_path / "both.png")
    result.write_csv(tmp_path / "both.csv")
    assert (tmp_path / "both.png").stat().st_size > 10_000
    names = {line.split(",")[0] for line in (tmp_path / "both.csv").read_text().splitlines()[1:]}
    assert names == {"baseline", "euler-lagrange", "direct"}


def test_non_convergence_is_a_solver_error_with_the_reason(fake_solver):
    _, behaviour = fake_solver
    behaviour["converged"] = False
    with pytest.raises(SolverError, match="did not converge.*singular Jacobian"):
        optimise(method="euler-lagrange")


def test_a_path_that_is_no_ramp_is_a_solver_error(fake_solver):
    _, behaviour = fake_solver
    behaviour["doubles_back"] = True
    with pytest.raises(SolverError, match="cannot be ridden"):
        optimise(method="euler-lagrange")


def test_direct_options_are_refused_for_euler_lagrange(fake_solver):
    with pytest.raises(InputError, match="only for --method direct"):
        optimise(method="euler-lagrange", starts=3)


def test_missing_solver(monkeypatch):
    monkeypatch.setitem(sys.modules, EL_MODULE, None)
    with pytest.raises(SolverError) as info:
        optimisation.load_euler_lagrange()
    assert str(info.value) == EL_UNAVAILABLE
    empty = types.ModuleType(EL_MODULE)
    monkeypatch.setitem(sys.modules, EL_MODULE, empty)
    with pytest.raises(SolverError, match="not available in this build"):
        optimisation.load_euler_lagrange()


def test_cli_exits_1_when_the_solver_is_missing(monkeypatch, tmp_path, capsys):
    from halfpipe_cli.cli import main

    monkeypatch.setitem(sys.modules, EL_MODULE, None)
    target = tmp_path / "el.json"
    with pytest.raises(SystemExit) as info:
        main(["optimise", "--method", "euler-lagrange", "--json", str(target), "--quiet"])
    assert info.value.code == 1
    assert EL_UNAVAILABLE in capsys.readouterr().err
    assert not target.exists()
