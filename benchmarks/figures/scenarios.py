"""Draw one map of each look-ahead scenario (two rooms, loop, sparse) into docs/scenarios.png.

Run from the repository root::

    python benchmarks/figures/scenarios.py                # seed 0, writes docs/scenarios.png
    python benchmarks/figures/scenarios.py --seed 3 --out /tmp/scenarios.png

Each panel shows the true landmarks (filled: in the filter from the start; hollow: unknown to
the filter until first seen), the prior map's means (crosses), the robot's start with its field
of view (the sensor's range and half-angle), and the scenario's geometry: the two rooms and one
way-point's reach from the start; the loop's centreline and corridor; the sparse map's area.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import Circle, Rectangle, Wedge  # noqa: E402
from shapely.geometry import LineString  # noqa: E402

from sims import loop, sparse, two_rooms  # noqa: E402
from sims.scenarios import DEFAULT_REACH, loop_centreline  # noqa: E402
from sims.world import SensorSettings  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]


def _landmarks(ax, scenario) -> None:
    truth, prior = scenario.landmarks, scenario.prior.mean[3:].reshape(-1, 2)
    known = ~scenario.unknown
    ax.scatter(*truth[known].T, s=22, color="tab:blue", label="landmark")
    ax.scatter(*truth[~known].T, s=22, facecolors="none", edgecolors="tab:blue",
               label="landmark, unknown until seen")
    ax.scatter(*prior.T, s=14, marker="x", color="tab:gray", linewidths=0.8, label="prior map")


def _start(ax, sensor: SensorSettings) -> None:
    half = math.degrees(sensor.half_fov)
    ax.add_patch(Wedge((0.0, 0.0), sensor.max_range, -half, half, color="tab:orange",
                       alpha=0.15, lw=0))
    ax.plot([0.0], [0.0], marker=">", color="tab:red", markersize=8, label="robot start")


def draw(seed: int, out: Path) -> None:
    """Draw the three scenarios of ``seed`` side by side into ``out``."""
    sensor = SensorSettings()
    fig, axes = plt.subplots(1, 3, figsize=(12.0, 3.6), constrained_layout=True)

    ax = axes[0]
    rooms = two_rooms(seed)
    for x0 in (0.0, 8.0 + 14.0):
        ax.add_patch(Rectangle((x0, -4.0), 8.0, 8.0, fill=False, ls="--", color="tab:gray"))
    ax.add_patch(Circle((0.0, 0.0), DEFAULT_REACH, fill=False, ls=":", color="tab:red"))
    ax.annotate("", xy=(22.0, -5.0), xytext=(8.0, -5.0),
                arrowprops={"arrowstyle": "<->", "color": "tab:gray"})
    ax.text(15.0, -6.4, "gap 14 m", ha="center", fontsize=8, color="tab:gray")
    ax.text(0.0, -DEFAULT_REACH - 2.2, "one way-point's reach", ha="center", fontsize=8,
            color="tab:red")
    _landmarks(ax, rooms)
    _start(ax, sensor)
    ax.set_title("two_rooms: a myopic plan should stay", fontsize=10)

    ax = axes[1]
    ring = loop(seed)
    centre = loop_centreline((20.0, 12.0))
    corridor = LineString(centre).buffer(1.5, join_style="mitre")
    for boundary in (corridor.exterior, *corridor.interiors):
        ax.plot(*boundary.xy, color="tab:gray", lw=0.8)
    ax.plot(*centre.T, color="tab:gray", lw=0.6, ls="--")
    _landmarks(ax, ring)
    _start(ax, sensor)
    ax.set_title("loop: closing the loop pays", fontsize=10)

    ax = axes[2]
    few = sparse(seed)
    ax.add_patch(Rectangle((0.0, -10.0), 30.0, 20.0, fill=False, ls="--", color="tab:gray"))
    _landmarks(ax, few)
    _start(ax, sensor)
    ax.set_title("sparse: few landmarks, unknown until seen", fontsize=10)

    for ax in axes:
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)", fontsize=8)
        ax.tick_params(labelsize=7)
    axes[0].set_ylabel("y (m)", fontsize=8)
    handles, labels = [], []
    for ax in axes:
        for h, label in zip(*ax.get_legend_handles_labels(), strict=True):
            if label not in labels:
                handles.append(h)
                labels.append(label)
    fig.legend(handles, labels, loc="lower center", ncol=4, fontsize=8, frameon=False,
               bbox_to_anchor=(0.5, -0.08))
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=80, bbox_inches="tight")
    plt.close(fig)


def main() -> None:
    """Parse the arguments and draw the figure."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0, help="map seed (default 0)")
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "scenarios.png")
    args = parser.parse_args()
    draw(args.seed, args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
