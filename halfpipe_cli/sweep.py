"""Deprecated path, kept for one release: this is :mod:`halfpipe_cli.forward.sweep`
(import from there, or ``from halfpipe_cli import sweep``).

``halfpipe_cli.sweep`` names both this module and the top-level ``sweep`` function: once
this module is imported, Python binds the package's attribute ``sweep`` to it. So the
module calls :func:`halfpipe_cli.forward.sweep.sweep` when called, and both spellings
keep working.
"""

import sys
import types

from halfpipe_cli.forward import sweep as _module


class _CallableModule(types.ModuleType):
    """A module that, called, runs the sweep."""

    def __call__(self, *args, **kwargs):
        return _module.sweep(*args, **kwargs)

    def __getattr__(self, name):
        return getattr(_module, name)


sys.modules[__name__].__class__ = _CallableModule
