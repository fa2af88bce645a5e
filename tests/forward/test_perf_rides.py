"""Issue 5, correctness only: the compiled driver against scipy on several ramps and
pumping laws (events included), the located peak load, and RideProblem = ride()."""

from __future__ import annotations

import math

import numpy as np
import pytest

from halfpipe_cli.errors import SolverError
from halfpipe_cli.forward.batch import RideProblem
from halfpipe_cli.forward.ride import NativeIntegrator, PaperModel, ScipyIntegrator
from halfpipe_cli.forward.simulation import ride
from halfpipe_cli.model.pumping import Pumping
from halfpipe_cli.model.ramps import CurvatureRamp, CurveRamp, QuarterPipe, SplineRamp

PUMPS = {
    "constant": lambda: Pumping.named("none", {"h_const": 0.9}),
    "stand-up": lambda: Pumping.named("stand-up", {"h1": 0.7, "h2": 1.0, "y1": 0.0, "y2": 3.0}),
    "arctan": lambda: Pumping.named("paper", {"offset": 0.8, "amplitude": 0.2,
                                              "steepness": 3.0, "y_mid": 1.5}),
    "formula": lambda: Pumping.from_expression("0.75 + 0.1*tanh(y - 1) + 0.01*s"),
}


def _circle():
    angle = np.linspace(0.0, math.pi / 2, 30)
    return SplineRamp.from_points(3.0 * np.sin(angle) + angle, 3.0 * (1 - np.cos(angle)))


RAMPS = {
    "quarter-pipe": lambda: QuarterPipe(3.5, 1.0, 0.5),
    "blended": lambda: QuarterPipe(3.5, 1.0, 0.5, blend=0.3),
    "clothoid": lambda: CurvatureRamp([0.0, 1.0, 4.0], [[0.0], [0.0, 0.25]]),
    "spline": _circle,
    "curve": lambda: CurveRamp("u", "u**2/4", (0.0, 3.0)),
}


@pytest.mark.parametrize("pump", list(PUMPS))
@pytest.mark.parametrize("kind", list(RAMPS))
def test_native_driver_matches_scipy_events_included(kind, pump):
    ramp, pumping = RAMPS[kind](), PUMPS[pump]()
    # bilateral: the non-terminal leave event is located by both, and the ride goes on.
    kwargs = {"v0": 8.0, "contact": "bilateral"}
    a = ride(ramp, pumping, "exact", integrator=ScipyIntegrator(), **kwargs)
    b = ride(ramp, pumping, "exact", integrator=NativeIntegrator(), **kwargs)
    assert a.outcome is b.outcome
    # Step for step, up to a roundoff-decided accept/reject at a segment end (dop853.h).
    assert abs(a.statistics["nsteps"] - b.statistics["nsteps"]) <= 1
    for get in (lambda r: r.exit.speed, lambda r: r.exit.position[1], lambda r: r.pumping_work,
                lambda r: r.max_normal_load_g, lambda r: r.time_to_lip or r.trajectory.t[-1]):
        assert get(b) == pytest.approx(get(a), rel=1e-8, abs=1e-10)
    assert (a.left_ramp is None) == (b.left_ramp is None)
    if a.left_ramp is not None:
        assert b.left_ramp.time == pytest.approx(a.left_ramp.time, rel=1e-9)
        assert b.left_ramp.s == pytest.approx(a.left_ramp.s, rel=1e-9)


@pytest.mark.parametrize("integrator", [ScipyIntegrator(), NativeIntegrator()])
def test_peak_load_is_located_not_sampled(integrator):
    # The stand-up pushes hardest mid-transition: an interior maximum of lambda.
    result = ride(QuarterPipe(3.5, 0.0, 0.5), PUMPS["stand-up"](), "exact", v0=9.0,
                  integrator=integrator)
    tr = result.trajectory
    sampled = np.max(tr.normal_force) / (70.0 * 9.81)
    assert result.max_normal_load_g >= sampled
    assert result.max_normal_load_g == pytest.approx(sampled, rel=1e-4)
    # The located maximum is the true peak, not a sample: an independent solution of the
    # exact model on the arc (polar coordinates about its centre, rtol 1e-13; the peak is
    # mid-transition, and lambda = 0 on the vert with h constant there), evaluated on a
    # grid of 200001 times (2.6 us apart: the grid's own error is ~1e-10), peaks at the
    # same load (measured: 1.1e-11 relative, both integrators; the steps' samples miss it
    # by up to 1e-4).
    from tests.forward.test_oracles_more import circle_ride, stand_up

    arc = circle_ride(3.5, stand_up(0.7, 1.0, 0.0, 3.0), 9.0)
    fine = arc.at(np.linspace(0.0, arc.t_top, 200001))["load"] / 9.81
    peak = int(np.argmax(fine))
    assert 0 < peak < fine.size - 1                    # an interior maximum
    assert result.max_normal_load_g == pytest.approx(fine[peak], rel=1e-9)
    assert fine[peak] > sampled * (1 + 1e-9)           # the samples did miss it


def test_ride_problem_equals_ride_bit_for_bit():
    ramp, pumping = QuarterPipe(3.5, 0.0, 0.5), PUMPS["stand-up"]()
    problem = RideProblem(ramp, pumping, v0=9.0)
    for v0 in (7.0, 9.0, 11.0):
        reference = ride(ramp, pumping, "exact", v0=v0, integrator=NativeIntegrator())
        summary = problem.run(v0)
        assert summary.outcome == reference.outcome.value
        assert summary.exit_speed == reference.exit.speed
        assert summary.air_height == reference.exit.air_height
        assert summary.max_normal_load_g == reference.max_normal_load_g
        assert summary.pumping_work == reference.pumping_work
        assert summary.energy_drift == reference.energy_drift
        assert summary.time_to_lip == reference.time_to_lip
        assert summary.left_s == (reference.left_ramp.s if reference.left_ramp else None)
    table = problem.run_many(v0=[7.0, 9.0, 11.0])
    assert table.exit_speed.tolist() == [problem.run(v).exit_speed for v in (7.0, 9.0, 11.0)]
    assert set(problem.run().to_dict()) >= {"exit_speed", "max_normal_load_g", "outcome"}


def test_ride_problem_pump_parameters_and_faults():
    problem = RideProblem(QuarterPipe(3.5, 0.0, 0.5), PUMPS["stand-up"](), v0=9.0)
    table = problem.run_many(v0=[9.0, 9.0],
                             pump_parameters=np.array([[0.7, 1.0, 0.0, 3.0],
                                                       [0.7, 0.9, 0.0, 3.0]]))
    first = ride(QuarterPipe(3.5, 0.0, 0.5), PUMPS["stand-up"](), v0=9.0,
                 integrator=NativeIntegrator())
    assert table.exit_speed[0] == first.exit.speed
    assert table.exit_speed[1] != first.exit.speed
    with pytest.raises(Exception, match="parameters per ride"):
        problem.run_many(v0=[9.0], pump_parameters=np.zeros((1, 2)))
    # The paper model about a point on the CoM path is singular at once: run() raises,
    # run_many() reports the row.
    singular = RideProblem(QuarterPipe(3.5), PUMPS["constant"](), PaperModel((0.0, 0.9)),
                           v0=9.0)
    with pytest.raises(SolverError, match="(singular|non-finite).*no result was produced"):
        singular.run()
    table = singular.run_many(v0=[9.0])
    assert table.outcome[0] in ("singular", "non-finite")
    assert table.error[0].startswith(("the right-hand side became non-finite", "the paper"))
