"""The run directory: writes and reads the config, the evaluation log, trial arrays and summary.

Layout of a run directory ``DIR``::

    DIR/config.toml            the resolved config, every default written out
    DIR/evaluations.jsonl      one JSON object per cost evaluation, appended as it happens
    DIR/trials/trial_000.npz   each trial's real run, and every re-plan's belief and plan
    DIR/summary.json           per-trial and aggregate results (deterministic: no wall times)
    DIR/timing.json            wall times (kept apart so that summary.json is reproducible)
    DIR/*.png                  figures, redrawn from the files above by ``activepolicy plot DIR``
    DIR/replay.rrd             the rerun recording
    DIR/manifest.json          every file above that the tool may write (what --force deletes)
    DIR/.lock                  held by the live run (:mod:`activepolicy.runs.rundir`)

Everything but the evaluation log is written atomically (write to a temporary file in the same
folder, then rename), so a killed run never leaves a half-written summary or figure. The log is
append-only: each record is one ``os.write`` of one line on a file opened with ``O_APPEND``, so
records from several worker processes never interleave, and a record torn by a kill is a last
line without its newline, which :func:`read_evaluations` detects and drops.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import secrets
import warnings
import zipfile
import zlib
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "trial_curves",
    "CONFIG_FILE",
    "EVALUATIONS_FILE",
    "SUMMARY_FILE",
    "TIMING_FILE",
    "TRIALS_DIR",
    "RecordsError",
    "TornRecordWarning",
    "EvaluationLog",
    "TrialRecord",
    "atomic_write_bytes",
    "atomic_write_text",
    "write_json",
    "read_json",
    "read_evaluations",
    "OLD_ROLES",
    "evaluation_key",
    "latest",
    "read_summary",
    "write_trial",
    "read_trial",
    "trial_path",
    "blocked_steps",
    "plan_cost_label",
    "PLAN_COST_LABELS",
    "list_trials",
    "run_identity",
    "ForeignTrialWarning",
]

CONFIG_FILE = "config.toml"
EVALUATIONS_FILE = "evaluations.jsonl"
SUMMARY_FILE = "summary.json"
TIMING_FILE = "timing.json"
TRIALS_DIR = "trials"


#: Roles of the evaluation log under their old names, read under the new ones: the straight
#: path's score was role "baseline", the word now kept for the planners that do not search.
OLD_ROLES = {"baseline": "yardstick"}
OLD_LABELS = {"baseline: straight path": "yardstick: straight path"}


class RecordsError(ValueError):
    """A run directory's files are missing, corrupt, or belong to another run."""


class ForeignTrialWarning(UserWarning):
    """A trial file that does not belong to the run in its directory, and is ignored."""


class TornRecordWarning(UserWarning):
    """The last line of the evaluation log was cut short by a kill and has been dropped."""


# --------------------------------------------------------------------------------------------
# Atomic writes
# --------------------------------------------------------------------------------------------
def _create_temporary(folder: Path, name: str) -> tuple[int, Path]:
    """Open a new file beside ``name`` for writing; its mode follows the umask like open()'s.

    ``tempfile.mkstemp`` would make it 0600, and the rename would carry that mode over to the
    record, unlike the evaluation log beside it.
    """
    for _ in range(100):
        tmp = folder / f".{name}.{secrets.token_hex(6)}.tmp"
        try:
            return os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666), tmp
        except FileExistsError:  # pragma: no cover - a 48-bit name collision
            continue
    raise FileExistsError(f"{folder}: no free temporary name for {name}")  # pragma: no cover


@contextlib.contextmanager
def _naming(path: Path) -> Iterator[None]:
    """An OSError without a file name (a full disk: ENOSPC, EDQUOT) is re-raised naming ``path``."""
    try:
        yield
    except OSError as err:
        if err.filename is not None or err.errno is None:
            raise
        raise OSError(err.errno, err.strerror or str(err), str(path)) from err


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` so that readers see the old file or the new one, never half."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = _create_temporary(path.parent, path.name)
    try:
        with _naming(path):
            with os.fdopen(fd, "wb") as handle:
                handle.write(data)
                handle.flush()
                os.fsync(handle.fileno())
            os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))


def _jsonable(value: Any) -> Any:
    """Numpy scalars and arrays to plain Python; non-finite floats to None (JSON has no NaN)."""
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, (np.floating, float)):
        value = float(value)
        return value if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


def dumps(obj: Any) -> str:
    """Canonical JSON: sorted keys, exact float repr, no NaN."""
    return json.dumps(_jsonable(obj), sort_keys=True, allow_nan=False)


def write_json(path: str | os.PathLike, obj: Any) -> None:
    """Atomically write ``obj`` as indented, key-sorted JSON."""
    text = json.dumps(_jsonable(obj), sort_keys=True, indent=2, allow_nan=False) + "\n"
    atomic_write_text(path, text)


def read_json(path: str | os.PathLike) -> Any:
    path = Path(path)
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise RecordsError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise RecordsError(f"{path}: is a directory, not a JSON file") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise RecordsError(f"{path}: not valid JSON ({err})") from None


# --------------------------------------------------------------------------------------------
# The evaluation log
# --------------------------------------------------------------------------------------------
class EvaluationLog:
    """Append-only JSON-lines log of cost evaluations, safe across processes.

    Parameters
    ----------
    path : path-like
        The ``evaluations.jsonl`` file; created if missing.
    """

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)

    def append(self, record: Mapping[str, Any]) -> None:
        """Append one record as one line with a single ``write`` (atomic with ``O_APPEND``)."""
        line = (dumps(record) + "\n").encode("utf-8")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        try:
            with _naming(self.path):
                written = os.write(fd, line)
            if written != len(line):  # pragma: no cover - only on a full disk
                raise OSError(f"{self.path}: short write ({written} of {len(line)} bytes)")
        finally:
            os.close(fd)

    def sync(self) -> None:
        """Make every record appended so far durable (``fsync`` of the log and its folder).

        Called before a trial file is written, so that after an OS crash a trial on disk never
        outlives the log records it was made from.
        """
        if not self.path.exists():
            return
        fd = os.open(self.path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        _fsync_folder(self.path.parent)

    def __iter__(self) -> Iterator[dict]:
        return iter(read_evaluations(self.path))


def _fsync_folder(folder: Path) -> None:
    """Make a file's creation or rename in ``folder`` durable."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:  # pragma: no cover - a folder we may write but not open
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover - some file systems refuse fsync on a directory
        pass
    finally:
        os.close(fd)


def read_evaluations(path: str | os.PathLike, repair: bool = False,
                     check: bool = False) -> list[dict]:
    """Read the evaluation log, dropping a torn last line.

    With ``check=True`` each record must also be an evaluation record (integer ``trial``,
    ``plan`` and ``index``, string ``role`` and ``status``, a number or null ``cost``), else
    :class:`RecordsError` names the line: what the run, its summary and its views rely on.

    A role under its old name (:data:`OLD_ROLES`: the logs of older runs) is read under its
    new one, so that every reader of the log, resume included, sees one name.

    A last line without its newline (the write was cut by a kill) is dropped with a
    :class:`TornRecordWarning`; with ``repair=True`` it is also cut from the file so that new
    records start on a line of their own. A malformed line anywhere else is corruption and
    raises :class:`RecordsError`: it is never skipped silently.
    """
    path = Path(path)
    if not path.exists():
        return []
    data = path.read_bytes()
    records: list[dict] = []
    start = 0
    line_no = 0
    while start < len(data):
        end = data.find(b"\n", start)
        line_no += 1
        if end == -1:
            warnings.warn(
                f"{path}: dropped a torn last record (line {line_no}, {len(data) - start} bytes "
                "without a newline)",
                TornRecordWarning,
                stacklevel=2,
            )
            if repair:
                with open(path, "r+b") as handle:
                    handle.truncate(start)
            break
        line = data[start:end]
        start = end + 1
        if not line.strip():
            continue
        try:
            record = json.loads(line)
        except (json.JSONDecodeError, UnicodeDecodeError) as err:
            raise RecordsError(f"{path}: line {line_no} is not valid JSON ({err})") from None
        if not isinstance(record, dict):
            raise RecordsError(f"{path}: line {line_no} is not a JSON object")
        problem = _record_problem(record) if check else None
        if problem is not None:
            raise RecordsError(f"{path}: line {line_no} is not an evaluation record ({problem})")
        if record.get("role") in OLD_ROLES:  # a log written before the role was renamed
            record["label"] = OLD_LABELS.get(record.get("label"), record.get("label"))
            record["role"] = OLD_ROLES[record["role"]]
        records.append(record)
    return records


def evaluation_key(record: Mapping[str, Any]) -> tuple[int, int, str, int]:
    """What identifies an evaluation record: ``(trial, plan, role, index)``.

    The key of :attr:`activepolicy.planning.Evaluation.key`, and of a run's resume cache.
    """
    return (int(record["trial"]), int(record["plan"]), str(record["role"]),
            int(record["index"]))


def latest(evaluations: Iterable[Mapping[str, Any]], trial: int | None = None,
           plan: int | None = None, role: str | None = None
           ) -> dict[tuple[int, int, str, int], Mapping[str, Any]]:
    """The last record of each logged evaluation, by :func:`evaluation_key`.

    An evaluation that failed is tried again when its run is resumed, and logged again: of the
    records of one key the last (the last try) is the one that counts, for the summary, the
    figures and the replay alike. ``trial``, ``plan`` and ``role`` keep only the records that
    have them.

    Parameters
    ----------
    evaluations : iterable of mapping
        Evaluation records in log order (:func:`read_evaluations`).
    trial, plan : int, optional
    role : str, optional

    Returns
    -------
    dict
        Key ``(trial, plan, role, index)`` to its last record, keys in the order of their first
        record; ``sorted(result)`` orders them by trial, plan, role and index.

    Examples
    --------
    >>> from activepolicy.runs.records import latest
    >>> log = [{"trial": 0, "plan": 0, "role": "search", "index": 0, "status": "error"},
    ...        {"trial": 0, "plan": 0, "role": "search", "index": 1, "status": "ok"},
    ...        {"trial": 0, "plan": 0, "role": "search", "index": 0, "status": "ok"}]
    >>> [(key[3], e["status"]) for key, e in latest(log).items()]
    [(0, 'ok'), (1, 'ok')]
    """
    out: dict[tuple[int, int, str, int], Mapping[str, Any]] = {}
    for e in evaluations:
        key = evaluation_key(e)
        if ((trial is None or key[0] == trial) and (plan is None or key[1] == plan)
                and (role is None or key[2] == role)):
            out[key] = e
    return out


def _record_problem(record: Mapping[str, Any]) -> str | None:
    """What is wrong with a log record that parsed as a JSON object, or None."""
    for key in ("trial", "plan", "index"):
        value = record.get(key)
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            return f"{key!r} must be an integer >= 0, got {value!r}"
    for key in ("role", "status"):
        if not isinstance(record.get(key), str):
            return f"{key!r} must be a string, got {record.get(key)!r}"
    for key in ("cost", "seconds"):
        value = record.get(key)
        if value is not None and (isinstance(value, bool) or not isinstance(value, (int, float))):
            return f"{key!r} must be a number or null, got {value!r}"
    if record["status"] == "ok" and record.get("cost") is None:
        return "a record with status 'ok' must have a cost"
    return None


def read_summary(path: str | os.PathLike) -> dict:
    """Read a run's ``summary.json``, refusing one that is not a summary (RecordsError)."""
    data = read_json(path)
    if not isinstance(data, dict):
        raise RecordsError(f"{path}: not a run summary (a JSON {type(data).__name__}, "
                           "expected an object)")
    for key, kind in (("name", str), ("trials", list), ("aggregate", dict)):
        if not isinstance(data.get(key), kind):
            raise RecordsError(f"{path}: not a run summary ({key!r} must be a "
                               f"{kind.__name__}, got {data.get(key)!r})")
    return data


# --------------------------------------------------------------------------------------------
# Trials
# --------------------------------------------------------------------------------------------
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
        The identity of the run it belongs to (:func:`run_identity` of its config); empty in
        records written before trials carried one.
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
    import io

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
    atomic_write_bytes(path, buffer.getvalue())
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


def run_identity(config_text: str) -> str:
    """The identity of a run: a hash of its resolved ``config.toml``, which its trials carry."""
    import hashlib

    return hashlib.sha256(config_text.encode("utf-8")).hexdigest()[:16]


def _config_of(run_dir: Path) -> tuple[str, int | None] | None:
    """(identity, trials) of the run's config.toml (trials None if it has none), or None."""
    path = run_dir / CONFIG_FILE
    try:
        text = path.read_bytes().decode("utf-8")
    except (FileNotFoundError, IsADirectoryError):
        return None
    except (OSError, UnicodeDecodeError) as err:
        raise RecordsError(f"{path}: cannot read the config ({err})") from None
    try:
        import tomllib
    except ImportError:  # pragma: no cover - Python 3.10
        import tomli as tomllib

    try:
        trials = tomllib.loads(text).get("trials")
    except tomllib.TOMLDecodeError as err:
        raise RecordsError(f"{path}: not valid TOML ({err})") from None
    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
        trials = None
    return run_identity(text), trials


def list_trials(run_dir: str | os.PathLike, warn: bool = True) -> list[TrialRecord]:
    """The saved trials of a run, in trial order: exactly those its config asks for.

    With a ``config.toml``, trial k is read from ``trials/trial_k.npz`` for k below the config's
    ``trials``, and kept only if it carries the config's identity and says it is trial k; other
    files (another run's, a stray copy) are ignored with a :class:`ForeignTrialWarning`.
    Without a config every ``trial_*.npz`` is read, each under its own number.
    """
    run_dir = Path(run_dir)
    folder = run_dir / TRIALS_DIR
    identity, n = _config_of(run_dir) or (None, None)
    if n is None:
        paths = {}
        for p in folder.glob("trial_*.npz"):
            number = p.stem.removeprefix("trial_")
            if number.isdigit():
                paths[int(number)] = p
    else:
        paths = {k: trial_path(run_dir, k) for k in range(n)}
    kept: list[TrialRecord] = []
    # By number, not by name: trial_1000.npz sorts between trial_100 and trial_101 as text.
    for k in sorted(paths):
        path = paths[k]
        if not path.exists():
            continue
        trial = read_trial(path)
        reason = None
        if trial.trial != k:
            reason = f"it holds trial {trial.trial}"
        elif identity is not None and trial.run_id != identity:
            reason = "it belongs to another run (its config differs from config.toml)"
        if reason is not None:
            if warn:
                warnings.warn(f"{path}: ignored, {reason}", ForeignTrialWarning, stacklevel=2)
            continue
        kept.append(trial)
    return kept


def trial_curves(trial: TrialRecord, weights: np.ndarray) -> dict[str, np.ndarray]:
    """Per-step filter uncertainty trace(W P_t) and true squared error e_t^T W e_t."""
    from sims.geometry import wrap_angle  # here, so that reading records imports no scipy

    err = trial.estimates - trial.true_states
    err[:, 2] = wrap_angle(err[:, 2])
    return {
        "filter_trace": np.einsum("i,tii->t", weights, trial.covariances),
        "squared_error": np.einsum("i,ti->t", weights, err**2),
    }
