"""The BLAS thread count of the optimiser's fits and infills: one thread for small models."""

from __future__ import annotations

import contextlib
import functools
from typing import Any

from threadpoolctl import ThreadpoolController

__all__ = ["SINGLE_THREAD_MAX_N"]

# Largest training set fitted and searched with one BLAS thread (a 100 x 100 Cholesky is slower
# on several threads than on one).
SINGLE_THREAD_MAX_N = 500


@functools.cache
def _blas_controller() -> ThreadpoolController:
    # Inspecting the loaded libraries takes milliseconds: once per process.
    return ThreadpoolController()


def _blas_threads(n: int) -> contextlib.AbstractContextManager[Any]:
    """One BLAS thread while fitting or searching a model of at most SINGLE_THREAD_MAX_N points."""
    if n <= SINGLE_THREAD_MAX_N:
        return _blas_controller().limit(limits=1, user_api="blas")
    return contextlib.nullcontext()
