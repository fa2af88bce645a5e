"""The symbolic side of halfpipe: SymPy only, no numerics.

Stages, each importable and inspectable on its own:

* :mod:`codegen.notation` -- the symbols of ``docs/physics.md`` (one place).
* :mod:`codegen.geometry` -- frame, centre-of-mass path, curvatures (physics.md §1).
* :mod:`codegen.forward` -- the exact and the paper's forward models (§2-3).
* :mod:`codegen.arclength` -- the exact model along arc length, linear in w (§3, §5).
* :mod:`codegen.arclength_gradients` -- its Jacobians in the local inputs (exact gradients).
* :mod:`codegen.cross_section` -- a ramp's width and snow volume, with their Jacobian.
* :mod:`codegen.torque` -- the paper's torque functional and its Taylor data (§4).
* :mod:`codegen.euler_lagrange` -- Euler-Lagrange builder for higher-order integrands.
* :mod:`codegen.pumping` -- the named pumping strategies ``h(y)``.
* :mod:`codegen.flight` -- the drag-free flight after the ramp and a ride's energy book.
* :mod:`codegen.program` -- straight-line programs: CSE, derivatives after CSE.
* :mod:`codegen.emit` -- deterministic C99 emission.
* :mod:`codegen.model` -- the list of emitted functions; ``python -m codegen`` writes them.
"""

CODEGEN_VERSION = "1"

#: The files that ``codegen.model.build`` writes into ``generated/`` (listed here so that
#: the up-to-date check imports nothing; ``build`` asserts it writes exactly these).
GENERATED_FILES = ("forward.c", "arclength.c", "arclength_gradients.c", "cross_section.c",
                   "pumping.c", "torque.c", "euler_lagrange.c", "variational.c", "flight.c",
                   "halfpipe_model.h", "manifest.c")


def source_stamp() -> str:
    """sha256 of the codegen sources (cheap, imports nothing; changes when they change)."""
    import hashlib
    from pathlib import Path

    digest = hashlib.sha256()
    for path in sorted(Path(__file__).parent.glob("*.py")):
        digest.update(path.name.encode() + b"\0")
        digest.update(path.read_bytes().replace(b"\r\n", b"\n"))
    return digest.hexdigest()


HEADER_END = " */\n"
BODY_TAG = " * body-sha256: sha256:"


def body_digest(text: str) -> str:
    """sha256 of what follows a file's header comment (its first ``" */"`` line)."""
    import hashlib

    head, _, body = text.partition(HEADER_END)
    return hashlib.sha256(body.encode()).hexdigest()


def seal(text: str) -> str:
    """``text`` with a ``body-sha256`` line added to its header comment, so that a
    truncated or edited file can be told from the one emitted (cheaply, no derivation)."""
    head, end, body = text.partition(HEADER_END)
    return f"{head}{BODY_TAG}{body_digest(text)}\n{end}{body}" if end else text


def is_sealed(text: str) -> bool:
    """Whether ``text`` carries a ``body-sha256`` line that matches its body."""
    head, _, _ = text.partition(HEADER_END)
    return f"{BODY_TAG}{body_digest(text)}" in head
