"""Typed errors and warnings of the project, in one leaf module that every layer may import."""

from __future__ import annotations

__all__ = [
    "CLIError",
    "CholeskyError",
    "FitWarning",
    "JitterWarning",
    "MissingExtraError",
    "NonFiniteCostWarning",
]


class CholeskyError(ValueError):
    """A covariance matrix stayed numerically indefinite after the bounded jitter retries."""


class JitterWarning(UserWarning):
    """Jitter had to be added to a covariance diagonal before its Cholesky factor existed."""


class FitWarning(UserWarning):
    """No hyper-parameter search converged; the surrogate fell back to its starting values."""


class NonFiniteCostWarning(UserWarning):
    """A NaN or infinite cost was skipped because the optimiser was asked to skip such costs."""


class CLIError(Exception):
    """An error of the command line to report on one line, with exit status 2."""


class MissingExtraError(ImportError):
    """An optional dependency (a joblib backend's package) is not installed."""
