"""The base of every cost: :class:`Cost`, its :class:`CostReport`, and the weight W of the error.

A cost maps way-points (K, 2) (and optionally a starting belief) to a :class:`CostReport`;
:class:`sims.costs.AMSECost` and :class:`sims.costs.PCRBCost` subclass :class:`Cost`.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from numbers import Integral, Real

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sims.compiled import resolve_backend
from sims.rollout import SampleNoise
from sims.world import Belief, Scenario

__all__ = ["CostReport", "Cost", "state_weights"]


@dataclass(frozen=True)
class CostReport:
    """What one cost evaluation found.

    Attributes
    ----------
    value : float
        The cost (smaller is better).
    filter_trace : float
        trace(W P_T) of the filter at each sample's end, averaged over samples: the filter's own
        belief of the error that ``value`` measures.
    n_seen : float
        Mean over samples of the number of distinct landmarks observed.
    path_length : float
        Mean over samples of the true distance driven, m.
    seconds : float
        Wall-clock time of the evaluation.
    samples : ndarray of shape (N,) or None
        The per-journey values whose mean is ``value`` (read-only), where the cost is such a
        mean (the AMSE, the JML bound); None otherwise (the NL bound is one recursion). Two
        reports on the same journeys give paired samples, hence a standard error of their ratio.
    """

    value: float
    filter_trace: float
    n_seen: float
    path_length: float
    seconds: float
    samples: NDArray[np.float64] | None = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        if self.samples is not None:
            samples = np.array(self.samples, dtype=float).reshape(-1)
            samples.setflags(write=False)
            object.__setattr__(self, "samples", samples)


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
    """
    weights = {
        "position_weight": position_weight,
        "heading_weight": heading_weight,
        "landmark_weight": landmark_weight,
    }
    for name, w in weights.items():
        if isinstance(w, bool) or not isinstance(w, Real) or not math.isfinite(w) or w < 0:
            raise ValueError(f"{name} must be a finite number >= 0, got {w!r}")
    if position_weight == heading_weight == 0 and (landmark_weight == 0 or n_landmarks == 0):
        raise ValueError("the weights must not all be zero, got position, heading and landmark 0")
    return np.concatenate(
        [
            [position_weight, position_weight, heading_weight],
            np.full(2 * n_landmarks, float(landmark_weight)),
        ]
    )


class Cost(ABC):
    """A cost of way-points: ``cost(waypoints, belief=None) -> CostReport``.

    Subclasses implement :meth:`__call__`; :meth:`value` returns the float alone.

    A Monte Carlo cost keeps the noise of its N journeys (:attr:`noise`): it does not depend on
    the way-points, so it is drawn once, on first use, and reused by every evaluation (common
    random numbers without redrawing). It is not pickled: a copy sent to a worker process draws
    the same numbers again there.
    """

    scenario: Scenario

    @abstractmethod
    def __call__(self, waypoints: ArrayLike, belief: Belief | None = None) -> CostReport:
        """Evaluate the cost of driving ``waypoints`` (K, 2) from ``belief`` (default prior)."""

    def value(self, waypoints: ArrayLike, belief: Belief | None = None) -> float:
        """The cost alone, ``self(waypoints, belief).value``."""
        return self(waypoints, belief).value

    def _set_common(
        self,
        scenario: Scenario,
        n_samples: int,
        seed: int,
        discount: float | None,
        position_weight: float,
        heading_weight: float,
        landmark_weight: float,
        max_steps: int | None,
        backend: str = "auto",
    ) -> None:
        """Validate and keep the settings every Monte Carlo cost has (ValueError naming one)."""
        if not isinstance(scenario, Scenario):
            raise ValueError(f"scenario must be a Scenario, got {type(scenario).__name__}")
        if isinstance(n_samples, bool) or not isinstance(n_samples, Integral) or n_samples < 1:
            raise ValueError(f"n_samples must be an integer >= 1, got {n_samples!r}")
        if isinstance(seed, bool) or not isinstance(seed, Integral) or seed < 0:
            raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
        if discount is not None and (
            isinstance(discount, bool)
            or not isinstance(discount, Real)
            or not 0.0 < discount <= 1.0
        ):
            raise ValueError(f"discount must be None or lie in (0, 1], got {discount!r}")
        if max_steps is not None and (
            isinstance(max_steps, bool) or not isinstance(max_steps, Integral) or max_steps < 0
        ):
            raise ValueError(f"max_steps must be None or an integer >= 0 (0 and None: "
                             f"automatic), got {max_steps!r}")
        max_steps = None if max_steps == 0 else max_steps  # 0 is automatic, as in a config
        self.scenario = scenario
        self.n_samples = int(n_samples)
        self.seed = int(seed)
        self.discount = None if discount is None else float(discount)
        self.weights = state_weights(
            scenario.n_landmarks, position_weight, heading_weight, landmark_weight
        )
        self.max_steps = max_steps
        resolve_backend(backend)  # refuse a bad value now, not at the first evaluation
        self.backend = backend
        self._noise: SampleNoise | None = None

    @property
    def noise(self) -> SampleNoise:
        """The standard noise of this cost's N journeys, drawn on first use and grown on demand."""
        if self._noise is None:
            self._noise = SampleNoise(self.seed, self.n_samples, self.scenario.n_landmarks)
        return self._noise

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_noise"] = None
        return state
