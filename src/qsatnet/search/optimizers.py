"""Ask/tell optimisers that maximise a black-box score over a box (SPEC section 8).

Every optimiser works the same way::

    opt = make_optimizer("bo-ei", bounds, seed=0)
    for _ in range(budget):
        x = opt.ask()          # (1, dim)
        opt.tell(x, f(x))      # f returns (1,) scores to maximise
    x_best, y_best = opt.best

Contract shared by all methods (tested in ``tests/test_optimizers.py``):

- The state is a pure function of ``(seed, options, sequence of ask/tell calls)``: one
  ``numpy.random.Generator`` seeded once, no clock, no global random state, no disk.
- An optimiser pickles, and an unpickled copy continues exactly as the original would. The
  state is data (told points, hyperparameters, generator), never a cache, so pickles stay small
  (~150 kB at 1000 observations in 9 dimensions) and resumption is bit-exact on the same
  NumPy/BLAS build and thread count (BLAS threading changes the last bits of a factorisation,
  and BO trajectories follow them).
- ``ask(n)`` returns ``(n, dim)`` points inside the bounds; ``n > 1`` is a batch for parallel
  workers. ``tell(x, y)`` takes ``(m, dim)`` points and ``(m,)`` scores. Partial tells are
  allowed for every method: points may be told in any grouping and order, and points that were
  never asked may be told too (they are simply more data).
- Scores that are not finite (NaN, -inf) never become ``best``; the Bayesian optimisers also
  take an explicit ``penalty`` option for the fixed score of infeasible points (SPEC section 7).

Internally all methods work in the unit cube ``[0, 1]^dim``; the box is applied at the edge.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np
from scipy.optimize import minimize
from scipy.special import erfcx, ndtr
from scipy.stats import qmc

from qsatnet.errors import QsatnetError
from qsatnet.search.gp import GPPosterior, fit_hyperparameters, single_blas_thread
from qsatnet.search.space import wrap

METHODS = ("bo-lcb", "bo-ei", "ga", "random")
# Where the GA draws its parents from: every individual told so far (default) or the generation
# just scored (the paper's Algorithm 1).
POOL_SOURCES = ("archive", "generation")
# The protocols a run may follow: qsatnet's variants, or the published ones (SPEC.md s.8).
PROTOCOLS = ("default", "paper")
# The options of each method's ``paper`` variant (SPEC.md s.8): the GA of the paper's Algorithm 1
# (the current generation's 5 best as the pool, 23 children and 2 random individuals, no
# elitism); the BO that fits the penalty value as data (no ``penalty`` option, so penalised
# points are modelled as real scores).
PAPER_OPTIONS: dict[str, dict[str, Any]] = {
    "ga": {"pool_source": "generation", "elitism": False, "n_random": 2},
    "bo-lcb": {"penalty": None},
    "bo-ei": {"penalty": None},
    "random": {},
}


class Optimizer:
    """Base class: bounds handling, the record of told points and ``best``.

    Args:
        bounds: ``(dim, 2)`` box, one ``[low, high]`` row per coordinate, low < high.
        seed: seed of the optimiser's only random generator.
        circular: ``(dim,)`` whether each coordinate is an angle whose box ends are one point
            (RAAN, phase): points wrap around it instead of being clipped, GA crossover takes
            the shorter arc between parents and the GP measures chords. None: no angle.
        **options: method options; see each subclass's ``defaults``. Unknown names are an error.
    """

    method: ClassVar[str] = ""
    defaults: ClassVar[dict[str, Any]] = {}
    # The state of a run pickled before angles existed has none.
    circular: np.ndarray | None = None

    def __init__(self, bounds: np.ndarray, seed: int, circular=None, **options: Any) -> None:
        bounds = np.array(bounds, dtype=float)
        if bounds.ndim != 2 or bounds.shape[1] != 2 or bounds.shape[0] < 1:
            raise QsatnetError(
                f"bounds of shape {bounds.shape} should be (dim, 2) rows of [low, high]"
            )
        if not np.all(np.isfinite(bounds)) or np.any(bounds[:, 0] >= bounds[:, 1]):
            raise QsatnetError(f"bounds {bounds.tolist()} need finite low < high in every row")
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise QsatnetError(f"seed {seed!r} should be a non-negative integer")
        unknown = sorted(set(options) - set(self.defaults))
        if unknown:
            raise QsatnetError(
                f"unknown option(s) {unknown} for {self.method!r}; valid: {sorted(self.defaults)}"
            )
        self.bounds = bounds
        self.dim = bounds.shape[0]
        if circular is not None:
            circular = np.array(circular, dtype=bool).reshape(-1)
            if circular.shape != (self.dim,):
                raise QsatnetError(f"circular has {circular.shape[0]} flags for {self.dim} coordinates")
            self.circular = circular if circular.any() else None
        self.seed = int(seed)
        self.options = {**self.defaults, **options}
        self._rng = np.random.default_rng(self.seed)
        self._low = bounds[:, 0].copy()
        self._width = bounds[:, 1] - bounds[:, 0]
        self._u = np.empty((0, self.dim))  # told points, unit cube
        self._x = np.empty((0, self.dim))  # told points, as told
        self._y = np.empty(0)

    # -- public interface -------------------------------------------------------------------

    def ask(self, n: int = 1) -> np.ndarray:
        """Propose points to evaluate next.

        Args:
            n: batch size (>= 1).

        Returns:
            ``(n, dim)`` points inside ``bounds``.
        """
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise QsatnetError(f"ask(n={n!r}): n should be a positive integer")
        u = self._into_box(self._ask(int(n)))
        return np.clip(self._low + u * self._width, self.bounds[:, 0], self.bounds[:, 1])

    def _into_box(self, u: np.ndarray) -> np.ndarray:
        """Unit-cube points clipped to the cube, angles wrapped into [0, 1) instead."""
        if self.circular is None:
            return np.clip(u, 0.0, 1.0)
        return np.where(self.circular, wrap(u, 1.0), np.clip(u, 0.0, 1.0))

    def ask_limit(self) -> int | None:
        """The most points :meth:`ask` hands out before it needs the scores of those asked.

        A driver that asks at most this many points per step, and tells each step before the
        next ask, gets the same points whatever its batch size. None: no limit (every point a
        batched ask proposes is a function of what was told before the ask).
        """
        return None

    def tell(self, x: np.ndarray, y: np.ndarray) -> None:
        """Report scores (to maximise) of evaluated points.

        Args:
            x: ``(m, dim)`` points, usually rows returned by :meth:`ask`.
            y: ``(m,)`` their scores. NaN or -inf marks a failed evaluation.
        """
        x = np.array(x, dtype=float, ndmin=2)
        y = np.array(y, dtype=float, ndmin=1)
        if x.ndim != 2 or x.shape[1] != self.dim:
            raise QsatnetError(f"tell: x of shape {x.shape} should be (m, {self.dim})")
        if y.shape != (x.shape[0],):
            raise QsatnetError(f"tell: y of shape {y.shape} should be ({x.shape[0]},) like x")
        if not np.all(np.isfinite(x)):
            raise QsatnetError("tell: x contains NaN or infinite coordinates")
        u = (x - self._low) / self._width
        self._u = np.vstack([self._u, u])
        self._x = np.vstack([self._x, x])
        self._y = np.concatenate([self._y, y])
        self._tell(x, u, y)

    @property
    def best(self) -> tuple[np.ndarray, float]:
        """The best point told so far and its score; the earliest wins ties.

        Returns:
            ``(x, y)``: ``(dim,)`` point and its score.
        """
        finite = np.isfinite(self._y)
        if not np.any(finite):
            raise QsatnetError("best: no finite score has been told yet; call tell() first")
        i = int(np.argmax(np.where(finite, self._y, -np.inf)))
        return self._x[i].copy(), float(self._y[i])

    @property
    def n_told(self) -> int:
        """Number of evaluations told so far."""
        return int(self._y.shape[0])

    # -- hooks for subclasses ---------------------------------------------------------------

    def _ask(self, n: int) -> np.ndarray:
        raise NotImplementedError

    def _tell(self, x: np.ndarray, u: np.ndarray, y: np.ndarray) -> None:
        """Called after the record is updated; ``x`` as told, ``u`` in the unit cube."""


class RandomSearch(Optimizer):
    """Uniform random search in the box: the floor every other method must beat."""

    method = "random"
    defaults: ClassVar[dict[str, Any]] = {}

    def _ask(self, n: int) -> np.ndarray:
        return self._rng.random((n, self.dim))


# -- genetic algorithm: small operators -------------------------------------------------------


def random_individuals(rng: np.random.Generator, n: int, dim: int) -> np.ndarray:
    """Uniform individuals in the unit cube.

    Returns:
        ``(n, dim)`` array.
    """
    return rng.random((n, dim))


def select_pool(u: np.ndarray, y: np.ndarray, size: int) -> np.ndarray:
    """The ``size`` best distinct individuals (truncation selection over the whole archive).

    Re-evaluated elites appear in the archive many times; duplicates are dropped so that the
    pool keeps ``size`` different parents. Ties go to the earliest told.

    Args:
        u: ``(m, dim)`` archive of told individuals.
        y: ``(m,)`` their scores; non-finite scores are never selected.
        size: pool size.

    Returns:
        ``(k, dim)`` pool, best first, ``k <= size``.
    """
    order = np.argsort(-np.where(np.isfinite(y), y, -np.inf), kind="stable")
    order = order[np.isfinite(y[order])]
    pool: list[np.ndarray] = []
    for i in order:
        if not any(np.array_equal(u[i], p) for p in pool):
            pool.append(u[i])
            if len(pool) == size:
                break
    return np.array(pool).reshape(-1, u.shape[1])


def pick_parent_pairs(rng: np.random.Generator, pool_size: int, n: int) -> np.ndarray:
    """Two different parents per child, uniformly from the pool.

    Returns:
        ``(n, 2)`` integer indices into the pool.
    """
    first = rng.integers(pool_size, size=n)
    second = (first + rng.integers(1, pool_size, size=n)) % pool_size
    return np.stack([first, second], axis=1)


def blend_crossover(
    rng: np.random.Generator, parents_a: np.ndarray, parents_b: np.ndarray, alpha: float
) -> np.ndarray:
    """BLX-alpha: each gene uniform on the parents' interval widened by alpha on both sides.

    Widening (alpha = 0.5) lets children leave the parents' hull, so the population does not
    shrink onto the pool under crossover alone.

    Args:
        parents_a: ``(n, dim)`` first parents.
        parents_b: ``(n, dim)`` second parents.
        alpha: widening as a fraction of the parents' distance per gene.

    Returns:
        ``(n, dim)`` children (not clipped).
    """
    t = rng.uniform(-alpha, 1.0 + alpha, size=parents_a.shape)
    return parents_a + t * (parents_b - parents_a)


def gaussian_mutation(
    rng: np.random.Generator, u: np.ndarray, rate: float, scale: float
) -> np.ndarray:
    """Add N(0, scale^2) to each gene with probability ``rate`` (unit-cube units).

    Returns:
        ``(n, dim)`` mutated copy (not clipped).
    """
    mask = rng.random(u.shape) < rate
    return u + mask * rng.normal(0.0, scale, size=u.shape)


def decayed(initial: float, floor: float, generation: int, decay_generations: float) -> float:
    """Exponential decay ``initial * exp(-generation / decay_generations)``, not below ``floor``."""
    return max(floor, initial * math.exp(-generation / decay_generations))


class GeneticAlgorithm(Optimizer):
    """Generational GA with truncation selection from the archive (SPEC section 8).

    Generation 0 is ``population_size`` random individuals. Every later generation of 25 is:
    slot 0 the best individual ever told (elitism; its repeat evaluation is what the study's
    cache absorbs), then 22 children, then 2 new random individuals. 10% of 25 is 2.5; rounding
    the random share down to 2 makes elite + children 23 of 25 (92%), the nearest to 90%. Each
    child takes two different parents drawn uniformly from the pool (the 5 best distinct
    individuals told so far, over all generations), BLX-0.5 crossover, then Gaussian mutation of
    each gene with probability ``mutation_rate * exp(-g / mutation_decay)`` and standard deviation
    ``mutation_scale * exp(-g / mutation_decay)`` (unit-cube units) at generation g, floored at
    ``mutation_rate_min`` and ``mutation_scale_min``, then clipping to the box. An angle
    (``circular``) is blended along the shorter arc between its parents and wrapped, not clipped.

    ``pool_source = "generation"`` with ``elitism = False`` is the paper's Algorithm 1 (the
    ``paper`` variant, :data:`PAPER_OPTIONS`): the pool is the 5 best distinct individuals of
    the generation just scored, and a generation is 23 children and 2 random individuals.

    ``ask(n)`` hands out the next n members of the current generation; a batch may span a
    generation boundary. The next generation is bred when the first of its members is asked,
    from everything told by then. :meth:`ask_limit` is what is left of the current generation,
    so a driver that asks at most that many points per step (as qsatnet's does) and tells each
    step before the next ask gets the exact generational scheme, and the same points for any
    number of workers.
    """

    method = "ga"
    defaults: ClassVar[dict[str, Any]] = {
        "population_size": 25,
        "pool_size": 5,
        "pool_source": "archive",
        "n_random": 2,
        "elitism": True,
        "crossover_alpha": 0.5,
        "mutation_rate": 0.5,
        "mutation_scale": 0.1,
        "mutation_decay": 10.0,
        "mutation_rate_min": 0.1,
        "mutation_scale_min": 0.01,
    }

    def __init__(self, bounds: np.ndarray, seed: int, circular=None, **options: Any) -> None:
        super().__init__(bounds, seed, circular, **options)
        o = self.options
        if o["population_size"] < 2 or not 2 <= o["pool_size"]:
            raise QsatnetError(
                f"population_size {o['population_size']} and pool_size {o['pool_size']} "
                "should both be at least 2"
            )
        if o["pool_source"] not in POOL_SOURCES:
            raise QsatnetError(
                f"pool_source {o['pool_source']!r} is unknown; use {' or '.join(POOL_SOURCES)}"
            )
        if not 0 <= o["n_random"] <= o["population_size"] - 1 - int(o["elitism"]):
            raise QsatnetError(
                f"n_random {o['n_random']} leaves no room for children in a population of "
                f"{o['population_size']}"
            )
        self.generation = -1
        self._population = np.empty((0, self.dim))
        self._next = 0

    def _breed(self) -> np.ndarray:
        o = self.options
        size = o["population_size"]
        if self.generation == 0:
            return random_individuals(self._rng, size, self.dim)
        if o["pool_source"] == "generation":
            # The paper's Algorithm 1: the pool is the best of the generation just scored (the
            # last population_size told points, since a generation is bred only once all of the
            # one before is told).
            size_told = min(size, self._y.shape[0])
            pool = select_pool(self._u[-size_told:], self._y[-size_told:], o["pool_size"])
        else:
            pool = select_pool(self._u, self._y, o["pool_size"])
        parts = []
        if o["elitism"] and pool.shape[0] > 0:
            parts.append(pool[:1])
        n_children = size - o["n_random"] - sum(p.shape[0] for p in parts)
        if pool.shape[0] >= 2:
            pairs = pick_parent_pairs(self._rng, pool.shape[0], n_children)
            first, second = pool[pairs[:, 0]], pool[pairs[:, 1]]
            if self.circular is not None:
                # an angle's second parent at its image nearest the first: the blend then
                # spans the shorter arc between them
                second = np.where(self.circular, first + wrap(second - first + 0.5, 1.0) - 0.5,
                                  second)
            children = blend_crossover(self._rng, first, second, o["crossover_alpha"])
            rate = decayed(
                o["mutation_rate"], o["mutation_rate_min"], self.generation, o["mutation_decay"]
            )
            scale = decayed(
                o["mutation_scale"], o["mutation_scale_min"], self.generation, o["mutation_decay"]
            )
            children = gaussian_mutation(self._rng, children, rate, scale)
            parts.append(self._into_box(children))
        else:
            # Nothing (or one point) told yet: there is no pair to breed from.
            parts.append(random_individuals(self._rng, n_children, self.dim))
        parts.append(random_individuals(self._rng, o["n_random"], self.dim))
        return np.vstack(parts)

    def ask_limit(self) -> int | None:
        # The next generation is bred from every score of the current one, so a step ends at
        # the generation's end: the GA then asks the same points for any batch size.
        left = self._population.shape[0] - self._next
        return left if left > 0 else self.options["population_size"]

    def _ask(self, n: int) -> np.ndarray:
        out = []
        while n > 0:
            if self._next == self._population.shape[0]:
                self.generation += 1
                self._population = self._breed()
                self._next = 0
            take = min(n, self._population.shape[0] - self._next)
            out.append(self._population[self._next : self._next + take])
            self._next += take
            n -= take
        return np.vstack(out)


# -- Bayesian optimisation ---------------------------------------------------------------------


def confidence_bound(
    mu: np.ndarray, sigma: np.ndarray, kappa: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Upper confidence bound of the score, mu + kappa sigma (the LCB of the negated score).

    Args:
        mu: ``(m,)`` posterior means.
        sigma: ``(m,)`` posterior standard deviations.
        kappa: exploration weight.

    Returns:
        ``(value, dvalue_dmu, dvalue_dsigma)``, each ``(m,)``.
    """
    return mu + kappa * sigma, np.ones_like(mu), np.full_like(sigma, kappa)


def _log_h(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """log h(z) with h(z) = phi(z) + z Phi(z), and d log h / dz = Phi(z) / h(z).

    EI = sigma h(z) underflows to 0 a few sigma below the incumbent, which flattens the
    acquisition over most of the box; in logs it keeps a usable slope everywhere.
    """
    z = np.asarray(z, dtype=float)
    log_phi = -0.5 * z**2 - 0.5 * np.log(2.0 * np.pi)
    mid = (z > -40.0) & (z <= -1.0)
    far = z <= -40.0
    near = ~(mid | far)
    log_h = np.empty_like(z)
    slope = np.empty_like(z)
    zn = z[near]
    hn = np.exp(log_phi[near]) + zn * ndtr(zn)
    log_h[near] = np.log(hn)
    slope[near] = ndtr(zn) / hn
    # Below -1, Phi = phi m with the Mills-type ratio m = sqrt(pi/2) erfcx(-z / sqrt2), stable
    # for negative z; h = phi (1 + z m) and Phi / h = m / (1 + z m).
    zm = z[mid]
    m = np.sqrt(np.pi / 2.0) * erfcx(-zm / np.sqrt(2.0))
    one_zm = 1.0 + zm * m
    log_h[mid] = log_phi[mid] + np.log(one_zm)
    slope[mid] = m / one_zm
    # Far tail: 1 + z m = z^-2 - 3 z^-4 + 15 z^-6 - ..., whose direct evaluation cancels.
    zf = z[far]
    series = zf**-2 - 3.0 * zf**-4 + 15.0 * zf**-6
    log_h[far] = log_phi[far] + np.log(series)
    slope[far] = np.sqrt(np.pi / 2.0) * erfcx(-zf / np.sqrt(2.0)) / series
    return log_h, slope


def log_expected_improvement(
    mu: np.ndarray, sigma: np.ndarray, incumbent: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """log EI over the incumbent, log(sigma h(z)) with z = (mu - incumbent) / sigma.

    Args:
        mu: ``(m,)`` posterior means.
        sigma: ``(m,)`` posterior standard deviations (> 0).
        incumbent: best target so far, same units as ``mu``.

    Returns:
        ``(value, dvalue_dmu, dvalue_dsigma)``, each ``(m,)``.
    """
    z = (mu - incumbent) / sigma
    log_h, slope = _log_h(z)
    return np.log(sigma) + log_h, slope / sigma, (1.0 - slope * z) / sigma


class BayesianOptimizer(Optimizer):
    """GP Bayesian optimisation with confidence-bound or expected-improvement acquisition.

    Model: zero-mean GP with Matern-5/2 ARD kernel (:mod:`qsatnet.search.gp`) on unit-cube
    inputs and standardised scores; hyperparameters by maximum marginal likelihood (L-BFGS-B,
    analytic gradient, a warm start from the previous fit plus ``n_restarts`` seeded random
    starts while there are at most ``restart_max_points`` feasible points).

    Refit policy: hyperparameters are refitted whenever the number of feasible observations has
    grown by a factor ``refit_growth`` (default 1.1) since the last fit: at 10, 11, 13, 15, 17,
    ..., every 10th step near 100 and every 100th near 1000, so 47 fits over a 1200-point run
    instead of 1191. Between fits the hyperparameters are frozen and the posterior is
    conditioned on every observation (standardisation included) at each ask; at 1000 points the
    factorisation costs ~20 ms, so the posterior is rebuilt from the record rather than carried,
    which keeps the pickled state small and resumption exact. ``refit_growth=1`` refits at every
    step (the reference the benchmark compares against).

    Infeasible points: a score ``<= penalty`` (or non-finite) marks an infeasible point. The
    hyperparameters and the standardisation see feasible points only. Infeasible points then
    enter the posterior with a stand-in target, the feasible-only posterior mean there (a
    kriging believer), so a fixed penalty among real scores cannot bend the surface or shrink
    the lengthscales; the stand-in shrinks the variance there. ``infeasible_target="capped"``
    caps the stand-in at the best feasible score, ``"mean"`` does not; the default (None) caps
    for EI and not for LCB. Uncapped, wherever the mean beats the incumbent EI stays positive
    at zero variance and larger just beside the point, so the search keeps asking there: with
    the ``penalty`` allocation at D = 5 (36% of the box infeasible) 88% of BO-EI's asks on the
    real day were infeasible, and 40% capped. LCB's high values come from the variance, so it
    rarely sits on an infeasible point either way, and the cap did not help it
    (``benchmarks/bench_bo_infeasible.py``). Runs stored before the option existed resume
    uncapped. Without ``penalty`` a penalty score is modelled as a real one; pass the
    objective's penalty value.

    Angles (``circular``): each enters the GP as the two columns cos(2 pi u) / (2 pi),
    sin(2 pi u) / (2 pi) with one lengthscale (:mod:`qsatnet.search.gp`, tied lengthscales), so
    the kernel distance is the chord and wraps; the acquisition's input gradient follows through
    the embedding.

    Acquisition (maximised in the unit cube): ``bo-lcb`` takes mu + kappa sigma of the score
    (SPEC: mu - kappa sigma of the negated score, kappa = 1.96); ``bo-ei`` takes log expected
    improvement over the best feasible target. The optimiser scores ``n_candidates`` scrambled
    Sobol points plus ``n_local`` Gaussian perturbations of the 5 best points, then polishes the
    ``n_polish`` best candidates with L-BFGS-B using the analytic acquisition gradient.

    Batches: ``ask(n)`` picks points one at a time and conditions the posterior on each as if it
    had scored its posterior mean (kriging believer), with a block Cholesky update and no
    refit. Points asked but not yet told are kept as pending and treated the same way, so
    asynchronous workers calling ``ask()`` repeatedly get distinct points (``clear_pending()``
    forgets them, e.g. after a worker died). The first ``n_init`` points (told or pending) are
    uniform random.
    """

    method = "bo"
    defaults: ClassVar[dict[str, Any]] = {
        "n_init": 10,
        "kappa": 1.96,
        "penalty": None,
        "refit_growth": 1.1,
        "n_restarts": 2,
        "restart_max_points": 200,
        "fit_maxiter": 100,
        "n_candidates": 1024,
        "n_local": 256,
        "n_polish": 4,
        "polish_maxiter": 30,
        "infeasible_target": None,
    }

    def __init__(self, bounds: np.ndarray, seed: int, circular=None, acquisition: str = "ei",
                 **options: Any):
        super().__init__(bounds, seed, circular, **options)
        if acquisition not in ("lcb", "ei"):
            raise QsatnetError(f"acquisition {acquisition!r} should be 'lcb' or 'ei'")
        if self.options["n_init"] < 2:
            raise QsatnetError(f"n_init {self.options['n_init']} should be at least 2")
        if self.options["infeasible_target"] not in (None, "capped", "mean"):
            raise QsatnetError(f"infeasible_target {self.options['infeasible_target']!r} "
                               "should be 'capped', 'mean' or None (capped for EI only)")
        self.acquisition = acquisition
        self.method = f"bo-{acquisition}"
        self.theta: np.ndarray | None = None
        self.n_fits = 0
        self._n_at_fit = 0
        self._pending = np.empty((0, self.dim))  # asked, not told; as returned by ask

    # -- data views -------------------------------------------------------------------------

    def _feasible(self) -> np.ndarray:
        ok = np.isfinite(self._y)
        if self.options["penalty"] is not None:
            ok &= self._y > self.options["penalty"]
        return ok

    def _caps_stand_ins(self) -> bool:
        # The state of a run pickled before the option existed has the plain believer.
        target = self.options.get("infeasible_target", "mean")
        return self.acquisition == "ei" if target is None else target == "capped"

    def _standardised(self, ok: np.ndarray) -> np.ndarray:
        y = self._y[ok]
        std = y.std()
        return (y - y.mean()) / (std if std > 0 else 1.0)

    # -- tell: bookkeeping and refit policy -------------------------------------------------

    def _tell(self, x: np.ndarray, u: np.ndarray, y: np.ndarray) -> None:
        for row in x:
            hits = np.flatnonzero(np.all(self._pending == row, axis=1))
            if hits.size:
                self._pending = np.delete(self._pending, hits[0], axis=0)
        ok = self._feasible()
        n_ok = int(ok.sum())
        if n_ok < 2 or self.n_told < self.options["n_init"]:
            return
        # The 1e-9 keeps 10 * 1.1 = 11.000000000000002 from rounding up to 12.
        grown = math.ceil(self._n_at_fit * self.options["refit_growth"] - 1e-9)
        due = max(self._n_at_fit + 1, grown)
        if self.theta is None or n_ok >= due:
            restarts = (
                self.options["n_restarts"] if n_ok <= self.options["restart_max_points"] else 0
            )
            with single_blas_thread():
                self.theta = fit_hyperparameters(
                    self._embed(self._u[ok]),
                    self._standardised(ok),
                    self._rng,
                    theta0=self.theta,
                    n_restarts=restarts,
                    maxiter=self.options["fit_maxiter"],
                    tie=self._tie(),
                )
            self._n_at_fit = n_ok
            self.n_fits += 1

    # -- angles: the GP's input columns ----------------------------------------------------------

    def _tie(self) -> np.ndarray | None:
        """The coordinate of each GP input column (None: one column per coordinate)."""
        if self.circular is None:
            return None
        return np.concatenate([np.arange(self.dim), np.flatnonzero(self.circular)])

    def _embed(self, u: np.ndarray) -> np.ndarray:
        """GP input columns of unit-cube points ``(..., dim)``: an angle's column becomes
        cos(2 pi u) / (2 pi) and a sin(2 pi u) / (2 pi) column is appended for it."""
        if self.circular is None:
            return u
        turn = 2.0 * np.pi * u[..., self.circular]
        z = u.copy()
        z[..., self.circular] = np.cos(turn) / (2.0 * np.pi)
        return np.concatenate([z, np.sin(turn) / (2.0 * np.pi)], axis=-1)

    def _unembed(self, z: np.ndarray) -> np.ndarray:
        """Unit-cube points of GP input columns (the inverse of :meth:`_embed`)."""
        if self.circular is None:
            return z
        u = z[..., : self.dim].copy()
        angle = np.arctan2(z[..., self.dim :], u[..., self.circular])
        u[..., self.circular] = wrap(angle / (2.0 * np.pi), 1.0)
        return u

    def _embed_gradient(self, u: np.ndarray, grad_z: np.ndarray) -> np.ndarray:
        """A gradient over the GP input columns of ``_embed(u)`` as one over ``u`` (``(dim,)``)."""
        if self.circular is None:
            return grad_z
        turn = 2.0 * np.pi * u[self.circular]
        g = grad_z[: self.dim].copy()
        g[self.circular] = -np.sin(turn) * g[self.circular] + np.cos(turn) * grad_z[self.dim :]
        return g

    # -- ask --------------------------------------------------------------------------------

    def posterior(self) -> tuple[GPPosterior, float]:
        """The current model: feasible data, believer targets at infeasible and pending points.

        Returns:
            ``(posterior, incumbent)``: the GP over standardised scores and the best
            standardised feasible score.
        """
        ok = self._feasible()
        ys = self._standardised(ok)
        post = GPPosterior(self._embed(self._u[ok]), ys, self.theta, tie=self._tie())
        incumbent = float(ys.max())
        n_bad = int((~ok).sum())
        extra = self._embed(np.vstack([self._u[~ok], (self._pending - self._low) / self._width]))
        if extra.shape[0]:
            target = post.predict(extra)[0]
            if self._caps_stand_ins():
                target[:n_bad] = np.minimum(target[:n_bad], incumbent)
            post = post.append(extra, target)
        return post, incumbent

    def _acq(self, mu, sigma, incumbent):
        if self.acquisition == "lcb":
            return confidence_bound(mu, sigma, self.options["kappa"])
        return log_expected_improvement(mu, sigma, incumbent)

    def _maximise_acquisition(self, post: GPPosterior, incumbent: float) -> np.ndarray:
        o = self.options
        rng = self._rng
        sobol = qmc.Sobol(self.dim, scramble=True, seed=rng).random(o["n_candidates"])
        top = self._unembed(post.x[np.argsort(-post.y, kind="stable")[:5]])
        # Two local scales: 2% of the box refines an incumbent, 10% hops between nearby modes.
        scales = np.where(np.arange(o["n_local"]) % 2 == 0, 0.02, 0.1)[:, None]
        local = top[np.arange(o["n_local"]) % top.shape[0]] + scales * rng.standard_normal(
            (o["n_local"], self.dim)
        )
        cand = self._into_box(np.vstack([sobol, local]))
        mu, var = post.predict(self._embed(cand))
        value = self._acq(mu, np.sqrt(np.maximum(var, 1e-18)), incumbent)[0]
        order = np.argsort(-value, kind="stable")
        best_u, best_value = cand[order[0]], float(value[order[0]])

        def negative(u: np.ndarray) -> tuple[float, np.ndarray]:
            m, v, dm, dv = post.predict_with_grad(self._embed(u))
            s = math.sqrt(max(v, 1e-18))
            val, dval_dm, dval_ds = self._acq(np.array([m]), np.array([s]), incumbent)
            ds = dv / (2.0 * s) if v > 1e-18 else np.zeros_like(dv)
            return -float(val[0]), -self._embed_gradient(u, dval_dm[0] * dm + dval_ds[0] * ds)

        box = [(0.0, 1.0)] * self.dim
        for i in order[: o["n_polish"]]:
            res = minimize(
                negative,
                cand[i],
                jac=True,
                method="L-BFGS-B",
                bounds=box,
                options={"maxiter": o["polish_maxiter"]},
            )
            if np.isfinite(res.fun) and -res.fun > best_value:
                best_u, best_value = self._into_box(res.x), -float(res.fun)
        return best_u

    def _ask(self, n: int) -> np.ndarray:
        with single_blas_thread():
            return self._ask_points(n)

    def _ask_points(self, n: int) -> np.ndarray:
        out = np.empty((n, self.dim))
        post = incumbent = None
        for i in range(n):
            seen = self.n_told + self._pending.shape[0]
            if self.theta is None or seen < self.options["n_init"]:
                u = self._rng.random(self.dim)
            else:
                if post is None:
                    post, incumbent = self.posterior()
                u = self._maximise_acquisition(post, incumbent)
                z = self._embed(u[None, :])
                post = post.append(z, post.predict(z)[0])
            x = np.clip(self._low + u * self._width, self.bounds[:, 0], self.bounds[:, 1])
            self._pending = np.vstack([self._pending, x])
            out[i] = u
        return out

    def clear_pending(self) -> None:
        """Forget asked-but-untold points (e.g. after a worker died)."""
        self._pending = np.empty((0, self.dim))


_CLASSES = {"random": RandomSearch, "ga": GeneticAlgorithm}


def make_optimizer(method: str, bounds: np.ndarray, seed: int, circular=None,
                   **options: Any) -> Optimizer:
    """Build an optimiser by name.

    Args:
        method: one of :data:`METHODS`: ``"bo-lcb"``, ``"bo-ei"``, ``"ga"``, ``"random"``.
        bounds: ``(dim, 2)`` box of ``[low, high]`` rows.
        seed: seed of the optimiser's random generator.
        circular: ``(dim,)`` which coordinates are angles (see :class:`Optimizer`), or None.
        **options: method options (see the class ``defaults``).

    Returns:
        A fresh optimiser.
    """
    if method == "bo-lcb":
        return BayesianOptimizer(bounds, seed, circular, acquisition="lcb", **options)
    if method == "bo-ei":
        return BayesianOptimizer(bounds, seed, circular, acquisition="ei", **options)
    if method in _CLASSES:
        return _CLASSES[method](bounds, seed, circular, **options)
    raise QsatnetError(f"unknown optimiser {method!r}; choose one of {', '.join(METHODS)}")
