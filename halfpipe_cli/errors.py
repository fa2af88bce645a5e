"""The one domain exception type of halfpipe, with the exit code each kind maps to.

A :class:`HalfpipeError` carries a plain, complete message meant for the user. The CLI
prints it (no traceback unless ``--debug``) and exits with :attr:`HalfpipeError.exit_code`:

* ``2`` -- :class:`InputError`: a usage or input mistake (bad option, bad expression,
  bad scenario file, invalid parameter range).
* ``1`` -- :class:`SolverError`: a solver or physics outcome that is not a result
  (non-convergence, a singular model, NaN in the state, an integrator failure).
* ``1`` -- :class:`NativeError`: the compiled module could not be built or loaded.
"""

from __future__ import annotations


class HalfpipeError(Exception):
    """Base class of every error halfpipe reports to its user."""

    exit_code: int = 1

    def __init__(self, message: str) -> None:
        super().__init__(message)
        self.message = message

    def __str__(self) -> str:  # pragma: no cover - trivial
        return self.message


class InputError(HalfpipeError):
    """A usage or input error: the user can fix it by changing what they passed."""

    exit_code = 2


class SolverError(HalfpipeError):
    """A solver or physics outcome that is not a result (exit code 1)."""

    exit_code = 1


class NativeError(HalfpipeError):
    """The native (C) module could not be built or loaded (exit code 1)."""

    exit_code = 1
