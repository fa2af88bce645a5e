"""Hostile and broken input through the CLI: every row exits with its code and a
message that names the problem, without a traceback, without running anything, and
without writing anything; numerical faults exit 1 and save nothing; outputs are checked
before any work and survive SIGKILL.

The tables are lists of :class:`tests._hostile.Hostile`: rows for more verbs (``optimise``,
``sweep``) are added by appending to :data:`HOSTILE` (and their entry point to
:data:`VERB_ENTRY`, so that the "before any work" rows can check them too).
"""

from __future__ import annotations

import collections
import contextlib
import math
import signal
import subprocess
import sys
import time
from pathlib import Path
from unittest import mock

import pytest

from tests._hostile import CANARY_TEXT, INJECTIONS, Hostile, run, tree, write_files
from tests.conftest import ROOT, run_cli

#: verb -> the function that does its work; patched to fail in rows that must be refused
#: before any work is done.
VERB_ENTRY = {"derive": "halfpipe_cli.design.derivation.derive",
              "simulate": "halfpipe_cli.forward.simulation.simulate",
              "optimise": "halfpipe_cli.design.optimisation.optimise",
              "sweep": "halfpipe_cli.forward.sweep.sweep"}

QUARTER = '[ramp]\nkind = "quarter-pipe"\nradius = 3.5\n[rider]\nv0 = 9.0\n'
SURVEY = "x,y\n" + "".join(f"{3 * math.sin(a):.9f},{3 * (1 - math.cos(a)):.9f}\n"
                           for a in (i * math.pi / 48 for i in range(25)))
CURVE = ("simulate", "--ramp", "curve", "--u-range", "0,3", "--v0", "8", "--pump", "none")
CSV = ("simulate", "--ramp", "csv", "--path", "s.csv", "--v0", "9", "--pump", "none")


def h(*args: str, **kwargs) -> Hostile:
    """A row; the id is made from the arguments and the last needle."""
    default = f"{' '.join(args)[:48]} -> {kwargs['needles'][-1][:32]}"
    return Hostile(kwargs.pop("id", default), args, **kwargs)


HOSTILE: list[Hostile] = [
    # --- formulas: injection attempts, forbidden syntax, limits (--h, --x/--y) ---------
    *(h("simulate", "--h", text, needles=("--h:",), id=f"--h injection {i}")
      for i, text in enumerate(INJECTIONS)),
    h("derive", "--h", INJECTIONS[0], needles=("--h:", "attribute access ('.system')")),
    h("simulate", "--h", "().__class__", needles=("--h:", "attribute access", "__class__")),
    h("simulate", "--h", "__class__", needles=("--h:", "double underscores")),
    h("simulate", "--h", "lambda: 1", needles=("--h:", "lambda")),
    h("simulate", "--h", "[y for y in (1,)]", needles=("--h:", "comprehensions")),
    h("simulate", "--h", "y if y else s", needles=("--h:", "conditional")),
    h("simulate", "--h", "f'{y}'", needles=("--h:", "f-strings")),
    h("simulate", "--h", "sin(y, key=1)", needles=("--h:", "keyword arguments")),
    h("simulate", "--h", "max(*y)", needles=("--h:", "starred")),
    h("simulate", "--h", "9**9**9", needles=("--h:", "overflows a double")),
    h("simulate", "--h", "y**1000", needles=("--h:", "exponent 1000 is too large")),
    h("simulate", "--h", "(1 + 1e-9)**10**9", needles=("--h:", "too large")),
    h("simulate", "--h", "y+" * 300 + "1", needles=("--h:", "too long", "at most 500")),
    h("simulate", "--h", "sin(" * 60 + "y" + ")" * 60, needles=("--h:", "nested too deeply")),
    h("simulate", "--h", "", needles=("--h:", "is empty")),
    h("simulate", "--h", "   ", needles=("--h:", "is empty")),
    h("simulate", "--h", "0.8\udcff", needles=("--h:", "not valid UTF-8", "0xff")),
    h("simulate", "--h", "0.8 \u2212 0.1*y", needles=("--h:", "U+2212", "did you mean '-'")),
    h("simulate", "--h", "nan", needles=("--h:", "unknown name 'nan'")),
    h("simulate", "--h", "1e309", needles=("--h:", "too large")),
    h("simulate", "--h", "y; import os", needles=("--h:", "syntax error")),
    h("simulate", "--h", "0.8 + z", needles=("--h:", "unknown name 'z'")),
    h("simulate", "--h", "0.8 + log(y)", needles=("pumping:", "not finite", "s = 0")),
    h("simulate", "--h", "4", needles=("not below the radius of curvature",)),
    h("derive", "--h", "0.5 + s", needles=("--h:", "feet height y only")),
    h(*CURVE, "--x", "u.__class__", "--y", "u", needles=("--x:", "attribute access")),
    h(*CURVE, "--x", "u", "--y", INJECTIONS[1], needles=("--y:", "unknown function 'open'")),
    h(*CURVE, "--x", "u", "--y", "1/u", needles=("--x/--y:", "not finite at u = 0")),
    h(*CURVE, "--x", "0*u", "--y", "0*u", needles=("--x/--y:", "not regular")),
    h(*CURVE, "--x", "u", "--y", "1e300*u", needles=("--x/--y:", "not finite")),
    # --- numeric options: types and ranges ----------------------------------------------
    h("simulate", "--mass", "nan", needles=("--mass", "finite number > 0", "not a number")),
    h("simulate", "--mass", "1e309", needles=("--mass", "'1e309'", "overflows a double")),
    h("simulate", "--mass", "", needles=("--mass", "got ''")),
    h("simulate", "--mass", "heavy", needles=("--mass", "'heavy'")),
    h("simulate", "--v0", "inf", needles=("--v0", "infinite")),
    h("simulate", "--v0", "0", needles=("--v0", "> 0")),
    h("simulate", "--v0=-9", needles=("--v0", "> 0", "'-9'")),
    h("simulate", "--radius", "-2", needles=("--radius", "transition radius")),
    h("simulate", "--radius", "0.5", needles=("CoM height h = 0.7 m", "radius of curvature")),
    h("simulate", "--flat", "-1", needles=("--flat", ">= 0")),
    h("simulate", "--blend", "5", needles=("--blend: 5 m is too long",)),
    h("simulate", "--rtol", "1", needles=("--rtol", "strictly between 0 and 1")),
    h("simulate", "--atol", "0", needles=("--atol", "strictly between 0 and 1")),
    h("simulate", "--max-step", "nan", needles=("--max-step", "not a number")),
    h("simulate", "--t-max", "-1", needles=("--t-max", "> 0")),
    h("simulate", "--g", "1e309", needles=("--g", "overflows a double")),
    h("derive", "--mass", "0", needles=("--mass", "> 0")),
    h("derive", "--g", "-inf", needles=("--g", "infinite")),
    h("derive", "--origin", "nan,1", needles=("--origin", "finite")),
    h("derive", "--expand-at", "0,0,1e309,0,0,1", needles=("--expand-at", "finite")),
    h("derive", "--expand-at", "1,2,3", needles=("--expand-at", "expected 6 finite numbers")),
    h("derive", "--expand-at", "0,0,0,0,0,1", needles=("|alpha'| = 0",)),
    h("simulate", "--model", "paper", "--origin", "1e309,0", needles=("--origin", "finite")),
    h(*CURVE, "--x", "u", "--y", "u", "--u-range", "0,1e309", needles=("--u-range", "finite")),
    h(*CURVE, "--x", "u", "--y", "u", "--u-range", "3,0", needles=("--u-range", "A < B")),
    h("simulate", "--pump", "stand-up", "--pump-param", "h1=1e309",
      needles=("--pump-param h1", "finite")),
    h("simulate", "--pump", "stand-up", "--pump-param", "h1", needles=("NAME=VALUE",)),
    h("simulate", "--pump", "stand-up", "--pump-param", "__class__=1",
      needles=("unknown parameter '__class__'",)),
    h("simulate", "--pump", "stand-up", "--pump-param", "y1=2", "--pump-param", "y2=1",
      needles=("y2 > y1",)),
    h("simulate", "--preset", "pa\udcffper", needles=("unknown preset", "did you mean")),
    h("simulate", "--ramp", "spiral", needles=("--ramp", "spiral")),
    # --- scenario files -------------------------------------------------------------------
    h("simulate", "--scenario", "s.toml", files={"s.toml": "[rider\nv0 = 9\n"},
      needles=("s.toml", "not valid TOML")),
    h("simulate", "--scenario", "s.toml", files={"s.toml": "[rider]\nv0 = 9\nv0 = 10\n"},
      needles=("s.toml", "not valid TOML", "Cannot overwrite a value")),
    h("simulate", "--scenario", "s.toml", files={"s.toml": QUARTER + 'mass = "heavy"\n'},
      needles=("[rider].mass", "expected a finite number > 0", "'heavy'", "(str)")),
    h("simulate", "--scenario", "s.toml", files={"s.toml": QUARTER + "mass = nan\n"},
      needles=("[rider].mass", "nan")),
    h("simulate", "--scenario", "s.toml", files={"s.toml": QUARTER + "mass = 1e309\n"},
      needles=("[rider].mass", "inf")),
    h("simulate", "--scenario", "s.toml", files={"s.toml": QUARTER + "mas = 70\n"},
      needles=("unknown key [rider].mas", "did you mean 'mass'")),
    h("simulate", "--scenario", "s.toml", files={"s.toml": "[ridr]\nv0 = 9\n"},
      needles=("unknown section [ridr]", "did you mean 'rider'")),
    h("simulate", "--scenario", "s.toml", files={"s.toml": QUARTER + "[solver]\nrtol = 2\n"},
      needles=("[solver].rtol", "strictly between 0 and 1", "got 2")),
    h("simulate", "--scenario", "s.toml", files={"s.toml": QUARTER + "[model]\norigin = 1\n"},
      needles=("[model].origin", "a pair of finite numbers")),
    h("simulate", "--scenario", "s.toml", files={"s.toml": b"[rider]\nv0 = 9 # \xff\xfe\n"},
      needles=("s.toml", "not UTF-8")),
    h("simulate", "--scenario", "s.toml",
      files={"s.toml": QUARTER + f'[pumping]\nh = "{INJECTIONS[0]}"\n'},
      needles=("[pumping].h", "attribute access", "column 17")),
    h("simulate", "--scenario", "s.toml", files={"s.toml": QUARTER + '[pumping]\nh = ""\n'},
      needles=("[pumping].h", "is empty")),
    h("simulate", "--scenario", "s.toml",
      files={"s.toml": '[ramp]\nkind = "curve"\nx = "u"\ny = "u.real"\nu_range = [0, 1]\n'
                       "[rider]\nv0 = 5\n"},
      needles=("s.toml: [ramp].y", "attribute access")),
    h("simulate", "--scenario", "missing.toml", needles=("cannot read scenario file",)),
    h("simulate", "--scenario", "d", files={"d/x": ""}, needles=("--scenario", "directory")),
    # --- CSV ramps -----------------------------------------------------------------------
    h(*CSV, files={"s.csv": "x,y\n0,0\n1,0.1\nnan,0.3\n3,1\n4,2\n5,4\n6,6\n"},
      needles=("s.csv", "point 3 is not finite")),
    h(*CSV, files={"s.csv": "x,y\n0,0\n1,0.1\n1,0.1\n3,1\n4,2\n5,4\n6,6\n"},
      needles=("s.csv", "points 2 and 3 coincide")),
    h(*CSV, files={"s.csv": "x,y\n0,0\n1,1\n"}, needles=("s.csv", "at least 6 points", "got 2")),
    h(*CSV, files={"s.csv": ""}, needles=("s.csv", "no header and no points")),
    h(*CSV, files={"s.csv": "x,y\n0,0\n1,0.1\n2,0.4\n3,1\n2,2\n1,3\n0,3.5\n"},
      needles=("s.csv", "doubles back at point 4")),
    h(*CSV, files={"s.csv": "x,y\n" + "".join(f"{k * 1e-300},{(k * k) * 1e-301}\n"
                                               for k in range(8))},
      needles=("s.csv", "not finite")),
    h(*CSV, files={"s.csv": b"x,y\n0,0\n1,0.1\n2,\xff\n"}, needles=("s.csv", "not UTF-8")),
    h(*CSV, files={"s.csv": "x,y\n0\n"}, needles=("s.csv", "row 2 has 1 value;")),
    h(*CSV, files={"s.csv": "x,y\n0,0\n1,one\n"}, needles=("s.csv", "row 3 is not two numbers")),
    h(*CSV[:4], "missing.csv", "--v0", "9", needles=("--path", "missing.csv")),
    # --- outputs: refused before any work ------------------------------------------------
    h("simulate", "--json", "f/out.json", files={"f": "a file"},
      needles=("--json", "'f' is not a directory")),
    h("simulate", "--csv", "d", files={"d/x": ""}, needles=("--csv", "'d' is a directory")),
    h("simulate", "--plot", "d", files={"d/x": ""}, needles=("--plot", "'d' is a directory")),
    h("simulate", "--csv", "/proc/halfpipe.csv", needles=("--csv", "cannot write")),
    h("derive", "--json", "/proc/halfpipe.json", needles=("--json", "cannot write")),
    h("simulate", "--plot", "ride.gif", needles=("--plot", "unknown figure format 'gif'")),
    h("simulate", "--csv", "", needles=("--csv", "the output path is empty")),
    h("derive", "--json", "", needles=("--json", "the output path is empty")),
    h("simulate", "--json", "r.json", "--csv", "./r.json", needles=("--csv", "file of --json")),
    h(*CSV, "--csv", "s.csv", files={"s.csv": SURVEY}, needles=("--csv", "file of --path")),
    h("simulate", "--scenario", "s.toml", "--json", "s.toml", files={"s.toml": QUARTER},
      needles=("--json", "file of --scenario")),
    h("simulate", "--scenario", "s.toml", files={"s.toml": QUARTER + '[outputs]\ncsv = 3\n'},
      needles=("[outputs].csv", "a string")),
]

# --- optimise and sweep --------------------------------------------------------------
GRID = ("sweep", "--grid", "v0=8:9:2")
HOSTILE += [
    h("optimise", "--h", INJECTIONS[0], needles=("--h:", "attribute access ('.system')")),
    h("optimise", "--h", "y**y**y**999", needles=("--h:", "exponent 999 is too large")),
    h("optimise", "--height", "nan", needles=("--height", "finite number > 0")),
    h("optimise", "--height", "1e309", needles=("--height", "overflows a double")),
    h("optimise", "--v0", "-3", needles=("--v0", "finite number > 0")),
    h("optimise", "--max-load", "0", needles=("--max-load", "finite number > 0")),
    h("optimise", "--seed", "-1", needles=("--seed", "whole number from 0 to")),
    h("optimise", "--starts", "0", needles=("--starts", "whole number from 1 to 1000")),
    h("optimise", "--basis", "2", needles=("--basis", "from 6 to 40")),
    h("optimise", "--method", "shooting", needles=("--method", "'shooting' is not one of")),
    h("optimise", "--expand-at", "1,2", needles=("--expand-at", "6 finite numbers")),
    h("optimise", "--end-time", "inf", needles=("--end-time", "finite number > 0")),
    h("optimise", "--origin", "1,nan", needles=("--origin", "2 finite numbers")),
    h("optimise", "--optimise-pumping", "--h-min", "2", "--h-max", "1",
      needles=("--optimise-pumping", "h_min = 2 m, h_max = 1 m")),
    h("optimise", "--json", "/proc/halfpipe.json", needles=("--json", "cannot write")),
    h("optimise", "--plot", "ramps.gif", needles=("--plot", "unknown figure format 'gif'")),
    h("optimise", "--scenario", "s.toml", files={"s.toml": "[variational]\nmax_lod = 5\n"},
      needles=("s.toml", "unknown key [variational].max_lod", "did you mean 'max_load'")),
    h(*GRID[:2], "v0=nan:1:3", needles=("--grid v0", "must be finite")),
    h(*GRID[:2], "v0=__import__('os')", needles=("--grid v0", "is not a number")),
    h(*GRID[:2], "v0=1e309", needles=("--grid v0", "finite number > 0")),
    h(*GRID[:2], "foo=1:2:3", needles=("--grid", "'foo' is not a sweep parameter")),
    h(*GRID[:2], "radius=3:5:1e9", needles=("--grid radius", "a whole COUNT")),
    h(*GRID, "--workers", "0", needles=("--workers", "whole number from 1 to 1024")),
    h(*GRID, "--rtol", "5", needles=("--rtol", "strictly between 0 and 1")),
    h(*GRID, "--csv", "/proc/rides.csv", needles=("--csv", "cannot write")),
    h("sweep", "--rides", "missing.csv", needles=("cannot read rides file", "missing.csv")),
    h("sweep", "--rides", "r.csv", files={"r.csv": "v0,radius\n9,nan\n"},
      needles=("r.csv", "radius")),
    h("sweep", needles=("nothing to sweep",)),
    # --- found in review: values that overflowed or crashed, inputs overwritten ---------
    h("simulate", "--g", "1e300", needles=("--g", "outside the range halfpipe handles")),
    h("simulate", "--v0", "1e-300", needles=("--v0", "between 1e-06 and 1e+06")),
    h("simulate", "--model", "paper", "--origin", "1e300,0",
      needles=("--origin", "outside the range halfpipe handles")),
    h("derive", "--mass", "1e308", needles=("--mass", "outside the range halfpipe handles")),
    h(*GRID[:2], "v0=1:2:1000000000000", needles=("--grid v0", "more than 10000000 rides")),
    h(*CSV, files={"s.csv": "x,y\n" + "1" * 200_000 + ",1\n"},
      needles=("s.csv", "not a readable CSV file", "field larger than field limit")),
    h("simulate", "--scenario", "s.toml",
      files={"s.toml": "[ramp]\nradius = " + "[" * 50_000 + "]" * 50_000 + "\n"},
      needles=("s.toml", "nested too deeply")),
    h("simulate", "--h", "0.7+0*1if 1 else 2", needles=("--h:", "conditional")),
    h("optimise", "--scenario", "s.toml", "--json", "s.toml", files={"s.toml": QUARTER},
      needles=("--json", "file of --scenario")),
    h("sweep", "--rides", "r.csv", "--csv", "r.csv", files={"r.csv": "v0\n9\n"},
      needles=("--csv", "file of --rides")),
    h("simulate", "--csv", "-", "--json", "-",
      needles=("cannot both write to standard output",)),
    h("simulate", "--scenario", "s.toml",
      files={"s.toml": QUARTER + '[outputs]\njson = "/proc/r.json"\n'},
      needles=("s.toml: [outputs].json", "cannot write")),
    h("simulate", "--scenario", "s.toml",
      files={"s.toml": '[ramp]\nkind = "csv"\npath = "gone.csv"\n[rider]\nv0 = 9.0\n'},
      needles=("s.toml: [ramp].path", "cannot read gone.csv")),
    h(*CSV, files={"s.csv": "x,y\n0,0\n1,1e308\n2,3\n3,4\n"},
      needles=("s.csv", "row 3", "outside the range halfpipe handles")),
    h("simulate", "--model", "paper", "--origin", "0,0.7",
      needles=("origin O = (0, 0.7) m", "the CoM's start point")),
    h("optimise", "--starts", "10000000", needles=("--starts", "from 1 to 1000")),
    h("optimise", "--scenario", "s.toml", files={"s.toml": "[variational]\nstarts = -3\n"},
      needles=("s.toml: [variational].starts", "from 1 to 1000")),
    h(*GRID, "--workers", "5000", needles=("--workers", "whole number from 1 to 1024")),
    h("sweep", "--rides", "r.toml", files={"r.toml": '[[ride]]\nv0 = "9"\n'},
      needles=("r.toml", "is a string")),
    h("sweep", "--rides", "r.toml", files={"r.toml": "[[ride]]\nvo = 9\n"},
      needles=("r.toml", "did you mean 'v0'")),
]

#: The rows that must fail before the verb's work starts (outputs and option types).
BEFORE_WORK = {row.id for row in HOSTILE if any(flag in row.args for flag in
                                                ("--json", "--csv", "--plot"))}
NUMERIC_FLAGS = {"--mass", "--v0", "--g", "--rtol", "--atol", "--t-max", "--height",
                 "--max-load", "--end-time"}
BEFORE_WORK |= {row.id for row in HOSTILE
                if any(n.split(":")[0] in NUMERIC_FLAGS for n in row.needles)}

if Path("/dev/full").exists():
    HOSTILE.append(h("simulate", "--csv", "/dev/full", needles=("--csv", "No space left"),
                     id="--csv /dev/full (disk full)"))


#: How many rows of HOSTILE each verb has (without the /dev/full row): a row that goes
#: missing, or one added without being counted here and in README.md, fails.
ROWS_PER_VERB = {"simulate": 109, "derive": 11, "optimise": 20, "sweep": 16}


def test_the_table_has_every_row():
    base = [row for row in HOSTILE if "/dev/full" not in row.args]
    assert collections.Counter(row.args[0] for row in base) == ROWS_PER_VERB
    assert len(HOSTILE) == sum(ROWS_PER_VERB.values()) + Path("/dev/full").exists()
    assert len({row.id for row in HOSTILE}) == len(HOSTILE)
    assert len({row.args for row in HOSTILE if not row.files}) == len(
        [row for row in HOSTILE if not row.files])  # no row repeats another's command


@pytest.mark.parametrize("row", HOSTILE, ids=lambda row: row.id)
def test_hostile_input_exits_with_a_message_that_names_the_problem(row, tmp_path):
    write_files(tmp_path, row.files)
    before = tree(tmp_path)
    with contextlib.ExitStack() as stack:
        if row.id in BEFORE_WORK:
            stack.enter_context(mock.patch(VERB_ENTRY[row.args[0]], side_effect=AssertionError(
                "the verb's work started")))
        result = run(*row.args, cwd=tmp_path)
    result.assert_clean()
    assert result.code == row.code, result.err
    for needle in row.needles:
        assert needle in result.err, (needle, result.err)
    assert result.err.startswith(("halfpipe: error: ", "Usage: ")), result.err
    if row.writes_nothing:
        assert tree(tmp_path) == before
    assert CANARY_TEXT not in result.out


# --- numerical faults: exit 1, what, when and where, nothing printed or saved ---------

RHO_P = ("--model", "paper", "--h", "0.5 + 0.4*tanh(5*(s-1))", "--contact", "bilateral")


def _rho_p_vanishes() -> str:
    """Where the feet are when the paper's 1 - h/R - h_sigma^2/2 reaches 0 on the default
    3.5 m circle, h = 0.5 + 0.4 tanh(5(s - 1)) (h_sigma = 2 sech^2(5(s - 1)))."""
    from scipy.optimize import brentq

    def denominator(s: float) -> float:
        return 1 - (0.5 + 0.4 * math.tanh(5 * (s - 1))) / 3.5 \
            - (2 / math.cosh(5 * (s - 1)) ** 2) ** 2 / 2
    s = brentq(denominator, 0.0, 1.0, xtol=1e-14)
    return f"feet at ({3.5 * math.sin(s / 3.5):.4g}, {3.5 * (1 - math.cos(s / 3.5)):.4g}) m"


OUTPUTS = ("--json", "r.json", "--csv", "r.csv", "--plot", "r.png")
FAULTS: list[Hostile] = [
    # The time needs the paper model's own integration (no closed form): a regression pin.
    h("simulate", *RHO_P, "--integrator", "scipy", *OUTPUTS, code=1,
      id="paper rho_p -> 0 (scipy)",
      needles=("rho_p", "reached 0", "at t = 0.0942", _rho_p_vanishes())),
    h("simulate", *RHO_P, "--integrator", "native", *OUTPUTS, code=1,
      id="paper rho_p -> 0 (native)", needles=("rho_p", "reached 0", "at t = 0.0942")),
    h("simulate", *RHO_P[2:], "--model", "both", *OUTPUTS, code=1,
      id="both models, the paper one singular: no exact result either",
      needles=("rho_p", "no result was produced")),
    h("simulate", "--model", "paper", "--origin", "2.6,10", "--vert", "2", "--pump", "none",
      "--integrator", "native", *OUTPUTS, code=1, id="paper R x P_sigma -> 0 (native)",
      needles=("R x P_sigma -> 0", "at t =", "feet at")),
    h("simulate", "--contact", "bilateral", "--h", "0.9 + 1e-3*sqrt(abs(s - 1.00037) - 1e-7)",
      "--integrator", "scipy", *OUTPUTS, code=1,
      id="h undefined in a gap the ramp check cannot see (scipy)",
      needles=("scipy DOP853 failed", "s = 1.00037 m", "no result")),
    h("simulate", "--contact", "bilateral", "--h", "0.9 + 1e-3*sqrt(abs(s - 1.00037) - 1e-7)",
      "--integrator", "native", *OUTPUTS, code=1,
      id="h undefined in a gap the ramp check cannot see (native)",
      needles=("native DOP853 failed", "s = 1.00037 m", "no result")),
    h("simulate", "--integrator", "native", "--rtol", "1e-300", "--atol", "1e-300", *OUTPUTS,
      code=1, id="native integrator failure", needles=("native DOP853 failed", "at t = 0 s")),
    h("simulate", "--integrator", "scipy", "--rtol", "1e-300", "--atol", "1e-300", *OUTPUTS,
      code=1, id="scipy integrator failure", needles=("scipy DOP853 failed", "at t = 0 s")),
]


@pytest.mark.parametrize("row", FAULTS, ids=lambda row: row.id)
def test_a_numerical_fault_exits_1_and_saves_nothing(row, tmp_path):
    result = run(*row.args, cwd=tmp_path)
    result.assert_clean()
    assert result.code == 1, result.err
    for needle in row.needles:
        assert needle in result.err, (needle, result.err)
    assert "no result was produced" in result.err
    assert tree(tmp_path) == []  # no JSON, CSV or figure, not even a temporary file
    assert "exit speed" not in result.out  # and no table


def test_a_runaway_scipy_ride_stops_at_the_step_limit(tmp_path, monkeypatch):
    import halfpipe_cli.forward.ride

    monkeypatch.setattr(halfpipe_cli.forward.ride, "RECORD_CAPACITY", 50)
    result = run("simulate", "--integrator", "scipy", "--json", "r.json", cwd=tmp_path)
    result.assert_clean()
    assert result.code == 1
    assert "took more than 50 steps" in result.err and "feet at" in result.err
    assert tree(tmp_path) == []


# --- --debug, and the real process ----------------------------------------------------


def test_debug_shows_the_traceback_and_without_it_there_is_none():
    plain = run("simulate", "--h", "().__class__")
    assert plain.code == 2 and "Traceback" not in plain.err
    debug = run("--debug", "simulate", "--h", "().__class__")
    assert debug.code == 2  # the same exit code, with the traceback
    assert "Traceback (most recent call last)" in debug.err and "InputError" in debug.err
    assert "attribute access" in debug.err
    process = run_cli("--debug", "simulate", "--h", "().__class__")
    stderr = process.stderr.decode()
    assert process.returncode == 2
    assert "Traceback (most recent call last)" in stderr and "InputError" in stderr


def test_non_utf8_bytes_in_real_arguments_and_paths():
    """The in-process rows pass undecodable bytes as Python's argv does; check it once."""
    result = subprocess.run(
        [sys.executable, "-m", "halfpipe_cli", "simulate", "--h", b"0.8\xff",
         "--csv", b"/proc/\xfe.csv"], capture_output=True, cwd=ROOT, timeout=120)
    assert result.returncode == 2
    stderr = result.stderr.decode("utf-8", "backslashreplace")
    assert "--csv: cannot write" in stderr and "Traceback" not in stderr
    result = subprocess.run([sys.executable, "-m", "halfpipe_cli", "simulate", "--h",
                             b"0.8\xff"], capture_output=True, cwd=ROOT, timeout=120)
    assert result.returncode == 2
    assert b"--h: is not valid UTF-8 (byte 0xff at column 4)" in result.stderr


def test_outputs_are_checked_before_any_work(tmp_path, monkeypatch, capsys):
    """An output that cannot be written is refused (exit 2) before the ride runs: the
    integrators are replaced by ones that fail the test if they are called."""
    from halfpipe_cli.cli import commands as cli
    from halfpipe_cli.forward import ride
    def no_work(*args, **kwargs):
        raise AssertionError("the ride ran before the outputs were checked")

    monkeypatch.setattr(ride.ScipyIntegrator, "run", no_work)
    monkeypatch.setattr(ride.NativeIntegrator, "run", no_work)
    (tmp_path / "f").write_text("a file")
    target = tmp_path / "f" / "r.csv"
    for integrator in ("scipy", "native"):
        with pytest.raises(SystemExit) as exit_:
            cli.main(["simulate", "--integrator", integrator, "--csv", str(target)])
        assert exit_.value.code == 2
        assert f"--csv: cannot create '{target}'" in capsys.readouterr().err


# --- SIGKILL during an output write ---------------------------------------------------


def _start_big_write(directory: Path, name: str) -> subprocess.Popen:
    # Native integration with a tiny max step: ~126000 CSV rows, about 2 s of writing.
    return subprocess.Popen(
        [sys.executable, "-m", "halfpipe_cli", "simulate", "--integrator", "native",
         "--max-step", "1e-5", "--model", "both", "--quiet", "--csv", str(directory / name)],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, cwd=ROOT)


def _kill_mid_write(processes: dict[str, subprocess.Popen], directory: Path) -> dict[str, Path]:
    """SIGKILL each process once its temporary CSV holds more than 2 MB; return them."""
    killed: dict[str, Path] = {}
    deadline = time.monotonic() + 120
    while len(killed) < len(processes) and time.monotonic() < deadline:
        for name, process in processes.items():
            if name in killed:
                continue
            for temporary in directory.glob(f".{name}.*.tmp"):
                try:
                    size = temporary.stat().st_size
                except FileNotFoundError:  # check_writable's probe, gone again
                    continue
                if size > 2_000_000:
                    process.send_signal(signal.SIGKILL)
                    assert process.wait(timeout=30) == -signal.SIGKILL
                    killed[name] = temporary
                    break
            else:
                assert process.poll() is None, process.stderr.read().decode()
        time.sleep(0.002)
    for process in processes.values():
        if process.poll() is None:
            process.kill()
    assert len(killed) == len(processes), "the CSV write never started"
    return killed


@pytest.mark.skipif(not hasattr(signal, "SIGKILL"), reason="needs POSIX signals")
def test_sigkill_during_the_csv_write_leaves_the_old_file_or_none(tmp_path):
    old = "model,t\nexact,0.0\n"
    (tmp_path / "old.csv").write_text(old)
    partial = _kill_mid_write({name: _start_big_write(tmp_path, name)
                               for name in ("old.csv", "new.csv")}, tmp_path)
    partial_old, partial_new = partial["old.csv"], partial["new.csv"]
    assert (tmp_path / "old.csv").read_text() == old  # the complete old file
    assert not (tmp_path / "new.csv").exists()  # or none
    # The kill really came mid-write: the temporaries are left, cut off inside the data.
    for partial in (partial_old, partial_new):
        data = partial.read_bytes()
        assert data.startswith(b"model,t,s,") and len(data) > 2_000_000
        assert data.count(b"\n") < 126_000
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["old.csv", partial_old.name, partial_new.name])


def test_the_readme_quotes_these_counts():
    from tests.hostile import test_hostile_properties as properties

    text = (ROOT / "README.md").read_text()
    section = text[text.index("## Hostile input"):text.index("## Documents")]
    base = [row for row in HOSTILE if "/dev/full" not in row.args]
    verbs = [row.args[0] for row in base]
    formulas = len(properties.PATHS) * properties.FORMULA_EXAMPLES
    scenarios = 2 * properties.SCENARIO_EXAMPLES
    for quoted in (f"**{len(base)} hostile or broken inputs**",
                   f"{verbs.count('simulate')} for `simulate`, {verbs.count('derive')} for "
                   f"`derive`, {verbs.count('optimise')} for `optimise` and "
                   f"{verbs.count('sweep')} for `sweep`", f"**{len(FAULTS)} numerical faults**",
                   f"**{formulas + scenarios} random inputs per run**",
                   f"{formulas} formulas ({properties.FORMULA_EXAMPLES} on each",
                   f"{scenarios} scenario files", f"{properties.SCENARIO_EXAMPLES} each"):
        assert quoted in " ".join(section.split()), quoted


def test_output_directories_are_created_as_needed(tmp_path):
    result = run("simulate", "--integrator", "native", "--quiet", "--json", "a/b/r.json",
                 "--csv", "a/c/r.csv", "--plot", "d/r.svg", cwd=tmp_path)
    result.assert_clean()
    assert result.code == 0, result.err
    assert tree(tmp_path) == ["a", "a/b", "a/b/r.json", "a/c", "a/c/r.csv", "d", "d/r.svg"]
