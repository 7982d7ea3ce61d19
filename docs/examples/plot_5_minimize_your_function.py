"""
``ap.minimize`` on your own function
====================================

The optimiser knows nothing of robots: :func:`activepolicy.minimize` minimises any black-box
function over a box, like scikit-optimize's ``gp_minimize``. Here it is Branin's function (three
global minima of 0.398) with a little observation noise, and the convergence plot is drawn from
the :class:`activepolicy.OptimizeResult` it returns: every evaluated value and the best so far.
"""

import matplotlib.pyplot as plt
import numpy as np

import activepolicy as ap

noise = np.random.default_rng(0)


def branin(x):
    """Branin's function plus N(0, 0.1²) noise."""
    b, c, t = 5.1 / (4 * np.pi**2), 5 / np.pi, 1 / (8 * np.pi)
    value = (x[1] - b * x[0] ** 2 + c * x[0] - 6) ** 2 + 10 * (1 - t) * np.cos(x[0]) + 10
    return value + 0.1 * noise.standard_normal()


box = [(-5.0, 10.0), (0.0, 15.0)]
result = ap.minimize(branin, box, n_calls=30, n_init=8, random_state=0)
print(f"lowest value {result.fun:.3f} at x = {np.round(result.x, 3)} "
      f"after {len(result.func_vals)} evaluations (the minimum is 0.398)")
print(f"the evaluated point of lowest posterior mean: x = {np.round(result.x_mean, 3)}")

# %%
# Convergence, and where the evaluations went on the function's contours.
fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.2), layout="constrained")
values = np.asarray(result.func_vals)
left.plot(np.arange(1, len(values) + 1), values, "o", color="grey", label="evaluation")
left.plot(np.arange(1, len(values) + 1), np.minimum.accumulate(values), color="tab:orange",
          label="best so far")
left.axhline(0.398, color="black", ls="--", lw=1, label="global minimum")
left.axvline(8.5, color="black", ls=":", lw=0.8, label="end of initial design")
left.set(xlabel="evaluation", ylabel="value", yscale="log", title="convergence")
left.legend(fontsize=8)

x0, x1 = np.meshgrid(np.linspace(-5, 10, 120), np.linspace(0, 15, 120))
b, c, t = 5.1 / (4 * np.pi**2), 5 / np.pi, 1 / (8 * np.pi)
z = (x1 - b * x0**2 + c * x0 - 6) ** 2 + 10 * (1 - t) * np.cos(x0) + 10
right.contour(x0, x1, np.log(z), levels=20, cmap="Greys", linewidths=0.6)
points = np.asarray(result.x_iters)
right.scatter(points[:8, 0], points[:8, 1], color="tab:blue", label="initial design")
right.scatter(points[8:, 0], points[8:, 1], color="tab:orange", label="chosen by EI")
right.scatter(*result.x, marker="*", s=250, color="tab:red", label="best")
right.set(xlabel="x[0]", ylabel="x[1]", title="evaluations on Branin's contours")
right.legend(fontsize=8, loc="upper right")
plt.show()
