"""Tests of the atomic output writers :mod:`halfpipe_cli.report.io`."""

from __future__ import annotations

import contextlib
import json
import math
import os
import signal
import stat
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from halfpipe_cli.errors import InputError
from halfpipe_cli.report import io as io_module
from halfpipe_cli.report.io import (
    atomic_output,
    atomic_write_bytes,
    atomic_write_text,
    check_writable,
    cleanup_stale_temps,
    to_jsonable,
    write_json,
)

REPO_ROOT = Path(__file__).resolve().parents[2]
IS_ROOT = hasattr(os, "geteuid") and os.geteuid() == 0


@contextlib.contextmanager
def umask(mask: int) -> Iterator[None]:
    old = os.umask(mask)
    try:
        yield
    finally:
        os.umask(old)


def temporaries(directory: Path, name: str) -> list[Path]:
    return sorted(directory.glob(f".{name}.*.tmp"))


# --------------------------------------------------------------------------------------
# Atomic replacement


def test_atomic_write_text_and_bytes_write_the_content(tmp_path: Path) -> None:
    atomic_write_text(tmp_path / "a.txt", "héllo\n")
    atomic_write_bytes(tmp_path / "b.bin", b"\x00\xff")
    assert (tmp_path / "a.txt").read_bytes() == "héllo\n".encode()
    assert (tmp_path / "b.bin").read_bytes() == b"\x00\xff"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt", "b.bin"]


def test_existing_file_is_replaced(tmp_path: Path) -> None:
    target = tmp_path / "out.csv"
    target.write_text("old\n")
    with atomic_output(target) as stream:
        stream.write("new\n")
        assert target.read_text() == "old\n"  # nothing visible before the with-block ends
    assert target.read_text() == "new\n"
    assert temporaries(tmp_path, "out.csv") == []


def test_an_exception_mid_write_keeps_the_old_file(tmp_path: Path) -> None:
    target = tmp_path / "out.json"
    target.write_text("complete old content\n")
    with pytest.raises(RuntimeError, match="boom"), atomic_output(target, "wb") as stream:
        stream.write(b"partial new cont")
        stream.flush()
        raise RuntimeError("boom")  # the caller's exception propagates unchanged
    assert target.read_text() == "complete old content\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.json"]


def test_an_exception_mid_write_leaves_no_new_file(tmp_path: Path) -> None:
    target = tmp_path / "new.json"
    with pytest.raises(KeyboardInterrupt), atomic_output(target) as stream:
        stream.write("partial")
        raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []


def test_an_os_error_of_the_caller_is_not_rewritten(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="caller"), atomic_output(tmp_path / "x"):
        raise FileNotFoundError("caller")
    assert list(tmp_path.iterdir()) == []


def test_a_failing_rename_is_an_input_error_and_keeps_the_old_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    target = tmp_path / "out.txt"
    target.write_text("old")

    def refuse(source: object, destination: object) -> None:
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(io_module.os, "replace", refuse)
    with pytest.raises(InputError, match=r"^--out: cannot write '.*out\.txt': Permission denied"):
        atomic_write_text(target, "new", what="--out")
    assert target.read_text() == "old"
    assert temporaries(tmp_path, "out.txt") == []


def test_data_and_directory_are_synced(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    synced: list[str] = []
    real_fsync = os.fsync

    def record(descriptor: int) -> None:
        synced.append("directory" if stat.S_ISDIR(os.fstat(descriptor).st_mode) else "file")
        real_fsync(descriptor)

    monkeypatch.setattr(io_module.os, "fsync", record)
    atomic_write_text(tmp_path / "x.txt", "data")
    assert synced == ["file", "directory"]


@pytest.mark.parametrize(("mask", "expected"), [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_a_new_file_gets_the_permissions_of_a_plain_open(
    tmp_path: Path, mask: int, expected: int
) -> None:
    with umask(mask):
        atomic_write_text(tmp_path / "new.txt", "x")
        with open(tmp_path / "plain.txt", "w") as plain:
            plain.write("x")
    assert stat.S_IMODE((tmp_path / "new.txt").stat().st_mode) == expected
    assert stat.S_IMODE((tmp_path / "plain.txt").stat().st_mode) == expected


def test_umask_is_read_without_being_changed() -> None:
    with umask(0o027):
        assert io_module._umask() == 0o027
        assert os.umask(0o027) == 0o027


def test_an_existing_file_keeps_its_permissions(tmp_path: Path) -> None:
    target = tmp_path / "keep.txt"
    target.write_text("old")
    target.chmod(0o640)
    atomic_write_text(target, "new")
    assert stat.S_IMODE(target.stat().st_mode) == 0o640
    assert target.read_text() == "new"


def test_parent_directories_are_created(tmp_path: Path) -> None:
    target = tmp_path / "a" / "b" / "c" / "out.json"
    atomic_write_text(target, "{}\n")
    assert target.read_text() == "{}\n"


def test_a_symbolic_link_is_followed(tmp_path: Path) -> None:
    real = tmp_path / "real.txt"
    real.write_text("old")
    link = tmp_path / "link.txt"
    link.symlink_to(real)
    atomic_write_text(link, "new")
    assert link.is_symlink()
    assert real.read_text() == "new"


def test_a_fifo_is_written_through_not_replaced(tmp_path: Path) -> None:
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    received: list[bytes] = []
    reader = threading.Thread(target=lambda: received.append(fifo.read_bytes()))
    reader.start()
    atomic_write_text(fifo, "through the pipe")
    reader.join(timeout=10)
    assert received == [b"through the pipe"]
    assert stat.S_ISFIFO(fifo.lstat().st_mode)


def test_closing_the_stream_early_is_allowed(tmp_path: Path) -> None:
    target = tmp_path / "closed.txt"
    with atomic_output(target) as stream:
        stream.write("done")
        stream.close()
    assert target.read_text() == "done"


def test_invalid_targets_are_input_errors(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"^--plot: cannot write .*: it is a directory$"):
        atomic_write_text(tmp_path, "x", what="--plot")
    blocker = tmp_path / "file.txt"
    blocker.write_text("I am a file")
    with pytest.raises(InputError, match=r"^--plot: cannot create .*/file\.txt' is not a dir"):
        atomic_write_text(blocker / "sub" / "out.png", "x", what="--plot")
    with pytest.raises(InputError, match=r"not a directory"):
        atomic_write_text(blocker / "out.png", "x", what="--plot")
    assert blocker.read_text() == "I am a file"
    with pytest.raises(ValueError, match="mode"), atomic_output(tmp_path / "x", "a"):
        pass


# --------------------------------------------------------------------------------------
# check_writable


def test_check_writable_accepts_stdout_new_files_and_missing_directories(tmp_path: Path) -> None:
    check_writable("-", "--json")
    check_writable(tmp_path / "new.json", "--json")
    check_writable(tmp_path / "missing" / "deeper" / "new.json", "--json")
    assert list(tmp_path.iterdir()) == []  # checking creates nothing, not even the probe


def test_check_writable_rejects_a_directory(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"^--json: '.*' is a directory$"):
        check_writable(tmp_path, "--json")


def test_check_writable_rejects_a_path_below_a_regular_file(tmp_path: Path) -> None:
    blocker = tmp_path / "plain"
    blocker.write_text("")
    with pytest.raises(InputError, match=r"^--json: cannot create .*/plain' is not a directory"):
        check_writable(blocker / "out.json", "--json")
    with pytest.raises(InputError, match=r"/plain' is not a directory"):
        check_writable(blocker / "a" / "b" / "out.json", "--json")


def test_check_writable_rejects_an_empty_path() -> None:
    with pytest.raises(InputError, match=r"^--json: the output path is empty$"):
        check_writable("", "--json")


@pytest.mark.skipif(IS_ROOT, reason="root ignores permission bits")
def test_check_writable_rejects_a_read_only_directory(tmp_path: Path) -> None:
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    try:
        with pytest.raises(InputError, match=r"^--json: cannot write .*not writable"):
            check_writable(locked / "out.json", "--json")
        with pytest.raises(InputError, match=r"^--json: cannot create .*not writable"):
            check_writable(locked / "sub" / "out.json", "--json")
        with pytest.raises(InputError, match=r"^--json: cannot write"):
            atomic_write_text(locked / "out.json", "x", what="--json")
    finally:
        locked.chmod(0o755)


def test_check_writable_reports_a_refused_probe(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """What a read-only directory or file system looks like, also when running as root."""

    def refuse(*args: object, **kwargs: object) -> tuple[int, str]:
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(io_module.tempfile, "mkstemp", refuse)
    with pytest.raises(InputError, match=r"^--json: cannot write .*directory '.*' is not "
                                         r"writable \(Permission denied\)$"):
        check_writable(tmp_path / "out.json", "--json")
    monkeypatch.setattr(io_module.os, "access", lambda path, mode: False)
    with pytest.raises(InputError, match=r"^--json: cannot create .*directory '.*' is not "
                                         r"writable$"):
        check_writable(tmp_path / "sub" / "out.json", "--json")


# --------------------------------------------------------------------------------------
# JSON


def test_write_json_writes_indented_json_with_a_trailing_newline(tmp_path: Path) -> None:
    target = tmp_path / "result.json"
    data = {"zeta": 1, "alpha": [1.5, "two", None, True], "nested": {"b": 2, "a": 1}}
    write_json(target, data)
    text = target.read_text()
    assert text == json.dumps(data, indent=2) + "\n"
    assert list(json.loads(text)) == ["zeta", "alpha", "nested"]  # insertion order


def test_write_json_turns_nan_and_infinities_into_null(tmp_path: Path) -> None:
    target = tmp_path / "r.json"
    write_json(target, {"nan": math.nan, "inf": math.inf, "values": [1.0, -math.inf]})
    assert json.loads(target.read_text()) == {"nan": None, "inf": None, "values": [1.0, None]}
    assert "NaN" not in target.read_text() and "Infinity" not in target.read_text()


def test_write_json_converts_numpy_values(tmp_path: Path) -> None:
    target = tmp_path / "np.json"
    write_json(target, {
        "float32": np.float32(1.5),
        "int64": np.int64(7),
        "bool": np.bool_(True),
        "array": np.array([[1.0, np.nan], [np.inf, 2.0]]),
        "tuple": (np.float64(0.25), 3),
        np.int64(5): "numpy key",
    })
    assert json.loads(target.read_text()) == {
        "float32": 1.5, "int64": 7, "bool": True, "array": [[1.0, None], [None, 2.0]],
        "tuple": [0.25, 3], "5": "numpy key",
    }


def test_to_jsonable_leaves_unknown_types_for_json_to_reject() -> None:
    with pytest.raises(TypeError):
        json.dumps(to_jsonable({"x": object()}), allow_nan=False)


def test_write_json_dash_means_stdout(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                      monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    write_json("-", {"a": [1, 2]})
    assert capsys.readouterr().out == '{\n  "a": [\n    1,\n    2\n  ]\n}\n'
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------------------
# A writer killed with SIGKILL


CHILD = """
import sys, time
from halfpipe_cli.report.io import atomic_output
with atomic_output(sys.argv[1], "wb") as stream:
    for chunk in range(400):
        stream.write(bytes([65 + chunk % 26]) * 65536)
        stream.flush()
        if chunk == 3:
            print("writing", flush=True)
        time.sleep(0.005)
print("finished", flush=True)
"""


def kill_writer_mid_way(target: Path) -> None:
    environment = {**os.environ, "PYTHONPATH": str(REPO_ROOT)}
    with subprocess.Popen([sys.executable, "-c", CHILD, str(target)], stdout=subprocess.PIPE,
                          text=True, env=environment) as child:
        assert child.stdout is not None
        assert child.stdout.readline() == "writing\n"
        time.sleep(0.1)  # let it write some more
        child.send_signal(signal.SIGKILL)
        assert child.wait(timeout=30) == -signal.SIGKILL
        assert child.stdout.read() == ""  # it never got to the end


@pytest.mark.skipif(not hasattr(signal, "SIGKILL"), reason="needs POSIX signals")
def test_sigkill_mid_write_keeps_the_complete_old_file(tmp_path: Path) -> None:
    target = tmp_path / "big.bin"
    old = b"the complete old content\n" * 1000
    target.write_bytes(old)
    kill_writer_mid_way(target)
    assert target.read_bytes() == old
    leftovers = temporaries(tmp_path, "big.bin")
    assert len(leftovers) == 1  # SIGKILL cannot clean up: the stray temp file stays
    assert leftovers[0].stat().st_size >= 4 * 65536
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["big.bin", leftovers[0].name])
    assert cleanup_stale_temps(tmp_path, older_than=0) == leftovers
    assert sorted(p.name for p in tmp_path.iterdir()) == ["big.bin"]


@pytest.mark.skipif(not hasattr(signal, "SIGKILL"), reason="needs POSIX signals")
def test_sigkill_mid_write_creates_no_target(tmp_path: Path) -> None:
    target = tmp_path / "fresh.bin"
    kill_writer_mid_way(target)
    assert not target.exists()
    assert [p.name for p in tmp_path.iterdir()] == [p.name for p in temporaries(tmp_path,
                                                                                 "fresh.bin")]
    assert len(list(tmp_path.iterdir())) <= 1


def test_cleanup_stale_temps_only_removes_old_temporaries(tmp_path: Path) -> None:
    stale = tmp_path / ".out.json.k3j2h1g0.tmp"
    fresh = tmp_path / ".out.json.a1b2c3d4.tmp"
    keep = [tmp_path / "out.json", tmp_path / ".hidden", tmp_path / "x.tmp",
            tmp_path / ".config.tmp"]
    for path in [stale, fresh, *keep]:
        path.write_text("x")
    old = time.time() - 7200
    os.utime(stale, (old, old))
    (tmp_path / ".dir.abc.tmp").mkdir()
    os.utime(tmp_path / ".dir.abc.tmp", (old, old))
    assert cleanup_stale_temps(tmp_path) == [stale]
    assert fresh.exists() and all(path.exists() for path in keep)
    assert (tmp_path / ".dir.abc.tmp").is_dir()
    assert cleanup_stale_temps(tmp_path / "missing") == []
