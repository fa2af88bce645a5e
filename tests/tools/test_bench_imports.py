"""The benchmarks import halfpipe inside their functions (the bench runs one section at a
time); every such import must name a module and attribute that exist, or `make bench`
breaks at its last section."""

from __future__ import annotations

import ast
import importlib
import importlib.util
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[2] / "bench"


def _halfpipe_imports() -> list[tuple[str, str, int, str]]:
    found = []
    for path in sorted(BENCH.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith(
                    ("halfpipe_cli", "codegen")):
                found += [(path.name, node.module, node.lineno, alias.name)
                          for alias in node.names]
    return found


def test_the_bench_imports_something():
    assert len(_halfpipe_imports()) > 10


@pytest.mark.parametrize("where, module, line, name",
                         [pytest.param(*item, id=f"{item[0]}:{item[2]}:{item[3]}")
                          for item in _halfpipe_imports()])
def test_every_halfpipe_name_the_bench_imports_exists(where, module, line, name):
    imported = importlib.import_module(module)
    assert hasattr(imported, name) or importlib.util.find_spec(f"{module}.{name}"), \
        f"bench/{where}:{line}: {module} has no {name}"
