"""Naive baselines the optimisers are measured against (SPEC.md s.8).

- ``equispaced``: D inclinations spread evenly over 0..180 deg, satellites split as evenly as
  possible (largest remainder). "Evenly over 0..180" has three readings, run as three trials:
  ``endpoints`` 180 k / (D - 1) (0 and 180 included; D = 1 gives 90 deg, the middle),
  ``interior`` 180 k / (D + 1) for k = 1..D, and ``mid`` 180 (k + 1/2) / D for k = 0..D-1.
- ``brute-force``: D = 1, all N satellites in one plane at 0, 1, ..., 179 deg.
"""

from __future__ import annotations

import numpy as np

from qsatnet.errors import QsatnetError
from qsatnet.search.space import Design, equal_split_counts

BASELINES = ("equispaced", "brute-force")
EQUISPACED_READINGS = ("endpoints", "interior", "mid")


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
