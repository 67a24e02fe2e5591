"""The design space: inclinations and additive-log-ratio (ALR) allocation coordinates (SPEC.md s.7).

A design vector for D planes is ``x = (theta_1..theta_D, y_1..y_{D-1})``: inclinations in deg and
ALR coordinates of the share of the N satellites flying in each plane. The inverse ALR maps y to
the simplex: x_i = e^{y_i} / (1 + sum_j e^{y_j}) for i < D and x_D = 1 / (1 + sum_j e^{y_j}).
Counts are s_i = round(max(x_i N, min_sats)) (halves round up). Counts that do not sum to N make
the point infeasible (the published method scores it with a fixed penalty and no simulator call);
the ``largest-remainder`` option repairs the rounding instead.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from qsatnet.errors import QsatnetError, shorten

ALLOCATIONS = ("penalty", "largest-remainder")
INCLINATION_BOUNDS_DEG = (0.0, 180.0)
ALR_BOUNDS = (-5.0, 5.0)
# Inclinations closer than this are the same design for the evaluation cache.
CACHE_RESOLUTION_DEG = 1e-6


def inverse_alr(y: np.ndarray) -> np.ndarray:
    """Map ALR coordinates to the simplex.

    Args:
        y: ``(..., D - 1)`` ALR coordinates.

    Returns:
        ``(..., D)`` fractions, non-negative, summing to 1 (the reference component last).
    """
    y = np.asarray(y, dtype=float)
    z = np.concatenate([y, np.zeros(y.shape[:-1] + (1,))], axis=-1)
    z = z - z.max(axis=-1, keepdims=True)  # stable softmax with the reference logit 0 appended
    e = np.exp(z)
    return e / e.sum(axis=-1, keepdims=True)


def alr(fractions: np.ndarray) -> np.ndarray:
    """ALR coordinates y_i = log(x_i / x_D) of strictly positive fractions, ``(..., D-1)``."""
    x = np.asarray(fractions, dtype=float)
    return np.log(x[..., :-1] / x[..., -1:])


def round_counts(fractions: np.ndarray, n_total: int, min_sats: int = 0) -> np.ndarray:
    """s_i = round(max(x_i N, min_sats)), halves up, ``(D,)`` int. May not sum to N."""
    quota = np.maximum(np.asarray(fractions, float) * n_total, min_sats)
    return np.floor(quota + 0.5).astype(np.int64)


def largest_remainder_counts(fractions: np.ndarray, n_total: int, min_sats: int = 0) -> np.ndarray:
    """Counts that always sum to N with each >= min_sats (largest-remainder repair).

    The N - D min_sats satellites above the floor are shared in proportion to the fractions:
    quotas q_i = x_i (N - D min_sats), floors first, then one more satellite to each of the
    largest remainders (ties to the lower index) until N is reached.

    Returns:
        ``(D,)`` int counts.
    """
    x = np.asarray(fractions, float)
    free = n_total - x.shape[-1] * min_sats
    if free < 0:
        raise QsatnetError(
            f"min_sats = {min_sats} with {x.shape[-1]} planes needs more than N = {n_total} "
            "satellites; lower min_sats"
        )
    quota = x * free
    counts = np.floor(quota).astype(np.int64)
    short = free - int(counts.sum())
    order = np.lexsort((np.arange(x.shape[-1]), -(quota - counts)))
    counts[order[:short]] += 1
    return counts + min_sats


def equal_split_counts(n_total: int, n_planes: int) -> np.ndarray:
    """N satellites split as evenly as possible over D planes (largest remainder), ``(D,)``."""
    return largest_remainder_counts(np.full(n_planes, 1.0 / n_planes), n_total)


@dataclass(frozen=True)
class Design:
    """A decoded design: the constellation to simulate, or an infeasible point.

    Attributes:
        inclinations_deg: ``D`` inclinations (including planes left empty).
        counts: ``D`` satellite counts.
        feasible: whether the counts sum to N.
    """

    inclinations_deg: tuple[float, ...]
    counts: tuple[int, ...]
    feasible: bool

    def planes(self) -> list[tuple[float, int]]:
        """(inclination, count) of the non-empty planes."""
        return [(i, c) for i, c in zip(self.inclinations_deg, self.counts) if c > 0]

    def cache_key(self) -> tuple:
        """Canonical key: empty planes dropped, planes sorted, inclinations to 1e-6 deg."""
        return tuple(
            sorted((round(i / CACHE_RESOLUTION_DEG) * CACHE_RESOLUTION_DEG, c) for i, c in self.planes())
        )


@dataclass(frozen=True)
class DesignSpace:
    """The box of design vectors for D planes and its decoding into constellations.

    Attributes:
        n_planes: D >= 1.
        n_total: N satellites.
        min_sats: lower bound of every count (default 0: a plane may be left empty).
        allocation: ``penalty`` (published) or ``largest-remainder``.
        alr_bound: y lies in [-alr_bound, alr_bound].
    """

    n_planes: int
    n_total: int = 100
    min_sats: int = 0
    allocation: str = "penalty"
    alr_bound: float = ALR_BOUNDS[1]

    def __post_init__(self) -> None:
        for label, value, low in (("number of orbits D", self.n_planes, 1),
                                  ("number of satellites N", self.n_total, 1),
                                  ("min_sats", self.min_sats, 0)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
                raise QsatnetError(f"{label} = {shorten(value)} must be a whole number >= {low}")
        if self.n_planes > self.n_total:
            raise QsatnetError(
                f"number of orbits D = {shorten(self.n_planes)} is more than the N = "
                f"{self.n_total} satellites to share; give D <= {self.n_total}"
            )
        if self.min_sats * self.n_planes > self.n_total:
            raise QsatnetError(
                f"min_sats = {self.min_sats} for {self.n_planes} planes exceeds N = {self.n_total}; "
                "lower min_sats"
            )
        if self.allocation not in ALLOCATIONS:
            raise QsatnetError(
                f"unknown allocation '{self.allocation}'; use {' or '.join(ALLOCATIONS)}"
            )
        if not (np.isfinite(self.alr_bound) and self.alr_bound > 0):
            raise QsatnetError(f"alr_bound = {self.alr_bound} must be positive")

    @property
    def dim(self) -> int:
        return 2 * self.n_planes - 1

    @property
    def bounds(self) -> np.ndarray:
        """``(2 D - 1, 2)`` box: inclinations in [0, 180] deg, ALR coordinates in +-alr_bound."""
        inc = np.tile(INCLINATION_BOUNDS_DEG, (self.n_planes, 1))
        y = np.tile((-self.alr_bound, self.alr_bound), (self.n_planes - 1, 1))
        return np.vstack([inc, y]).astype(float)

    def decode(self, x: np.ndarray) -> Design:
        """Design vector ``(2 D - 1,)`` -> :class:`Design`."""
        x = np.asarray(x, dtype=float)
        if x.shape != (self.dim,):
            raise QsatnetError(f"design vector has shape {x.shape}; expected ({self.dim},)")
        inc = np.clip(x[: self.n_planes], *INCLINATION_BOUNDS_DEG)
        fractions = inverse_alr(x[self.n_planes :])
        if self.allocation == "penalty":
            counts = round_counts(fractions, self.n_total, self.min_sats)
        else:
            counts = largest_remainder_counts(fractions, self.n_total, self.min_sats)
        feasible = int(counts.sum()) == self.n_total
        return Design(tuple(float(v) for v in inc), tuple(int(c) for c in counts), feasible)

    def encode(self, inclinations_deg, counts) -> np.ndarray:
        """A design vector whose decoding gives these counts (all counts must be > 0)."""
        counts = np.asarray(counts, float)
        if np.any(counts <= 0):
            raise QsatnetError("encode needs every count > 0")
        return np.concatenate([np.asarray(inclinations_deg, float), alr(counts / counts.sum())])
