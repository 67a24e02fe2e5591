"""Scheduling: which satellite serves which station pair at each sample (SPEC.md section 5).

Every sample is scheduled independently. A schedule is a set of candidate links ``(s, a, b)`` in
which each satellite serves at most one pair (T = 1) and each station uses at most one receiver
(R = 1). Three schedulers are offered:

- ``greedy-backoff`` (default; RECONSTRUCTED in SPEC.md): rounds of "best free satellite per station
  pair -> maximum-weight matching of the stations -> assign by descending weight, losers back off".
- ``global-greedy``: all links by descending rate, each accepted if its satellite and both stations
  are still free.
- ``exact``: the integer program, solved by HiGHS through :func:`scipy.optimize.milp`; the upper
  bound the heuristics are tested against.

Input layout (shared by every function here): the candidate links of ``n_samples`` samples in CSR
form. ``offsets`` is ``(n_samples + 1,)`` int64 and the links of sample ``t`` are the indices
``offsets[t]:offsets[t + 1]`` of ``sat``, ``sta_a``, ``sta_b`` (``(n_links,)`` int32, ``sta_a <
sta_b``) and ``rate`` (``(n_links,)`` float64, pairs/s, > 0). Within a sample, links are sorted by
``(sat, sta_a, sta_b)`` and each triple appears once.

How ``greedy-backoff`` is made fast: one compiled pass over all samples
builds the pair weights, fixes the edges that every maximum-weight matching must contain (an edge
heavier than the heaviest other edges at its two ends together), splits what is left of the
station graph into connected components, and matches each component exactly: a single pair
directly, up to ``_DP_MAX_STATIONS`` stations by dynamic programming over station subsets, up to
``_BLOSSOM_MAX_STATIONS`` by a compiled Edmonds blossom matcher on integer weights. A sample whose
round has a larger component is suspended; its large components are matched by the blossom
algorithm of rustworkx on exactly scaled integer weights, and the compiled pass resumes the sample
from there. On inputs without ties in the matching weights, every path gives the same schedule as
:func:`greedy_backoff_reference`; with ties, each path picks one of the maximum-weight matchings,
deterministically. The compiled blossom matcher rounds weights to 2^-46 (1.4e-14) of its
component's heaviest edge, so matchings whose totals differ by less than that are treated as tied.
"""

from __future__ import annotations

import numpy as np

from qsatnet.errors import QsatnetError
from qsatnet.schedule.backoff import greedy_backoff
from qsatnet.schedule.exact import exact
from qsatnet.schedule.greedy import global_greedy
from qsatnet.schedule.reference import greedy_backoff_reference

__all__ = ["SCHEDULERS", "greedy_backoff_reference", "greedy_backoff_with_stats", "schedule"]

SCHEDULERS = ("greedy-backoff", "global-greedy", "exact")


def _check_inputs(offsets, sat, sta_a, sta_b, rate, n_sat, n_sta):
    """Convert to the kernel dtypes and check the CSR layout; raise QsatnetError on bad input."""
    offsets = np.ascontiguousarray(offsets, dtype=np.int64)
    sat = np.ascontiguousarray(sat, dtype=np.int32)
    sta_a = np.ascontiguousarray(sta_a, dtype=np.int32)
    sta_b = np.ascontiguousarray(sta_b, dtype=np.int32)
    rate = np.ascontiguousarray(rate, dtype=np.float64)
    n_sat, n_sta = int(n_sat), int(n_sta)
    n_links = sat.shape[0]
    if offsets.ndim != 1 or offsets.shape[0] < 1:
        raise QsatnetError(
            f"offsets must be a 1-D array of n_samples + 1 entries, got {offsets.shape}"
        )
    if not (sta_a.shape == sta_b.shape == rate.shape == (n_links,)):
        raise QsatnetError(
            "sat, sta_a, sta_b and rate must be 1-D arrays of one length, got shapes "
            f"{sat.shape}, {sta_a.shape}, {sta_b.shape}, {rate.shape}"
        )
    if offsets[0] != 0 or offsets[-1] != n_links or np.any(np.diff(offsets) < 0):
        raise QsatnetError(
            f"offsets must rise from 0 to n_links = {n_links}; got {offsets[0]} .. {offsets[-1]}"
        )
    if n_links:
        if sat.min() < 0 or sat.max() >= n_sat:
            raise QsatnetError(
                f"satellite indices must lie in [0, {n_sat}); got {sat.min()}..{sat.max()}"
            )
        if sta_a.min() < 0 or sta_b.max() >= n_sta or np.any(sta_a >= sta_b):
            raise QsatnetError(f"station indices must satisfy 0 <= sta_a < sta_b < n_sta = {n_sta}")
        if not rate.min() > 0.0:
            raise QsatnetError(f"rates must be > 0 pairs/s; got min {rate.min()}")
    return offsets, sat, sta_a, sta_b, rate, n_sat, n_sta


def schedule(offsets, sat, sta_a, sta_b, rate, n_sat, n_sta, method="greedy-backoff"):
    """Schedule every sample independently with one of :data:`SCHEDULERS`.

    Args:
        offsets: ``(n_samples + 1,)`` int64; the links of sample ``t`` are ``offsets[t]:offsets[t+1]``.
        sat: ``(n_links,)`` int32 satellite index in ``[0, n_sat)``.
        sta_a: ``(n_links,)`` int32 first station, ``sta_a < sta_b``.
        sta_b: ``(n_links,)`` int32 second station, in ``[0, n_sta)``.
        rate: ``(n_links,)`` float64 link rate, pairs/s, > 0.
        n_sat: number of satellites.
        n_sta: number of stations.
        method: ``"greedy-backoff"`` (default), ``"global-greedy"`` or ``"exact"``.

    Returns:
        ``(n_links,)`` bool mask of the scheduled links: per sample, at most one per satellite and
        at most one per station.

    Raises:
        QsatnetError: unknown ``method`` or malformed input.
    """
    if method not in SCHEDULERS:
        raise QsatnetError(f"unknown scheduler {method!r}; choose one of {', '.join(SCHEDULERS)}")
    args = _check_inputs(offsets, sat, sta_a, sta_b, rate, n_sat, n_sta)
    if method == "greedy-backoff":
        return greedy_backoff(*args)[0]
    if method == "global-greedy":
        return global_greedy(*args)
    return exact(*args)


def greedy_backoff_with_stats(offsets, sat, sta_a, sta_b, rate, n_sat, n_sta):
    """``greedy-backoff`` schedule plus how it was reached (for benchmarks and diagnostics).

    Args:
        offsets, sat, sta_a, sta_b, rate, n_sat, n_sta: as for :func:`schedule`.

    Returns:
        ``(mask, rounds, fallback)``: ``(n_links,)`` bool scheduled links; ``(n_samples,)`` int32
        rounds that assigned at least one link; ``(n_samples,)`` bool, True where a component was
        too large for the compiled matching and went to rustworkx.
    """
    return greedy_backoff(*_check_inputs(offsets, sat, sta_a, sta_b, rate, n_sat, n_sta))
