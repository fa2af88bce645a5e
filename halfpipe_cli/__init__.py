"""halfpipe: a SymPy-to-C toolkit that models a snowboarder riding a halfpipe.

The public API mirrors the command-line verbs (``from halfpipe_cli import derive``);
the names are imported lazily so that ``import halfpipe_cli`` stays cheap. The package
tree follows the pipeline (``docs/pipeline.md``): ``config/`` (scenarios, presets, the
resolver), ``native/`` (the cffi build and the hand-written C), ``model/`` (ramps,
pumping laws), ``forward/`` (rides, ``simulate``, batches, sweeps), ``design/``
(``optimise``, ``derive``), ``report/`` (tables, figures, files) and ``cli/``.
"""

from __future__ import annotations

from typing import Any

from halfpipe_cli.errors import HalfpipeError, InputError, NativeError, SolverError

__version__ = "0.1.0"

#: public name -> module that defines it (imported on first use by :func:`__getattr__`)
_LAZY = {
    "derive": "derivation", "DeriveResult": "derivation",
    "simulate": "simulation", "Simulation": "simulation",
    "optimise": "optimisation", "Optimisation": "optimisation",
    "resolve_ride": "resolve", "RideSpec": "resolve",
    "run": "runs", "RunResult": "runs",
    "plot_simulation": "plots", "plot_optimisation": "optimise_plots",
}

__all__ = ["HalfpipeError", "InputError", "NativeError", "SolverError", *_LAZY]


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module == "derivation":
        from halfpipe_cli.design import derivation as loaded
    elif module == "simulation":
        from halfpipe_cli.forward import simulation as loaded
    elif module == "optimisation":
        from halfpipe_cli.design import optimisation as loaded
    elif module == "resolve":
        from halfpipe_cli.config import resolve as loaded
    elif module == "runs":
        from halfpipe_cli.forward import runs as loaded
    elif module == "plots":
        from halfpipe_cli.report import plots as loaded
    elif module == "optimise_plots":
        from halfpipe_cli.report import optimise_plots as loaded
    else:
        raise AttributeError(f"module 'halfpipe_cli' has no attribute {name!r}")
    return loaded
