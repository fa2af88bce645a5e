"""halfpipe: a SymPy-to-C toolkit that models a snowboarder riding a halfpipe.

The public API mirrors the command-line verbs (``from halfpipe_cli import derive``);
the names are imported lazily so that ``import halfpipe_cli`` stays cheap. The package
tree follows the pipeline (``docs/pipeline.md``): ``config/`` (scenarios, presets, the
resolver), ``native/`` (the cffi build and the hand-written C), ``model/`` (ramps,
pumping laws), ``forward/`` (rides, ``simulate``, batches, sweeps, whole runs), ``design/``
(``optimise``, ``derive``), ``report/`` (tables, figures, files) and ``cli/``.
"""

from __future__ import annotations

from typing import Any

from halfpipe_cli.errors import HalfpipeError, InputError, NativeError, SolverError

__version__ = "0.1.0"

#: public name -> module that defines it (imported on first use by :func:`__getattr__`)
_LAZY = {
    "derive": "design.derivation", "DeriveResult": "design.derivation",
    "simulate": "forward.simulation", "Simulation": "forward.simulation",
    "ride": "forward.simulation",
    "RideProblem": "forward.batch", "RideBatch": "forward.batch",
    "sweep": "forward.sweep",
    "run": "forward.runs", "RunResult": "forward.runs",
    "sweep_runs": "forward.run_sweep",
    "optimise": "design.optimisation", "Optimisation": "design.optimisation",
    "resolve_ride": "config.resolve", "RideSpec": "config.resolve",
    "Pumping": "model.pumping",
    "QuarterPipe": "model.ramps", "CurvatureRamp": "model.ramps",
    "SplineRamp": "model.ramps",
    "plot_simulation": "report.plots", "plot_optimisation": "report.optimise_plots",
}

__all__ = ["HalfpipeError", "InputError", "NativeError", "SolverError", *_LAZY]


def __getattr__(name: str) -> Any:
    return getattr(_defining_module(_LAZY.get(name), name), name)


def _defining_module(module: str | None, name: str) -> Any:
    if module == "design.derivation":
        from halfpipe_cli.design import derivation as loaded
    elif module == "forward.simulation":
        from halfpipe_cli.forward import simulation as loaded
    elif module == "forward.batch":
        from halfpipe_cli.forward import batch as loaded
    elif module == "forward.sweep":
        from halfpipe_cli.forward import sweep as loaded
    elif module == "forward.runs":
        from halfpipe_cli.forward import runs as loaded
    elif module == "forward.run_sweep":
        from halfpipe_cli.forward import run_sweep as loaded
    elif module == "design.optimisation":
        from halfpipe_cli.design import optimisation as loaded
    elif module == "config.resolve":
        from halfpipe_cli.config import resolve as loaded
    elif module == "model.pumping":
        from halfpipe_cli.model import pumping as loaded
    elif module == "model.ramps":
        from halfpipe_cli.model import ramps as loaded
    elif module == "report.plots":
        from halfpipe_cli.report import plots as loaded
    elif module == "report.optimise_plots":
        from halfpipe_cli.report import optimise_plots as loaded
    else:
        raise AttributeError(f"module 'halfpipe_cli' has no attribute {name!r}")
    return loaded
