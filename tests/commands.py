"""The ``activepolicy`` command as the tests run it: ``cli.main`` in the test process, or a process.

In the test process a command costs no interpreter start and no second import of numpy, scipy,
scikit-learn and the compiled kernels (seconds each time on two cores); a separate process is
kept for what only one shows: the exit status the shell sees, the console script, a terminal,
a signal.
"""

from __future__ import annotations

import contextlib
import io
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path


@dataclass
class Finished:
    """What a command left: its exit status and all it wrote to stdout and stderr."""

    returncode: int
    stdout: str
    stderr: str


def in_process(*args: str | Path, cwd: Path | None = None) -> Finished:
    """``activepolicy ARGS`` run in this process by ``cli.main``, in the folder ``cwd``.

    The console script is ``sys.exit(cli.main())``: the exit status is what ``main`` returns, or
    the code of the ``SystemExit`` argparse raises for a usage error or ``--help``.
    """
    from activepolicy import cli

    out, err = io.StringIO(), io.StringIO()
    here = Path.cwd()
    if cwd is not None:
        os.chdir(cwd)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                status = cli.main([str(a) for a in args])
            except SystemExit as exit_:
                status = exit_.code
    finally:
        os.chdir(here)
    status = 0 if status is None else status
    return Finished(status, out.getvalue(), err.getvalue())


def as_process(*args: str | Path, cwd: Path | None = None, timeout: float = 120.0,
               command: tuple[str, ...] = (sys.executable, "-m", "activepolicy"),
               ) -> subprocess.CompletedProcess:
    """``activepolicy ARGS`` as a separate process, as a user starts it."""
    env = {**os.environ, "MPLBACKEND": "Agg", "PYTHONWARNINGS": ""}
    return subprocess.run([*command, *map(str, args)], cwd=cwd, capture_output=True, text=True,
                          timeout=timeout, env=env)
