"""Optimal fractional matching of a dense graph: the start of the blossom matcher.

What it computes: the maximum-weight assignment on the bipartite double cover of the graph
(every vertex once as a row and once as a column; the diagonal, of weight 0, leaves a vertex
unmatched), with its dual potentials. Averaging a vertex's row and column potentials gives
duals that are feasible for the (non-bipartite) matching problem: for an edge ``(u, v)`` the two
assignment constraints ``pu[u] + pv[v] <= c(u, v)`` and ``pu[v] + pv[u] <= c(v, u)``, with the
symmetric cost ``c = -2 w``, add up to ``lab[u] + lab[v] >= 2 w(u, v)``, and the diagonal's
cost 0 gives ``lab >= 0``. They are tight on every edge of the assignment, whose cycles the
blossom matcher then matches alternately: one exposed vertex per odd cycle is all that is left
for its phases to repair.

Source: the shortest-augmenting-path Hungarian method (Jonker-Volgenant form), as described by
D. F. Crouse, "On implementing 2D rectangular assignment algorithms", IEEE Trans. Aerospace and
Electronic Systems 52 (2016) 1679-1696, in its dense O(n^3) square form with row potentials
``pu``, column potentials ``pv``, and per-search arrays ``minv``, ``way`` and ``used``.

Extensions, and why the result stays optimal: the potentials do not start at zero but at greedy
matching duals (each vertex's dual lowered in turn as far as its edges allow, kept at
multiples of 4, used for both rows and columns), and the tight edges of a greedy matching are
assigned both ways before any search. Any feasible potentials with an assignment on tight
entries are a valid start of the method (each search keeps feasibility and tightness), so only
the rows left over need a search, and the optimum is the same.

Why not :func:`scipy.optimize.linear_sum_assignment`: it returns the assignment but not the
dual potentials the blossom matcher needs, and it cannot be called from compiled code.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from qsatnet.matching import no_refcount

_INF = np.int64(1) << 62
# Costs in one table, without a branch: a missing edge costs _NEVER, above any path that uses
# real edges only (potentials stay below 2^59), so no search ever takes one.
_NEVER = np.int64(1) << 60

Assignment = namedtuple(
    "Assignment",
    [
        "cost",  # (n+1, n+1) int64 cost -2 w of row i, column j (1-based), _NEVER if no edge
        "pu",  # (n+1,) int64 row potentials u
        "pv",  # (n+1,) int64 column potentials v
        "row_of",  # (n+1,) int64 row assigned to each column (0: none); row_of[0]: the new row
        "col_of",  # (n+1,) int64 column assigned to each row by the greedy start (0: none)
        "way",  # (n+1,) int64 previous column on the shortest path to each column
        "minv",  # (n+1,) int64 length of the shortest path found to each column, plus the
        #          search's dual steps before it was found (so that no step has to update it)
        "used",  # (n+1,) bool columns already reached in the current search
        "used_cols",  # (n+1,) int64 the columns reached, in order
        "used_at",  # (n+1,) int64 the search's dual steps before each of them was reached
    ],
)


@njit(cache=True, nogil=True)
def _greedy_duals(n, wint):
    """``(n + 1,)`` feasible duals, 1-based: each lowered in turn as far as its edges allow."""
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
    return lab0


@njit(cache=True, nogil=True)
def _greedy_start(n, wint, asg):
    """Symmetric start: greedy duals as both potentials, greedy tight edges assigned both ways;
    a vertex whose dual is zero takes its diagonal."""
    lab0 = _greedy_duals(n, wint)
    for i in range(1, n + 1):
        asg.pu[i] = -lab0[i]
        asg.pv[i] = -lab0[i]
    for i in range(1, n + 1):
        if asg.col_of[i] != 0:
            continue
        if lab0[i] == 0:
            asg.col_of[i] = i
            asg.row_of[i] = i
            continue
        best = 0
        for j in range(1, n + 1):
            wv = wint[i - 1, j - 1]
            if (
                wv > 0
                and asg.col_of[j] == 0
                and lab0[i] + lab0[j] == 2 * wv
                and (best == 0 or wv > wint[i - 1, best - 1])
            ):
                best = j
        if best:
            asg.col_of[i] = best
            asg.row_of[best] = i
            asg.col_of[best] = i
            asg.row_of[i] = best


@njit(cache=True, nogil=True)
def _new_assignment(n, wint):
    """An :data:`Assignment` of ``n`` rows with its cost table and zero potentials."""
    cost = np.empty((n + 1, n + 1), np.int64)
    for i in range(1, n + 1):
        for j in range(1, n + 1):
            w = wint[i - 1, j - 1]
            cost[i, j] = -2 * w if w > 0 else _NEVER
        cost[i, i] = 0
    return Assignment(
        cost,
        np.zeros(n + 1, np.int64),
        np.zeros(n + 1, np.int64),
        np.zeros(n + 1, np.int64),
        np.zeros(n + 1, np.int64),
        np.zeros(n + 1, np.int64),
        np.empty(n + 1, np.int64),
        np.empty(n + 1, np.bool_),
        np.empty(n + 1, np.int64),
        np.empty(n + 1, np.int64),
    )


@no_refcount
def _assign_row(i, n, asg):
    """Assign row ``i`` along a shortest augmenting path, updating the potentials.

    The potentials of the rows and columns reached move by every later dual step of the search:
    they are moved once at its end instead (by the steps since each was reached), and ``minv``
    holds path lengths plus the steps so far, so no step touches every column. All of it is
    integer arithmetic: the potentials, paths and choices are those of the step-by-step method.
    """
    asg.row_of[0] = i
    j0 = 0
    for j in range(n + 1):
        asg.minv[j] = _INF
        asg.used[j] = False
    n_used = 0
    steps = 0  # the search's dual steps so far, summed
    while True:
        asg.used[j0] = True
        asg.used_cols[n_used] = j0
        asg.used_at[n_used] = steps
        n_used += 1
        i0 = asg.row_of[j0]
        # row i0 was reached at this step: its potential has not moved yet
        base = steps - asg.pu[i0]
        best = _INF
        j1 = 0
        for j in range(1, n + 1):
            if asg.used[j]:
                continue
            cur = asg.cost[i0, j] - asg.pv[j] + base
            if cur < asg.minv[j]:
                asg.minv[j] = cur
                asg.way[j] = j0
            if asg.minv[j] < best:
                best = asg.minv[j]
                j1 = j
        steps = best
        j0 = j1
        if asg.row_of[j0] == 0:
            break
    for k in range(n_used):
        d = steps - asg.used_at[k]
        asg.pu[asg.row_of[asg.used_cols[k]]] += d
        asg.pv[asg.used_cols[k]] -= d
    while j0:
        j1 = asg.way[j0]
        asg.row_of[j0] = asg.row_of[j1]
        j0 = j1


@njit(cache=True, nogil=True)
def fractional_start(n, wint):
    """Optimal fractional matching of a dense graph, as a start for the blossom method.

    Args:
        n: number of vertices.
        wint: ``(n, n)`` int64 symmetric even weights, 0 where there is no edge.

    Returns:
        ``(sigma, lab)``: ``(n,)`` int64 assigned column of every row, and ``(n,)`` int64 duals
        on the blossom matcher's scale (``lab[u] + lab[v] >= 2 * wint[u, v]``), all even.
    """
    # rows 1..n, columns 1..n; minimise cost -2 * wint (multiples of 4, so potentials are too)
    asg = _new_assignment(n, wint)
    _greedy_start(n, wint, asg)
    for i in range(1, n + 1):
        if asg.col_of[i] == 0:
            _assign_row(i, n, asg)
    sigma = np.empty(n, np.int64)
    lab = np.empty(n, np.int64)
    for j in range(1, n + 1):
        if asg.cost[asg.row_of[j], j] == _NEVER:
            raise AssertionError("fractional start assigned a missing edge")
        sigma[asg.row_of[j] - 1] = j - 1
    for u in range(1, n + 1):
        lab[u - 1] = -(asg.pu[u] + asg.pv[u]) // 2
    return sigma, lab
