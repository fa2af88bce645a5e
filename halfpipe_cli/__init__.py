"""halfpipe: a SymPy-to-C toolkit that models a snowboarder riding a halfpipe.

The public API mirrors the command-line verbs; see the README.
"""

from __future__ import annotations

from halfpipe_cli.errors import HalfpipeError, InputError, NativeError, SolverError

__all__ = ["HalfpipeError", "InputError", "NativeError", "SolverError"]
__version__ = "0.1.0"
