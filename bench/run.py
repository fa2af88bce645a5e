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
    only = sys.argv[1:]
    rows = []
    notes: list[str] = []
    skipped = []
    for name in MODULES:
        if only and not any(o in name for o in only):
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
