"""Maximum-weight matching of a dense graph by Edmonds' blossom method."""

from __future__ import annotations

import numpy as np
from numba import njit

from qsatnet.matching.fractional import _fractional_start

# rows of the integer state array of the blossom matcher
_LAB, _MATE, _SLACK, _ST, _PA, _SIDE, _VIS, _FLEN = 0, 1, 2, 3, 4, 5, 6, 7
# counters: number of ids in use, lca stamp, queue head, queue tail
_NX, _STAMP, _QH, _QT = 0, 1, 2, 3
_FREE, _OUTER, _INNER = -1, 0, 1


@njit(cache=True, nogil=True)
def _slack_of(G, I, a, b):
    """Reduced cost 2 * (dual sum - weight) of the edge stored for the pair of ids (a, b)."""
    return I[_LAB, G[a, b, 0]] + I[_LAB, G[a, b, 1]] - 2 * G[a, b, 2]


@njit(cache=True, nogil=True)
def _q_push(x, n, I, FL, Q, C, STK):
    """Queue every vertex inside blossom (or vertex) ``x``."""
    sp = 1
    STK[0] = x
    while sp:
        sp -= 1
        y = STK[sp]
        if y <= n:
            Q[C[_QT]] = y
            C[_QT] += 1
        else:
            for k in range(I[_FLEN, y]):
                STK[sp] = FL[y, k]
                sp += 1


@njit(cache=True, nogil=True)
def _set_st(x, b, n, I, FL, STK):
    """Make ``b`` the top-level blossom of everything inside ``x``."""
    sp = 1
    STK[0] = x
    while sp:
        sp -= 1
        y = STK[sp]
        I[_ST, y] = b
        if y > n:
            for k in range(I[_FLEN, y]):
                STK[sp] = FL[y, k]
                sp += 1


@njit(cache=True, nogil=True)
def _update_slack(u, x, G, I):
    s0 = I[_SLACK, x]
    if s0 == 0 or _slack_of(G, I, u, x) < _slack_of(G, I, s0, x):
        I[_SLACK, x] = u


@njit(cache=True, nogil=True)
def _set_slack(x, n, G, I):
    I[_SLACK, x] = 0
    for u in range(1, n + 1):
        if G[u, x, 2] > 0 and I[_ST, u] != x and I[_SIDE, I[_ST, u]] == _OUTER:
            _update_slack(u, x, G, I)


@njit(cache=True, nogil=True)
def _get_pr(b, xr, I, FL):
    """Position of sub-blossom ``xr`` in the cycle of ``b``, reorienting so it is even."""
    ln = I[_FLEN, b]
    pr = 0
    while FL[b, pr] != xr:
        pr += 1
    if pr % 2 == 1:
        i, j = 1, ln - 1
        while i < j:
            FL[b, i], FL[b, j] = FL[b, j], FL[b, i]
            i += 1
            j -= 1
        return ln - pr
    return pr


@njit(cache=True, nogil=True)
def _set_match(u0, v0, n, G, I, FF, FL, STK2, TMP):
    """Match id ``u0`` along its stored edge to ``v0``, re-pairing inside blossoms."""
    sp = 1
    STK2[0, 0] = u0
    STK2[0, 1] = v0
    while sp:
        sp -= 1
        u = STK2[sp, 0]
        v = STK2[sp, 1]
        I[_MATE, u] = G[u, v, 1]
        if u > n:
            xr = FF[u, G[u, v, 0]]
            pr = _get_pr(u, xr, I, FL)
            for i in range(pr):
                STK2[sp, 0] = FL[u, i]
                STK2[sp, 1] = FL[u, i ^ 1]
                sp += 1
            STK2[sp, 0] = xr
            STK2[sp, 1] = v
            sp += 1
            _rotate(u, pr, I, FL, TMP)


@njit(cache=True, nogil=True)
def _rotate(b, pr, I, FL, TMP):
    """Rotate the cycle of blossom ``b`` so that its sub-blossom at position ``pr`` comes first."""
    ln = I[_FLEN, b]
    for i in range(ln):
        TMP[i] = FL[b, (i + pr) % ln]
    for i in range(ln):
        FL[b, i] = TMP[i]


@njit(cache=True, nogil=True)
def _augment(u, v, n, G, I, FF, FL, STK2, TMP):
    while True:
        xnv = I[_ST, I[_MATE, u]]
        _set_match(u, v, n, G, I, FF, FL, STK2, TMP)
        if xnv == 0:
            return
        w = I[_ST, I[_PA, xnv]]
        _set_match(xnv, w, n, G, I, FF, FL, STK2, TMP)
        u, v = w, xnv


@njit(cache=True, nogil=True)
def _expose(x, tv, n, G, I, FF, FL, STK2, TMP):
    """Leave vertex ``tv`` exposed: make it the base of its top-level id ``x`` and flip the path
    from ``x`` to the root of its tree, whose root gets matched."""
    xnv = I[_ST, I[_MATE, x]]
    b = x
    while True:
        I[_MATE, b] = 0
        if b <= n:
            break
        xr = FF[b, tv]
        pr = _get_pr(b, xr, I, FL)
        for i in range(pr):
            _set_match(FL[b, i], FL[b, i ^ 1], n, G, I, FF, FL, STK2, TMP)
        _rotate(b, pr, I, FL, TMP)
        b = xr
    if xnv != 0:
        w = I[_ST, I[_PA, xnv]]
        _set_match(xnv, w, n, G, I, FF, FL, STK2, TMP)
        _augment(w, xnv, n, G, I, FF, FL, STK2, TMP)


@njit(cache=True, nogil=True)
def _get_lca(u, v, I, C):
    C[_STAMP] += 1
    t = C[_STAMP]
    while u != 0 or v != 0:
        if u != 0:
            if I[_VIS, u] == t:
                return u
            I[_VIS, u] = t
            u = I[_ST, I[_MATE, u]]
            if u != 0:
                u = I[_ST, I[_PA, u]]
        u, v = v, u
    return 0


@njit(cache=True, nogil=True)
def _add_blossom(u, lca, v, n, G, I, FF, FL, Q, C, STK):
    b = n + 1
    while b <= C[_NX] and I[_ST, b] != 0:
        b += 1
    if b > C[_NX]:
        C[_NX] += 1
    nx_ = C[_NX]
    I[_LAB, b] = 0
    I[_SIDE, b] = _OUTER
    I[_MATE, b] = I[_MATE, lca]
    ln = 0
    FL[b, ln] = lca
    ln += 1
    x = u
    while x != lca:
        y = I[_ST, I[_MATE, x]]
        FL[b, ln] = x
        FL[b, ln + 1] = y
        ln += 2
        _q_push(y, n, I, FL, Q, C, STK)
        x = I[_ST, I[_PA, y]]
    i, j = 1, ln - 1
    while i < j:
        FL[b, i], FL[b, j] = FL[b, j], FL[b, i]
        i += 1
        j -= 1
    x = v
    while x != lca:
        y = I[_ST, I[_MATE, x]]
        FL[b, ln] = x
        FL[b, ln + 1] = y
        ln += 2
        _q_push(y, n, I, FL, Q, C, STK)
        x = I[_ST, I[_PA, y]]
    I[_FLEN, b] = ln
    _set_st(b, b, n, I, FL, STK)
    for x in range(1, nx_ + 1):
        G[b, x, 2] = 0
        G[x, b, 2] = 0
    for x in range(1, n + 1):
        FF[b, x] = 0
    for k in range(ln):
        xs = FL[b, k]
        for x in range(1, nx_ + 1):
            # keep, towards every other id, the tightest real edge out of the new blossom
            if G[xs, x, 2] > 0 and (
                G[b, x, 2] == 0 or _slack_of(G, I, xs, x) < _slack_of(G, I, b, x)
            ):
                for r in range(3):
                    G[b, x, r] = G[xs, x, r]
                    G[x, b, r] = G[x, xs, r]
        for x in range(1, n + 1):
            if FF[xs, x] != 0:
                FF[b, x] = xs
    _set_slack(b, n, G, I)


@njit(cache=True, nogil=True)
def _expand_blossom(b, n, G, I, FF, FL, Q, C, STK):
    ln = I[_FLEN, b]
    for k in range(ln):
        _set_st(FL[b, k], FL[b, k], n, I, FL, STK)
    xr = FF[b, G[b, I[_PA, b], 0]]
    pr = _get_pr(b, xr, I, FL)
    for i in range(0, pr, 2):
        xs = FL[b, i]
        xns = FL[b, i + 1]
        I[_PA, xs] = G[xns, xs, 0]
        I[_SIDE, xs] = _INNER
        I[_SIDE, xns] = _OUTER
        I[_SLACK, xs] = 0
        _set_slack(xns, n, G, I)
        _q_push(xns, n, I, FL, Q, C, STK)
    I[_SIDE, xr] = _INNER
    I[_PA, xr] = I[_PA, b]
    for i in range(pr + 1, ln):
        xs = FL[b, i]
        I[_SIDE, xs] = _FREE
        _set_slack(xs, n, G, I)
    I[_ST, b] = 0


@njit(cache=True, nogil=True)
def _on_found_edge(eu, ev, n, G, I, FF, FL, Q, C, STK, STK2, TMP):
    """Grow the forest along the tight edge (eu, ev); True if it augmented the matching."""
    u = I[_ST, eu]
    v = I[_ST, ev]
    if I[_SIDE, v] == _FREE:
        if I[_MATE, v] == 0:
            # an exposed id whose base has dual zero: the path to it pays
            _augment(u, v, n, G, I, FF, FL, STK2, TMP)
            _augment(v, u, n, G, I, FF, FL, STK2, TMP)
            return True
        I[_PA, v] = eu
        I[_SIDE, v] = _INNER
        nu = I[_ST, I[_MATE, v]]
        I[_SLACK, v] = 0
        I[_SLACK, nu] = 0
        I[_SIDE, nu] = _OUTER
        _q_push(nu, n, I, FL, Q, C, STK)
    elif I[_SIDE, v] == _OUTER:
        lca = _get_lca(u, v, I, C)
        if lca == 0:
            _augment(u, v, n, G, I, FF, FL, STK2, TMP)
            _augment(v, u, n, G, I, FF, FL, STK2, TMP)
            return True
        _add_blossom(u, lca, v, n, G, I, FF, FL, Q, C, STK)
    return False


@njit(cache=True, nogil=True)
def _search(n, G, I, FF, FL, Q, C, STK, STK2, TMP, ADJ0, ADJ, ADJW):
    """One primal-dual phase: True if the matching grew, False if it is optimal.

    ``ADJ[ADJ0[u]:ADJ0[u + 1]]`` are the neighbours of vertex ``u`` (ids 1..n), ``ADJW`` the
    weights of those edges (read in order, so the scan does not touch the large ``G``).
    """
    nx_ = C[_NX]
    for x in range(1, nx_ + 1):
        I[_SIDE, x] = _FREE
        I[_SLACK, x] = 0
    C[_QH] = 0
    C[_QT] = 0
    for x in range(1, nx_ + 1):
        if I[_ST, x] == x and I[_MATE, x] == 0:
            bv = x
            while bv > n:
                bv = FL[bv, 0]
            if I[_LAB, bv] == 0:
                continue
            I[_PA, x] = 0
            I[_SIDE, x] = _OUTER
            _q_push(x, n, I, FL, Q, C, STK)
    if C[_QT] == 0:
        return False
    while True:
        while C[_QH] < C[_QT]:
            u = Q[C[_QH]]
            C[_QH] += 1
            stu = I[_ST, u]
            if I[_SIDE, stu] == _INNER:
                continue
            # Queued ids are vertices, and the stored edge between two vertices is the edge
            # itself: its slack needs no lookup through G.
            lab_u = I[_LAB, u]
            for k in range(ADJ0[u], ADJ0[u + 1]):
                v = ADJ[k]
                w = ADJW[k]
                x = I[_ST, v]
                if x == stu:
                    continue
                sl = lab_u + I[_LAB, v] - 2 * w
                if sl == 0:
                    if _on_found_edge(u, v, n, G, I, FF, FL, Q, C, STK, STK2, TMP):
                        return True
                    stu = I[_ST, u]
                elif x == v:
                    s0 = I[_SLACK, v]
                    if s0 == 0 or sl < _slack_of(G, I, s0, v):
                        I[_SLACK, v] = u
                else:
                    _update_slack(u, x, G, I)
        nx_ = C[_NX]
        d = np.int64(1) << 62
        for b in range(n + 1, nx_ + 1):
            if I[_ST, b] == b and I[_SIDE, b] == _INNER:
                d = min(d, I[_LAB, b] // 2)
        for x in range(1, nx_ + 1):
            s0 = I[_SLACK, x]
            if I[_ST, x] == x and s0 != 0:
                if I[_SIDE, x] == _FREE:
                    d = min(d, _slack_of(G, I, s0, x))
                elif I[_SIDE, x] == _OUTER:
                    d = min(d, _slack_of(G, I, s0, x) // 2)
        zero = 0
        for u in range(1, n + 1):
            if I[_SIDE, I[_ST, u]] == _OUTER and I[_LAB, u] <= d:
                d = I[_LAB, u]
                zero = u
        for u in range(1, n + 1):
            su = I[_SIDE, I[_ST, u]]
            if su == _OUTER:
                I[_LAB, u] -= d
            elif su == _INNER:
                I[_LAB, u] += d
        for b in range(n + 1, nx_ + 1):
            if I[_ST, b] == b:
                if I[_SIDE, b] == _OUTER:
                    I[_LAB, b] += 2 * d
                elif I[_SIDE, b] == _INNER:
                    I[_LAB, b] -= 2 * d
        if zero:
            # An outer vertex's dual reached zero before any other event: it may stay exposed,
            # so the alternating path from it to its root flips and the root gets matched.
            _expose(I[_ST, zero], zero, n, G, I, FF, FL, STK2, TMP)
            return True
        C[_QH] = 0
        C[_QT] = 0
        for x in range(1, nx_ + 1):
            s0 = I[_SLACK, x]
            tight = I[_ST, x] == x and s0 != 0 and I[_ST, s0] != x and _slack_of(G, I, s0, x) == 0
            if tight and _on_found_edge(
                G[s0, x, 0], G[s0, x, 1], n, G, I, FF, FL, Q, C, STK, STK2, TMP
            ):
                return True
        for b in range(n + 1, C[_NX] + 1):
            if I[_ST, b] == b and I[_SIDE, b] == _INNER and I[_LAB, b] == 0:
                _expand_blossom(b, n, G, I, FF, FL, Q, C, STK)


@njit(cache=True, nogil=True)
def _workspace_size(n):
    """int64 entries of the work space :func:`_blossom_mate_in` needs for ``n`` vertices."""
    m = 2 * n + 1
    # G, then I, FF, FL, Q, STK, STK2 (m-sized rows), then TMP and ADJ0, then ADJ and ADJW
    return 3 * m * m + m * (8 + (n + 1) + (n + 2) + 8 + 4 + 8) + 2 * (n + 2) + 2 * n * n


@njit(cache=True, nogil=True)
def _blossom_mate(nv, wint):
    """Exact maximum-weight matching of a dense graph; see :func:`_blossom_mate_in`."""
    return _blossom_mate_in(nv, wint, np.empty(_workspace_size(nv), np.int64))


@njit(cache=True, nogil=True)
def _blossom_mate_in(nv, wint, ws):
    """Exact maximum-weight matching (not necessarily perfect) of a dense graph.

    Edmonds' primal-dual blossom method in integer arithmetic, O(nv^3), started from an optimal
    fractional matching (:func:`_fractional_start`): the duals are already optimal for the
    relaxation and only one vertex per odd cycle of it starts exposed. Since exposed vertices then
    start with different duals, a phase also ends when the dual of any outer vertex reaches zero:
    that vertex is left exposed and the path from it to its tree's root flips, so every phase
    leaves one exposed vertex of positive dual fewer, and none is left at the optimum.

    Args:
        nv: number of vertices.
        wint: ``(nv, nv)`` int64 symmetric even weights, > 0 on edges and 0 where there is
            none; keep ``nv * max(wint)`` below 2^58 so that the potentials of the fractional
            start stay well inside int64.
        ws: int64 work space of at least :func:`_workspace_size` ``(nv)`` entries, any content
            (reused across calls: a large fresh allocation costs its page faults every time).

    Returns:
        ``(nv,)`` int64 partner of every vertex, -1 where unmatched.
    """
    n = nv
    m = 2 * n + 1  # ids: 0 = none, 1..n vertices, n+1..2n blossoms
    o = 0
    # Stored edge (u, v, w) between two ids. Only the vertex block needs a value now: a
    # blossom's row and column are written when it is formed, before anything reads them.
    G = ws[o : o + 3 * m * m].reshape((m, m, 3))
    o += 3 * m * m
    for i in range(1, n + 1):
        for j in range(1, n + 1):
            G[i, j, 0] = i
            G[i, j, 1] = j
            G[i, j, 2] = wint[i - 1, j - 1]
    I = ws[o : o + 8 * m].reshape((8, m))
    o += 8 * m
    I[:] = 0
    # FF[b, v]: the sub-blossom of b holding vertex v; vertex rows are zero but for FF[v, v],
    # a blossom's row is written when it is formed
    FF = ws[o : o + m * (n + 1)].reshape((m, n + 1))
    o += m * (n + 1)
    FF[: n + 1, :] = 0
    FL = ws[o : o + m * (n + 2)].reshape((m, n + 2))
    o += m * (n + 2)
    Q = ws[o : o + 8 * m]
    o += 8 * m
    STK = ws[o : o + 4 * m]
    o += 4 * m
    STK2 = ws[o : o + 8 * m].reshape((4 * m, 2))
    o += 8 * m
    TMP = ws[o : o + n + 2]
    o += n + 2
    ADJ0 = ws[o : o + n + 2]
    o += n + 2
    ADJ = ws[o : o + n * n]
    o += n * n
    ADJW = ws[o : o + n * n]
    C = np.zeros(4, np.int64)
    for u in range(1, n + 1):
        I[_ST, u] = u
        FF[u, u] = u
    # Jump start from the optimum of the fractional relaxation (see _fractional_start).
    sigma, lab = _fractional_start(n, wint)
    for u in range(1, n + 1):
        I[_LAB, u] = lab[u - 1]
    seen = np.zeros(n, np.bool_)
    for u0 in range(n):
        if seen[u0]:
            continue
        # walk the cycle of sigma through u0; match every other edge of it, leaving the first
        # vertex of an odd cycle exposed
        k = 0
        u = u0
        while not seen[u]:
            seen[u] = True
            TMP[k] = u
            k += 1
            u = sigma[u]
        r = 0
        if k % 2:
            # leave the vertex of least dual exposed: it is the nearest to dual zero
            for i in range(1, k):
                if lab[TMP[i]] < lab[TMP[r]]:
                    r = i
        off = r + 1 if k % 2 else 0
        for i in range(0, k - 1, 2):
            a, b = TMP[(off + i) % k], TMP[(off + i + 1) % k]
            I[_MATE, a + 1] = b + 1
            I[_MATE, b + 1] = a + 1
    C[_NX] = n
    ADJ0[:] = 0
    for i in range(1, n + 1):
        ADJ0[i + 1] = ADJ0[i]
        for j in range(1, n + 1):
            if wint[i - 1, j - 1] > 0:
                ADJ[ADJ0[i + 1]] = j
                ADJW[ADJ0[i + 1]] = wint[i - 1, j - 1]
                ADJ0[i + 1] += 1
    # Phases are sequential: each augmentation changes the duals the next phase starts from.
    while _search(n, G, I, FF, FL, Q, C, STK, STK2, TMP, ADJ0, ADJ, ADJW):
        pass
    res = np.full(n, -1, np.int64)
    for u in range(1, n + 1):
        if I[_MATE, u] != 0:
            res[u - 1] = I[_MATE, u] - 1
    return res


@njit(cache=True, nogil=True)
def _dense_blossom(nv, verts, edges, ne, ua, ub, pw, lpos, matched, ws, ws2):
    """Exact maximum-weight matching of one mid-size component with :func:`_blossom_mate_in`.

    Weights are scaled to integers up to 2^47 relative to the component's heaviest edge (which
    keeps the potentials of the fractional start, at most ``nv`` times the largest cost, below
    2^59 up to 2048 stations), so two matchings whose weights differ by less than ~1.4e-14 of it
    may be confused. ``ws`` and ``ws2`` are int64 work spaces of at least
    ``_workspace_size(nv)`` and ``2 nv^2`` entries.
    """
    for j in range(nv):
        lpos[verts[j]] = j
    wtop = 0.0
    for k in range(ne):
        wtop = max(wtop, pw[edges[k]])
    wint = ws2[: nv * nv].reshape((nv, nv))
    wint[:] = 0
    eid = ws2[nv * nv : 2 * nv * nv].reshape((nv, nv))
    for k in range(ne):
        p = edges[k]
        i, j = lpos[ua[p]], lpos[ub[p]]
        wi = 2 * max(np.int64(1), np.int64(np.rint(pw[p] / wtop * 2.0**46)))
        wint[i, j] = wi
        wint[j, i] = wi
        eid[i, j] = p
        eid[j, i] = p
    mate = _blossom_mate_in(nv, wint, ws)
    for i in range(nv):
        if mate[i] > i:
            matched[eid[i, mate[i]]] = True
