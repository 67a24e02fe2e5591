"""Naive baselines the optimisers are measured against (SPEC.md s.8).

- ``equispaced``: D inclinations spread evenly over 0..180 deg, satellites split as evenly as
  possible (largest remainder). "Evenly over 0..180" has three readings, run as three trials:
  ``endpoints`` 180 k / (D - 1) (0 and 180 included; D = 1 gives 90 deg, the middle),
  ``interior`` 180 k / (D + 1) for k = 1..D, and ``mid`` 180 (k + 1/2) / D for k = 0..D-1.
- ``brute-force``: D = 1, all N satellites in one plane at 0, 1, ..., 179 deg.
- ``reference``: the reference design of SPEC.md s.1, five planes at 30, 60, 90, 120 and
  150 deg holding N / 5 satellites each (5 x 20 at N = 100), one trial: the design a search
  has to beat.
"""

from __future__ import annotations

import numpy as np

from qsatnet.errors import QsatnetError
from qsatnet.search.space import Design, equal_split_counts

# Every baseline kind, in report order; the naive ones are what "best baseline" ranks over.
NAIVE_BASELINES = ("equispaced", "brute-force")
REFERENCE = "reference"
BASELINES = (*NAIVE_BASELINES, REFERENCE)
EQUISPACED_READINGS = ("endpoints", "interior", "mid")
REFERENCE_INCLINATIONS_DEG = (30.0, 60.0, 90.0, 120.0, 150.0)


def equispaced_inclinations_deg(n_planes: int, reading: str) -> np.ndarray:
    """The D inclinations of one reading of 'evenly over 0..180 deg', ``(D,)`` deg."""
    k = np.arange(n_planes, dtype=float)
    if reading == "endpoints":
        return np.array([90.0]) if n_planes == 1 else 180.0 * k / (n_planes - 1)
    if reading == "interior":
        return 180.0 * (k + 1.0) / (n_planes + 1)
    if reading == "mid":
        return 180.0 * (k + 0.5) / n_planes
    raise QsatnetError(f"unknown equispaced reading '{reading}'; use {', '.join(EQUISPACED_READINGS)}")


def equispaced_trials(n_planes: int, n_total: int) -> list[tuple[str, Design]]:
    """The three equispaced trials as (label, design)."""
    if n_planes < 1:
        raise QsatnetError(f"number of orbits D = {n_planes} must be >= 1")
    counts = tuple(int(c) for c in equal_split_counts(n_total, n_planes))
    return [
        (reading, Design(tuple(float(i) for i in equispaced_inclinations_deg(n_planes, reading)), counts, True))
        for reading in EQUISPACED_READINGS
    ]


def brute_force_trials(n_total: int, step_deg: float = 1.0) -> list[tuple[str, Design]]:
    """One plane holding all N satellites at 0, step, ... < 180 deg, as (label, design)."""
    if not step_deg > 0:
        raise QsatnetError(f"--step-deg {step_deg} must be positive, e.g. 1")
    incs = np.arange(0.0, 180.0 - 1e-9, step_deg)
    return [(f"{i:g} deg", Design((float(i),), (n_total,), True)) for i in incs]


def reference_trials(n_total: int) -> list[tuple[str, Design]]:
    """The reference design as its one (label, design) trial: 30, 60, ..., 150 deg, N split evenly.

    Args:
        n_total: N satellites (100 in the reference scenario, giving 5 x 20).
    """
    if n_total < 1:
        raise QsatnetError(f"the reference design needs N >= 1 satellites, not {n_total}")
    d = len(REFERENCE_INCLINATIONS_DEG)
    counts = tuple(int(c) for c in equal_split_counts(n_total, d))
    label = f"{d} x {counts[0]}" if len(set(counts)) == 1 else f"{d} planes, {n_total} satellites"
    return [(label, Design(REFERENCE_INCLINATIONS_DEG, counts, True))]


def baseline_trials(
    kind: str, n_planes: int, n_total: int, step_deg: float = 1.0
) -> list[tuple[str, Design]]:
    """The trials of any baseline kind, as (label, design).

    Args:
        kind: one of :data:`BASELINES`.
        n_planes: D (equispaced only; brute force is one plane, the reference five).
        n_total: N satellites.
        step_deg: inclination step (brute force only), deg.
    """
    if kind == "equispaced":
        return equispaced_trials(n_planes, n_total)
    if kind == "brute-force":
        return brute_force_trials(n_total, step_deg)
    if kind == REFERENCE:
        return reference_trials(n_total)
    raise QsatnetError(f"unknown baseline '{kind}'; use one of {', '.join(BASELINES)}")
