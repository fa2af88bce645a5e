"""Ctrl-C (SIGINT) through the CLI: every verb stops promptly, exits 130, ends its worker
processes and leaves no output file, complete or partial, behind.

Each run is a real ``halfpipe`` subprocess in its own session; the signal is sent once the
work is under way (the compiled module is mapped, a sweep's workers exist), to the whole
process group as a terminal's Ctrl-C does, or to the parent alone. The work is sized to
run for minutes, so that finishing it cannot pass for stopping; the limits below are
watchdogs, not speed tests.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.conftest import ROOT

pytestmark = pytest.mark.skipif(not hasattr(signal, "SIGINT") or not Path("/proc").is_dir(),
                                reason="needs POSIX signals and /proc")

#: A generous bound for "stopped at once": far below the minutes the work would take.
STOP_WATCHDOG = 20.0
#: How long the work may take to get under way (imports, the native module, the set-up).
START_WATCHDOG = 240.0


def _start(args: list[str], cwd: Path, **env: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "halfpipe_cli", *args], cwd=cwd,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            env={**os.environ, "PYTHONPATH": str(ROOT), **env},
                            start_new_session=True)


def _children(pid: int) -> dict[int, str]:
    """{pid: start time} of the processes whose parent is ``pid``."""
    found = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            stat = _stat(int(entry.name))
            if stat is not None and int(stat[1]) == pid:
                found[int(entry.name)] = stat[19]
    return found


def _stat(pid: int) -> list[str] | None:
    """The fields of /proc/PID/stat after the command name (state first), or None."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return text[text.rindex(")") + 2:].split()


def _alive(pid: int, started: str) -> bool:
    """Whether the process ``pid`` that started at ``started`` still runs (not a zombie)."""
    stat = _stat(pid)
    return stat is not None and stat[19] == started and stat[0] != "Z"


def _wait_for(condition, process: subprocess.Popen, what: str) -> None:
    deadline = time.monotonic() + START_WATCHDOG
    while not condition():
        assert process.poll() is None, (f"ended before {what}: "
                                        f"{process.stderr.read().decode()}")
        assert time.monotonic() < deadline, f"{what}: not after {START_WATCHDOG:g} s"
        time.sleep(0.05)


def _native_loaded(process: subprocess.Popen) -> bool:
    try:
        return "_halfpipe_model_" in Path(f"/proc/{process.pid}/maps").read_text()
    except OSError:
        return False


def _interrupt(process: subprocess.Popen, whom: str) -> tuple[int, str]:
    if whom == "group":
        os.killpg(process.pid, signal.SIGINT)
    else:
        process.send_signal(signal.SIGINT)
    try:
        code = process.wait(timeout=STOP_WATCHDOG)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        process.wait()
        pytest.fail(f"still running {STOP_WATCHDOG:g} s after SIGINT")
    return code, process.stderr.read().decode()


def _assert_interrupted(code: int, err: str, directory: Path) -> None:
    assert code == 130, err
    assert "halfpipe: interrupted" in err and "Traceback" not in err, err
    assert sorted(p.name for p in directory.iterdir()) == []  # no output, no temporary


@pytest.mark.parametrize("whom", ["group", "parent"])
def test_ctrl_c_in_a_sweep_ends_the_workers_and_exits_130(tmp_path, whom):
    out = tmp_path / "out"
    out.mkdir()
    # 400 000 rides on 2 workers: minutes of work.
    process = _start(["sweep", "--grid", "radius=3:5:100", "--grid", "v0=8:12:4000",
                      "--rtol", "1e-13", "--workers", "2", "--quiet",
                      "--csv", str(out / "rows.csv"), "--json", str(out / "rows.json")],
                     tmp_path)
    _wait_for(lambda: len(_children(process.pid)) >= 2, process, "the workers started")
    workers = _children(process.pid)
    time.sleep(0.5)  # the workers are riding their first chunks
    code, err = _interrupt(process, whom)
    _assert_interrupted(code, err, out)
    deadline = time.monotonic() + 10
    while any(_alive(pid, start) for pid, start in workers.items()):
        assert time.monotonic() < deadline, "a worker outlived the interrupted sweep"
        time.sleep(0.05)


def test_ctrl_c_in_simulate_exits_130_and_writes_nothing(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    # scipy with a 10 us step limit, both models: over a minute of integration.
    process = _start(["simulate", "--integrator", "scipy", "--model", "both", "--max-step",
                      "1e-5", "--quiet",
                      "--json", str(out / "ride.json"), "--csv", str(out / "ride.csv")],
                     tmp_path)
    _wait_for(lambda: _native_loaded(process), process, "the ride started")
    time.sleep(0.5)
    _assert_interrupted(*_interrupt(process, "group"), out)


def test_ctrl_c_in_optimise_exits_130_and_writes_nothing(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    # 400 random starts of the direct optimiser: minutes of work; each start reports a
    # line on stderr off a terminal, read here to know the optimiser is running.
    process = _start(["optimise", "--starts", "400", "--json", str(out / "design.json"),
                      "--csv", str(out / "design.csv")], tmp_path)
    deadline = time.monotonic() + START_WATCHDOG
    for line in process.stderr:
        if line.startswith(b"optimising: start 1/"):
            break
        assert time.monotonic() < deadline, "the optimiser did not start"
    else:
        pytest.fail(f"optimise ended before its first start: exit {process.wait()}")
    _assert_interrupted(*_interrupt(process, "group"), out)


def test_ctrl_c_removes_the_private_cache(tmp_path):
    """With the cache directory unusable the module is built into a private temporary
    cache; Ctrl-C's immediate exit removes it as an ordinary exit does."""
    out, temporary = tmp_path / "out", tmp_path / "tmp"
    out.mkdir()
    temporary.mkdir()
    blocker = tmp_path / "a-file"
    blocker.write_text("a regular file where the cache directory should be")
    process = _start(["simulate", "--model", "both", "--integrator", "scipy",
                      "--max-step", "1e-5", "--quiet", "--json", str(out / "ride.json")],
                     tmp_path, HALFPIPE_CACHE_DIR=str(blocker / "cache"),
                     TMPDIR=str(temporary))
    _wait_for(lambda: _native_loaded(process), process, "the ride started")
    private = [p for p in temporary.iterdir() if p.name.startswith("halfpipe-cache-")]
    assert len(private) == 1 and private[0].is_dir()  # the module was built there
    time.sleep(0.5)
    _assert_interrupted(*_interrupt(process, "group"), out)
    assert not private[0].exists()
