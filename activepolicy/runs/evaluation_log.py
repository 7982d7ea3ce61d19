"""The evaluation log: one JSON line per cost evaluation, appended as it happens, and read back.

The log is append-only: each record is one ``os.write`` of one line on a file opened with
``O_APPEND``, so records from several worker processes never interleave, and a record torn by a
kill is a last line without its newline, which :func:`read_evaluations` detects and drops. An
evaluation tried again on resume is logged again: :func:`latest` keeps its last try.
"""

from __future__ import annotations

import json
import os
import warnings
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any

from activepolicy.checks import is_integer, is_number
from activepolicy.runs.files import RecordsError, _naming, dumps, fsync_folder

__all__ = [
    "TornRecordWarning",
    "EvaluationLog",
    "read_evaluations",
    "OLD_ROLES",
    "evaluation_key",
    "latest",
]

#: Roles of the evaluation log under their old names, read under the new ones: the straight
#: path's score was role "baseline", the word now kept for the planners that do not search.
OLD_ROLES = {"baseline": "yardstick"}
OLD_LABELS = {"baseline: straight path": "yardstick: straight path"}


class TornRecordWarning(UserWarning):
    """The last line of the evaluation log was cut short by a kill and has been dropped."""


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
        fsync_folder(self.path.parent)

    def __iter__(self) -> Iterator[dict]:
        return iter(read_evaluations(self.path))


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
    >>> from activepolicy.runs.evaluation_log import latest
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
        if not is_integer(value) or value < 0:
            return f"{key!r} must be an integer >= 0, got {value!r}"
    for key in ("role", "status"):
        if not isinstance(record.get(key), str):
            return f"{key!r} must be a string, got {record.get(key)!r}"
    for key in ("cost", "seconds"):
        value = record.get(key)
        if value is not None and not is_number(value):
            return f"{key!r} must be a number or null, got {value!r}"
    if record["status"] == "ok" and record.get("cost") is None:
        return "a record with status 'ok' must have a cost"
    return None

