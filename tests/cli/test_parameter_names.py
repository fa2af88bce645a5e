"""Messages name API parameters in Python and flags in the CLI, errors and warnings alike.

Library code writes a parameter as the Python API calls it (``height``, ``ramp_name``,
``contact='bilateral'``) and says which parameters it mentions; the CLI spells them as
their flags (``--height``, ``--ramp-name``, ``--contact bilateral``). Each family below
has a Python test that its message names the parameter and no flag, and a CLI test that
the flag shows.
"""

from __future__ import annotations

import math

import pytest

from halfpipe_cli.errors import InputError, Parameter, SolverError, as_read, spell, spellings
from tests.conftest import run_cli

PREFIX = "halfpipe: error: "


def _refused(make) -> InputError:
    with pytest.raises(InputError) as raised:
        make()
    assert "--" not in raised.value.message, raised.value.message
    return raised.value


def _stderr(*args: str, code: int = 2) -> str:
    done = run_cli(*args)
    err = done.stderr.decode()
    assert done.returncode == code, err
    assert "Traceback" not in err
    return err


# --- the spelling itself ---------------------------------------------------------------


def test_a_keyword_with_a_value_reads_as_the_flag_and_the_value():
    flags = {"contact": "--contact", "origin": "--origin", "height": "--height"}
    assert spell("use contact='bilateral'", ("contact",), flags) == "use --contact bilateral"
    assert spell("give height=H", ("height",), flags) == "give --height H"
    # The keyword form is the mention; the same word in the prose stays a word.
    assert (spell("the line through the torque origin O; give origin=X,Y", ("origin",), flags)
            == "the line through the torque origin O; give --origin X,Y")
    assert (spell("a unilateral contact cannot pull; use contact='bilateral'", ("contact",),
                  flags) == "a unilateral contact cannot pull; use --contact bilateral")


def test_a_stated_value_is_not_a_mention():
    flags = {"h_min": "--h-min", "h_max": "--h-max"}
    text = "h_min = 2 m, h_max = 1 m (give h_min below h_max)"
    assert spell(text, ("h_min", "h_max"), flags) == \
        "h_min = 2 m, h_max = 1 m (give --h-min below --h-max)"


def test_text_reads_with_api_names_unless_a_reader_spells_them():
    text = "lower max_step"
    assert as_read(text, ("max_step",)) == text
    with spellings(lambda names: {n: "--" + n.replace("_", "-") for n in names}):
        assert as_read(text, ("max_step",)) == "lower --max-step"
    assert as_read(text, ("max_step",)) == text


# --- warnings --------------------------------------------------------------------------


def test_a_junction_warning_names_blend_in_python_and_its_flag_in_the_cli():
    """h = 0.9 + 0.05 s changes along the ramp where the flat meets the arc (the curvature
    jumps from 0 to 1/R there), so the CoM path has a corner: a ``junction-corner``
    warning whose hint is the blend."""
    from halfpipe_cli.forward.simulation import simulate

    ride = simulate(flat=1.0, h="0.9 + 0.05*s", model="exact")["exact"]
    corners = [w for w in ride.warnings if w.code == "junction-corner"]
    assert corners and corners[0].s == pytest.approx((1.0, 1.0), abs=1e-12)
    warning = corners[0]
    assert warning.mentions == ("blend",) and "blend=L" in warning.message
    assert warning.text() == warning.message and "--" not in warning.message
    assert warning.to_dict()["mentions"] == ["blend"]
    out = run_cli("simulate", "--flat", "1", "--h", "0.9 + 0.05*s", "--quiet")
    assert out.returncode == 0, out.stderr.decode()
    err = out.stderr.decode()
    assert "smooth the junction with --blend L (a curvature blend L m long)" in err, err
    assert "blend=L" not in err


def test_a_survey_hint_names_units_in_python():
    """A survey 3000 m wide (a 3 m quarter circle in mm read as metres) gets the
    ``survey-units`` hint; the CLI's ``--units cm`` is tested in test_survey_cli."""
    from halfpipe_cli.model.ramps import SplineRamp

    angles = [math.radians(a) for a in range(0, 91, 5)]
    ramp = SplineRamp.from_points([3000 * math.sin(a) for a in angles],
                                  [3000 * (1 - math.cos(a)) for a in angles])
    ramp.units = "m"
    hints = dict(ramp.survey_hints())
    assert "say so with units='cm' or units='mm'" in hints["survey-units"]
    assert "--" not in hints["survey-units"]


def test_the_hint_to_smooth_a_noisy_survey_names_the_smoothing_flag_in_the_cli():
    """docs/examples/survey.csv has 1 cm of noise: the spline through it wiggles (the
    Python side: tests/forward/test_forward_physics.py)."""
    out = run_cli("simulate", "--ramp", "csv", "--path", "docs/examples/survey.csv",
                  "--quiet")
    assert out.returncode == 0, out.stderr.decode()
    err = out.stderr.decode()
    assert "if that is not the ramp, --smoothing S fits one within S m^2" in err, err


def test_the_rider_s_limits_are_named_as_keywords_and_as_flags():
    """Standing up to h = 3 m: h leaves the human range and the load passes 8 g."""
    from halfpipe_cli.forward.simulation import simulate

    ride = simulate(pump="stand-up", pump_params={"h2": 3.0})["exact"]
    warnings = {w.code: w for w in ride.warnings}
    assert "(0.3 to 1.3 m, h_range)" in warnings["rider-h-range"].message
    assert "(8 g, max_load_warning)" in warnings["rider-max-load"].message
    out = run_cli("simulate", "--pump", "stand-up", "--pump-param", "h2=3")
    assert out.returncode == 0, out.stderr.decode()
    table = out.stdout.decode()
    assert "(0.3 to 1.3 m, --h-range)" in table and "(8 g, --max-load-warning)" in table


def test_a_warning_is_read_with_flags_inside_the_cli_only():
    from halfpipe_cli.forward.simulation import RideWarning

    warning = RideWarning("contact-resolved", "the outcome is not reliable, lower max_step",
                          mentions=("max_step",))
    assert warning.text() == warning.message
    with spellings(lambda names: {"max_step": "--max-step"}):
        assert warning.text() == "the outcome is not reliable, lower --max-step"


# --- the pumping law and the ride -----------------------------------------------------


KINK = "0.8 - 0.1*abs(y - 1)"  # h_y drops from +0.1 to -0.1 at y = 1: the ramp must pull


def test_a_kink_that_needs_a_pull_names_contact_and_where_the_values_came_from():
    from halfpipe_cli.forward.simulation import simulate

    error = _refused(lambda: simulate(h=KINK))
    assert error.mentions == ("contact",)
    assert error.message.endswith("or use contact='bilateral' (pumping: h; ramp: preset "
                                  "'default' [ramp])"), error.message
    err = _stderr("simulate", "--h", KINK)
    assert "or use --contact bilateral (pumping: --h; ramp: preset 'default' [ramp])" in err


def test_snow_terms_out_of_range_name_the_parameter():
    from halfpipe_cli.forward.ride import Snow

    for name, value in (("friction", 2.0), ("drag_area", -1.0), ("incline", 90.0)):
        error = _refused(lambda name=name, value=value: Snow(**{name: value}))
        assert error.parameter == name and error.message.startswith(f"{name}: expected")


def test_the_paper_model_s_singular_lever_asks_for_another_origin():
    from halfpipe_cli.forward.ride import SINGULAR_MENTIONS, SINGULAR_REASONS

    for reason, mentions in SINGULAR_MENTIONS.items():
        for name in mentions:
            assert f"{name}=" in SINGULAR_REASONS[reason]
    assert spell(SINGULAR_REASONS[2], ("origin",), {"origin": "--origin"}).endswith(
        "through the torque origin O; choose another --origin X,Y)")


def test_a_missing_origin_is_asked_for_by_its_flag_in_the_cli():
    err = _stderr("simulate", "--ramp", "curve", "--x", "u", "--y", "u", "--u-range", "0,1",
                  "--model", "paper")
    assert "needs a torque origin: give --origin X,Y (the ramp has" in err, err


# --- ramps and surveys ----------------------------------------------------------------


def test_survey_options_are_named_as_parameters(tmp_path):
    from halfpipe_cli.model.ramps import CurveRamp, SplineRamp

    survey = tmp_path / "mm.csv"
    survey.write_text("x_mm,y_mm\n0,0\n1000,10\n2000,40\n3000,90\n")
    error = _refused(lambda: SplineRamp.from_csv(survey, units="cm"))
    assert error.mentions == ("units",)
    assert error.message.startswith(f"units='cm': the header of {survey} says")
    error = _refused(lambda: SplineRamp.from_csv(survey, units="inch"))
    assert error.parameter == "units"
    error = _refused(lambda: SplineRamp.from_csv(survey, ramp_name="jump"))
    assert error.message.startswith("ramp_name='jump': ")
    error = _refused(lambda: SplineRamp.from_csv(tmp_path / "missing.csv"))
    assert error.parameter == "path"
    error = _refused(lambda: CurveRamp("0*u", "0*u", (0.0, 1.0)))
    assert error.message.startswith("x/y: the curve is not regular")
    assert error.mentions == ("x", "y")


def test_a_file_of_several_ramps_asks_for_ramp_name(tmp_path):
    from halfpipe_cli.model.ramps import SplineRamp

    rows = [f"{name},{x},{x * x / 10}" for name in ("baseline", "direct") for x in range(6)]
    ramps = tmp_path / "ramps.csv"
    ramps.write_text("ramp,x,y\n" + "\n".join(rows) + "\n")
    error = _refused(lambda: SplineRamp.from_csv(ramps))
    assert "choose one with ramp_name=NAME, e.g. ramp_name='direct'" in error.message
    err = _stderr("simulate", "--ramp", "csv", "--path", str(ramps), "--v0", "9")
    assert "choose one with --ramp-name NAME, e.g. --ramp-name direct" in err, err


# --- outputs ---------------------------------------------------------------------------


def test_outputs_are_named_as_parameters(tmp_path):
    from halfpipe_cli.report.io import write_json
    from halfpipe_cli.report.plots import plot_format

    assert _refused(lambda: write_json(tmp_path, {})).parameter == "json"
    assert _refused(lambda: plot_format("ride.gif")).parameter == "plot"
    with pytest.raises(InputError) as raised:  # a caller's own label is kept as given
        write_json(tmp_path, {}, what="--json")
    assert raised.value.parameter is None and raised.value.message.startswith("--json: ")
    err = _stderr("simulate", "--plot", "ride.gif")
    assert err.startswith(PREFIX + "--plot: ride.gif: unknown figure format 'gif'"), err


# --- optimise ---------------------------------------------------------------------------


def test_optimise_names_its_keywords_and_the_cli_its_flags(tmp_path):
    from halfpipe_cli.design.optimisation import optimise

    error = _refused(lambda: optimise(integrand="full"))
    assert error.message == "integrand: only for method='euler-lagrange' (or both)"
    assert error.mentions == ("integrand", "method")
    error = _refused(lambda: optimise(optimise_pumping=True, h_min=1.2, h_max=0.8))
    assert error.parameter == "optimise_pumping" and "(give h_min below h_max)" in error.message
    error = _refused(lambda: optimise(expand_at="1,2,3", method="euler-lagrange"))
    assert error.parameter == "expand_at"
    curve = tmp_path / "curve.toml"
    curve.write_text('[ramp]\nkind = "curve"\nx = "u"\ny = "u*u"\nu_range = [0, 1]\n'
                     "[rider]\nv0 = 9.0\n")
    error = _refused(lambda: optimise(scenario=curve))
    assert "give height=H (the scenario has no quarter pipe" in error.message
    assert error.mentions == ("height",)

    err = _stderr("optimise", "--integrand", "full")
    assert err.startswith(PREFIX + "--integrand: only for --method euler-lagrange"), err
    err = _stderr("optimise", "--scenario", str(curve))
    assert "give --height H (the scenario has no quarter pipe" in err, err
    err = _stderr("optimise", "--optimise-pumping", "--h-min", "2", "--h-max", "1")
    assert err.startswith(PREFIX + "--optimise-pumping: h must be allowed to change"), err
    assert "(give --h-min below --h-max)" in err


# --- sweep ------------------------------------------------------------------------------


def test_sweep_names_grid_axes_and_rides_as_parameters(tmp_path):
    from halfpipe_cli.forward.sweep import sweep

    error = _refused(lambda: sweep(grid_axes=["radius=abc"]))
    assert error.message.startswith("grid_axes radius: 'abc' is not a number"), error.message
    error = _refused(lambda: sweep(rides=tmp_path / "missing.csv"))
    assert error.message.startswith("rides: cannot read rides file"), error.message
    error = _refused(lambda: sweep(grid_axes=["v0=8,9"], model="paper",
                                   ride_method="quadrature"))
    assert error.message.startswith("ride_method='quadrature': 2 of the 2 rides")
    assert error.message.endswith("use ride_method='auto' or ride_method='time'")
    err = _stderr("sweep", "--rides", str(tmp_path / "missing.csv"))
    assert err.startswith(PREFIX + "--rides: cannot read rides file"), err


def test_a_parameter_label_is_a_parameter_of_the_error():
    from halfpipe_cli.errors import about

    assert about(Parameter("csv"), "cannot write 'x'").parameter == "csv"
    assert about("[outputs].csv", "cannot write 'x'").message == "[outputs].csv: cannot write 'x'"
    assert isinstance(about("x", "y", SolverError), SolverError)
