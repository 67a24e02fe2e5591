"""Plain-Python greedy-backoff with networkx matching: the reference of the compiled path."""

from __future__ import annotations

import numpy as np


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
