"""Your own policy: way-points on a circular arc through the goal, one parameter (the bulge)."""

from dataclasses import dataclass

import numpy as np

import activepolicy as ap
import sims


@dataclass(frozen=True)
class Arc:
    """K way-points on the arc from ``start`` to ``goal`` that bulges sideways by theta[0] m."""

    start: tuple[float, float]
    goal: tuple[float, float]
    n_waypoints: int = 3
    max_bulge: float = 6.0
    min_waypoints = 0  # the fewest free way-points (the goal always remains)

    @property
    def bounds(self) -> np.ndarray:
        return np.array([[-self.max_bulge, self.max_bulge]])

    def waypoints(self, theta: np.ndarray, pose: np.ndarray | None = None) -> np.ndarray:
        start, goal = np.asarray(self.start, float), np.asarray(self.goal, float)
        along = np.linspace(0.0, 1.0, self.n_waypoints + 2)[1:]  # ends at the goal
        chord = goal - start
        normal = np.array([-chord[1], chord[0]]) / np.linalg.norm(chord)
        bulge = theta[0] * 4.0 * along * (1.0 - along)  # a parabola through both ends
        return start + along[:, None] * chord + bulge[:, None] * normal

    def shortened(self, n_waypoints: int) -> "Arc":
        return Arc(self.start, self.goal, n_waypoints, self.max_bulge)


world = sims.fixed_horizon_world()
policy = Arc(start=(0.0, 0.0), goal=(20.0, 0.0))
record = ap.plan(policy, sims.AMSECost(world, n_samples=10, seed=1), world.prior,
                 ap.OptimizerSettings(n_calls=6, n_init=3, final_candidates=0), seed=0)
print(f"bulge {record.theta[0]:+.2f} m, cost {record.cost:.2f}; way-points\n"
      f"{np.round(record.waypoints, 2)}")
assert record.waypoints.shape == (4, 2) and np.allclose(record.waypoints[-1], [20.0, 0.0])
