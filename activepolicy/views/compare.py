"""Side-by-side comparison of finished runs: a Markdown table and an uncertainty figure.

Reads only the run directories' files (``summary.json``, ``timing.json``, the trial records), so
runs made on different machines or days can be compared. The table gives, per run, the final
filter uncertainty trace(W P_T) and the final true squared error e_T^T W e_T as mean, standard
deviation and median over trials, the landmarks seen, and the wall time per plan.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from activepolicy.runs import records
from activepolicy.views import figures as plots

__all__ = ["comparison_table", "write_comparison"]


def _fmt(stats: dict | None) -> str:
    if not stats:
        return "-"
    return f"{stats['mean']:.3g} ± {stats['std']:.2g} (median {stats['median']:.3g})"


def comparison_table(run_dirs: Sequence[str | Path]) -> str:
    """A Markdown table of the runs' final uncertainty, one row per run."""
    rows = [
        "| run | trials | final filter trace(W P) | final squared error | landmarks seen "
        "| steps | seconds per plan |",
        "|---|---|---|---|---|---|---|",
    ]
    for d in run_dirs:
        d = Path(d)
        summary = records.read_summary(d / records.SUMMARY_FILE)
        agg = summary["aggregate"]
        timing_path = d / records.TIMING_FILE
        per_plan = None
        if timing_path.exists():
            per_plan = records.read_json(timing_path).get("cost_seconds_per_plan")
        seconds = f"{per_plan['mean']:.3g} ± {per_plan['std']:.2g}" if per_plan else "-"
        seen = agg.get("landmarks_seen")
        seen_text = f"{seen['mean']:.3g} ± {seen['std']:.2g}" if seen else "-"
        steps = agg.get("steps")
        steps_text = f"{steps['mean']:.3g}" if steps else "-"
        rows.append(
            f"| {summary['name']} | {len(summary['trials'])} "
            f"| {_fmt(agg.get('final_filter_trace'))} | {_fmt(agg.get('final_squared_error'))} "
            f"| {seen_text} | {steps_text} | {seconds} |"
        )
    return "\n".join(rows) + "\n"


def _labels(run_dirs: Sequence[str | Path], names: list[str]) -> list[str]:
    """One distinct label per run: its name, then its directory, then its path if still shared.

    Two runs of one config (say, two seeds) share a name; a/run and b/run share a directory name.
    """
    labels = [name if names.count(name) == 1 else f"{name} ({Path(d).name})"
              for d, name in zip(run_dirs, names, strict=True)]
    labels = [label if labels.count(label) == 1 else f"{name} ({d})"
              for d, name, label in zip(run_dirs, names, labels, strict=True)]
    # The same directory given twice: number the repeats.
    return [label if labels[:i].count(label) == 0 else f"{label} #{labels[:i].count(label) + 1}"
            for i, label in enumerate(labels)]


def write_comparison(run_dirs: Sequence[str | Path], prefix: str | Path) -> tuple[Path, Path]:
    """Write ``PREFIX.md`` (the table) and ``PREFIX.png`` (uncertainty against steps)."""
    table = Path(f"{prefix}.md")  # appended, not with_suffix: "runs/exp.v2" keeps its ".v2"
    figure = Path(f"{prefix}.png")
    table.parent.mkdir(parents=True, exist_ok=True)
    records.atomic_write_text(table, comparison_table(run_dirs))
    names = [records.read_summary(Path(d) / records.SUMMARY_FILE)["name"] for d in run_dirs]
    labels = _labels(run_dirs, names)
    curves = {}
    for d, label in zip(run_dirs, labels, strict=True):
        curves[label] = plots.run_curves(d)
    plots.plot_uncertainty(curves, figure)
    return table, figure
