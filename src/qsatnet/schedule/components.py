"""The station graph of one greedy-backoff round: forced edges, components, their matching.

A round's station graph has one edge per station pair, weighted by the rate of its best free
satellite. Its maximum-weight matching is found piece by piece:

1. forced edges (:func:`fix_forced_edges`): an edge heavier than the heaviest other edges at
   its two ends together is in every maximum-weight matching (swap it in for those two edges);
   such edges never touch, so all of them are fixed at once, and the search repeats on the rest;
2. connected components (:func:`split_components`) of what is left, each matched on its own:
3. :func:`match_components`: a single pair directly, up to ``dp_max`` stations by
   :mod:`qsatnet.matching.subset_dp`, up to ``blossom_max`` by :mod:`qsatnet.matching.blossom`;
   larger ones are written out for :func:`blossom_matching` (rustworkx) on exactly scaled
   integer weights.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from qsatnet.matching import EdgeList, blossom, no_refcount, subset_dp

StationGraph = namedtuple(
    "StationGraph",
    [
        "edges",  # qsatnet.matching.EdgeList: local end points (u, v) and weight of every pair
        "matched",  # (n_pairs,) bool, the pairs of the round's matching
        "loc",  # (n_sta,) int64 local index of a global station in this round, -1 if absent
        "gsta",  # (n_loc,) int64 global station of every local one
        "removed",  # (n_loc,) bool, station already covered by a forced edge
        "best1",  # (n_loc,) float64 heaviest edge weight at a station
        "best2",  # (n_loc,) float64 second heaviest edge weight at a station
        "best1e",  # (n_loc,) int64 the pair of the heaviest edge, -1 if none
        "parent",  # (n_loc,) int64 union-find parent
        "comp",  # (n_loc,) int64 component of every station left
        "vstart",  # (n_loc + 1,) int64 stations of component c: vorder[vstart[c]:vstart[c+1]]
        "estart",  # (n_loc + 1,) int64 pairs of component c: edge_order[estart[c]:estart[c+1]]
        "vorder",  # (n_loc,) int64 stations grouped by component
        "edge_order",  # (n_pairs,) int64 pairs grouped by component (reused as scratch later)
        "fill",  # (n_loc + 1,) int64 scratch for the grouping
        "lpos",  # (n_loc,) int64 scratch of the matchers
    ],
)

Suspended = namedtuple(
    "Suspended",
    [
        "cnt",  # (n_samples,) int64 edges written out by a suspended sample
        "a",  # (n_links,) int32 first station of each, at the sample's own link offsets
        "b",  # (n_links,) int32 second station
        "w",  # (n_links,) float64 weight
        "comp",  # (n_links,) int64 component label (sorted within a sample)
    ],
)


@njit(cache=True, nogil=True)
def new_station_graph(n_pairs_max, n_sta):
    """A :data:`StationGraph` for rounds of up to ``n_pairs_max`` pairs over ``n_sta`` stations."""
    nloc_max = min(n_sta, 2 * n_pairs_max)
    return StationGraph(
        EdgeList(
            np.empty(n_pairs_max, np.int64),
            np.empty(n_pairs_max, np.int64),
            np.empty(n_pairs_max, np.float64),
        ),
        np.zeros(n_pairs_max, np.bool_),
        np.full(n_sta, -1, np.int64),
        np.empty(nloc_max, np.int64),
        np.zeros(nloc_max, np.bool_),
        np.zeros(nloc_max, np.float64),
        np.zeros(nloc_max, np.float64),
        np.zeros(nloc_max, np.int64),
        np.empty(nloc_max, np.int64),
        np.empty(nloc_max, np.int64),
        np.zeros(nloc_max + 1, np.int64),
        np.zeros(nloc_max + 1, np.int64),
        np.empty(nloc_max, np.int64),
        np.empty(n_pairs_max, np.int64),
        np.empty(nloc_max + 1, np.int64),
        np.empty(nloc_max, np.int64),
    )


@no_refcount
def find(parent, v):
    """Root of ``v`` in the union-find forest ``parent``, halving the path on the way."""
    while parent[v] != v:
        parent[v] = parent[parent[v]]
        v = parent[v]
    return v


@no_refcount
def fix_forced_edges(n_pair, nloc, sg):
    """Match every edge heavier than the heaviest other edges at both its ends, repeatedly."""
    e = sg.edges
    while True:
        for v in range(nloc):
            sg.best1[v], sg.best2[v], sg.best1e[v] = 0.0, 0.0, -1
        for p in range(n_pair):
            if sg.removed[e.u[p]] or sg.removed[e.v[p]]:
                continue
            w = e.w[p]
            for v in (e.u[p], e.v[p]):
                if w > sg.best1[v]:
                    sg.best2[v], sg.best1[v], sg.best1e[v] = sg.best1[v], w, p
                elif w > sg.best2[v]:
                    sg.best2[v] = w
        fixed = 0
        for p in range(n_pair):
            u, v = e.u[p], e.v[p]
            if sg.removed[u] or sg.removed[v]:
                continue
            mu = sg.best2[u] if sg.best1e[u] == p else sg.best1[u]
            mv = sg.best2[v] if sg.best1e[v] == p else sg.best1[v]
            if e.w[p] > mu + mv:
                sg.matched[p] = True
                sg.removed[u] = True
                sg.removed[v] = True
                fixed += 1
        if fixed == 0:
            return


@no_refcount
def _label_components(n_pair, nloc, sg):
    """Union the stations left along their edges; return the number of edges left."""
    e = sg.edges
    for v in range(nloc):
        sg.parent[v] = v
    n_left = 0
    for p in range(n_pair):
        u, v = e.u[p], e.v[p]
        if sg.removed[u] or sg.removed[v]:
            continue
        n_left += 1
        ru, rv = find(sg.parent, u), find(sg.parent, v)
        if ru != rv:
            sg.parent[max(ru, rv)] = min(ru, rv)
    return n_left


@no_refcount
def split_components(n_pair, nloc, sg):
    """Group the stations and edges left by connected component; return the component count.

    Components are numbered by their lowest station, so the grouping is deterministic.
    """
    e = sg.edges
    if _label_components(n_pair, nloc, sg) == 0:
        return 0
    n_comp = 0
    for v in range(nloc):
        if sg.removed[v]:
            continue
        r = find(sg.parent, v)
        if r == v:
            sg.comp[v] = n_comp
            n_comp += 1
        else:
            sg.comp[v] = sg.comp[r]  # roots are the lowest member, seen first
    for c in range(n_comp + 1):
        sg.vstart[c] = 0
        sg.estart[c] = 0
    for v in range(nloc):
        if not sg.removed[v]:
            sg.vstart[sg.comp[v] + 1] += 1
    for p in range(n_pair):
        if not (sg.removed[e.u[p]] or sg.removed[e.v[p]]):
            sg.estart[sg.comp[e.u[p]] + 1] += 1
    for c in range(n_comp):
        sg.vstart[c + 1] += sg.vstart[c]
        sg.estart[c + 1] += sg.estart[c]
    for c in range(n_comp):
        sg.fill[c] = sg.vstart[c]
    for v in range(nloc):
        if not sg.removed[v]:
            sg.vorder[sg.fill[sg.comp[v]]] = v
            sg.fill[sg.comp[v]] += 1
    for c in range(n_comp):
        sg.fill[c] = sg.estart[c]
    for p in range(n_pair):
        if not (sg.removed[e.u[p]] or sg.removed[e.v[p]]):
            c = sg.comp[e.u[p]]
            sg.edge_order[sg.fill[c]] = p
            sg.fill[c] += 1
    return n_comp


@njit(cache=True, nogil=True)
def match_components(n_comp, sg, dp_work, ws, ws2, limits, out, base, write_out):
    """Match every component exactly by size; write the large ones to ``out`` at ``base``.

    Args:
        limits: ``(dp_max, blossom_max)`` largest component for the DP and the compiled blossom.
        out: :data:`Suspended`; the large components' edges go to ``out.a/b/w/comp[base:]``
            unless ``write_out`` is False (their matching is already known).
        ws, ws2: the blossom matcher's work spaces, grown here to the largest component met.

    Returns:
        ``(n_out, ws, ws2)``: edges written out, and the (possibly grown) work spaces.
    """
    dp_max, blossom_max = limits
    n_big = 0
    for c in range(n_comp):
        nv = sg.vstart[c + 1] - sg.vstart[c]
        ne = sg.estart[c + 1] - sg.estart[c]
        verts = sg.vorder[sg.vstart[c] :]
        edges = sg.edge_order[sg.estart[c] :]
        if nv == 2:
            sg.matched[edges[0]] = True
        elif nv <= dp_max:
            subset_dp.match_component(nv, verts, edges, ne, sg.edges, sg.lpos, sg.matched, dp_work)
        elif nv <= blossom_max:
            if ws.shape[0] < blossom.workspace_size(nv):
                ws = np.empty(blossom.workspace_size(nv), np.int64)
                ws2 = np.empty(2 * nv * nv, np.int64)
            blossom.match_component(nv, verts, edges, ne, sg.edges, sg.lpos, sg.matched, ws, ws2)
        elif write_out:
            for k in range(ne):
                p = edges[k]
                j = base + n_big
                out.a[j], out.b[j] = sg.gsta[sg.edges.u[p]], sg.gsta[sg.edges.v[p]]
                out.w[j], out.comp[j] = sg.edges.w[p], c
                n_big += 1
    return n_big, ws, ws2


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


def blossom_matching(a, b, w, comp):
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
