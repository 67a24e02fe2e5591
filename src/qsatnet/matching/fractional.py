"""Optimal fractional matching of a dense graph (the blossom matcher's start)."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def _fractional_start(n, wint):
    """Optimal fractional matching of a dense graph, as a start for the blossom method.

    The maximum-weight assignment on the bipartite double cover (every vertex once as a row and
    once as a column; the diagonal, weight 0, leaves a vertex unmatched) is solved by the
    shortest-augmenting-path Hungarian method, started from greedy matching duals. Averaging
    each vertex's row and column potentials gives duals that are feasible for the matching
    problem and tight on every edge of the assignment, whose cycles are then matched
    alternately.

    Args:
        n: number of vertices.
        wint: ``(n, n)`` int64 symmetric even weights, 0 where there is no edge.

    Returns:
        ``(sigma, lab)``: ``(n,)`` int64 assigned column of every row, and ``(n,)`` int64 duals
        on the blossom matcher's scale (``lab[u] + lab[v] >= 2 * wint[u, v]``), all even.
    """
    inf = np.int64(1) << 62
    # rows 1..n, columns 1..n; minimise cost -2 * wint (multiples of 4, so potentials are too)
    pu = np.zeros(n + 1, np.int64)
    pv = np.zeros(n + 1, np.int64)
    row_of = np.zeros(n + 1, np.int64)
    way = np.zeros(n + 1, np.int64)
    minv = np.empty(n + 1, np.int64)
    used = np.empty(n + 1, np.bool_)
    used_cols = np.empty(n + 1, np.int64)
    # Symmetric start: greedy matching duals (each vertex's dual lowered in turn as far as its
    # edges allow, kept at multiples of 4) as both row and column potentials, and the tight
    # edges of a greedy matching assigned both ways; vertices whose dual is zero take their
    # diagonal. Only the rows left over need a search.
    col_of = np.zeros(n + 1, np.int64)
    lab0 = np.zeros(n + 1, np.int64)
    for i in range(1, n + 1):
        top = 0
        for j in range(n):
            top = max(top, wint[i - 1, j])
        lab0[i] = top + (top % 4)
    for i in range(1, n + 1):
        need = 0
        for j in range(1, n + 1):
            if wint[i - 1, j - 1] > 0:
                need = max(need, 2 * wint[i - 1, j - 1] - lab0[j])
        lab0[i] = need
    for i in range(1, n + 1):
        pu[i] = -lab0[i]
        pv[i] = -lab0[i]
    for i in range(1, n + 1):
        if col_of[i] != 0:
            continue
        if lab0[i] == 0:
            col_of[i] = i
            row_of[i] = i
            continue
        best = 0
        for j in range(1, n + 1):
            wv = wint[i - 1, j - 1]
            if (
                wv > 0
                and col_of[j] == 0
                and lab0[i] + lab0[j] == 2 * wv
                and (best == 0 or wv > wint[i - 1, best - 1])
            ):
                best = j
        if best:
            col_of[i] = best
            row_of[best] = i
            col_of[best] = i
            row_of[i] = best
    # Costs in one table, without a branch: a missing edge costs `never`, above any path that
    # uses real edges only (potentials stay below 2^59), so no search ever takes one.
    never = np.int64(1) << 60
    cost = np.empty((n + 1, n + 1), np.int64)
    for i in range(1, n + 1):
        for j in range(1, n + 1):
            w = wint[i - 1, j - 1]
            cost[i, j] = -2 * w if w > 0 else never
        cost[i, i] = 0
    for i in range(1, n + 1):
        if col_of[i] != 0:
            continue
        row_of[0] = i
        j0 = 0
        for j in range(n + 1):
            minv[j] = inf
            used[j] = False
        n_used = 0
        while True:
            used[j0] = True
            used_cols[n_used] = j0
            n_used += 1
            i0 = row_of[j0]
            delta = inf
            j1 = 0
            for j in range(1, n + 1):
                if used[j]:
                    continue
                cur = cost[i0, j] - pu[i0] - pv[j]
                if cur < minv[j]:
                    minv[j] = cur
                    way[j] = j0
                if minv[j] < delta:
                    delta = minv[j]
                    j1 = j
            for k in range(n_used):
                j = used_cols[k]
                pu[row_of[j]] += delta
                pv[j] -= delta
            # (the used columns' minv is never read again)
            for j in range(n + 1):
                minv[j] -= delta
            j0 = j1
            if row_of[j0] == 0:
                break
        while j0:
            j1 = way[j0]
            row_of[j0] = row_of[j1]
            j0 = j1
    sigma = np.empty(n, np.int64)
    lab = np.empty(n, np.int64)
    for j in range(1, n + 1):
        if cost[row_of[j], j] == never:
            raise AssertionError("fractional start assigned a missing edge")
        sigma[row_of[j] - 1] = j - 1
    for u in range(1, n + 1):
        lab[u - 1] = -(pu[u] + pv[u]) // 2
    return sigma, lab
