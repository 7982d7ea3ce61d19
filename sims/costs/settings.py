"""The settings every Monte Carlo cost shares: one record, checked once (:class:`CostSettings`)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sims.checks import check_count, check_seed, is_real, is_whole
from sims.compiled import resolve_backend

__all__ = ["CostSettings", "state_weights"]


def _non_negative(name: str, value: object) -> None:
    if not is_real(value) or value < 0:
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")


def state_weights(
    n_landmarks: int,
    position_weight: float = 1.0,
    heading_weight: float = 0.0,
    landmark_weight: float = 1.0,
) -> NDArray[np.float64]:
    """Diagonal of W: [position x2, heading, landmark x 2L].

    Parameters
    ----------
    n_landmarks : int
    position_weight, heading_weight, landmark_weight : float >= 0, not all zero

    Returns
    -------
    ndarray of shape (3 + 2L,)

    Examples
    --------
    The diagonal of W: robot position and landmarks 1, heading 0, by default:

    >>> import sims
    >>> sims.state_weights(2).tolist()
    [1.0, 1.0, 0.0, 1.0, 1.0, 1.0, 1.0]
    """
    for name, w in (("position_weight", position_weight), ("heading_weight", heading_weight),
                    ("landmark_weight", landmark_weight)):
        _non_negative(name, w)
    if position_weight == heading_weight == 0 and (landmark_weight == 0 or n_landmarks == 0):
        raise ValueError("the weights must not all be zero, got position, heading and landmark 0")
    return np.concatenate(
        [
            [position_weight, position_weight, heading_weight],
            np.full(2 * n_landmarks, float(landmark_weight)),
        ]
    )


@dataclass(frozen=True)
class CostSettings:
    """What a Monte Carlo cost is set with, besides its scenario and its own kind's settings.

    Both :class:`sims.costs.AMSECost` and :class:`sims.costs.PCRBCost` take one as
    ``settings=`` (or the same names as keywords). Each field is checked when the record is made,
    with a one-line ValueError naming it.

    Attributes
    ----------
    n_samples : int >= 1, default 100
        Monte Carlo journeys N.
    seed : int >= 0, default 0
        Common random numbers: the same seed and way-points give the same cost.
    discount : float in (0, 1] or None, default None
        None: the error at each journey's end; else the discounted sum over its steps.
    position_weight, heading_weight, landmark_weight : float >= 0
        The diagonal of W (defaults 1, 0, 1; not all zero).
    max_steps : int >= 0 or None, default None
        The journeys' step limit; None and 0: automatic (kept as None).
    backend : {"auto", "numpy", "numba"}, default "auto"
    time_weight, collision_penalty, clearance, clearance_weight : float >= 0, default 0
        The terms added to the estimation measure (:attr:`sims.costs.CostReport.terms`).

    Examples
    --------
    >>> import sims
    >>> settings = sims.CostSettings(n_samples=10, seed=3, time_weight=0.1)
    >>> cost = sims.AMSECost(sims.fixed_horizon_world(), settings=settings)
    >>> cost.n_samples, cost.settings == settings
    (10, True)
    >>> sims.CostSettings(discount=1.5)
    Traceback (most recent call last):
    ...
    ValueError: discount must be None or lie in (0, 1], got 1.5
    """

    n_samples: int = 100
    seed: int = 0
    discount: float | None = None
    position_weight: float = 1.0
    heading_weight: float = 0.0
    landmark_weight: float = 1.0
    max_steps: int | None = None
    backend: str = "auto"
    time_weight: float = 0.0
    collision_penalty: float = 0.0
    clearance: float = 0.0
    clearance_weight: float = 0.0

    def __post_init__(self) -> None:
        for name in ("time_weight", "collision_penalty", "clearance", "clearance_weight"):
            _non_negative(name, getattr(self, name))
            object.__setattr__(self, name, float(getattr(self, name)))
        object.__setattr__(self, "n_samples", check_count("n_samples", self.n_samples))
        object.__setattr__(self, "seed", check_seed(self.seed))
        discount = self.discount
        if discount is not None and (
            not is_real(discount) or not 0.0 < discount <= 1.0
        ):
            raise ValueError(f"discount must be None or lie in (0, 1], got {discount!r}")
        object.__setattr__(self, "discount", None if discount is None else float(discount))
        max_steps = self.max_steps
        if max_steps is not None and (
            not is_whole(max_steps) or max_steps < 0
        ):
            raise ValueError(f"max_steps must be None or an integer >= 0 (0 and None: "
                             f"automatic), got {max_steps!r}")
        # 0 is automatic, as in a config
        object.__setattr__(self, "max_steps", None if max_steps == 0 else max_steps)
        for name in ("position_weight", "heading_weight", "landmark_weight"):
            _non_negative(name, getattr(self, name))
        resolve_backend(self.backend)  # refuse a bad value now, not at the first evaluation

    @classmethod
    def of(cls, settings: CostSettings | None = None, **keywords: Any) -> CostSettings:
        """A cost's settings: ``settings`` (default all defaults) with ``keywords`` replaced.

        This is how a cost reads its arguments: ``AMSECost(world, settings, seed=3)`` is the
        record ``settings`` with another seed, ``AMSECost(world, seed=3)`` the defaults with it.

        Raises
        ------
        ValueError
            If ``settings`` is not a CostSettings, or naming a keyword whose value is bad.
        TypeError
            For a keyword that is no field of the record.

        Examples
        --------
        >>> from sims.costs import CostSettings
        >>> CostSettings.of(CostSettings(n_samples=10), seed=4) == CostSettings(10, 4)
        True
        """
        if settings is None:
            return cls(**keywords)
        if not isinstance(settings, cls):
            raise ValueError(f"settings must be a CostSettings or None, got "
                             f"{type(settings).__name__}")
        return replace(settings, **keywords) if keywords else settings

    def weights(self, n_landmarks: int) -> NDArray[np.float64]:
        """The diagonal of W in a world of ``n_landmarks`` (:func:`state_weights`)."""
        return state_weights(n_landmarks, self.position_weight, self.heading_weight,
                             self.landmark_weight)

    def as_dict(self) -> dict[str, object]:
        """The fields as keywords (what the costs also accept one by one)."""
        return asdict(self)
