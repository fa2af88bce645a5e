"""RideProblem.run's summary of one row equals the batch table's, bit for bit.

``row_summary`` computes a single ride's numbers in floats, the same operations as
``SummaryTable``/``end_numbers`` on arrays; every outcome and both flights (closed form,
integrated with drag) are compared here, field by field (None where the table has NaN).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from halfpipe_cli.forward.batch import SUMMARY_COLUMNS, RideProblem
from halfpipe_cli.forward.ride import ExactModel, Outcome, Snow
from halfpipe_cli.model.pumping import Pumping
from halfpipe_cli.model.ramps import QuarterPipe

QUICK = "0.5 + 0.5*(atan(400*(y - 0.02))/pi + 0.5)"
SNOW = Snow(friction=0.05, drag_area=0.45, incline=18.0, axial_speed=6.0)
CASES = {
    "lip, bilateral, no peak": (dict(h=QUICK, contact="bilateral", peak=False), Outcome.LIP),
    "left the ramp": (dict(h=QUICK), Outcome.LEFT),
    "lip with peak": (dict(), Outcome.LIP),
    "stalled": (dict(v0=4.0, model=ExactModel(SNOW)), Outcome.STALLED),
    "time limit": (dict(t_max=0.2), Outcome.TIME_LIMIT),
    "lip, flight with drag": (dict(v0=11.0, model=ExactModel(SNOW)), Outcome.LIP),
}


def _problem(h=None, v0=9.0, model="exact", **kwargs) -> RideProblem:
    law = Pumping.from_expression(h) if h else Pumping.named("stand-up")
    return RideProblem(QuarterPipe(3.5, 0.0, 0.5), law, model, v0=v0, **kwargs)


@pytest.mark.parametrize("name", sorted(CASES))
def test_one_row_summary_equals_the_table(name):
    kwargs, outcome = CASES[name]
    problem = _problem(**kwargs)
    summary = problem.run()
    assert summary.outcome is outcome
    table = problem.batch.table(problem._row, v0=np.array([problem.v0]),
                                mass=np.array([problem.mass])).summary(0)
    for column in SUMMARY_COLUMNS:
        mine, theirs = getattr(summary, column), getattr(table, column)
        assert type(mine) is type(theirs), column
        if isinstance(mine, float):
            assert math.copysign(1, mine) == math.copysign(1, theirs), column
        assert mine == theirs, column
    if outcome is Outcome.LIP and kwargs.get("model") is not None:
        assert summary.distance_along_pipe > 0  # the flight with drag, integrated in C
    elif outcome is Outcome.LIP:
        # Frictionless: the flight's closed form, time 2 v_y / g.
        assert summary.air_time == pytest.approx(2 * summary.vertical_speed / 9.81, rel=1e-15)
