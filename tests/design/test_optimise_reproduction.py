"""The reproduction page (``make paper``): every row comes from a run, and a method that
fails says so in its row instead of a number."""

from __future__ import annotations

import math
import re

import pytest

from halfpipe_cli.design import optimisation
from halfpipe_cli.errors import SolverError
from halfpipe_cli.report import reproduction
from tests.design.test_optimise_el import FakeSolution, circle_path


def _half_way_feet(height: float = 6.7, v0: float = 12.0, g: float = 9.81) -> str:
    """The paper preset's default expansion point: the feet where the baseline ride (a
    circle of radius H from the start, h = h(0) = 1 + atan(-25)/pi held constant, so the
    CoM swings on an arm H - h with its energy conserved) is at half its time to the lip."""
    from scipy.integrate import quad
    from scipy.optimize import brentq

    arm = height - (1 + math.atan(5 * (0 - 5)) / math.pi)

    def time_to(angle: float) -> float:
        return quad(lambda th: arm / math.sqrt(v0**2 - 2 * g * arm * (1 - math.cos(th))),
                    0.0, angle, epsabs=1e-13)[0]
    half = brentq(lambda angle: time_to(angle) - time_to(math.pi / 2) / 2, 0.0, math.pi / 2)
    return f"a = ({height * math.sin(half):.4g}, {height * (1 - math.cos(half)):.4g}"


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


def test_page_when_the_euler_lagrange_solver_fails(monkeypatch, no_direct, tmp_path):
    """Every Euler–Lagrange row says why it has no result and shows no number; the rest
    of the page is still made from runs."""
    reason = "no extremal (the test's solver)"

    def solve(problem, options=None):
        raise SolverError(reason)

    monkeypatch.setattr(optimisation, "solve_euler_lagrange", solve)
    page = reproduction.build(tmp_path / "reproduction.md", tmp_path / "figures")
    assert (tmp_path / "reproduction.md").read_text() == page
    assert (tmp_path / "figures" / "reproduction-paper.png").stat().st_size > 10_000
    rows = _rows(page)
    for key in ("(b) Euler–Lagrange, Taylor integrand, fixed T (the paper's way)",
                "(c) Euler–Lagrange, Taylor integrand, free T",
                "(d) Euler–Lagrange, full integrand, fixed T"):
        row = rows[key]
        assert reason in row
        cells = [c.strip() for c in row.split("|")[3:-1]]
        assert cells == ["–"] * 4          # no number where there is no result
    # The circle under exact physics: the paper's law throws the rider off.
    assert "leaves the ramp" in rows["(a) circular quarter pipe, R = H"]
    # The page's table of our 28 coefficients is derive()'s, digit for digit.
    from halfpipe_cli import derive
    derived = derive(preset="paper")
    for monomial, coefficient in derived.polynomial:
        assert f"| `{monomial}` | {coefficient:.10g} |" in page
    assert len(derived.polynomial) == 28


def test_page_reports_the_euler_lagrange_rows_when_the_solver_exists(monkeypatch, no_direct,
                                                                     tmp_path):
    def solve(problem, options=None):
        return FakeSolution(True, *circle_path(problem.height))

    monkeypatch.setattr(optimisation, "solve_euler_lagrange", solve)
    page = reproduction.build(tmp_path / "reproduction.md", tmp_path / "figures")
    row = _rows(page)["(b) Euler–Lagrange, Taylor integrand, fixed T (the paper's way)"]
    # The fake returns the circle itself, so the row must say what the circle does.
    circle = _rows(page)["(a) circular quarter pipe, R = H"]
    assert re.sub(r"\d+\.\d+", "#", row.split("|", 2)[2]).startswith(" leaves the ramp")
    assert row.split("|")[2].split(":")[0] == circle.split("|")[2].split(":")[0]
    assert "Our counterpart needs" not in page


def test_page_with_the_real_solver(monkeypatch, tmp_path):
    """The real solver's Taylor rows (the full-integrand and direct rows stubbed: they
    take seconds, and the CLI tests run a real full-integrand failure): the paper's
    candidate reported as converged but not rideable, its conditions, Figure 3."""
    real = reproduction._run

    def run(label, method, **options):
        if method == "direct" or options.get("integrand") == "full":
            return reproduction.Row(label, None, method, "stubbed out by the test")
        return real(label, method, **options)

    monkeypatch.setattr(reproduction, "_run", run)
    page = reproduction.build(tmp_path / "reproduction.md", tmp_path / "figures")
    assert "not in this build" not in page and "not available" not in page
    rows = _rows(page)
    for key in ("(b) Euler–Lagrange, Taylor integrand, fixed T (the paper's way)",
                "(c) Euler–Lagrange, Taylor integrand, free T"):
        cells = [c.strip() for c in rows[key].split("|")[2:-1]]
        assert cells[0].startswith("**cannot be ridden**: the CoM height h = ")
        assert "radius of curvature" in cells[0]
        assert re.search(r" at s = 0\.[345]\d* m \(feet at", cells[0])
        assert cells[1:] == ["–"] * 4      # no number for a ramp nobody can ride
    assert "stubbed out by the test" in rows["(d) Euler–Lagrange, full integrand, fixed T"]
    assert "(f″) Euler–Lagrange, Taylor integrand, fixed T, H = 4 m" in rows
    assert "Not the paper's problem" in page
    # The conditions, the end-time rule and the expansion point, from the solver.
    assert "| `p1_x(T) = 0` | dropped |" in page
    assert "| `alpha_y(T) = H` | kept |" in page
    assert "0.95 x the baseline ride's time to the lip" in page
    assert f"half its time to the lip, {_half_way_feet()}" in page
    assert "**In short:** as the paper ran it (Taylor integrand, fixed T) the method " \
           "converges" in page
    for name in (reproduction.FIGURE3, reproduction.OVERLAY, reproduction.LOW_FIGURE):
        assert (tmp_path / "figures" / name).stat().st_size > 10_000
    assert f"figures/{reproduction.FIGURE3}" in page
