"""Where trials run: joblib on this machine, or a Dask or Ray cluster through joblib's backends.

A run's trials (or the q points of a batch proposal) are independent tasks; each carries its own
seeds, so the results are the same whichever backend and however many workers run them.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import Any

from activepolicy.exceptions import MissingExtraError

__all__ = ["BACKENDS", "JoblibBatch", "backend_context", "check_backend"]

#: joblib's backends a run may use.
BACKENDS = ("loky", "threading", "dask", "ray")


class JoblibBatch:
    """Evaluates the q points of a batch proposal through joblib, ``jobs`` at a time.

    Used when a run has fewer pending trials than workers, so that the workers go to the batch
    instead; it runs under whatever joblib backend is active (loky, Dask, Ray). Each point's
    cost carries its own seed, so the results do not depend on where it is evaluated.
    """

    def __init__(self, jobs: int) -> None:
        self.jobs = jobs

    def __call__(self, fun: Any, points: list) -> list:
        if len(points) <= 1 or self.jobs <= 1:
            return [fun(p) for p in points]
        import joblib

        parallel = joblib.Parallel(n_jobs=min(self.jobs, len(points)))
        return list(parallel(joblib.delayed(fun)(p) for p in points))


@contextlib.contextmanager
def backend_context(backend: str, address: str | None) -> Iterator[None]:
    """joblib's parallel backend, with the cluster client a Dask or Ray backend needs."""
    import joblib

    if backend == "dask":
        try:
            from dask.distributed import Client
        except ImportError as err:  # pragma: no cover - depends on the extra
            raise RuntimeError("the dask backend needs: pip install 'activepolicy[dask]'") from err
        client = Client(address) if address else Client(processes=False)
        try:
            with joblib.parallel_config(backend="dask"):
                yield
        finally:
            client.close()
    elif backend == "ray":
        try:
            import ray
            from ray.util.joblib import register_ray
        except ImportError as err:  # pragma: no cover - depends on the extra
            raise RuntimeError("the ray backend needs: pip install 'activepolicy[ray]'") from err
        register_ray()
        ray.init(address=address, ignore_reinit_error=True)
        with joblib.parallel_config(backend="ray"):
            yield
    else:
        with joblib.parallel_config(backend=backend):
            yield


def check_backend(backend: str) -> None:
    """Refuse a Dask or Ray backend whose package is not installed, saying what to install."""
    import importlib.util

    module = {"dask": "dask.distributed", "ray": "ray.util.joblib"}.get(backend)
    if module is None:
        return
    try:
        found = importlib.util.find_spec(module) is not None
    except ImportError:  # a missing parent package
        found = False
    if not found:
        package = {"dask": "'dask[distributed]'", "ray": "ray"}[backend]
        raise MissingExtraError(f"--backend {backend} needs the {backend} package: pip install "
                                f"{package} (or pip install '.[{backend}]' in a checkout of "
                                "activepolicy)")
