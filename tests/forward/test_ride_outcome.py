"""One Outcome enumeration for single rides and batches, read from the C driver's
statuses; a faulted ride says the same thing as a batch row and as an exception."""

from __future__ import annotations

import pytest

from halfpipe_cli.errors import SolverError
from halfpipe_cli.forward.ride import Outcome


def test_every_driver_status_has_one_outcome(model):
    lib = model.lib
    statuses = {"LIP": Outcome.LIP, "LEFT": Outcome.LEFT, "STALLED": Outcome.STALLED,
                "TIME_LIMIT": Outcome.TIME_LIMIT, "SINGULAR": Outcome.SINGULAR,
                "NONFINITE": Outcome.NONFINITE, "INTEGRATOR": Outcome.INTEGRATOR_FAILURE,
                "BAD_INPUT": Outcome.BAD_INPUT}
    for name, outcome in statuses.items():
        status = int(getattr(lib, f"HP_RIDE_{name}"))
        assert Outcome.from_status(status) is outcome
        assert outcome.is_fault == (status < 0)
    assert Outcome.INPUT_ERROR.is_fault
    assert Outcome.LIP == "lip" and f"{Outcome.LEFT}" == "left-ramp"  # plain strings


def test_a_fault_reads_the_same_in_a_batch_row_and_a_single_ride():
    from halfpipe_cli.forward.batch import RideProblem
    from halfpipe_cli.forward.ride import NativeIntegrator
    from halfpipe_cli.model.pumping import Pumping
    from halfpipe_cli.model.ramps import QuarterPipe

    problem = RideProblem(QuarterPipe(3.5), Pumping.named("none"), v0=9.0,
                          integrator=NativeIntegrator(rtol=1e-300, atol=1e-300))
    table = problem.run_many(v0=[9.0])
    assert table.outcome == [Outcome.INTEGRATOR_FAILURE]
    assert table.column("outcome") == ["integrator-failure"]
    with pytest.raises(SolverError) as raised:
        problem.run()
    assert raised.value.message.startswith(table.error[0])
    assert table.error[0].startswith("the native DOP853 failed")
