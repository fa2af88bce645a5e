"""The native cache under contention and damage, beyond tests/native/test_native_cache.py.

That file runs the cache's build, lock and rebuild on a one-function probe module; here
8 processes wait behind a barrier and are released together on a cold cache, each
needing the main model *and* the same user formula, and the test checks that they really
overlapped (every one was released before the first finished). The C text cached for a user formula
(``sources/*.json``) is damaged and altered in every way that used to be trusted.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.conftest import ROOT

PROCESSES = 8
FORMULA = "0.8 + 0.05*tanh(y - 1.25)"
BARRIER = """
import os, sys, time
go = sys.argv[1]
while not os.path.exists(go):
    time.sleep(0.0005)
released = time.monotonic()
from halfpipe_cli.native.build import load_model
from halfpipe_cli.model.pumping import Pumping
value = load_model().function('forward_exact')([0.3, 0.2, 0.05, 0.9, 0.1, 0.02, 6.0], [9.81])[0]
h = Pumping.from_expression(sys.argv[2]).evaluate(2.0)[0]
print(repr(float(value)), repr([float(v) for v in h]), released, time.monotonic())
"""


def test_eight_processes_released_together_on_a_cold_cache_build_each_module_once(tmp_path):
    cache, go = tmp_path / "cache", tmp_path / "go"
    env = dict(os.environ, HALFPIPE_CACHE_DIR=str(cache), PYTHONPATH=str(ROOT))
    started = [subprocess.Popen([sys.executable, "-c", BARRIER, str(go), FORMULA],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env,
                                cwd=ROOT) for _ in range(PROCESSES)]
    time.sleep(0.3)  # all are spinning on the barrier
    go.touch()
    results = [process.communicate(timeout=300) for process in started]
    assert [p.returncode for p in started] == [0] * PROCESSES, [e.decode()[-2000:]
                                                               for _, e in results]
    lines = [out.decode().split() for out, _ in results]
    assert len({tuple(line[:-2]) for line in lines}) == 1  # the same numbers everywhere
    released = [float(line[-2]) for line in lines]
    finished = [float(line[-1]) for line in lines]
    assert max(released) < min(finished)  # they all wanted the cold cache at once
    builds = (cache / "builds.log").read_text().splitlines()
    assert sorted(line.split()[1].split("_")[0] for line in builds) == ["model", "pump"]
    assert len([p for p in cache.glob("*/_halfpipe_*") if p.is_file()]) == 2
    assert not list(cache.glob(".build-*")) and not list(cache.glob(".trash-*"))
    (text_cache,) = (cache / "sources").glob("hp_user_pump_*.json")
    assert "sha256" in json.loads(text_cache.read_text())


@pytest.fixture
def own_cache(tmp_path, monkeypatch):
    """A cache of this test's own (the text cache it damages is no other test's, also
    under pytest-xdist): the module is compiled there, or taken from this process's
    loaded modules, and its C text emitted there."""
    from halfpipe_cli.native.build import cache_dir

    monkeypatch.setenv("HALFPIPE_CACHE_DIR", str(tmp_path / "cache"))
    cache_dir.cache_clear()
    yield tmp_path / "cache"
    cache_dir.cache_clear()


def _text_cache(expression) -> Path:
    import codegen
    from halfpipe_cli.native.build import cache_dir

    # This codegen's text: caches of other codegen versions may sit beside it.
    path = (cache_dir() / "sources"
            / f"hp_user_pump_{expression.key[:16]}-{codegen.source_stamp()[:16]}.json")
    assert path.is_file()
    return path


def _altered_c(path: Path) -> str:
    cached = json.loads(path.read_text())
    (name,) = [n for n in cached["files"] if n.endswith(".c")]
    cached["files"][name] = cached["files"][name].replace("out[0] = ", "out[0] = 100 + ", 1)
    return json.dumps(cached)


@pytest.mark.parametrize("damage", ["{}", "[1]", "null", '{"files": {}, "functions": {}}',
                                    "truncated", "altered C, old digest", "no digest"])
def test_a_damaged_or_altered_text_cache_is_emitted_again(damage, own_cache):
    from halfpipe_cli.model.pumping import Pumping

    pumping = Pumping.from_expression("0.85 + 0.01*atan(y - 0.75)")
    expected = pumping.evaluate(1.0)
    path = _text_cache(pumping.expression)
    assert path.is_relative_to(own_cache)
    good = path.read_text()
    broken = {"truncated": good[: len(good) // 2],
              "altered C, old digest": _altered_c(path),
              "no digest": json.dumps({k: v for k, v in json.loads(_altered_c(path)).items()
                                       if k != "sha256"})}.get(damage, damage)
    path.write_text(broken)
    again = Pumping.from_expression("0.85 + 0.01*atan(y - 0.75)")
    assert (again.evaluate(1.0) == expected).all()  # not 100 + h: the edit was not compiled
    assert json.loads(path.read_text()) == json.loads(good)  # re-emitted as it was
