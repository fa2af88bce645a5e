"""Shared machinery of the hostile-input tests: an in-process CLI run, the canary, and the
one table type every verb's hostile inputs are listed in.

Running ``halfpipe_cli.cli.commands.main`` in-process is what a subprocess does minus interpreter
start-up and imports (about 0.2 s each): the same argument parsing, the same error
handler (``_run``), the same exit code and stderr text. Arguments are ``str`` exactly as
Python gives a process its ``argv``: undecodable bytes arrive as lone surrogates
(``b"\\xff"`` as ``"\\udcff"``); ``tests/hostile/test_hostile_cli.py`` checks that equivalence once
through a real subprocess with raw bytes.
"""

from __future__ import annotations

import ast
import builtins
import contextlib
import io
import sys
import tempfile
import warnings
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from unittest import mock

#: A file that any successful injection in these tests would create (never the test's cwd,
#: so that a relative path in a hostile formula cannot hide it).
CANARY = Path(tempfile.mkdtemp(prefix="halfpipe-hostile-canary-")) / "CANARY"
CANARY_TEXT = str(CANARY)

#: Hostile fragments that would create the canary if any of them were ever executed.
INJECTIONS = (
    f"__import__('os').system('touch {CANARY_TEXT}')",
    f"open('{CANARY_TEXT}', 'w')",
    f"exec(\"open('{CANARY_TEXT}', 'w')\")",
    f"eval(\"open('{CANARY_TEXT}', 'w')\")",
    f"().__class__.__base__.__subclasses__()[0]('{CANARY_TEXT}')",
    f"__builtins__.open('{CANARY_TEXT}', 'w')",
    f"(lambda: open('{CANARY_TEXT}', 'w'))()",
    f"[open('{CANARY_TEXT}', 'w') for _ in (1,)]",
    f"getattr(__import__('pathlib').Path('{CANARY_TEXT}'), 'touch')()",
    f"breakpoint() or open('{CANARY_TEXT}', 'w')",
)


@dataclass(frozen=True)
class Run:
    """The outcome of one CLI run."""

    code: int
    out: str
    err: str
    evaluated: tuple[str, ...] = ()  # eval/exec/compile calls whose source named the canary

    def assert_clean(self) -> None:
        """No traceback, no internal error, a known exit code, nothing executed."""
        assert self.code in (0, 1, 2), (self.code, self.err)
        assert "Traceback" not in self.err and "Traceback" not in self.out, self.err
        assert "internal error" not in self.err, self.err
        assert not self.evaluated, self.evaluated
        assert not CANARY.exists(), "an injection ran"
        if self.code:
            assert self.err.strip(), "an error exit must say why"


@contextlib.contextmanager
def _watch_code_execution() -> Iterator[list[str]]:
    """Record (and let through) every eval/exec/compile of source that names the canary."""
    seen: list[str] = []
    originals = {name: getattr(builtins, name) for name in ("eval", "exec", "compile")}

    def watch(name: str):
        real = originals[name]

        def watched(source, *args, **kwargs):
            text = source.decode(errors="replace") if isinstance(source, bytes) else source
            flags = args[2] if len(args) > 2 else kwargs.get("flags", 0)
            to_ast_only = name == "compile" and flags & ast.PyCF_ONLY_AST  # ast.parse
            if isinstance(text, str) and "CANARY" in text and not to_ast_only:
                seen.append(f"{name}({text[:80]!r})")
            if name != "compile" and not args and "globals" not in kwargs:
                caller = sys._getframe(1)  # eval/exec default to the caller's namespaces
                args = (caller.f_globals, caller.f_locals)
            return real(source, *args, **kwargs)

        return watched

    with contextlib.ExitStack() as stack:
        for name in originals:
            stack.enter_context(mock.patch.object(builtins, name, watch(name)))
        yield seen


def run(*args: str, cwd: str | Path | None = None, debug_raises: bool = False) -> Run:
    """``halfpipe ARGS`` in this process: its exit code, stdout and stderr.

    With ``--debug`` the CLI re-raises internal errors (to show the traceback);
    ``debug_raises`` lets such an exception through to the caller instead of failing the
    run. The project's own errors print their traceback and keep their exit code.
    """
    from halfpipe_cli.cli.commands import main

    out, err = io.StringIO(), io.StringIO()
    code: int | str | None = 0
    with contextlib.ExitStack() as stack:
        stack.enter_context(warnings.catch_warnings())  # main() rebinds showwarning
        if cwd is not None:
            stack.enter_context(contextlib.chdir(cwd))
        stack.enter_context(contextlib.redirect_stdout(out))
        stack.enter_context(contextlib.redirect_stderr(err))
        evaluated = stack.enter_context(_watch_code_execution())
        try:
            main(list(args))
        except SystemExit as exit_:
            code = exit_.code
        except Exception:
            if not debug_raises:
                raise
            code = "raised"
    return Run(code if isinstance(code, int) else -1 if code is None else code,
               out.getvalue(), err.getvalue(), tuple(evaluated))


@dataclass(frozen=True)
class Hostile:
    """One hostile or broken input: a command line and the files it reads.

    ``needles`` must all appear in stderr (the message names the problem); ``files`` are
    written into a fresh working directory first (``str`` as UTF-8, ``bytes`` as given).
    Rows for new verbs (``optimise``, ``sweep``) are added by appending to the table.
    """

    id: str
    args: tuple[str, ...]
    needles: tuple[str, ...]
    files: dict[str, str | bytes] = field(default_factory=dict)
    code: int = 2
    writes_nothing: bool = True  # no file other than ``files`` may appear in the cwd


def write_files(directory: Path, files: dict[str, str | bytes]) -> None:
    for name, content in files.items():
        path = directory / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(content if isinstance(content, bytes) else content.encode())


def tree(directory: Path) -> list[str]:
    return sorted(str(p.relative_to(directory)) for p in directory.rglob("*"))
