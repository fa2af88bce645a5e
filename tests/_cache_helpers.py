"""Helpers for the native-cache tests: a one-function module for the cache logic, a copy
of the built main module in a fresh cache, and writes under a directory refused as if it
were read-only (which works as root too, where permission bits do not stop writes)."""

from __future__ import annotations

import errno
import shutil
import tempfile
from pathlib import Path

from halfpipe_cli.native import build as native

#: The probe module: one C function, ``hp_probe_sqrt(x) = sqrt(x)``. The cache code
#: (keys, lock, hash check, rebuild, fallback, no compiler) is the same for every
#: :class:`~halfpipe_cli.native.build.ModuleSpec`; this one compiles in about a second,
#: the main model in ten or more, so the cache tests that build again and again use it.
PROBE_HEADER = "/* BEGIN CDEF */\ndouble hp_probe_sqrt(double x);\n/* END CDEF */\n"
PROBE_SOURCE = ('#include <math.h>\n#include "probe.h"\n'
                "double hp_probe_sqrt(double x) { return sqrt(x); }\n")


def probe_spec() -> native.ModuleSpec:
    """The spec of the probe module (file names and text, as codegen's modules have)."""
    return native.ModuleSpec("probe", (("probe.c", PROBE_SOURCE), ("probe.h", PROBE_HEADER)),
                             native.extract_cdef(PROBE_HEADER), '#include "probe.h"')


def main_spec() -> native.ModuleSpec:
    return native.model_spec(extra_dirs=native._csrc_dirs())


def copy_built_module(cache: Path) -> Path:
    """Copy the (already built) main module's cache entry into ``cache``; its directory."""
    spec = main_spec()
    source = native.build(spec)
    target = cache / spec.key[:32]
    shutil.copytree(source, target)
    return target


def refuse_writes_under(monkeypatch, directory: Path) -> None:
    """Creating a file or directory under ``directory`` fails with EACCES, as on a
    read-only cache; everything else works."""
    directory = directory.resolve()

    def under(path) -> bool:
        try:
            return Path(path).resolve().is_relative_to(directory)
        except (TypeError, ValueError):
            return False

    def denied(path):
        return PermissionError(errno.EACCES, "Permission denied", str(path))

    real_named, real_mkdtemp = tempfile.NamedTemporaryFile, tempfile.mkdtemp
    real_mkdir, real_write_text = Path.mkdir, Path.write_text
    real_open = open

    def named(*args, dir=None, **kwargs):
        if dir is not None and under(dir):
            raise denied(dir)
        return real_named(*args, dir=dir, **kwargs)

    def mkdtemp(*args, dir=None, **kwargs):
        if dir is not None and under(dir):
            raise denied(dir)
        return real_mkdtemp(*args, dir=dir, **kwargs)

    def mkdir(self, *args, **kwargs):
        if under(self) and not self.is_dir():
            raise denied(self)
        return real_mkdir(self, *args, **kwargs)

    def write_text(self, *args, **kwargs):
        if under(self):
            raise denied(self)
        return real_write_text(self, *args, **kwargs)

    def guarded_open(file, mode="r", *args, **kwargs):
        if any(c in mode for c in "wax+") and under(file):
            raise denied(file)
        return real_open(file, mode, *args, **kwargs)

    monkeypatch.setattr(native.tempfile, "NamedTemporaryFile", named)
    monkeypatch.setattr(native.tempfile, "mkdtemp", mkdtemp)
    monkeypatch.setattr(Path, "mkdir", mkdir)
    monkeypatch.setattr(Path, "write_text", write_text)
    monkeypatch.setattr("builtins.open", guarded_open)
