"""The rerun viewer on a run's recording: ``activepolicy replay DIR``.

Opens ``DIR/replay.rrd`` (:mod:`activepolicy.views.replay`) in the native viewer, serves the web
viewer on localhost, or copies the recording. The viewer is the binary shipped with rerun-sdk,
started in a session of its own so that it stops with us.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
import urllib.parse
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from activepolicy.exceptions import CLIError
from activepolicy.runs import records, rundir
from activepolicy.views.replay import RECORDING_FILE, check_recording, write_recording

__all__ = ["WEB_PORT", "web_url", "rerun_command", "main"]

WEB_PORT = 9090


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _port_is_free(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def _listening(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.settimeout(0.5)
        return s.connect_ex(("127.0.0.1", port)) == 0


def rerun_command() -> list[str]:
    """The command that runs the rerun viewer binary shipped with the rerun-sdk package.

    The binary itself rather than ``python -m rerun``, which runs it as a child process: a
    signal to the wrapper would leave the viewer running.
    """
    override = os.environ.get("RERUN_CLI_PATH")
    if override:
        return [override]
    try:
        import rerun_cli
    except ImportError:  # pragma: no cover - rerun-sdk always ships rerun_cli
        return [sys.executable, "-m", "rerun"]
    folder = Path(rerun_cli.__file__).parent
    suffix = ".exe" if sys.platform.startswith("win") else ""
    for candidate in (folder / "Rerun.app" / "Contents" / "MacOS" / "Rerun",
                      folder / f"rerun{suffix}"):
        if candidate.is_file():
            return [str(candidate)]
    return [sys.executable, "-m", "rerun"]  # pragma: no cover


def _stop(process: subprocess.Popen) -> None:
    """Stop the viewer and anything it started (it runs in a session of its own)."""
    if process.poll() is not None:
        return
    if hasattr(os, "killpg"):
        try:
            os.killpg(process.pid, signal.SIGTERM)
        except ProcessLookupError:
            pass
    else:  # pragma: no cover - Windows
        process.terminate()
    try:
        process.wait(timeout=5.0)
    except subprocess.TimeoutExpired:
        if hasattr(os, "killpg"):
            with contextlib.suppress(ProcessLookupError):
                os.killpg(process.pid, signal.SIGKILL)
        else:  # pragma: no cover
            process.kill()
        process.wait()


def _last_line(log: Any) -> str:
    log.seek(0)
    lines = [ln.strip() for ln in log.read().decode("utf-8", "replace").splitlines()
             if ln.strip()]
    return lines[-1] if lines else "no output"


def web_url(web_port: int, grpc_port: int) -> str:
    """The address that opens the web viewer on the recording served at ``grpc_port``."""
    source = urllib.parse.quote(f"rerun+http://127.0.0.1:{grpc_port}/proxy", safe="")
    return f"http://127.0.0.1:{web_port}/?url={source}"


@contextlib.contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """Treat SIGTERM like Ctrl-C while a viewer runs, so that it is stopped with us."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def interrupt(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _serve_web(path: Path, port: int | None, lifetime: float | None) -> int:
    """Serve the web viewer on localhost until ``lifetime`` seconds have passed, or Ctrl-C."""
    web_port = WEB_PORT if port is None else port
    if web_port == 0:
        web_port = _free_port()
    if not _port_is_free(web_port):
        raise CLIError(f"port {web_port} is in use; choose another with --port")
    grpc_port = _free_port()
    command = [*rerun_command(), "--serve-web", "--bind", "127.0.0.1",
               "--web-viewer-port", str(web_port), "--port", str(grpc_port), str(path)]
    with tempfile.TemporaryFile() as log, _sigterm_as_interrupt():
        process = subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=log, stderr=log,
                                   start_new_session=True)
        start = time.monotonic()
        try:
            while not _listening(web_port):
                if process.poll() is not None:
                    raise CLIError(f"the rerun web viewer did not start: {_last_line(log)}")
                if time.monotonic() - start > 30.0:
                    raise CLIError(f"the rerun web viewer did not start within 30 s on port "
                                   f"{web_port}")
                time.sleep(0.1)
            until = f" for {lifetime:g} s" if lifetime is not None else "; Ctrl-C stops it"
            print(f"serving {path} at {web_url(web_port, grpc_port)}{until}", flush=True)
            remaining = None if lifetime is None else start + lifetime - time.monotonic()
            process.wait(timeout=None if remaining is None else max(0.0, remaining))
            raise CLIError(f"the rerun web viewer stopped by itself: {_last_line(log)}")
        except (subprocess.TimeoutExpired, KeyboardInterrupt):
            return 0
        finally:
            _stop(process)


def _open_native(path: Path) -> int:
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY")
                                                 or os.environ.get("WAYLAND_DISPLAY")):
        raise CLIError("no display to open the rerun viewer on; serve the web viewer with "
                       "--web instead")
    try:
        return subprocess.call([*rerun_command(), str(path)])
    except KeyboardInterrupt:
        return 0


def main(args: argparse.Namespace) -> int:
    """``activepolicy replay DIR``: open, serve or copy the run's recording.

    Parameters
    ----------
    args : argparse.Namespace
        ``run_dir``; ``rebuild`` (re-record from the run's files first); ``save`` (copy the
        recording to a path and exit); ``web`` (serve the web viewer instead of opening the
        native one), with ``port`` and ``lifetime`` (stop after that many seconds).

    Returns
    -------
    int
        The exit status.

    Raises
    ------
    activepolicy.cli.CLIError
        If the recording is missing (and ``--rebuild`` was not given), unreadable, or the
        viewer cannot be started.
    """
    run_dir = Path(args.run_dir)
    path = run_dir / RECORDING_FILE
    web = bool(getattr(args, "web", False))
    lifetime = getattr(args, "lifetime", None)
    port = getattr(args, "port", None)
    if not web and (lifetime is not None or port is not None):
        raise CLIError("--lifetime and --port apply to the web viewer only: add --web")
    if lifetime is not None and not (lifetime > 0 and math.isfinite(lifetime)):
        raise CLIError(f"--lifetime must be a positive number of seconds, got {lifetime}")
    if port is not None and not 0 <= port <= 65535:
        raise CLIError(f"--port must lie in 0..65535, got {port}")
    if getattr(args, "rebuild", False):
        # The run's lock: a live run may be writing the recording, and its records are partial.
        with rundir.locked(run_dir, hint=rundir.BUSY_HINT):
            rundir.claim(run_dir, [RECORDING_FILE], "replay --rebuild", create=False)
            missing = rundir.missing_log(run_dir, "the recording is made")
            write_recording(run_dir)
        if missing:  # once it is made: an error would be the one line otherwise
            print(f"activepolicy: warning: {missing}", file=sys.stderr)
    elif not path.exists():
        raise CLIError(f"{path}: no recording; write it with: activepolicy replay {run_dir} "
                       "--rebuild")
    try:
        check_recording(path)
    except records.RecordsError as err:
        raise CLIError(f"{err}; write it again with: activepolicy replay {run_dir} "
                       "--rebuild") from None
    save = getattr(args, "save", None)
    if save is not None:
        target = Path(save)
        if target.is_dir():
            target = target / RECORDING_FILE
        try:
            records.atomic_write_bytes(target, path.read_bytes())
        except OSError as err:
            raise CLIError(f"{target}: cannot write the copy ({err.strerror or err})") from None
        print(target)
        return 0
    if web:
        return _serve_web(path, port, lifetime)
    return _open_native(path)

