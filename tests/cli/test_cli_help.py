"""The help and the small usage points of every verb, through the CLI: ``-h``, ``--debug``
after the verb, options grouped with units and defaults, the verbs' descriptions in full,
the column of a formula's syntax error, and ``sweep --pump``."""

from __future__ import annotations

import csv
import io
import math
import re

import pytest

from tests._hostile import run
from tests.conftest import run_cli

VERBS = ("derive", "simulate", "sweep", "optimise")


def test_short_help_at_the_top_and_after_every_verb():
    top = run("-h")
    assert top.code == 0 and "Usage: halfpipe" in top.out and "Commands:" in top.out
    for verb in VERBS:
        short, long = run(verb, "-h"), run(verb, "--help")
        assert short.code == 0, short.err
        assert short.out == long.out and f"Usage: halfpipe {verb}" in short.out


def test_the_list_of_verbs_gives_each_description_whole():
    """click cuts a description at 45 characters with '...'; each verb's first sentence
    is shown to its full stop."""
    out = run("--help").out
    commands = " ".join(out.split("Commands:")[1].split())
    assert "..." not in commands
    for verb in VERBS:
        assert re.search(rf"\b{verb}\b [^.]+\.", commands), verb
    assert "print the torque's Taylor polynomial." in commands
    assert "ride every design again under exact physics." in commands


def _sections(text: str) -> dict[str, str]:
    """{section title: its text} of a help page (titles end in ':' at column 0)."""
    parts = re.split(r"^(\S[^\n]*):\n", text, flags=re.M)
    return dict(zip(parts[1::2], parts[2::2]))


@pytest.mark.parametrize("verb, groups", [
    ("simulate", {"Scenario": "--preset", "Ramp": "--radius", "Rider and gravity": "--v0",
                  "Pumping (CoM height h)": "--pump-param", "Model": "--curvature",
                  "Solver": "--rtol", "Output": "--plot"}),
    ("sweep", {"Sweep": "--grid", "Pumping (CoM height h)": "--pump", "Solver": "--workers",
               "Output": "--csv"}),
    ("optimise", {"Design": "--max-load", "Pumping (CoM height h)": "--h-min",
                  "Rider and gravity": "--mass", "Output": "--plot"}),
    ("derive", {"Model": "--origin", "Output": "--out"}),
])
def test_options_are_grouped(verb, groups):
    sections = _sections(run(verb, "--help").out)
    for title, option in groups.items():
        assert re.search(rf"^\s+{option}\b", sections[f"{title} options"], flags=re.M), (
            title, option, list(sections))
    # No option is listed twice, and none falls outside the groups but help and debug.
    names = re.findall(r"^  (-[-\w, ]+?)(?:\s|$)", "".join(sections.values()), flags=re.M)
    assert len(names) == len(set(names))
    assert set(re.findall(r"^  (--?[\w-]+)", sections["Other options"], flags=re.M)) == {
        "--debug", "-h"}


def test_units_and_defaults_are_shown():
    """A numeric option tied to a scenario key shows the default preset's value (read
    here from the preset itself), and its unit."""
    from halfpipe_cli.config.scenario import load_preset

    default, paper = load_preset("default"), load_preset("paper")
    page = " ".join(run("simulate", "--help").out.split())
    assert (f"Transition radius (m). [default: {default.get('ramp', 'radius'):g}, from the "
            "default preset]") in page
    assert f"(m/s). [default: {default.get('rider', 'v0'):g}, from the default preset]" in page
    assert "--pump [none|paper|stand-up] Named pumping strategy. [default: stand-up" in page
    assert "(m; default 0: stop and restart" in page
    derive_page = " ".join(run("derive", "--help").out.split())
    assert (f"Rider mass m (kg). [default: {paper.get('rider', 'mass'):g}, from the paper "
            "preset]") in derive_page
    # An option whose help states its own default gets no second one.
    assert "Relative tolerance (default 1e-10)." in page and "1e-10). [default" not in page


def test_debug_after_the_verb_shows_the_traceback():
    plain = run("simulate", "--h", "().__class__")
    after = run("simulate", "--h", "().__class__", "--debug")
    assert plain.code == after.code == 2
    assert "Traceback" not in plain.err
    assert "Traceback (most recent call last)" in after.err and "attribute access" in after.err
    process = run_cli("sweep", "--debug", "--grid", "radius=0:1:2")
    assert process.returncode == 2 and b"Traceback (most recent call last)" in process.stderr


@pytest.mark.parametrize("text, column", [
    ("0.5+", 5),          # the formula ends after the operator: the column after it
    ("  0.5 +", 8),       # columns of the text as typed, leading spaces included
    ("0.5+*2", 5),        # the '*' that cannot follow '+'
    ("0.5 y", 5),
])
def test_a_syntax_error_names_its_column(text, column):
    result = run("simulate", "--h", text)
    assert result.code == 2
    assert "--h: syntax error" in result.err and f"at column {column}\n" in result.err, (
        result.err)
    assert "column 0" not in result.err


def test_an_early_end_says_so():
    result = run("simulate", "--h", "0.5 + ")
    assert "ends too early" in result.err and "at column 6" in result.err


def test_sweep_chooses_the_pumping_strategy():
    """--pump none with a swept h_const: a rider of constant CoM height on the default
    quarter pipe (lip 4 m, vertical) keeps E = v²/2 + g y_CoM, so the exit speed is
    sqrt(v0² - 2 g (4 - h)) and the air height is that speed squared over 2 g."""
    result = run("sweep", "--pump", "none", "--grid", "h_const=0.6:1.0:3", "--workers", "1",
                 "--quiet")
    assert result.code == 0, result.err
    rows = list(csv.DictReader(io.StringIO(result.out)))
    assert [float(r["h_const"]) for r in rows] == pytest.approx([0.6, 0.8, 1.0])
    g, v0, lip = 9.81, 9.0, 4.0
    for row in rows:
        speed = math.sqrt(v0**2 - 2 * g * (lip - float(row["h_const"])))
        assert row["outcome"] == "lip"
        assert float(row["exit_speed"]) == pytest.approx(speed, rel=1e-7)
        assert float(row["air_height"]) == pytest.approx(speed**2 / (2 * g), rel=1e-7)
    # --pump-param sets a parameter of the strategy for every ride.
    fixed = run("sweep", "--pump", "none", "--pump-param", "h_const=0.8", "--grid",
                "v0=8,10", "--workers", "1", "--quiet")
    assert fixed.code == 0, fixed.err
    for row in csv.DictReader(io.StringIO(fixed.out)):
        v0 = float(row["v0"])
        assert float(row["exit_speed"]) == pytest.approx(
            math.sqrt(v0**2 - 2 * g * (lip - 0.8)), rel=1e-7)


def test_sweep_pump_errors_are_usage_errors():
    wrong = run("sweep", "--pump", "none", "--grid", "h1=0.6,0.7", "--workers", "1")
    assert wrong.code == 2 and "h1" in wrong.err and "Traceback" not in wrong.err
    unknown = run("sweep", "--pump", "sideways", "--grid", "v0=8,9")
    assert unknown.code == 2 and "--pump" in unknown.err
