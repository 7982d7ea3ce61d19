"""Posterior Cramer-Rao bounds of EKF-SLAM along a path: the NL and JML costs of DESIGN section 4.

The bound (Tichavsky, Muravchik & Nehorai 1998) for additive noise is run on its inverse
B_t = J_t^-1 by the covariance-form recursions of :mod:`sims.information` (re-exported here);
for the nonlinear model it is the usual additive-noise form of the bound, the one that exists
here because the odometry noise Q = G M G^T of the 3-D pose has rank 2 (Q^-1, which the general
recursion needs, does not exist). The model it runs on (F, Q and the information along the
journeys) is :mod:`sims.costs.bound_model`'s.

The variants of :class:`PCRBCost`, and which of them is a bound:

- ``"nl"`` (NL-PCRB, a bound): F, Q and E[H^T R^-1 H] averaged over the journeys (the field of
  view and the detections inside the expectation; at p_detect < 1 the expectation over the
  detections is taken in closed form, p_detect x the information of the landmarks in view,
  rather than over the journeys' own detection draws), then one recursion.
- ``"jml"`` (JML-PCRB, a bound; Hernandez, Ristic, Farina et al., the bound for a detection
  probability below one): the detection vector delta_t (which landmarks in view are detected,
  each with probability p_detect) is the mode. Conditioned on it,
  J_{t+1}(delta) = (Fbar J_t(delta)^-1 Fbar^T + Qbar)^-1 + sum_j delta_{t+1,j} E[H_j^T R_j^-1 H_j],
  with Fbar, Qbar and the per-landmark information E[1{j in view} H_j^T R_j^-1 H_j] averaged over
  the journeys as NL averages them, and the bound is B_T = E_delta[J_T(delta)^-1], estimated over
  M sampled miss patterns (``miss_patterns``; M recursions, about M times NL's recursion). The
  recursion's map J -> (F J^-1 F^T + Q)^-1 is concave and monotone, so E_delta[J_T(delta)] is at
  most NL's information and, by Jensen, E_delta[J_T(delta)^-1] >= (E_delta J_T(delta))^-1 >= NL:
  JML lies between NL and the error. At p_detect = 1 every pattern is all ones and JML is NL.
- ``"ekf_at_truth"`` (not a bound): one covariance recursion per journey on its own detections,
  an EKF's covariance linearised at that journey's true states, averaged over journeys. The mean
  of inverses is not the inverse of the mean information, so nothing makes it lie below the
  error; it tracks the filter's own trace and is close to the AMSE of a consistent filter.

:class:`PCRBCost` evaluates the bound on journeys from :func:`sims.rollout.simulate_truth`, which
steers on the true pose with the same noise streams as the AMSE rollouts; no filter is run.
Choices that the bound leaves open, and why they were made:

- F_t = df/dx and Q_t = G M G^T are evaluated at the true state x_t and the commanded control
  u_t (the mean of the noisy control the true robot drove with); the controls are treated as
  known inputs, as the bound of an open-loop system.
- R is evaluated at the true range |l_j - p_{t+1}|, which is the range whose noise the simulator
  draws (:func:`sims.rollout.observe_landmarks`). The EKF instead evaluates R at the range of its
  predicted estimate, because it does not know the truth.
- Both R and Q are the simulator's noise, not the filter's assumed noise: ``FilterSettings``'
  ``sensor_noise_scale`` and ``odometry_noise_scale`` describe what the filter believes, while
  the bound is a property of the data that any estimator sees. With the default scales of 1 the
  two are the same; with other scales the bound stays a lower bound of the true error that
  :class:`sims.costs.AMSECost` measures.
- After its last active step T_i a sample is frozen (no motion, no observation), so its step
  has F = I, Q = 0 and no information, and its bound stays at B_{T_i}. (``process_noise`` at the
  frozen control 0 is not zero, it holds the constant terms b_v, b_omega, so Q is zeroed
  explicitly.) The NL variant averages these frozen steps too: its model at step t is the
  mixture of the samples still driving and those already stopped, which is the expectation of
  the per-step terms over the same journeys whose final errors the AMSE averages.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sims.checks import is_whole
from sims.compiled import resolve_backend
from sims.costs.base import Cost, CostReport, discounted
from sims.costs.bound_model import BoundTerms, in_sight, working_state
from sims.costs.settings import CostSettings
from sims.information import (
    SingularMatrixError,
    add_information,
    add_measurements,
    cholesky,
    information_recursion,
    predict_covariance,
)
from sims.noise import PATTERN_STREAM, MissPatterns
from sims.rollout import Trajectories, simulate_truth, validate_waypoints
from sims.working import coupled_landmarks
from sims.world import Belief, Scenario

__all__ = [
    "PCRBCost",
    "PCRBBound",
    "MissPatterns",
    "in_sight",
    "SingularMatrixError",
    "predict_covariance",
    "add_information",
    "add_measurements",
    "information_recursion",
]

# The names that lived here before they found their own modules.
_cholesky, _Terms, _working_state, _PATTERN_STREAM = (cholesky, BoundTerms, working_state,
                                                      PATTERN_STREAM)

VARIANTS = ("nl", "jml", "ekf_at_truth")

#: Range of ``miss_patterns`` (M, the sampled detection patterns of the JML bound).
MISS_PATTERNS_RANGE = (1, 4096)


@dataclass(frozen=True, eq=False)
class PCRBBound:
    """The bound along N simulated journeys.

    Attributes
    ----------
    traces : ndarray of shape (N, T+1)
        trace(W B_t) of each sample at each time, frozen after its last active step. For NL
        every row is the single bound of the averaged model; for JML every row is the mean over
        the miss patterns of trace(W B_t(delta)); for ekf_at_truth row i is journey i's own.
    final : ndarray of shape (n, n)
        The bound matrix at the end: NL's B_T, JML's mean over patterns of B_T(delta), or
        ekf_at_truth's mean over samples of B_{T_i}^(i).
    trajectories : Trajectories
        The journeys the bound was evaluated on.
    pattern_traces : ndarray of shape (M, T+1) or None
        JML at p_detect < 1: trace(W B_t(delta_m)) of each miss pattern (their mean is every row
        of ``traces``), whose spread gives the Monte Carlo error of the pattern average. None
        for the other variants, and for JML at p_detect = 1 (one pattern, all ones: NL).
    """

    traces: NDArray[np.float64]
    final: NDArray[np.float64]
    trajectories: Trajectories
    pattern_traces: NDArray[np.float64] | None = None


def _pattern_bound(
    trajectories: Trajectories,
    P0: NDArray[np.float64],
    index: NDArray[np.int64],
    per_pattern: NDArray[np.float64],
    works: NDArray[np.float64],
    inverse: NDArray[np.int64],
    counts: NDArray[np.int64],
) -> PCRBBound:
    """The JML bound from the recursions of the distinct patterns: their traces (U, T+1) and
    working bounds (U, n_w, n_w), weighted by how many of the M patterns each stands for."""
    N, T = trajectories.controls.shape[:2]
    final = np.array(P0, dtype=float)
    if counts.size == 1:  # one recursion: its bound, with no rounding of a mean of copies
        trace, work = per_pattern[0], works[0]
    else:
        weights = counts / counts.sum()
        trace, work = weights @ per_pattern, np.tensordot(weights, works, axes=1)
    final[np.ix_(index, index)] = work
    traces = np.broadcast_to(trace, (N, T + 1)).copy()
    return PCRBBound(traces=traces, final=final, trajectories=trajectories,
                     pattern_traces=per_pattern[inverse])


class PCRBCost(Cost):
    """Posterior Cramer-Rao bound of the estimation error along a path (DESIGN section 4).

    The journeys come from :func:`sims.rollout.simulate_truth` (steering on the true pose, the
    same noise streams as :class:`sims.costs.AMSECost`); F, Q, H and R are evaluated on them as
    described in this module's docstring. Landmarks not detected at a step contribute nothing.

    - ``variant="nl"`` (a bound): F_t, Q_t and the information E[H^T R^-1 H] of each step are
      averaged over the N journeys (frozen samples included, as F = I, Q = 0, no information),
      and ONE recursion is run on the averaged model. At p_detect < 1 the information is
      p_detect x that of the landmarks in view (:func:`in_sight`): the exact expectation over
      the detections, which the Jensen order NL <= JML needs.
    - ``variant="jml"`` (a bound): the same averaged F_t, Q_t, and per landmark the information
      it gives when in view, E[1{in view} H_j^T R_j^-1 H_j]; one recursion per sampled miss
      pattern delta (which landmarks in view are detected, each with probability p_detect),
      B_T = E_delta[J_T(delta)^-1] as the mean over ``miss_patterns`` patterns (module notes).
      NL <= JML; at p_detect = 1 the patterns are all ones and JML is NL (one recursion).
    - ``variant="ekf_at_truth"`` (not a bound): one recursion per journey, conditioned on its
      own detections, all N at once, the covariances then averaged over samples: the covariance
      of an EKF linearised at each true trajectory. By Jensen it lies above NL, but it is not a
      lower bound of the error: it tracks the filter's own trace.

    With B_t the bound and T_i the last active step of sample i, ``value`` is

    - ``discount=None``: trace(W B_T) of the mean bound at the end (ekf_at_truth: the mean over
      samples of trace(W B_{T_i}^(i)));
    - ``0 < discount <= 1``: (1/N) sum_i sum_{t=1..T_i} discount^(T_i - t) trace(W B_t) with
      B_t = B_t^(i) for ekf_at_truth and the single shared bound for NL and JML (each sample
      weighting the shared bound with its own T_i, as :class:`sims.costs.AMSECost` weights its
      own errors); a sample with T_i = 0 contributes trace(W B_0).

    ``filter_trace`` is trace(W B) at the end (the final-time value); ``n_seen`` and
    ``path_length`` are the means over the simulated journeys.

    Landmarks that no journey detects and that the prior does not correlate with anything keep
    their prior blocks exactly, so the recursion runs on the robot and the other landmarks only.

    Parameters
    ----------
    scenario : Scenario
    variant : {"nl", "jml", "ekf_at_truth"}, default "nl"
    settings : CostSettings, optional
        The settings shared with :class:`sims.costs.AMSECost` (:class:`sims.costs.CostSettings`);
        default all defaults. With the same ``n_samples`` and ``seed``, the true worlds and noise
        streams are those of an AMSECost (its journeys differ, because it steers on the filter's
        estimate). ``max_steps`` is passed to :func:`sims.rollout.simulate_truth`; the time term
        charges the mean duration. ``backend``: ``"numpy"``, the batched recursions of this
        module (the reference); ``"numba"``, the journeys and the recursions compiled
        (:mod:`sims.compiled`), one sample or pattern at a time; ``"auto"``: numba when it can
        be imported.
    miss_patterns : int in [1, 4096], default 16
        JML only: M, the detection patterns sampled for E_delta (a cost setting: the time of the
        bound grows about linearly in M, its Monte Carlo error as 1/sqrt(M); see
        :attr:`PCRBBound.pattern_traces`). Drawn from the seed (:class:`MissPatterns`), so the
        cost is deterministic in theta under common random numbers. Unused at p_detect = 1.
        Keyword only.
    **keywords
        Any field of :class:`~sims.costs.CostSettings` by name (``n_samples``, ``seed``,
        ``discount``, the weights, ``max_steps``, ``backend`` and the terms, as for
        :class:`sims.costs.AMSECost`), replacing that of ``settings``.

    Examples
    --------
    The bound lies below the AMSE of the same journeys:

    >>> import sims
    >>> world = sims.fixed_horizon_world()
    >>> path = [[10.0, 3.0], [20.0, 0.0]]
    >>> nl = sims.PCRBCost(world, variant="nl", n_samples=10, seed=0).value(path)
    >>> bool(0 < nl < sims.AMSECost(world, n_samples=10, seed=0).value(path))
    True
    """

    def __init__(
        self,
        scenario: Scenario,
        variant: str = "nl",
        settings: CostSettings | None = None,
        *,
        miss_patterns: int = 16,
        **keywords: Any,
    ) -> None:
        if not isinstance(variant, str) or variant not in VARIANTS:
            raise ValueError(
                f"variant must be one of {', '.join(map(repr, VARIANTS))}, got {variant!r}"
            )
        low, high = MISS_PATTERNS_RANGE
        if not is_whole(miss_patterns) or not low <= miss_patterns <= high:
            raise ValueError(
                f"miss_patterns must be an integer in [{low}, {high}], got {miss_patterns!r}"
            )
        self._set_common(scenario, CostSettings.of(settings, **keywords))
        if np.any(self.scenario.unknown):
            # The recursion starts every landmark from its prior block, which a filter with
            # delayed initialisation ignores: the result would not bound that filter.
            raise ValueError(
                f"PCRBCost cannot bound a scenario with landmarks unknown to the filter "
                f"(Scenario.unknown marks {int(np.sum(self.scenario.unknown))}); use AMSECost"
            )
        self.variant = variant
        self.miss_patterns = int(miss_patterns)
        self._patterns: MissPatterns | None = None

    def patterns(self, steps: int) -> NDArray[np.bool_]:
        """The JML bound's miss patterns delta for ``steps`` steps, array of shape (M, steps, L).

        delta[m, t, j]: whether landmark j, if in view after step t, is detected in pattern m
        (probability ``scenario.sensor.p_detect``). Drawn on first use from the seed and kept.
        """
        if self._patterns is None:
            self._patterns = MissPatterns(self.seed, self.miss_patterns, self.scenario.n_landmarks)
        return self._patterns.detected(steps, self.scenario.sensor.p_detect)

    def _distinct_patterns(
        self, sight: Trajectories, landmarks: NDArray[np.int64]
    ) -> tuple[NDArray[np.bool_], NDArray[np.int64], NDArray[np.int64]]:
        """The distinct miss patterns where they matter, (U, T, La), and how the M map to them.

        A pattern's entry matters only where some journey has that working landmark in view at
        that step (elsewhere its information is zero either way), so patterns equal there run
        one recursion: at most M, often fewer on short paths or with few landmarks in view.
        Returns the distinct patterns, the index of each of the M among them, and their counts.
        """
        T = sight.controls.shape[1]
        matters = sight.detections[:, :, landmarks].any(axis=0)  # (T, La)
        delta = self.patterns(T)[:, :, landmarks] & matters
        M = delta.shape[0]
        if delta.size == 0:  # nothing in view, or no step: one (empty) pattern
            return delta[:1], np.zeros(M, dtype=np.int64), np.array([M])
        distinct, inverse, counts = np.unique(
            delta.reshape(M, -1), axis=0, return_inverse=True, return_counts=True
        )
        return distinct.reshape(distinct.shape[0], T, landmarks.size), inverse.reshape(M), counts

    def trajectories(self, waypoints: ArrayLike, belief: Belief | None = None) -> Trajectories:
        """The journeys behind the cost (same seed, same samples, the cost's own noise)."""
        return self._journeys(simulate_truth, waypoints, belief)

    def bound(self, waypoints: ArrayLike, belief: Belief | None = None) -> PCRBBound:
        """The bound along the journeys of ``waypoints`` from ``belief`` (default prior).

        Parameters
        ----------
        waypoints : array_like of shape (K, 2)
        belief : Belief, optional

        Returns
        -------
        PCRBBound
        """
        wp = validate_waypoints(waypoints)
        p_detect = self.scenario.sensor.p_detect
        if p_detect >= 1.0 or self.variant == "ekf_at_truth":
            journeys, sight = self.trajectories(wp, belief), None  # checks the belief
        else:
            # The bounds need the landmarks in view, detected or not: the same journeys with a
            # sensor that detects all it sees (the path and the noise do not depend on it),
            # whose detections with this sensor are those in view with a uniform < p_detect,
            # the rule of the simulation itself.
            seeing = replace(self.scenario, sensor=replace(self.scenario.sensor, p_detect=1.0))
            sight = self._journeys(simulate_truth, wp, belief, seeing)
            T = sight.controls.shape[1]
            self.noise.ensure(T)
            detected = sight.detections & (self.noise.uniforms[:, :T] < p_detect)
            journeys = replace(sight, detections=detected)
        start = self.scenario.prior if belief is None else belief
        return self._bound(journeys, start.cov, sight)

    def bound_of(self, trajectories: Trajectories, P0: ArrayLike) -> PCRBBound:
        """The bound along given journeys, from the prior covariance ``P0`` (n, n).

        Parameters
        ----------
        trajectories : Trajectories
            Journeys in this cost's scenario, e.g. from :func:`sims.rollout.simulate_truth`
            with an ``initial_truth``.
        P0 : array_like of shape (n, n)
            The covariance the journeys' true worlds were drawn with.

        Returns
        -------
        PCRBBound

        Notes
        -----
        At p_detect < 1 NL and JML need the landmarks in view whether detected or not; they are
        found from the true states (:func:`in_sight`). :meth:`bound` knows them from its own
        simulation and does not recompute them.
        """
        if not isinstance(trajectories, Trajectories):
            raise ValueError(
                f"trajectories must be a Trajectories, got {type(trajectories).__name__}"
            )
        if trajectories.true_states.shape[-1] != self.scenario.n_state:
            raise ValueError(
                f"trajectories must have n = {self.scenario.n_state} states, got "
                f"n = {trajectories.true_states.shape[-1]}"
            )
        return self._bound(trajectories, P0, None)

    def _bound(
        self, trajectories: Trajectories, P0: ArrayLike, sight: Trajectories | None
    ) -> PCRBBound:
        """:meth:`bound_of`, with the journeys' in-view masks as ``sight.detections`` if known
        (else :func:`in_sight` finds them where they are needed)."""
        P0 = np.asarray(P0, dtype=float)
        # At p_detect = 1 every miss pattern is all ones: JML's one recursion is NL's.
        variant, p_detect = self.variant, self.scenario.sensor.p_detect
        if sight is None and p_detect < 1.0 and variant in ("nl", "jml"):
            sight = replace(trajectories, detections=in_sight(self.scenario, trajectories))
        if variant == "jml" and p_detect >= 1.0:
            variant = "nl"
        if resolve_backend(self.backend) == "numba":
            return self._compiled_bound(trajectories, P0, variant, sight)
        if variant == "nl" and p_detect < 1.0:
            # E over the detections in closed form: p_detect x the information in view.
            traces, final = BoundTerms(self.scenario, sight, P0).nl(self.weights, p_detect)
            return PCRBBound(traces=traces, final=final, trajectories=trajectories)
        if variant == "jml":
            terms = BoundTerms(self.scenario, sight, P0)
            distinct, inverse, counts = self._distinct_patterns(sight, terms.landmarks)
            per_pattern, works = terms.jml(self.weights, distinct)
            return _pattern_bound(trajectories, P0, terms.index, per_pattern, works, inverse,
                                  counts)
        terms = BoundTerms(self.scenario, trajectories, P0)
        if variant == "nl":
            traces, final = terms.nl(self.weights)
        else:
            traces, final = terms.ekf_at_truth(self.weights)
        return PCRBBound(traces=traces, final=final, trajectories=trajectories)

    def _compiled_bound(
        self, trajectories: Trajectories, P0: NDArray[np.float64], variant: str,
        sight: Trajectories | None,
    ) -> PCRBBound:
        """:meth:`bound_of` by the compiled recursions (the same bound, to rounding)."""
        from sims.compiled.journeys import jml_bound, miss_pattern_bound, nl_bound

        n, scenario, w = self.scenario.n_state, self.scenario, self.weights
        if P0.shape != (n, n):
            raise ValueError(f"P0 must have shape ({n}, {n}), got shape {P0.shape}")
        p_detect = scenario.sensor.p_detect
        if sight is None:
            sight = trajectories
        landmarks, index = working_state(P0, sight.detections)
        if P0.flags.writeable:
            # A Belief's covariance (read-only) was checked when the Belief was made; numpy's
            # threaded Cholesky of a large one costs more than the whole bound on a busy machine.
            cholesky(P0[np.ix_(index, index)], "P0")
        N, T = trajectories.controls.shape[:2]
        outside = np.ones(n, dtype=bool)
        outside[index] = False
        constant = float(np.sum(w[outside] * np.diag(P0)[outside]))
        if variant == "jml":
            distinct, inverse, counts = self._distinct_patterns(sight, landmarks)
            per_pattern, works, failed = miss_pattern_bound(
                sight, P0[np.ix_(index, index)], landmarks, distinct, scenario.robot,
                scenario.sensor, w[index],
            )
            if failed:
                first = int(np.argmax(inverse == failed - 1))
                raise SingularMatrixError(
                    f"the information of miss pattern {first} is not positive semi-definite"
                )
            return _pattern_bound(trajectories, P0, index, per_pattern + constant, works,
                                  inverse, counts)
        if variant == "ekf_at_truth":
            traces, final, failed = jml_bound(
                trajectories, P0, coupled_landmarks(P0), scenario.robot, scenario.sensor, w
            )
            if failed:
                raise SingularMatrixError(
                    f"I + U^T P U (the covariance P must be positive semi-definite) is not "
                    f"positive definite (sample {failed - 1})"
                )
            return PCRBBound(traces=traces, final=final, trajectories=trajectories)
        trace, work = nl_bound(
            sight, P0[np.ix_(index, index)], landmarks, scenario.robot, scenario.sensor,
            w[index], detection=min(p_detect, 1.0),
        )
        if not np.all(np.isfinite(trace)):
            step = int(np.argmax(~np.isfinite(trace))) - 1
            raise SingularMatrixError(
                f"at step t = {step}: the information of the averaged model is not positive "
                "semi-definite"
            )
        trace = trace + constant
        final = np.array(P0, dtype=float)
        final[np.ix_(index, index)] = work
        traces = np.broadcast_to(trace, (N, T + 1)).copy()
        return PCRBBound(traces=traces, final=final, trajectories=trajectories)

    def __call__(self, waypoints: ArrayLike, belief: Belief | None = None) -> CostReport:
        """Evaluate the bound's cost of driving ``waypoints``.

        Parameters
        ----------
        waypoints : array_like of shape (K, 2)
        belief : Belief, optional
            Starting belief, default ``scenario.prior``.

        Returns
        -------
        CostReport

        Raises
        ------
        ValueError
            For way-points that are not a finite (K, 2) array, or a belief of the wrong size.
        """
        return self._timed(self.bound, waypoints, belief)

    def report(self, result: PCRBBound, seconds: float = 0.0) -> CostReport:
        """The cost figures of a computed bound."""
        traj = result.trajectories
        last = traj.steps
        per_sample = discounted(result.traces, last, self.discount)
        # Samples are frozen after T_i, so the last column is each one's bound at its end.
        final = float(np.mean(result.traces[:, -1]))
        value = final if self.discount is None else float(np.mean(per_sample))
        positions = traj.true_states[:, :, :2]
        driven = np.sum(np.hypot(*np.moveaxis(np.diff(positions, axis=1), -1, 0)), axis=1)
        # ekf_at_truth is a mean over journeys of their own covariances; NL and JML are bounds
        # of the averaged model (JML's average is over miss patterns, not journeys).
        samples = ((result.traces[:, -1] if self.discount is None else per_sample)
                   if self.variant == "ekf_at_truth" else None)
        value, samples, terms, measures = self._with_terms(value, samples, positions, last,
                                                           traj.collided, traj.nominal_steps)
        return CostReport(
            value=value,
            filter_trace=final,
            n_seen=float(np.mean(traj.detections.any(axis=1).sum(axis=1))),
            path_length=float(np.mean(driven)),
            seconds=float(seconds),
            samples=samples,
            terms=terms,
            measures=measures,
        )
