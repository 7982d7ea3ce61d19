"""The benchmark's statistics: Student-t intervals, paired differences, Holm's correction, ranks.

Every interval is at level :data:`CONFIDENCE` unless told; the paired differences are over the
trials two planners share (the same maps, the same real-run noise). A trial that hit a wall is
charged so that crashing never pays (:func:`charge_crashes`), and the planners are ranked on
the charged errors (:func:`rank_planners`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import scipy.stats

__all__ = ["CONFIDENCE", "interval", "paired_difference", "holm", "holm_family",
           "charge_crashes", "rank_planners"]

#: The level of every interval of the leaderboard.
CONFIDENCE = 0.95


def interval(values: Sequence[float], confidence: float = CONFIDENCE) -> dict[str, Any]:
    """Mean, standard deviation, standard error and Student-t interval of ``values``.

    The interval is mean ± t_{(1+c)/2, n-1} s / sqrt(n) (``scipy.stats.t``); with one value
    its bounds are None (there is no spread to estimate).
    """
    a = np.asarray(values, dtype=float)
    n = int(a.size)
    if n == 0:
        raise ValueError("an interval needs at least one value")
    mean = float(np.mean(a))
    if n < 2:
        return {"mean": mean, "std": None, "sem": None, "low": None, "high": None, "n": n}
    std = float(np.std(a, ddof=1))
    sem = float(scipy.stats.sem(a))
    half = float(scipy.stats.t.ppf(0.5 + confidence / 2, n - 1)) * sem
    return {"mean": mean, "std": std, "sem": sem, "low": mean - half, "high": mean + half,
            "n": n}


def paired_difference(a: Mapping[int, float], b: Mapping[int, float],
                      confidence: float = CONFIDENCE) -> dict[str, Any] | None:
    """a - b over the trials both have (the same maps), with its interval and significance.

    ``t_critical`` is t_{(1+c)/2, n-1}; ``significant`` is whether the mean difference is more
    than ``t_critical`` standard errors from 0 (the interval excludes 0; False with fewer than
    two common trials); ``p_value`` is the two-sided paired t-test's, 2 P(T_{n-1} > |mean|/sem)
    (None with fewer than two common trials; 0 or 1 when every difference is the same). None if
    no trial is common. ``holm_significant`` is filled in by :func:`holm` over a family.
    """
    common = sorted(set(a) & set(b))
    if not common:
        return None
    d = [a[k] - b[k] for k in common]
    out = interval(d, confidence)
    out["trials"] = common
    sem, n = out["sem"], out["n"]
    critical = float(scipy.stats.t.ppf(0.5 + confidence / 2, n - 1)) if n >= 2 else None
    out["t_critical"] = critical
    if sem is None:
        p_value = None
    elif sem == 0.0:
        p_value = 1.0 if out["mean"] == 0.0 else 0.0
    else:
        p_value = float(2.0 * scipy.stats.t.sf(abs(out["mean"]) / sem, n - 1))
    out["p_value"] = p_value
    out["significant"] = bool(sem is not None and abs(out["mean"]) > critical * sem)
    out["holm_significant"] = out["significant"]  # a family of one until holm() says
    return out


def holm(p_values: Sequence[float | None], alpha: float = 1.0 - CONFIDENCE
         ) -> tuple[list[float | None], list[bool]]:
    """Holm's step-down correction of a family of p-values (None: not tested).

    With the m p-values sorted, p_(1) <= ... <= p_(m), the adjusted value of the i-th is
    max_{j <= i} min(1, (m - j + 1) p_(j)), and a comparison is rejected when its adjusted
    p-value is <= ``alpha``: the family-wise error rate is at most ``alpha`` (Holm 1979).
    Hand-written: scipy has no Holm correction (``scipy.stats.false_discovery_control`` does
    Benjamini-Hochberg), and statsmodels is not a dependency for twelve lines.

    Returns
    -------
    adjusted : list
        The adjusted p-values, None where the input was None, in the input's order.
    rejected : list of bool
    """
    tested = [i for i, p in enumerate(p_values) if p is not None]
    m = len(tested)
    adjusted: list[float | None] = [None] * len(p_values)
    running = 0.0
    for rank, i in enumerate(sorted(tested, key=lambda i: p_values[i])):
        running = max(running, min(1.0, (m - rank) * float(p_values[i])))
        adjusted[i] = running
    return adjusted, [a is not None and a <= alpha for a in adjusted]


def holm_family(differences: Sequence[dict[str, Any] | None]) -> None:
    """Fill in ``p_holm`` and ``holm_significant`` of a family of paired differences."""
    present = [d for d in differences if d is not None]
    adjusted, rejected = holm([d["p_value"] for d in present])
    for d, a, r in zip(present, adjusted, rejected, strict=True):
        d["p_holm"] = a
        d["holm_significant"] = bool(r)


def charge_crashes(errors: Mapping[str, Mapping[int, float]],
                   collided: Mapping[str, Mapping[int, bool]]) -> dict[str, dict[int, float]]:
    """Each planner's per-trial errors, a trial that hit a wall charged so that crashing never pays.

    A trial that met a wall ends short of its goal, and carries the little drift of a short
    journey; its own error would reward the crash. It is charged the larger of its own error
    and the worst error any planner of the scenario reached on the same trial (the same map
    and the same real-run noise) without meeting a wall; where every planner met one, the
    worst error of them all. So a crashed trial never counts better than any trial that got
    through on that map, and a planner can never rank above the same planner with the crash
    removed, whatever error it would then have had.

    Parameters
    ----------
    errors : mapping planner -> (trial -> error)
    collided : mapping planner -> (trial -> bool)

    Returns
    -------
    dict planner -> (trial -> charged error)
    """
    trials = {k for values in errors.values() for k in values}
    worst: dict[int, float] = {}
    for k in trials:
        on_map = [(values[k], bool(collided[p].get(k, False)))
                  for p, values in errors.items() if k in values]
        clean = [e for e, hit in on_map if not hit]
        worst[k] = max(clean) if clean else max(e for e, _ in on_map)
    return {p: {k: max(e, worst[k]) if collided[p].get(k, False) else e
                for k, e in values.items()}
            for p, values in errors.items()}


def rank_planners(charged: Mapping[str, Mapping[int, float]],
                  collided: Mapping[str, Mapping[int, bool]],
                  planners: Sequence[str]) -> list[str]:
    """The planners with trials, best first: by mean charged error (:func:`charge_crashes`),
    a tie to the planner that hit fewer walls, then to the one listed first."""
    having = [p for p in planners if charged.get(p)]

    def order(p: str) -> tuple[float, int, int]:
        return (float(np.mean(list(charged[p].values()))),
                sum(1 for hit in collided[p].values() if hit), planners.index(p))

    return sorted(having, key=order)
