"""The compiled per-sample path: numba kernels of the journeys, the EKF-SLAM filter and the bounds.

The batched numpy code of :mod:`sims.rollout`, :mod:`sims.ekf` and :mod:`sims.costs.pcrb` is the
reference implementation; this package runs the same mathematics one sample at a time, compiled
with numba (``@njit(cache=True)``), and is tested equal to it. Callers choose with the
``backend`` keyword of :func:`sims.rollout.rollout`, :func:`sims.rollout.simulate_truth`,
:class:`sims.costs.AMSECost` and :class:`sims.costs.PCRBCost`:

- ``"auto"`` (default): ``"numba"`` when numba can be imported, else ``"numpy"``;
- ``"numba"``: the compiled path (ImportError when numba cannot be imported);
- ``"numpy"``: the batched reference.

Without numba the project installs and runs unchanged: :func:`available` then reports False and
every ``"auto"`` resolves to ``"numpy"``. numba is imported only when a backend is first resolved.

The kernels are compiled on first use and cached on disk, so the one-off compile is paid once per
machine. The cache lives in a per-user directory, :func:`cache_dir`: ``NUMBA_CACHE_DIR`` when it
is set, else ``$XDG_CACHE_HOME/activepolicy/numba``, else ``~/.cache/activepolicy/numba``; never
beside the installed sources (numba's default), where a ``__pycache__`` left behind by an
uninstall would make the import of ``sims`` find an empty namespace package instead of the
project. numba picks its cache directory for a function when the function is decorated, from
``numba.config.CACHE_DIR`` (read from ``NUMBA_CACHE_DIR`` when numba is imported, and again
whenever numba reloads its configuration because a ``NUMBA_*`` variable changed):
:func:`use_cache_dir` therefore sets both the variable (so that worker processes and numba's
reloads agree) and ``numba.config.CACHE_DIR`` (in case numba was imported first), just before the
kernels are decorated.
The kernels run the samples one after the other on one core: each sample's numbers depend only on
its own noise, and parallelism belongs to the callers (evaluations spread over worker processes),
which threads inside each evaluation would oversubscribe.
"""

from __future__ import annotations

import os
from pathlib import Path

#: Whether numba can be imported: None until a backend is first resolved (numba is imported
#: only then, so that ``import sims`` does not pay for it), then True or False.
AVAILABLE: bool | None = None

__all__ = ["AVAILABLE", "BACKENDS", "available", "cache_dir", "resolve_backend", "use_cache_dir"]

#: The values of the ``backend`` keyword.
BACKENDS = ("auto", "numpy", "numba")


def available() -> bool:
    """Whether numba can be imported (tried once, then remembered in :data:`AVAILABLE`)."""
    global AVAILABLE
    if AVAILABLE is None:
        try:
            import numba  # noqa: F401
        except ImportError:  # pragma: no cover - exercised by setting AVAILABLE in the tests
            AVAILABLE = False
        else:
            AVAILABLE = True
    return AVAILABLE


def resolve_backend(backend: str) -> str:
    """The backend that ``backend`` stands for: ``"numpy"`` or ``"numba"``.

    Raises
    ------
    ValueError
        For a value outside :data:`BACKENDS`.
    ImportError
        For ``"numba"`` when numba cannot be imported.
    """
    if not isinstance(backend, str) or backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if backend == "auto":
        return "numba" if available() else "numpy"
    if backend == "numba" and not available():
        raise ImportError(
            "backend='numba' needs numba, which cannot be imported: install numba or use "
            "backend='numpy'"
        )
    return backend


def cache_dir() -> Path:
    """The directory of the compiled kernels' on-disk cache (it need not exist yet).

    ``NUMBA_CACHE_DIR`` when it is set and not empty, else ``$XDG_CACHE_HOME/activepolicy/numba``
    when ``XDG_CACHE_HOME`` is set to an absolute path (the XDG base-directory rule), else
    ``~/.cache/activepolicy/numba``.
    """
    chosen = os.environ.get("NUMBA_CACHE_DIR", "")
    if chosen:
        return Path(chosen).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME", "")
    base = Path(xdg) if xdg and os.path.isabs(xdg) else Path.home() / ".cache"
    return base / "activepolicy" / "numba"


def use_cache_dir() -> Path:
    """Point numba's cache at :func:`cache_dir`, before the kernels are decorated; the directory.

    Sets ``NUMBA_CACHE_DIR`` when it is unset (a variable the user set is kept), then
    ``numba.config.CACHE_DIR``, which numba reads when a function is decorated with
    ``cache=True``: so it holds whether numba was imported before or after.
    """
    path = cache_dir()
    os.environ["NUMBA_CACHE_DIR"] = str(path)
    from numba.core import config

    config.CACHE_DIR = str(path)
    return path
