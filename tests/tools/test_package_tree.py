"""The package tree: the public names at the top level, the subpackages by stage, and the
first release's flat module paths as aliases of the modules that replaced them."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

import halfpipe_cli

ROOT = Path(__file__).resolve().parents[2]

#: public name -> the module that defines it
PUBLIC = {
    "derive": "halfpipe_cli.design.derivation",
    "simulate": "halfpipe_cli.forward.simulation",
    "ride": "halfpipe_cli.forward.simulation",
    "sweep": "halfpipe_cli.forward.sweep",
    "RideProblem": "halfpipe_cli.forward.batch",
    "RideBatch": "halfpipe_cli.forward.batch",
    "optimise": "halfpipe_cli.design.optimisation",
    "resolve_ride": "halfpipe_cli.config.resolve",
    "RideSpec": "halfpipe_cli.config.resolve",
    "Pumping": "halfpipe_cli.model.pumping",
    "QuarterPipe": "halfpipe_cli.model.ramps",
    "CurvatureRamp": "halfpipe_cli.model.ramps",
    "SplineRamp": "halfpipe_cli.model.ramps",
}

#: the first release's module path -> the module it is now
FLAT_PATHS = {
    "halfpipe_cli.batch": "halfpipe_cli.forward.batch",
    "halfpipe_cli.ramps": "halfpipe_cli.model.ramps",
    "halfpipe_cli.pumping": "halfpipe_cli.model.pumping",
    "halfpipe_cli.simulation": "halfpipe_cli.forward.simulation",
}


@pytest.mark.parametrize("name, module", sorted(PUBLIC.items()))
def test_public_name_is_the_object_its_module_defines(name, module):
    defined = getattr(__import__(module, fromlist=[name]), name)
    assert getattr(halfpipe_cli, name) is defined
    assert name in halfpipe_cli.__all__


def test_unknown_top_level_name_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'simulat'"):
        halfpipe_cli.simulat  # noqa: B018


@pytest.mark.parametrize("old, new", sorted(FLAT_PATHS.items()))
def test_flat_module_path_is_its_new_module(old, new):
    assert __import__(old, fromlist=["_"]) is __import__(new, fromlist=["_"])


def test_flat_sweep_path_and_the_sweep_function_both_work():
    """``halfpipe_cli.sweep`` is a module path and a function: both keep working whichever
    is imported first (a fresh interpreter for each order)."""
    program = ("import halfpipe_cli.sweep as module\n"
               "from halfpipe_cli.sweep import sweep, rides_from_table\n"
               "from halfpipe_cli import sweep as top\n"
               "import halfpipe_cli.forward.sweep as new\n"
               "assert sweep is new.sweep and rides_from_table is new.rides_from_table\n"
               "assert callable(top) and callable(module)\n"
               "table = top(grid_axes=['v0=8:9:2'], workers=1)\n"
               "assert len(table.records()) == 2\n")
    done = subprocess.run([sys.executable, "-c", program], capture_output=True, text=True,
                          cwd=ROOT, timeout=300)
    assert done.returncode == 0, done.stderr


def test_each_stage_is_a_subpackage():
    stages = {p.parent.name for p in (ROOT / "halfpipe_cli").glob("*/__init__.py")}
    assert {"cli", "config", "native", "model", "forward", "design", "report"} <= stages
