"""The run directory: writes and reads the config, the evaluation log, trial arrays and summary.

Layout of a run directory ``DIR``::

    DIR/config.toml            the resolved config, every default written out
    DIR/evaluations.jsonl      one JSON object per cost evaluation, appended as it happens
    DIR/trials/trial_000.npz   each trial's real run, and every re-plan's belief and plan
    DIR/summary.json           per-trial and aggregate results (deterministic: no wall times)
    DIR/timing.json            wall times (kept apart so that summary.json is reproducible)
    DIR/*.png                  figures, redrawn from the files above by ``activepolicy plot DIR``
    DIR/replay.rrd             the rerun recording

Everything but the evaluation log is written atomically (write to a temporary file in the same
folder, then rename), so a killed run never leaves a half-written summary or figure. The log is
append-only: each record is one ``os.write`` of one line on a file opened with ``O_APPEND``, so
records from several worker processes never interleave, and a record torn by a kill is a last
line without its newline, which :func:`read_evaluations` detects and drops.
"""

from __future__ import annotations

import json
import math
import os
import secrets
import warnings
import zipfile
import zlib
from collections.abc import Iterator, Mapping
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
    "write_trial",
    "read_trial",
    "trial_path",
    "list_trials",
]

CONFIG_FILE = "config.toml"
EVALUATIONS_FILE = "evaluations.jsonl"
SUMMARY_FILE = "summary.json"
TIMING_FILE = "timing.json"
TRIALS_DIR = "trials"


class RecordsError(ValueError):
    """A run directory's files are missing, corrupt, or belong to another run."""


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


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` so that readers see the old file or the new one, never half."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = _create_temporary(path.parent, path.name)
    try:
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
            written = os.write(fd, line)
            if written != len(line):  # pragma: no cover - only on a full disk
                raise OSError(f"{self.path}: short write ({written} of {len(line)} bytes)")
        finally:
            os.close(fd)

    def __iter__(self) -> Iterator[dict]:
        return iter(read_evaluations(self.path))


def read_evaluations(path: str | os.PathLike, repair: bool = False) -> list[dict]:
    """Read the evaluation log, dropping a torn last line.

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
        records.append(record)
    return records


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
        The planning cost of the chosen plan.
    plan_means : array of shape (P, n)
        The belief mean each plan started from.
    plan_covariances : array of shape (P, n, n)
        The belief covariance each plan started from.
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

    @property
    def n_steps(self) -> int:
        return self.true_states.shape[0] - 1


def trial_path(run_dir: str | os.PathLike, trial: int) -> Path:
    return Path(run_dir) / TRIALS_DIR / f"trial_{trial:03d}.npz"


def write_trial(run_dir: str | os.PathLike, record: TrialRecord) -> Path:
    """Atomically save one trial's arrays to ``DIR/trials/trial_NNN.npz``."""
    import io

    buffer = io.BytesIO()
    arrays = {name: np.asarray(getattr(record, name)) for name in TrialRecord.__dataclass_fields__}
    np.savez_compressed(buffer, **arrays)
    path = trial_path(run_dir, record.trial)
    atomic_write_bytes(path, buffer.getvalue())
    return path


def read_trial(path: str | os.PathLike) -> TrialRecord:
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            fields = {name: data[name] for name in TrialRecord.__dataclass_fields__}
    except FileNotFoundError:
        raise RecordsError(f"{path}: no such file") from None
    except (OSError, EOFError, KeyError, ValueError, zipfile.BadZipFile, zlib.error) as err:
        # A cut or damaged .npz is a zip archive that zipfile rejects (BadZipFile is not an
        # OSError), or whose members fail to inflate (zlib.error) or end early (EOFError).
        raise RecordsError(f"{path}: not a readable trial record ({err})") from None
    fields["trial"] = int(fields["trial"])
    return TrialRecord(**fields)


def list_trials(run_dir: str | os.PathLike) -> list[TrialRecord]:
    """Every saved trial of a run, in trial order."""
    folder = Path(run_dir) / TRIALS_DIR
    # By number, not by name: trial_1000.npz sorts between trial_100 and trial_101 as text.
    return sorted((read_trial(p) for p in folder.glob("trial_*.npz")), key=lambda t: t.trial)


def trial_curves(trial: TrialRecord, weights: np.ndarray) -> dict[str, np.ndarray]:
    """Per-step filter uncertainty trace(W P_t) and true squared error e_t^T W e_t."""
    from sims.geometry import wrap_angle  # here, so that reading records imports no scipy

    err = trial.estimates - trial.true_states
    err[:, 2] = wrap_angle(err[:, 2])
    return {
        "filter_trace": np.einsum("i,tii->t", weights, trial.covariances),
        "squared_error": np.einsum("i,ti->t", weights, err**2),
    }
