"""Exact maximum-weight matching of a dense graph: Edmonds' blossom method in O(n^3).

What it computes: for a graph of ``n`` vertices given by a symmetric integer weight matrix, a
matching (not necessarily perfect) of the largest total weight, with the optimal duals that
prove it.

Sources:
    - J. Edmonds, "Paths, trees, and flowers", Canad. J. Math. 17 (1965) 449-467, and "Maximum
      matching and a polyhedron with 0,1-vertices", J. Res. NBS 69B (1965) 125-130: the blossom
      and the primal-dual method for weighted matching.
    - Z. Galil, "Efficient algorithms for finding maximum matching in graphs", ACM Computing
      Surveys 18 (1986) 23-38, section 4: the O(n^3) organisation, with one slack per
      top-level blossom and a dual step chosen as the least of four deltas.
    - The implementation follows the dense O(n^3) formulation that circulates in
      competitive-programming libraries (the reference solutions of UOJ problem 81, "general
      weighted matching"): ids ``1..n`` are vertices and ``n+1..2n`` blossoms, every pair of ids
      keeps one stored edge in an ``(2n+1, 2n+1)`` table, and the state is the arrays ``lab``,
      ``match``, ``slack``, ``st``, ``pa``, ``S``, ``vis``, ``flower`` and ``flower_from``. The
      fields of :data:`BlossomState` keep those names (``S`` is ``side``); the comments on them
      say what each holds.

Extensions, and why the result stays optimal:
    - Integer arithmetic: weights are even integers and duals are kept on the doubled scale, so
      every dual step (half a slack at most) is an exact integer; no epsilon is needed.
    - Fractional start (:mod:`qsatnet.matching.fractional`): the search starts from the optimal
      duals of the fractional relaxation, which are feasible for the matching problem, and from
      a matching on tight edges. Any feasible duals with a matching on tight edges are a valid
      primal-dual state, so the method's invariants hold from the first phase on.
    - Since exposed vertices then start with different duals, a phase also ends when the dual of
      an outer vertex reaches zero before any other event (:func:`_expose`): that vertex may
      stay exposed (its complementary slackness condition holds), so the alternating path from
      it to its tree's root is flipped and the root is matched. Each phase leaves one exposed
      vertex of positive dual fewer, and the optimum is reached when none is left: the ordinary
      termination condition of the primal-dual method.
    - The neighbours of the vertices are also kept as adjacency lists, read in order when the
      queue is scanned, so a phase does not walk the large stored-edge table row by row.

Why not a library: networkx's ``max_weight_matching`` (a transcription of Van Rantwijk's
implementation of Galil's method) is pure Python and ~100x slower; rustworkx's is compiled
but called from Python with a graph object per component, so neither can run inside the
compiled, GIL-free scheduling pass. rustworkx stays the fallback above the size limit of the
scheduler (see :mod:`qsatnet.schedule.components`).

Limits: the work space is int64 and dense, :func:`workspace_size` ``(n)`` = about ``24 (2n+1)^2``
bytes (216 MB at 1500 vertices), one per thread; ``n * max(weight)`` must stay below 2^58 for the
fractional start's potentials.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from qsatnet.matching import no_refcount
from qsatnet.matching.fractional import fractional_start

BlossomState = namedtuple(
    "BlossomState",
    [
        "n",  # number of vertices; ids 1..n are vertices, n+1..2n blossoms, 0 is "none"
        "g",  # (2n+1, 2n+1, 3) stored edge (u, v, w) between two ids: the real edge of least
        #       slack between them, u inside the first id, v inside the second
        "lab",  # (2n+1,) dual of every id, doubled scale (z_u for vertices, z_B for blossoms)
        "match",  # (2n+1,) vertex at the other end of an id's matched edge (0: exposed)
        "slack",  # (2n+1,) vertex u whose edge to the id has the least slack (0: none)
        "st",  # (2n+1,) top-level blossom of every id (itself if top-level)
        "pa",  # (2n+1,) for an inner id, the vertex of the outer id it hangs from in the tree
        "side",  # (2n+1,) S: _OUTER (even), _INNER (odd) or _FREE in the alternating forest
        "vis",  # (2n+1,) stamp of the last ancestor walk that visited the id (_get_lca)
        "flower_len",  # (2n+1,) number of sub-blossoms in the cycle of a blossom
        "flower_from",  # (2n+1, n+1) [b, v]: the sub-blossom of b that holds vertex v
        "flower",  # (2n+1, n+2) [b, :flower_len[b]]: the odd cycle of b, base first
        "queue",  # (8 (2n+1),) outer vertices still to scan
        "stack",  # (4 (2n+1),) explicit stack for walks into nested blossoms
        "pair_stack",  # (4 (2n+1), 2) explicit stack of (id, id) pairs for _set_match
        "cycle",  # (n+2,) scratch: one cycle while it is rotated or matched alternately
        "adj_start",  # (n+2,) neighbours of vertex u are adj[adj_start[u]:adj_start[u+1]]
        "adj",  # (n^2,) neighbour lists of the vertices
        "adj_w",  # (n^2,) weight of the edge to each neighbour in adj
        "count",  # (4,) counters, indexed by _NX, _STAMP, _QH, _QT below
    ],
)

# count[]: number of ids in use, ancestor-walk stamp, queue head, queue tail
_NX, _STAMP, _QH, _QT = 0, 1, 2, 3
# side[]
_FREE, _OUTER, _INNER = -1, 0, 1


@no_refcount
def _slack_of(a, b, bs):
    """Slack lab_u + lab_v - 2 w of the edge stored for the pair of ids (a, b)."""
    return bs.lab[bs.g[a, b, 0]] + bs.lab[bs.g[a, b, 1]] - 2 * bs.g[a, b, 2]


@no_refcount
def _q_push(x, bs):
    """Queue every vertex inside blossom (or vertex) ``x``."""
    n = bs.n
    sp = 1
    bs.stack[0] = x
    while sp:
        sp -= 1
        y = bs.stack[sp]
        if y <= n:
            bs.queue[bs.count[_QT]] = y
            bs.count[_QT] += 1
        else:
            for k in range(bs.flower_len[y]):
                bs.stack[sp] = bs.flower[y, k]
                sp += 1


@no_refcount
def _set_st(x, b, bs):
    """Make ``b`` the top-level blossom of everything inside ``x``."""
    n = bs.n
    sp = 1
    bs.stack[0] = x
    while sp:
        sp -= 1
        y = bs.stack[sp]
        bs.st[y] = b
        if y > n:
            for k in range(bs.flower_len[y]):
                bs.stack[sp] = bs.flower[y, k]
                sp += 1


@no_refcount
def _update_slack(u, x, bs):
    """Keep vertex ``u`` as the slack source of id ``x`` if its edge to ``x`` is tighter."""
    s0 = bs.slack[x]
    if s0 == 0 or _slack_of(u, x, bs) < _slack_of(s0, x, bs):
        bs.slack[x] = u


@no_refcount
def _set_slack(x, bs):
    """Recompute the least-slack outer vertex of id ``x`` from scratch."""
    n = bs.n
    bs.slack[x] = 0
    for u in range(1, n + 1):
        if bs.g[u, x, 2] > 0 and bs.st[u] != x and bs.side[bs.st[u]] == _OUTER:
            _update_slack(u, x, bs)


@no_refcount
def _get_pr(b, xr, bs):
    """Position of sub-blossom ``xr`` in the cycle of ``b``, reorienting so it is even."""
    ln = bs.flower_len[b]
    pr = 0
    while bs.flower[b, pr] != xr:
        pr += 1
    if pr % 2 == 1:
        i, j = 1, ln - 1
        while i < j:
            bs.flower[b, i], bs.flower[b, j] = bs.flower[b, j], bs.flower[b, i]
            i += 1
            j -= 1
        return ln - pr
    return pr


@no_refcount
def _set_match(u0, v0, bs):
    """Match id ``u0`` along its stored edge to ``v0``, re-pairing inside blossoms."""
    n = bs.n
    sp = 1
    bs.pair_stack[0, 0] = u0
    bs.pair_stack[0, 1] = v0
    while sp:
        sp -= 1
        u = bs.pair_stack[sp, 0]
        v = bs.pair_stack[sp, 1]
        bs.match[u] = bs.g[u, v, 1]
        if u > n:
            xr = bs.flower_from[u, bs.g[u, v, 0]]
            pr = _get_pr(u, xr, bs)
            for i in range(pr):
                bs.pair_stack[sp, 0] = bs.flower[u, i]
                bs.pair_stack[sp, 1] = bs.flower[u, i ^ 1]
                sp += 1
            bs.pair_stack[sp, 0] = xr
            bs.pair_stack[sp, 1] = v
            sp += 1
            _rotate(u, pr, bs)


@no_refcount
def _rotate(b, pr, bs):
    """Rotate the cycle of blossom ``b`` so that its sub-blossom at position ``pr`` comes first."""
    ln = bs.flower_len[b]
    for i in range(ln):
        bs.cycle[i] = bs.flower[b, (i + pr) % ln]
    for i in range(ln):
        bs.flower[b, i] = bs.cycle[i]


@no_refcount
def _augment(u, v, bs):
    """Flip the alternating path from outer id ``u`` (joined to ``v``) up to its tree's root."""
    while True:
        xnv = bs.st[bs.match[u]]
        _set_match(u, v, bs)
        if xnv == 0:
            return
        w = bs.st[bs.pa[xnv]]
        _set_match(xnv, w, bs)
        u, v = w, xnv


@no_refcount
def _expose(x, tv, bs):
    """Leave vertex ``tv`` exposed: make it the base of its top-level id ``x`` and flip the path
    from ``x`` to the root of its tree, whose root gets matched."""
    n = bs.n
    xnv = bs.st[bs.match[x]]
    b = x
    while True:
        bs.match[b] = 0
        if b <= n:
            break
        xr = bs.flower_from[b, tv]
        pr = _get_pr(b, xr, bs)
        for i in range(pr):
            _set_match(bs.flower[b, i], bs.flower[b, i ^ 1], bs)
        _rotate(b, pr, bs)
        b = xr
    if xnv != 0:
        w = bs.st[bs.pa[xnv]]
        _set_match(xnv, w, bs)
        _augment(w, xnv, bs)


@no_refcount
def _get_lca(u, v, bs):
    """Nearest common ancestor of outer ids ``u`` and ``v`` in the forest (0: different trees)."""
    bs.count[_STAMP] += 1
    t = bs.count[_STAMP]
    while u != 0 or v != 0:
        if u != 0:
            if bs.vis[u] == t:
                return u
            bs.vis[u] = t
            u = bs.st[bs.match[u]]
            if u != 0:
                u = bs.st[bs.pa[u]]
        u, v = v, u
    return 0


@no_refcount
def _add_blossom(u, lca, v, bs):
    """Shrink the odd cycle through ``u``, ``lca`` and ``v`` into a new outer blossom."""
    n = bs.n
    b = n + 1
    while b <= bs.count[_NX] and bs.st[b] != 0:
        b += 1
    if b > bs.count[_NX]:
        bs.count[_NX] += 1
    nx_ = bs.count[_NX]
    bs.lab[b] = 0
    bs.side[b] = _OUTER
    bs.match[b] = bs.match[lca]
    ln = 0
    bs.flower[b, ln] = lca
    ln += 1
    x = u
    while x != lca:
        y = bs.st[bs.match[x]]
        bs.flower[b, ln] = x
        bs.flower[b, ln + 1] = y
        ln += 2
        _q_push(y, bs)
        x = bs.st[bs.pa[y]]
    i, j = 1, ln - 1
    while i < j:
        bs.flower[b, i], bs.flower[b, j] = bs.flower[b, j], bs.flower[b, i]
        i += 1
        j -= 1
    x = v
    while x != lca:
        y = bs.st[bs.match[x]]
        bs.flower[b, ln] = x
        bs.flower[b, ln + 1] = y
        ln += 2
        _q_push(y, bs)
        x = bs.st[bs.pa[y]]
    bs.flower_len[b] = ln
    _set_st(b, b, bs)
    for x in range(1, nx_ + 1):
        bs.g[b, x, 2] = 0
        bs.g[x, b, 2] = 0
    for x in range(1, n + 1):
        bs.flower_from[b, x] = 0
    for k in range(ln):
        xs = bs.flower[b, k]
        for x in range(1, nx_ + 1):
            # keep, towards every other id, the tightest real edge out of the new blossom
            if bs.g[xs, x, 2] > 0 and (
                bs.g[b, x, 2] == 0 or _slack_of(xs, x, bs) < _slack_of(b, x, bs)
            ):
                for r in range(3):
                    bs.g[b, x, r] = bs.g[xs, x, r]
                    bs.g[x, b, r] = bs.g[x, xs, r]
        for x in range(1, n + 1):
            if bs.flower_from[xs, x] != 0:
                bs.flower_from[b, x] = xs
    _set_slack(b, bs)


@no_refcount
def _expand_blossom(b, bs):
    """Expand inner blossom ``b`` (dual zero), relabelling the path through it in the tree."""
    ln = bs.flower_len[b]
    for k in range(ln):
        _set_st(bs.flower[b, k], bs.flower[b, k], bs)
    xr = bs.flower_from[b, bs.g[b, bs.pa[b], 0]]
    pr = _get_pr(b, xr, bs)
    for i in range(0, pr, 2):
        xs = bs.flower[b, i]
        xns = bs.flower[b, i + 1]
        bs.pa[xs] = bs.g[xns, xs, 0]
        bs.side[xs] = _INNER
        bs.side[xns] = _OUTER
        bs.slack[xs] = 0
        _set_slack(xns, bs)
        _q_push(xns, bs)
    bs.side[xr] = _INNER
    bs.pa[xr] = bs.pa[b]
    for i in range(pr + 1, ln):
        xs = bs.flower[b, i]
        bs.side[xs] = _FREE
        _set_slack(xs, bs)
    bs.st[b] = 0


@no_refcount
def _on_found_edge(eu, ev, bs):
    """Grow the forest along the tight edge (eu, ev); True if it augmented the matching."""
    u = bs.st[eu]
    v = bs.st[ev]
    if bs.side[v] == _FREE:
        if bs.match[v] == 0:
            # an exposed id whose base has dual zero: the path to it pays
            _augment(u, v, bs)
            _augment(v, u, bs)
            return True
        bs.pa[v] = eu
        bs.side[v] = _INNER
        nu = bs.st[bs.match[v]]
        bs.slack[v] = 0
        bs.slack[nu] = 0
        bs.side[nu] = _OUTER
        _q_push(nu, bs)
    elif bs.side[v] == _OUTER:
        lca = _get_lca(u, v, bs)
        if lca == 0:
            _augment(u, v, bs)
            _augment(v, u, bs)
            return True
        _add_blossom(u, lca, v, bs)
    return False




@no_refcount
def _plant_forest(bs):
    """Start a phase: every exposed top-level id of positive base dual is an outer root."""
    n = bs.n
    nx_ = bs.count[_NX]
    for x in range(1, nx_ + 1):
        bs.side[x] = _FREE
        bs.slack[x] = 0
    bs.count[_QH] = 0
    bs.count[_QT] = 0
    for x in range(1, nx_ + 1):
        if bs.st[x] == x and bs.match[x] == 0:
            bv = x
            while bv > n:
                bv = bs.flower[bv, 0]
            if bs.lab[bv] == 0:
                continue
            bs.pa[x] = 0
            bs.side[x] = _OUTER
            _q_push(x, bs)
    return bs.count[_QT] != 0


@no_refcount
def _scan_queue(bs):
    """Grow the forest from the queued outer vertices along tight edges; True if it augmented.

    The neighbours of ``u`` are ``adj[adj_start[u]:adj_start[u + 1]]`` with weights ``adj_w``,
    read in order so the scan does not touch the large ``g``.
    """
    while bs.count[_QH] < bs.count[_QT]:
        u = bs.queue[bs.count[_QH]]
        bs.count[_QH] += 1
        stu = bs.st[u]
        if bs.side[stu] == _INNER:
            continue
        # Queued ids are vertices, and the stored edge between two vertices is the edge
        # itself: its slack needs no lookup through g.
        lab_u = bs.lab[u]
        for k in range(bs.adj_start[u], bs.adj_start[u + 1]):
            v = bs.adj[k]
            w = bs.adj_w[k]
            x = bs.st[v]
            if x == stu:
                continue
            sl = lab_u + bs.lab[v] - 2 * w
            if sl == 0:
                if _on_found_edge(u, v, bs):
                    return True
                stu = bs.st[u]
            elif x == v:
                s0 = bs.slack[v]
                if s0 == 0 or sl < _slack_of(s0, v, bs):
                    bs.slack[v] = u
            else:
                _update_slack(u, x, bs)
    return False


@no_refcount
def _dual_step(bs):
    """Change the duals by the largest step that keeps them feasible (Galil's delta).

    Returns:
        the outer vertex whose dual reached zero first (it may stay exposed), else 0.
    """
    n = bs.n
    nx_ = bs.count[_NX]
    d = np.int64(1) << 62
    for b in range(n + 1, nx_ + 1):
        if bs.st[b] == b and bs.side[b] == _INNER:
            d = min(d, bs.lab[b] // 2)
    for x in range(1, nx_ + 1):
        s0 = bs.slack[x]
        if bs.st[x] == x and s0 != 0:
            if bs.side[x] == _FREE:
                d = min(d, _slack_of(s0, x, bs))
            elif bs.side[x] == _OUTER:
                d = min(d, _slack_of(s0, x, bs) // 2)
    zero = 0
    for u in range(1, n + 1):
        if bs.side[bs.st[u]] == _OUTER and bs.lab[u] <= d:
            d = bs.lab[u]
            zero = u
    for u in range(1, n + 1):
        su = bs.side[bs.st[u]]
        if su == _OUTER:
            bs.lab[u] -= d
        elif su == _INNER:
            bs.lab[u] += d
    for b in range(n + 1, nx_ + 1):
        if bs.st[b] == b:
            if bs.side[b] == _OUTER:
                bs.lab[b] += 2 * d
            elif bs.side[b] == _INNER:
                bs.lab[b] -= 2 * d
    return zero


@no_refcount
def _take_tight_edges(bs):
    """After a dual step: follow the least-slack edges that became tight; True if augmented."""
    bs.count[_QH] = 0
    bs.count[_QT] = 0
    for x in range(1, bs.count[_NX] + 1):
        s0 = bs.slack[x]
        tight = bs.st[x] == x and s0 != 0 and bs.st[s0] != x and _slack_of(s0, x, bs) == 0
        if tight and _on_found_edge(bs.g[s0, x, 0], bs.g[s0, x, 1], bs):
            return True
    return False


@no_refcount
def _search(bs):
    """One primal-dual phase: True if the matching grew, False if it is optimal."""
    if not _plant_forest(bs):
        return False
    while True:
        if _scan_queue(bs):
            return True
        zero = _dual_step(bs)
        if zero:
            # An outer vertex's dual reached zero before any other event: it may stay exposed,
            # so the alternating path from it to its root flips and the root gets matched.
            _expose(bs.st[zero], zero, bs)
            return True
        if _take_tight_edges(bs):
            return True
        for b in range(bs.n + 1, bs.count[_NX] + 1):
            if bs.st[b] == b and bs.side[b] == _INNER and bs.lab[b] == 0:
                _expand_blossom(b, bs)


@njit(cache=True, nogil=True)
def workspace_size(n):
    """int64 entries of the work space :func:`blossom_mate_in` needs for ``n`` vertices."""
    m = 2 * n + 1
    # g, then lab..flower_len, flower_from, flower, queue, stack, pair_stack (m-sized rows),
    # then cycle and adj_start, then adj and adj_w
    return 3 * m * m + m * (8 + (n + 1) + (n + 2) + 8 + 4 + 8) + 2 * (n + 2) + 2 * n * n


@njit(cache=True, nogil=True)
def _carve(n, ws):
    """The :data:`BlossomState` of ``n`` vertices as views into the work space ``ws``."""
    m = 2 * n + 1
    o = 0
    g = ws[o : o + 3 * m * m].reshape((m, m, 3))
    o += 3 * m * m
    rows = ws[o : o + 8 * m].reshape((8, m))
    o += 8 * m
    flower_from = ws[o : o + m * (n + 1)].reshape((m, n + 1))
    o += m * (n + 1)
    flower = ws[o : o + m * (n + 2)].reshape((m, n + 2))
    o += m * (n + 2)
    queue = ws[o : o + 8 * m]
    o += 8 * m
    stack = ws[o : o + 4 * m]
    o += 4 * m
    pair_stack = ws[o : o + 8 * m].reshape((4 * m, 2))
    o += 8 * m
    cycle = ws[o : o + n + 2]
    o += n + 2
    adj_start = ws[o : o + n + 2]
    o += n + 2
    adj = ws[o : o + n * n]
    o += n * n
    adj_w = ws[o : o + n * n]
    rows[:] = 0
    return BlossomState(
        n, g, rows[0], rows[1], rows[2], rows[3], rows[4], rows[5], rows[6], rows[7],
        flower_from, flower, queue, stack, pair_stack, cycle, adj_start, adj, adj_w,
        np.zeros(4, np.int64),
    )


@no_refcount
def _load_graph(bs, wint):
    """Write the vertex block of ``g``, the adjacency lists, and every id as its own blossom."""
    n = bs.n
    # Only the vertex block of g needs a value now: a blossom's row and column are written
    # when it is formed, before anything reads them.
    for i in range(1, n + 1):
        for j in range(1, n + 1):
            bs.g[i, j, 0] = i
            bs.g[i, j, 1] = j
            bs.g[i, j, 2] = wint[i - 1, j - 1]
    # vertex rows of flower_from are zero but for flower_from[v, v]; a blossom's row is
    # written when it is formed
    bs.flower_from[: n + 1, :] = 0
    for u in range(1, n + 1):
        bs.st[u] = u
        bs.flower_from[u, u] = u
    bs.count[_NX] = n
    bs.adj_start[:] = 0
    for i in range(1, n + 1):
        bs.adj_start[i + 1] = bs.adj_start[i]
        for j in range(1, n + 1):
            if wint[i - 1, j - 1] > 0:
                bs.adj[bs.adj_start[i + 1]] = j
                bs.adj_w[bs.adj_start[i + 1]] = wint[i - 1, j - 1]
                bs.adj_start[i + 1] += 1


@njit(cache=True, nogil=True)
def _jump_start(bs, wint):
    """Duals and matching from the optimal fractional matching (:func:`fractional_start`).

    Every cycle of the assignment is matched alternately; an odd one leaves its vertex of least
    dual exposed, the nearest to dual zero.
    """
    n = bs.n
    sigma, lab = fractional_start(n, wint)
    for u in range(1, n + 1):
        bs.lab[u] = lab[u - 1]
    seen = np.zeros(n, np.bool_)
    for u0 in range(n):
        if seen[u0]:
            continue
        k = 0
        u = u0
        while not seen[u]:
            seen[u] = True
            bs.cycle[k] = u
            k += 1
            u = sigma[u]
        r = 0
        if k % 2:
            for i in range(1, k):
                if lab[bs.cycle[i]] < lab[bs.cycle[r]]:
                    r = i
        off = r + 1 if k % 2 else 0
        for i in range(0, k - 1, 2):
            a, b = bs.cycle[(off + i) % k], bs.cycle[(off + i + 1) % k]
            bs.match[a + 1] = b + 1
            bs.match[b + 1] = a + 1


@njit(cache=True, nogil=True)
def blossom_mate(nv, wint):
    """Exact maximum-weight matching of a dense graph; see :func:`blossom_mate_in`."""
    return blossom_mate_in(nv, wint, np.empty(workspace_size(nv), np.int64))


@njit(cache=True, nogil=True)
def blossom_mate_in(nv, wint, ws):
    """Exact maximum-weight matching (not necessarily perfect) of a dense graph.

    Args:
        nv: number of vertices.
        wint: ``(nv, nv)`` int64 symmetric even weights, > 0 on edges and 0 where there is
            none; keep ``nv * max(wint)`` below 2^58 so that the potentials of the fractional
            start stay well inside int64.
        ws: int64 work space of at least :func:`workspace_size` ``(nv)`` entries, any content
            (reused across calls: a large fresh allocation costs its page faults every time).

    Returns:
        ``(nv,)`` int64 partner of every vertex, -1 where unmatched.
    """
    bs = _carve(nv, ws)
    _load_graph(bs, wint)
    _jump_start(bs, wint)
    # Phases are sequential: each augmentation changes the duals the next phase starts from.
    while _search(bs):
        pass
    res = np.full(nv, -1, np.int64)
    for u in range(1, nv + 1):
        if bs.match[u] != 0:
            res[u - 1] = bs.match[u] - 1
    return res


@njit(cache=True, nogil=True)
def match_component(nv, verts, edges, ne, graph, lpos, matched, ws, ws2):
    """Exact maximum-weight matching of one component of a float-weighted graph.

    Weights are scaled to integers up to 2^47 relative to the component's heaviest edge (which
    keeps the potentials of the fractional start, at most ``nv`` times the largest cost, below
    2^59 up to 2048 vertices), so two matchings whose weights differ by less than ~1.4e-14 of it
    may be confused.

    Args:
        nv: vertices of the component, listed in ``verts[:nv]``.
        verts: vertex ids of the component (the numbering of ``graph``).
        edges: edge ids of the component, ``edges[:ne]``.
        ne: number of edges of the component.
        graph: :data:`qsatnet.matching.EdgeList` of the whole graph.
        lpos: ``(n_vertices,)`` int64 scratch (position of a vertex in ``verts``).
        matched: ``(n_edges,)`` bool, set True on the matched edges of the component.
        ws, ws2: int64 work spaces of at least :func:`workspace_size` ``(nv)`` and ``2 nv^2``
            entries.
    """
    for j in range(nv):
        lpos[verts[j]] = j
    wtop = 0.0
    for k in range(ne):
        wtop = max(wtop, graph.w[edges[k]])
    wint = ws2[: nv * nv].reshape((nv, nv))
    wint[:] = 0
    eid = ws2[nv * nv : 2 * nv * nv].reshape((nv, nv))
    for k in range(ne):
        p = edges[k]
        i, j = lpos[graph.u[p]], lpos[graph.v[p]]
        wi = 2 * max(np.int64(1), np.int64(np.rint(graph.w[p] / wtop * 2.0**46)))
        wint[i, j] = wi
        wint[j, i] = wi
        eid[i, j] = p
        eid[j, i] = p
    mate = blossom_mate_in(nv, wint, ws)
    for i in range(nv):
        if mate[i] > i:
            matched[eid[i, mate[i]]] = True
