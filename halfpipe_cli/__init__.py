"""halfpipe: a SymPy-to-C toolkit that models a snowboarder riding a halfpipe.

The public API mirrors the command-line verbs (``from halfpipe_cli import derive``);
the verbs are imported lazily so that ``import halfpipe_cli`` stays cheap.
"""

from __future__ import annotations

import importlib
from typing import Any

from halfpipe_cli.errors import HalfpipeError, InputError, NativeError, SolverError

__version__ = "0.1.0"

#: public name -> module that defines it
_LAZY = {
    "derive": "halfpipe_cli.derivation",
    "DeriveResult": "halfpipe_cli.derivation",
    "simulate": "halfpipe_cli.simulation",
    "Simulation": "halfpipe_cli.simulation",
    "optimise": "halfpipe_cli.optimisation",
    "Optimisation": "halfpipe_cli.optimisation",
    "resolve_ride": "halfpipe_cli.resolve",
    "RideSpec": "halfpipe_cli.resolve",
    "plot_simulation": "halfpipe_cli.plots",
    "plot_optimisation": "halfpipe_cli.optimise_plots",
}

__all__ = ["HalfpipeError", "InputError", "NativeError", "SolverError", *_LAZY]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'halfpipe_cli' has no attribute {name!r}")
