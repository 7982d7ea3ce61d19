"""The run directory's files: their names, and how they are written and read safely.

Everything but the evaluation log (:mod:`activepolicy.runs.evaluation_log`) is written
atomically by :func:`atomic_write_bytes` (write to a temporary file in the same folder, then
rename), so a killed run never leaves a half-written summary or figure. Every writer of the run
layer and the views reaches it through this module's attribute, ``files.atomic_write_bytes``
(:func:`activepolicy.runs.records.atomic_write_bytes` forwards to it at each call): one name
to patch to see, or interrupt, every atomic write.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import secrets
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "CONFIG_FILE",
    "EVALUATIONS_FILE",
    "SUMMARY_FILE",
    "TIMING_FILE",
    "TRIALS_DIR",
    "RecordsError",
    "atomic_write_bytes",
    "atomic_write_text",
    "dumps",
    "write_json",
    "read_json",
    "fsync_folder",
]

CONFIG_FILE = "config.toml"
EVALUATIONS_FILE = "evaluations.jsonl"
SUMMARY_FILE = "summary.json"
TIMING_FILE = "timing.json"
TRIALS_DIR = "trials"


class RecordsError(ValueError):
    """A run directory's files are missing, corrupt, or belong to another run."""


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
    """Atomically write ``text`` to ``path`` as UTF-8 (through :func:`atomic_write_bytes`)."""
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
    """Read a JSON file; a missing, unreadable or invalid one is a RecordsError naming it."""
    path = Path(path)
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise RecordsError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise RecordsError(f"{path}: is a directory, not a JSON file") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise RecordsError(f"{path}: not valid JSON ({err})") from None


def fsync_folder(folder: Path) -> None:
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

