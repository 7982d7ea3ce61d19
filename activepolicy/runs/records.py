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

Every file but the evaluation log is written atomically, so a killed run never leaves a
half-written summary or figure; a record of the log torn by a kill is dropped when it is read.

This module is the run directory as a whole (which trials belong to its run, its summary), and
the one import of its parts, whose names it re-exports: the file names and atomic writes
(:mod:`activepolicy.runs.files`), the evaluation log (:mod:`activepolicy.runs.evaluation_log`)
and the trial record (:mod:`activepolicy.runs.trial_record`).
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

from activepolicy.checks import is_integer
from activepolicy.runs import files
from activepolicy.runs.evaluation_log import OLD_LABELS as OLD_LABELS
from activepolicy.runs.evaluation_log import (
    OLD_ROLES,
    EvaluationLog,
    TornRecordWarning,
    evaluation_key,
    latest,
    read_evaluations,
)
from activepolicy.runs.files import (
    CONFIG_FILE,
    EVALUATIONS_FILE,
    SUMMARY_FILE,
    TIMING_FILE,
    TRIALS_DIR,
    RecordsError,
    atomic_write_text,
    read_json,
    write_json,
)
from activepolicy.runs.files import _create_temporary as _create_temporary
from activepolicy.runs.files import dumps as dumps
from activepolicy.runs.trial_record import (
    PLAN_COST_LABELS,
    TrialRecord,
    blocked_steps,
    plan_cost_label,
    read_trial,
    trial_curves,
    trial_path,
    write_trial,
)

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

def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` so that readers see the old file or the new one, never half.

    :func:`activepolicy.runs.files.atomic_write_bytes`, looked up at each call, so that a patch
    of that one name reaches the writers that call it through this module too.
    """
    files.atomic_write_bytes(path, data)


class ForeignTrialWarning(UserWarning):
    """A trial file that does not belong to the run in its directory, and is ignored."""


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
    if not is_integer(trials) or trials < 1:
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

