"""What a run says while it runs: a progress bar on a terminal, plain lines elsewhere.

A run reports two kinds of event: a cost evaluation made (by whichever worker made it) and a
trial finished. :class:`Progress` shows them

- ``"bar"``: a tqdm bar of the trials, with the evaluations counted in its postfix, when the
  stream is a terminal (tqdm draws with escape codes, which only a terminal understands);
- ``"lines"``: one plain line per finished plan and per finished trial, for a log file or a
  pipe (chosen automatically when the stream is not a terminal);
- ``"verbose"``: the lines, plus one line per evaluation;
- ``"quiet"``: nothing.

Worker processes cannot draw on the parent's terminal, so their events travel through a
queue (:meth:`Progress.sink`) that a thread of the parent drains into the display: the
evaluations of every worker are counted as they happen, not when a trial ends.
"""

from __future__ import annotations

import contextlib
import math
import queue
import sys
import threading
import time
from collections.abc import Iterator, Mapping
from typing import Any, TextIO

__all__ = ["MODES", "Progress", "QueueSink"]

MODES = ("auto", "bar", "lines", "verbose", "quiet")


class QueueSink:
    """A picklable callable that sends an evaluation's summary to the parent's queue."""

    def __init__(self, events: Any) -> None:
        self.events = events

    def __call__(self, record: Mapping[str, Any]) -> None:
        self.events.put(("evaluation", _brief(record)))


def _brief(record: Mapping[str, Any]) -> dict[str, Any]:
    keys = ("trial", "plan", "index", "role", "label", "cost", "status", "seconds")
    return {k: record.get(k) for k in keys}


class Progress:
    """Shows the events of a run.

    Parameters
    ----------
    mode : {"auto", "bar", "lines", "verbose", "quiet"}
        ``"auto"`` is ``"bar"`` on a terminal and ``"lines"`` otherwise.
    trials : int
        Trials to run (the bar's total).
    evaluations_per_plan : int
        Evaluations of one plan's search, for the lines.
    name : str
    stream : file, optional
        Default ``sys.stderr``.
    """

    def __init__(self, mode: str, trials: int, evaluations_per_plan: int, name: str = "",
                 stream: TextIO | None = None) -> None:
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        self.stream = sys.stderr if stream is None else stream
        if mode == "auto":
            isatty = getattr(self.stream, "isatty", None)
            mode = "bar" if callable(isatty) and isatty() else "lines"
        self.mode = mode
        self.trials = trials
        self.per_plan = evaluations_per_plan
        self.name = name
        # "evaluations" are the searches' (as in summary.json and the figures); the final stage,
        # baselines and validation re-score plans and are counted apart.
        self.evaluations = 0
        self.rescored = 0
        self.failed = 0
        self.done = 0
        self._plan_best: dict[tuple[int, int], float] = {}
        self._plan_count: dict[tuple[int, int], int] = {}
        self._start = time.perf_counter()
        self._lock = threading.Lock()
        self._bar = None
        if mode == "bar":
            from tqdm.auto import tqdm

            self._bar = tqdm(total=trials, desc=f"{name}: trials" if name else "trials",
                             unit="trial", file=self.stream, dynamic_ncols=True)
            self._bar.set_postfix_str("0 evaluations")

    # -- events --------------------------------------------------------------------------------
    def evaluation(self, record: Mapping[str, Any]) -> None:
        """One cost evaluation was made (or reused from the log)."""
        with self._lock:
            search = record.get("role") == "search"
            self.evaluations += search
            self.rescored += not search
            ok = record.get("status") == "ok"
            self.failed += not ok
            key = (int(record["trial"]), int(record["plan"]))
            cost = record.get("cost")
            if record.get("role") == "search":
                self._plan_count[key] = self._plan_count.get(key, 0) + 1
                if ok and cost is not None and math.isfinite(cost):
                    self._plan_best[key] = min(self._plan_best.get(key, math.inf), cost)
            if self._bar is not None:
                failed = f", {self.failed} failed" if self.failed else ""
                rescored = f", {self.rescored} re-scored" if self.rescored else ""
                self._bar.set_postfix_str(f"{self.evaluations} evaluations{rescored}{failed}")
            elif self.mode == "verbose":
                what = record.get("label") or record.get("role")
                value = f"{cost:.4g}" if ok and cost is not None else "failed"
                self._line(f"trial {key[0]} plan {key[1]} evaluation {record['index']} "
                           f"({what}): cost {value}")
            if (self.mode in ("lines", "verbose") and record.get("role") == "search"
                    and self._plan_count[key] == self.per_plan):
                best = self._plan_best.get(key)
                text = f"{best:.4g}" if best is not None else "none (every evaluation failed)"
                self._line(f"trial {key[0]} plan {key[1]}: {self.per_plan} evaluations, "
                           f"lowest cost {text}")

    def trial_done(self, trial: int, plans: int) -> None:
        """Trial ``trial`` finished (its record is written)."""
        with self._lock:
            self.done += 1
            if self._bar is not None:
                self._bar.update(1)
            elif self.mode in ("lines", "verbose"):
                self._line(f"trial {trial} done ({self.done}/{self.trials}), {plans} plan(s), "
                           f"{time.perf_counter() - self._start:.1f} s since the start")

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    # -- across processes ----------------------------------------------------------------------
    @contextlib.contextmanager
    def sink(self, processes: bool) -> Iterator[Any]:
        """A callable for ``run_one_trial``'s ``progress``: direct, or through a queue.

        With ``processes`` the callable is a :class:`QueueSink` on a manager's queue (which
        pickles to any joblib worker), drained by a thread of this process until the block ends.
        """
        if not processes:
            yield self.evaluation
            return
        import os
        from multiprocessing.managers import SyncManager

        from activepolicy.runs.rundir import watch_owner

        manager = SyncManager()
        manager.start(watch_owner, (os.getpid(),))  # it ends with this process, killed or not
        with manager:
            events = manager.Queue()
            stop = threading.Event()

            def drain() -> None:
                while not (stop.is_set() and events.empty()):
                    try:
                        kind, record = events.get(timeout=0.1)
                    except queue.Empty:
                        continue
                    except (EOFError, OSError):  # the manager has gone
                        return
                    if kind == "evaluation":
                        self.evaluation(record)

            thread = threading.Thread(target=drain, name="progress", daemon=True)
            thread.start()
            try:
                yield QueueSink(events)
            finally:
                stop.set()
                thread.join(timeout=5.0)

    def _line(self, text: str) -> None:
        prefix = f"{self.name}: " if self.name else ""
        print(prefix + text, file=self.stream, flush=True)
