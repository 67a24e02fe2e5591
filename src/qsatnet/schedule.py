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
from numba import njit

from qsatnet.errors import QsatnetError

SCHEDULERS = ("greedy-backoff", "global-greedy", "exact")

# A component of up to this many stations is matched by the subset DP (2^k * k steps: ~10 us at
# 10, ~0.2 ms at 14); larger ones go to the blossom matcher, faster from about 11 stations on.
_DP_MAX_STATIONS = 10

# Up to this many stations a component goes to the compiled dense blossom matcher (O(k^3) time,
# 24 (2k + 1)^2 bytes of state: 216 MB at 1500); larger ones to rustworkx. With its fractional
# start the compiled matcher is ~4x faster than rustworkx even at ~600 stations.
_BLOSSOM_MAX_STATIONS = 1500

# global-greedy sorts a busy sample's links in slices of about this many, fastest first.
_GG_SLICE = 4096

_HASH_MULT = np.uint64(11400714819323198485)  # 2^64 / golden ratio: Fibonacci hashing

# Sample status written by the compiled pass.
_DONE = 0
_SUSPENDED = 1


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
        return _greedy_backoff(*args)[0]
    if method == "global-greedy":
        return _global_greedy(*args)
    return _exact(*args)


def greedy_backoff_with_stats(offsets, sat, sta_a, sta_b, rate, n_sat, n_sta):
    """``greedy-backoff`` schedule plus how it was reached (for benchmarks and diagnostics).

    Args:
        offsets, sat, sta_a, sta_b, rate, n_sat, n_sta: as for :func:`schedule`.

    Returns:
        ``(mask, rounds, fallback)``: ``(n_links,)`` bool scheduled links; ``(n_samples,)`` int32
        rounds that assigned at least one link; ``(n_samples,)`` bool, True where a component was
        too large for the compiled matching and went to rustworkx.
    """
    return _greedy_backoff(*_check_inputs(offsets, sat, sta_a, sta_b, rate, n_sat, n_sta))


# --------------------------------------------------------------------------------------------
# greedy-backoff: compiled pass


@njit(cache=True, nogil=True)
def _slot(keys, key, shift):
    """Open-addressing slot of ``key`` (its own, or the empty one where it would go)."""
    mask = keys.shape[0] - 1
    h = np.int64((np.uint64(key) * _HASH_MULT) >> shift)
    while keys[h] != -1 and keys[h] != key:
        h = (h + 1) & mask
    return h


@njit(cache=True, nogil=True)
def _dp_matching(nv, verts, edges, ne, ua, ub, pw, lpos, wmat, emat, f, choice, low, nbr, matched):
    """Exact maximum-weight matching of one small component by DP over station subsets.

    ``f[m]`` is the best matching inside the station subset ``m``; its lowest station is either
    left unmatched or matched to a neighbour in ``m``. Ties keep the lowest station unmatched, so
    the result is deterministic. ``low[m]`` is the lowest set bit of ``m``; ``nbr`` is scratch
    for the neighbour bit masks.
    """
    for j in range(nv):
        lpos[verts[j]] = j
        nbr[j] = 0
    for k in range(ne):
        p = edges[k]
        i, j = lpos[ua[p]], lpos[ub[p]]
        wmat[i, j] = pw[p]
        wmat[j, i] = pw[p]
        emat[i, j] = p
        emat[j, i] = p
        nbr[i] |= 1 << j
        nbr[j] |= 1 << i
    full = (1 << nv) - 1
    f[0] = 0.0
    for m in range(1, full + 1):
        i = low[m]
        rest = m ^ (1 << i)
        best = f[rest]
        ch = -1
        r = rest & nbr[i]
        while r:
            j = low[r]
            r &= r - 1
            v = wmat[i, j] + f[rest ^ (1 << j)]
            if v > best:
                best = v
                ch = j
        f[m] = best
        choice[m] = ch
    m = full
    while m:
        i = low[m]
        j = choice[m]
        if j >= 0:
            matched[emat[i, j]] = True
            m ^= (1 << i) | (1 << j)
        else:
            m ^= 1 << i
    for k in range(ne):
        p = edges[k]
        i, j = lpos[ua[p]], lpos[ub[p]]
        wmat[i, j] = 0.0
        wmat[j, i] = 0.0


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


@njit(cache=True, nogil=True)
def _find(parent, v):
    while parent[v] != v:
        parent[v] = parent[parent[v]]
        v = parent[v]
    return v


@njit(cache=True, nogil=True)
def _gb_kernel(
    offsets,
    sat,
    sta_a,
    sta_b,
    rate,
    n_sat,
    n_sta,
    samples,
    ext_cnt,
    ext_a,
    ext_b,
    chosen,
    rounds,
    status,
    out_cnt,
    out_a,
    out_b,
    out_w,
    out_comp,
    dp_max,
    blossom_max,
):
    """Run greedy-backoff rounds on ``samples`` until each is done or meets a large component.

    A suspended sample has written the edges of its large components into ``out_*`` at its own
    link offsets (``out_cnt[t]`` of them, ``out_comp`` labels the component) and assigned nothing
    in that round. Called again with the blossom matching of those edges in ``ext_*``
    (``ext_cnt[t] >= 0``), it redoes that round identically, takes the given matching for the
    large components, and carries on.
    """
    max_links = 1
    for t in samples:
        max_links = max(max_links, offsets[t + 1] - offsets[t])
    bits = 1
    while (1 << bits) < 2 * max_links:
        bits += 1
    shift = np.uint64(64 - bits)
    keys = np.full(1 << bits, -1, np.int64)
    vals = np.zeros(1 << bits, np.int64)
    # per pair of the current round
    pa = np.empty(max_links, np.int32)
    pb = np.empty(max_links, np.int32)
    pw = np.empty(max_links, np.float64)
    plink = np.empty(max_links, np.int64)
    pslot = np.empty(max_links, np.int64)
    ua = np.empty(max_links, np.int64)
    ub = np.empty(max_links, np.int64)
    matched = np.zeros(max_links, np.bool_)
    edge_order = np.empty(max_links, np.int64)
    # per station (global, then local to the round)
    sat_free = np.ones(n_sat, np.bool_)
    sat_cnt = np.zeros(n_sat, np.int32)
    sta_free = np.ones(n_sta, np.bool_)
    loc = np.full(n_sta, -1, np.int64)
    nloc_max = min(n_sta, 2 * max_links)
    gsta = np.empty(nloc_max, np.int64)
    removed = np.zeros(nloc_max, np.bool_)
    best1 = np.zeros(nloc_max, np.float64)
    best2 = np.zeros(nloc_max, np.float64)
    best1e = np.zeros(nloc_max, np.int64)
    parent = np.empty(nloc_max, np.int64)
    comp = np.empty(nloc_max, np.int64)
    vstart = np.zeros(nloc_max + 1, np.int64)
    estart = np.zeros(nloc_max + 1, np.int64)
    vorder = np.empty(nloc_max, np.int64)
    fill = np.empty(nloc_max + 1, np.int64)
    lpos = np.empty(nloc_max, np.int64)
    wmat = np.zeros((dp_max, dp_max), np.float64)
    emat = np.zeros((dp_max, dp_max), np.int64)
    f = np.empty(1 << dp_max, np.float64)
    choice = np.empty(1 << dp_max, np.int64)
    low = np.zeros(1 << dp_max, np.int64)  # lowest set bit of every subset
    for m in range(1, 1 << dp_max):
        low[m] = 0 if m & 1 else low[m >> 1] + 1
    nbr = np.zeros(max(1, dp_max), np.int64)
    # work spaces of the blossom matcher, grown to the largest component met
    ws = np.empty(0, np.int64)
    ws2 = np.empty(0, np.int64)

    for t in samples:
        lo, hi = offsets[t], offsets[t + 1]
        status[t] = _DONE
        if hi == lo:
            continue
        for i in range(lo, hi):
            if chosen[i]:
                sat_free[sat[i]] = False
                sta_free[sta_a[i]] = False
                sta_free[sta_b[i]] = False
        use_ext = ext_cnt[t] >= 0
        # Rounds are truly sequential: each one sees the satellites and receivers the earlier
        # ones took.
        while True:
            # 1. best free satellite of every station pair with both receivers free
            n_pair = 0
            for i in range(lo, hi):
                s, a, b = sat[i], sta_a[i], sta_b[i]
                if not (sat_free[s] and sta_free[a] and sta_free[b]):
                    continue
                key = np.int64(a) * n_sta + b
                h = _slot(keys, key, shift)
                if keys[h] == -1:
                    keys[h] = key
                    vals[h] = n_pair
                    pa[n_pair], pb[n_pair], pw[n_pair] = a, b, rate[i]
                    plink[n_pair], pslot[n_pair] = i, h
                    n_pair += 1
                else:
                    p = vals[h]
                    if rate[i] > pw[p] or (rate[i] == pw[p] and s < sat[plink[p]]):
                        pw[p], plink[p] = rate[i], i
            if n_pair == 0:
                break

            # 2. maximum-weight matching of the stations on the pair weights
            nloc = 0
            for p in range(n_pair):
                matched[p] = False
                for u in (pa[p], pb[p]):
                    if loc[u] == -1:
                        loc[u] = nloc
                        gsta[nloc] = u
                        removed[nloc] = False
                        nloc += 1
                ua[p], ub[p] = loc[pa[p]], loc[pb[p]]
            # An edge heavier than the heaviest other edges at both its ends is in every
            # maximum-weight matching (swap it in for those two); such edges never touch.
            while True:
                for v in range(nloc):
                    best1[v], best2[v], best1e[v] = 0.0, 0.0, -1
                for p in range(n_pair):
                    if removed[ua[p]] or removed[ub[p]]:
                        continue
                    w = pw[p]
                    for v in (ua[p], ub[p]):
                        if w > best1[v]:
                            best2[v], best1[v], best1e[v] = best1[v], w, p
                        elif w > best2[v]:
                            best2[v] = w
                fixed = 0
                for p in range(n_pair):
                    u, v = ua[p], ub[p]
                    if removed[u] or removed[v]:
                        continue
                    mu = best2[u] if best1e[u] == p else best1[u]
                    mv = best2[v] if best1e[v] == p else best1[v]
                    if pw[p] > mu + mv:
                        matched[p] = True
                        removed[u] = True
                        removed[v] = True
                        fixed += 1
                if fixed == 0:
                    break
            # connected components of what is left
            for v in range(nloc):
                parent[v] = v
            n_left = 0
            for p in range(n_pair):
                u, v = ua[p], ub[p]
                if removed[u] or removed[v]:
                    continue
                n_left += 1
                ru, rv = _find(parent, u), _find(parent, v)
                if ru != rv:
                    parent[max(ru, rv)] = min(ru, rv)
            n_big = 0
            if n_left:
                n_comp = 0
                for v in range(nloc):
                    if removed[v]:
                        continue
                    r = _find(parent, v)
                    if r == v:
                        comp[v] = n_comp
                        n_comp += 1
                    else:
                        comp[v] = comp[r]  # roots are the lowest member, seen first
                for c in range(n_comp + 1):
                    vstart[c] = 0
                    estart[c] = 0
                for v in range(nloc):
                    if not removed[v]:
                        vstart[comp[v] + 1] += 1
                for p in range(n_pair):
                    if not (removed[ua[p]] or removed[ub[p]]):
                        estart[comp[ua[p]] + 1] += 1
                for c in range(n_comp):
                    vstart[c + 1] += vstart[c]
                    estart[c + 1] += estart[c]
                for c in range(n_comp):
                    fill[c] = vstart[c]
                for v in range(nloc):
                    if not removed[v]:
                        vorder[fill[comp[v]]] = v
                        fill[comp[v]] += 1
                for c in range(n_comp):
                    fill[c] = estart[c]
                for p in range(n_pair):
                    if not (removed[ua[p]] or removed[ub[p]]):
                        c = comp[ua[p]]
                        edge_order[fill[c]] = p
                        fill[c] += 1
                base = offsets[t]
                for c in range(n_comp):
                    nv = vstart[c + 1] - vstart[c]
                    ne = estart[c + 1] - estart[c]
                    if nv == 2:
                        matched[edge_order[estart[c]]] = True
                    elif nv <= dp_max:
                        _dp_matching(
                            nv,
                            vorder[vstart[c] :],
                            edge_order[estart[c] :],
                            ne,
                            ua,
                            ub,
                            pw,
                            lpos,
                            wmat,
                            emat,
                            f,
                            choice,
                            low,
                            nbr,
                            matched,
                        )
                    elif nv <= blossom_max:
                        if ws.shape[0] < _workspace_size(nv):
                            ws = np.empty(_workspace_size(nv), np.int64)
                            ws2 = np.empty(2 * nv * nv, np.int64)
                        _dense_blossom(
                            nv,
                            vorder[vstart[c] :],
                            edge_order[estart[c] :],
                            ne,
                            ua,
                            ub,
                            pw,
                            lpos,
                            matched,
                            ws,
                            ws2,
                        )
                    elif not use_ext:
                        for k in range(estart[c], estart[c + 1]):
                            p = edge_order[k]
                            j = base + n_big
                            out_a[j], out_b[j], out_w[j], out_comp[j] = pa[p], pb[p], pw[p], c
                            n_big += 1
                if use_ext:
                    for k in range(ext_cnt[t]):
                        j = base + k
                        h = _slot(keys, np.int64(ext_a[j]) * n_sta + ext_b[j], shift)
                        matched[vals[h]] = True
                    use_ext = False
                    ext_cnt[t] = -1
            for v in range(nloc):
                loc[gsta[v]] = -1
            if n_big:
                for p in range(n_pair):
                    keys[pslot[p]] = -1
                status[t] = _SUSPENDED
                out_cnt[t] = n_big
                break

            # 3. assign by descending weight; a pair whose satellite is taken backs off
            n_match = 0
            conflict = False
            for p in range(n_pair):
                if matched[p]:
                    edge_order[n_match] = p
                    n_match += 1
                    s = sat[plink[p]]
                    sat_cnt[s] += 1
                    if sat_cnt[s] > 1:
                        conflict = True
            for k in range(n_match):
                sat_cnt[sat[plink[edge_order[k]]]] = 0
            order = edge_order[:n_match].copy()
            if conflict:
                # descending weight, ties by (a, b): stable sort on weight over (a, b) order
                pk = np.empty(n_match, np.int64)
                for k in range(n_match):
                    pk[k] = np.int64(pa[order[k]]) * n_sta + pb[order[k]]
                order = order[np.argsort(pk)]
                negw = np.empty(n_match, np.float64)
                for k in range(n_match):
                    negw[k] = -pw[order[k]]
                order = order[np.argsort(negw, kind="mergesort")]
            assigned = 0
            for k in range(n_match):
                p = order[k]
                i = plink[p]
                if sat_free[sat[i]]:
                    chosen[i] = True
                    sat_free[sat[i]] = False
                    sta_free[sta_a[i]] = False
                    sta_free[sta_b[i]] = False
                    assigned += 1
            for p in range(n_pair):
                keys[pslot[p]] = -1
            if assigned == 0:
                break
            rounds[t] += 1
        for i in range(lo, hi):
            sat_free[sat[i]] = True
            sta_free[sta_a[i]] = True
            sta_free[sta_b[i]] = True


def _exact_int_weights(w):
    """Python ints proportional to the float weights ``(n,)``, exactly where the span allows.

    A float is an integer mantissa times a power of two, so scaling every weight by the power of
    the smallest one gives integers in exact proportion; beyond a 2^48 span of magnitudes the
    smallest weights are rounded instead (still < 2^101 per weight, well inside rustworkx's i128).
    """
    mant, expo = np.frexp(w)
    m = (mant * 2.0**53).astype(np.int64)
    e = expo.astype(np.int64) - 53
    base = max(int(e.min()), int(e.max()) - 48)
    sh = (e - base).tolist()
    return [mi << s if s >= 0 else mi >> -s for mi, s in zip(m.tolist(), sh)]


def _blossom_matching(a, b, w, comp):
    """Exact maximum-weight matching of the large components of one sample, with rustworkx.

    Args:
        a, b: ``(n_edges,)`` global station indices of each edge.
        w: ``(n_edges,)`` edge weights (pair rates), > 0.
        comp: ``(n_edges,)`` component label of each edge (sorted).

    Returns:
        ``(k, 2)`` int array of the matched station pairs ``(a, b)``.
    """
    import rustworkx as rx

    out = []
    cuts = np.flatnonzero(np.diff(comp)) + 1
    for sl in np.split(np.arange(a.shape[0]), cuts):
        ca, cb = a[sl], b[sl]
        nodes, inv = np.unique(np.concatenate([ca, cb]), return_inverse=True)
        g = rx.PyGraph(multigraph=False)
        g.add_nodes_from(range(nodes.shape[0]))
        ia, ib = inv[: ca.shape[0]], inv[ca.shape[0] :]
        g.add_edges_from(list(zip(ia.tolist(), ib.tolist(), _exact_int_weights(w[sl]))))
        for u, v in rx.max_weight_matching(g, max_cardinality=False, weight_fn=int):
            su, sv = int(nodes[u]), int(nodes[v])
            out.append((min(su, sv), max(su, sv)))
    return np.array(out, dtype=np.int64).reshape(-1, 2)


def _greedy_backoff(
    offsets,
    sat,
    sta_a,
    sta_b,
    rate,
    n_sat,
    n_sta,
    dp_max=_DP_MAX_STATIONS,
    blossom_max=_BLOSSOM_MAX_STATIONS,
):
    """``(mask, rounds, fallback)`` of greedy-backoff on checked inputs (see the module doc)."""
    n_samples = offsets.shape[0] - 1
    n_links = sat.shape[0]
    chosen = np.zeros(n_links, np.bool_)
    rounds = np.zeros(n_samples, np.int32)
    fallback = np.zeros(n_samples, np.bool_)
    if n_links == 0:
        return chosen, rounds, fallback
    status = np.zeros(n_samples, np.int8)
    ext_cnt = np.full(n_samples, -1, np.int64)
    ext_a = np.zeros(n_links, np.int32)
    ext_b = np.zeros(n_links, np.int32)
    out_cnt = np.zeros(n_samples, np.int64)
    out_a = np.zeros(n_links, np.int32)
    out_b = np.zeros(n_links, np.int32)
    out_w = np.zeros(n_links, np.float64)
    out_comp = np.zeros(n_links, np.int64)
    samples = np.flatnonzero(np.diff(offsets) > 0)
    while samples.shape[0]:
        # Compiled without the GIL: the simulator schedules chunks of samples in threads.
        _gb_kernel(
            offsets,
            sat,
            sta_a,
            sta_b,
            rate,
            n_sat,
            n_sta,
            samples,
            ext_cnt,
            ext_a,
            ext_b,
            chosen,
            rounds,
            status,
            out_cnt,
            out_a,
            out_b,
            out_w,
            out_comp,
            dp_max,
            blossom_max,
        )
        samples = samples[status[samples] == _SUSPENDED]
        fallback[samples] = True
        for t in samples.tolist():
            sl = slice(offsets[t], offsets[t] + out_cnt[t])
            m = _blossom_matching(out_a[sl], out_b[sl], out_w[sl], out_comp[sl])
            ext_cnt[t] = m.shape[0]
            ext_a[offsets[t] : offsets[t] + m.shape[0]] = m[:, 0]
            ext_b[offsets[t] : offsets[t] + m.shape[0]] = m[:, 1]
    return chosen, rounds, fallback


def greedy_backoff_reference(offsets, sat, sta_a, sta_b, rate, n_sat, n_sta):
    """Slow, plain-Python ``greedy-backoff``, the reference for the compiled path.

    Follows SPEC.md section 5 step by step, with :func:`networkx.max_weight_matching` (networkx is
    a test dependency only).

    Args:
        offsets, sat, sta_a, sta_b, rate, n_sat, n_sta: as for :func:`schedule`.

    Returns:
        ``(n_links,)`` bool mask of the scheduled links.
    """
    import networkx as nx

    offsets = np.asarray(offsets)
    chosen = np.zeros(len(sat), dtype=bool)
    for t in range(len(offsets) - 1):
        links = range(int(offsets[t]), int(offsets[t + 1]))
        busy_sat, busy_sta = set(), set()
        while True:
            best = {}  # (a, b) -> (rate, sat, link)
            for i in links:
                s, a, b, r = int(sat[i]), int(sta_a[i]), int(sta_b[i]), float(rate[i])
                if s in busy_sat or a in busy_sta or b in busy_sta:
                    continue
                old = best.get((a, b))
                if old is None or r > old[0] or (r == old[0] and s < old[1]):
                    best[(a, b)] = (r, s, i)
            g = nx.Graph()
            g.add_weighted_edges_from((a, b, v[0]) for (a, b), v in best.items())
            pairs = [tuple(sorted(e)) for e in nx.max_weight_matching(g, maxcardinality=False)]
            assigned = 0
            for a, b in sorted(pairs, key=lambda p: (-best[p][0], p)):
                r, s, i = best[(a, b)]
                if s not in busy_sat:
                    chosen[i] = True
                    busy_sat.add(s)
                    busy_sta.update((a, b))
                    assigned += 1
            if assigned == 0:
                break
    return chosen


# --------------------------------------------------------------------------------------------
# global-greedy


@njit(cache=True, nogil=True)
def _gg_kernel(offsets, sat, sta_a, sta_b, rate, n_sat, n_sta, chosen):
    sat_free = np.ones(n_sat, np.bool_)
    sta_free = np.ones(n_sta, np.bool_)
    for t in range(offsets.shape[0] - 1):
        lo, hi = offsets[t], offsets[t + 1]
        if hi == lo:
            continue
        # Links arrive sorted by (sat, a, b), so a stable sort on the rate alone already breaks
        # ties by satellite and then stations. A busy sample is taken in slices from the top:
        # every link at least as fast as the _GG_SLICE-th fastest left (so ties stay together),
        # sorted; then only the links still acceptable go on to the next slice. Most links are
        # blocked long before their turn, and are never sorted.
        r = rate[lo:hi]
        idx = np.arange(hi - lo)
        while idx.shape[0]:
            if idx.shape[0] > 2 * _GG_SLICE:
                ri = r[idx]
                thr = -np.partition(-ri, _GG_SLICE - 1)[_GG_SLICE - 1]
                top = idx[ri >= thr]
                idx = idx[ri < thr]
            else:
                top = idx
                idx = idx[:0]
            top = top[np.argsort(-r[top], kind="mergesort")]
            # Truly sequential: each acceptance changes what is still free for the next link.
            for k in top:
                i = lo + k
                s, a, b = sat[i], sta_a[i], sta_b[i]
                if sat_free[s] and sta_free[a] and sta_free[b]:
                    chosen[i] = True
                    sat_free[s] = False
                    sta_free[a] = False
                    sta_free[b] = False
            if idx.shape[0]:
                keep = np.empty(idx.shape[0], np.bool_)
                for q in range(idx.shape[0]):
                    i = lo + idx[q]
                    keep[q] = sat_free[sat[i]] and sta_free[sta_a[i]] and sta_free[sta_b[i]]
                idx = idx[keep]
        for i in range(lo, hi):
            sat_free[sat[i]] = True
            sta_free[sta_a[i]] = True
            sta_free[sta_b[i]] = True


def _global_greedy(offsets, sat, sta_a, sta_b, rate, n_sat, n_sta):
    chosen = np.zeros(sat.shape[0], np.bool_)
    if sat.shape[0]:
        _gg_kernel(offsets, sat, sta_a, sta_b, rate, n_sat, n_sta, chosen)
    return chosen


# --------------------------------------------------------------------------------------------
# exact


@njit(cache=True, nogil=True)
def _conflict_components(offsets, sat, sta_a, sta_b, n_sat, n_sta):
    """Per link, the label of its connected component in the sample's resource graph.

    Two links are connected when they share a satellite or a station. Labels are global link
    indices (the first link of the component), so they never collide across samples.
    """
    n = n_sat + n_sta
    parent = np.arange(n)
    label = np.empty(sat.shape[0], np.int64)
    root_link = np.full(n, -1, np.int64)
    for t in range(offsets.shape[0] - 1):
        lo, hi = offsets[t], offsets[t + 1]
        for i in range(lo, hi):
            s = np.int64(sat[i])
            for v in (n_sat + np.int64(sta_a[i]), n_sat + np.int64(sta_b[i])):
                ru, rv = _find(parent, s), _find(parent, v)
                if ru != rv:
                    parent[max(ru, rv)] = min(ru, rv)
        for i in range(lo, hi):
            r = _find(parent, sat[i])
            if root_link[r] == -1:
                root_link[r] = i
            label[i] = root_link[r]
        for i in range(lo, hi):
            for u in (np.int64(sat[i]), n_sat + np.int64(sta_a[i]), n_sat + np.int64(sta_b[i])):
                parent[u] = u
                root_link[u] = -1
    return label


def _exact(offsets, sat, sta_a, sta_b, rate, n_sat, n_sta):
    from scipy.optimize import LinearConstraint, milp
    from scipy.sparse import csr_array

    n_links = sat.shape[0]
    chosen = np.zeros(n_links, np.bool_)
    if n_links == 0:
        return chosen
    label = _conflict_components(offsets, sat, sta_a, sta_b, n_sat, n_sta)
    size = np.bincount(label, minlength=n_links)
    alone = size[label] == 1
    chosen[alone] = True  # a link that shares nothing is in every optimum
    rest = np.flatnonzero(~alone)
    if rest.size == 0:
        return chosen
    # One MILP per sample holds all its non-trivial components: HiGHS presolve splits them, and
    # it saves a Python round trip per component.
    sample = np.searchsorted(offsets, rest, side="right") - 1
    cuts = np.flatnonzero(np.diff(sample)) + 1
    for idx in np.split(rest, cuts):
        k = idx.shape[0]
        s, a, b = sat[idx], sta_a[idx], sta_b[idx]
        # rows: one per satellite, then one per station; each link uses its satellite and both
        # of its stations
        rows = np.concatenate([s, n_sat + a, n_sat + b])
        cols = np.tile(np.arange(k), 3)
        used, rows = np.unique(rows, return_inverse=True)
        A = csr_array((np.ones(3 * k), (rows, cols)), shape=(used.shape[0], k))
        scale = rate[idx].max()
        res = milp(
            -rate[idx] / scale,
            integrality=np.ones(k),
            bounds=(0, 1),
            constraints=LinearConstraint(A, -np.inf, 1.0),
            options={"mip_rel_gap": 0.0},
        )
        if res.x is None:
            raise RuntimeError(f"HiGHS found no solution: {res.message}")
        chosen[idx[res.x > 0.5]] = True
    return chosen
