"""Tests of the hand-written Gaussian process (qsatnet.search.gp).

References: Rasmussen and Williams, Gaussian Processes for Machine Learning (2006), eq. (4.17)
for the Matern-5/2 form and eq. (5.9) for the likelihood gradient, checked here against finite
differences; the incremental update is checked against a full factorisation.
"""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from qsatnet.search.gp import (
    GPPosterior,
    default_theta,
    fit_hyperparameters,
    matern52,
    neg_log_marginal_likelihood,
    theta_bounds,
)


def _data(n=25, dim=3, seed=0):
    rng = np.random.default_rng(seed)
    x = rng.random((n, dim))
    y = np.sin(6 * x[:, 0]) + np.cos(4 * x[:, 1]) + 0.1 * x[:, -1]
    return x, (y - y.mean()) / y.std()


def _theta(dim, lengthscale=0.4, signal_var=1.3, noise_var=1e-4):
    return np.concatenate([np.full(dim, np.log(lengthscale)), np.log([signal_var, noise_var])])


def test_matern52_closed_form():
    # k(r) = s2 (1 + sqrt5 r + 5 r^2 / 3) exp(-sqrt5 r); at r = 1: 4.902735 * 0.1068779 = 0.5239941.
    x1 = np.array([[0.0, 0.0]])
    x2 = np.array([[0.3, 0.0], [0.0, 0.0]])
    k = matern52(x1, x2, lengthscales=np.array([0.3, 7.0]), signal_var=2.0)
    assert_allclose(k, [[2.0 * 0.5239941, 2.0]], rtol=1e-6)


def test_kernel_is_symmetric_positive_definite():
    x, _ = _data(40, 4)
    k = matern52(x, x, np.array([0.2, 0.5, 1.0, 3.0]), 1.0)
    assert_allclose(k, k.T, atol=1e-15)
    assert np.linalg.eigvalsh(k).min() > -1e-10


def test_posterior_interpolates_at_tiny_noise():
    x, y = _data()
    theta = _theta(3, noise_var=1e-10)
    post = GPPosterior(x, y, theta)
    mean, var = post.predict(x)
    assert_allclose(mean, y, atol=1e-5)
    # Latent variance at a training point is about the noise variance, far below the prior 1.3.
    assert np.all(var < 1e-6)


def test_posterior_reverts_to_prior_far_away():
    x, y = _data()
    post = GPPosterior(x, y, _theta(3))
    mean, var = post.predict(x[:3] + 50.0)
    assert_allclose(mean, 0.0, atol=1e-12)
    assert_allclose(var, 1.3, rtol=1e-12)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_log_marginal_likelihood_gradient_matches_finite_differences(seed):
    x, y = _data(30, 3, seed)
    rng = np.random.default_rng(seed)
    box = theta_bounds(3)
    theta = rng.uniform(box[:, 0] + 1.0, box[:, 1] - 1.0)
    value, grad = neg_log_marginal_likelihood(theta, x, y)
    h = 1e-6
    fd = np.array(
        [
            (
                neg_log_marginal_likelihood(theta + h * e, x, y)[0]
                - neg_log_marginal_likelihood(theta - h * e, x, y)[0]
            )
            / (2 * h)
            for e in np.eye(theta.size)
        ]
    )
    assert np.isfinite(value)
    assert_allclose(grad, fd, rtol=1e-5, atol=1e-5 * max(1.0, abs(value)))


def test_log_marginal_likelihood_matches_dense_formula():
    x, y = _data(12, 2)
    theta = _theta(2, 0.3, 0.8, 1e-3)
    k = matern52(x, x, np.full(2, 0.3), 0.8) + 1e-3 * np.eye(12)
    sign, logdet = np.linalg.slogdet(k)
    dense = 0.5 * y @ np.linalg.solve(k, y) + 0.5 * logdet + 6 * np.log(2 * np.pi)
    assert sign > 0
    assert_allclose(neg_log_marginal_likelihood(theta, x, y)[0], dense, rtol=1e-10)


def test_incremental_update_equals_full_factorisation():
    x, y = _data(40, 3)
    theta = _theta(3)
    full = GPPosterior(x, y, theta)
    grown = GPPosterior(x[:25], y[:25], theta).append(x[25:32], y[25:32]).append(x[32:], y[32:])
    assert_allclose(grown.chol, full.chol, atol=1e-10)
    assert_allclose(grown.alpha, full.alpha, rtol=1e-8, atol=1e-8)
    xq = np.random.default_rng(5).random((50, 3))
    for a, b in zip(grown.predict(xq), full.predict(xq), strict=True):
        assert_allclose(a, b, atol=1e-10)


def test_believer_point_leaves_mean_unchanged():
    # Conditioning on the posterior's own mean changes the variance, not the mean: this is what
    # lets infeasible and pending points enter the BO model without bending it.
    x, y = _data()
    post = GPPosterior(x, y, _theta(3))
    xb = np.array([[0.5, 0.5, 0.5]])
    believed = post.append(xb, post.predict(xb)[0])
    xq = np.random.default_rng(1).random((30, 3))
    assert_allclose(believed.predict(xq)[0], post.predict(xq)[0], atol=1e-10)
    assert believed.predict(xb)[1][0] < 1e-3 * post.predict(xb)[1][0] + 1e-4


def test_predict_with_grad_matches_predict_and_finite_differences():
    x, y = _data()
    post = GPPosterior(x, y, _theta(3, noise_var=1e-3))
    xq = np.array([0.31, 0.72, 0.05])
    mean, var, dmean, dvar = post.predict_with_grad(xq)
    m_ref, v_ref = post.predict(xq[None, :])
    assert_allclose([mean, var], [m_ref[0], v_ref[0]], rtol=1e-10)
    h = 1e-6
    fd_mean = [
        (post.predict((xq + h * e)[None])[0] - post.predict((xq - h * e)[None])[0]) / (2 * h)
        for e in np.eye(3)
    ]
    fd_var = [
        (post.predict((xq + h * e)[None])[1] - post.predict((xq - h * e)[None])[1]) / (2 * h)
        for e in np.eye(3)
    ]
    assert_allclose(dmean, np.ravel(fd_mean), rtol=1e-5, atol=1e-7)
    assert_allclose(dvar, np.ravel(fd_var), rtol=1e-5, atol=1e-7)


def test_fit_finds_an_irrelevant_dimension_and_is_seeded():
    rng = np.random.default_rng(3)
    x = rng.random((60, 2))
    y = np.sin(8 * x[:, 0])  # x[:, 1] is irrelevant
    y = (y - y.mean()) / y.std()
    theta = fit_hyperparameters(x, y, np.random.default_rng(0))
    lengthscales = np.exp(theta[:2])
    assert lengthscales[1] > 5 * lengthscales[0]
    again = fit_hyperparameters(x, y, np.random.default_rng(0))
    assert np.array_equal(theta, again)
    # The fit improves on the neutral start.
    assert (
        neg_log_marginal_likelihood(theta, x, y)[0]
        < neg_log_marginal_likelihood(default_theta(2), x, y)[0]
    )


def test_blas_is_single_threaded_only_inside_the_gp_scope():
    from threadpoolctl import threadpool_info, threadpool_limits

    from qsatnet.search.gp import single_blas_thread

    def blas_threads():
        return {i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"}

    with threadpool_limits(limits=2, user_api="blas"):
        outside = blas_threads()
        with single_blas_thread():
            assert blas_threads() == {1}
        assert blas_threads() == outside


def test_threads_take_the_gp_scope_one_at_a_time_each_with_one_blas_thread():
    # A study drives optimisers in threads: each fit must see one BLAS thread whatever the
    # others do (else the same seed would not give the same run).
    import threading

    from threadpoolctl import threadpool_info

    from qsatnet.search.gp import single_blas_thread

    def blas_threads():
        return {i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"}

    inside, seen, overlap = [0], [], []
    lock = threading.Lock()

    def fit():
        for _ in range(20):
            with single_blas_thread():
                with lock:
                    inside[0] += 1
                    overlap.append(inside[0])
                seen.append(blas_threads())
                with lock:
                    inside[0] -= 1

    outside = blas_threads()
    workers = [threading.Thread(target=fit) for _ in range(3)]
    for w in workers:
        w.start()
    for w in workers:
        w.join(30)
    assert len(seen) == 60 and all(s == {1} for s in seen)
    assert max(overlap) == 1  # never two threads in the scope at once
    assert blas_threads() == outside


def test_import_qsatnet_leaves_the_blas_environment_alone():
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if not k.endswith("_NUM_THREADS")}
    code = "import os, qsatnet; print(os.environ.get('OPENBLAS_NUM_THREADS'))"
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    )
    assert out.stdout.strip() == "None", out.stderr
