"""Shared fixtures: the compiled model, SymPy reference evaluation, random points."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent


class HungError(Exception):
    """Raised by :func:`watchdog` when the guarded block has not finished in time."""


@contextlib.contextmanager
def watchdog(seconds: float, what: str):
    """Fail a block that hangs. Not a speed test: the limit is a generous multiple of
    the normal time, for work that would otherwise run for hours (a huge power, a ride
    of 10^11 steps); speed is measured in bench/, never asserted."""
    def hung(signum, frame):
        raise HungError(f"{what}: still running after {seconds:g} s")

    previous = signal.signal(signal.SIGALRM, hung)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


@pytest.fixture(scope="session")
def model():
    """The compiled main module (built once into the user cache)."""
    from halfpipe_cli.native.build import load_model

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
