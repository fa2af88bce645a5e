"""A non-editable install finds its C sources and builds its module on first use."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import zipfile

from tests.conftest import ROOT


def test_wheel_ships_the_c_sources_presets_and_codegen(tmp_path):
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
                    "--quiet", "-w", str(tmp_path), str(ROOT)], check=True, timeout=300)
    (wheel,) = tmp_path.glob("halfpipe-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    generated = {p.name for p in (ROOT / "generated").iterdir()}
    assert {f"halfpipe_cli/_generated/{n}" for n in generated} <= names
    assert {f"halfpipe_cli/csrc/{p.name}" for p in (ROOT / "halfpipe_cli/csrc").iterdir()
            if p.suffix in (".c", ".h")} <= names
    assert "halfpipe_cli/presets/paper.toml" in names
    assert "codegen/torque.py" in names


def test_installed_copy_builds_and_derives_outside_the_repository(tmp_path):
    site = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "--no-build-isolation",
                    "--quiet", "--target", str(site), str(ROOT)], check=True, timeout=300)
    work = tmp_path / "elsewhere"
    work.mkdir()
    env = dict(os.environ, PYTHONPATH=str(site), HALFPIPE_CACHE_DIR=str(tmp_path / "cache"))
    probe = ("import halfpipe_cli, halfpipe_cli.native as n; "
             "print(halfpipe_cli.__file__); print(n.generated_dir())")
    where = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                           env=env, cwd=work, check=True).stdout.split()
    assert all(path.startswith(str(site)) for path in where), where
    result = subprocess.run([sys.executable, "-m", "halfpipe_cli", "derive", "--json", "-"],
                            capture_output=True, text=True, env=env, cwd=work, timeout=300)
    assert result.returncode == 0, result.stderr
    installed = json.loads(result.stdout)
    assert installed["generated"]["rederived"] is False
    from halfpipe_cli.derivation import derive

    assert installed["taylor"] == derive().to_dict()["taylor"]
