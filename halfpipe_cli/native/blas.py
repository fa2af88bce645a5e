"""One BLAS thread for halfpipe's small dense linear algebra.

The optimisers solve small dense problems: SLSQP's quadratic subproblem on a dozen
unknowns, the collocation blocks of ``solve_bvp``. A BLAS thread pool costs more there
than it saves, and on a busy machine far more: its threads spin-wait for cores that other
processes hold (``bench/README.md`` times ``optimise()`` both ways). With one thread the
results also no longer depend on how many threads the BLAS would have started, so the
API and the CLI agree to the last bit on any core count.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import ParamSpec, TypeVar

#: BLAS threads inside :func:`one_blas_thread` functions (the benchmarks change it).
BLAS_THREADS = 1

P = ParamSpec("P")
R = TypeVar("R")


def one_blas_thread(function: Callable[P, R]) -> Callable[P, R]:
    """Run ``function`` with the BLAS thread pools limited to :data:`BLAS_THREADS`."""
    @functools.wraps(function)
    def limited(*args: P.args, **kwargs: P.kwargs) -> R:
        # threadpoolctl limits the libraries loaded when the block starts: load NumPy's
        # and SciPy's BLAS first, or a first call that imports SciPy runs unlimited.
        import numpy  # noqa: F401
        import scipy.linalg  # noqa: F401
        from threadpoolctl import threadpool_limits

        with threadpool_limits(limits=BLAS_THREADS, user_api="blas"):
            return function(*args, **kwargs)

    return limited
