"""Contract suite every optimiser passes, then method-specific checks.

Quality figures (budgets and tolerances below) were set from runs over 8 seeds with a margin:
Branin, BO at 40 evaluations: worst gap 1.4e-3 (tolerance 1e-2); GA at 250: worst 2.2e-3
(tolerance 2e-2). Hartmann-6, BO at 100 evaluations: 6 of 8 seeds within 2e-4, the other 2 in
the basins of local minima (gaps 0.119 and 0.185); hence a median bound of 1e-2 and a per-seed
bound of 0.25. Trajectories depend on floating-point details (a different BLAS thread count
gives different, equally good runs), so the bounds are over several seeds.
"""

import pickle

import numpy as np
import pytest
from numpy.testing import assert_allclose

from qsatnet.errors import QsatnetError
from qsatnet.search.optimizers import (
    METHODS,
    BayesianOptimizer,
    _log_h,
    blend_crossover,
    decayed,
    gaussian_mutation,
    log_expected_improvement,
    make_optimizer,
    pick_parent_pairs,
    select_pool,
)
from qsatnet.search.testfunctions import Ackley, Branin, Hartmann6, Rosenbrock, get_test_function

ODD_BOX = np.array([[-5.0, -4.0], [100.0, 300.0], [0.0, 1e-3]])


def sphere(x):
    return -np.sum((x - ODD_BOX.mean(axis=1)) ** 2 / np.ptp(ODD_BOX, axis=1) ** 2, axis=1)


def drive(opt, f, budget, batch=1):
    """Ask/tell exactly ``budget`` evaluations; return the asked points in order."""
    asked = []
    while len(asked) < budget:
        x = opt.ask(min(batch, budget - len(asked)))
        asked.extend(x)
        opt.tell(x, f(x))
    return np.array(asked)


def gap(method, f, budget, seed, batch=1):
    opt = make_optimizer(method, f.bounds, seed)
    drive(opt, f, budget, batch)
    return f.optimum_value - opt.best[1]


# -- the shared contract --------------------------------------------------------------------


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("batch", [1, 4])
def test_budget_is_respected(method, batch):
    calls = []

    def counted(x):
        calls.append(len(x))
        return sphere(x)

    opt = make_optimizer(method, ODD_BOX, seed=0)
    drive(opt, counted, 23, batch)
    assert sum(calls) == 23
    assert opt.n_told == 23


@pytest.mark.parametrize("method", METHODS)
def test_asked_points_are_inside_bounds(method):
    opt = make_optimizer(method, ODD_BOX, seed=1)
    x = drive(opt, sphere, 40, batch=3)
    assert x.shape == (40, 3)
    assert np.all(x >= ODD_BOX[:, 0]) and np.all(x <= ODD_BOX[:, 1])


@pytest.mark.parametrize("method", METHODS)
def test_same_seed_same_sequence_and_different_seeds_differ(method):
    runs = [drive(make_optimizer(method, ODD_BOX, seed=s), sphere, 30, batch=2) for s in (7, 7, 8)]
    assert np.array_equal(runs[0], runs[1])
    assert not np.allclose(runs[0], runs[2])


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("stop", [4, 13, 27])
def test_pickle_round_trip_continues_identically(method, stop):
    opt = make_optimizer(method, ODD_BOX, seed=3)
    drive(opt, sphere, stop, batch=3)
    copy = pickle.loads(pickle.dumps(opt))
    assert np.array_equal(drive(copy, sphere, 12, 2), drive(opt, sphere, 12, 2))
    assert copy.best[1] == opt.best[1]


@pytest.mark.parametrize("method", METHODS)
def test_pickle_with_points_asked_but_not_told(method):
    opt = make_optimizer(method, ODD_BOX, seed=4)
    drive(opt, sphere, 15)
    x = opt.ask(3)
    opt.tell(x[:1], sphere(x[:1]))
    copy = pickle.loads(pickle.dumps(opt))
    assert np.array_equal(copy.ask(2), opt.ask(2))


def test_pickle_stays_small_for_bo():
    opt = make_optimizer("bo-ei", ODD_BOX, seed=0)
    drive(opt, sphere, 30)
    # Data and hyperparameters only, no cached factorisation: about 3 floats per told point.
    assert len(pickle.dumps(opt)) < 20_000


@pytest.mark.parametrize("method", METHODS)
def test_batch_ask_gives_distinct_points(method):
    opt = make_optimizer(method, ODD_BOX, seed=5)
    drive(opt, sphere, 12)
    x = opt.ask(5)
    assert x.shape == (5, 3)
    assert np.unique(x, axis=0).shape[0] == 5


@pytest.mark.parametrize("method", METHODS)
def test_repeated_single_asks_without_tell_give_distinct_points(method):
    # Asynchronous workers each call ask() before any result comes back.
    opt = make_optimizer(method, ODD_BOX, seed=6)
    drive(opt, sphere, 12)
    x = np.vstack([opt.ask() for _ in range(4)])
    assert np.unique(x, axis=0).shape[0] == 4


@pytest.mark.parametrize("method", ["ga", "random"])
def test_generation_told_in_pieces_equals_told_whole(method):
    whole, pieces = (make_optimizer(method, ODD_BOX, seed=2) for _ in range(2))
    x = whole.ask(25)
    assert np.array_equal(x, pieces.ask(25))
    whole.tell(x, sphere(x))
    for part in (slice(0, 7), slice(7, 18), slice(18, 25)):
        pieces.tell(x[part], sphere(x[part]))
    assert np.array_equal(whole.ask(25), pieces.ask(25))


@pytest.mark.parametrize("method", METHODS)
def test_points_never_asked_can_be_told(method):
    opt = make_optimizer(method, ODD_BOX, seed=0)
    x = ODD_BOX.mean(axis=1)[None, :]
    opt.tell(x, sphere(x))
    drive(opt, sphere, 15, batch=2)
    assert opt.n_told == 16
    assert_allclose(opt.best[0], x[0])  # the centre is the sphere's maximum


@pytest.mark.parametrize("method", METHODS)
def test_failed_and_penalised_scores_do_not_crash(method):
    rng = np.random.default_rng(0)

    def flaky(x):
        y = sphere(x)
        y[rng.random(len(y)) < 0.3] = -1.0
        y[rng.random(len(y)) < 0.1] = np.nan
        return y

    opt = make_optimizer(method, ODD_BOX, seed=0)
    drive(opt, flaky, 30, batch=2)
    assert np.isfinite(opt.best[1])


# -- penalties and the GP -----------------------------------------------------------------------


BRANIN = Branin()
PENALTY = -1.0


def rate_like(x):
    """Branin rescaled to ~1e3..1e5 with ~30% of the box infeasible in a fine scattered pattern."""
    y = 1e5 - 300.0 * -BRANIN(x)
    hashed = np.modf(np.abs(np.sin(x[:, 0] * 12.9898 + x[:, 1] * 78.233) * 43758.5453))[0]
    return np.where(hashed < 0.3, PENALTY, y)


def _r2_on_feasible(opt):
    rng = np.random.default_rng(11)
    xq = BRANIN.bounds[:, 0] + rng.random((400, 2)) * np.ptp(BRANIN.bounds, axis=1)
    truth = 1e5 - 300.0 * -BRANIN(xq)
    post, _ = opt.posterior()
    mean = post.predict((xq - BRANIN.bounds[:, 0]) / np.ptp(BRANIN.bounds, axis=1))[0]
    feasible = opt._y[opt._y > PENALTY]
    pred = mean * feasible.std() + feasible.mean()
    return 1 - np.mean((pred - truth) ** 2) / np.var(truth)


@pytest.mark.parametrize("method", ["bo-lcb", "bo-ei"])
def test_declared_penalty_does_not_wreck_the_gp(method):
    declared = [make_optimizer(method, BRANIN.bounds, s, penalty=PENALTY) for s in range(3)]
    undeclared = [make_optimizer(method, BRANIN.bounds, s) for s in range(3)]
    for opt in declared + undeclared:
        drive(opt, rate_like, 40)
    # A third of the points are penalised, yet the model of the feasible surface is about as
    # good as in runs without infeasible points (mean R^2 ~0.9) and the lengthscales stay near a
    # box width; undeclared, the penalties look like a jagged surface, the lengthscales collapse
    # towards 0.01 and R^2 goes negative.
    assert min(np.sum(opt._y == PENALTY) for opt in declared) >= 5
    r2_declared = np.mean([_r2_on_feasible(opt) for opt in declared])
    r2_undeclared = np.mean([_r2_on_feasible(opt) for opt in undeclared])
    assert r2_declared > 0.6
    assert r2_declared > r2_undeclared + 0.5
    assert min(np.exp(opt.theta[:2]).min() for opt in declared) > 0.1
    # The true maximum is 1e5 - 300 * 0.397887 = 99880.6; the median run gets within 1% of it.
    assert np.median([opt.best[1] for opt in declared]) > 0.99 * 99880.6


def test_infeasible_points_are_not_proposed_again():
    # Half the box (x_1 > 0) is infeasible. With this seed the feasible-only mean beats the
    # incumbent there, so the plain believer (infeasible_target="mean") asked 22 of the 30
    # points there, 18 of them within 1e-12 of each other. Capped: 8 (4 of the 10 random ones).
    opt = make_optimizer("bo-ei", BRANIN.bounds, seed=1, penalty=PENALTY)
    x = drive(opt, lambda x: np.full(len(x), PENALTY) if x[0, 0] > 0 else -BRANIN(x), 30)
    bad = (x[x[:, 0] > 0] - BRANIN.bounds[:, 0]) / np.ptp(BRANIN.bounds, axis=1)
    assert bad.shape[0] <= 10
    gaps = np.linalg.norm(bad[:, None, :] - bad[None, :, :], axis=-1)
    assert gaps[np.triu_indices(bad.shape[0], 1)].min() > 1e-3


def _rising_line_with_a_failed_point(method="bo-ei", **options):
    """A 1-D BO told y = x at 0, 0.1, ..., 0.6 and a penalised point at 0.7, beyond the best."""
    opt = make_optimizer(method, np.array([[0.0, 1.0]]), seed=0, penalty=PENALTY, n_init=2,
                         **options)
    x = np.append(np.linspace(0.0, 0.6, 7), 0.7)[:, None]
    opt.tell(x, np.append(np.linspace(0.0, 0.6, 7), PENALTY))
    return opt


def test_an_infeasible_point_is_no_better_than_the_incumbent_in_the_posterior():
    at = np.array([[0.7]])
    post, incumbent = _rising_line_with_a_failed_point().posterior()
    # Standardised scores; the told points' noise lets the mean stray 1e-3 from the target.
    assert post.predict(at)[0][0] <= incumbent + 0.01
    # The plain believer keeps the feasible-only mean there, which the rising line puts half
    # a standard deviation above the incumbent: the case the cap is for.
    post, incumbent = _rising_line_with_a_failed_point(infeasible_target="mean").posterior()
    assert post.predict(at)[0][0] > incumbent + 0.4


def test_a_state_pickled_before_the_cap_keeps_the_plain_believer():
    old = _rising_line_with_a_failed_point()
    del old.options["infeasible_target"]
    plain = _rising_line_with_a_failed_point(infeasible_target="mean")
    grid = np.linspace(0, 1, 11)[:, None]
    assert np.array_equal(old.posterior()[0].predict(grid)[0],
                          plain.posterior()[0].predict(grid)[0])


def test_lcb_keeps_the_plain_believer_unless_told():
    grid = np.linspace(0, 1, 11)[:, None]

    def mean(**options):
        opt = _rising_line_with_a_failed_point("bo-lcb", **options)
        return opt.posterior()[0].predict(grid)[0]

    assert np.array_equal(mean(), mean(infeasible_target="mean"))
    assert not np.array_equal(mean(), mean(infeasible_target="capped"))


@pytest.mark.parametrize("method", ["bo-lcb", "bo-ei"])
def test_the_cap_changes_nothing_where_every_point_is_feasible(method):
    runs = [make_optimizer(method, BRANIN.bounds, 3, penalty=PENALTY, infeasible_target=t)
            for t in ("capped", "mean")]
    asked = [drive(opt, lambda x: -BRANIN(x), 20, batch=2) for opt in runs]
    assert np.array_equal(asked[0], asked[1])


def test_an_unknown_infeasible_target_is_refused():
    with pytest.raises(QsatnetError, match="infeasible_target 'zero' should be 'capped'"):
        make_optimizer("bo-ei", BRANIN.bounds, 0, infeasible_target="zero")


def test_all_infeasible_start_falls_back_to_random():
    opt = make_optimizer("bo-lcb", BRANIN.bounds, seed=0, penalty=PENALTY)
    x = drive(opt, lambda x: np.full(len(x), PENALTY), 15)
    assert opt.theta is None and np.unique(x, axis=0).shape[0] == 15


# -- quality: known optima, and random search as the floor -----------------------------------


@pytest.mark.parametrize("method", ["bo-lcb", "bo-ei"])
def test_bo_finds_branin_optimum_in_40_evaluations(method):
    gaps = [gap(method, BRANIN, 40, seed) for seed in range(4)]
    assert max(gaps) < 1e-2


def test_ga_finds_branin_optimum_in_250_evaluations():
    gaps = [gap("ga", BRANIN, 250, seed, batch=5) for seed in range(5)]
    assert max(gaps) < 2e-2


@pytest.mark.parametrize("method", ["bo-lcb", "bo-ei"])
def test_bo_finds_hartmann6_optimum_in_100_evaluations(method):
    # Six seeds: with the two of eight that end in local minima among them, the median is
    # still that of the seeds that found the optimum.
    gaps = [gap(method, Hartmann6(), 100, seed) for seed in range(6)]
    assert np.median(gaps) < 1e-2
    assert max(gaps) < 0.25


@pytest.mark.parametrize(
    ("method", "function", "budget"),
    [
        ("ga", BRANIN, 150),
        ("ga", Hartmann6(), 250),
    ],
)
def test_beats_random_search_median(method, function, budget):
    # Bayesian optimisation's own rows would be weaker than its optimum tests above: a gap
    # below 1e-2 at 40 (Branin) and 100 (Hartmann-6) evaluations, where random search's median
    # gaps are 1.3 and 1.2.
    seeds = range(5)
    mine = np.median([gap(method, function, budget, s) for s in seeds])
    floor = np.median([gap("random", function, budget, s) for s in seeds])
    assert mine < 0.25 * floor  # observed ratios 0.0002..0.12


# -- method-specific pieces ------------------------------------------------------------------


def _in_some_blx_box(points, pool, alpha):
    """For each point ``(n, dim)``, whether some pair of distinct pool members' BLX-alpha box
    (per gene: their interval widened by alpha of its length on both sides, clipped to [0, 1])
    holds it in every gene at once."""
    lo = np.minimum(pool[:, None, :], pool[None, :, :])
    hi = np.maximum(pool[:, None, :], pool[None, :, :])
    span = hi - lo
    lo, hi = np.clip(lo - alpha * span, 0, 1), np.clip(hi + alpha * span, 0, 1)
    eps = 1e-12
    inside = (points[:, None, None, :] >= lo - eps) & (points[:, None, None, :] <= hi + eps)
    distinct = ~np.eye(pool.shape[0], dtype=bool)
    return (inside.all(axis=-1) & distinct).any(axis=(1, 2))


def test_ga_generation_layout():
    # Without mutation a child is a BLX-0.5 blend of two pool members, so it lies in the box of
    # one pair of them in every gene at once: a uniform point rarely does (checked below).
    opt = make_optimizer("ga", ODD_BOX, seed=0, mutation_rate=0.0, mutation_rate_min=0.0)
    x0 = opt.ask(25)
    opt.tell(x0, sphere(x0))
    x1 = opt.ask(25)
    assert opt.generation == 1
    assert_allclose(x1[0], opt.best[0])  # elite first
    to_unit = lambda x: (x - ODD_BOX[:, 0]) / np.ptp(ODD_BOX, axis=1)
    pool = to_unit(x0[np.argsort(-sphere(x0), kind="stable")[:5]])
    children = to_unit(x1[1:23])
    assert _in_some_blx_box(children, pool, alpha=0.5).all()
    uniform = np.random.default_rng(1).random((400, 3))
    assert _in_some_blx_box(uniform, pool, alpha=0.5).mean() < 0.5


def test_ga_operators():
    rng = np.random.default_rng(0)
    u = np.array([[0.1, 0.1], [0.1, 0.1], [0.5, 0.5], [0.9, 0.9]])
    pool = select_pool(u, np.array([3.0, 3.0, 2.0, np.nan]), size=5)
    assert_allclose(pool, [[0.1, 0.1], [0.5, 0.5]])  # duplicate dropped, NaN never selected
    pairs = pick_parent_pairs(rng, 5, 1000)
    assert np.all(pairs[:, 0] != pairs[:, 1]) and set(np.unique(pairs)) == set(range(5))
    a, b = np.zeros((2000, 1)), np.ones((2000, 1))
    child = blend_crossover(rng, a, b, alpha=0.5)
    assert -0.5 <= child.min() < -0.45 and 1.45 < child.max() <= 1.5
    mutated = gaussian_mutation(rng, np.zeros((1000, 4)), rate=0.25, scale=0.1)
    assert_allclose(np.mean(mutated != 0), 0.25, atol=0.02)
    assert_allclose(decayed(0.5, 0.1, 10, 10.0), 0.5 / np.e)
    assert decayed(0.5, 0.1, 100, 10.0) == 0.1


def test_log_expected_improvement_matches_direct_formula_and_is_smooth():
    from scipy.stats import norm

    z = np.linspace(-30, 6, 721)
    direct = np.log(norm.pdf(z) + z * norm.cdf(z))
    log_h, slope = _log_h(z)
    assert_allclose(log_h, direct, rtol=1e-9, atol=1e-12)
    assert_allclose(slope, norm.cdf(z) / np.exp(direct), rtol=1e-8)
    # No jumps where the evaluation switches formula.
    edges = np.array([-40.0, -1.0])
    for e in edges:
        lo, hi = _log_h(np.array([e - 1e-9, e + 1e-9]))[0]
        assert_allclose(lo, hi, rtol=1e-7)
    _, dmu, dsigma = log_expected_improvement(np.array([0.3]), np.array([0.7]), 1.0)
    h = 1e-6
    fd_mu = (
        log_expected_improvement(np.array([0.3 + h]), np.array([0.7]), 1.0)[0]
        - log_expected_improvement(np.array([0.3 - h]), np.array([0.7]), 1.0)[0]
    ) / (2 * h)
    fd_sigma = (
        log_expected_improvement(np.array([0.3]), np.array([0.7 + h]), 1.0)[0]
        - log_expected_improvement(np.array([0.3]), np.array([0.7 - h]), 1.0)[0]
    ) / (2 * h)
    assert_allclose([dmu[0], dsigma[0]], [fd_mu[0], fd_sigma[0]], rtol=1e-6)


def test_bo_refit_schedule_is_geometric():
    opt = make_optimizer("bo-lcb", np.tile([0.0, 1.0], (2, 1)), seed=0, n_candidates=64)
    drive(opt, lambda x: -np.sum((x - 0.3) ** 2, axis=1), 60)
    # Fits at 10, 11, 13, 15, 17, 19, 21, 24, 27, 30, 33, 37, 41, 46, 51, 57: 16 instead of 51.
    assert opt.n_fits == 16
    every = make_optimizer(
        "bo-lcb", np.tile([0.0, 1.0], (2, 1)), 0, n_candidates=64, refit_growth=1.0
    )
    drive(every, lambda x: -np.sum((x - 0.3) ** 2, axis=1), 30)
    assert every.n_fits == 21


def test_test_functions_carry_their_optimum():
    for f in (Branin(), Hartmann6(), Rosenbrock(5), Ackley(9), get_test_function("ackley", 3)):
        assert_allclose(f(f.optimizers), f.optimum_value, atol=1e-5)
        assert f.bounds.shape == (f.dim, 2)
        x = f.bounds[:, 0] + np.random.default_rng(0).random((200, f.dim)) * np.ptp(f.bounds, 1)
        assert np.all(f(x) <= f.optimum_value + 1e-9)


def test_bad_input_is_a_clear_error():
    with pytest.raises(QsatnetError, match="unknown optimiser 'cma'"):
        make_optimizer("cma", ODD_BOX, 0)
    with pytest.raises(QsatnetError, match="unknown option"):
        make_optimizer("ga", ODD_BOX, 0, populaton_size=10)
    with pytest.raises(QsatnetError, match="low < high"):
        make_optimizer("random", [[1.0, 0.0]], 0)
    with pytest.raises(QsatnetError, match="no finite score"):
        _ = make_optimizer("bo-ei", ODD_BOX, 0).best
    opt = make_optimizer("bo-ei", ODD_BOX, 0)
    assert isinstance(opt, BayesianOptimizer) and opt.method == "bo-ei"
    with pytest.raises(QsatnetError, match="positive integer"):
        opt.ask(0)
    with pytest.raises(QsatnetError, match="should be"):
        opt.tell(np.zeros((2, 3)), np.zeros(3))
