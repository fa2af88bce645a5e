"""A regression pin of the code's own output, guarding a refactor; not a physics check.

``pinned.json`` holds the numbers that a fixed set of commands gave when it was recorded
by ``tests/regression/record.py``: simulate on each preset and ramp kind with both
models (and the native integrator), two sweeps, derive's Taylor data, and the direct and
Euler–Lagrange optimisers. Each case is recomputed through the Python API and compared:
rides, sweeps and Taylor data to 1e-10 relative, the optimisers to 1e-7 (their iterates
amplify rounding); an absolute 1e-11 lets quantities that are rounding noise around zero
(the lip's x velocity, the exact model's energy drift) move. Booleans, counts, outcomes
and warning codes must be equal. The air height of a ride that does not leave at the
lip is not pinned (its definition is to change).

A failure here says the numbers moved, not that they are wrong: if the change was meant,
re-record (see record.py) and say why in the commit.
"""

from __future__ import annotations

import json

import pytest
from record import CASES, PINNED, compute, differences

PINS = json.loads(PINNED.read_text())


def test_every_case_is_pinned():
    assert sorted(PINS) == sorted(CASES)


@pytest.mark.parametrize("name", sorted(CASES))
def test_pinned_numbers(name):
    _, rtol = CASES[name]
    bad = differences(PINS[name], compute(name), rtol)
    assert not bad, f"{name}: {len(bad)} pinned numbers moved:\n" + "\n".join(bad[:20])


def test_the_comparison_can_fail():
    """The comparison sees a change in the 11th digit, a missing key and a new outcome."""
    pinned = {"a": 1.0, "b": "lip", "c": 2}
    assert differences(pinned, {"a": 1.0 + 2e-10, "b": "lip", "c": 2}, 1e-10)
    assert differences(pinned, {"a": 1.0, "b": "lip"}, 1e-10)
    assert differences(pinned, {"a": 1.0, "b": "left-ramp", "c": 2}, 1e-10)
    assert not differences(pinned, {"a": 1.0 + 1e-11, "b": "lip", "c": 2, "d": 0.0}, 1e-10)
