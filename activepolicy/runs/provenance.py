"""Where a run came from: the package, its commit, the interpreter, and when it ran.

``DIR/provenance.json`` holds the versions of the package, Python and the numerical libraries,
the git commit of the package's source tree when it is a checkout (with ``dirty`` when it has
uncommitted changes), and one entry per session that wrote to the directory (a resumed run adds
one): its start and end in UTC, its wall time and its command line. It is kept apart from
``summary.json``, which stays reproducible.
"""

from __future__ import annotations

import datetime
import platform
import subprocess
import sys
from importlib import metadata
from pathlib import Path
from typing import Any

__all__ = ["PROVENANCE_FILE", "environment", "git_commit", "utc_now"]

PROVENANCE_FILE = "provenance.json"


def utc_now() -> str:
    """The current time in UTC, ISO 8601 to the second."""
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")


def git_commit(folder: str | Path | None = None) -> dict[str, Any] | None:
    """The commit of the git checkout holding ``folder`` (default: this package), or None.

    Returns
    -------
    dict or None
        ``{"commit": sha, "dirty": bool}``; None outside a checkout or without git.
    """
    folder = Path(__file__).resolve().parents[2] if folder is None else Path(folder)
    if not (folder / ".git").exists():
        return None
    try:
        sha = subprocess.run(["git", "-C", str(folder), "rev-parse", "HEAD"], capture_output=True,
                             text=True, timeout=10, check=True).stdout.strip()
        status = subprocess.run(["git", "-C", str(folder), "status", "--porcelain",
                                 "--untracked-files=no"], capture_output=True, text=True,
                                timeout=10, check=True).stdout
    except (OSError, subprocess.SubprocessError):
        return None
    return {"commit": sha, "dirty": bool(status.strip())}


def _version(name: str) -> str | None:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


def environment() -> dict[str, Any]:
    """The versions a run depends on, and the machine's platform."""
    return {
        "activepolicy": _version("activepolicy"),
        "git": git_commit(),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "packages": {name: _version(name) for name in
                     ("numpy", "scipy", "scikit-learn", "numba", "joblib", "rerun-sdk")},
        "argv": list(sys.argv),
    }
