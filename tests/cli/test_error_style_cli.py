"""Errors through the CLI and the API: one style, parameters named once, places as data.

* click's usage errors and halfpipe's own read alike: ``halfpipe: error: FLAG: what``,
  exit 2, no traceback and no click banner;
* library code names the parameter (``vert``, ``v0``), never a flag; the CLI names the
  flag when the value came from the command line, and the parameter otherwise;
* a name is never doubled (``radius: radius: …``);
* a ride that stops carries where (t, s, feet x, y) as data, the same place its message
  states.
"""

from __future__ import annotations

import math
import re

import pytest

from halfpipe_cli.errors import InputError, SolverError
from tests.conftest import run_cli

PREFIX = "halfpipe: error: "

USAGE = [
    # (arguments, the start of the message after the prefix)
    (("simulate", "--radius", "-1"), "--radius: expected a finite number > 0"),
    (("simulate", "--pump", "sideways"), "--pump: 'sideways' is not one of"),
    (("simulate", "--bogus"), "no such option '--bogus'"),
    (("simulate", "--vert", "1e-9"), "--vert: 1e-09 m is too short"),
    (("simulate", "--blend", "5"), "--blend: 5 m is too long"),
    (("simulate", "--h-range", "2,1"), "--h-range: expected MIN,MAX"),
    (("sweep", "--grid", "radius=-1:1:3"), "--grid radius: expected a finite number > 0"),
    (("sweep", "--grid", "radius=abc"), "--grid radius: 'abc' is not a number"),
    (("optimise", "--height", "-1"), "--height: expected a finite number > 0"),
]


@pytest.mark.parametrize(("args", "start"), USAGE, ids=[" ".join(a) for a, _ in USAGE])
def test_usage_errors_read_alike_and_name_the_flag_once(args, start):
    result = run_cli(*args)
    err = result.stderr.decode()
    assert result.returncode == 2, err
    assert err.startswith(PREFIX + start), err
    assert "Usage:" not in err and "Error:" not in err and "Traceback" not in err
    first = err.splitlines()[0]
    assert not re.search(r"(?:^|\s)(--?[\w-]+|\w+): \1:", first), first  # doubled name
    assert result.stdout == b""


def test_a_value_from_the_scenario_is_named_by_its_key_not_by_a_flag(tmp_path):
    scenario = tmp_path / "short.toml"
    scenario.write_text('[ramp]\nkind = "quarter-pipe"\nradius = 3.5\nvert = 1e-9\n'
                        '[rider]\nv0 = 9.0\n')
    result = run_cli("simulate", "--scenario", str(scenario))
    err = result.stderr.decode()
    assert result.returncode == 2
    assert err.startswith(PREFIX + "vert: 1e-09 m is too short"), err
    assert "--vert" not in err


def test_library_errors_name_the_parameter_not_a_flag():
    from halfpipe_cli.design.direct import DirectOptions
    from halfpipe_cli.forward.simulation import ride
    from halfpipe_cli.model.pumping import Pumping
    from halfpipe_cli.model.ramps import QuarterPipe

    cases = [
        (lambda: QuarterPipe(3.5, vert=1e-9), "vert"),
        (lambda: QuarterPipe(-3.5), "radius"),
        (lambda: QuarterPipe(3.5, flat=1.0, blend=5.0), "blend"),
        (lambda: ride(QuarterPipe(3.5), Pumping.named("none"), v0=-1.0), "v0"),
        (lambda: ride(QuarterPipe(3.5), Pumping.named("none"), v0=9.0, t_max=0.0), "t_max"),
        (lambda: DirectOptions(max_load=-1.0), "max_load"),
        (lambda: DirectOptions(basis=3), "basis"),
    ]
    for make, parameter in cases:
        with pytest.raises(InputError) as raised:
            make()
        error = raised.value
        assert error.parameter == parameter and error.code == "input"
        assert error.message == f"{parameter}: {error.detail}"
        assert "--" not in error.message, error.message


def test_a_ride_that_stops_says_where_as_data():
    """The paper model's rho_p reaches 0 on this ride; the error's place is the one its
    message gives, for both integrators."""
    from halfpipe_cli.forward.simulation import simulate

    for integrator in ("scipy", "native"):
        with pytest.raises(SolverError) as raised:
            simulate(model="paper", h="0.5 + 0.4*tanh(5*(s-1))", contact="bilateral",
                     integrator=integrator)
        error = raised.value
        assert error.place is not None and error.code == "solver"
        assert error.place.describe() in error.message
        # The place is on the default ramp (a circle of radius 3.5 m from (0, 0)) ...
        place, radius = error.place, 3.5
        assert place.x == pytest.approx(radius * math.sin(place.s / radius), abs=1e-12)
        assert place.y == pytest.approx(radius * (1 - math.cos(place.s / radius)), abs=1e-12)
        # ... where 1 - h*kappa - h_sigma^2/2 has fallen to (about) zero.
        h = 0.5 + 0.4 * math.tanh(5 * (place.s - 1))
        h_sigma = 2 / math.cosh(5 * (place.s - 1)) ** 2
        assert abs(1 - h / radius - h_sigma**2 / 2) < 1e-3
        assert error.to_dict()["place"] == {"t": error.place.t, "s": error.place.s,
                                            "x": error.place.x, "y": error.place.y}


def test_a_ride_fault_exits_1_in_the_same_style():
    result = run_cli("simulate", "--model", "paper", "--h", "0.5 + 0.4*tanh(5*(s-1))",
                     "--contact", "bilateral")
    assert result.returncode == 1
    assert result.stderr.decode().startswith(PREFIX + "the paper model became singular")


@pytest.mark.parametrize(("formula", "column"), [("0.5+", 5), ("  0.5 *  ", 8),
                                                 ("y +* 2", 4)])
def test_a_syntax_error_names_the_column_where_the_formula_breaks(formula, column):
    """A formula that ends too early is pointed at just past its last character (where
    the missing term goes), counted in the text as typed."""
    result = run_cli("simulate", "--h", formula)
    assert result.returncode == 2
    err = result.stderr.decode()
    assert err.startswith(PREFIX + "--h: syntax error"), err
    assert err.rstrip().endswith(f"at column {column}"), err


def test_a_refusal_names_parameters_in_the_api_and_flags_in_the_cli(tmp_path):
    from halfpipe_cli.config.resolve import resolve_ride

    with pytest.raises(InputError) as raised:
        resolve_ride(h="0.9", pump="none")
    assert raised.value.message == "give either h or pump, not both"
    assert raised.value.mentions == ("h", "pump")
    result = run_cli("simulate", "--h", "0.9", "--pump", "none")
    assert result.returncode == 2
    assert result.stderr.decode().startswith(PREFIX + "give either --h or --pump, not both")

    scenario = tmp_path / "still.toml"
    scenario.write_text("[ramp]\nradius = 4.0\n")
    with pytest.raises(InputError, match="give v0$"):
        resolve_ride(scenario=scenario)
    err = run_cli("simulate", "--scenario", str(scenario)).stderr.decode()
    assert err.startswith(PREFIX + "the CoM speed at the start is needed: give --v0"), err


def test_a_parameter_at_fault_is_named_in_the_api_and_by_its_flag_in_the_cli():
    from halfpipe_cli.config.resolve import resolve_ride
    from halfpipe_cli.model.ramps import QuarterPipe, write_points_csv

    with pytest.raises(InputError) as raised:
        write_points_csv("unused.csv", QuarterPipe(3.5), -1.0)
    assert raised.value.parameter == "spacing"
    assert raised.value.message.startswith("spacing: expected a positive length")
    with pytest.raises(InputError) as raised:
        resolve_ride(method="RK45", integrator="native")
    assert raised.value.parameter == "method"
    assert raised.value.message.startswith("method: the native integrator is DOP853 only")
    err = run_cli("simulate", "--method", "RK45", "--integrator", "native").stderr.decode()
    assert err.startswith(PREFIX + "--method: the native integrator is DOP853 only"), err


def test_only_a_whole_mentioned_name_becomes_a_flag():
    error = InputError("give h, not h1, pumping.h or h=0.5", mentions=("h",))
    assert error.renamed(None, {"h": "--h"}) == "give --h, not h1, pumping.h or h=0.5"
    assert error.renamed(None, {}) == error.message
    assert InputError("x", parameter="v0").renamed("--v0", {}) == "--v0: x"
    assert InputError("x", parameter="v0").renamed(None, {}) == "v0: x"


def test_a_pumping_parameter_is_named_as_the_api_names_it_and_as_pump_param_in_the_cli():
    from halfpipe_cli.config.resolve import resolve_ride

    with pytest.raises(InputError) as raised:
        resolve_ride(pump="stand-up", pump_params={"h1": -1.0})
    assert raised.value.parameter == "h1" and raised.value.message.startswith("h1: expected")
    err = run_cli("simulate", "--pump", "stand-up", "--pump-param", "h1=-1").stderr.decode()
    assert err.startswith(PREFIX + "--pump-param h1: expected"), err


def test_a_bad_formula_names_h_in_the_api_and_a_scenario_key_by_its_key():
    from halfpipe_cli.config.expr import parse_expression
    from halfpipe_cli.model.pumping import Pumping

    with pytest.raises(InputError) as raised:
        Pumping.from_expression("0.5 + ")
    assert raised.value.parameter == "h"
    assert raised.value.message.startswith("h: syntax error"), raised.value.message
    with pytest.raises(InputError) as raised:
        parse_expression("0.5 + ", ("y",), what="[pumping].h")
    assert raised.value.parameter is None
    assert raised.value.message.startswith("[pumping].h: syntax error")
