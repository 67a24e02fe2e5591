"""Components of the station graph and the matching of the large ones (rustworkx)."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def _find(parent, v):
    while parent[v] != v:
        parent[v] = parent[parent[v]]
        v = parent[v]
    return v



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
