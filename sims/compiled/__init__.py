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
The kernels are compiled on first use and cached on disk beside their source (numba's
``__pycache__``; set ``NUMBA_CACHE_DIR`` for a read-only install), so the one-off compile is paid
once per machine.
The kernels run the samples one after the other on one core: each sample's numbers depend only on
its own noise, and parallelism belongs to the callers (evaluations spread over worker processes),
which threads inside each evaluation would oversubscribe.
"""

from __future__ import annotations

#: Whether numba can be imported: None until a backend is first resolved (numba is imported
#: only then, so that ``import sims`` does not pay for it), then True or False.
AVAILABLE: bool | None = None

__all__ = ["AVAILABLE", "BACKENDS", "available", "resolve_backend"]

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
