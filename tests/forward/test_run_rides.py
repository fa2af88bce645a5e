"""The rides of a run's phases (forward/run_rides.py): the lean native ride of a prepared
phase against the full ride of simulate."""

from __future__ import annotations

import pytest


def test_a_phase_ridden_lean_is_the_full_ride():
    """The run's lean native ride of a phase (one prepared hp_ride, restarted) ends where
    simulate's full ride of the same start does: outcome, end state, works, peak load."""
    from halfpipe_cli.config.resolve import resolve_ride
    from halfpipe_cli.forward.run_rides import PhaseRider
    from halfpipe_cli.forward.runs import Pipe

    spec = resolve_ride("superpipe-run", integrator="native")
    pipe = Pipe.build(spec.ramp, 6.5)
    rider = PhaseRider(pipe.descent, spec.pumping, spec.snow(), 70.0, g=spec.g,
                       mass=spec.mass, integrator=spec.integrator(), t_max=60.0,
                       contact="unilateral")
    for v0, axial in ((3.0, 5.0), (9.0, 2.0)):  # the same prepared ride, twice
        lean, full = rider.ride(v0, axial), rider._full_ride(v0, axial)
        assert lean.outcome is full.outcome
        assert lean.y_end == pytest.approx(full.y_end, rel=1e-12, abs=1e-12)
        assert lean.t[-1] == pytest.approx(full.t[-1], rel=1e-12)
        assert lean.max_normal_load_g == pytest.approx(full.max_normal_load_g, rel=1e-12)
        assert lean.com_vx[-1] == pytest.approx(full.com_vx[-1], rel=1e-12, abs=1e-12)
