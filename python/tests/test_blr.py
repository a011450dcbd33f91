"""The BLR posterior (8)-(11), update, re-weighting (14)-(15), predictive and evidence against
independent numpy computations written out from the paper's formulas."""

import math

import numpy as np
import pytest

import fastslow


def data(n=40, d=3, seed=1):
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(n, d))
    w_true = rng.normal(size=d)
    y = x @ w_true + 0.3 * rng.normal(size=n)
    weights = rng.uniform(0.0, 1.0, size=n)
    return x, y, weights


def prior(d=3):
    w0 = np.linspace(-1.0, 1.0, d)
    a = np.random.default_rng(7).normal(size=(d, d))
    v0 = a @ a.T + d * np.eye(d)
    return w0, v0, 3.0, 2.0


def posterior_numpy(x, y, weights, w0, v0, a0, b0):
    """Eqs. (8)-(11) written out."""
    L = np.diag(weights)
    lam0 = np.linalg.inv(v0)
    xtlx = x.T @ L @ x
    xtly = x.T @ L @ y
    ytly = y @ L @ y
    lam_n = lam0 + xtlx
    w_n = np.linalg.solve(lam_n, lam0 @ w0 + xtly)
    a_n = a0 + np.trace(L) / 2.0
    b_n = b0 + 0.5 * (w0 @ lam0 @ w0 + ytly - w_n @ lam_n @ w_n)
    return w_n, np.linalg.inv(lam_n), lam_n, a_n, b_n


def test_posterior_matches_numpy():
    x, y, weights = data()
    w0, v0, a0, b0 = prior()
    post = fastslow.fit(x, y, weights=weights, prior={"w0": w0, "V0": v0, "a0": a0, "b0": b0})
    w_n, v_n, lam_n, a_n, b_n = posterior_numpy(x, y, weights, w0, v0, a0, b0)
    np.testing.assert_allclose(post["w"], w_n, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(post["V"], v_n, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(post["precision"], lam_n, rtol=1e-10, atol=1e-12)
    assert post["a"] == pytest.approx(a_n, rel=1e-12)
    assert post["b"] == pytest.approx(b_n, rel=1e-10)
    assert post["noise_var"] == pytest.approx(b_n / a_n, rel=1e-10)
    np.testing.assert_allclose(post["weight_cov"], v_n * b_n / a_n, rtol=1e-10, atol=1e-12)
    assert post["dof"] == pytest.approx(2 * a_n)
    # The same through a Nig object.
    nig = fastslow.Nig(w0, v0, a0, b0).posterior(x, y, weights)
    np.testing.assert_allclose(nig.mean, w_n, rtol=1e-10)


def test_noninformative_prior_is_weighted_least_squares():
    x, y, weights = data(n=60, d=2, seed=3)
    post = fastslow.fit(x, y, weights=weights)
    L = np.diag(weights)
    w_ls = np.linalg.solve(x.T @ L @ x, x.T @ L @ y)
    rss = (y - x @ w_ls) @ L @ (y - x @ w_ls)
    np.testing.assert_allclose(post["w"], w_ls, rtol=1e-10)
    assert post["a"] == pytest.approx(weights.sum() / 2)
    assert post["b"] == pytest.approx(rss / 2, rel=1e-9)


def test_one_dimensional_regressors_accept_a_vector():
    x = np.linspace(0.1, 2.0, 20)
    y = 3.0 * x
    post = fastslow.fit(x, y, prior={"w0": [0.0], "V0": [[10.0]], "a0": 1.0, "b0": 1.0})
    assert post["w"].shape == (1,)
    # Shrunk towards 0 by the prior precision 1/10: w = Σxy / (Σx² + 1/10).
    assert post["w"][0] == pytest.approx((x @ y) / (x @ x + 0.1), rel=1e-12)


def test_recursive_update_equals_batch_posterior():
    x, y, weights = data(n=25, d=2, seed=5)
    w0, v0, a0, b0 = prior(2)
    nig = fastslow.Nig(w0, v0, a0, b0)
    for xi, yi, li in zip(x, y, weights):
        nig.update(xi, yi, li)
    w_n, v_n, _, a_n, b_n = posterior_numpy(x, y, weights, w0, v0, a0, b0)
    np.testing.assert_allclose(nig.mean, w_n, rtol=1e-9)
    np.testing.assert_allclose(nig.V, v_n, rtol=1e-9, atol=1e-12)
    assert nig.a == pytest.approx(a_n)
    assert nig.b == pytest.approx(b_n, rel=1e-9)


def test_reweight_and_adapt():
    w0, v0, a0, b0 = prior(2)
    nig = fastslow.Nig(w0, v0, a0, b0)
    n0 = 100.0
    c = n0 / (n0 + 1.0)
    before = nig.copy()
    nig.reweight(n0)
    np.testing.assert_allclose(nig.V, before.V / c, rtol=1e-12)
    assert nig.a == pytest.approx(before.a * c)
    assert nig.b == pytest.approx(before.b * c)
    np.testing.assert_allclose(nig.mean, before.mean)
    # adapt = update with weight 1, then reweight.
    x, yv = np.array([0.7, -0.3]), 1.1
    two = before.copy()
    two.update(x, yv, 1.0)
    two.reweight(n0)
    one = before.copy()
    one.adapt(x, yv, n0)
    np.testing.assert_allclose(one.mean, two.mean, rtol=1e-12)
    np.testing.assert_allclose(one.V, two.V, rtol=1e-12)
    assert one.b == pytest.approx(two.b, rel=1e-12)


def test_from_strength_and_predictive():
    m = np.array([[2.0, 1.9], [1.9, 2.0]])
    nig = fastslow.Nig.from_strength([1.0, -2.0], 0.1, 100.0, m)
    assert nig.a == pytest.approx(50.0)
    assert nig.noise_var == pytest.approx(0.1)
    np.testing.assert_allclose(nig.precision, 100.0 * m, rtol=1e-12)
    xs = np.array([[1.0, 0.5], [2.0, 1.5]])
    p = nig.predict(xs)
    np.testing.assert_allclose(p["mean"], xs @ nig.mean)
    quad = np.einsum("ij,jk,ik->i", xs, nig.V, xs)
    np.testing.assert_allclose(p["scale2"], nig.noise_var * (1.0 + quad), rtol=1e-12)
    assert p["dof"] == pytest.approx(100.0)


def test_log_marginal_likelihood_matches_formula():
    x, y, weights = data(n=30, d=2, seed=9)
    w0, v0, a0, b0 = prior(2)
    nig = fastslow.Nig(w0, v0, a0, b0)
    lml = nig.log_marginal_likelihood(x, y, weights)
    _, v_n, _, a_n, b_n = posterior_numpy(x, y, weights, w0, v0, a0, b0)
    expected = (
        math.lgamma(a_n) - math.lgamma(a0) + a0 * math.log(b0) - a_n * math.log(b_n)
        + 0.5 * (np.linalg.slogdet(v_n)[1] - np.linalg.slogdet(v0)[1])
        - weights.sum() / 2 * math.log(2 * math.pi)
    )
    assert lml == pytest.approx(expected, rel=1e-9)
