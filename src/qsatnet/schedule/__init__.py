"""Scheduling: which satellite serves which station pair at each sample (SPEC.md section 5).

Every sample is scheduled independently. A schedule is a set of candidate links ``(s, a, b)`` in
which each satellite serves at most one pair (T = 1) and each station uses at most one receiver
(R = 1). The schedulers (:data:`qsatnet.scenario.SCHEDULERS`), one module each:

- ``greedy-backoff`` (default; RECONSTRUCTED in SPEC.md), :mod:`~qsatnet.schedule.backoff`:
  rounds of "best free satellite per station pair -> maximum-weight matching of the stations ->
  assign by descending weight, losers back off". The station graph's matching is split into
  forced edges and components (:mod:`~qsatnet.schedule.components`), matched exactly by
  :mod:`qsatnet.matching`; :mod:`~qsatnet.schedule.reference` is its plain networkx twin.
- ``global-greedy``, :mod:`~qsatnet.schedule.greedy`: all links by descending rate, each
  accepted if its satellite and both stations are still free.
- ``exact``, :mod:`~qsatnet.schedule.exact`: the integer program, solved by HiGHS through
  :func:`scipy.optimize.milp`; the upper bound the heuristics are tested against.

Input layout: :class:`qsatnet.candidates.CandidateLinks`, the candidate links of ``n_samples``
samples in CSR form (or its arrays, for :func:`schedule`).
"""

from __future__ import annotations

import numpy as np

from qsatnet.candidates import CandidateLinks
from qsatnet.errors import QsatnetError
from qsatnet.scenario import SCHEDULERS
from qsatnet.schedule.backoff import greedy_backoff
from qsatnet.schedule.exact import exact
from qsatnet.schedule.greedy import global_greedy
from qsatnet.schedule.reference import greedy_backoff_reference

__all__ = [
    "SCHEDULERS",
    "greedy_backoff_reference",
    "greedy_backoff_with_stats",
    "schedule",
    "schedule_links",
]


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
    _check_method(method)
    return schedule_links(CandidateLinks(offsets, sat, sta_a, sta_b, rate, n_sat, n_sta), method)


def schedule_links(links: CandidateLinks, method: str = "greedy-backoff") -> np.ndarray:
    """Schedule every sample of ``links`` (already validated) with one of :data:`SCHEDULERS`.

    Returns:
        ``(n_links,)`` bool mask of the scheduled links, as for :func:`schedule`.

    Raises:
        QsatnetError: unknown ``method``.
    """
    _check_method(method)
    args = links.arrays()
    if method == "greedy-backoff":
        return greedy_backoff(*args)[0]
    if method == "global-greedy":
        return global_greedy(*args)
    return exact(*args)


def _check_method(method: str) -> None:
    if method not in SCHEDULERS:
        raise QsatnetError(f"unknown scheduler {method!r}; choose one of {', '.join(SCHEDULERS)}")


def greedy_backoff_with_stats(offsets, sat, sta_a, sta_b, rate, n_sat, n_sta):
    """``greedy-backoff`` schedule plus how it was reached (for benchmarks and diagnostics).

    Args:
        offsets, sat, sta_a, sta_b, rate, n_sat, n_sta: as for :func:`schedule`.

    Returns:
        ``(mask, rounds, fallback)``: ``(n_links,)`` bool scheduled links; ``(n_samples,)`` int32
        rounds that assigned at least one link; ``(n_samples,)`` bool, True where a component was
        too large for the compiled matching and went to rustworkx.
    """
    return greedy_backoff(*CandidateLinks(offsets, sat, sta_a, sta_b, rate, n_sat, n_sta).arrays())
