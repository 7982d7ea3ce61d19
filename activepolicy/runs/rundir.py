"""The run directory as a whole: one writer at a time, the manifest of its files, clean-up.

A run holds an exclusive lock on ``DIR/.lock`` (``fcntl.flock``) from before it looks at the
directory until it has written its last file, so two runs never write into one directory: the
second is refused with the process id of the first. The kernel drops the lock when its holder
dies, however it dies, so a killed run never leaves a stale lock behind.

``DIR/manifest.json`` lists the files the tool has written in the directory: a name is added
(:func:`claim`) before its file is first created, so that a kill at any moment leaves a manifest
that lists every file of the tool present, and nothing the tool never wrote. A directory that
holds a file the run would write (``summary.json``, a trial, a figure...) which its manifest does
not list, or holds one and has no manifest at all, is refused before anything is written
(:func:`check_free`): that file is somebody else's. ``--force`` deletes only the files the
manifest lists. It deletes ``config.toml`` first, so that a kill inside the clean-up leaves
either a directory that ``--resume`` refuses (a log without its config) or one whose remaining
trial files carry another run's identity and are ignored
(:func:`activepolicy.runs.records.list_trials`).

The same rules hold for a benchmark directory (its ``suite.toml`` and leaderboard) and for the
folder of a config's variants (its comparison), through the same functions.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import functools
import inspect
import os
import re
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any, TypeVar

from activepolicy.runs import records

__all__ = [
    "LOCK_FILE",
    "MANIFEST_FILE",
    "RunDirectoryError",
    "RunDirectoryBusyError",
    "check_out",
    "check_free",
    "claim",
    "record_written",
    "prepare",
    "locked",
    "exclusive",
    "read_manifest",
    "write_manifest",
    "run_files",
    "remove_run_files",
    "remove_temporaries",
    "end_if_orphaned",
    "missing_log",
    "watch_owner",
]

LOCK_FILE = ".lock"
MANIFEST_FILE = "manifest.json"
TOOL = "activepolicy"

#: The files every run writes besides its trials. What a caller's step at the end of a run
#: writes (the figures, say) it names itself (:mod:`activepolicy.runs.finish`).
FIXED_FILES = (
    records.CONFIG_FILE,
    records.EVALUATIONS_FILE,
    records.SUMMARY_FILE,
    records.TIMING_FILE,
    "provenance.json",
)

F = TypeVar("F", bound=Callable[..., Any])

#: What a command that redraws a run's files (``plot``, ``replay --rebuild``) says while a live
#: run holds the directory.
BUSY_HINT = "wait for it to end, then run this command again"


class RunDirectoryError(ValueError):
    """The output directory holds results that this run must not overwrite."""


class RunDirectoryBusyError(RunDirectoryError):
    """Another live run holds the run directory's lock."""


def check_out(out: str | os.PathLike) -> Path:
    """The run directory ``out`` as a Path, refused if it is empty or names a file."""
    if isinstance(out, str) and not out.strip():
        raise RunDirectoryError("--out: must name a directory, got an empty string")
    path = Path(out)
    if "\0" in str(path):
        raise RunDirectoryError(f"--out: must not contain a NUL character, got {str(out)!r}")
    if path.exists() and not path.is_dir():
        raise RunDirectoryError(f"{path}: exists and is not a directory")
    if path.is_symlink() and not path.exists():
        raise RunDirectoryError(f"{path}: a symbolic link to {os.readlink(path)}, which does not "
                                "exist; make the directory it names, or choose another --out")
    return path


# ----------------------------------------------------------------------------------------------
# The lock
# ----------------------------------------------------------------------------------------------
def _holder(fd: int) -> str:
    try:
        text = os.pread(fd, 64, 0).decode("ascii", "replace").strip()
    except OSError:  # pragma: no cover - a lock file we may lock but not read
        text = ""
    return f"process {text}" if text.isdigit() else "a process that has not yet written its id"


@contextlib.contextmanager
def locked(out: str | os.PathLike,
           hint: str = "wait for it to end, or choose another --out") -> Iterator[Path]:
    """Hold the exclusive lock of run directory ``out`` (made if missing) for the block.

    ``hint`` ends the refusal: what the user may do instead.

    Raises
    ------
    RunDirectoryBusyError
        If another process holds it; the message names that process's id.
    """
    out = check_out(out)
    out.mkdir(parents=True, exist_ok=True)
    fd = os.open(out / LOCK_FILE, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as err:
            if err.errno not in (errno.EWOULDBLOCK, errno.EACCES, errno.EAGAIN):
                raise
            raise RunDirectoryBusyError(
                f"{out}: in use by another run ({_holder(fd)}); {hint}"
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode("ascii"), 0)
        yield out
    finally:
        os.close(fd)  # closing the descriptor releases the lock


def exclusive(check: Callable[[dict[str, Any]], None] | None = None) -> Callable[[F], F]:
    """Run the decorated function holding the lock of the directory its ``out`` names.

    ``check``, given the call's arguments by name, runs first: what it refuses leaves no
    directory behind.
    """

    def decorate(func: F) -> F:
        signature = inspect.signature(func)

        @functools.wraps(func)
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            bound = signature.bind(*args, **kwargs)
            bound.apply_defaults()
            if check is not None:
                check(dict(bound.arguments))
            out = bound.arguments.get("out")
            if out is None:
                return func(*args, **kwargs)
            with locked(out):
                return func(*args, **kwargs)

        return wrapper  # type: ignore[return-value]

    return decorate


def end_if_orphaned(owner: int | None) -> None:
    """End this worker process if the run ``owner`` (a process id) that started it has died.

    A worker of a run killed outright (SIGKILL: no handler runs) would otherwise go on
    computing and writing into a directory that the run's ``--resume`` now holds. Called before
    each record a worker writes; a no-op in the run's own process.
    """
    if owner is None or owner == os.getpid():
        return
    try:
        os.kill(owner, 0)
    except ProcessLookupError:
        os._exit(70)  # no clean-up: nothing of this worker's must reach the run directory
    except PermissionError:  # pragma: no cover - a process of another user took the id
        os._exit(70)


def watch_owner(owner: int, interval: float = 0.5) -> None:
    """End this helper process (a queue's manager, say) soon after process ``owner`` dies."""
    import threading
    import time

    def watch() -> None:
        while True:
            time.sleep(interval)
            end_if_orphaned(owner)

    threading.Thread(target=watch, name="watch-owner", daemon=True).start()


# ----------------------------------------------------------------------------------------------
# The manifest
# ----------------------------------------------------------------------------------------------
def run_files(trials: int, extra: Iterable[str] = ()) -> list[str]:
    """Every file (relative to the run directory) a run of ``trials`` trials may write.

    ``extra`` are the files of the caller's step at the end of the run (its figures, say:
    :meth:`activepolicy.runs.finish.Finish.files`); a file of another name beside the run is
    left alone.
    """
    names = [*FIXED_FILES, *(name for name in extra if name not in FIXED_FILES)]
    for k in range(trials):
        names.append(f"{records.TRIALS_DIR}/trial_{k:03d}.npz")
        names.append(f"{records.TRIALS_DIR}/timing_{k:03d}.json")
    return names


def _safe_name(name: object) -> bool:
    """A relative path inside the run directory, as the manifest may list it."""
    if not isinstance(name, str) or not name or "\0" in name or name.startswith("/"):
        return False
    parts = name.split("/")
    return all(part not in ("", ".", "..") for part in parts) and len(parts) <= 2


def read_manifest(out: str | os.PathLike) -> list[str] | None:
    """The files ``DIR/manifest.json`` lists, or None if the directory has no manifest of ours.

    Raises
    ------
    RecordsError
        If the manifest exists but is not one this tool wrote.
    """
    path = Path(out) / MANIFEST_FILE
    if not path.exists():
        return None
    data = records.read_json(path)
    if not isinstance(data, dict) or data.get("tool") != TOOL:
        raise records.RecordsError(f"{path}: not a manifest of {TOOL}")
    files = data.get("files")
    if not isinstance(files, list) or not all(_safe_name(f) for f in files):
        raise records.RecordsError(f"{path}: 'files' must be a list of names inside the "
                                   "run directory")
    return list(files)


def write_manifest(out: str | os.PathLike, files: Iterable[str]) -> None:
    """Write ``DIR/manifest.json`` listing ``files`` (and the manifest and lock themselves).

    It replaces the manifest whole: to add names to it, use :func:`claim`.
    """
    names = sorted({*files, MANIFEST_FILE, LOCK_FILE})
    records.write_json(Path(out) / MANIFEST_FILE, {"tool": TOOL, "format": 2, "files": names})


def _present(path: Path) -> bool:
    return path.exists() or path.is_symlink()


def check_free(out: str | os.PathLike, names: Iterable[str], listed: Iterable[str] | None,
               what: str = "run") -> None:
    """Refuse ``out`` if it holds one of ``names`` that the manifest (``listed``) does not list.

    ``names`` are the files (relative to ``out``) that the ``what`` would write; ``listed`` is
    :func:`read_manifest` of ``out`` (None: there is no manifest). A file of one of those names
    that the tool is not known to have written is somebody else's: writing would replace it and
    ``--force`` could not tell it from the tool's, so nothing is done.

    Raises
    ------
    RunDirectoryError
        Naming the first such file, and what to do.
    """
    out = Path(out)
    known = set(listed or ())
    for name in names:
        if name in known or not _present(out / name):
            continue
        if listed is None:
            why = f"and it has no {MANIFEST_FILE} of {TOOL} that says {TOOL} wrote it"
        else:
            why = f"which its {MANIFEST_FILE} does not list ({TOOL} did not write it)"
        advice = ("move it away or choose another --out (--force removes only the files a "
                  "manifest lists)" if what in ("run", "benchmark", "comparison") else
                  "move it away first")
        raise RunDirectoryError(f"{out}: holds {name}, a file this {what} writes, {why}; "
                                f"{advice}")


@contextlib.contextmanager
def _manifest_lock(out: Path) -> Iterator[None]:
    """Hold an exclusive ``flock`` on the directory itself while the manifest is rewritten.

    A run's workers claim their trial files from other processes; the run's own lock
    (``DIR/.lock``) is held by the run's process, so the manifest has a lock of its own.
    """
    fd = os.open(out, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # releases the lock


def claim(out: str | os.PathLike, names: Iterable[str], what: str = "run",
          create: bool = True) -> None:
    """Add ``names`` to ``DIR/manifest.json`` before their files are first written.

    The manifest is made durable (an atomic, synced write) before this returns, so a kill
    between the claim and the file leaves a name listed without its file (harmless: ``--force``
    deletes what exists), never a file of the tool that the manifest does not list. A manifest
    is made if the directory has none (unless ``create`` is False: a command that redraws the
    files of a directory it did not make leaves it without one).

    Raises
    ------
    RunDirectoryError
        If one of ``names`` is already a file that the manifest does not list (somebody else's).
    """
    out = Path(out)
    names = list(names)
    with _manifest_lock(out):
        listed = read_manifest(out)
        check_free(out, names, listed, what)
        have = set(listed or ())
        if (listed is None and not create) or (listed is not None and have.issuperset(names)):
            return
        write_manifest(out, {*have, *names})


def record_written(out: str | os.PathLike, names: Iterable[str]) -> None:
    """Add to ``DIR/manifest.json`` the names of files this process has just written there.

    For files a caller's step wrote without naming them first (:func:`claim` is the rule: a
    name is listed before its file is made); they were written under the run's lock, so they
    are the tool's, and ``--force`` removes them.
    """
    out = Path(out)
    names = list(names)
    with _manifest_lock(out):
        listed = read_manifest(out)
        if listed is not None and set(listed).issuperset(names):
            return
        write_manifest(out, {*(listed or ()), *names})


def remove_run_files(out: str | os.PathLike, first: str = records.CONFIG_FILE) -> None:
    """Delete the files the manifest lists, ``first`` (the config) first.

    The manifest itself and the lock are kept: the caller writes the next manifest.

    Raises
    ------
    RunDirectoryError
        If the directory has no manifest of this tool: nothing is deleted then.
    """
    out = Path(out)
    listed = read_manifest(out)
    if listed is None:
        raise RunDirectoryError(
            f"{out}: holds no {MANIFEST_FILE} of {TOOL}, so --force cannot tell its files "
            "from others; remove them yourself, or choose another --out"
        )
    # config.toml first: without it the directory is no longer taken for a run of any config,
    # and the trials left by a kill carry an identity no config.toml matches.
    order = [first, *(n for n in listed if n != first)] if first in listed else listed
    for name in order:
        if name in (MANIFEST_FILE, LOCK_FILE):
            continue
        path = out / name
        if path.is_file() or path.is_symlink():
            path.unlink()
    with contextlib.suppress(OSError):
        (out / records.TRIALS_DIR).rmdir()  # only if empty: other files there are not ours


def missing_log(out: str | os.PathLike, drawn: str) -> str | None:
    """The warning for a view of ``out`` made without its evaluation log, or None if it is there.

    ``drawn`` says what is made ("the figures are drawn"); the message says from what.
    """
    log = Path(out) / records.EVALUATIONS_FILE
    if log.exists():
        return None
    return (f"{log}: missing; {drawn} from {records.CONFIG_FILE} and the trial records alone "
            "(no cost evaluations: no cost curve, no candidate paths)")


_TEMPORARY = re.compile(r"\..+\.[0-9a-f]{12}\.tmp")


def remove_temporaries(out: str | os.PathLike) -> None:
    """Delete the temporary files of atomic writes (``.NAME.XXXXXXXXXXXX.tmp``) a kill left."""
    out = Path(out)
    for folder in (out, out / records.TRIALS_DIR):
        if not folder.is_dir():
            continue
        for path in folder.iterdir():
            if _TEMPORARY.fullmatch(path.name) and path.is_file():
                with contextlib.suppress(FileNotFoundError):
                    path.unlink()


def prepare(out: Path, text: str, resume: bool, force: bool, trials: int = 1,
            names: list[str] | None = None) -> None:
    """Make ``out`` ready for a run of the config ``text`` (the caller holds its lock).

    ``names`` are the files the run may write (default :func:`run_files` of ``trials``): one of
    them present and not listed in the manifest is somebody else's and refused. A directory of
    another config, or of this one without ``resume``, is refused unless ``force``, which
    deletes the files its manifest lists; then the manifest and ``config.toml`` are written.

    Raises
    ------
    RunDirectoryError
        Saying why, and what to pass instead.
    """
    config_path = out / records.CONFIG_FILE
    if out.exists() and not out.is_dir():
        raise RunDirectoryError(f"{out}: exists and is not a directory")
    remove_temporaries(out)
    listed = read_manifest(out) if out.is_dir() else None
    if listed is None and resume and config_path.is_file() and \
            config_path.read_bytes() == text.encode("utf-8"):
        # A run of this very config without a manifest (an older version's, or one put together
        # from its files): its config and log, checked record by record, are taken as the run's.
        listed = [records.CONFIG_FILE, records.EVALUATIONS_FILE]
    # Before anything else: a file this run would write that the tool did not write.
    check_free(out, run_files(trials) if names is None else names, listed)
    has_results = config_path.exists() or (out / records.EVALUATIONS_FILE).exists()
    if has_results and not force and not config_path.exists():
        raise RunDirectoryError(
            f"{out}: holds an evaluation log without its {records.CONFIG_FILE}, so it cannot be "
            "checked against this config; choose another --out, or pass --force to replace it"
        )
    if has_results and not force:
        old = config_path.read_text(encoding="utf-8") if config_path.exists() else None
        if old is not None and old != text:
            raise RunDirectoryError(
                f"{out}: holds the results of a different config; choose another --out, "
                "or pass --force to replace them"
            )
        if not resume:
            raise RunDirectoryError(
                f"{out}: already holds results of this config; pass --resume to continue "
                "them, or --force to start again"
            )
    if force and (has_results or listed is not None):
        remove_run_files(out)
        listed = None
    out.mkdir(parents=True, exist_ok=True)
    # The manifest lists each file before it is first written (claim), so that a later
    # --force may always remove them, and never a file the run did not write.
    write_manifest(out, {*(listed or ()), records.CONFIG_FILE})
    records.atomic_write_text(config_path, text)
