"""Exact maximum-weight matching of a small graph by dynamic programming over vertex subsets.

What it computes: for a component of ``k`` vertices, the best matching inside every subset of
them, in ``O(2^k k)`` steps (about 10 us at 10 vertices, 0.2 ms at 14: the reason the scheduler
sends components of more than 10 vertices to :mod:`qsatnet.matching.blossom`).

Source: the recurrence is the textbook subset DP for matching (e.g. the bitmask DP of
competitive programming, and in the exponential-time literature the "dynamic programming over
subsets" of M. Held and R. M. Karp, J. SIAM 10 (1962) 196-210, there for the travelling
salesman): ``f[m]``, the best matching inside the vertex subset ``m``, either leaves the lowest
vertex ``i`` of ``m`` unmatched, ``f[m - {i}]``, or matches it to a neighbour ``j`` in ``m``,
``w(i, j) + f[m - {i, j}]``. Every matching of ``m`` is one of these cases, so ``f[full]`` is the
optimum. Ties keep the lowest vertex unmatched, then the lowest neighbour, so the matching
returned is deterministic.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from qsatnet.matching import no_refcount

SubsetWork = namedtuple(
    "SubsetWork",
    [
        "wmat",  # (k_max, k_max) float64 weight between two positions of the component, 0 if none
        "emat",  # (k_max, k_max) int64 edge id between two positions
        "f",  # (2^k_max,) float64 best matching weight inside every subset of positions
        "choice",  # (2^k_max,) int64 partner of the subset's lowest position, -1: unmatched
        "low",  # (2^k_max,) int64 lowest set bit of every subset
        "nbr",  # (k_max,) int64 neighbour bit mask of every position
    ],
)


@njit(cache=True, nogil=True)
def new_work(k_max):
    """A :data:`SubsetWork` for components of up to ``k_max`` vertices."""
    low = np.zeros(1 << k_max, np.int64)
    for m in range(1, 1 << k_max):
        low[m] = 0 if m & 1 else low[m >> 1] + 1
    return SubsetWork(
        np.zeros((k_max, k_max), np.float64),
        np.zeros((k_max, k_max), np.int64),
        np.empty(1 << k_max, np.float64),
        np.empty(1 << k_max, np.int64),
        low,
        np.zeros(max(1, k_max), np.int64),
    )


@no_refcount
def match_component(nv, verts, edges, ne, graph, lpos, matched, work):
    """Exact maximum-weight matching of one small component by DP over its vertex subsets.

    Args:
        nv: vertices of the component, listed in ``verts[:nv]``; at most ``k_max`` of ``work``.
        verts: vertex ids of the component (the numbering of ``graph``).
        edges: edge ids of the component, ``edges[:ne]``.
        ne: number of edges of the component.
        graph: :data:`qsatnet.matching.EdgeList` of the whole graph.
        lpos: ``(n_vertices,)`` int64 scratch (position of a vertex in ``verts``).
        matched: ``(n_edges,)`` bool, set True on the matched edges of the component.
        work: :data:`SubsetWork` from :func:`new_work`; ``wmat`` is left all zero.
    """
    for j in range(nv):
        lpos[verts[j]] = j
        work.nbr[j] = 0
    for k in range(ne):
        p = edges[k]
        i, j = lpos[graph.u[p]], lpos[graph.v[p]]
        work.wmat[i, j] = graph.w[p]
        work.wmat[j, i] = graph.w[p]
        work.emat[i, j] = p
        work.emat[j, i] = p
        work.nbr[i] |= 1 << j
        work.nbr[j] |= 1 << i
    full = (1 << nv) - 1
    work.f[0] = 0.0
    for m in range(1, full + 1):
        i = work.low[m]
        rest = m ^ (1 << i)
        best = work.f[rest]
        ch = -1
        r = rest & work.nbr[i]
        while r:
            j = work.low[r]
            r &= r - 1
            v = work.wmat[i, j] + work.f[rest ^ (1 << j)]
            if v > best:
                best = v
                ch = j
        work.f[m] = best
        work.choice[m] = ch
    m = full
    while m:
        i = work.low[m]
        j = work.choice[m]
        if j >= 0:
            matched[work.emat[i, j]] = True
            m ^= (1 << i) | (1 << j)
        else:
            m ^= 1 << i
    for k in range(ne):
        p = edges[k]
        i, j = lpos[graph.u[p]], lpos[graph.v[p]]
        work.wmat[i, j] = 0.0
        work.wmat[j, i] = 0.0
