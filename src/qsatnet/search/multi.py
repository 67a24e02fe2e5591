"""Multi-objective ask/tell optimisers, Pareto fronts and their indicators (SPEC section 12).

Every optimiser works the same way::

    opt = make_multi_optimizer("nsga2", bounds, seed=0, n_objectives=2)
    while opt.n_told < budget:
        x = opt.ask(opt.ask_limit())   # (n, dim)
        opt.tell(x, f(x))              # f returns (n, 2) figures, every column to maximise
    x_front, y_front, index = opt.front

The contract is the single-objective one of :mod:`qsatnet.search.optimizers`, with a matrix of
figures for a score:

- The state is a pure function of ``(seed, options, sequence of ask/tell calls)``, all of it
  data that the standard :mod:`pickle` round-trips; an unpickled copy continues exactly as the
  original would (``tests/test_multi.py`` checks it for both methods).
- ``ask(n)`` returns ``(n, dim)`` points inside the bounds. A driver that asks at most
  :meth:`~MultiObjectiveOptimizer.ask_limit` points per step and tells each step before the next
  ask gets the same points whatever its batch size.
- ``tell(x, Y)`` takes ``(m, dim)`` points and ``(m, n_objectives)`` figures, every column TO
  MAXIMISE (negate a figure to minimise it). A row with any non-finite entry (NaN, -inf) is a
  failed point: it counts as told but never enters the front, and each method keeps it out of
  its model (NSGA-II ranks it below every feasible point, ParEGO's GP sees it only as a
  kriging believer).

Methods: ``nsga2`` (:class:`NSGA2`: pymoo's NSGA-II driven by ask-and-tell) and ``parego``
(:class:`ParEGO`: Knowles's random Chebyshev scalarisation and the GP of
:class:`~qsatnet.search.optimizers.BayesianOptimizer`). Indicators: :func:`hypervolume` and
:func:`attainment_surfaces` (moocore). pymoo and moocore are imported when first needed, so this
module imports without them.

References:
    K. Deb, A. Pratap, S. Agarwal and T. Meyarivan, A fast and elitist multiobjective genetic
    algorithm: NSGA-II, IEEE Trans. Evol. Comput. 6(2), 182-197 (2002).
    J. Knowles, ParEGO: a hybrid algorithm with on-line landscape approximation for expensive
    multiobjective optimization problems, IEEE Trans. Evol. Comput. 10(1), 50-66 (2006).
    J. Blank and K. Deb, pymoo: multi-objective optimization in Python, IEEE Access 8,
    89497-89509 (2020).
    C. M. Fonseca, A. P. Guerreiro, M. Lopez-Ibanez and L. Paquete, On the computation of the
    empirical attainment function, EMO 2011, LNCS 6576, 106-120 (the EAF moocore computes).
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np
from scipy.stats import qmc

from qsatnet.errors import QsatnetError
from qsatnet.search.optimizers import BayesianOptimizer, Optimizer

MULTI_METHODS = ("nsga2", "parego")


def _library(name: str):
    """Import ``name`` (pymoo or moocore), or say how to install it."""
    try:
        return importlib.import_module(name)
    except ImportError as exc:
        raise QsatnetError(
            f"multi-objective search needs the package {name.split('.')[0]!r}; install the "
            "extra with pip install 'qsatnet[moo]'"
        ) from exc


# -- fronts and indicators ---------------------------------------------------------------------


def failed_rows(Y: np.ndarray) -> np.ndarray:
    """Rows of figures with any non-finite entry (failed evaluations).

    Args:
        Y: ``(m, k)`` figures.

    Returns:
        ``(m,)`` bool mask, True where the row failed.
    """
    return ~np.all(np.isfinite(Y), axis=1)


def nondominated(Y: np.ndarray, maximise: bool = True) -> np.ndarray:
    """Which rows are Pareto-optimal among the feasible rows; the earliest of exact ties wins.

    Args:
        Y: ``(m, k)`` figures; failed rows (:func:`failed_rows`) are never selected.
        maximise: whether every column is to be maximised (else minimised).

    Returns:
        ``(m,)`` bool mask.
    """
    Y = np.asarray(Y, dtype=float)
    ok = ~failed_rows(Y)
    out = np.zeros(Y.shape[0], dtype=bool)
    if ok.any():
        moocore = _library("moocore")
        # keep_weakly=False marks every exact duplicate of a front point but the first one.
        out[ok] = moocore.is_nondominated(Y[ok], maximise=maximise, keep_weakly=False)
    return out


def _figures(Y, name: str) -> np.ndarray:
    Y = np.array(Y, dtype=float)
    if Y.ndim != 2 or Y.shape[1] < 2:
        raise QsatnetError(f"{name} of shape {Y.shape} should be (m, k) rows of k >= 2 figures")
    return Y


def hypervolume(Y: np.ndarray, ref: np.ndarray, maximise: bool = True) -> float:
    """Hypervolume dominated by a set of points and bounded by a reference point (moocore).

    Args:
        Y: ``(m, k)`` figures (any set: dominated and failed rows add nothing).
        ref: ``(k,)`` reference point, worse than the points in every figure (below them when
            maximising); points that do not strictly beat it in every figure add nothing.
        maximise: whether every column is to be maximised.

    Returns:
        The hypervolume, in the product of the figures' units (0 for an empty set).
    """
    Y = _figures(Y, "hypervolume: Y")
    ref = np.array(ref, dtype=float).reshape(-1)
    if ref.shape != (Y.shape[1],) or not np.all(np.isfinite(ref)):
        raise QsatnetError(f"hypervolume: ref {ref.tolist()} should be {Y.shape[1]} finite values")
    Y = Y[~failed_rows(Y)]
    if Y.shape[0] == 0:
        return 0.0
    return float(_library("moocore").hypervolume(Y, ref=ref, maximise=maximise))


# Attainment levels reported, as a share of the runs: best = attained by one run at least,
# median = by half of them (rounded up), worst = by all of them.
ATTAINMENT_LEVELS = ("best", "median", "worst")


def attainment_surfaces(fronts_by_seed, maximise: bool = True) -> dict[str, np.ndarray]:
    """The best, median and worst attainment surfaces of several runs (moocore's EAF).

    The k-attainment surface bounds the region of figure space that at least k of the n runs
    reach (each run's front dominates or equals the point); best is k = 1, median
    k = ceil(n / 2), worst k = n. A run with an empty front attains nothing, so it counts
    among the n runs but adds no point.

    Args:
        fronts_by_seed: a sequence (or a mapping seed -> front) of n >= 1 arrays ``(m_i, k)``,
            one per run; failed rows are dropped, dominated ones do not matter.
        maximise: whether every column is to be maximised.

    Returns:
        ``{"best": (p, k), "median": (q, k), "worst": (r, k)}`` points of each surface, in the
        input's sense (maximised figures stay maximised).
    """
    runs = list(fronts_by_seed.values() if isinstance(fronts_by_seed, Mapping)
                else fronts_by_seed)
    if not runs:
        raise QsatnetError("attainment_surfaces: no front given; pass one front per seed")
    n_runs = len(runs)
    levels = {"best": 1, "median": -(-n_runs // 2), "worst": n_runs}
    fronts = []  # the runs with feasible points; an empty run still counts in n_runs
    for run in runs:
        run = np.array(run, dtype=float)
        if run.size:
            run = _figures(run, "attainment_surfaces: a front")
            fronts.append(run[~failed_rows(run)])
    widths = sorted({f.shape[1] for f in fronts})
    if len(widths) > 1 or (widths and widths[0] > 3):
        raise QsatnetError(f"attainment_surfaces: fronts should all have the same 2 or 3 "
                           f"figures, got {widths}")
    k = widths[0] if widths else 2
    fronts = [f for f in fronts if f.shape[0]]
    n_with_points = len(fronts)
    sign = -1.0 if maximise else 1.0  # moocore's EAF minimises
    points = np.vstack(fronts) * sign if fronts else np.empty((0, k))
    sets = np.repeat(np.arange(n_with_points), [f.shape[0] for f in fronts])
    out = {}
    for name, level in levels.items():
        if level > n_with_points:
            out[name] = np.empty((0, k))
            continue
        # moocore counts runs from the data, so a level of all n runs is a percentile of the
        # runs that have points; it maps a percentile p to level ceil(n p / 100).
        eaf = _library("moocore").eaf(points, sets, percentiles=[100.0 * level / n_with_points])
        out[name] = eaf[:, :k] * sign
    return out


# -- the shared base ---------------------------------------------------------------------------


class MultiObjectiveOptimizer:
    """Base class: bounds, seed and angle handling, the record of told points and ``front``.

    The box, seed, option and angle handling and :meth:`ask` are those of the single-objective
    :class:`~qsatnet.search.optimizers.Optimizer`, borrowed rather than inherited: a
    multi-objective optimiser takes a matrix of figures and has a front, not a ``best``, so it
    is deliberately not an ``Optimizer`` (``isinstance`` tells the two kinds apart).

    Args:
        bounds: ``(dim, 2)`` box, one ``[low, high]`` row per coordinate, low < high.
        seed: seed of the optimiser's only random generator.
        n_objectives: number of figures per point, 2 or 3.
        circular: ``(dim,)`` whether each coordinate is an angle whose box ends are one point;
            asked points wrap around it into ``[low, high)``. None: no angle.
        **options: method options; see each subclass's ``defaults``. Unknown names are an error.
    """

    method: ClassVar[str] = ""
    defaults: ClassVar[dict[str, Any]] = {}
    circular: np.ndarray | None = None

    def __init__(self, bounds: np.ndarray, seed: int, n_objectives: int, circular=None,
                 **options: Any) -> None:
        if (isinstance(n_objectives, bool) or not isinstance(n_objectives, (int, np.integer))
                or not 2 <= n_objectives <= 3):
            raise QsatnetError(
                f"n_objectives {n_objectives!r} should be 2 or 3 (NSGA-II's crowding distance "
                "and ParEGO's weight lattice are set for two or three figures)"
            )
        Optimizer.__init__(self, bounds, seed, circular, **options)
        self.n_objectives = int(n_objectives)
        self._y = np.empty((0, self.n_objectives))  # told figures, to maximise

    _into_box = Optimizer._into_box
    n_told = Optimizer.n_told

    def ask(self, n: int = 1) -> np.ndarray:
        """Propose points to evaluate next.

        Args:
            n: batch size (>= 1).

        Returns:
            ``(n, dim)`` points inside ``bounds``.
        """
        x = Optimizer.ask(self, n)
        self._asked(x)
        return x

    def ask_limit(self) -> int | None:
        """The most points :meth:`ask` hands out before it needs the figures of those asked.

        A driver that asks at most this many points per step, and tells each step before the
        next ask, gets the same points whatever its batch size. None: no limit.
        """
        return None

    def tell(self, x: np.ndarray, Y: np.ndarray) -> None:
        """Report the figures (every column to maximise) of evaluated points.

        Args:
            x: ``(m, dim)`` points, usually rows returned by :meth:`ask`.
            Y: ``(m, n_objectives)`` their figures. A row with NaN or -inf (any non-finite
                entry) marks a failed evaluation.
        """
        x = np.array(x, dtype=float, ndmin=2)
        given = np.shape(Y)
        Y = np.array(Y, dtype=float, ndmin=2)
        if x.ndim != 2 or x.shape[1] != self.dim:
            raise QsatnetError(f"tell: x of shape {x.shape} should be (m, {self.dim})")
        if Y.shape != (x.shape[0], self.n_objectives):
            raise QsatnetError(
                f"tell: Y of shape {given} should be ({x.shape[0]}, {self.n_objectives}): one "
                "row of figures per point"
            )
        if not np.all(np.isfinite(x)):
            raise QsatnetError("tell: x contains NaN or infinite coordinates")
        u = (x - self._low) / self._width
        self._u = np.vstack([self._u, u])
        self._x = np.vstack([self._x, x])
        self._y = np.vstack([self._y, Y])
        self._tell(x, u, Y)

    @property
    def front(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The non-dominated told points (maximising every figure); failed points never enter,
        and of points with exactly equal figures the earliest told stands for them all.

        Returns:
            ``(x_front, Y_front, index)``: ``(p, dim)`` points as told, ``(p, n_objectives)``
            their figures and ``(p,)`` their positions in the order told, ascending. Empty
            (p = 0) while no feasible point has been told.
        """
        index = np.flatnonzero(nondominated(self._y, maximise=True))
        return self._x[index].copy(), self._y[index].copy(), index

    # -- hooks for subclasses ---------------------------------------------------------------

    def _ask(self, n: int) -> np.ndarray:
        """``(n, dim)`` unit-cube points."""
        raise NotImplementedError

    def _asked(self, x: np.ndarray) -> None:
        """Called with the ``(n, dim)`` points :meth:`ask` returns, as returned (in the box)."""

    def _tell(self, x: np.ndarray, u: np.ndarray, Y: np.ndarray) -> None:
        """Called after the record is updated; ``x`` as told, ``u`` in the unit cube."""


def _first_match(rows: np.ndarray, row: np.ndarray, free: np.ndarray) -> int:
    """Index of the first of ``rows`` (``(p, dim)``) equal to ``row`` where ``free``; -1: none."""
    hits = np.flatnonzero(free & np.all(rows == row, axis=1))
    return int(hits[0]) if hits.size else -1


# -- NSGA-II (pymoo) ---------------------------------------------------------------------------


class NSGA2(MultiObjectiveOptimizer):
    """NSGA-II (Deb et al. 2002) from pymoo, driven by ask-and-tell on the unit cube.

    pymoo's ``NSGA2`` with its defaults for the published algorithm: random initial population,
    binary tournament by domination then crowding distance, SBX crossover (probability
    ``crossover_prob`` per pair, eta ``crossover_eta``), polynomial mutation (eta
    ``mutation_eta``; pymoo mutates 90% of the children, each variable with probability
    min(0.5, 1/dim)), duplicate elimination,
    and (mu + lambda) survival by non-dominated rank and crowding distance. pymoo minimises
    ``-Y``. Every generation is ``pop_size`` points; the default 20 gives 60 generations in the
    study's budget of 1200 evaluations (pymoo's 100 would give 12), and the front reported is
    that of every told point, not only of the last population.

    Failed points are infeasible to pymoo: a constraint ``G = 1`` (``G = 0`` for the others),
    so its constrained tournament and survival rank them below every feasible point by
    constraint violation, never by their figures (their ``F`` row is a placeholder 0 pymoo does
    not read). A large finite penalty row instead would enter the crowding distances of the
    last front it shares with real points.

    Generations: the first is bred at construction and each next one as soon as the last
    member of the current one is told, so :meth:`ask_limit` is the number of members not asked
    yet, and ``ask(n)`` beyond it raises (generation g + 1 needs every figure of generation g).
    Members may be told in any grouping and order; a told point that is not an untold member of
    the current generation (told twice, or never asked) joins the record and the front only.

    Randomness: pymoo's own generator (``numpy.random.default_rng(seed)``, pymoo 0.6.2's
    ``algorithm.random_state``) is the optimiser's only one. The whole pymoo algorithm is
    pickled with the optimiser (about 20 kB); an unpickled copy breeds the same generations
    (``tests/test_multi.py``). The pickle names pymoo's classes, so it resumes under the pymoo
    version that wrote it.

    Angles (``circular``): pymoo's SBX and polynomial mutation are the bounded variants and
    never leave [0, 1], so an angle is searched as an interval whose two ends are the same
    orbit; each bred point is then wrapped into [0, 1) (the end 1 becomes 0, so one orbit is
    never asked under two names) and written back into pymoo's population, so that the parents
    pymoo breeds from are the points evaluated. Steps across the seam are lost, not the orbits
    near it.
    """

    method = "nsga2"
    defaults: ClassVar[dict[str, Any]] = {
        "pop_size": 20,
        "crossover_prob": 0.9,
        "crossover_eta": 15.0,
        "mutation_eta": 20.0,
    }

    def __init__(self, bounds: np.ndarray, seed: int, n_objectives: int, circular=None,
                 **options: Any) -> None:
        super().__init__(bounds, seed, n_objectives, circular, **options)
        o = self.options
        if isinstance(o["pop_size"], bool) or not isinstance(o["pop_size"], (int, np.integer)) \
                or o["pop_size"] < 4:
            raise QsatnetError(f"pop_size {o['pop_size']!r} should be an integer of at least 4")
        if not 0.0 <= o["crossover_prob"] <= 1.0:
            raise QsatnetError(f"crossover_prob {o['crossover_prob']!r} should be in [0, 1]")
        for name in ("crossover_eta", "mutation_eta"):
            if not o[name] > 0:
                raise QsatnetError(f"{name} {o[name]!r} should be positive")
        nsga2 = _library("pymoo.algorithms.moo.nsga2")
        problem = _library("pymoo.core.problem").Problem(
            n_var=self.dim, n_obj=self.n_objectives, n_ieq_constr=1, xl=0.0, xu=1.0
        )
        self._algorithm = nsga2.NSGA2(
            pop_size=int(o["pop_size"]),
            crossover=_library("pymoo.operators.crossover.sbx").SBX(
                eta=float(o["crossover_eta"]), prob=float(o["crossover_prob"])),
            mutation=_library("pymoo.operators.mutation.pm").PM(eta=float(o["mutation_eta"])),
        )
        self._algorithm.setup(
            problem, seed=self.seed,
            termination=_library("pymoo.core.termination").NoTermination(),
        )
        self._rng = self._algorithm.random_state
        self.generation = -1
        self._breed()

    def _breed(self) -> None:
        """Ask pymoo for the next generation and reset its bookkeeping."""
        pop = self._algorithm.ask()
        if pop is None or len(pop) == 0:
            # pymoo gives up when 100 rounds of mating bred only duplicates of the population.
            raise QsatnetError(
                f"NSGA-II could not breed generation {self.generation + 1}: every child "
                "duplicated the population; start again with another seed or a larger pop_size"
            )
        u = self._into_box(pop.get("X"))
        pop.set("X", u)
        size = u.shape[0]
        self.generation += 1
        self._pop = pop
        self._members_u = u
        self._members_x = np.full((size, self.dim), np.nan)  # as asked; NaN: not asked yet
        self._members_f = np.zeros((size, self.n_objectives))  # pymoo's F, minimised
        self._members_g = np.zeros((size, 1))  # pymoo's constraint: 1 failed, 0 feasible
        self._members_told = np.zeros(size, dtype=bool)
        self._next = 0

    def ask_limit(self) -> int:
        # 0 while the whole generation is out and some figures are missing: ask then raises.
        return self._members_u.shape[0] - self._next

    def _ask(self, n: int) -> np.ndarray:
        left = self.ask_limit()
        if n > left:
            waiting = int((~self._members_told).sum())
            raise QsatnetError(
                f"ask({n}): NSGA-II has {left} point(s) of generation {self.generation} left, "
                f"and breeds the next one from all its figures ({waiting} not told yet); ask "
                "at most ask_limit() points, then tell them"
            )
        self._next += n
        return self._members_u[self._next - n : self._next]

    def _asked(self, x: np.ndarray) -> None:
        self._members_x[self._next - x.shape[0] : self._next] = x

    def _tell(self, x: np.ndarray, u: np.ndarray, Y: np.ndarray) -> None:
        failed = failed_rows(Y)
        for row, y, bad in zip(x, Y, failed):
            i = _first_match(self._members_x, row, ~self._members_told)
            if i < 0:
                continue
            self._members_told[i] = True
            self._members_g[i] = 1.0 if bad else 0.0
            self._members_f[i] = 0.0 if bad else -y
        if self._members_told.all():
            self._pop.set("F", self._members_f, "G", self._members_g)
            self._algorithm.tell(infills=self._pop)
            self._breed()


# -- ParEGO ------------------------------------------------------------------------------------


def simplex_lattice(n_objectives: int, divisions: int) -> np.ndarray:
    """Every weight vector ``s / divisions`` with non-negative integers ``s`` summing to
    ``divisions``: the scalarising vectors of Knowles 2006.

    Returns:
        ``(C(divisions + k - 1, k - 1), k)`` weights, rows summing to 1, in lexicographic order
        of ``s`` (11 rows for k = 2 and 10 divisions, 15 for k = 3 and 4).
    """
    grid = np.stack(np.meshgrid(*[np.arange(divisions + 1)] * (n_objectives - 1),
                                indexing="ij"), axis=-1).reshape(-1, n_objectives - 1)
    grid = grid[grid.sum(axis=1) <= divisions]
    s = np.column_stack([grid, divisions - grid.sum(axis=1)])
    return s / divisions


def chebyshev(f: np.ndarray, weights: np.ndarray, rho: float) -> np.ndarray:
    """Augmented Chebyshev scalarisation f_lambda = max_j(lambda_j f_j) + rho sum_j lambda_j f_j
    (Knowles 2006), to minimise.

    Args:
        f: ``(m, k)`` normalised figures to minimise.
        weights: ``(k,)`` lambda, summing to 1.
        rho: weight of the linear term, which makes weakly dominated points score worse.

    Returns:
        ``(m,)`` scalarised values.
    """
    weighted = f * weights
    return weighted.max(axis=1) + rho * weighted.sum(axis=1)


class ParEGO(MultiObjectiveOptimizer):
    """ParEGO (Knowles 2006): one random Chebyshev scalarisation per step, then EGO on it.

    Initial design: ``initial`` points of a Latin hypercube drawn from the optimiser's
    generator (Knowles: 11 dim - 1). The default ``min(11 dim - 1, 20)`` keeps Knowles's
    design for dim <= 1 and caps it where his 11 dim - 1 would take most of a budget of ~100
    evaluations (65 points at dim 6, 98 at the study's dim 9). Measured on ZDT1 and ZDT2 at
    dim 6 and 80 evaluations (4 seeds, hypervolume gap to the true front, median): 20 initial
    points 0.055 and 0.152, 30 points 0.051 and 0.186, Knowles's 65 points 0.132 and 0.263.
    While the design lasts, :meth:`ask_limit` is the rest of it.

    Each later point (one per step, :meth:`ask_limit` 1):

    1. minimisation figures ``f = -Y`` of the feasible told points, each column normalised to
       [0, 1] by its range over them;
    2. ``lambda`` uniform from :func:`simplex_lattice` with ``divisions`` (10 for two figures,
       4 for three: 11 and 15 vectors);
    3. ``f_lambda`` by :func:`chebyshev` with ``rho`` = 0.05;
    4. a fresh :class:`~qsatnet.search.optimizers.BayesianOptimizer` (EI, Matern-5/2 ARD GP,
       chord embedding of angles, its hyperparameter fit with restarts, seeded from this
       optimiser's generator) is told the feasible points with scores ``-f_lambda``, and the
       failed points and the points asked but not told yet with score NaN, which it keeps out
       of its fit and enters at its posterior mean (kriging believer); its EI maximiser is
       the point asked. Its hyperparameters are fitted afresh at every step, as Knowles does.
       Options of that optimiser go in ``gp`` (a dict).

    As in Knowles's code, once there are more than ``max_model_points`` feasible points
    (default 11 dim + 24) the GP sees only that many: the better half by ``f_lambda`` and the
    rest drawn without replacement from the others, which bounds the cost of a step (failed
    and pending points all stay in).

    Failed points, measured: the believer leaves the posterior mean at a failed point as it
    was and only shrinks the variance, so where that mean beats the incumbent, EI stays
    positive there and the point can be asked again. On ZDT1 (dim 6) with x_1 < 0.2 failing,
    10-13 of 40 model steps asked failed points (in one run 3 within 1e-6 of an earlier one);
    scoring failed points at the worst f_lambda instead cut that to 0-4 but gave no better
    fronts (hypervolume gaps 0.057-0.107 against 0.066-0.073, 4 seeds at 60 evaluations).
    So the model keeps the plain believer (``infeasible_target="mean"``: its pending points come
    as NaN too, and capping them would change batches), where a single-objective BO-EI caps
    the stand-in at the incumbent by default.

    ``ask(n)`` is n consecutive ``ask(1)`` calls (each with its own lambda, the earlier ones
    pending), so a batch is the same points as single asks without tells between them. The
    state is the told record, the design, the pending points and the generator: the pickle
    stays small, and the model is rebuilt at every step.
    """

    method = "parego"
    defaults: ClassVar[dict[str, Any]] = {
        "initial": None,
        "divisions": None,
        "rho": 0.05,
        "max_model_points": None,
        "gp": None,
    }

    def __init__(self, bounds: np.ndarray, seed: int, n_objectives: int, circular=None,
                 **options: Any) -> None:
        super().__init__(bounds, seed, n_objectives, circular, **options)
        o = self.options
        initial = min(11 * self.dim - 1, 20) if o["initial"] is None else o["initial"]
        divisions = ({2: 10, 3: 4}[self.n_objectives] if o["divisions"] is None
                     else o["divisions"])
        model = 11 * self.dim + 24 if o["max_model_points"] is None else o["max_model_points"]
        for name, value, least in (("initial", initial, 2), ("divisions", divisions, 1),
                                   ("max_model_points", model, 4)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) \
                    or value < least:
                raise QsatnetError(f"{name} {value!r} should be an integer of at least {least}")
        if not 0.0 <= o["rho"] < 1.0:
            raise QsatnetError(f"rho {o['rho']!r} should be in [0, 1); Knowles uses 0.05")
        gp = {} if o["gp"] is None else dict(o["gp"])
        taken = sorted(set(gp) & {"n_init", "penalty"})
        if taken:
            raise QsatnetError(f"gp option(s) {taken} are ParEGO's own: use 'initial', and NaN "
                               "figures for failed points")
        self.n_initial = int(initial)
        self.divisions = int(divisions)
        self.max_model_points = int(model)
        self._gp = gp
        self._model(0)  # fails now, not mid-run, on a bad gp option
        self.weights = simplex_lattice(self.n_objectives, self.divisions)
        self._design = qmc.LatinHypercube(self.dim, seed=self._rng).random(self.n_initial)
        self._n_design_asked = 0
        self._pending = np.empty((0, self.dim))  # asked, not told; as returned by ask
        self.last_weights: np.ndarray | None = None

    def _model(self, seed: int) -> BayesianOptimizer:
        unit = np.column_stack([np.zeros(self.dim), np.ones(self.dim)])
        # Failed and pending points both come as NaN here, so the plain believer, uncapped.
        return BayesianOptimizer(unit, seed, self.circular, acquisition="ei", n_init=2,
                                 **{"infeasible_target": "mean", **self._gp})

    def ask_limit(self) -> int:
        return max(1, self.n_initial - self._n_design_asked)

    def ask(self, n: int = 1) -> np.ndarray:
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise QsatnetError(f"ask(n={n!r}): n should be a positive integer")
        return np.vstack([super(ParEGO, self).ask(1) for _ in range(int(n))])

    def _asked(self, x: np.ndarray) -> None:
        self._pending = np.vstack([self._pending, x])

    def _tell(self, x: np.ndarray, u: np.ndarray, Y: np.ndarray) -> None:
        free = np.ones(self._pending.shape[0], dtype=bool)
        for row in x:
            i = _first_match(self._pending, row, free)
            if i >= 0:
                free[i] = False
        self._pending = self._pending[free]

    def clear_pending(self) -> None:
        """Forget asked-but-untold points (e.g. after a worker died)."""
        self._pending = np.empty((0, self.dim))

    def _ask(self, n: int) -> np.ndarray:
        if self._n_design_asked < self.n_initial:
            self._n_design_asked += 1
            return self._design[self._n_design_asked - 1][None, :]
        return self._next_point()[None, :]

    def scalarised(self, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``f_lambda`` of the feasible told points (steps 1 and 3).

        Args:
            weights: ``(n_objectives,)`` lambda.

        Returns:
            ``(index, values)``: ``(p,)`` positions of the feasible points in the order told
            and ``(p,)`` their scalarised values, to minimise.
        """
        index = np.flatnonzero(~failed_rows(self._y))
        f = -self._y[index]
        low = f.min(axis=0) if index.size else 0.0
        span = (f.max(axis=0) - low) if index.size else 1.0
        span = np.where(span > 0, span, 1.0)
        return index, chebyshev((f - low) / span, weights, self.options["rho"])

    def _next_point(self) -> np.ndarray:
        rng = self._rng
        self.last_weights = self.weights[rng.integers(self.weights.shape[0])]
        index, values = self.scalarised(self.last_weights)
        if index.size > self.max_model_points:
            order = np.argsort(values, kind="stable")
            half = self.max_model_points // 2
            rest = rng.choice(order[half:], self.max_model_points - half, replace=False)
            keep = np.sort(np.concatenate([order[:half], rest]))
            index, values = index[keep], values[keep]
        bo = self._model(int(rng.integers(2**63)))
        # Failed and pending points score NaN: the model's fit ignores them and its posterior
        # takes them at its mean (a kriging believer), which shrinks its variance there.
        unknown = np.vstack([self._u[failed_rows(self._y)],
                             (self._pending - self._low) / self._width])
        bo.tell(np.vstack([self._u[index], unknown]),
                np.concatenate([-values, np.full(unknown.shape[0], np.nan)]))
        return bo.ask(1)[0]


# -- factory -----------------------------------------------------------------------------------

_CLASSES = {"nsga2": NSGA2, "parego": ParEGO}


def make_multi_optimizer(method: str, bounds: np.ndarray, seed: int, n_objectives: int,
                         circular=None, **options: Any) -> MultiObjectiveOptimizer:
    """Build a multi-objective optimiser by name.

    Args:
        method: one of :data:`MULTI_METHODS`: ``"nsga2"``, ``"parego"``.
        bounds: ``(dim, 2)`` box of ``[low, high]`` rows.
        seed: seed of the optimiser's random generator.
        n_objectives: figures per point, 2 or 3.
        circular: ``(dim,)`` which coordinates are angles, or None.
        **options: method options (see the class ``defaults``).

    Returns:
        A fresh optimiser.
    """
    if method not in _CLASSES:
        raise QsatnetError(
            f"unknown multi-objective optimiser {method!r}; choose one of "
            f"{', '.join(MULTI_METHODS)}"
        )
    return _CLASSES[method](bounds, seed, n_objectives, circular, **options)
