"""Library code names API parameters, never command-line flags: outside ``cli/`` no string
constant (docstrings aside, which may document the CLI) holds a ``--flag`` or builds one
(``"--" + name``), but for the few texts listed in :data:`ALLOWED` that are command lines
themselves."""

from __future__ import annotations

import ast
import re
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[2] / "halfpipe_cli"

FLAG = re.compile(r"(?<![\w-])--[a-z][a-z0-9-]*")

#: (module, flag): texts that are command lines, not mentions of a parameter.
ALLOWED = {
    # The comment a designed ramp's survey file carries: the shell command that rides it.
    ("design/optimisation.py", "--ramp"), ("design/optimisation.py", "--path"),
    # docs/reproduction.md's prose quotes the commands it reproduces; its own argparse CLI.
    ("report/reproduction.py", "--preset"), ("report/reproduction.py", "--method"),
    ("report/reproduction.py", "--out"), ("report/reproduction.py", "--figures"),
    # The compiler's own option (``cc --version``).
    ("native/build.py", "--version"),
}


def _docstrings(tree: ast.AST) -> set[int]:
    """The ids of the docstring constants of a module, its classes and functions."""
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                found.add(id(body[0].value))
    return found


def _builds_a_flag(node: ast.AST) -> bool:
    """``"--" + name`` or ``f"--{name}"``: a text ending in ``--`` with a name after it."""
    if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Add):
        left = node.left
        return isinstance(left, ast.Constant) and isinstance(left.value, str) \
            and left.value.endswith("--")
    if isinstance(node, ast.JoinedStr):
        parts = node.values
        return any(isinstance(a, ast.Constant) and str(a.value).endswith("--")
                   and isinstance(b, ast.FormattedValue) for a, b in zip(parts, parts[1:]))
    return False


def flags_in(path: Path) -> list[tuple[int, str]]:
    """(line, flag) of every flag a string constant of ``path`` holds or builds."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    docstrings = _docstrings(tree)
    found = []
    for node in ast.walk(tree):
        if _builds_a_flag(node):
            found.append((node.lineno, "--{...}"))
        elif (isinstance(node, ast.Constant) and isinstance(node.value, str)
              and id(node) not in docstrings):
            found += [(node.lineno, flag) for flag in FLAG.findall(node.value)]
    return found


def test_no_library_module_names_a_flag():
    offenders, allowed = [], set()
    for path in sorted(PACKAGE.rglob("*.py")):
        module = path.relative_to(PACKAGE).as_posix()
        if module.startswith("cli/"):
            continue
        for line, flag in flags_in(path):
            if (module, flag) in ALLOWED:
                allowed.add((module, flag))
            else:
                offenders.append(f"{module}:{line}: {flag}")
    assert not offenders, "\n".join(offenders)
    assert allowed == ALLOWED, f"no longer needed: {sorted(ALLOWED - allowed)}"


def test_the_scan_finds_flags_written_and_built(tmp_path):
    sample = tmp_path / "sample.py"
    sample.write_text('"""Docs may say --h."""\n'
                      'A = "give --height H"\n'
                      'B = "--" + name\n'
                      'C = f"--{name}: bad"\n'
                      'D = f"use {x} --max-step"\n'
                      'E = {"linestyle": "--"}\n'
                      'F = "h-min--h-max is not a flag"\n')
    assert flags_in(sample) == [(2, "--height"), (3, "--{...}"), (4, "--{...}"),
                                (5, "--max-step")]
