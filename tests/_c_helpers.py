"""Build throwaway cffi API-mode modules around halfpipe's C sources for tests."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import cffi

from halfpipe_cli.native.build import extract_cdef

CSRC = Path(__file__).resolve().parent.parent / "halfpipe_cli" / "native" / "csrc"
# Warnings are shown, not fatal: test_dop853 checks the C sources with -Werror on their own, and
# cffi's generated wrapper code is not ours to keep warning-free on every compiler.
CFLAGS = ["-O2", "-std=c99", "-Wall", "-Wextra"]


def header_cdef(header: str) -> str:
    """The cffi-parsable public part of a csrc header (between its CDEF markers)."""
    return extract_cdef((CSRC / header).read_text())


def build_module(tmp_dir: Path, name: str, cdef: str, source: str, sources: list[str]):
    """Compile ``source`` and the csrc ``sources`` as module ``name`` in ``tmp_dir``; import it."""
    ffi = cffi.FFI()
    ffi.cdef(cdef)
    ffi.set_source(
        name,
        source,
        sources=[str(CSRC / s) for s in sources],
        include_dirs=[str(CSRC)],
        extra_compile_args=CFLAGS,
        libraries=["m"],
    )
    so_path = ffi.compile(tmpdir=str(tmp_dir))
    spec = importlib.util.spec_from_file_location(name, so_path)
    module = importlib.util.module_from_spec(spec)
    assert spec.loader is not None
    spec.loader.exec_module(module)
    sys.modules.pop(name, None)
    return module
