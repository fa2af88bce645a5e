"""The native cache: concurrent cold builds, tampering, unwritable caches, no compiler.

The cache code is the same for every module, so these tests run it on the one-function
probe module of ``_cache_helpers`` (``sqrt(x)``, compiled in about a second where the main
model takes ten or more), each build by a fresh process. The main model's own cold build
by processes released together is in tests/hostile/test_hostile_cache.py, its loading with
no compiler left in test_native_cache_paths.py, and its cold build into a private cache
in tests/cli/test_interrupt.py.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import ROOT, run_cli

#: Loads the probe module (once the file ``argv[1]`` exists, if given) and prints sqrt(2).
PROBE = (
    "import os, sys, time\n"
    "from halfpipe_cli.native.build import load\n"
    "from tests._cache_helpers import probe_spec\n"
    "while len(sys.argv) > 1 and not os.path.exists(sys.argv[1]):\n"
    "    time.sleep(0.001)\n"
    "print(repr(float(load(probe_spec()).lib.hp_probe_sqrt(2.0))))\n"
)
SQRT_2 = repr(math.sqrt(2.0))  # IEEE sqrt is correctly rounded: the same bits in C


def _start(cache: Path, extra_env: dict | None = None, go: Path | None = None
           ) -> subprocess.Popen:
    env = dict(os.environ, HALFPIPE_CACHE_DIR=str(cache), PYTHONPATH=str(ROOT))
    env.update(extra_env or {})
    return subprocess.Popen([sys.executable, "-c", PROBE, *([str(go)] if go else [])],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, cwd=ROOT)


def _builds(cache: Path) -> list[str]:
    log = cache / "builds.log"
    return log.read_text().splitlines() if log.exists() else []


def _module_files(cache: Path) -> list[Path]:
    return [p for p in cache.glob("*/_halfpipe_probe_*") if p.is_file()]


@pytest.mark.parametrize("processes", [4, 8])
def test_processes_on_a_cold_cache_all_succeed_and_build_once(tmp_path, processes):
    cache, go = tmp_path / "cache", tmp_path / "go"
    started = [_start(cache, go=go) for _ in range(processes)]
    go.touch()  # released together: they all find the cache cold
    results = [p.communicate(timeout=300) for p in started]
    codes = [p.returncode for p in started]
    assert codes == [0] * processes, [r[1].decode()[-2000:] for r in results]
    values = {r[0].decode().strip() for r in results}
    assert values == {SQRT_2}  # every process computed sqrt(2), with the one module
    assert len(_builds(cache)) == 1
    assert len(_module_files(cache)) == 1


def test_truncated_or_tampered_module_is_rebuilt(tmp_path):
    cache = tmp_path / "cache"
    first = _start(cache)
    out, err = first.communicate(timeout=300)
    assert first.returncode == 0, err.decode()
    assert out.decode().strip() == SQRT_2
    (module_file,) = _module_files(cache)
    data = module_file.read_bytes()
    module_file.write_bytes(data[: len(data) // 3])  # truncated
    second = _start(cache)
    out2, err2 = second.communicate(timeout=300)
    assert second.returncode == 0, err2.decode()
    assert out2 == out
    assert len(_builds(cache)) == 2
    (module_file,) = _module_files(cache)
    tampered = bytearray(module_file.read_bytes())
    tampered[len(tampered) // 2] ^= 0xFF  # same size, one byte altered
    module_file.write_bytes(bytes(tampered))
    third = _start(cache)
    out3, err3 = third.communicate(timeout=300)
    assert third.returncode == 0, err3.decode()
    assert out3 == out
    assert len(_builds(cache)) == 3
    # Damaged together with its hash record: the hash check passes, the import fails, and
    # the module is discarded and built again (with a warning), not an internal error.
    (module_file,) = _module_files(cache)
    module_file.write_bytes(b"not an ELF file")
    import hashlib

    (module_file.parent / "module.sha256").write_text(
        hashlib.sha256(b"not an ELF file").hexdigest() + "\n")
    fourth = _start(cache)
    out4, err4 = fourth.communicate(timeout=300)
    assert fourth.returncode == 0, err4.decode()
    assert out4 == out and "does not load" in err4.decode()
    assert len(_builds(cache)) == 4


def test_unwritable_cache_falls_back_to_a_private_one_with_a_warning(tmp_path):
    blocker = tmp_path / "not-a-directory"
    blocker.write_text("a regular file where the cache directory should be")
    process = _start(blocker / "cache")
    out, err = process.communicate(timeout=300)
    assert process.returncode == 0, err.decode()
    assert "not writable" in err.decode()
    assert "private temporary cache" in err.decode()
    assert out.decode().strip() == SQRT_2


def test_a_module_built_earlier_loads_when_the_compiler_is_gone(tmp_path):
    cache = tmp_path / "cache"
    first = _start(cache)
    out, err = first.communicate(timeout=300)
    assert first.returncode == 0, err.decode()
    assert out.decode().strip() == SQRT_2
    second = _start(cache, {"CC": "/nonexistent/bin/cc"})
    out2, err2 = second.communicate(timeout=300)
    assert second.returncode == 0, err2.decode()
    assert out2 == out and len(_builds(cache)) == 1


def test_no_compiler_gives_a_clear_message(tmp_path):
    result = run_cli("derive", "--quiet", env={"HALFPIPE_CACHE_DIR": str(tmp_path / "c"),
                                               "CC": "/nonexistent/bin/cc"})
    assert result.returncode == 1
    message = result.stderr.decode()
    assert "no C compiler found" in message and "apt-get install gcc" in message
    assert "Traceback" not in message
    unreadable = run_cli("derive", "--quiet", env={"HALFPIPE_CACHE_DIR": str(tmp_path / "d"),
                                                   "CC": 'gcc -DX"'})
    assert unreadable.returncode == 1
    assert b"cannot be read" in unreadable.stderr and b"Traceback" not in unreadable.stderr


def test_a_read_only_cache_with_a_valid_module_is_used_as_it_is(tmp_path, monkeypatch, model):
    """Read-only simulated by refusing every write under the cache (permission bits do not
    stop root, who runs CI): the valid module there is loaded, with no fallback and no
    build."""
    import warnings

    from _cache_helpers import copy_built_module, main_spec, refuse_writes_under

    from halfpipe_cli.native import build as native
    cache = tmp_path / "cache"
    entry = copy_built_module(cache)
    monkeypatch.setenv("HALFPIPE_CACHE_DIR", str(cache))
    monkeypatch.setattr(native, "_LOADED", {})
    native.cache_dir.cache_clear()
    monkeypatch.setattr(native, "_compile", lambda *a: pytest.fail("the module was rebuilt"))
    refuse_writes_under(monkeypatch, cache)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # a fallback warning would fail the test
            module = native.load(main_spec())
    finally:
        native.cache_dir.cache_clear()
    assert Path(module.__file__).parent == entry
    point = [0.3, 0.2, 0.05, 0.9, 0.1, 0.02, 6.0]
    loaded = native.NativeModel(module, native.module_manifest(module))
    assert list(loaded.function("forward_exact")(point, [9.81])) == list(
        model.function("forward_exact")(point, [9.81]))
    assert sorted(p.name for p in cache.iterdir()) == [entry.name]  # nothing written
