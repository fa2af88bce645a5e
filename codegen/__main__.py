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
    parser.add_argument("--list", action="store_true",
                        help="list every emitted function with its ports and program size")
    parser.add_argument("--show", metavar="NAME",
                        help="print the straight-line program of one function (a stage)")
    args = parser.parse_args(argv)
    if args.list or args.show:
        return inspect(args.list, args.show)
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


def inspect(listing: bool, name: str | None) -> int:
    """Print the derived functions (``--list``) or one function's program (``--show``)."""
    for group, builder in model.GROUPS.items():
        for function in builder():
            if listing:
                print(f"{group:<15} hp_{function.name:<32} in={len(function.inputs):<3} "
                      f"par={len(function.params):<3} out={len(function.outputs):<3} "
                      f"assignments={len(function.program.assignments)}")
            elif function.name == name:
                print(f"# hp_{function.name}: {function.summary}")
                print("# inputs: " + ", ".join(p.name for p in function.inputs))
                print("# params: " + ", ".join(p.name for p in function.params))
                for symbol, expr in function.program.assignments:
                    print(f"{symbol} = {expr}")
                for port, out in zip(function.outputs, function.program.outputs):
                    print(f"{port.name} := {out}")
                return 0
    if name:
        print(f"no function {name!r}; see --list", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
