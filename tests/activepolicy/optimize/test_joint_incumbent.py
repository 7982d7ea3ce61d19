"""``incumbent="nei"``: noisy EI with f(x) sampled jointly with the incumbent (Letham et al. 2019).

The compiled joint criterion is checked against an independent computation: numpy's joint
posterior of (f(x), f_B) (:meth:`GaussianProcess.predict_joint` on x and the baseline points),
the Gaussian conditioning of f(x) on each base sample of f_B, and the closed-form EI of each
conditional, averaged over the samples before the log.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import norm

from activepolicy.optimize import _compiled
from activepolicy.optimize.bayesopt import BayesianOptimizer, minimize
from activepolicy.optimize.fits import NOISY_POINTS, NOISY_SAMPLES, JointIncumbent

pytestmark = pytest.mark.skipif(not _compiled.available(), reason="numba is not installed")

BOX = [(0.0, 1.0)] * 3


def _noisy(x, rng):
    x = np.asarray(x, dtype=float)
    return float(np.sum((x - 0.3) ** 2) + np.sin(5.0 * x[0]) + 0.1 * rng.standard_normal())


def _told(n: int = 24, incumbent: str = "nei", seed: int = 0) -> BayesianOptimizer:
    rng = np.random.default_rng(seed)
    X = rng.uniform(size=(n, 3))
    opt = BayesianOptimizer(BOX, n_init=5, random_state=seed, incumbent=incumbent)
    opt.tell(X.tolist(), [_noisy(x, rng) for x in X])
    return opt


def test_the_joint_criterion_equals_gaussian_conditioning_by_numpy():
    opt = _told()
    fit = opt._current()
    model = fit.model
    best = opt._incumbent(fit)
    assert isinstance(best, JointIncumbent)
    assert best.U.shape == (NOISY_POINTS, 3) and best.eps.shape == (NOISY_SAMPLES, NOISY_POINTS)
    xi = 0.0
    U = np.random.default_rng(4).uniform(size=(12, 3))
    got = opt._vector_criterion(model, best, xi)(U)

    # The reference: joint posterior by numpy (in the costs' units, standardised here).
    lower, scale = model.lower_, model.scale_
    B = lower + best.U * scale
    m_B, cov_B = model.predict_joint(B)
    m_B = (m_B - model.y_mean_) / model.y_std_
    # The base samples' minima: f_B = m_B + L eps, with the incumbent's factor of the same
    # posterior covariance (checked against numpy's covariance first).
    L = best.L
    np.testing.assert_allclose(L @ L.T, cov_B / model.y_std_**2, rtol=1e-8, atol=1e-10)
    f_B = m_B[None, :] + best.eps @ L.T
    np.testing.assert_allclose(f_B.min(axis=1), best.best, rtol=1e-9, atol=1e-10)
    expected = []
    for u in U:
        x = lower + u * scale
        m, cov = model.predict_joint(np.vstack([x, B]))
        m = (m - model.y_mean_) / model.y_std_
        cov = cov / model.y_std_**2
        c_xB, C_BB = cov[0, 1:], cov[1:, 1:]
        w = np.linalg.solve(L @ L.T, c_xB)  # Sigma_BB^-1 cov(f_B, f(x))
        cond_var = max(cov[0, 0] - c_xB @ w, 0.0)
        cond_mean = m[0] + (f_B - m_B[None, :]) @ w
        s = np.sqrt(cond_var)
        z = (best.best - cond_mean) / s
        ei = (best.best - cond_mean) * norm.cdf(z) + s * norm.pdf(z)
        expected.append(-np.log(np.mean(ei)))
        assert np.allclose(C_BB, L @ L.T, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(got, expected, rtol=1e-7, atol=1e-9)


def test_a_point_on_the_incumbent_gains_less_than_the_independent_criterion_says():
    # At the best evaluated point f(x) is one of the baseline values: jointly, improving on the
    # minimum of the samples there is unlikely; taken independently ("noisy") it is not.
    opt = _told()
    fit = opt._current()
    joint = opt._incumbent(fit)
    u = joint.U[:1]
    opt.incumbent = "noisy"
    independent = opt._incumbent(fit)
    opt.incumbent = "nei"
    value_joint = opt._vector_criterion(fit.model, joint, 0.0)(u)[0]
    value_independent = opt._vector_criterion(fit.model, independent, 0.0)(u)[0]
    assert value_joint > value_independent  # a larger -log EI: less improvement expected


def test_asks_depend_on_the_seed_and_the_tells_alone_and_batches_work():
    a, b = _told(), _told()
    x1, x2 = a.ask(), b.ask()
    assert np.array_equal(x1, x2)
    assert np.array_equal(a.ask(), x1)  # asking again changes nothing
    batch = a.ask(n_points=2)
    assert batch.shape == (2, 3) and np.all((batch >= 0.0) & (batch <= 1.0))
    assert not np.array_equal(batch[0], batch[1])


def test_minimize_with_the_joint_incumbent_improves_on_its_design():
    rng = np.random.default_rng(1)
    res = minimize(lambda x: _noisy(x, rng), BOX, n_calls=20, n_init=6, random_state=2,
                   incumbent="nei")  # fmt: skip
    truth = [float(np.sum((x - 0.3) ** 2) + np.sin(5.0 * x[0])) for x in res.x_iters]
    assert min(truth[6:]) < min(truth[:6])


def test_without_the_compiled_path_nei_is_the_independent_noisy_incumbent():
    from activepolicy.optimize.gp import GaussianProcess

    rng = np.random.default_rng(0)
    X = rng.uniform(size=(12, 3))
    y = [_noisy(x, rng) for x in X]
    opt = BayesianOptimizer(BOX, n_init=5, random_state=0, incumbent="nei",
                            gp=GaussianProcess(backend="numpy"))  # fmt: skip
    opt.tell(X.tolist(), y)
    best = opt._incumbent(opt._current())
    assert not isinstance(best, JointIncumbent) and np.shape(best) == (NOISY_SAMPLES,)
