"""exact (SPEC.md section 5): the integer program of every sample, solved by HiGHS.

max sum_l r_l x_l subject to at most one link per satellite and per station, x binary, through
:func:`scipy.optimize.milp` (HiGHS branch and cut, zero relative gap). A link that shares no
satellite or station with another is in every optimum and is taken without the solver
(:func:`_conflict_components` finds them); the rest of a sample is one MILP, whose independent
components HiGHS's presolve separates.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from qsatnet.schedule.components import find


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
                ru, rv = find(parent, s), find(parent, v)
                if ru != rv:
                    parent[max(ru, rv)] = min(ru, rv)
        for i in range(lo, hi):
            r = find(parent, sat[i])
            if root_link[r] == -1:
                root_link[r] = i
            label[i] = root_link[r]
        for i in range(lo, hi):
            for u in (np.int64(sat[i]), n_sat + np.int64(sta_a[i]), n_sat + np.int64(sta_b[i])):
                parent[u] = u
                root_link[u] = -1
    return label


def exact(offsets, sat, sta_a, sta_b, rate, n_sat, n_sta):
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
