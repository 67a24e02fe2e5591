"""Tests of the schedulers (SPEC.md section 5).

References: ``exact`` is checked against brute-force enumeration, the heuristics against ``exact``
(an upper bound), the compiled ``greedy-backoff`` against the plain-Python
``greedy_backoff_reference`` (networkx matching), and the compiled blossom matcher against
networkx.
"""

from itertools import combinations

import networkx as nx
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from numba import njit

from qsatnet import schedule as sched
from qsatnet.candidates import CandidateLinks
from qsatnet.errors import QsatnetError
from qsatnet.matching import blossom, fractional
from qsatnet.schedule import SCHEDULERS, backoff, greedy, greedy_backoff_reference, schedule

rate_tol = 1e-9  # pairs/s: far below any real rate, far above float round-off at these sizes


def random_links(rng, n_samples, n_sat, n_sta, p, integer_rates=False):
    """Random CSR candidate links; each (sat, a, b) triple is present with probability ``p``.

    Rates are uniform floats (ties have probability zero) unless ``integer_rates``, which makes
    ties common.
    """
    offsets = [0]
    cols = [[], [], [], []]
    for _ in range(n_samples):
        for s in range(n_sat):
            for a, b in combinations(range(n_sta), 2):
                if rng.random() < p:
                    r = float(rng.integers(1, 4)) if integer_rates else rng.uniform(1.0, 100.0)
                    for c, v in zip(cols, (s, a, b, r)):
                        c.append(v)
        offsets.append(len(cols[0]))
    return (
        np.array(offsets, np.int64),
        np.array(cols[0], np.int32),
        np.array(cols[1], np.int32),
        np.array(cols[2], np.int32),
        np.array(cols[3], np.float64),
        n_sat,
        n_sta,
    )


def assert_feasible(inst, mask):
    offsets, sat, a, b, _rate, n_sat, n_sta = inst
    assert mask.dtype == np.bool_ and mask.shape == sat.shape
    for t in range(offsets.shape[0] - 1):
        sl = slice(offsets[t], offsets[t + 1])
        m = mask[sl]
        assert np.bincount(sat[sl][m], minlength=n_sat).max(initial=0) <= 1
        assert (
            np.bincount(np.concatenate([a[sl][m], b[sl][m]]), minlength=n_sta).max(initial=0) <= 1
        )


def per_sample_total(inst, mask):
    offsets, rate = inst[0], inst[4]
    csum = np.concatenate([[0.0], np.cumsum(np.where(mask, rate, 0.0))])
    return csum[offsets[1:]] - csum[offsets[:-1]]


def brute_force_best(inst):
    """Per-sample best total rate by enumerating every subset of links (tiny instances only)."""
    offsets, sat, a, b, rate = inst[:5]
    best = []
    for t in range(offsets.shape[0] - 1):
        idx = range(offsets[t], offsets[t + 1])
        top = 0.0
        for k in range(1, len(idx) + 1):
            for sub in combinations(idx, k):
                sats = [sat[i] for i in sub]
                stas = [a[i] for i in sub] + [b[i] for i in sub]
                if len(set(sats)) == len(sats) and len(set(stas)) == len(stas):
                    top = max(top, sum(rate[i] for i in sub))
        best.append(top)
    return np.array(best)


small = st.tuples(
    st.integers(0, 2**32 - 1),  # seed
    st.integers(1, 4),  # satellites
    st.integers(2, 7),  # stations
    st.floats(0.05, 0.9),  # link probability
    st.booleans(),  # integer rates (ties)
)


@settings(max_examples=60, deadline=None)
@given(small)
def test_every_method_is_feasible_and_below_exact(params):
    seed, n_sat, n_sta, p, ties = params
    inst = random_links(np.random.default_rng(seed), 3, n_sat, n_sta, p, ties)
    masks = {m: schedule(*inst, method=m) for m in SCHEDULERS}
    for mask in masks.values():
        assert_feasible(inst, mask)
    exact = per_sample_total(inst, masks["exact"])
    assert np.all(per_sample_total(inst, masks["greedy-backoff"]) <= exact + rate_tol)
    assert np.all(per_sample_total(inst, masks["global-greedy"]) <= exact + rate_tol)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 3), st.integers(2, 5), st.booleans())
def test_exact_equals_brute_force(seed, n_sat, n_sta, ties):
    inst = random_links(np.random.default_rng(seed), 2, n_sat, n_sta, 0.35, ties)
    assume(np.diff(inst[0]).max() <= 13)  # keeps the enumeration below 2^13 subsets
    got = per_sample_total(inst, schedule(*inst, method="exact"))
    np.testing.assert_allclose(got, brute_force_best(inst), rtol=0, atol=rate_tol)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 6), st.integers(2, 12), st.floats(0.05, 0.6))
def test_fast_greedy_backoff_equals_reference(seed, n_sat, n_sta, p):
    inst = random_links(np.random.default_rng(seed), 3, n_sat, n_sta, p)
    np.testing.assert_array_equal(schedule(*inst), greedy_backoff_reference(*inst))


def test_every_matching_path_equals_reference():
    """Shrunk size limits send components to the DP, the compiled blossom and rustworkx."""
    rng = np.random.default_rng(7)
    inst = random_links(rng, 12, 6, 18, 0.12)
    args = CandidateLinks(*inst).arrays()
    ref = greedy_backoff_reference(*inst)
    paths = {"dp+blossom": (4, 40), "dp+rustworkx": (4, 0), "all three": (4, 9), "dp": (16, 0)}
    for name, (dp_max, blossom_max) in paths.items():
        mask, _rounds, fallback = backoff.greedy_backoff(
            *args, dp_max=dp_max, blossom_max=blossom_max
        )
        np.testing.assert_array_equal(mask, ref, err_msg=name)
        # an 18-station component in the first round goes to rustworkx past the blossom limit
        assert fallback.any() == (blossom_max < 18), name
    # the default limits go through the DP for most components here
    np.testing.assert_array_equal(schedule(*inst), ref)


def test_parallel_chunks_equal_reference():
    """Many samples in one compiled pass, some needing each matching path."""
    inst = random_links(np.random.default_rng(5), 300, 3, 7, 0.2)
    np.testing.assert_array_equal(schedule(*inst), greedy_backoff_reference(*inst))


def test_backoff_rounds_equal_reference():
    """One satellite is the best for every pair: all matched pairs but one back off."""
    rng = np.random.default_rng(3)
    inst = random_links(rng, 10, 4, 10, 0.5)
    inst[4][inst[1] == 0] *= 10.0
    mask, rounds, _ = sched.greedy_backoff_with_stats(*inst)
    assert rounds.max() >= 2
    np.testing.assert_array_equal(mask, greedy_backoff_reference(*inst))


def compiled_matching_total(w):
    """Total weight of the compiled matcher's matching of the symmetric int matrix ``w``, after
    checking that it is a matching on edges of ``w``."""
    n = w.shape[0]
    mate = blossom.blossom_mate(n, w.astype(np.int64))
    matched = [(i, int(mate[i])) for i in range(n) if mate[i] > i]
    assert all(mate[j] == i and w[i, j] > 0 for i, j in matched)
    return sum(int(w[i, j]) for i, j in matched)


def networkx_matching_total(w):
    g = nx.Graph()
    g.add_weighted_edges_from((i, j, int(w[i, j])) for i, j in zip(*np.nonzero(np.triu(w))))
    return sum(g[u][v]["weight"] for u, v in nx.max_weight_matching(g))


@pytest.mark.parametrize("seed", range(4))
def test_blossom_matcher_equals_networkx(seed):
    rng = np.random.default_rng(seed)
    for _ in range(150):
        n = int(rng.integers(1, 16))
        w = np.triu(rng.integers(1, 6, (n, n)) * (rng.random((n, n)) < 0.5), 1) * 2
        w = w + w.T
        assert compiled_matching_total(w) == networkx_matching_total(w)


@pytest.mark.parametrize("seed", range(3))
def test_blossom_matcher_equals_networkx_on_larger_graphs(seed):
    """Up to 60 vertices, sparse to dense, few distinct weights (many ties) or many."""
    rng = np.random.default_rng(100 + seed)
    for _ in range(40):
        n = int(rng.integers(10, 61))
        top = int(rng.choice([3, 1000, 10**12]))
        w = np.triu(rng.integers(1, top + 1, (n, n)) * (rng.random((n, n)) < rng.random()), 1)
        w = (w + w.T) * 2
        assert compiled_matching_total(w) == networkx_matching_total(w)


def test_blossom_matcher_equals_rustworkx_on_large_sparse_graphs():
    """Components of hundreds of stations (as in a large shell over 1000 stations) go to the
    compiled matcher too: its totals equal rustworkx's on sparse graphs of that size."""
    import rustworkx as rx

    rng = np.random.default_rng(7)
    for n in (150, 300, 600):
        # a geometric graph: stations near each other share satellites
        xy = rng.random((n, 2))
        d = np.hypot(*(xy[:, None, :] - xy[None, :, :]).transpose(2, 0, 1))
        w = np.triu((d < 2.5 / np.sqrt(n)) * rng.integers(1, 2**40, (n, n)), 1) * 2
        w = (w + w.T).astype(np.int64)
        total = compiled_matching_total(w)
        g = rx.PyGraph()
        g.add_nodes_from(range(n))
        g.add_edges_from([(int(i), int(j), int(w[i, j])) for i, j in zip(*np.nonzero(np.triu(w)))])
        best = sum(int(w[u, v]) for u, v in rx.max_weight_matching(g, weight_fn=int))
        assert total == best, n


@njit
def _fractional_start(n, w):
    # Called through a compiled wrapper: numba cannot box the arrays of a cached function
    # that was first compiled as a callee of another one ("descr is NULL").
    return fractional.fractional_start(n, w)


@pytest.mark.parametrize("seed", range(3))
def test_fractional_start_is_an_optimal_fractional_matching(seed):
    """Feasible even duals, tight on the assignment, and equal to its value (LP duality)."""
    rng = np.random.default_rng(200 + seed)
    for _ in range(60):
        n = int(rng.integers(1, 40))
        w = np.triu(rng.integers(1, 50, (n, n)) * (rng.random((n, n)) < 0.4), 1) * 2
        w = (w + w.T).astype(np.int64)
        sigma, lab = _fractional_start(n, w)
        assert sorted(sigma.tolist()) == list(range(n))
        assert (lab >= 0).all() and (lab % 2 == 0).all()
        assert (lab[:, None] + lab[None, :] >= 2 * w)[w > 0].all()
        for u in range(n):
            v = int(sigma[u])
            assert (v == u and lab[u] == 0) or (w[u, v] > 0 and lab[u] + lab[v] == 2 * w[u, v])
        assert lab.sum() == sum(int(w[u, sigma[u]]) for u in range(n))


def test_global_greedy_follows_rate_then_index_order():
    # sat 0 offers (0,1) at 5; sat 1 offers (0,1) and (1,2) at 5 and (2,3) at 4
    offsets = np.array([0, 4])
    sat = np.array([0, 1, 1, 1])
    a = np.array([0, 0, 1, 2])
    b = np.array([1, 1, 2, 3])
    rate = np.array([5.0, 5.0, 5.0, 4.0])
    mask = schedule(offsets, sat, a, b, rate, 2, 4, method="global-greedy")
    # the tie at rate 5 goes to satellite 0; then sat 1 takes (2,3) since 1 is busy
    np.testing.assert_array_equal(mask, [True, False, False, True])


@pytest.mark.parametrize("integer_rates", [False, True])
def test_global_greedy_on_busy_samples_equals_one_full_sort(integer_rates):
    """Samples with more links than the sorting slice give what one stable sort of all gives,
    also when acceptances go on deep into the order (many satellites and stations)."""
    rng = np.random.default_rng(11)
    n_sat, n_sta, per_sample = 400, 900, 30000
    cols = [[], [], [], []]
    offsets = [0]
    for _ in range(2):
        a = rng.integers(0, n_sta - 1, per_sample)
        b = a + 1 + rng.integers(0, n_sta - 1 - a)
        s = rng.integers(0, n_sat, per_sample)
        trip = np.unique(np.stack([s, a, b], 1), axis=0)  # sorted by (sat, a, b), unique
        r = rng.integers(1, 4, len(trip)).astype(float) if integer_rates else rng.random(len(trip))
        for c, v in zip(cols, (trip[:, 0], trip[:, 1], trip[:, 2], r + 1.0)):
            c.append(v)
        offsets.append(offsets[-1] + len(trip))
    sat, sta_a, sta_b, rate = (np.concatenate(c) for c in cols)
    offsets = np.array(offsets, np.int64)
    assert np.diff(offsets).min() > 2 * greedy._GG_SLICE
    mask = schedule(offsets, sat, sta_a, sta_b, rate, n_sat, n_sta, method="global-greedy")
    deepest = 0
    for t in range(2):
        lo, hi = offsets[t], offsets[t + 1]
        taken_sat, taken_sta = set(), set()
        expect = np.zeros(hi - lo, bool)
        for pos, k in enumerate(np.argsort(-rate[lo:hi], kind="stable")):
            i = lo + k
            if sat[i] in taken_sat or sta_a[i] in taken_sta or sta_b[i] in taken_sta:
                continue
            expect[k] = True
            deepest = max(deepest, pos)
            taken_sat.add(sat[i])
            taken_sta.update((sta_a[i], sta_b[i]))
        np.testing.assert_array_equal(mask[lo:hi], expect)
    assert deepest > 2 * greedy._GG_SLICE  # the later slices mattered


def test_deterministic_and_empty_samples():
    rng = np.random.default_rng(11)
    inst = random_links(rng, 6, 4, 8, 0.2, integer_rates=True)
    offsets = inst[0]
    # insert empty samples at the start, middle and end
    offsets = np.concatenate([[0], offsets[:3], offsets[2:], [offsets[-1]]])
    inst = (offsets,) + inst[1:]
    for m in SCHEDULERS:
        first = schedule(*inst, method=m)
        np.testing.assert_array_equal(first, schedule(*inst, method=m))
        assert_feasible(inst, first)


@pytest.mark.parametrize("method", SCHEDULERS)
def test_zero_links(method):
    empty = np.zeros(0, np.int32)
    mask = schedule(np.zeros(4, np.int64), empty, empty, empty, np.zeros(0), 3, 3, method)
    assert mask.shape == (0,) and mask.dtype == np.bool_


def test_unknown_method_names_value_and_choices():
    inst = random_links(np.random.default_rng(0), 1, 2, 3, 1.0)
    with pytest.raises(QsatnetError, match="'hungarian'.*greedy-backoff.*global-greedy.*exact"):
        schedule(*inst, method="hungarian")


def test_bad_layout_is_rejected():
    inst = list(random_links(np.random.default_rng(0), 1, 2, 3, 1.0))
    inst[2] = inst[3].copy()  # sta_a == sta_b
    with pytest.raises(QsatnetError, match="sta_a < sta_b"):
        schedule(*inst)
