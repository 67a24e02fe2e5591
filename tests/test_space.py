"""The ALR design space (SPEC.md s.7): property tests of the transforms and the rounding."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from qsatnet.errors import QsatnetError
from qsatnet.search.space import (
    DesignSpace,
    alr,
    equal_split_counts,
    inverse_alr,
    largest_remainder_counts,
    round_counts,
)

ys = st.lists(st.floats(-5, 5), min_size=1, max_size=6).map(np.array)


@given(ys)
def test_inverse_alr_on_simplex(y):
    x = inverse_alr(y)
    assert x.shape == (y.size + 1,)
    assert np.all(x >= 0)
    assert_allclose(x.sum(), 1.0, rtol=1e-12)


@given(ys)
def test_alr_then_inverse_is_identity(y):
    assert_allclose(alr(inverse_alr(y)), y, atol=1e-9)


def test_inverse_alr_formula():
    y = np.array([0.3, -1.2])
    denom = 1 + np.exp(0.3) + np.exp(-1.2)
    assert_allclose(inverse_alr(y), [np.exp(0.3) / denom, np.exp(-1.2) / denom, 1 / denom])


@given(ys, st.integers(1, 500), st.integers(0, 10))
def test_rounded_counts_non_negative(y, n, min_sats):
    c = round_counts(inverse_alr(y), n, min_sats)
    assert np.all(c >= min_sats) and np.all(c >= 0)


@settings(max_examples=300)
@given(ys, st.integers(1, 500), st.integers(0, 10))
def test_repaired_counts_sum_to_n(y, n, min_sats):
    d = y.size + 1
    if d * min_sats > n:
        with pytest.raises(QsatnetError):
            largest_remainder_counts(inverse_alr(y), n, min_sats)
        return
    c = largest_remainder_counts(inverse_alr(y), n, min_sats)
    assert c.sum() == n and np.all(c >= min_sats)


def test_penalty_detects_bad_rounding():
    space = DesignSpace(3, 100)
    # thirds round to 33 + 33 + 33 = 99: infeasible under the published rule
    design = space.decode(np.array([10.0, 20.0, 30.0, 0.0, 0.0]))
    assert design.counts == (33, 33, 33) and not design.feasible
    repaired = DesignSpace(3, 100, allocation="largest-remainder").decode(np.array([10.0, 20, 30, 0, 0]))
    assert repaired.counts == (34, 33, 33) and repaired.feasible


def test_bounds_and_decode_single_plane():
    space = DesignSpace(1, 100)
    assert space.dim == 1 and space.bounds.tolist() == [[0.0, 180.0]]
    d = space.decode(np.array([53.0]))
    assert d.counts == (100,) and d.feasible and d.inclinations_deg == (53.0,)
    assert DesignSpace(3).bounds.tolist() == [[0, 180]] * 3 + [[-5, 5]] * 2


def test_encode_round_trip_and_cache_key():
    space = DesignSpace(3, 100)
    x = space.encode([30, 60, 90], [20, 30, 50])
    d = space.decode(x)
    assert d.counts == (20, 30, 50) and d.feasible
    # plane order and empty planes do not change the design
    a = DesignSpace(2).decode(np.array([30.0, 60.0, 10.0]))  # all in plane 1 (count 100, 0)
    assert a.counts == (100, 0) and a.cache_key() == ((30.0, 100),)


def test_equal_split():
    assert equal_split_counts(100, 3).tolist() == [34, 33, 33]
    assert equal_split_counts(100, 5).tolist() == [20] * 5


@pytest.mark.parametrize(
    "kwargs, fragment",
    [({"n_planes": 0}, "D = 0"), ({"n_planes": 2, "allocation": "magic"}, "magic"),
     ({"n_planes": 5, "min_sats": 30}, "min_sats")],
)
def test_space_errors(kwargs, fragment):
    with pytest.raises(QsatnetError, match=fragment):
        DesignSpace(**kwargs)
