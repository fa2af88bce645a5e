"""Shared fixtures: the compiled model, SymPy reference evaluation, random points."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="session")
def model():
    """The compiled main module (built once into the user cache)."""
    from halfpipe_cli.native import load_model

    return load_model()


def run_cli(*args: str, env: dict | None = None, input: bytes | None = None,
            cwd: str | Path | None = None, timeout: float = 300) -> subprocess.CompletedProcess:
    """Run ``halfpipe ARGS`` in a subprocess, as a user would."""
    full_env = dict(os.environ)
    if env:
        full_env.update(env)
    return subprocess.run([sys.executable, "-m", "halfpipe_cli", *args], capture_output=True,
                          env=full_env, input=input, cwd=cwd or ROOT, timeout=timeout)


@pytest.fixture
def rng():
    return np.random.default_rng(20110214)
