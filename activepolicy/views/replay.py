"""A rerun recording of a finished run, made from its records alone.

One concept, whence the length: the replay's entity tree, every timeline and entity of it
written from the same records, in one pass over a run.

:func:`write_recording` turns a run directory (``config.toml``, ``evaluations.jsonl``,
``trials/trial_NNN.npz``) into ``DIR/replay.rrd``; :mod:`activepolicy.views.viewer` opens it
in the native rerun viewer or serves the web viewer (``activepolicy replay DIR``).

The recording has two timelines:

- ``step``: the real robot's steps, 0 to T, in each trial;
- ``evaluation``: the cost evaluations of a trial, counted across its re-plans (each plan's
  search and final stage in plan order, then the first plan's yardstick and validation scores,
  if any).

Entities, for each trial ``k`` (``TTT`` is ``k`` on three digits)::

    world/trial_TTT                          y-up transform of the trial's world
    world/trial_TTT/walls                    the map's wall polygons, if any (static)
    world/trial_TTT/robot/collisions         where a wall stopped the real robot (static)
    world/trial_TTT/landmarks/true           true landmarks (static)
    world/trial_TTT/landmarks/prior          95% ellipses of the prior map (static)
    world/trial_TTT/landmarks/estimate       the filter's landmark means          (step)
    world/trial_TTT/landmarks/ellipses       their 95% covariance ellipses        (step)
    world/trial_TTT/robot/true_path          the true path so far                 (step)
    world/trial_TTT/robot/estimated_path     the estimated path so far            (step)
    world/trial_TTT/robot/truth              true pose, an arrow along the heading (step)
    world/trial_TTT/robot/estimate           estimated pose                       (step)
    world/trial_TTT/robot/ellipse            95% ellipse of the estimated position (step)
    world/trial_TTT/robot/field_of_view      the sensor's wedge at the true pose  (step)
    world/trial_TTT/robot/observations       rays to the landmarks observed       (step)
    world/trial_TTT/plans/tried              candidate paths of the plan (faded)  (step, evaluation)
    world/trial_TTT/plans/chosen             the chosen plan (bold)               (step)
    world/trial_TTT/plans/candidate          the path being evaluated             (evaluation)
    world/trial_TTT/plans/best               the best path of the plan so far     (evaluation)
    world/trial_TTT/plans/collided           the candidate, when some of its
                                             simulated journeys hit a wall         (evaluation)
    cost/trial_TTT/search                    cost of each search evaluation       (evaluation, step)
    cost/trial_TTT/final                     final-stage re-scores of each plan   (evaluation, step)
    cost/trial_TTT/best                      best cost so far within its plan     (evaluation)
    cost/trial_TTT/chosen                    cost of the chosen plan              (step)
    cost/trial_TTT/yardstick, .../validation yardsticks of the first plan, if any (evaluation, step)
    uncertainty/filter_trace/trial_TTT       trace(W P_t) of the filter           (step)
    uncertainty/squared_error/trial_TTT      true squared error e_t' W e_t        (step)

On the ``step`` timeline the world shows the real run, with the candidates and the choice of the
latest re-plan. On the ``evaluation`` timeline it shows the belief each plan started from (the rows
of a plan's starting step are repeated at its first evaluation), the candidate being scored and the
best so far; each cost is also placed on the ``step`` timeline at the step its plan was made.

The recording does not depend on the wall clock: no ``log_time`` or ``log_tick`` timelines, no
start-time property, and a recording id derived from the run's config and summary, so writing it
twice gives the same content (rerun's chunk and row ids, which are time-based, still differ).
"""

from __future__ import annotations

import hashlib
import math
import os
import uuid
import warnings
from collections import defaultdict
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from activepolicy.runs import config as config_module
from activepolicy.runs import records
from activepolicy.views.files import RECORDING_FILE
from sims.geometry import covariance_ellipse, rotation
from sims.world import SensorSettings

__all__ = [
    "RECORDING_FILE",
    "APPLICATION_ID",
    "TIMELINE_STEP",
    "TIMELINE_EVALUATION",
    "trial_entity",
    "recording_id",
    "ellipse_outlines",
    "ordered_evaluations",
    "blocked_steps",
    "write_recording",
    "check_recording",
]

APPLICATION_ID = "activepolicy"
TIMELINE_STEP = "step"
TIMELINE_EVALUATION = "evaluation"
PROBABILITY = 0.95
ELLIPSE_POINTS = 48
ROLES = ("search", "final", "held_out", "yardstick", "validation")
#: The roles scored after the trial, on the first plan: yardsticks, not part of a search.
YARDSTICKS = ("yardstick", "validation")

# Colours (RGBA) for the viewer's dark theme.
_TRUE = (235, 235, 235, 255)
_ESTIMATE = (64, 196, 255, 255)
_PRIOR = (150, 150, 150, 110)
_POSE = (255, 99, 71, 255)
_FOV = (120, 220, 120, 200)
_RAY = (255, 230, 90, 140)
_TRIED = (255, 165, 0, 60)
_CHOSEN = (255, 165, 0, 255)
_CANDIDATE = (230, 90, 230, 255)
_WALL = (200, 170, 130, 255)
_COLLISION = (255, 40, 40, 255)
_TRIAL_COLOURS = (
    (31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
    (140, 86, 75), (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207),
)


def trial_entity(trial: int) -> str:
    """The root of one trial's world, ``world/trial_TTT``."""
    return f"world/trial_{trial:03d}"


def _trial_name(trial: int) -> str:
    return f"trial_{trial:03d}"


def recording_id(run_dir: str | os.PathLike) -> str:
    """A recording id fixed by the run: a UUID from the bytes of its config and summary.

    Re-recording a run gives the same id, so the viewer treats both files as one recording;
    another config or other results give another id.
    """
    digest = hashlib.sha256()
    for name in (records.CONFIG_FILE, records.SUMMARY_FILE):
        path = Path(run_dir) / name
        digest.update(name.encode() + b"\0")
        if path.exists():
            digest.update(path.read_bytes())
        digest.update(b"\0")
    return str(uuid.uuid5(uuid.NAMESPACE_URL, f"activepolicy:{digest.hexdigest()}"))


def ellipse_outlines(centers: np.ndarray, covs: np.ndarray,
                     n_points: int = ELLIPSE_POINTS) -> np.ndarray:
    """Closed outlines of the 95% ellipses of a stack of 2-D Gaussians.

    The batched form of :func:`sims.geometry.ellipse_points`: the same points, for many
    ellipses at once.

    Parameters
    ----------
    centers : array of shape (..., 2)
    covs : array of shape (..., 2, 2)
    n_points : int
        Points per outline; the first is repeated at the end to close it.

    Returns
    -------
    array of shape (..., n_points + 1, 2)
    """
    centers = np.asarray(centers, dtype=float)
    major, minor, angle = covariance_ellipse(covs, PROBABILITY)
    t = np.linspace(0.0, 2.0 * np.pi, n_points + 1)
    circle = np.stack([major[..., None] * np.cos(t), minor[..., None] * np.sin(t)], axis=-1)
    return centers[..., None, :] + np.einsum("...ij,...pj->...pi", rotation(angle), circle)


def _wedge(pose: np.ndarray, max_range: float, half_fov: float, n_arc: int = 24) -> np.ndarray:
    """Closed outline, array of shape (n_arc + 2, 2), of the field of view from ``pose``."""
    x, y, phi = pose[:3]
    arc = phi + np.linspace(-half_fov, half_fov, n_arc)
    rim = np.column_stack([x + max_range * np.cos(arc), y + max_range * np.sin(arc)])
    return np.vstack([[x, y], rim, [x, y]])


def ordered_evaluations(evaluations: Sequence[Mapping[str, Any]]) -> dict[int, list[dict]]:
    """Each trial's evaluations in the order of the ``evaluation`` timeline.

    Plan by plan, each plan's search in the order the optimiser asked it and then its final
    stage; then the yardstick and validation scores (which are made after the trial). The order
    does not depend on how the records of parallel trials interleave in the log.
    """
    by_trial: dict[int, list[dict]] = defaultdict(list)
    # A key logged twice (a failure retried on resume): the last try, as in the summary.
    for e in records.latest(evaluations).values():
        by_trial[int(e["trial"])].append(dict(e))

    def key(e: Mapping[str, Any]) -> tuple[int, int, int, int]:
        role = str(e["role"])
        rank = ROLES.index(role) if role in ROLES else len(ROLES)
        return (role in YARDSTICKS, int(e["plan"]), rank, int(e["index"]))

    return {k: sorted(v, key=key) for k, v in sorted(by_trial.items())}


def _cost(e: Mapping[str, Any]) -> float:
    value = e.get("cost")
    return math.nan if value is None or e.get("status") != "ok" else float(value)


def _path(start: np.ndarray, waypoints: Any) -> np.ndarray:
    """The path a plan would drive: its start, then its way-points (NaN padding dropped)."""
    wp = np.asarray(waypoints, dtype=float).reshape(-1, 2)
    wp = wp[np.all(np.isfinite(wp), axis=1)]
    return np.vstack([np.asarray(start, dtype=float)[:2], wp])


# --------------------------------------------------------------------------------------------
# Writing the recording
# --------------------------------------------------------------------------------------------
class _Writer:
    """Sends one run's records to a recording stream (columns, so chunks are deterministic)."""

    def __init__(self, rec: Any, cfg: Mapping[str, Any]):
        import rerun as rr

        self.rr = rr
        self.rec = rec
        self.cfg = cfg
        self.sensor = cfg.scenario.sensor

    # -- helpers -------------------------------------------------------------------------
    def static(self, entity: str, archetype: Any) -> None:
        self.rec.log(entity, archetype, static=True)

    def line_style(self, entity: str, points: float, colour: Any, draw_order: float) -> None:
        """Give the line strips logged at ``entity`` a width (UI points), colour and order."""
        self.static(entity, self.rr.LineStrips2D.from_fields(
            radii=self.rr.components.Radius.ui_points(points), colors=[colour],
            draw_order=draw_order))

    def send(self, entity: str, indexes: Mapping[str, Sequence[int]], columns: Any) -> None:
        rr = self.rr
        times = [rr.TimeColumn(name, sequence=np.asarray(seq, dtype=np.int64))
                 for name, seq in indexes.items()]
        self.rec.send_columns(entity, indexes=times, columns=columns)

    def strips(self, rows: Sequence[Sequence[np.ndarray]],
               labels: Sequence[str] | None = None) -> Any:
        flat = [np.asarray(s, dtype=np.float32) for row in rows for s in row]
        kwargs: dict[str, Any] = {"strips": flat}
        if labels is not None:
            kwargs["labels"] = list(labels)
        return self.rr.LineStrips2D.columns(**kwargs).partition([len(r) for r in rows])

    def points(self, rows: Sequence[np.ndarray]) -> Any:
        flat = np.concatenate([np.asarray(r, dtype=np.float32).reshape(-1, 2) for r in rows])
        return self.rr.Points2D.columns(positions=flat).partition([len(r) for r in rows])

    def arrows(self, poses: np.ndarray, length: float) -> Any:
        heading = np.column_stack([np.cos(poses[:, 2]), np.sin(poses[:, 2])]) * length
        return self.rr.Arrows2D.columns(origins=poses[:, :2].astype(np.float32),
                                        vectors=heading.astype(np.float32))

    def scalars(self, values: Sequence[float]) -> Any:
        return self.rr.Scalars.columns(scalars=np.asarray(values, dtype=np.float64))

    def per_step(self, entity: str, rows: list[Any], make: Any, plan_rows: Mapping[int, int],
                 ) -> None:
        """Send one row per step; repeat the rows of plan starts on the evaluation timeline."""
        self.send(entity, {TIMELINE_STEP: range(len(rows))}, make(rows))
        if plan_rows:
            steps = list(plan_rows)
            self.send(entity, {TIMELINE_EVALUATION: [plan_rows[s] for s in steps]},
                      make([rows[s] for s in steps]))

    # -- the parts of a trial ------------------------------------------------------------
    def trial(self, trial: records.TrialRecord, evaluations: list[dict]) -> None:
        rr = self.rr
        k = trial.trial
        root = trial_entity(k)
        n_steps = trial.n_steps
        L = trial.true_landmarks.shape[0]
        # Rerun's 2-D views put y down, as in images; flip the trial's world so that y is up.
        self.static(root, rr.Transform3D(scale=[1.0, -1.0, 1.0]))

        # first evaluation of each plan, and the step each plan started at
        first_eval: dict[int, int] = {}
        for i, e in enumerate(evaluations):
            if e["role"] == "search":
                first_eval.setdefault(int(e["plan"]), i)
        plan_rows = {int(trial.plan_steps[p]): i for p, i in sorted(first_eval.items())
                     if p < trial.plan_steps.size}

        self._walls(root, trial)
        self._landmarks(root, trial, plan_rows, L)
        self._robot(root, trial, plan_rows, n_steps)
        self._plans(root, trial, evaluations)
        self._curves(k, trial, plan_rows)
        self._costs(k, trial, evaluations)

    def _walls(self, root: str, trial: records.TrialRecord) -> None:
        """The walls of a map, and the steps at which one stopped the real robot."""
        rr = self.rr
        walls = getattr(self.cfg.scenario, "walls", None) or ()
        if not walls:
            return
        rings = [np.vstack([p, p[:1]]).astype(np.float32)
                 for p in (np.asarray(w, dtype=float) for w in walls)]
        self.static(f"{root}/walls", rr.LineStrips2D(
            rings, radii=rr.components.Radius.ui_points(2.0), colors=[_WALL], draw_order=8.0))
        segments = np.vstack([np.hstack([r[:-1], r[1:]]) for r in rings]).astype(float)
        robot = self.cfg.scenario.robot
        blocked = blocked_steps(trial.true_states, segments, 2.0 * robot.v_max * robot.dt)
        if blocked.size:
            self.static(f"{root}/robot/collisions", rr.Points2D(
                trial.true_states[blocked, :2].astype(np.float32),
                radii=rr.components.Radius.ui_points(7.0), colors=[_COLLISION],
                labels=[f"hit a wall at step {t}" for t in blocked], draw_order=50.0))

    def _landmarks(self, root: str, trial: records.TrialRecord, plan_rows: Mapping[int, int],
                   L: int) -> None:
        rr = self.rr
        self.static(f"{root}/landmarks/true", rr.Points2D(
            trial.true_landmarks.astype(np.float32), radii=rr.components.Radius.ui_points(5.0),
            colors=[_TRUE], labels=[f"L{j}" for j in range(L)], show_labels=False,
            draw_order=40.0))
        prior = ellipse_outlines(trial.estimates[0, 3:].reshape(L, 2),
                                 _landmark_blocks(trial.covariances[0], L))
        self.static(f"{root}/landmarks/prior", rr.LineStrips2D(
            prior.astype(np.float32), radii=rr.components.Radius.ui_points(0.75),
            colors=[_PRIOR], draw_order=5.0))

        means = trial.estimates[:, 3:].reshape(-1, L, 2)
        self.static(f"{root}/landmarks/estimate", rr.Points2D.from_fields(
            radii=rr.components.Radius.ui_points(3.5), colors=[_ESTIMATE], draw_order=35.0))
        self.per_step(f"{root}/landmarks/estimate", list(means), self.points, plan_rows)

        outlines = ellipse_outlines(means, _landmark_blocks(trial.covariances, L))
        self.line_style(f"{root}/landmarks/ellipses", 1.0, _ESTIMATE, 30.0)
        self.per_step(f"{root}/landmarks/ellipses", [list(o) for o in outlines], self.strips,
                      plan_rows)

    def _robot(self, root: str, trial: records.TrialRecord, plan_rows: Mapping[int, int],
               n_steps: int) -> None:
        rr = self.rr
        truth, est = trial.true_states, trial.estimates
        for name, states, colour in (("true_path", truth, _TRUE),
                                     ("estimated_path", est, _ESTIMATE)):
            entity = f"{root}/robot/{name}"
            self.line_style(entity, 1.25, colour, 25.0)
            rows = [[states[: t + 1, :2]] for t in range(n_steps + 1)]
            self.per_step(entity, rows, self.strips, plan_rows)

        for name, states, colour in (("truth", truth, _TRUE), ("estimate", est, _ESTIMATE)):
            entity = f"{root}/robot/{name}"
            self.static(entity, rr.Arrows2D.from_fields(
                radii=rr.components.Radius.ui_points(2.5), colors=[colour], draw_order=45.0))
            self.per_step(entity, list(states[:, :3]),
                          lambda rows: self.arrows(np.asarray(rows), 1.5), plan_rows)

        entity = f"{root}/robot/ellipse"
        self.line_style(entity, 1.5, _POSE, 42.0)
        outlines = ellipse_outlines(est[:, :2], trial.covariances[:, :2, :2])
        self.per_step(entity, [[o] for o in outlines], self.strips, plan_rows)

        entity = f"{root}/robot/field_of_view"
        self.line_style(entity, 1.0, _FOV, 15.0)
        r, h = float(self.sensor.max_range), float(self.sensor.half_fov)
        self.per_step(entity, [[_wedge(p, r, h)] for p in truth], self.strips, plan_rows)

        # observed[t - 1] holds what was seen on arriving at step t; step 0 has no observation
        entity = f"{root}/robot/observations"
        self.line_style(entity, 0.75, _RAY, 20.0)
        rays: list[list[np.ndarray]] = [[]]
        for t in range(1, n_steps + 1):
            seen = np.flatnonzero(trial.observed[t - 1])
            rays.append([np.vstack([truth[t, :2], trial.true_landmarks[j]]) for j in seen])
        if any(rays):
            self.per_step(entity, rays, self.strips, plan_rows)

    def _plans(self, root: str, trial: records.TrialRecord, evaluations: list[dict]) -> None:
        n_plans = trial.plan_steps.size

        def start(plan: int) -> np.ndarray:
            if plan < n_plans:
                return trial.plan_means[plan, :2]
            return trial.estimates[0, :2]

        tried = f"{root}/plans/tried"
        chosen = f"{root}/plans/chosen"
        self.line_style(tried, 0.75, _TRIED, 10.0)
        self.line_style(chosen, 3.0, _CHOSEN, 28.0)
        by_plan: dict[int, list[np.ndarray]] = defaultdict(list)
        for e in evaluations:
            if e["role"] == "search":
                by_plan[int(e["plan"])].append(_path(start(int(e["plan"])), e["waypoints"]))
        plans = list(range(n_plans))
        if plans:
            steps = [int(trial.plan_steps[p]) for p in plans]
            self.send(tried, {TIMELINE_STEP: steps}, self.strips([by_plan[p] for p in plans]))
            self.send(chosen, {TIMELINE_STEP: steps},
                      self.strips([[_path(start(p), trial.plan_waypoints[p])] for p in plans],
                                  labels=[f"plan {p}: {records.plan_cost_label(kind)} "
                                          f"{trial.plan_costs[p]:.4g}"
                                          for p, kind in zip(plans, trial.plan_cost_kinds,
                                                             strict=True)]))
        if not evaluations:
            return

        # the evaluation timeline: the candidate scored, the plan's candidates and best so far
        candidate = f"{root}/plans/candidate"
        best_entity = f"{root}/plans/best"
        self.line_style(candidate, 2.0, _CANDIDATE, 29.0)
        self.line_style(best_entity, 3.0, _CHOSEN, 28.0)
        paths, labels, so_far = [], [], []
        best_rows, best_labels, best_index = [], [], []
        hit_rows, hit_labels, hit_index = [], [], []
        current: list[np.ndarray] = []
        plan_of_current = None
        best = (math.inf, None)
        for i, e in enumerate(evaluations):
            plan, role, cost = int(e["plan"]), str(e["role"]), _cost(e)
            path = _path(start(plan), e["waypoints"])
            paths.append([path])
            text = f"{cost:.4g}" if math.isfinite(cost) else "failed"
            labels.append(f"plan {plan} {role} {int(e['index'])}: cost {text}")
            hit = float((e.get("measures") or {}).get("collision_fraction", 0.0))
            if hit > 0:
                hit_rows.append([path])
                hit_labels.append(f"{hit:.0%} of the journeys hit a wall")
                hit_index.append(i)
            if role != "search":  # a final-stage re-score or a yardstick: shown on its own
                so_far.append([])
                continue
            if plan != plan_of_current:
                plan_of_current, current, best = plan, [], (math.inf, None)
            current.append(path)
            so_far.append(list(current))
            if math.isfinite(cost) and cost < best[0]:
                best = (cost, path)
            if best[1] is not None:
                best_rows.append([best[1]])
                best_labels.append(f"plan {plan}: best so far {best[0]:.4g}")
                best_index.append(i)
        index = range(len(evaluations))
        self.send(candidate, {TIMELINE_EVALUATION: index}, self.strips(paths, labels))
        self.send(tried, {TIMELINE_EVALUATION: index}, self.strips(so_far))
        if best_rows:
            self.send(best_entity, {TIMELINE_EVALUATION: best_index},
                      self.strips(best_rows, best_labels))
        if hit_rows:
            # A row at every evaluation (empty when its journeys were clear), so that a
            # colliding candidate's mark does not linger on the next one.
            collided = f"{root}/plans/collided"
            self.line_style(collided, 2.5, _COLLISION, 29.5)
            rows = {i: (r, t) for i, r, t in zip(hit_index, hit_rows, hit_labels, strict=True)}
            self.send(collided, {TIMELINE_EVALUATION: index},
                      self.strips([rows[i][0] if i in rows else [] for i in index],
                                  [rows[i][1] if i in rows else "" for i in index]))

    def _curves(self, k: int, trial: records.TrialRecord, plan_rows: Mapping[int, int]) -> None:

        rr = self.rr
        weights = self.cfg.cost.state_weights(trial.true_landmarks.shape[0])
        curves = records.trial_curves(trial, weights)
        colour = _TRIAL_COLOURS[k % len(_TRIAL_COLOURS)]
        for key, label in (("filter_trace", "trace(W P)"), ("squared_error", "e'W e")):
            entity = f"uncertainty/{key}/{_trial_name(k)}"
            self.static(entity, rr.SeriesLines(colors=[colour], widths=[2.0],
                                               names=[f"trial {k}: {label}"]))
            values = list(curves[key])
            self.per_step(entity, values, self.scalars, plan_rows)

    def _costs(self, k: int, trial: records.TrialRecord, evaluations: list[dict]) -> None:
        rr = self.rr
        colour = _TRIAL_COLOURS[k % len(_TRIAL_COLOURS)]
        base = f"cost/{_trial_name(k)}"
        n_plans = trial.plan_steps.size

        def plan_step(plan: int) -> int:
            return int(trial.plan_steps[plan]) if plan < n_plans else 0

        for role, marker, size in (("search", "circle", 2.5), ("final", "up", 5.0),
                                   ("held_out", "cross", 5.0), ("yardstick", "diamond", 5.0),
                                   ("validation", "square", 5.0)):
            rows = [(i, e) for i, e in enumerate(evaluations)
                    if e["role"] == role and math.isfinite(_cost(e))]
            if not rows:
                continue
            entity = f"{base}/{role}"
            self.static(entity, rr.SeriesPoints(colors=[colour], markers=[marker],
                                                marker_sizes=[size],
                                                names=[f"trial {k}: {role}"]))
            self.send(entity, {TIMELINE_EVALUATION: [i for i, _ in rows],
                               TIMELINE_STEP: [plan_step(int(e["plan"])) for _, e in rows]},
                      self.scalars([_cost(e) for _, e in rows]))

        best_index, best_values = [], []
        plan, best = None, math.inf
        for i, e in enumerate(evaluations):
            if e["role"] != "search":
                continue
            if int(e["plan"]) != plan:
                plan, best = int(e["plan"]), math.inf
            best = min(best, _cost(e)) if math.isfinite(_cost(e)) else best
            if math.isfinite(best):
                best_index.append(i)
                best_values.append(best)
        if best_index:
            entity = f"{base}/best"
            self.static(entity, rr.SeriesLines(colors=[colour], widths=[2.0],
                                               names=[f"trial {k}: best so far"]))
            self.send(entity, {TIMELINE_EVALUATION: best_index}, self.scalars(best_values))
        if n_plans:
            entity = f"{base}/chosen"
            kinds = {records.plan_cost_label(kind) for kind in trial.plan_cost_kinds}
            what = kinds.pop() if len(kinds) == 1 else "recorded cost"
            self.static(entity, rr.SeriesLines(colors=[colour], widths=[2.0],
                                               names=[f"trial {k}: chosen plan ({what})"]))
            self.send(entity, {TIMELINE_STEP: trial.plan_steps.astype(int)},
                      self.scalars(trial.plan_costs))


def blocked_steps(true_states: np.ndarray, segments: np.ndarray, reach: float) -> np.ndarray:
    """The steps t >= 1 at which a wall stopped the real robot, read from its true path.

    The simulator leaves the true pose where it was when a step would meet a wall (and ends
    the journey there). Such a step is one whose position repeats exactly, within one step's
    reach of a wall edge (any other step moves the robot, with continuous odometry noise; the
    distance rules out a robot turning on the spot without noise, far from the walls).

    Parameters
    ----------
    true_states : ndarray of shape (T+1, n)
    segments : ndarray of shape (W, 4)
        The walls' edges.
    reach : float
        The longest step, m (``v_max * dt`` plus its noise).

    Returns
    -------
    ndarray of int
    """
    from sims.costs.base import wall_distances

    positions = np.asarray(true_states, dtype=float)[:, :2]
    if positions.shape[0] < 2 or len(segments) == 0:
        return np.zeros(0, dtype=int)
    same = np.all(positions[1:] == positions[:-1], axis=1)
    near = wall_distances(positions[1:], segments) <= reach
    return np.flatnonzero(same & near) + 1


def _landmark_blocks(covs: np.ndarray, L: int) -> np.ndarray:
    """The 2x2 marginal covariances of the L landmarks: (..., n, n) -> (..., L, 2, 2)."""
    idx = 3 + 2 * np.arange(L)
    rows = np.stack([idx, idx + 1], axis=-1)  # (L, 2)
    return covs[..., rows[:, :, None], rows[:, None, :]]


def _bounds(trial: records.TrialRecord, sensor: SensorSettings,
            margin: float = 1.5) -> tuple[list[float], list[float]]:
    """x and y ranges that hold the map, the prior ellipses, both paths and the last view."""
    L = trial.true_landmarks.shape[0]
    prior = ellipse_outlines(trial.estimates[0, 3:].reshape(L, 2),
                             _landmark_blocks(trial.covariances[0], L)).reshape(-1, 2)
    wedge = _wedge(trial.true_states[-1], float(sensor.max_range), float(sensor.half_fov))
    pts = np.vstack([trial.true_landmarks, trial.true_states[:, :2], trial.estimates[:, :2],
                     prior, wedge])
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    lo, hi = pts.min(axis=0) - margin, pts.max(axis=0) + margin
    return [float(lo[0]), float(hi[0])], [float(lo[1]), float(hi[1])]


def _blueprint(trials: Sequence[records.TrialRecord], name: str,
               sensor: SensorSettings) -> Any:
    """The layout the recording opens with: the world beside the cost and uncertainty plots."""
    import rerun.blueprint as rrb

    worlds = []
    for trial in trials:
        x_range, y_range = _bounds(trial, sensor)
        # the view's frame is ``world``: the trial's y-up flip makes its y range negative
        worlds.append(rrb.Spatial2DView(
            origin="world",
            contents=f"$origin/{_trial_name(trial.trial)}/**",
            name=f"{name}: world, trial {trial.trial}",
            visual_bounds=rrb.VisualBounds2D(x_range=x_range,
                                             y_range=[-y_range[1], -y_range[0]]),
        ))
    world = worlds[0] if len(worlds) == 1 else rrb.Tabs(*worlds, active_tab=0)
    plots = rrb.Vertical(
        rrb.TimeSeriesView(origin="cost", name="cost: each evaluation, best so far, chosen",
                           plot_legend=rrb.PlotLegend(visible=len(trials) <= 3)),
        rrb.TimeSeriesView(origin="uncertainty/filter_trace",
                           name="filter uncertainty trace(W P)",
                           plot_legend=rrb.PlotLegend(visible=len(trials) <= 3)),
        rrb.TimeSeriesView(origin="uncertainty/squared_error",
                           name="true squared error e'W e",
                           plot_legend=rrb.PlotLegend(visible=len(trials) <= 3)),
    )
    return rrb.Blueprint(
        rrb.Horizontal(world, plots, column_shares=[3, 2]),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(timeline=TIMELINE_STEP, state="collapsed", fps=10.0,
                      play_state="following"),
        collapse_panels=False,
    )


def write_recording(run_dir: str | os.PathLike) -> Path:
    """Write ``DIR/replay.rrd`` from the run directory's files alone.

    The file is written to a temporary name in the same folder and renamed when complete, so a
    reader sees the old recording or the new one, never half of one.

    Parameters
    ----------
    run_dir : path-like
        A run directory: ``config.toml``, ``evaluations.jsonl`` and ``trials/``.

    Returns
    -------
    Path
        The recording, ``DIR/replay.rrd``.

    Raises
    ------
    activepolicy.runs.records.RecordsError
        If the run has no trial records, or its files are corrupt.
    """
    import rerun as rr

    run_dir = Path(run_dir)
    cfg = config_module.load(run_dir / records.CONFIG_FILE)
    trials = records.list_trials(run_dir)
    if not trials:
        raise records.RecordsError(f"{run_dir}: no trial records in {records.TRIALS_DIR}/")
    by_trial = ordered_evaluations(records.read_evaluations(run_dir / records.EVALUATIONS_FILE,
                                                               check=True))

    out = run_dir / RECORDING_FILE
    rec = rr.RecordingStream(application_id=APPLICATION_ID, recording_id=recording_id(run_dir),
                             send_properties=False)
    if not rec.is_enabled():
        raise records.RecordsError(
            f"{out}: not written, rerun logging is disabled (RERUN={os.environ.get('RERUN')!r} "
            "in the environment); unset it and run: activepolicy replay "
            f"{run_dir} --rebuild")
    fd, tmp_path = records._create_temporary(Path(run_dir), RECORDING_FILE)
    os.close(fd)
    tmp = str(tmp_path)
    try:
        rec.set_log_time_enabled(False)
        rec.set_log_tick_enabled(False)
        rec.save(tmp, default_blueprint=_blueprint(trials, str(cfg.name),
                                                      cfg.scenario.sensor))
        rec.send_recording_name(str(cfg.name))
        writer = _Writer(rec, cfg)
        for trial in trials:
            writer.trial(trial, by_trial.get(trial.trial, []))
        rec.flush()
        rec.disconnect()  # closes the file sink, which writes the footer
        check_recording(tmp)
        os.replace(tmp, out)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    finally:
        del rec
    return out


# --------------------------------------------------------------------------------------------
# Reading it back, and the viewer
# --------------------------------------------------------------------------------------------
def check_recording(path: str | os.PathLike) -> None:
    """Check that rerun's own reader can open ``path`` and finds a recording in it.

    Raises
    ------
    activepolicy.runs.records.RecordsError
        If the file is missing, not an RRD file, truncated, or holds no recording.
    """
    from rerun.chunk import RrdReader

    path = Path(path)
    if not path.is_file():
        raise records.RecordsError(f"{path}: no such file")
    try:
        with warnings.catch_warnings():
            # a file without its footer warns first, then fails in store(): report the failure
            warnings.simplefilter("ignore")
            reader = RrdReader(path)
            found = reader.recordings()
            if not found:
                raise records.RecordsError(f"{path}: holds no rerun recording")
            reader.store(store=found[0])
    except records.RecordsError:
        raise
    except Exception as err:  # rerun raises RuntimeError or ValueError with the reason
        reason = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise records.RecordsError(f"{path}: not a readable rerun recording ({reason})") from None
