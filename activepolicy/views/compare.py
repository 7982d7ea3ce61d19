"""Side-by-side comparison of finished runs: a Markdown table and an uncertainty figure.

Reads only the run directories' files (``summary.json``, ``timing.json``, the trial records), so
runs made on different machines or days can be compared. The table gives, per run, the final
filter uncertainty trace(W P_T) and the final true squared error e_T^T W e_T as mean, standard
deviation and median over trials, the landmarks seen, and the wall time per plan.

A damaged run directory (a summary or timing file that is not what a run writes) is refused
with a :class:`~activepolicy.runs.records.RecordsError` naming the file, and nothing is written:
every input is read before the outputs, each written atomically, so no half-made comparison is
left beside an older one.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator, Sequence
from pathlib import Path

from activepolicy.runs import records
from activepolicy.views import figures as plots

__all__ = ["comparison_table", "write_comparison"]


@contextlib.contextmanager
def _reading(path: Path) -> Iterator[None]:
    """Report a file whose contents are not what a run writes as a RecordsError naming it."""
    try:
        yield
    except records.RecordsError:
        raise
    except (KeyError, TypeError, ValueError, AttributeError, IndexError) as err:
        what = f"missing key {err}" if isinstance(err, KeyError) else str(err)
        raise records.RecordsError(f"{path}: damaged, not as a run writes it ({what})") from None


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
        summary_path = d / records.SUMMARY_FILE
        summary = records.read_summary(summary_path)
        timing_path = d / records.TIMING_FILE
        seconds = "-"
        if timing_path.exists():
            with _reading(timing_path):
                per_plan = records.read_json(timing_path).get("cost_seconds_per_plan")
                if per_plan:
                    seconds = f"{per_plan['mean']:.3g} ± {per_plan['std']:.2g}"
        with _reading(summary_path):
            agg = summary["aggregate"]
            seen = agg.get("landmarks_seen")
            seen_text = f"{seen['mean']:.3g} ± {seen['std']:.2g}" if seen else "-"
            steps = agg.get("steps")
            steps_text = f"{steps['mean']:.3g}" if steps else "-"
            rows.append(
                f"| {summary['name']} | {len(summary['trials'])} "
                f"| {_fmt(agg.get('final_filter_trace'))} "
                f"| {_fmt(agg.get('final_squared_error'))} "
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
    """Write ``PREFIX.md`` (the table) and ``PREFIX.png`` (uncertainty against steps).

    Everything is read first; then the figure and the table are each written atomically.

    Raises
    ------
    activepolicy.runs.records.RecordsError
        If a run directory is damaged; nothing is written then.
    """
    table = Path(f"{prefix}.md")  # appended, not with_suffix: "runs/exp.v2" keeps its ".v2"
    figure = Path(f"{prefix}.png")
    text = comparison_table(run_dirs)
    names = [records.read_summary(Path(d) / records.SUMMARY_FILE)["name"] for d in run_dirs]
    labels = _labels(run_dirs, names)
    curves = {}
    for d, label in zip(run_dirs, labels, strict=True):
        with _reading(Path(d) / records.TRIALS_DIR):
            curves[label] = plots.run_curves(d)
    table.parent.mkdir(parents=True, exist_ok=True)
    with _reading(figure):
        plots.plot_uncertainty(curves, figure)  # drawn whole, then written atomically
    records.atomic_write_text(table, text)
    return table, figure
