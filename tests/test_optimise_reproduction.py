"""The reproduction page (``make paper``): every row comes from a run, and a method that is
missing or fails says so in its row instead of a number."""

from __future__ import annotations

import re
import sys
import types

import pytest

from halfpipe_cli import reproduction
from halfpipe_cli.optimisation import EL_MODULE, EL_UNAVAILABLE
from halfpipe_cli.variational import VariationalProblem
from tests.test_optimise_el import FakeSolution, circle_path


def _rows(page: str) -> dict[str, str]:
    return {line.split("|")[1].strip(): line for line in page.splitlines()
            if line.startswith("| (")}


@pytest.fixture
def no_direct(monkeypatch):
    """Run the Euler-Lagrange rows for real; replace the (slow) direct rows by a failure."""
    real = reproduction._run

    def run(label, method, **options):
        if method == "direct":
            return reproduction.Row(label, None, method, "stubbed out by the test")
        return real(label, method, **options)

    monkeypatch.setattr(reproduction, "_run", run)


def test_page_without_the_euler_lagrange_solver(monkeypatch, no_direct, tmp_path):
    monkeypatch.setitem(sys.modules, EL_MODULE, None)
    page = reproduction.build(tmp_path / "reproduction.md", tmp_path / "figures")
    assert (tmp_path / "reproduction.md").read_text() == page
    assert (tmp_path / "figures" / "reproduction-paper.png").stat().st_size > 10_000
    rows = _rows(page)
    for key in ("(b) Euler–Lagrange, Taylor integrand, fixed T (the paper's way)",
                "(c) Euler–Lagrange, Taylor integrand, free T",
                "(d) Euler–Lagrange, full integrand, fixed T"):
        row = rows[key]
        assert EL_UNAVAILABLE in row
        cells = [c.strip() for c in row.split("|")[3:-1]]
        assert cells == ["–"] * 4          # no number where there is no result
    # The circle under exact physics: the paper's law throws the rider off.
    assert "leaves the ramp" in rows["(a) circular quarter pipe, R = H"]
    assert ".686" in page and "x6^2" in page
    assert "not in this build" in page
    assert "reports no number for it" in page


def test_page_reports_the_euler_lagrange_rows_when_the_solver_exists(monkeypatch, no_direct,
                                                                     tmp_path):
    def solve(problem, options=None):
        t, x, y = circle_path(problem.height, problem.pumping)
        return FakeSolution(True, t, x, y)

    module = types.ModuleType(EL_MODULE)
    module.solve_euler_lagrange = solve
    module.VariationalProblem = VariationalProblem
    monkeypatch.setitem(sys.modules, EL_MODULE, module)
    page = reproduction.build(tmp_path / "reproduction.md", tmp_path / "figures")
    row = _rows(page)["(b) Euler–Lagrange, Taylor integrand, fixed T (the paper's way)"]
    # The fake returns the circle itself, so the row must say what the circle does.
    circle = _rows(page)["(a) circular quarter pipe, R = H"]
    assert re.sub(r"\d+\.\d+", "#", row.split("|", 2)[2]).startswith(" leaves the ramp")
    assert row.split("|")[2].split(":")[0] == circle.split("|")[2].split(":")[0]
    assert "Our counterpart needs" not in page
