"""Where the native cache lives ($HALFPIPE_CACHE_DIR, else $XDG_CACHE_HOME/halfpipe, else
~/.cache/halfpipe), and the private fallback cache of an unwritable one: used for the
build, with a warning, and removed when the process exits."""

from __future__ import annotations

import os
import subprocess
import sys
import warnings
from pathlib import Path

import pytest
from _cache_helpers import copy_built_module, main_spec, refuse_writes_under

from halfpipe_cli.native import build as native
from tests.conftest import ROOT


@pytest.fixture
def fresh_cache_dir():
    """cache_dir() is computed once per process: forget it before and after."""
    native.cache_dir.cache_clear()
    yield
    native.cache_dir.cache_clear()


def test_halfpipe_cache_dir_comes_first(monkeypatch, tmp_path):
    monkeypatch.setenv("HALFPIPE_CACHE_DIR", str(tmp_path / "mine"))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert native.configured_cache_dir() == tmp_path / "mine"


def test_xdg_cache_home_is_next(monkeypatch, tmp_path):
    monkeypatch.delenv("HALFPIPE_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert native.configured_cache_dir() == tmp_path / "xdg" / "halfpipe"


@pytest.mark.parametrize("xdg", [None, ""])   # unset, or set but empty (XDG: ignore it)
def test_then_the_home_directory(monkeypatch, tmp_path, xdg):
    monkeypatch.delenv("HALFPIPE_CACHE_DIR", raising=False)
    if xdg is None:
        monkeypatch.delenv("XDG_CACHE_HOME", raising=False)
    else:
        monkeypatch.setenv("XDG_CACHE_HOME", xdg)
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert native.configured_cache_dir() == tmp_path / "home" / ".cache" / "halfpipe"


def test_a_process_loads_its_module_from_xdg_cache_home(tmp_path, model):
    xdg = tmp_path / "xdg"
    entry = copy_built_module(xdg / "halfpipe")
    env = {k: v for k, v in os.environ.items() if k != "HALFPIPE_CACHE_DIR"}
    env.update(XDG_CACHE_HOME=str(xdg), PYTHONPATH=str(ROOT), CC="/nonexistent/cc")
    probe = ("from halfpipe_cli.native import build as native\n"
             "native.load_model()\n"
             "print(*[m.__file__ for m in native._LOADED.values()], sep='\\n')\n")
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, env=env,
                          cwd=ROOT, timeout=300)
    assert done.returncode == 0, done.stderr.decode()
    (loaded,) = done.stdout.decode().split()
    assert Path(loaded).parent == entry   # found there (with no compiler to build one)


def test_an_unwritable_cache_builds_in_a_private_one_removed_at_exit(
        tmp_path, monkeypatch, fresh_cache_dir, model):
    cache = tmp_path / "cache"
    cache.mkdir()
    built = native.build(main_spec())
    monkeypatch.setenv("HALFPIPE_CACHE_DIR", str(cache))
    refuse_writes_under(monkeypatch, cache)

    def compile_by_copying(spec, build_root):   # the build itself, without the compiler
        target = build_root / "build" / native._module_file(built, spec).name
        target.parent.mkdir(parents=True)
        target.write_bytes(native._module_file(built, spec).read_bytes())
        return target

    monkeypatch.setattr(native, "_compile", compile_by_copying)
    at_exit = []
    monkeypatch.setattr(native.atexit, "register",
                        lambda *call, **keywords: at_exit.append((call, keywords)))
    monkeypatch.setattr(native, "_PRIVATE_CACHES", [])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        directory = native.build(main_spec())
    (warning,) = [w for w in caught if "not writable" in str(w.message)]
    private = Path(str(warning.message).split("private temporary cache ")[1].split()[0])
    assert directory.parent == private and native._is_valid(directory, main_spec())
    assert not private.is_relative_to(cache) and list(cache.iterdir()) == []
    # Removed at exit, and by the CLI's own exit after Ctrl-C, through one function.
    assert at_exit == [((native.remove_private_caches,), {})]
    assert native._PRIVATE_CACHES == [private]
    native.remove_private_caches()
    assert not private.exists()


def test_the_private_cache_is_gone_after_the_process_exits(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("a regular file where the cache directory should be")
    env = dict(os.environ, HALFPIPE_CACHE_DIR=str(blocker / "cache"), PYTHONPATH=str(ROOT))
    probe = ("import warnings\nwarnings.simplefilter('ignore')\n"
             "from halfpipe_cli.native import build as native\n"
             "private = native.cache_dir()\n"
             "(private / 'something-built').write_text('x')\n"
             "print(private)\n")
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, env=env,
                          cwd=ROOT, timeout=120)
    assert done.returncode == 0, done.stderr.decode()
    private = Path(done.stdout.decode().strip())
    assert private.name.startswith("halfpipe-cache-") and not private.exists()
