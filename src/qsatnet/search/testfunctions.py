"""Standard test functions with known optima, posed as maximisation of the negated function.

Each function object has ``dim``, ``bounds`` ``(dim, 2)``, ``optimum_value`` (the maximum of the
returned score, i.e. minus the textbook minimum), ``optimizers`` ``(k, dim)`` (the known argmin
points) and ``__call__(x)`` mapping ``(n, dim)`` points to ``(n,)`` scores.

References:
    S. Surjanovic and D. Bingham, Virtual Library of Simulation Experiments: test functions and
    datasets (Simon Fraser University), for the definitions, domains and optima below.
    L. C. W. Dixon and G. P. Szego (eds.), *Towards Global Optimisation 2*, North-Holland, 1978,
    where Branin and Hartmann-6 were set as benchmarks.
"""

from __future__ import annotations

import numpy as np


class TestFunction:
    """Base class: validates the input shape and negates the textbook (minimised) form."""

    __test__ = False  # not a pytest test class despite the name

    name: str = ""
    dim: int = 0
    bounds: np.ndarray
    optimizers: np.ndarray
    minimum: float = 0.0

    @property
    def optimum_value(self) -> float:
        """Maximum of the score, ``-minimum``."""
        return -self.minimum

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """Score to maximise.

        Args:
            x: ``(n, dim)`` points (a single ``(dim,)`` point is accepted).

        Returns:
            ``(n,)`` scores, ``-f(x)``.
        """
        x = np.atleast_2d(np.asarray(x, dtype=float))
        if x.shape[1] != self.dim:
            raise ValueError(f"{self.name} takes points of dimension {self.dim}, got {x.shape}")
        return -self._f(x)

    def _f(self, x: np.ndarray) -> np.ndarray:
        raise NotImplementedError


class Branin(TestFunction):
    """Branin-Hoo on [-5, 10] x [0, 15]: minimum 0.397887 at (-pi, 12.275), (pi, 2.275),
    (9.42478, 2.475)."""

    name = "branin"
    dim = 2

    def __init__(self) -> None:
        self.bounds = np.array([[-5.0, 10.0], [0.0, 15.0]])
        self.optimizers = np.array([[-np.pi, 12.275], [np.pi, 2.275], [3 * np.pi, 2.475]])
        self.minimum = 0.397887

    def _f(self, x: np.ndarray) -> np.ndarray:
        x1, x2 = x[:, 0], x[:, 1]
        b = 5.1 / (4 * np.pi**2)
        c = 5 / np.pi
        t = 1 / (8 * np.pi)
        return (x2 - b * x1**2 + c * x1 - 6) ** 2 + 10 * (1 - t) * np.cos(x1) + 10


class Hartmann6(TestFunction):
    """Hartmann-6 on [0, 1]^6: minimum -3.32237 at
    (0.20169, 0.150011, 0.476874, 0.275332, 0.311652, 0.6573)."""

    name = "hartmann6"
    dim = 6

    def __init__(self) -> None:
        self.bounds = np.tile([0.0, 1.0], (6, 1))
        self.optimizers = np.array([[0.20169, 0.150011, 0.476874, 0.275332, 0.311652, 0.6573]])
        self.minimum = -3.32237
        self._alpha = np.array([1.0, 1.2, 3.0, 3.2])
        self._a = np.array(
            [
                [10, 3, 17, 3.5, 1.7, 8],
                [0.05, 10, 17, 0.1, 8, 14],
                [3, 3.5, 1.7, 10, 17, 8],
                [17, 8, 0.05, 10, 0.1, 14],
            ]
        )
        self._p = 1e-4 * np.array(
            [
                [1312, 1696, 5569, 124, 8283, 5886],
                [2329, 4135, 8307, 3736, 1004, 9991],
                [2348, 1451, 3522, 2883, 3047, 6650],
                [4047, 8828, 8732, 5743, 1091, 381],
            ]
        )

    def _f(self, x: np.ndarray) -> np.ndarray:
        inner = np.sum(self._a[None, :, :] * (x[:, None, :] - self._p[None, :, :]) ** 2, axis=2)
        return -np.exp(-inner) @ self._alpha


class Rosenbrock(TestFunction):
    """Rosenbrock valley on [-2, 2]^dim: minimum 0 at (1, ..., 1).

    Args:
        dim: number of dimensions (>= 2).
    """

    name = "rosenbrock"

    def __init__(self, dim: int = 4) -> None:
        self.dim = dim
        self.bounds = np.tile([-2.0, 2.0], (dim, 1))
        self.optimizers = np.ones((1, dim))
        self.minimum = 0.0

    def _f(self, x: np.ndarray) -> np.ndarray:
        return np.sum(100 * (x[:, 1:] - x[:, :-1] ** 2) ** 2 + (1 - x[:, :-1]) ** 2, axis=1)


class Ackley(TestFunction):
    """Ackley on [-32.768, 32.768]^dim (a = 20, b = 0.2, c = 2 pi): minimum 0 at the origin.

    Args:
        dim: number of dimensions.
    """

    name = "ackley"

    def __init__(self, dim: int = 9) -> None:
        self.dim = dim
        self.bounds = np.tile([-32.768, 32.768], (dim, 1))
        self.optimizers = np.zeros((1, dim))
        self.minimum = 0.0

    def _f(self, x: np.ndarray) -> np.ndarray:
        r = np.sqrt(np.mean(x**2, axis=1))
        c = np.mean(np.cos(2 * np.pi * x), axis=1)
        return -20 * np.exp(-0.2 * r) - np.exp(c) + 20 + np.e


def get_test_function(name: str, dim: int | None = None) -> TestFunction:
    """Build a test function by name (``branin``, ``hartmann6``, ``rosenbrock``, ``ackley``).

    Args:
        name: function name.
        dim: dimension, for the functions defined in any dimension.

    Returns:
        The function object.
    """
    fixed = {"branin": Branin, "hartmann6": Hartmann6}
    scalable = {"rosenbrock": Rosenbrock, "ackley": Ackley}
    if name in fixed:
        return fixed[name]()
    if name in scalable:
        return scalable[name]() if dim is None else scalable[name](dim)
    raise ValueError(f"unknown test function {name!r}; choose from {sorted(fixed | scalable)}")
