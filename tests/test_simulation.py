"""simulate(): the result does not depend on threads or chunking; thread-count errors."""

import numpy as np
import pytest

from qsatnet import QsatnetError, Scenario, simulate
from qsatnet.simulation import thread_count

# Two hours of the reference scenario at 2-minute samples: 60 samples, enough links for every
# matching path and several chunks per thread.
SHORT = Scenario(duration_s=7200.0, step_s=120.0)


@pytest.mark.parametrize("scheduler", ["greedy-backoff", "global-greedy"])
def test_threads_do_not_change_the_result(scheduler):
    sc = SHORT.replace(scheduler=scheduler)
    one = simulate(sc, threads=1)
    assert one.rate_epr_per_s > 0 and one.pairs_served > 0
    for threads in (2, 3, 7):
        many = simulate(sc, threads=threads)
        assert many.rate_epr_per_s == one.rate_epr_per_s
        assert many.mean_fidelity == one.mean_fidelity
        assert (many.coverage, many.pairs_served, many.handovers) == (
            one.coverage, one.pairs_served, one.handovers)
        np.testing.assert_array_equal(many.pair_a, one.pair_a)
        np.testing.assert_array_equal(many.pair_b, one.pair_b)
        np.testing.assert_array_equal(many.pair_rate_epr_per_s, one.pair_rate_epr_per_s)


def test_thread_count_sources(monkeypatch):
    monkeypatch.setenv("QSATNET_THREADS", "3")
    assert thread_count() == 3
    assert thread_count(1) == 1  # an explicit count wins over the environment
    monkeypatch.delenv("QSATNET_THREADS")
    assert thread_count() >= 1


@pytest.mark.parametrize("env", ["two", "0", "-1"])
def test_bad_thread_environment_is_named(monkeypatch, env):
    monkeypatch.setenv("QSATNET_THREADS", env)
    with pytest.raises(QsatnetError, match="QSATNET_THREADS|threads"):
        simulate(SHORT)


def test_bad_thread_argument():
    with pytest.raises(QsatnetError, match="threads=0"):
        simulate(SHORT, threads=0)


def test_link_budget_shrinks_chunks_without_changing_the_result(monkeypatch):
    from qsatnet import simulation

    whole = simulate(SHORT, threads=2)
    calls = []
    real = simulation.candidate_links

    def counting(scenario, stations, t_s, constellation=None):
        calls.append(t_s.shape[0])
        return real(scenario, stations, t_s, constellation)

    # a budget below one sample's links: every chunk is a single sample
    monkeypatch.setattr(simulation, "_MAX_LINKS_PER_CHUNK", 10)
    monkeypatch.setattr(simulation, "candidate_links", counting)
    small = simulate(SHORT, threads=2)
    assert calls[0] == simulation._PROBE_SAMPLES  # the probe
    assert set(calls[1:]) == {1} and len(calls) == 1 + small.samples
    assert small.rate_epr_per_s == whole.rate_epr_per_s
    assert small.handovers == whole.handovers
