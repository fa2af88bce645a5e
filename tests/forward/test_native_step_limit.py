"""The native integrator's step limits: a ride that needs more steps than the record
holds (``RECORD_CAPACITY``, shared with scipy's budget) or than ``max_steps`` attempted
steps is a solver failure (exit 1) that says so, with no result and no file."""

from __future__ import annotations

import pytest
from _hostile import run, tree

import halfpipe_cli.forward.ride
from halfpipe_cli.errors import SolverError
from halfpipe_cli.forward.ride import NativeIntegrator
from halfpipe_cli.forward.simulation import ride, simulate
from halfpipe_cli.model.pumping import Pumping
from halfpipe_cli.model.ramps import QuarterPipe

#: tolerances that need more than 50 steps on the default ride
TIGHT = ("--rtol", "1e-12", "--atol", "1e-14")


def test_a_native_ride_longer_than_the_record_stops_with_a_message(monkeypatch):
    monkeypatch.setattr(halfpipe_cli.forward.ride, "RECORD_CAPACITY", 50)
    with pytest.raises(SolverError, match="took more than 50 steps"):
        simulate(integrator="native", rtol=1e-12, atol=1e-14)


def test_the_same_ride_within_the_limit_is_ridden(monkeypatch):
    monkeypatch.setattr(halfpipe_cli.forward.ride, "RECORD_CAPACITY", 5000)
    assert simulate(integrator="native", rtol=1e-12, atol=1e-14).ride.reached_lip


def test_a_runaway_native_ride_exits_1_and_saves_nothing(tmp_path, monkeypatch):
    monkeypatch.setattr(halfpipe_cli.forward.ride, "RECORD_CAPACITY", 50)
    result = run("simulate", "--integrator", "native", *TIGHT, "--json", "r.json",
                 "--csv", "r.csv", cwd=tmp_path)
    result.assert_clean()
    assert result.code == 1, result.err
    assert "took more than 50 steps" in result.err and "no result" not in result.out
    assert tree(tmp_path) == []


def test_the_attempted_step_budget_stops_a_native_ride_and_says_where():
    integrator = NativeIntegrator(max_steps=20)
    with pytest.raises(SolverError, match=r"native DOP853 failed \(the maximum number of "
                       r"steps was reached.*feet at"):
        ride(QuarterPipe(3.5, 0.0, 0.5), Pumping.named("stand-up"), "exact", v0=9.0,
             integrator=integrator)
