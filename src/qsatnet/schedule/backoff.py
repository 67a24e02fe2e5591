"""greedy-backoff: the compiled pass over all samples and its Python driver."""

from __future__ import annotations

import numpy as np
from numba import njit

from qsatnet.matching.blossom import _dense_blossom, _workspace_size
from qsatnet.matching.subset_dp import _dp_matching
from qsatnet.schedule.components import _blossom_matching, _find

# A component of up to this many stations is matched by the subset DP (2^k * k steps: ~10 us at
# 10, ~0.2 ms at 14); larger ones go to the blossom matcher, faster from about 11 stations on.
_DP_MAX_STATIONS = 10

# Up to this many stations a component goes to the compiled dense blossom matcher (O(k^3) time,
# 24 (2k + 1)^2 bytes of state: 216 MB at 1500); larger ones to rustworkx. With its fractional
# start the compiled matcher is ~4x faster than rustworkx even at ~600 stations.
_BLOSSOM_MAX_STATIONS = 1500

_HASH_MULT = np.uint64(11400714819323198485)  # 2^64 / golden ratio: Fibonacci hashing

# Sample status written by the compiled pass.
_DONE = 0
_SUSPENDED = 1


@njit(cache=True, nogil=True)
def _slot(keys, key, shift):
    """Open-addressing slot of ``key`` (its own, or the empty one where it would go)."""
    mask = keys.shape[0] - 1
    h = np.int64((np.uint64(key) * _HASH_MULT) >> shift)
    while keys[h] != -1 and keys[h] != key:
        h = (h + 1) & mask
    return h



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
