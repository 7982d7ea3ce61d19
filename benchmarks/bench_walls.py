"""Cost of walls in the simulator: one AMSE evaluation with 20 thin walls against none.

The fixed-horizon world and its path (:func:`common.cases`), N journeys, the default backend
(compiled when numba can be imported), warm costs (noise drawn, kernels compiled). The walls are
thin rectangles in two columns, behind the start and past the goal, within the sensor's range
at both ends of the path but hiding no landmark and stopping no journey, so the two costs must be
equal and the ratio of the times is the price of the occlusion and collision tests alone. The
goal is a ratio of at most 1.5 for 20 walls. The same is printed for the numpy backend, and, to
see how the tests scale with the number of edges, for 100 and 400 walls in the same columns.

How the tests avoid most edges: the compiled kernels gather, per sample, the edges whose boxes
come within range of the robot (again only after it has moved half the range) and test the
step and the sight lines against those; the numpy path narrows the pairs with a shapely STRtree
(:meth:`sims.walls.Walls.crossings`). Both make the decisions of the test against every edge.

    python benchmarks/bench_walls.py [--samples 100] [--repeats 5]
"""

from __future__ import annotations

import argparse
from dataclasses import replace

import common
import numpy as np

from sims.costs import AMSECost
from sims.walls import Walls
from sims.world import Scenario


def beside_the_path(n_walls: int) -> Walls:
    """``n_walls`` thin walls (0.1 m thick) in two columns, behind the start (x = -2) and past
    the goal (x = 23), along y in [-12, 12]: in the sensor's range near both ends of the path."""
    per_column = -(-n_walls // 2)
    length = 24.0 / per_column
    polygons = []
    for k in range(n_walls):
        column, i = divmod(k, per_column)
        x = -2.1 if column == 0 else 23.0
        y0, y1 = -12.0 + i * length, -12.0 + (i + 0.8) * length
        polygons.append([[x, y0], [x + 0.1, y0], [x + 0.1, y1], [x, y1]])
    return Walls.from_polygons(polygons)


def timed(scenario: Scenario, waypoints: np.ndarray, samples: int, repeats: int,
          backend: str) -> tuple[float, float, int]:
    """Best time of a warm evaluation, its cost, and how many journeys hit a wall."""
    cost = AMSECost(scenario, samples, seed=0, backend=backend)
    cost(waypoints)  # the noise and the kernels, once
    seconds, report = common.best_time(lambda: cost(waypoints), repeats)
    return seconds, report.value, int(cost.rollout(waypoints).collided.sum())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=100)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    name, world, waypoints = common.cases()[0]
    print(f"{name}, N = {args.samples}, best of {args.repeats}, warm costs")
    for backend in ("auto", "numpy"):
        base, value, _ = timed(world, waypoints, args.samples, args.repeats, backend)
        print(f"backend {backend}: no walls {base * 1e3:.1f} ms (AMSE {value:.6f})")
        for n_walls in (20, 100, 400):
            walled = replace(world, walls=beside_the_path(n_walls))
            seconds, walled_value, hits = timed(walled, waypoints, args.samples, args.repeats,
                                                backend)
            goal = "  (goal <= 1.5x)" if n_walls == 20 else ""
            print(f"  {n_walls} walls ({4 * n_walls} edges): {seconds * 1e3:.1f} ms, ratio "
                  f"{seconds / base:.2f}x{goal}; AMSE {walled_value:.6f}, {hits} collisions")
            if walled_value != value or hits:
                print("  the walls changed the journeys: they are not beside the path")


if __name__ == "__main__":
    main()
