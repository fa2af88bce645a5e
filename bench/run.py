"""`make bench`: run every benchmark in one process, print one table, write bench/README.md.

Speed is measured here, never in tests. Figures from one run are compared side by side.
"""

from __future__ import annotations

import datetime
import importlib
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench.common import ROOT, machine, table  # noqa: E402

#: benchmark modules, each with run() -> list[Row]; missing ones are skipped with a note.
MODULES = ["bench.bench_derive", "bench.bench_forward", "bench.bench_optimise"]


def main() -> int:
    """``bench/run.py [MODULE[:SECTION] ...]``: all, or the modules whose name contains
    MODULE (``forward``), or only their SECTION (``forward:snow``, one of the module's
    ``SECTIONS``). A selection prints its table and leaves bench/README.md alone."""
    only = sys.argv[1:]
    rows = []
    notes: list[str] = []
    skipped = []
    for name in MODULES:
        if only and not any(o.split(":")[0] in name for o in only):
            continue
        sections = [o.split(":", 1)[1] for o in only if ":" in o and o.split(":")[0] in name]
        if sections:
            module = importlib.import_module(name)
            unknown = [s for s in sections if s not in getattr(module, "SECTIONS", {})]
            if unknown:
                print(f"{name}: no section {', '.join(unknown)} (has: "
                      f"{', '.join(getattr(module, 'SECTIONS', {})) or 'none'})",
                      file=sys.stderr)
                return 2
            for section in sections:
                rows += module.SECTIONS[section]()
            continue
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name == name:
                skipped.append(name)
                continue
            raise
        rows += module.run()
        notes += [getattr(module, "NOTES", "").strip()]
    stamp = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")
    text = "\n".join([
        "# Benchmarks",
        "",
        "Written by `make bench` (`bench/run.py`); all figures from one run, side by side.",
        "",
        f"- Date: {stamp}",
        f"- Machine: {machine()}",
        "",
        table(rows),
        "",
    ])
    if any(notes):
        text += "\n## Notes\n\n" + "\n\n".join(n for n in notes if n) + "\n"
    if skipped:
        text += "\nNot run (module missing): " + ", ".join(skipped) + "\n"
    print(text)
    if not only:
        (ROOT / "bench" / "README.md").write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
