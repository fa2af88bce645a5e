"""The whole emitted model: which functions go into which file of ``generated/``.

:func:`build` returns ``{file name: text}``; ``python -m codegen --out DIR`` writes it.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from codegen import (
    GENERATED_FILES,
    arclength,
    arclength_gradients,
    cross_section,
    euler_lagrange,
    flight,
    forward,
    pumping,
    seal,
    source_stamp,
    torque,
    variational,
)
from codegen.emit import CFunction, header_file, manifest_file, source_file

HEADER = "halfpipe_model.h"
MANIFEST = "manifest.c"

#: group name -> builder of its functions; each group becomes ``generated/GROUP.c``.
GROUPS: dict[str, Callable[[], list[CFunction]]] = {
    "forward": forward.functions,
    "arclength": arclength.emitted_functions,
    "arclength_gradients": arclength_gradients.functions,
    "cross_section": cross_section.functions,
    "pumping": pumping.functions,
    "torque": torque.functions,
    "euler_lagrange": euler_lagrange.functions,
    "variational": variational.functions,
    "flight": flight.functions,
}


def build(groups: dict[str, Callable[[], list[CFunction]]] | None = None) -> dict[str, str]:
    """Derive and emit every group; return the file texts by name."""
    stamp = source_stamp()
    built = {name: builder() for name, builder in (groups or GROUPS).items()}
    files = {f"{name}.c": source_file(name, members, stamp) for name, members in built.items()}
    files[HEADER] = header_file(built, stamp)
    files[MANIFEST] = manifest_file(built, stamp)
    if groups is None and sorted(files) != sorted(GENERATED_FILES):
        raise RuntimeError(f"codegen writes {sorted(files)}; update GENERATED_FILES")
    return {name: seal(text) for name, text in files.items()}


def write(out: Path, files: dict[str, str]) -> list[str]:
    """Write ``files`` into ``out`` atomically; return the names that changed."""
    out.mkdir(parents=True, exist_ok=True)
    changed = []
    for name, text in sorted(files.items()):
        target = out / name
        data = text.encode()
        if target.exists() and target.read_bytes() == data:
            continue
        temporary = target.with_name(f".{name}.tmp")
        temporary.write_bytes(data)
        temporary.replace(target)
        changed.append(name)
    return changed
