"""The figures of ``simulate --plot`` and ``optimise --plot``: each case draws and writes
a file, and what a reader needs is on it (wrapped titles, the h panel, each model's
path in its own panel, "thrown off at s = ...", the load at entry explained, limits that
fit the data). The results do not draw themselves: no import cycle between a result's
module and its figure's."""

from __future__ import annotations

import ast
import re
import shutil

import numpy as np
import pytest

from halfpipe_cli import optimise, simulate
from halfpipe_cli.report.optimise_plots import optimisation_figure, plot_optimisation
from halfpipe_cli.report.plots import TITLE_WIDTH, plot_simulation, simulation_figure, wrap_title
from tests.conftest import ROOT, run_cli

PNG = b"\x89PNG\r\n\x1a\n"


def _texts(fig) -> list[str]:
    return [t.get_text() for ax in fig.axes for t in ax.texts]


def _close(fig) -> None:
    import matplotlib.pyplot as plt

    plt.close(fig)


@pytest.fixture(scope="module")
def both():
    return simulate(model="both")


def test_both_models_each_in_its_own_panel_with_h_and_a_whole_title(both, tmp_path):
    fig = simulation_figure(both)
    titles = [ax.get_title() for ax in fig.axes]
    assert "exact model" in titles and "paper model" in titles
    exact_ax = fig.axes[titles.index("exact model")]
    paper_ax = fig.axes[titles.index("paper model")]
    # Each model's CoM path (a coloured line collection) is in its own panel.
    assert len(exact_ax.collections) >= 1 and len(paper_ax.collections) >= 1
    assert exact_ax.get_xlim() == paper_ax.get_xlim()  # side by side at one scale
    labels = [ax.get_ylabel() for ax in fig.axes]
    assert "CoM height h (m)" in labels
    h_ax = fig.axes[labels.index("CoM height h (m)")]
    curves = {line.get_label(): line for line in h_ax.get_lines()}
    for ride in both.rides:
        assert np.array_equal(curves[ride.model].get_ydata(), ride.trajectory.h)
    title = fig._suptitle.get_text()
    formula = both.rides[0].parameters["pumping"]["h"]
    assert "..." not in title and "\n" in title
    assert formula in " ".join(title.split("\n"))
    assert all(len(line) <= TITLE_WIDTH for line in title.split("\n"))
    assert "air 1.75 m" in _texts(fig)  # the exact model's apex label (1.754 m)
    _close(fig)
    plot_simulation(both, tmp_path / "both.png")
    assert (tmp_path / "both.png").read_bytes()[:8] == PNG


def test_geometry_limits_fit_the_data(both):
    """The ramp (0..3.5 m wide) and the flights fill the panel: little empty margin."""
    fig = simulation_figure(both)
    ax = next(ax for ax in fig.axes if ax.get_title() == "exact model")
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    apex = max(r.exit.position[1] + r.exit.air_height for r in both.rides)
    assert x0 <= 0.0 and x1 >= 3.5 and y0 <= 0.0 and y1 >= apex
    span = max(3.5, apex)
    assert -x0 < 0.1 * span and x1 - 3.5 < 0.1 * span and y1 - apex < 0.25 * span
    _close(fig)


def test_a_thrown_off_ride_is_labelled_where(tmp_path):
    result = simulate(h="0.7 + 0.3*tanh(y - 1.5)")
    ride = result.ride
    assert ride.left_ramp is not None
    fig = simulation_figure(result)
    expected = f"thrown off\nat s = {ride.left_ramp.s:.3g} m"
    assert expected in _texts(fig)
    _close(fig)
    process = run_cli("simulate", "--h", "0.7 + 0.3*tanh(y - 1.5)", "--quiet", "--plot",
                      str(tmp_path / "thrown.png"))
    assert process.returncode == 0, process.stderr.decode()
    assert (tmp_path / "thrown.png").read_bytes()[:8] == PNG


def test_a_stalled_ride_says_so(tmp_path):
    result = simulate(v0=6.0)
    assert result.ride.stalled
    fig = simulation_figure(result)
    assert "stalled" in _texts(fig)
    _close(fig)
    plot_simulation(result, tmp_path / "stalled.svg")
    assert b"<svg" in (tmp_path / "stalled.svg").read_bytes()[:400]


def test_a_long_ramp_description_wraps_instead_of_being_cut(tmp_path):
    deep = tmp_path.joinpath(*(["a-long-folder-name"] * 8))
    deep.mkdir(parents=True)
    survey = deep / "survey.csv"
    shutil.copy(ROOT / "docs" / "examples" / "survey.csv", survey)
    result = simulate(ramp="csv", path=survey, v0=9.0)
    fig = simulation_figure(result)
    title = fig._suptitle.get_text()
    lines = title.split("\n")
    assert len(lines) >= 3 and all(len(line) <= TITLE_WIDTH for line in lines)
    assert str(survey) in "".join(lines)  # whole, across lines (a path has no spaces)
    _close(fig)


def test_wrap_title_keeps_every_word():
    text = "exact model: " + " ".join(f"word{i}" for i in range(60))
    wrapped = wrap_title(text, "second line", width=40)
    assert wrapped.split() == text.split() + ["second", "line"]
    assert all(len(line) <= 40 for line in wrapped.split("\n"))


@pytest.fixture(scope="module")
def design():
    return optimise(starts=1, basis=8, seed=0)


def test_optimise_figure_explains_its_panels(design, tmp_path):
    fig = optimisation_figure(design)
    feet = next(ax for ax in fig.axes if ax.get_ylabel() == "feet position (m)")
    legend = [t.get_text() for t in feet.get_legend().get_texts()]
    assert legend == ["horizontal position x", "height y"]
    assert "alpha" not in feet.get_title()
    geometry = next(ax for ax in fig.axes if ax.get_xlabel() == "x (m)")
    assert "..." not in geometry.get_title() and "\n" in geometry.get_title()
    assert design.problem.pumping.formula().split()[0] in geometry.get_title()
    _close(fig)
    plot_optimisation(design, tmp_path / "design.png")
    assert (tmp_path / "design.png").read_bytes()[:8] == PNG


def test_the_load_at_entry_is_explained_and_is_the_entry_physics(design):
    """Each ramp starts curved (kappa(0) > 0) after flat ground, so the load at t = 0 is
    v0^2 kappa_CoM/g + cos(theta0), with kappa_CoM = kappa/(1 - kappa h) of the CoM
    path (h constant at the start): the figure's note gives that value."""
    fig = optimisation_figure(design)
    load_ax = next(ax for ax in fig.axes if ax.get_ylabel() == "normal load (g)")
    note = " ".join(load_ax.get_title().split())
    assert "jumps from flat ground's 1 g, as the ramp starts curved" in note
    problem = design.problem
    for name, check in [("baseline", design.baseline), ("direct", design["direct"].check)]:
        samples = check.exact.trajectory
        kappa0 = float(check.ramp.evaluate(np.array([check.ramp.u_start])).kappa[0])
        h0 = float(samples.h[0])
        expected = (problem.v0**2 * kappa0 / (1 - kappa0 * h0)) / problem.g + 1.0
        found = re.search(rf"{name} ([\d.]+) g \(kappa\(0\) = ([\d.e-]+) 1/m\)", note)
        assert found, (name, note)
        assert float(found.group(1)) == pytest.approx(expected, abs=0.06)
        assert found.group(2) == f"{kappa0:.2g}"  # baseline: 1/R = 1/3.5 m
    _close(fig)


def _imported(module: str) -> set[str]:
    """Every module an import statement of ``halfpipe_cli.<module>`` names, wherever
    the statement is (functions included)."""
    tree = ast.parse((ROOT / "halfpipe_cli" / f"{module.replace('.', '/')}.py").read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
        elif isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
    return names


@pytest.mark.parametrize("result, figure", [("forward.simulation", "report.plots"),
                                            ("design.optimisation", "report.optimise_plots")])
def test_results_and_figures_do_not_import_each_other(result, figure):
    assert f"halfpipe_cli.{figure}" not in _imported(result)
    assert f"halfpipe_cli.{result}" not in _imported(figure)


def test_the_figure_functions_stay_public():
    import halfpipe_cli

    assert halfpipe_cli.plot_simulation is plot_simulation
    assert halfpipe_cli.plot_optimisation is plot_optimisation
