"""global-greedy (SPEC.md section 5): all links by descending rate, each taken if still free.

A link is accepted when its satellite and both its stations are free; ties in rate go to the
lower satellite, then the lower stations (the links' own order, kept by a stable sort). A busy
sample is sorted in slices from the top (:data:`_GG_SLICE` links at a time), dropping the links
already blocked before the next slice: the accepted set is that of one full sort, since a
blocked link stays blocked (tested against one full sort in tests/test_schedule.py).
"""

from __future__ import annotations

import numpy as np
from numba import njit

# global-greedy sorts a busy sample's links in slices of about this many, fastest first.
_GG_SLICE = 4096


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


def global_greedy(offsets, sat, sta_a, sta_b, rate, n_sat, n_sta):
    chosen = np.zeros(sat.shape[0], np.bool_)
    if sat.shape[0]:
        _gg_kernel(offsets, sat, sta_a, sta_b, rate, n_sat, n_sta, chosen)
    return chosen
