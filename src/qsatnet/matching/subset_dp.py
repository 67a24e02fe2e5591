"""Maximum-weight matching of a small graph by dynamic programming over vertex subsets."""

from __future__ import annotations

from numba import njit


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
