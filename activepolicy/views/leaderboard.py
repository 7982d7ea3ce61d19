"""The leaderboard of a benchmark: a Markdown table and a figure, from ``leaderboard.json`` alone.

``activepolicy benchmark`` writes ``DIR/leaderboard.json``
(:func:`activepolicy.runs.ranking.leaderboard`); :func:`write_leaderboard` turns it into
``DIR/leaderboard.md`` (per scenario, the planners ranked by mean final squared error with the
trials that hit a wall charged (:func:`activepolicy.runs.stats.charge_crashes`), each measure
with its 95% interval, each planner's crash count and rate, the paired differences against the
best comparator (of the planners the others are compared with), marked ``*`` when the paired
t-test rejects a zero difference at 5% (the t-interval excludes 0) and ``**`` when it still
does after Holm's correction across the comparisons of the table, and the wall time per plan),
``DIR/leaderboard.png`` (per scenario, each planner's mean and interval of final squared error
and landmarks seen), ``DIR/cost_vs_error.png`` (per scenario, each planner's final squared
error against its seconds per plan, planners that differ only in budget joined by a line) and,
for a suite with ``[[sweep]]`` tables, ``DIR/sweep.png`` (the first planner's paired
differences against each other planner along each swept key).
"""

from __future__ import annotations

import io
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from activepolicy.checks import is_number
from activepolicy.runs import records
from activepolicy.views.files import (
    COST_PNG,
    LEADERBOARD_JSON,
    LEADERBOARD_MD,
    LEADERBOARD_PNG,
    SWEEP_PNG,
)

__all__ = ["LEADERBOARD_JSON", "LEADERBOARD_MD", "LEADERBOARD_PNG", "COST_PNG", "SWEEP_PNG",
           "leaderboard_table", "plot_leaderboard", "plot_cost",
           "plot_sweeps", "stars", "write_leaderboard"]



def _number(value: float | None) -> str:
    return "-" if value is None else f"{value:.3g}"


def _with_interval(stats: Mapping[str, Any] | None, signed: bool = False) -> str:
    if not stats:
        return "-"
    mean = f"{stats['mean']:+.3g}" if signed else f"{stats['mean']:.3g}"
    if stats.get("low") is None:
        return mean
    return f"{mean} [{stats['low']:.3g}, {stats['high']:.3g}]"


def stars(stats: Mapping[str, Any] | None) -> str:
    """"**": significant after Holm's correction; "*": by the paired t-test alone; else ""."""
    if not stats:
        return ""
    if stats.get("holm_significant"):
        return "**"
    return "*" if stats.get("significant") else ""


def _difference(stats: Mapping[str, Any] | None) -> str:
    if not stats:
        return "-"
    mark = stars(stats)
    return _with_interval(stats, signed=True) + (f" {mark}" if mark else "")


def _crash_table(rows: list[Mapping[str, Any]]) -> list[str]:
    """Per planner: its crashes (count and rate), the goals reached, and the error it ranks by."""
    lines = ["", "Crashes of the real robot (rank order):", "",
             "| planner | hit a wall | crash rate | reached goal "
             "| final squared error, crashes charged |",
             "|---|---|---|---|---|"]
    for row in rows:
        crashes = row.get("crashes")
        if not crashes:  # a leaderboard written before crashes were recorded
            hit = rate = reached = "-"
        else:
            hit = f"{crashes['collisions']} of {crashes['trials']}"
            rate = "-" if crashes["rate"] is None else f"{100 * crashes['rate']:.0f}%"
            reached = ("-" if crashes.get("reached_goal") is None
                       else f"{crashes['reached_goal']} of {crashes['with_goal']}")
        lines.append(f"| {row['name']} | {hit} | {rate} | {reached} "
                     f"| {_with_interval(row.get('ranked_error'))} |")
    return lines


def _best_comparator(scenario: Mapping[str, Any]) -> str | None:
    """A scenario's best comparator (``best_baseline`` in a leaderboard of an older version)."""
    return scenario.get("best_comparator", scenario.get("best_baseline"))


def _is_comparator(row: Mapping[str, Any]) -> bool:
    """Whether a planner's row is a comparator's (``baseline`` in an older leaderboard)."""
    return bool(row.get("comparator", row.get("baseline", False)))


def leaderboard_table(board: Mapping[str, Any]) -> str:
    """The leaderboard as Markdown: one table per scenario, planners ranked by final error."""
    level = f"{100 * board['confidence']:.0f}%"
    alpha = f"{1 - board['confidence']:.2g}"
    journeys = board.get("real_runs", 1)
    per_trial = (f" Each trial's measure is the mean of {journeys} journeys of the real robot "
                 "through its map (the same journeys for every planner)." if journeys > 1 else "")
    lines = [
        f"# Leaderboard: {board['suite']}",
        "",
        f"{board['trials']} trials per cell (seed {board['seed']}); mean [{level} t-interval] "
        "over trials." + per_trial + " Final squared error: e_T^T W e_T of the real run (W: "
        "the scenario's cost weights); mean squared error: its mean over the steps of the run; "
        "filter trace: trace(W P_T), what the filter believes of that error. Differences are "
        "paired over the same maps against the best comparator (lowest mean final squared "
        f"error). * marks a paired t-test significant at {alpha} (|mean| > t_(0.975, n-1) "
        "standard errors, n the number of trials: the interval excludes 0); ** a difference "
        f"still significant at {alpha} after Holm's step-down correction across the "
        "comparisons of the same table and measure in the scenario. Seconds per plan are wall "
        "time.",
        "",
        "A trial whose real robot hit a wall ends short of its goal with the little drift of a "
        "short journey, so its own error would reward the crash. Planners are therefore ranked "
        "(and their differences of error taken) with each crashed journey charged the larger of "
        "its own error and the worst error any planner reached on the same trial (same map, "
        "same real-run noise) without hitting a wall, or the worst of all where every planner "
        "hit one; a tie goes to fewer crashes. A crash then never counts better than a run "
        "that got through on its map, and no planner ranks above itself with a crash removed.",
    ]
    for scenario in board["scenarios"]:
        best = _best_comparator(scenario)
        against = f"Δ vs {best}" if best else "Δ vs best comparator"
        lines += [
            "",
            f"## {scenario['name']}" + (f" (best comparator: {best})" if best else ""),
            "",
            f"| rank | planner | final squared error | {against} | mean squared error "
            f"| {against} | final filter trace | landmarks seen | {against} | seconds per plan |",
            "|---|---|---|---|---|---|---|---|---|---|",
        ]
        for row in scenario["planners"]:
            diff = row.get("difference") or {}
            name = row["name"] + (" (comparator)" if _is_comparator(row) else "")
            per_plan = (row.get("wall") or {}).get("seconds_per_plan")
            lines.append(
                f"| {row['rank'] if row['rank'] is not None else '-'} | {name} "
                f"| {_with_interval(row['final_squared_error'])} "
                f"| {_difference(diff.get('final_squared_error'))} "
                f"| {_with_interval(row.get('mean_squared_error'))} "
                f"| {_difference(diff.get('mean_squared_error'))} "
                f"| {_with_interval(row.get('final_filter_trace'))} "
                f"| {_with_interval(row['landmarks_seen'])} "
                f"| {_difference(diff.get('landmarks_seen'))} "
                f"| {_number(per_plan['mean'] if per_plan else None)} |"
            )
        lines += _crash_table(scenario["planners"])
        each = scenario.get("first_against_each") or {}
        if each.get("rows"):
            first = each["planner"]
            lines += [
                "",
                f"{first} against each planner (paired over the same maps; negative Δ of error "
                "and positive Δ of landmarks favour " + first + "):",
                "",
                f"| {first} − | Δ final squared error | Δ mean squared error "
                "| Δ landmarks seen |",
                "|---|---|---|---|",
            ]
            for pair in each["rows"]:
                lines.append(f"| {pair['against']} | {_difference(pair['final_squared_error'])} "
                             f"| {_difference(pair.get('mean_squared_error'))} "
                             f"| {_difference(pair['landmarks_seen'])} |")
        straight = [r for r in scenario["planners"] if r.get("first_plan_vs_straight")]
        if straight:
            lines += [
                "",
                "First plan against the straight path (planning cost, both re-scored on fresh "
                "journeys):",
                "",
                "| planner | first plan | straight path | difference | ratio of means |",
                "|---|---|---|---|---|",
            ]
            for row in straight:
                s = row["first_plan_vs_straight"]
                lines.append(
                    f"| {row['name']} | {_with_interval(s['chosen_cost'])} "
                    f"| {_with_interval(s['straight_cost'])} | {_difference(s['difference'])} "
                    f"| {s['ratio_of_means']:.3g} |"
                )
    return "\n".join(lines) + "\n"


def _errorbars(ax: Any, rows: list[Mapping[str, Any]], key: str, title: str) -> None:
    names, means, low, high, colours = [], [], [], [], []
    for row in rows:
        stats = row.get(key)
        if not stats:
            continue
        names.append(row["name"])
        means.append(stats["mean"])
        lo = stats["low"] if stats.get("low") is not None else stats["mean"]
        hi = stats["high"] if stats.get("high") is not None else stats["mean"]
        low.append(stats["mean"] - lo)
        high.append(hi - stats["mean"])
        colours.append("tab:grey" if _is_comparator(row) else "tab:blue")
    positions = list(range(len(names)))[::-1]  # the best on top
    for y, m, lo, hi, c in zip(positions, means, low, high, colours, strict=True):
        ax.errorbar([m], [y], xerr=[[lo], [hi]], fmt="o", color=c, capsize=4)
    ax.set_yticks(positions, names)
    ax.set_ylim(-0.6, len(names) - 0.4)
    ax.set_title(title, fontsize=10)
    ax.grid(axis="x", alpha=0.3)


def plot_leaderboard(board: Mapping[str, Any], path: str | Path) -> Path:
    """Per scenario, each planner's mean and interval of final squared error and landmarks seen.

    Comparators are drawn in grey, the other planners in blue; planners are in rank order.
    """
    scenarios = board["scenarios"]
    height = sum(1.2 + 0.35 * len(s["planners"]) for s in scenarios)
    fig = Figure(figsize=(10, max(height, 2.5)))
    FigureCanvasAgg(fig)  # its own canvas: no pyplot, the user's backend is left alone
    ratios = [len(s["planners"]) + 2 for s in scenarios]
    axes = fig.subplots(len(scenarios), 2, squeeze=False, gridspec_kw={"height_ratios": ratios})
    level = f"{100 * board['confidence']:.0f}%"
    for (left, right), scenario in zip(axes, scenarios, strict=True):
        rows = scenario["planners"]
        _errorbars(left, rows, "final_squared_error",
                   f"{scenario['name']}: final squared error (mean, {level} interval)")
        _errorbars(right, rows, "landmarks_seen", f"{scenario['name']}: landmarks seen")
    fig.suptitle(f"{board['suite']}: {board['trials']} trials per cell "
                 "(grey: comparators)", fontsize=11)
    # leave the suptitle its own 0.45 inch at the top, clear of the first row's titles
    fig.tight_layout(rect=(0.0, 0.0, 1.0, 1.0 - 0.45 / fig.get_figheight()))
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    path = Path(path)
    records.atomic_write_bytes(path, buffer.getvalue())
    return path


def _save(fig: Figure, path: str | Path) -> Path:
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    path = Path(path)
    records.atomic_write_bytes(path, buffer.getvalue())
    return path


def _bounds(stats: Mapping[str, Any]) -> tuple[float, float]:
    """The distances from the mean down to the interval's low and up to its high end."""
    lo = stats["low"] if stats.get("low") is not None else stats["mean"]
    hi = stats["high"] if stats.get("high") is not None else stats["mean"]
    return stats["mean"] - lo, hi - stats["mean"]


def plot_cost(board: Mapping[str, Any], path: str | Path) -> Path:
    """Per scenario, each planner's mean final squared error (95% interval) against its mean
    seconds per plan on a log axis; the planners of one family (the same config but for its
    budget) are joined by a line, so that "better" and "cheaper" are read together."""
    scenarios = board["scenarios"]
    columns = min(len(scenarios), 3)
    rows = -(-len(scenarios) // columns)
    fig = Figure(figsize=(5.2 * columns, 4.2 * rows))
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, columns, squeeze=False).ravel()
    level = f"{100 * board['confidence']:.0f}%"
    names = list(dict.fromkeys(row.get("family", row["name"]) for scenario in scenarios
                               for row in scenario["planners"]))
    colours = {name: f"C{i % 10}" for i, name in enumerate(names)}  # one per family everywhere
    for ax, scenario in zip(axes, scenarios, strict=False):
        families: dict[str, list[tuple[float, Mapping[str, Any], str]]] = {}
        for row in scenario["planners"]:
            error = row.get("final_squared_error")
            seconds = (row.get("wall") or {}).get("seconds_per_plan")
            if not error or not seconds or not seconds["mean"] > 0:
                continue
            families.setdefault(row.get("family", row["name"]), []).append(
                (seconds["mean"], error, row["name"]))
        for family, points in families.items():
            points.sort(key=lambda t: t[0])
            xs = [x for x, _, _ in points]
            ys = [e["mean"] for _, e, _ in points]
            errs = list(zip(*(_bounds(e) for _, e, _ in points), strict=True))
            ax.errorbar(xs, ys, yerr=[list(errs[0]), list(errs[1])], fmt="o-", capsize=3,
                        label=family, color=colours[family])
            for x, y, (_, _, name) in zip(xs, ys, points, strict=True):
                ax.annotate(name, (x, y), textcoords="offset points", xytext=(4, 4),
                            fontsize=7, color=colours[family])
        ax.set_xscale("log")
        ax.set_xlabel("seconds per plan (wall time, log scale)")
        ax.set_ylabel(f"final squared error (mean, {level} interval)")
        ax.set_title(scenario["name"], fontsize=10)
        ax.grid(alpha=0.3, which="both")
        if families:
            ax.legend(fontsize=7)
    for ax in axes[len(scenarios):]:
        ax.set_visible(False)
    fig.suptitle(f"{board['suite']}: error against time per plan", fontsize=11)
    fig.tight_layout(rect=(0.0, 0.0, 1.0, 1.0 - 0.4 / fig.get_figheight()))
    return _save(fig, path)


def plot_sweeps(board: Mapping[str, Any], path: str | Path) -> Path | None:
    """Per ``[[sweep]]`` of the suite (and scenario it varies), the first planner's paired
    difference of final squared error against every other planner (mean, 95% interval) at
    each value of the key; None if the suite has no sweep."""
    sweeps = board.get("sweeps") or []
    if not sweeps:
        return None
    by_name = {s["name"]: s for s in board["scenarios"]}
    fig = Figure(figsize=(6.0, 3.8 * len(sweeps)))
    FigureCanvasAgg(fig)
    axes = fig.subplots(len(sweeps), 1, squeeze=False).ravel()
    for ax, sweep in zip(axes, sweeps, strict=True):
        values = sweep["values"]
        numeric = all(is_number(v) for v in values)
        xs = list(values) if numeric else list(range(len(values)))
        first = None
        series: dict[str, list[tuple[float, Mapping[str, Any]]]] = {}
        for x, name in zip(xs, sweep["scenarios"], strict=True):
            each = (by_name.get(name) or {}).get("first_against_each") or {}
            first = each.get("planner", first)
            for pair in each.get("rows", []):
                stats = pair.get("final_squared_error")
                if stats:
                    series.setdefault(pair["against"], []).append((x, stats))
        for k, (other, points) in enumerate(series.items()):
            offset = (k - (len(series) - 1) / 2) * (0.0 if numeric else 0.08)
            errs = list(zip(*(_bounds(st) for _, st in points), strict=True))
            ax.errorbar([x + offset for x, _ in points], [st["mean"] for _, st in points],
                        yerr=[list(errs[0]), list(errs[1])], fmt="o-", capsize=3,
                        label=f"{first} − {other}")
        ax.axhline(0.0, color="black", lw=0.8)
        if not numeric:
            ax.set_xticks(xs, [str(v) for v in values])
        ax.set_xlabel(f"{sweep['key']} ({sweep['base']})")
        ax.set_ylabel("Δ final squared error (paired)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(f"{board['suite']}: paired differences along each sweep (95% intervals; "
                 "below 0 favours the first planner)", fontsize=9)
    fig.tight_layout(rect=(0.0, 0.0, 1.0, 1.0 - 0.4 / fig.get_figheight()))
    return _save(fig, path)


def write_leaderboard(out: str | Path) -> tuple[Path, ...]:
    """Write ``OUT/leaderboard.md``, ``leaderboard.png``, ``cost_vs_error.png`` (and
    ``sweep.png`` for a suite with sweeps) from ``OUT/leaderboard.json``."""
    out = Path(out)
    board = records.read_json(out / LEADERBOARD_JSON)
    if not isinstance(board, dict) or not isinstance(board.get("scenarios"), list):
        raise records.RecordsError(f"{out / LEADERBOARD_JSON}: not a leaderboard")
    table = out / LEADERBOARD_MD
    records.atomic_write_text(table, leaderboard_table(board))
    written = [table, plot_leaderboard(board, out / LEADERBOARD_PNG),
               plot_cost(board, out / COST_PNG)]
    sweep = plot_sweeps(board, out / SWEEP_PNG)
    return tuple([*written, *([sweep] if sweep else [])])
