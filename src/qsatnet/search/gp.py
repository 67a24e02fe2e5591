"""A small Gaussian process for Bayesian optimisation: Matern-5/2 ARD kernel, exact inference.

Inputs are expected in the unit cube and targets standardised (zero mean, unit variance): the
hyperparameter bounds below are chosen for that scaling, and the prior mean is zero.

Hyperparameters travel as one vector ``theta`` of natural logarithms, shape ``(dim + 2,)``:
``theta[:dim]`` are the lengthscales, ``theta[dim]`` the signal variance and ``theta[dim + 1]``
the noise variance. Working in logs keeps them positive and makes L-BFGS-B steps scale-free.

Tied lengthscales: an input column may share the lengthscale of another (``tie[c]`` is the
lengthscale of column c). An angle enters as two columns, cos(2 pi u) / (2 pi) and
sin(2 pi u) / (2 pi), with one lengthscale: their Euclidean distance is the chord
sin(pi |u - u'|) / pi, which wraps, and a Matern kernel of a Euclidean embedding stays positive
definite (a Matern kernel of the wrapped difference itself need not be).

References:
    C. E. Rasmussen and C. K. I. Williams, *Gaussian Processes for Machine Learning*, MIT Press,
    2006: eq. (4.17) for the Matern class, eq. (5.8)-(5.9) for the log marginal likelihood and its
    gradient, algorithm 2.1 for prediction through the Cholesky factor.
"""

from __future__ import annotations

import contextlib
import threading

import numpy as np
from scipy.linalg import cho_solve, cholesky, lapack, solve_triangular
from scipy.optimize import minimize
from threadpoolctl import threadpool_limits

SQRT5 = np.sqrt(5.0)


@contextlib.contextmanager
def single_blas_thread():
    """Context manager: BLAS on one thread while the GP is fitted or asked.

    The GP's matrices are small (at most a few thousand rows), so BLAS threads only contend with
    the simulator's threads and worker processes: a 30-step BO run was 20x slower with two BLAS
    threads on a busy 2-core machine. Scoped here rather than set for the whole process, so the
    rest of a program keeps its own BLAS settings.

    A study drives several optimisers in threads at once, and a BLAS thread limit set by one
    thread and lifted by another does not reliably hold for both (measured with OpenBLAS: the
    limit was lost under the other thread's fit, whose sums then depend on the timing, and the
    same seed gave another run). So one thread at a time holds the scope: it sets the limit,
    fits or asks, and lifts the limit itself. The GP's work is milliseconds against a
    simulation's hundreds, so the wait costs nothing measurable.
    """
    with _gp_lock, threadpool_limits(limits=1, user_api="blas"):
        yield


# Held by the thread inside :func:`single_blas_thread` (reentrant: an ask may fit).
_gp_lock = threading.RLock()

LOG_2PI = np.log(2.0 * np.pi)

# Bounds for unit-cube inputs and standardised targets. Lengthscales above ~10 make a dimension
# irrelevant, so a larger bound only slows the optimiser; the noise floor keeps the Cholesky
# factor well conditioned even for a deterministic objective (1e-6 of the target variance).
LOG_LENGTHSCALE_BOUNDS = (np.log(1e-2), np.log(2.0))
LOG_SIGNAL_VAR_BOUNDS = (np.log(5e-2), np.log(20.0))
LOG_NOISE_VAR_BOUNDS = (np.log(1e-6), np.log(0.5))


def theta_bounds(dim: int) -> np.ndarray:
    """Box for the log-hyperparameters.

    Args:
        dim: number of input dimensions.

    Returns:
        ``(dim + 2, 2)`` array of ``[low, high]`` per log-hyperparameter.
    """
    return np.array([LOG_LENGTHSCALE_BOUNDS] * dim + [LOG_SIGNAL_VAR_BOUNDS, LOG_NOISE_VAR_BOUNDS])


def default_theta(dim: int) -> np.ndarray:
    """A neutral starting point: lengthscale 0.3 of the box, unit signal, small noise.

    Args:
        dim: number of input dimensions.

    Returns:
        ``(dim + 2,)`` log-hyperparameters.
    """
    return np.concatenate([np.full(dim, np.log(0.3)), [0.0, np.log(1e-4)]])


def _scaled_sqdist(x1: np.ndarray, x2: np.ndarray, lengthscales: np.ndarray) -> np.ndarray:
    z1 = x1 / lengthscales
    z2 = x2 / lengthscales
    sq = np.sum(z1**2, axis=1)[:, None] + np.sum(z2**2, axis=1)[None, :] - 2.0 * (z1 @ z2.T)
    # The expansion can go a few ulps negative for coincident points.
    return np.maximum(sq, 0.0)


def matern52(
    x1: np.ndarray, x2: np.ndarray, lengthscales: np.ndarray, signal_var: float
) -> np.ndarray:
    """Matern nu = 5/2 covariance with one lengthscale per dimension (ARD).

    k(r) = s2 (1 + sqrt5 r + 5 r^2 / 3) exp(-sqrt5 r), r^2 = sum_d ((x1_d - x2_d) / l_d)^2.

    Args:
        x1: ``(n1, dim)`` inputs.
        x2: ``(n2, dim)`` inputs.
        lengthscales: ``(dim,)`` positive lengthscales.
        signal_var: prior variance s2 (k(0) = s2).

    Returns:
        ``(n1, n2)`` covariance matrix.
    """
    r = np.sqrt(_scaled_sqdist(x1, x2, lengthscales))
    return signal_var * (1.0 + SQRT5 * r + (5.0 / 3.0) * r**2) * np.exp(-SQRT5 * r)


def _unpack(theta: np.ndarray, tie: np.ndarray | None = None) -> tuple[np.ndarray, float, float]:
    dim = theta.shape[0] - 2
    lengthscales = np.exp(theta[:dim])
    if tie is not None:
        lengthscales = lengthscales[tie]
    return lengthscales, float(np.exp(theta[dim])), float(np.exp(theta[dim + 1]))


def neg_log_marginal_likelihood(
    theta: np.ndarray, x: np.ndarray, y: np.ndarray, tie: np.ndarray | None = None
) -> tuple[float, np.ndarray]:
    """Negative log marginal likelihood of a zero-mean GP and its gradient.

    Args:
        theta: ``(dim + 2,)`` log-hyperparameters (see module docstring).
        x: ``(n, cols)`` training inputs (``cols = dim`` without ``tie``).
        y: ``(n,)`` training targets (standardised).
        tie: ``(cols,)`` the lengthscale of each input column, or None (one each).

    Returns:
        ``(value, grad)``: the scalar -log p(y | x, theta) and its ``(dim + 2,)`` gradient with
        respect to ``theta``. A matrix that fails to factorise gives ``(inf, zeros)`` so that
        L-BFGS-B backs off instead of crashing.
    """
    n = x.shape[0]
    dim = theta.shape[0] - 2
    lengthscales, signal_var, noise_var = _unpack(theta, tie)
    r = np.sqrt(_scaled_sqdist(x, x, lengthscales))
    e = np.exp(-SQRT5 * r)
    k_signal = signal_var * (1.0 + SQRT5 * r + (5.0 / 3.0) * r**2) * e
    kmat = k_signal.copy()
    kmat[np.diag_indices_from(kmat)] += noise_var
    try:
        chol = cholesky(kmat, lower=True, check_finite=False)
    except np.linalg.LinAlgError:
        return np.inf, np.zeros_like(theta)
    alpha = cho_solve((chol, True), y, check_finite=False)
    value = 0.5 * y @ alpha + np.sum(np.log(np.diag(chol))) + 0.5 * n * LOG_2PI

    # dpotri inverts from the factor about 5x faster than cho_solve against the identity; it
    # fills the lower triangle only.
    kinv, info = lapack.dpotri(chol, lower=1)
    if info != 0:
        return np.inf, np.zeros_like(theta)
    kinv = np.tril(kinv) + np.tril(kinv, -1).T
    w = np.outer(alpha, alpha)
    w -= kinv  # d(log p)/dtheta = 0.5 tr(w dK/dtheta)
    grad = np.empty_like(theta)
    # dK/d(log l_d) = a * (x_id - x_jd)^2 / l_d^2 with a = 5 s2 (1 + sqrt5 r) exp(-sqrt5 r) / 3;
    # sum_ij b_ij (x_id - x_jd)^2 = 2 sum_i x_id^2 (sum_j b_ij) - 2 x_d^T b x_d for symmetric b,
    # which turns dim Hadamard products into one matrix product.
    b = SQRT5 * r
    b += 1.0
    b *= e
    b *= (5.0 / 3.0) * signal_var
    b *= w
    bx = b @ x
    quad = 2.0 * (b.sum(axis=1) @ x**2) - 2.0 * np.sum(x * bx, axis=0)
    per_column = -0.5 * quad / lengthscales**2
    grad[:dim] = per_column if tie is None else np.bincount(tie, per_column, minlength=dim)
    grad[dim] = -0.5 * np.sum(w * k_signal)
    grad[dim + 1] = -0.5 * noise_var * np.trace(w)
    return float(value), grad


def fit_hyperparameters(
    x: np.ndarray,
    y: np.ndarray,
    rng: np.random.Generator,
    theta0: np.ndarray | None = None,
    n_restarts: int = 2,
    maxiter: int = 100,
    tie: np.ndarray | None = None,
) -> np.ndarray:
    """Maximum-likelihood hyperparameters by L-BFGS-B from a warm start plus random restarts.

    Args:
        x: ``(n, dim)`` training inputs in the unit cube.
        y: ``(n,)`` standardised targets.
        rng: source of the restart points (the only randomness).
        theta0: ``(dim + 2,)`` warm start, e.g. the previous fit; defaults to
            :func:`default_theta`.
        n_restarts: extra starts drawn uniformly in the log-box (lengthscales restricted to
            [0.05, 2], where likelihood optima of well-sampled functions lie).
        maxiter: L-BFGS-B iteration cap per start.
        tie: ``(cols,)`` the lengthscale of each input column, or None (one each).

    Returns:
        ``(dim + 2,)`` the best log-hyperparameters found.
    """
    dim = x.shape[1] if tie is None else int(tie.max()) + 1
    box = theta_bounds(dim)
    starts = [np.clip(default_theta(dim) if theta0 is None else theta0, box[:, 0], box[:, 1])]
    for _ in range(n_restarts):
        start = rng.uniform(box[:, 0], box[:, 1])
        start[:dim] = rng.uniform(np.log(0.05), np.log(2.0), size=dim)
        starts.append(start)
    best_theta, best_value = starts[0], np.inf
    for start in starts:
        result = minimize(
            neg_log_marginal_likelihood,
            start,
            args=(x, y) if tie is None else (x, y, tie),
            jac=True,
            method="L-BFGS-B",
            bounds=box,
            options={"maxiter": maxiter},
        )
        if np.isfinite(result.fun) and result.fun < best_value:
            best_theta, best_value = result.x, float(result.fun)
    return np.asarray(best_theta, dtype=float)


class GPPosterior:
    """Exact GP posterior for fixed hyperparameters, held through its Cholesky factor.

    Args:
        x: ``(n, dim)`` training inputs.
        y: ``(n,)`` training targets.
        theta: ``(dim + 2,)`` log-hyperparameters.
        chol: optional ``(n, n)`` lower Cholesky factor of K + noise I, if already known.
        tie: ``(cols,)`` the lengthscale of each input column, or None (one each).
    """

    def __init__(
        self, x: np.ndarray, y: np.ndarray, theta: np.ndarray, chol: np.ndarray | None = None,
        tie: np.ndarray | None = None,
    ) -> None:
        self.x = np.asarray(x, dtype=float)
        self.y = np.asarray(y, dtype=float)
        self.theta = np.asarray(theta, dtype=float)
        self.tie = tie
        self.lengthscales, self.signal_var, self.noise_var = _unpack(self.theta, tie)
        if chol is None:
            kmat = matern52(self.x, self.x, self.lengthscales, self.signal_var)
            kmat[np.diag_indices_from(kmat)] += self.noise_var
            chol = cholesky(kmat, lower=True, check_finite=False)
        # LAPACK works on column-major arrays: a row-major factor would be copied (8 MB at
        # n = 1000) by every solve against it, the acquisition polish's cost. Same values.
        self.chol = np.asfortranarray(chol)
        self.alpha = cho_solve((chol, True), self.y, check_finite=False)

    def append(self, x_new: np.ndarray, y_new: np.ndarray) -> GPPosterior:
        """Condition on more observations by a block update of the Cholesky factor.

        Costs O(n^2 m) for m new points instead of O((n + m)^3) for refactorising.

        Args:
            x_new: ``(m, dim)`` new inputs.
            y_new: ``(m,)`` new targets.

        Returns:
            A new posterior over the n + m points, same hyperparameters; ``self`` is unchanged.
        """
        x_new = np.atleast_2d(np.asarray(x_new, dtype=float))
        y_new = np.atleast_1d(np.asarray(y_new, dtype=float))
        n, m = self.x.shape[0], x_new.shape[0]
        k_cross = matern52(self.x, x_new, self.lengthscales, self.signal_var)
        l21t = solve_triangular(self.chol, k_cross, lower=True, check_finite=False)
        schur = matern52(x_new, x_new, self.lengthscales, self.signal_var) - l21t.T @ l21t
        schur[np.diag_indices_from(schur)] += self.noise_var
        chol = np.zeros((n + m, n + m), order="F")
        chol[:n, :n] = self.chol
        chol[n:, :n] = l21t.T
        chol[n:, n:] = cholesky(schur, lower=True, check_finite=False)
        return GPPosterior(
            np.vstack([self.x, x_new]), np.concatenate([self.y, y_new]), self.theta, chol,
            self.tie,
        )

    def predict(self, xs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Posterior mean and latent (noise-free) variance.

        Args:
            xs: ``(m, dim)`` query inputs.

        Returns:
            ``(mean, var)``, each ``(m,)``; ``var`` is clipped at 0 against round-off.
        """
        k_star = matern52(xs, self.x, self.lengthscales, self.signal_var)
        mean = k_star @ self.alpha
        v = solve_triangular(self.chol, k_star.T, lower=True, check_finite=False)
        var = np.maximum(self.signal_var - np.sum(v**2, axis=0), 0.0)
        return mean, var

    def predict_with_grad(self, x: np.ndarray) -> tuple[float, float, np.ndarray, np.ndarray]:
        """Posterior mean and latent variance at one point, with their input gradients.

        Args:
            x: ``(dim,)`` query input.

        Returns:
            ``(mean, var, dmean_dx, dvar_dx)``; the gradients have shape ``(dim,)``.
        """
        diff = x[None, :] - self.x  # (n, dim)
        r = np.sqrt(np.sum((diff / self.lengthscales) ** 2, axis=1))
        e = np.exp(-SQRT5 * r)
        k = self.signal_var * (1.0 + SQRT5 * r + (5.0 / 3.0) * r**2) * e
        # dk/dx_d = -(5/3) s2 (1 + sqrt5 r) exp(-sqrt5 r) (x_d - x'_d) / l_d^2: smooth at r = 0.
        dk = (-(5.0 / 3.0) * self.signal_var * (1.0 + SQRT5 * r) * e)[:, None] * (
            diff / self.lengthscales**2
        )
        mean = float(k @ self.alpha)
        kinv_k = cho_solve((self.chol, True), k, check_finite=False)
        var = float(self.signal_var - k @ kinv_k)
        return mean, max(var, 0.0), dk.T @ self.alpha, -2.0 * (dk.T @ kinv_k)
