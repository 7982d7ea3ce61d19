"""The outcome of a run as a short, aligned table for a terminal, from its summary alone."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

__all__ = ["run_report", "format_table"]

#: Trials listed one by one; a larger run lists the first ones and its aggregate.
MAX_ROWS = 20

_YARDSTICKS = (
    ("straight", "straight path"),
    ("best_initial_design", "best initial-design point"),
)


def format_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    """Columns right-aligned under their headers, two spaces apart."""
    widths = [max(len(h), *(len(r[i]) for r in rows)) if rows else len(h)
              for i, h in enumerate(header)]
    lines = ["  ".join(h.rjust(w) for h, w in zip(header, widths, strict=True))]
    lines += ["  ".join(c.rjust(w) for c, w in zip(r, widths, strict=True)) for r in rows]
    return lines


def _num(value: Any, digits: int = 4) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    if isinstance(value, int):
        return str(value)
    return f"{value:.{digits}g}"


def _crash(trial: Mapping[str, Any]) -> str:
    """ "step k" where the real robot first met a wall, "no" if it met none, "-" if unknown."""
    if "collided" not in trial:  # a summary written before collisions were recorded
        return "-"
    return f"step {trial['collision_step']}" if trial["collided"] else "no"


def _yes_no(value: bool | None) -> str:
    return "-" if value is None else "yes" if value else "no"


def _duration(seconds: float) -> str:
    if seconds < 60:
        return f"{seconds:.1f} s"
    minutes, rest = divmod(seconds, 60)
    if minutes < 60:
        return f"{int(minutes)} min {rest:.0f} s"
    hours, minutes = divmod(minutes, 60)
    return f"{int(hours)} h {int(minutes)} min"


def run_report(summary: Mapping[str, Any], out: str | Path | None = None,
               files: Sequence[str | Path] = (), seconds: float | None = None,
               unit: str = "m²") -> str:
    """The text ``activepolicy run`` prints at the end of a run.

    Parameters
    ----------
    summary : mapping
        The run's ``summary.json``.
    out : path, optional
        The run directory.
    files : sequence of paths
        The files written, named relative to ``out``.
    seconds : float, optional
        The wall time.
    unit : str
        Unit of the squared errors and traces ("" when the weights mix units).

    Returns
    -------
    str
    """
    trials = list(summary.get("trials", []))
    name = summary.get("name", "run")
    u = f" [{unit}]" if unit else ""
    where = f", written to {out}" if out is not None else ""
    took = f" in {_duration(seconds)}" if seconds is not None else ""
    n = len(trials)
    lines = [f"{name}: {n} trial{'s' if n != 1 else ''}{took}{where}", ""]

    header = ("trial", "steps", "plans", "evaluations", "failed", "landmarks seen",
              "hit a wall", "reached goal", f"final filter trace{u}", f"final squared error{u}")
    rows = [(str(t["trial"]), str(t["steps"]), str(t["plans"]), str(t["evaluations"]),
             str(t["failed_evaluations"]), str(t["landmarks_seen"]), _crash(t),
             _yes_no(t.get("reached_goal")),
             _num(t["final_filter_trace"]), _num(t["final_squared_error"]))
            for t in trials[:MAX_ROWS]]
    agg = summary.get("aggregate", {})
    if n > 1 and agg:
        def mean_sd(key: str) -> str:
            s = agg[key]
            return f"{_num(s['mean'])} ± {_num(s['std'], 2)}"

        crashes = agg.get("crashes") or {}
        hit = f"{crashes['collisions']}/{crashes['trials']}" if crashes else "-"
        reached = (f"{crashes['reached_goal']}/{crashes['with_goal']}"
                   if crashes.get("reached_goal") is not None else "-")
        rows.append(("mean ± sd", mean_sd("steps"), "", "", "", mean_sd("landmarks_seen"),
                     hit, reached, mean_sd("final_filter_trace"),
                     mean_sd("final_squared_error")))
    lines += format_table(header, rows)
    if n > MAX_ROWS:
        lines.append(f"(the first {MAX_ROWS} of {n} trials; every trial is in summary.json)")
    if any(t.get("collided") for t in trials):
        lines.append("(hit a wall: the step of the real robot's first move that a wall "
                     "stopped; its errors are not those of a journey that got through)")

    first = trials[0].get("first_plan") if trials else None
    if first and first.get("validation_chosen_cost") is not None:
        lines += ["", _validation_heading(first)]
        v = f" {unit}" if unit else ""
        chosen = first["validation_chosen_cost"]
        rows = [("chosen plan", _num(chosen) + v, "", "")]
        for key, label in _YARDSTICKS:
            value = first.get(f"validation_{key}_cost")
            if value is None:
                continue
            ratio = first.get(f"ratio_to_{key}", chosen / value if value > 0 else None)
            se = first.get(f"ratio_to_{key}_se")
            text = "-" if ratio is None else _num(ratio, 3) + (
                f" ± {_num(se, 2)}" if se is not None else "")
            rows.append((label, _num(value) + v, f"chosen / {label}", text))
        lines += ["  " + line for line in _aligned(rows)]
        note = "± one standard error over the paired journeys; " if any(
            first.get(f"ratio_to_{key}_se") is not None for key, _ in _YARDSTICKS) else ""
        lines.append(f"  ({note}below 1 the chosen plan is better)")

    if files:
        shown = []
        for f in files:
            path = Path(f)
            rel = path.relative_to(out) if out is not None and path.is_relative_to(out) else path
            shown.append(f"{rel}/" if path.is_dir() else str(rel))
        lines += ["", "files: " + ", ".join(shown)]
    return "\n".join(lines)


def _validation_heading(first: Mapping[str, Any]) -> str:
    journeys = first.get("validation_samples")
    fresh = f"{journeys} fresh journeys" if journeys else "fresh journeys"
    return f"first plan of trial 0, re-scored on {fresh}:"


def _aligned(rows: Sequence[Sequence[str]]) -> list[str]:
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    out = []
    for r in rows:
        cells = [r[0].ljust(widths[0]), r[1].rjust(widths[1]), r[2].ljust(widths[2]), r[3]]
        out.append("   ".join(cells).rstrip())
    return out
