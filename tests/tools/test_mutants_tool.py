"""tools/mutants.py on a toy tree: a stale pattern is reported, a bug the tests see is
caught, one they miss survives, and the file is restored after each run."""

from __future__ import annotations

import importlib.util
import sys

import pytest

from tests.conftest import ROOT


@pytest.fixture(scope="module")
def mutants():
    spec = importlib.util.spec_from_file_location("mutants_tool", ROOT / "tools" / "mutants.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["mutants_tool"] = module
    spec.loader.exec_module(module)
    yield module
    sys.modules.pop("mutants_tool", None)


@pytest.fixture
def toy(tmp_path):
    (tmp_path / "toy.py").write_text("def double(x):\n    return 2 * x\n")
    (tmp_path / "test_toy.py").write_text(
        "from toy import double\n\ndef test_double():\n    assert double(3) == 6\n")
    return tmp_path


def test_every_listed_mutation_has_an_id_tests_and_a_real_change(mutants):
    ids = [m.id for m in mutants.MUTATIONS]
    assert len(ids) == len(set(ids)) >= 11
    assert all(m.tests and m.old != m.new and m.description for m in mutants.MUTATIONS)


def test_a_pattern_that_is_gone_or_repeated_is_reported(mutants, toy):
    def mutation(old):
        return mutants.Mutation("T", "toy", "toy.py", old, "x", ("test_toy.py",))
    assert mutants.check_patterns(toy, (mutation("return 2 * x"),)) == []
    (gone,) = mutants.check_patterns(toy, (mutation("return 3 * x"),))
    assert "occurs 0 times" in gone
    (repeated,) = mutants.check_patterns(toy, (mutation("x"),))
    assert "expected once" in repeated
    (missing,) = mutants.check_patterns(toy, (mutants.Mutation(
        "T", "toy", "nowhere.py", "a", "b", ("test_toy.py",)),))
    assert "does not exist" in missing


def test_caught_survived_and_restored(mutants, toy):
    original = (toy / "toy.py").read_text()
    seen = mutants.Mutation("T1", "off by one", "toy.py", "2 * x", "2 * x + 1",
                            ("test_toy.py",))
    missed = mutants.Mutation("T2", "same value", "toy.py", "2 * x", "x + x",
                              ("test_toy.py",))
    cache = toy / "cache"
    assert mutants.run_mutation(toy, cache, seen)[0] == "caught"
    assert mutants.run_mutation(toy, cache, missed)[0] == "SURVIVED"
    assert (toy / "toy.py").read_text() == original
