"""The trial record: the real robot's run in one trial and its plans, and its ``.npz`` format.

One file per trial, ``DIR/trials/trial_NNN.npz``, written atomically after the evaluation log
it was made from is durable; read back with its arrays' shapes checked against each other.
"""

from __future__ import annotations

import io
import os
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from activepolicy.runs import files
from activepolicy.runs.evaluation_log import EvaluationLog
from activepolicy.runs.files import EVALUATIONS_FILE, TRIALS_DIR, RecordsError

__all__ = [
    "TrialRecord",
    "PLAN_COST_LABELS",
    "plan_cost_label",
    "blocked_steps",
    "trial_path",
    "write_trial",
    "read_trial",
    "trial_curves",
]


@dataclass(frozen=True)
class TrialRecord:
    """The real robot's run in one trial, and every plan made along it.

    Attributes
    ----------
    trial : int
    true_landmarks : array of shape (L, 2)
    true_states : array of shape (T+1, n)
        The real robot's true state (pose and landmarks) at each step.
    estimates : array of shape (T+1, n)
        The filter's mean at each step.
    covariances : array of shape (T+1, n, n)
        The filter's covariance at each step.
    observed : array of shape (T, L), bool
        Which landmarks the real robot observed at each step.
    plan_steps : array of shape (P,), int
        The step at which each plan was made.
    plan_thetas : array of shape (P, d)
        The chosen parameters of each plan (NaN-padded where the horizon shrank).
    plan_waypoints : array of shape (P, K, 2)
        The chosen way-points of each plan (NaN-padded).
    plan_costs : array of shape (P,)
        The recorded cost of each chosen plan; ``plan_cost_kinds`` says what it is.
    plan_means : array of shape (P, n)
        The belief mean each plan started from.
    plan_covariances : array of shape (P, n, n)
        The belief covariance each plan started from.
    run_id : str
        The identity of the run it belongs to
        (:func:`~activepolicy.runs.records.run_identity` of its config); empty in records
        written before trials carried one.
    n_records : int
        How many distinct evaluation-log records the trial made (-1: unknown), so that a
        resume can tell a trial whose log records were lost.
    collided : bool
        Whether the real robot met a wall (a step whose move was not made).
    collision_step : int or None
        The first such step k (1 <= k <= T): ``true_states[k]`` equals ``true_states[k - 1]``.
        None if it met no wall.
    reached_goal : bool or None
        Whether the real robot ended where it counts its goal reached: its last estimated
        position within its reach radius (``robot.reach_radius``, the radius at which its
        follower counts a way-point reached and stops) of the scenario's goal. None for a
        scenario without a goal (exploration), where there is nothing to reach.
    plan_cost_kinds : array of shape (P,), str
        What each of ``plan_costs`` is: a key of
        :data:`activepolicy.planning.planner.COST_KINDS` ("held-out", "search minimum", ...);
        "" where the record predates the labels.

    A record written before ``collided``, ``collision_step`` and ``reached_goal`` were kept
    still loads: its collision is read from its true trajectory (:func:`blocked_steps`, which
    is exact: a move that meets a wall leaves the pose bit for bit where it was, and a move
    that is made changes it), and ``reached_goal`` is None (the trial file holds no goal).
    """

    trial: int
    true_landmarks: np.ndarray
    true_states: np.ndarray
    estimates: np.ndarray
    covariances: np.ndarray
    observed: np.ndarray
    plan_steps: np.ndarray
    plan_thetas: np.ndarray
    plan_waypoints: np.ndarray
    plan_costs: np.ndarray
    plan_means: np.ndarray
    plan_covariances: np.ndarray
    run_id: str = ""
    n_records: int = -1
    collided: bool = False
    collision_step: int | None = None
    reached_goal: bool | None = None
    plan_cost_kinds: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.plan_cost_kinds is None:
            object.__setattr__(self, "plan_cost_kinds",
                               np.full(np.shape(self.plan_steps)[:1], "", dtype="<U32"))
        if self.collided != (self.collision_step is not None):
            raise ValueError(f"collided={self.collided!r} disagrees with "
                             f"collision_step={self.collision_step!r}")

    @property
    def n_steps(self) -> int:
        return self.true_states.shape[0] - 1

    @property
    def landmarks_seen(self) -> int:
        """Distinct landmarks the real robot observed."""
        return int(np.any(self.observed, axis=0).sum()) if self.n_steps else 0


#: What a plan's recorded cost is, in a few words for the views, by the kind a trial records
#: (``TrialRecord.plan_cost_kinds``, the keys of ``activepolicy.planning.planner.COST_KINDS``).
PLAN_COST_LABELS: dict[str, str] = {
    "held-out": "held-out score",
    "final-stage minimum": "minimum of the final stage",
    "search minimum": "minimum of the search",
    "search score": "search score",
    "single score": "single score",
    "": "as recorded",  # a trial written before the kinds were kept
}


def plan_cost_label(kind: str) -> str:
    """The few words that say what a plan's recorded cost of kind ``kind`` is."""
    return PLAN_COST_LABELS.get(str(kind), str(kind))


def blocked_steps(true_states: np.ndarray) -> np.ndarray:
    """The steps k (1 <= k <= T) whose move met a wall: ``true_states[k, :3] == [k - 1, :3]``.

    The simulator undoes a move that meets a wall, pose and heading alike
    (:func:`sims.rollout.stop_at_walls`); a move that is made changes the pose (the odometry
    is noisy), so an exact repeat of the pose is a blocked move.

    Parameters
    ----------
    true_states : array of shape (T+1, n)

    Returns
    -------
    array of int, shape (B,)
    """
    poses = np.asarray(true_states)[:, :3]
    return np.flatnonzero(np.all(poses[1:] == poses[:-1], axis=1)) + 1


#: How the optional scalars are stored in the .npz (which holds no None): -1 for None.
_NONE = -1


def trial_path(run_dir: str | os.PathLike, trial: int) -> Path:
    return Path(run_dir) / TRIALS_DIR / f"trial_{trial:03d}.npz"


def write_trial(run_dir: str | os.PathLike, record: TrialRecord) -> Path:
    """Atomically save one trial's arrays to ``DIR/trials/trial_NNN.npz``."""
    buffer = io.BytesIO()
    arrays = {name: np.asarray(getattr(record, name)) for name in TrialRecord.__dataclass_fields__}
    arrays["collision_step"] = np.asarray(
        _NONE if record.collision_step is None else record.collision_step)
    arrays["reached_goal"] = np.asarray(
        _NONE if record.reached_goal is None else int(record.reached_goal), dtype=np.int8)
    arrays["plan_cost_kinds"] = np.asarray(record.plan_cost_kinds, dtype=str)
    np.savez_compressed(buffer, **arrays)
    path = trial_path(run_dir, record.trial)
    # The log first: a trial must never be durable while the records it was made from are not.
    EvaluationLog(Path(run_dir) / EVALUATIONS_FILE).sync()
    files.atomic_write_bytes(path, buffer.getvalue())
    return path


def read_trial(path: str | os.PathLike) -> TrialRecord:
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            fields = {name: data[name] for name in TrialRecord.__dataclass_fields__
                      if name in data.files or name not in _OPTIONAL_FIELDS}
    except FileNotFoundError:
        raise RecordsError(f"{path}: no such file") from None
    except (OSError, EOFError, KeyError, ValueError, zipfile.BadZipFile, zlib.error) as err:
        # A cut or damaged .npz is a zip archive that zipfile rejects (BadZipFile is not an
        # OSError), or whose members fail to inflate (zlib.error) or end early (EOFError).
        raise RecordsError(f"{path}: not a readable trial record ({err})") from None
    try:
        fields["trial"] = int(fields["trial"])
        if "run_id" in fields:
            fields["run_id"] = str(fields["run_id"])
        if "n_records" in fields:
            fields["n_records"] = int(fields["n_records"])
        if "collided" in fields:
            fields["collided"] = bool(fields["collided"])
            step = int(fields["collision_step"])
            fields["collision_step"] = None if step == _NONE else step
            reached = int(fields["reached_goal"])
            fields["reached_goal"] = None if reached == _NONE else bool(reached)
        else:  # written before collisions were kept: read from the true trajectory
            blocked = blocked_steps(fields["true_states"])
            fields["collided"] = bool(blocked.size)
            fields["collision_step"] = int(blocked[0]) if blocked.size else None
        if "plan_cost_kinds" in fields:
            fields["plan_cost_kinds"] = fields["plan_cost_kinds"].astype(str)
        record = TrialRecord(**fields)
    except (TypeError, ValueError, KeyError) as err:
        raise RecordsError(f"{path}: not a readable trial record ({err})") from None
    _check_trial_shapes(path, record)
    return record


_OPTIONAL_FIELDS = ("run_id", "n_records", "collided", "collision_step", "reached_goal",
                    "plan_cost_kinds")


def _check_trial_shapes(path: Path, t: TrialRecord) -> None:
    """Refuse a trial whose arrays do not fit together (RecordsError naming the file)."""
    problem = None
    states = t.true_states
    if states.ndim != 2 or states.shape[0] < 1:
        problem = f"true_states has shape {states.shape}, expected (T+1, n)"
    else:
        steps, n = states.shape
        L = (n - 3) // 2
        p = t.plan_steps.shape[0] if t.plan_steps.ndim == 1 else -1
        expected = {
            "true_landmarks": (L, 2),
            "estimates": (steps, n),
            "covariances": (steps, n, n),
            "observed": (steps - 1, L),
            "plan_steps": (p,),
            "plan_costs": (p,),
            "plan_cost_kinds": (p,),
            "plan_means": (p, n),
            "plan_covariances": (p, n, n),
        }
        if n < 3 or (n - 3) % 2:
            problem = f"true_states has {n} columns, expected 3 + 2 L"
        for name, shape in expected.items():
            if problem is None and getattr(t, name).shape != shape:
                problem = f"{name} has shape {getattr(t, name).shape}, expected {shape}"
        if problem is None and (t.plan_thetas.ndim != 2 or t.plan_thetas.shape[0] != p):
            problem = f"plan_thetas has shape {t.plan_thetas.shape}, expected ({p}, d)"
        if problem is None and (t.plan_waypoints.ndim != 3
                                or t.plan_waypoints.shape[0] != p
                                or t.plan_waypoints.shape[2] != 2):
            problem = f"plan_waypoints has shape {t.plan_waypoints.shape}, expected ({p}, K, 2)"
        if problem is None and t.collision_step is not None \
                and not 1 <= t.collision_step <= steps - 1:
            problem = f"collision_step {t.collision_step} is not a step of 1..{steps - 1}"
    if problem is not None:
        raise RecordsError(f"{path}: inconsistent trial record ({problem})")


def trial_curves(trial: TrialRecord, weights: np.ndarray) -> dict[str, np.ndarray]:
    """Per-step filter uncertainty trace(W P_t) and true squared error e_t^T W e_t."""
    from sims.geometry import wrap_angle  # here, so that reading records imports no scipy

    err = trial.estimates - trial.true_states
    err[:, 2] = wrap_angle(err[:, 2])
    return {
        "filter_trace": np.einsum("i,tii->t", weights, trial.covariances),
        "squared_error": np.einsum("i,ti->t", weights, err**2),
    }
