"""A non-editable install finds its C sources and builds its module on first use; the
Makefile installs what each target needs into one .venv."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from tests.conftest import ROOT

#: What a copy of the tree to build from leaves out: git, environments, caches, outputs
#: and earlier build products.
NOT_SOURCES = shutil.ignore_patterns(".git", ".venv", "build", "dist", "*.egg-info",
                                     "__pycache__", ".hypothesis", ".pytest_cache",
                                     ".ruff_cache", "out")


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """The project's wheel, built once from a copy of the tree: a build writes build/ and
    *.egg-info into the directory it builds, which is then neither the repository nor
    shared by two builds at once (under pytest-xdist)."""
    work = tmp_path_factory.mktemp("wheel")
    shutil.copytree(ROOT, work / "source", ignore=NOT_SOURCES)
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
                    "--quiet", "-w", str(work), str(work / "source")], check=True, timeout=300)
    (built,) = work.glob("halfpipe-*.whl")
    return built


def test_wheel_ships_the_c_sources_presets_and_codegen(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    generated = {p.name for p in (ROOT / "generated").iterdir()}
    assert {f"halfpipe_cli/_generated/{n}" for n in generated} <= names
    csrc = ROOT / "halfpipe_cli/native/csrc"
    assert {f"halfpipe_cli/native/csrc/{p.name}" for p in csrc.iterdir()
            if p.suffix in (".c", ".h")} <= names
    assert "halfpipe_cli/config/presets/paper.toml" in names
    assert "codegen/torque.py" in names
    (metadata,) = [n for n in names if n.endswith(".dist-info/METADATA")]
    fields = zipfile.ZipFile(wheel).read(metadata).decode().splitlines()
    assert "License-Expression: MIT" in fields  # an SPDX expression (PEP 639)


def test_installed_copy_builds_and_derives_outside_the_repository(tmp_path, wheel):
    """Installed from the wheel (what pip installs from the tree, built once above) into a
    bare directory, with an empty cache: the first derive builds the module there."""
    site = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "--no-index",
                    "--quiet", "--target", str(site), str(wheel)], check=True, timeout=300)
    work = tmp_path / "elsewhere"
    work.mkdir()
    env = dict(os.environ, PYTHONPATH=str(site), HALFPIPE_CACHE_DIR=str(tmp_path / "cache"))
    probe = ("import halfpipe_cli, halfpipe_cli.native.build as n; "
             "print(halfpipe_cli.__file__); print(n.generated_dir())")
    where = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                           env=env, cwd=work, check=True).stdout.split()
    assert all(path.startswith(str(site)) for path in where), where
    result = subprocess.run([sys.executable, "-m", "halfpipe_cli", "derive", "--json", "-"],
                            capture_output=True, text=True, env=env, cwd=work, timeout=300)
    assert result.returncode == 0, result.stderr
    installed = json.loads(result.stdout)
    assert installed["generated"]["rederived"] is False
    from halfpipe_cli.design.derivation import derive

    assert installed["taylor"] == derive().to_dict()["taylor"]


#: A stand-in for ``python3``: ``-m venv DIR`` makes DIR/bin/python and DIR/bin/halfpipe
#: that only log their arguments, so that the Makefile's decisions can be watched.
FAKE_PYTHON = """#!/bin/sh
if [ "$1 $2" = "-m venv" ]; then
  mkdir -p "$3/bin"
  for tool in python halfpipe; do
    printf '#!/bin/sh\\necho "%s $*" >> "%s"\\n' "$tool" "$LOG" > "$3/bin/$tool"
    chmod +x "$3/bin/$tool"
  done
fi
"""


@pytest.mark.skipif(shutil.which("make") is None, reason="needs make")
def test_make_demo_installs_without_the_test_extra_and_test_adds_it(tmp_path):
    for name in ("Makefile", "pyproject.toml"):
        shutil.copy(ROOT / name, tmp_path / name)
    (tmp_path / "python").write_text(FAKE_PYTHON)
    (tmp_path / "python").chmod(0o755)
    log = tmp_path / "log"

    def make(*targets: str) -> list[str]:
        """The pip installs that ``make TARGETS`` runs."""
        log.write_text("")
        subprocess.run(["make", "-s", f"PYTHON={tmp_path / 'python'}", *targets],
                       cwd=tmp_path, env=dict(os.environ, LOG=str(log)), check=True,
                       capture_output=True, timeout=60)
        return [line.split()[-1] for line in log.read_text().splitlines()
                if " pip install " in line]

    assert make("demo") == ["."]  # the package alone
    assert make("test") == [".[test]"]  # the extra, into the same .venv
    assert make("demo") == [] and make("test") == []
    shutil.rmtree(tmp_path / ".venv")
    assert make("test") == [".", ".[test]"]
    assert make("demo") == []
    with (tmp_path / "pyproject.toml").open("a") as changed:
        changed.write("# a change\n")
    assert make("demo") == ["."]  # a new pyproject.toml: installed again
    assert make("test") == [".[test]"]
    stamps = sorted(p.name for p in (tmp_path / ".venv").glob(".installed-*"))
    assert len(stamps) == 2 and stamps[1] == f"{stamps[0]}-test"  # old stamps removed
