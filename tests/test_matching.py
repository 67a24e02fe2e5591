"""The compiled blossom matcher on the named cases of networkx's weighted-matching tests.

Reference: ``networkx.algorithms.matching.max_weight_matching`` and the hand-made graphs of its
test suite (networkx/algorithms/tests/test_matching.py, after J. van Rantwijk's mwmatching
tests), each built to drive one path of the blossom method: an S-blossom, an S-blossom that a
T-blossom joins, nested blossoms relabelled and expanded, the "nasty" cases where an expanded
blossom's path must be relabelled, least-slack bookkeeping after an expansion, and a blossom
expanded recursively. The random comparisons are in test_schedule.py.
"""

import networkx as nx
import numpy as np
import pytest

from qsatnet.matching import blossom

NAMED = {
    "trivial single edge": [(0, 1, 1)],
    "trivial path, heavier middle": [(1, 2, 10), (2, 3, 11)],
    "trivial path, lighter ends": [(1, 2, 5), (2, 3, 11), (3, 4, 5)],
    "s-blossom": [(1, 2, 8), (1, 3, 9), (2, 3, 10), (3, 4, 7)],
    "s-blossom, augmented": [(1, 2, 8), (1, 3, 9), (2, 3, 10), (3, 4, 7), (1, 6, 5), (4, 5, 6)],
    "s-t blossom 1": [(1, 2, 9), (1, 3, 8), (2, 3, 10), (1, 4, 5), (4, 5, 4), (1, 6, 3)],
    "s-t blossom 2": [(1, 2, 9), (1, 3, 8), (2, 3, 10), (1, 4, 5), (4, 5, 3), (1, 6, 4)],
    "s-t blossom 3": [(1, 2, 9), (1, 3, 8), (2, 3, 10), (1, 4, 5), (4, 5, 3), (3, 6, 4)],
    "nested s-blossom": [
        (1, 2, 9), (1, 3, 9), (2, 3, 10), (2, 4, 8), (3, 5, 8), (4, 5, 10), (5, 6, 6),
    ],
    "nested s-blossom relabel": [
        (1, 2, 10), (1, 7, 10), (2, 3, 12), (3, 4, 20), (3, 5, 20), (4, 5, 25), (5, 6, 10),
        (6, 7, 10), (7, 8, 8),
    ],
    "nested s-blossom expand": [
        (1, 2, 8), (1, 3, 8), (2, 3, 10), (2, 4, 12), (3, 5, 12), (4, 5, 14), (4, 6, 12),
        (5, 7, 12), (6, 7, 14), (7, 8, 12),
    ],
    "s-blossom relabel expand": [
        (1, 2, 23), (1, 5, 22), (1, 6, 15), (2, 3, 25), (3, 4, 22), (4, 5, 25), (4, 8, 14),
        (5, 7, 13),
    ],
    "nested s-blossom relabel expand": [
        (1, 2, 19), (1, 3, 20), (1, 8, 8), (2, 3, 25), (2, 4, 18), (3, 5, 18), (4, 5, 13),
        (4, 7, 7), (5, 6, 7),
    ],
    "nasty blossom 1": [
        (1, 2, 45), (1, 5, 45), (2, 3, 50), (3, 4, 45), (4, 5, 50), (1, 6, 30), (3, 9, 35),
        (4, 8, 35), (5, 7, 26), (9, 10, 5),
    ],
    "nasty blossom 2": [
        (1, 2, 45), (1, 5, 45), (2, 3, 50), (3, 4, 45), (4, 5, 50), (1, 6, 30), (3, 9, 35),
        (4, 8, 26), (5, 7, 40), (9, 10, 5),
    ],
    "nasty blossom least slack": [
        (1, 2, 45), (1, 5, 45), (2, 3, 50), (3, 4, 45), (4, 5, 50), (1, 6, 30), (3, 9, 35),
        (4, 8, 28), (5, 7, 26), (9, 10, 5),
    ],
    "nested nasty blossom augmenting": [
        (1, 2, 45), (1, 7, 45), (2, 3, 50), (3, 4, 45), (4, 5, 95), (4, 6, 94), (5, 6, 94),
        (6, 7, 50), (1, 8, 30), (3, 11, 35), (5, 9, 36), (7, 10, 26), (11, 12, 5),
    ],
    "nasty blossom expand recursively": [
        (1, 2, 40), (1, 3, 40), (2, 3, 60), (2, 4, 55), (3, 5, 55), (4, 5, 50), (1, 8, 15),
        (5, 7, 30), (7, 6, 10), (8, 10, 10), (4, 9, 30),
    ],
}


def _dense(edges):
    n = 1 + max(max(u, v) for u, v, _ in edges)
    w = np.zeros((n, n), np.int64)
    for u, v, wt in edges:
        w[u, v] = w[v, u] = 2 * wt  # the matcher takes even weights
    return n, w


@pytest.mark.parametrize("name", list(NAMED))
def test_blossom_matcher_equals_networkx_on_named_cases(name):
    edges = NAMED[name]
    n, w = _dense(edges)
    mate = blossom.blossom_mate(n, w)
    ours = {(i, int(mate[i])) for i in range(n) if mate[i] > i}
    assert all(mate[j] == i for i, j in ours)
    g = nx.Graph()
    g.add_weighted_edges_from(edges)
    theirs = {tuple(sorted(e)) for e in nx.max_weight_matching(g)}
    total = sum(int(w[i, j]) // 2 for i, j in ours)
    assert total == sum(g[u][v]["weight"] for u, v in theirs)
    # each case has one optimal matching, so the edges agree too
    assert ours == theirs


def test_named_cases_survive_any_vertex_order():
    """Relabelling the vertices changes which edges the search meets first, not the optimum."""
    rng = np.random.default_rng(0)
    for name, edges in NAMED.items():
        n, w = _dense(edges)
        best = sum(int(w[i, j]) for i, j in enumerate(blossom.blossom_mate(n, w)) if j > i)
        for _ in range(5):
            perm = rng.permutation(n)
            wp = w[np.ix_(perm, perm)]
            mate = blossom.blossom_mate(n, wp)
            assert sum(int(wp[i, j]) for i, j in enumerate(mate) if j > i) == best, name
