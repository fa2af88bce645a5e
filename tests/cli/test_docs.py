"""The Python examples of README.md and docs/*.md run as printed (our own text, not user
input), and what they compute agrees with the CLI's JSON where they say it does."""

from __future__ import annotations

import re

import pytest

from tests.conftest import ROOT

BLOCK = re.compile(r"^```python\n(.*?)^```", re.S | re.M)
DOCUMENTS = ["README.md", *sorted(p.relative_to(ROOT).as_posix()
                                  for p in (ROOT / "docs").glob("*.md"))]
EXAMPLES = [(name, index, code) for name in DOCUMENTS
            for index, code in enumerate(BLOCK.findall((ROOT / name).read_text("utf-8")))]


def test_there_are_examples_to_run():
    assert {name for name, _, _ in EXAMPLES} >= {"README.md", "docs/optimise.md",
                                                 "docs/variational.md"}


@pytest.mark.parametrize(("name", "index", "code"), EXAMPLES,
                         ids=[f"{name}#{index}" for name, index, _ in EXAMPLES])
def test_python_example_runs(name, index, code):
    namespace: dict = {}
    exec(compile(code, f"{name} example {index}", "exec"), namespace)  # noqa: S102
    if name == "README.md":
        # The surveyed quarter pipe rides like the analytic one it samples.
        from halfpipe_cli import simulate
        surveyed = namespace["ride_once"](namespace["designed"],
                                          namespace["Pumping"].named("stand-up"), "exact",
                                          v0=9.0)
        analytic = simulate(v0=9.0, vert=0.0)
        assert surveyed.exit.speed == pytest.approx(analytic.ride.exit.speed, rel=1e-3)
    if name == "docs/variational.md":
        assert namespace["data"]["converged"] is True
