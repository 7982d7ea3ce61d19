"""Start a command and SIGKILL it once a file it writes has a number of lines (resume tests)."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path


def kill_when(command: list[str], watched: Path, lines: int, what: str,
              cwd: Path | None = None, timeout: float = 240.0) -> None:
    """Run ``command``; SIGKILL it as soon as ``watched`` has ``lines`` lines.

    Fails the test if the command finished before it could be killed.
    """
    proc = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            cwd=cwd)
    try:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and proc.poll() is None:
            if watched.exists() and watched.read_bytes().count(b"\n") >= lines:
                os.kill(proc.pid, signal.SIGKILL)
                break
            time.sleep(0.002)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == -signal.SIGKILL, f"the {what} finished before it could be killed"
