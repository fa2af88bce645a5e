"""halfpipe: a SymPy-to-C toolkit that models a snowboarder riding a halfpipe.

The public API mirrors the command-line verbs; see the README.
"""

from __future__ import annotations

from halfpipe_cli.errors import HalfpipeError, InputError, NativeError, SolverError

__all__ = ["HalfpipeError", "InputError", "NativeError", "SolverError", "simulate"]
__version__ = "0.1.0"


def __getattr__(name: str):
    """Load the API functions lazily (the CLI starts without numpy/scipy)."""
    if name == "simulate":
        from halfpipe_cli.simulation import simulate

        return simulate
    raise AttributeError(f"module 'halfpipe_cli' has no attribute {name!r}")
