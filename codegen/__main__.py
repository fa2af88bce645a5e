"""``python -m codegen [--out DIR] [--check]``: derive the model and emit its C."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from codegen import model


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m codegen", description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("generated"))
    parser.add_argument("--check", action="store_true",
                        help="do not write; exit 1 if DIR differs from a fresh derivation")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    files = model.build()
    elapsed = time.perf_counter() - start
    if args.check:
        stale = [name for name, text in sorted(files.items())
                 if not (args.out / name).exists()
                 or (args.out / name).read_text() != text]
        extra = sorted(p.name for p in args.out.glob("*") if p.name not in files)
        for name in stale:
            print(f"{args.out / name}: differs from a fresh derivation")
        for name in extra:
            print(f"{args.out / name}: not produced by codegen")
        return 1 if stale or extra else 0
    changed = model.write(args.out, files)
    print(f"derived {len(files)} files in {elapsed:.1f} s; "
          f"{len(changed)} changed: {', '.join(changed) or 'none'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
