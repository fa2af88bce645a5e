"""Atomic output files: a reader never sees a half-written result.

Every writer goes to a temporary file ``.NAME.XXXXXXXX.tmp`` in the *same directory* as the
target, is flushed and ``fsync``-ed, and is then renamed over the target with
:func:`os.replace` (atomic on POSIX); the directory is ``fsync``-ed afterwards, best effort.
If anything fails before the rename, the temporary file is removed and an existing target is
left untouched.

A process killed with ``SIGKILL`` (or a power cut) cannot clean up: it may leave its
``.NAME.*.tmp`` file behind, but the target still holds either its complete old content or
does not exist. :func:`cleanup_stale_temps` removes such leftovers.

The result gets the permissions a plain ``open(path, "w")`` would give it: an existing
target keeps its mode; a new file gets ``0o666`` minus the umask. Symbolic links are followed:
the file a link points to is replaced, the link stays. Targets that exist but are not regular
files (``/dev/null``, a FIFO) cannot be renamed over and are written directly.
"""

from __future__ import annotations

import contextlib
import csv
import errno
import json
import math
import os
import stat
import sys
import tempfile
import time
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import IO, Any

from halfpipe_cli.errors import InputError, Parameter, about

__all__ = [
    "atomic_output",
    "atomic_write_bytes",
    "atomic_write_text",
    "check_writable",
    "cleanup_stale_temps",
    "to_jsonable",
    "write_json",
]

_TEMP_SUFFIX = ".tmp"
#: errno values of a write that the medium refused: reported like any unwritable target,
#: also when they come out of the caller's writes inside the with-block.
_WRITE_FAILURES = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EIO, errno.EROFS})

PathLike = str | os.PathLike[str]


def _umask() -> int:
    """Return the process umask without changing it (Linux), or by setting and restoring it."""
    try:
        with open("/proc/self/status", encoding="ascii") as status:
            for line in status:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)  # pragma: no cover - only where /proc is missing
    os.umask(mask)  # pragma: no cover
    return mask  # pragma: no cover


def _cannot_write(path: Path, what: str | None, reason: Any) -> InputError:
    """The error that ``path`` cannot be written, about ``what`` if given."""
    detail = f"cannot write '{path}': {reason}"
    return about(what, detail) if what else InputError(detail)


def _fsync_directory(directory: Path) -> None:
    """Flush a directory entry to disk; ignore systems and file systems that cannot."""
    try:
        descriptor = os.open(directory, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(descriptor)
    except OSError:
        pass
    finally:
        os.close(descriptor)


@contextlib.contextmanager
def atomic_output(
    path: PathLike,
    mode: str = "w",
    *,
    encoding: str = "utf-8",
    newline: str | None = None,
    what: str | None = None,
) -> Iterator[IO[Any]]:
    """Open a file that replaces ``path`` atomically when the ``with`` block succeeds.

    Parameters
    ----------
    path
        The target file. Missing parent directories are created.
    mode
        ``"w"`` for text or ``"wb"`` for bytes.
    encoding, newline
        As for :func:`open`, text mode only.
    what
        What the path is, for messages: an API parameter (``Parameter("json")``, which
        the CLI names by its flag) or a label.

    Yields
    ------
    file object
        Write to it; do not rename it. Closing it early is allowed.

    Raises
    ------
    InputError
        If the directory cannot be created, or the file cannot be written or put in place.
        Exceptions raised inside the ``with`` block propagate unchanged, except write
        failures of the medium (no space left, quota, file too large, I/O error, read-only
        file system), which become this InputError; in every failure the temporary file is
        removed and an old target is untouched.
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_output mode must be 'w' or 'wb', not {mode!r}")
    target = Path(os.path.realpath(path)) if os.path.islink(path) else Path(path)
    existing = _existing_target(target, what)
    options = _text_options(mode, encoding, newline)
    if existing is not None and not stat.S_ISREG(existing.st_mode):
        # /dev/null, a FIFO, a terminal: renaming over it would destroy it; write through.
        yield from _write_through(target, mode, options, what)
        return
    file_mode = stat.S_IMODE(existing.st_mode) if existing else 0o666 & ~_umask()
    yield from _write_and_replace(target, mode, options, file_mode, what)
    _fsync_directory(target.parent)


def _existing_target(target: Path, what: str | None) -> os.stat_result | None:
    """The target's status (None if it does not exist); InputError for a directory or a
    path that cannot be looked at."""
    try:
        existing = target.stat()
    except FileNotFoundError:
        return None
    except OSError as error:  # e.g. a parent is a regular file
        check_writable(target, what or "output")
        raise _cannot_write(target, what, error.strerror or error) from None
    if stat.S_ISDIR(existing.st_mode):
        raise _cannot_write(target, what, "it is a directory")
    return existing


def _write_through(target: Path, mode: str, options: dict[str, Any],
                   what: str | None) -> Iterator[IO[Any]]:
    """Write straight into a target that is not a regular file."""
    in_body = False
    try:
        with open(target, mode, **options) as special:
            in_body = True
            yield special
            in_body = False
    except OSError as error:
        if in_body and error.errno not in _WRITE_FAILURES:
            raise
        raise _cannot_write(target, what, error.strerror or error) from None


def _temporary_beside(target: Path, what: str | None) -> tuple[int, Path]:
    """A new temporary file in the target's directory (created if missing)."""
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        descriptor, temporary_name = tempfile.mkstemp(
            dir=target.parent, prefix=f".{target.name}.", suffix=_TEMP_SUFFIX
        )
    except OSError as error:
        check_writable(target, what or "output")  # raises with the precise reason if it can
        raise _cannot_write(target, what, error.strerror or error) from None
    return descriptor, Path(temporary_name)


def _write_and_replace(target: Path, mode: str, options: dict[str, Any], file_mode: int,
                       what: str | None) -> Iterator[IO[Any]]:
    """Write a temporary file beside the target, sync it and rename it over the target;
    on any failure remove it and leave the target as it was."""
    descriptor, temporary = _temporary_beside(target, what)
    in_body = False  # whether an exception comes from the caller's with-block
    try:
        try:
            os.fchmod(descriptor, file_mode)  # mkstemp creates 0o600
            stream = os.fdopen(descriptor, mode, **options)
        except BaseException:
            os.close(descriptor)
            raise
        with stream:
            in_body = True
            yield stream
            in_body = False
            _flush_and_sync(stream, temporary)
        os.replace(temporary, target)
    except BaseException as error:
        with contextlib.suppress(OSError):
            temporary.unlink()
        if isinstance(error, OSError) and (not in_body or error.errno in _WRITE_FAILURES):
            raise _cannot_write(target, what, error.strerror or error) from None
        raise


def _text_options(mode: str, encoding: str, newline: str | None) -> dict[str, Any]:
    return {} if "b" in mode else {"encoding": encoding, "newline": newline}


def _flush_and_sync(stream: IO[Any], temporary: Path) -> None:
    """Push the data of ``stream`` to the disk, even if the caller closed it."""
    if not stream.closed:
        stream.flush()
        os.fsync(stream.fileno())
        return
    descriptor = os.open(temporary, os.O_RDONLY)
    try:
        os.fsync(descriptor)
    finally:
        os.close(descriptor)


def atomic_write_bytes(path: PathLike, data: bytes, *, what: str | None = None) -> None:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_output`)."""
    with atomic_output(path, "wb", what=what) as stream:
        stream.write(data)


def atomic_write_text(
    path: PathLike, text: str, *, encoding: str = "utf-8", what: str | None = None
) -> None:
    """Write ``text`` to ``path`` atomically (see :func:`atomic_output`)."""
    with atomic_output(path, "w", encoding=encoding, what=what) as stream:
        stream.write(text)


def check_writable(path: PathLike, what: str) -> None:
    """Check, before any expensive work, that an output can be written to ``path``.

    Nothing is created: a missing directory is only checked for the nearest existing
    ancestor (it must be a writable directory). An existing directory is probed by creating
    and removing a temporary file, which also catches read-only file systems.

    Parameters
    ----------
    path
        The output path; ``"-"`` means standard output and is always fine.
    what
        What the path is: an API parameter (``Parameter("json")``) or a label.

    Raises
    ------
    InputError
        Naming ``what`` and the reason.
    """
    if str(path) == "-":
        return
    if str(path) == "":
        raise about(what, "the output path is empty")
    try:
        _check_writable(Path(path), what)
    except OSError as error:  # e.g. a directory on the way that may not be searched
        raise about(what, f"cannot write '{path}': {error.strerror or error}") from None


def _check_writable(path: Path, what: str) -> None:
    target = Path(os.path.realpath(path)) if os.path.islink(path) else path
    if target.is_dir():
        raise about(what, f"'{path}' is a directory")
    if target.exists() and not target.is_file():
        if not os.access(target, os.W_OK):
            raise about(what, f"'{path}' is not writable")
        return
    ancestor = target.parent
    while not ancestor.exists():
        if ancestor.is_symlink():  # dangling link: nothing can be created through it
            raise about(what, f"cannot create '{path}': '{ancestor}' is a broken link")
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise about(what, f"cannot create '{path}': '{ancestor}' is not a directory")
    if ancestor != target.parent:
        if not os.access(ancestor, os.W_OK | os.X_OK):
            raise about(what, f"cannot create '{path}': directory '{ancestor}' is not writable"
            )
        return
    try:
        descriptor, probe = tempfile.mkstemp(dir=ancestor, prefix=f".{target.name}.",
                                             suffix=_TEMP_SUFFIX)
    except OSError as error:
        raise about(what, f"cannot write '{path}': directory '{ancestor}' is not writable "
            f"({error.strerror})"
        ) from None
    os.close(descriptor)
    with contextlib.suppress(OSError):
        os.unlink(probe)


def cleanup_stale_temps(directory: PathLike, *, older_than: float = 3600.0) -> list[Path]:
    """Remove temporary files that a killed writer left in ``directory``.

    Parameters
    ----------
    directory
        The directory of the outputs.
    older_than
        Only files not modified for this many seconds are removed, so that a write in
        progress in another process is left alone.

    Returns
    -------
    list of Path
        The files removed.
    """
    removed: list[Path] = []
    deadline = time.time() - older_than
    try:
        entries = list(Path(directory).iterdir())
    except OSError:
        return removed
    for entry in entries:
        name = entry.name
        # ".NAME.XXXXXXXX.tmp" as made by tempfile.mkstemp(prefix=".NAME.", suffix=".tmp")
        if not (name.startswith(".") and name.endswith(_TEMP_SUFFIX) and name.count(".") >= 3):
            continue
        try:
            info = entry.lstat()
            if stat.S_ISREG(info.st_mode) and info.st_mtime <= deadline:
                entry.unlink()
                removed.append(entry)
        except OSError:
            continue
    return removed


def to_jsonable(value: object) -> object:
    """Convert ``value`` to plain JSON types.

    NumPy scalars and arrays become numbers and lists; tuples become lists; NaN and
    infinities become ``None`` (JSON has no representation for them, and ``null`` is what
    most readers expect); dict keys keep their insertion order. Other types are left for
    :func:`json.dumps` to reject.
    """
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if value is None or isinstance(value, (bool, int, str)):
        return value
    if isinstance(value, dict):
        return {_json_key(key): to_jsonable(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(item) for item in value]
    numpy = sys.modules.get("numpy")  # no NumPy objects can exist unless NumPy is loaded
    if numpy is not None:
        if isinstance(value, numpy.ndarray):
            return to_jsonable(value.tolist())
        if isinstance(value, numpy.generic):
            return to_jsonable(value.item())
    return value


def _json_key(key: object) -> object:
    numpy = sys.modules.get("numpy")
    if numpy is not None and isinstance(key, numpy.generic):
        return key.item()
    return key


@contextlib.contextmanager
def output_text(path_or_dash: PathLike, *, newline: str | None = None,
                what: str | None = None) -> Iterator[IO[str]]:
    """A text stream to ``path_or_dash``: standard output for ``"-"``, otherwise
    :func:`atomic_output` (the file appears only when the ``with`` block succeeds)."""
    if str(path_or_dash) == "-":
        yield sys.stdout
        sys.stdout.flush()
        return
    with atomic_output(path_or_dash, "w", newline=newline, what=what) as stream:
        yield stream


def write_rows_csv(path_or_dash: PathLike, columns: Sequence[str],
                   rows: Iterable[Sequence[Any]]) -> None:
    """A table as CSV: a header of ``columns``, then ``rows`` (floats by ``repr``, so
    they read back bit for bit; ``None`` as an empty cell); ``-`` for standard output,
    files atomically."""
    with output_text(path_or_dash, newline="", what=Parameter("csv")) as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(columns)
        for row in rows:
            writer.writerow(["" if v is None else repr(v) if isinstance(v, float) else v
                             for v in row])


def write_json(path_or_dash: PathLike, obj: object, *, what: str = Parameter("json")) -> None:
    """Write ``obj`` as JSON to a file (atomically) or, for ``"-"``, to standard output.

    The text is ``json.dumps(to_jsonable(obj), indent=2, allow_nan=False)`` plus a trailing
    newline: NaN and infinities are written as ``null`` (see :func:`to_jsonable`).

    Parameters
    ----------
    path_or_dash
        The output file, or ``"-"`` for standard output.
    obj
        Dicts, lists, numbers, strings, booleans, ``None`` and NumPy values.
    what
        The option the path came from, used in messages.
    """
    text = json.dumps(to_jsonable(obj), indent=2, allow_nan=False) + "\n"
    with output_text(path_or_dash, what=what) as stream:
        stream.write(text)


def csv_rows(text: str, source: str) -> list[list[str]]:
    """The rows of a CSV input file's ``text``, cells stripped: a byte-order mark, blank
    lines and lines starting with ``#`` (comments) are dropped; InputError if unreadable."""
    import csv
    import io

    lines = [line for line in io.StringIO(text.removeprefix("\ufeff"))
             if line.strip() and not line.lstrip().startswith("#")]
    try:
        rows = list(csv.reader(lines))
    except csv.Error as exc:
        raise InputError(f"{source}: not a readable CSV file ({exc})") from None
    return [[cell.strip() for cell in row] for row in rows if any(c.strip() for c in row)]
