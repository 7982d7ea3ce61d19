"""The base of every cost: :class:`Cost`, its :class:`CostReport`, and the weight W of the error.

A cost maps way-points (K, 2) (and optionally a starting belief) to a :class:`CostReport`;
:class:`sims.costs.AMSECost` and :class:`sims.costs.PCRBCost` subclass :class:`Cost`.
"""

from __future__ import annotations

import math
import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sims.costs.settings import CostSettings, state_weights
from sims.noise import SampleNoise
from sims.world import Belief, Scenario

__all__ = ["CostReport", "Cost", "CostSettings", "state_weights", "discounted", "wall_distances",
           "journey_measures", "TERMS"]

#: The names of a cost's terms, in the order :attr:`CostReport.terms` lists them.
TERMS = ("estimation", "time", "collision", "clearance")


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
        mean (the AMSE, ``ekf_at_truth``); None otherwise (the NL and JML bounds are
        recursions of the model averaged over the journeys). Two
        reports on the same journeys give paired samples, hence a standard error of their ratio.
        They include the weighted terms of each journey.
    terms : mapping of str to float
        The weighted terms whose sum is ``value`` (to rounding): "estimation" (the error
        measure), "time" (``time_weight`` x mean nominal duration: a journey stopped by a
        wall is charged the time it would have needed, :func:`journey_measures`), "collision"
        (``collision_penalty`` x fraction of journeys that hit a wall) and "clearance"
        (``clearance_weight`` x mean clearance violation). Empty for a report made without them.
    measures : mapping of str to float
        The unweighted means behind the terms: "duration" (s), "collision_fraction" and
        "clearance_violation" (m s); see :func:`journey_measures`. Empty where unknown.

    Examples
    --------
    >>> import sims
    >>> report = sims.AMSECost(sims.fixed_horizon_world(), n_samples=5)([[20.0, 0.0]])
    >>> bool(report.path_length > 19.0), bool(report.n_seen <= 5), sorted(report.terms)
    (True, True, ['clearance', 'collision', 'estimation', 'time'])
    """

    value: float
    filter_trace: float
    n_seen: float
    path_length: float
    seconds: float
    samples: NDArray[np.float64] | None = field(default=None, compare=False, repr=False)
    terms: Mapping[str, float] = field(default_factory=dict, compare=False)
    measures: Mapping[str, float] = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        if self.samples is not None:
            samples = np.array(self.samples, dtype=float).reshape(-1)
            samples.setflags(write=False)
            object.__setattr__(self, "samples", samples)
        # Plain dicts (copies), not read-only proxies: a report travels to and from worker
        # processes, and a mapping proxy cannot be pickled.
        object.__setattr__(self, "terms", {str(k): float(v) for k, v in dict(self.terms).items()})
        object.__setattr__(self, "measures",
                           {str(k): float(v) for k, v in dict(self.measures).items()})


def wall_distances(points: ArrayLike, segments: ArrayLike) -> NDArray[np.float64]:
    """Distance from each point to the nearest of the segments.

    Written out in numpy (a projection clipped to each segment) so that every journey's every
    step is one array operation; shapely's distance, point by point, is the reference in the
    tests.

    Parameters
    ----------
    points : array_like of shape (..., 2)
    segments : array_like of shape (W, 4)
        ``[x1, y1, x2, y2]`` per segment, W >= 1.

    Returns
    -------
    ndarray of shape (...)
    """
    pts = np.asarray(points, dtype=float)
    seg = np.asarray(segments, dtype=float).reshape(-1, 4)
    if seg.shape[0] == 0:
        raise ValueError("wall_distances needs at least one segment")
    flat = pts.reshape(-1, 2)
    a, d = seg[:, :2], seg[:, 2:] - seg[:, :2]
    length2 = np.einsum("wk,wk->w", d, d)
    best = np.full(flat.shape[0], np.inf)
    chunk = max(1, 2**20 // seg.shape[0])  # bounded memory: (chunk, W) at a time
    for lo in range(0, flat.shape[0], chunk):
        rel = flat[lo:lo + chunk, None, :] - a[None, :, :]  # (P, W, 2)
        with np.errstate(invalid="ignore", divide="ignore"):
            u = np.einsum("pwk,wk->pw", rel, d) / length2
        u = np.clip(np.where(length2 > 0, u, 0.0), 0.0, 1.0)
        gap = rel - u[..., None] * d[None, :, :]
        best[lo:lo + chunk] = np.sqrt(np.min(np.einsum("pwk,pwk->pw", gap, gap), axis=1))
    return best.reshape(pts.shape[:-1])


def journey_measures(
    positions: ArrayLike,
    steps: ArrayLike,
    collided: ArrayLike,
    dt: float,
    segments: ArrayLike,
    clearance: float,
    nominal_steps: ArrayLike | None = None,
) -> dict[str, NDArray[np.float64]]:
    """Per-journey duration, collision and clearance violation.

    With T_i the last active step of journey i, p_t^(i) its true position after step t and
    T*_i its nominal steps (``nominal_steps``, default T_i):

    - ``duration``: T*_i dt, s: the time the journey needs. A journey a wall stopped has
      T*_i >= T_i, the steps of the same journey without the walls
      (:attr:`sims.rollout.Rollout.nominal_steps`), so that crashing never buys time;
    - ``collision``: 1 if the journey hit a wall, else 0;
    - ``clearance_violation``: sum_{t=1..T_i} max(0, c - d(p_t^(i))) dt, m s, where c is
      ``clearance`` and d the distance to the nearest wall edge (0 without walls or with c = 0):
      the time spent closer than c to a wall, each step weighted by how much closer.

    Parameters
    ----------
    positions : array_like of shape (N, T+1, 2)
        True positions, p_0 first.
    steps : array_like of int, shape (N,)
    collided : array_like of bool, shape (N,)
    dt : float
    segments : array_like of shape (W, 4)
        The walls' edges (W may be 0).
    clearance : float >= 0
    nominal_steps : array_like of int, shape (N,), optional
        The steps each journey needs; default ``steps``.

    Returns
    -------
    dict of str to ndarray of shape (N,)
    """
    p = np.asarray(positions, dtype=float)
    last = np.asarray(steps, dtype=np.int64)
    needed = last if nominal_steps is None else np.asarray(nominal_steps, dtype=np.int64)
    seg = np.asarray(segments, dtype=float).reshape(-1, 4)
    N = p.shape[0]
    violation = np.zeros(N)
    if clearance > 0 and seg.shape[0] > 0 and p.shape[1] > 1:
        depth = np.maximum(0.0, clearance - wall_distances(p[:, 1:], seg))  # (N, T)
        active = np.arange(1, p.shape[1])[None, :] <= last[:, None]
        violation = np.sum(np.where(active, depth, 0.0), axis=1) * dt
    return {
        "duration": needed * float(dt),
        "collision": np.asarray(collided, dtype=bool).astype(float),
        "clearance_violation": violation,
    }


def discounted(
    per_step: NDArray[np.float64], last: NDArray[np.int64], discount: float | None
) -> NDArray[np.float64]:
    """Per-sample cost from per-step values: what every cost makes of e_t^T W e_t or trace(W B_t).

    Parameters
    ----------
    per_step : ndarray of shape (N, T+1)
        The value of each sample at each time.
    last : ndarray of int, shape (N,)
        Each sample's last active step T_i.
    discount : float in (0, 1] or None
        None: the value at T_i; else sum_{t=1..T_i} discount^(T_i - t) value_t, and the value
        at t = 0 for a sample with T_i = 0.

    Returns
    -------
    ndarray of shape (N,)

    Examples
    --------
    >>> import numpy as np
    >>> from sims.costs.base import discounted
    >>> values = np.array([[1.0, 2.0, 4.0], [3.0, 5.0, 5.0]])
    >>> discounted(values, np.array([2, 0]), None).tolist()
    [4.0, 3.0]
    >>> discounted(values, np.array([2, 0]), 0.5).tolist()  # 0.5 * 2 + 4, and T_i = 0
    [5.0, 3.0]
    """
    N = per_step.shape[0]
    if discount is None:
        return per_step[np.arange(N), last]
    t = np.arange(per_step.shape[1])
    exponent = last[:, None] - t[None, :]
    live = (t[None, :] >= 1) & (exponent >= 0)
    # The powers by math.pow (the C library's): numpy's SIMD power rounds differently on CPUs
    # with AVX-512, and the cost would then differ in its last bits between machines.
    powers = np.array([math.pow(discount, k) for k in range(per_step.shape[1])], dtype=float)
    factor = np.where(live, powers[np.maximum(exponent, 0)], 0.0)
    per_sample = np.sum(factor * per_step, axis=1)
    return np.where(last == 0, per_step[:, 0], per_sample)


class Cost(ABC):
    """A cost of way-points: ``cost(waypoints, belief=None) -> CostReport``.

    Subclasses implement :meth:`__call__`; :meth:`value` returns the float alone.

    A Monte Carlo cost keeps the noise of its N journeys (:attr:`noise`): it does not depend on
    the way-points, so it is drawn once, on first use, and reused by every evaluation (common
    random numbers without redrawing). It is not pickled: a copy sent to a worker process draws
    the same numbers again there.

    Examples
    --------
    Every cost of the package is one, and so is a cost of your own that implements ``__call__``:

    >>> import sims
    >>> isinstance(sims.AMSECost(sims.fixed_horizon_world()), sims.Cost)
    True
    """

    scenario: Scenario

    @abstractmethod
    def __call__(self, waypoints: ArrayLike, belief: Belief | None = None) -> CostReport:
        """Evaluate the cost of driving ``waypoints`` (K, 2) from ``belief`` (default prior)."""

    def value(self, waypoints: ArrayLike, belief: Belief | None = None) -> float:
        """The cost alone, ``self(waypoints, belief).value``."""
        return self(waypoints, belief).value

    def _set_common(self, scenario: Scenario, settings: CostSettings) -> None:
        """Keep the settings every Monte Carlo cost has, checked (ValueError naming one)."""
        if not isinstance(scenario, Scenario):
            raise ValueError(f"scenario must be a Scenario, got {type(scenario).__name__}")
        self.settings = settings
        self.scenario = scenario
        # The settings as plain attributes too, as every cost had them before the record.
        for name in ("n_samples", "seed", "discount", "max_steps", "backend", "time_weight",
                     "collision_penalty", "clearance", "clearance_weight"):
            setattr(self, name, getattr(settings, name))
        self.weights = settings.weights(scenario.n_landmarks)
        self._noise: SampleNoise | None = None

    def _timed(self, simulate: Callable[[ArrayLike, Belief | None], Any], waypoints: ArrayLike,
               belief: Belief | None) -> CostReport:
        """``self.report`` of ``simulate(waypoints, belief)``, with the seconds it all took: how
        a Monte Carlo cost's ``__call__`` evaluates (its journeys, then their figures)."""
        start = time.perf_counter()
        result = simulate(waypoints, belief)
        return self.report(result, time.perf_counter() - start)  # type: ignore[attr-defined]

    def _journeys(
        self, simulate: Callable[..., Any], waypoints: ArrayLike, belief: Belief | None = None,
        scenario: Scenario | None = None,
    ) -> Any:
        """``simulate`` (:func:`sims.rollout.rollout` or :func:`~sims.rollout.simulate_truth`) of
        the cost's journeys: its N samples, seed, step limit, backend and noise, in ``scenario``
        (default the cost's own)."""
        return simulate(
            self.scenario if scenario is None else scenario, waypoints, self.n_samples,
            self.seed, belief=belief, max_steps=self.max_steps, backend=self.backend,
            noise=self.noise,
        )

    def _with_terms(
        self,
        value: float,
        samples: NDArray[np.float64] | None,
        positions: NDArray[np.float64],
        steps: NDArray[np.int64],
        collided: NDArray[np.bool_],
        nominal_steps: NDArray[np.int64] | None = None,
    ) -> tuple[float, NDArray[np.float64] | None, dict[str, float], dict[str, float]]:
        """The estimation value and samples with the weighted terms added, and the terms.

        The time term charges each journey its ``nominal_steps`` (the journeys' own
        ``nominal_steps``: a journey stopped by a wall is charged the time it would have
        needed, not the time it lasted). A term of weight 0 adds exactly 0.0, so a cost
        without terms is unchanged bit for bit.
        """
        per = journey_measures(positions, steps, collided, self.scenario.robot.dt,
                               self.scenario.walls.segments, self.clearance, nominal_steps)
        weighted = {
            "time": self.time_weight * per["duration"],
            "collision": self.collision_penalty * per["collision"],
            "clearance": self.clearance_weight * per["clearance_violation"],
        }
        terms = {"estimation": float(value)}
        terms.update({name: float(np.mean(v)) for name, v in weighted.items()})
        total = float(value)
        for name in ("time", "collision", "clearance"):
            total += terms[name]
        if samples is not None:
            samples = samples + weighted["time"] + weighted["collision"] + weighted["clearance"]
        measures = {
            "duration": float(np.mean(per["duration"])),
            "collision_fraction": float(np.mean(per["collision"])),
            "clearance_violation": float(np.mean(per["clearance_violation"])),
        }
        return total, samples, terms, measures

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
