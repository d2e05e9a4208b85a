"""Meta-solvers: pure functions from a payoff matrix to opponent mixtures.

The payoff matrix ``M`` has shape ``(n_commanders, n_adversaries)``: rows are commander
policies, columns adversary strategies, entries the mean commander return (zero-sum: the
adversary's return is ``-M``). Rows and columns are in generation order, newest last. A
solver sees only the matrix: scripted anchors that the caller puts into ``M`` are columns
like any other adversary; :func:`mixture_with_anchors` is there for callers that mix them
in afterwards instead.

Every solver gives one mixture per role: ``commander`` is a distribution over the
commander pool (what an adversary best response trains against) and ``adversary`` a
distribution over the adversary strategies (what a commander best response trains against).

Solvers by name (:data:`META_SOLVERS`): ``nash`` (:func:`nash`), ``uniform``, ``latest``,
``pfsp`` (:func:`pfsp`), ``alpharank`` (:func:`alpharank`), ``prd`` (:func:`prd`) and
``rectified`` (:func:`rectified`); :func:`solve` runs one with its options.

Ties *(choice)*: payoff entries closer than a tolerance are the same payoff, so tied
strategies share weight in every solver instead of one of them taking it all on a
difference of round-off size. The tolerance is ``tie_tolerance`` in return units, by
default ``1e-6 * max(1, max|M|)``. Each player compares its own strategies against a fixed
opponent strategy: the commander the entries of one column, the adversary those of one
row. So before a solver runs, each column's entries (for the commander's side) and each
row's entries (for the adversary's side) are grouped by single linkage (sorted, a gap of
at most the tolerance joins two neighbours) and a group of different values is replaced by
its mean (:func:`tie_snapped`). Entries that differ by more than the tolerance, and exact
ties, are left as they are, so games without near-ties are solved exactly as given; the
value reported is always that of the original ``M``.

Two tables by name, as in OpenSpiel's psro_v2: :data:`META_SOLVERS` (the config's
``meta_solver``: payoff matrix -> both mixtures) and :data:`TRAINING_TARGETS` (the
config's ``schedule``: generation -> the roles that train a best response).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any, Literal, NamedTuple

import numpy as np
from scipy.optimize import linprog, nnls
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from swarm_marl.core.sides import SIDES

PFSPWeighting = Literal["squared", "variance"]
Learner = Literal["commander", "adversary"]

# On payoffs rescaled to [0, 1]: the tie-breaking mixture may give up at most this much
# of the game value (HiGHS round-off), and weights below it are LP noise, set to 0.
_VALUE_TOLERANCE = 1e-9

TIE_TOLERANCE_FACTOR = 1e-6
"""Default tie tolerance: ``TIE_TOLERANCE_FACTOR * max(1, max|M|)`` in return units."""

ALPHARANK_POPULATION = 50
"""α-Rank's default population size ``m`` (OpenSpiel's ``alpharank.compute`` and sweeps)."""

PRD_ITERATIONS = 100_000
PRD_DT = 1e-3
PRD_GAMMA = 1e-6
"""Projected replicator dynamics defaults, OpenSpiel's ``projected_replicator_dynamics``:
``prd_iterations=1e5``, ``prd_dt=1e-3``, ``prd_gamma=1e-6``, averaging the whole trajectory."""


class MetaSolution(NamedTuple):
    """Mixtures for both roles and the expected commander return under them."""

    commander: np.ndarray  # (n_commanders,) weights over the commander pool
    adversary: np.ndarray  # (n_adversaries,) weights over the adversary pool
    value: float  # commander^T M adversary


class AlphaRankResult(NamedTuple):
    """α-Rank's stationary distribution, its marginals and the ranking intensity used."""

    commander: np.ndarray  # (n_commanders,) marginal of `profiles` over the commanders
    adversary: np.ndarray  # (n_adversaries,) marginal over the adversaries
    profiles: np.ndarray  # (n_commanders, n_adversaries) mass of each pure profile
    alpha: float  # the ranking intensity α the distribution is for


def _as_payoff(payoff: np.ndarray, *, allow_nan: bool = False) -> np.ndarray:
    matrix = np.asarray(payoff, dtype=np.float64)
    if matrix.ndim != 2 or matrix.shape[0] < 1 or matrix.shape[1] < 1:
        raise ValueError(
            f"payoff must be a non-empty 2-D matrix (commanders, adversaries), "
            f"got shape {matrix.shape}"
        )
    if not allow_nan and not np.all(np.isfinite(matrix)):
        missing = np.argwhere(~np.isfinite(matrix))
        raise ValueError(
            f"payoff has {len(missing)} non-finite entries (first at row, col "
            f"{tuple(int(i) for i in missing[0])}); evaluate the missing pairs first"
        )
    return matrix


def _clean_mixture(weights: np.ndarray) -> np.ndarray:
    """Clip LP round-off (tiny negatives) and renormalise to sum exactly 1."""
    weights = np.clip(np.asarray(weights, dtype=np.float64), 0.0, None)
    weights[weights < _VALUE_TOLERANCE] = 0.0
    return weights / weights.sum()


# ---------------------------------------------------------------- ties
def tie_tolerance_for(payoff: np.ndarray, tie_tolerance: float | None = None) -> float:
    """The tie tolerance in return units: ``tie_tolerance``, or by default
    ``1e-6 * max(1, max|M|)`` over the finite entries of ``payoff``."""
    if tie_tolerance is not None:
        tolerance = float(tie_tolerance)
        if not np.isfinite(tolerance) or tolerance < 0.0:
            raise ValueError(f"tie_tolerance must be a finite number >= 0, got {tie_tolerance!r}")
        return tolerance
    finite = np.abs(np.asarray(payoff, dtype=np.float64))
    finite = finite[np.isfinite(finite)]
    largest = float(finite.max()) if finite.size else 0.0
    return TIE_TOLERANCE_FACTOR * max(1.0, largest)


def _snap_vector(values: np.ndarray, tolerance: float) -> np.ndarray:
    """``values`` with each single-linkage group (gaps <= tolerance) of different values
    replaced by its mean."""
    order = np.argsort(values, kind="stable")
    ordered = values[order]
    group = np.concatenate([[0], np.cumsum(np.diff(ordered) > tolerance)])
    if group[-1] == len(values) - 1:  # every group is a single entry
        return values
    snapped = ordered.copy()
    for g in np.unique(group):
        members = group == g
        if ordered[members][0] != ordered[members][-1]:  # a group of different values
            snapped[members] = ordered[members].mean()
    out = np.empty_like(values)
    out[order] = snapped
    return out


def tie_snapped(payoff: np.ndarray, tolerance: float, *, within: Literal["column", "row"]):
    """``payoff`` with near-tied entries made equal, as one player compares them.

    ``within="column"``: the commander's view, each column's entries (commanders against
    one adversary) grouped; ``within="row"``: the adversary's view, each row's entries.
    A group is formed by single linkage on the sorted entries (a gap of at most
    ``tolerance`` joins two neighbours) and replaced by its mean when its values differ.
    Groups stay more than ``tolerance`` apart, exact ties and lone entries are unchanged.
    """
    matrix = np.asarray(payoff, dtype=np.float64)
    if tolerance <= 0.0:
        return matrix
    lines = matrix.T if within == "column" else matrix
    snapped = np.stack([_snap_vector(line, tolerance) for line in lines])
    return snapped.T if within == "column" else snapped


def _views(matrix: np.ndarray, tie_tolerance: float | None) -> tuple[np.ndarray, np.ndarray]:
    """The commander's and the adversary's tie-snapped views of ``matrix`` (both as
    commander returns, shape of ``matrix``)."""
    tolerance = tie_tolerance_for(matrix, tie_tolerance)
    return (
        tie_snapped(matrix, tolerance, within="column"),
        tie_snapped(matrix, tolerance, within="row"),
    )


# ---------------------------------------------------------------- Nash
def _maximin_mixture(payoff: np.ndarray) -> np.ndarray:
    """Row player's maximin mixture of ``payoff`` (row maximises), closest to uniform.

    Stage 1 (LP) finds the game value ``v = max_p min_j (p^T M)_j``. Many games have a
    set of optimal mixtures (duplicate policies, weakly dominated ones, constant games);
    stage 2 picks the unique one nearest to uniform in Euclidean distance, so duplicate
    policies share weight equally instead of depending on the simplex pivot order.
    """
    n_rows, n_cols = payoff.shape
    if n_rows == 1:
        return np.ones(1)
    span = float(np.ptp(payoff))
    if span == 0.0:  # constant game: every mixture is optimal
        return np.full(n_rows, 1.0 / n_rows)
    # Same equilibria on [0, 1]-scaled payoffs, and HiGHS's absolute tolerances then mean
    # the same thing whatever the return scale.
    payoff = (payoff - payoff.min()) / span

    # Stage 1 over x = [p (n_rows), v]: maximise v s.t. v - (M^T p)_j <= 0, sum p = 1.
    cost = np.zeros(n_rows + 1)
    cost[-1] = -1.0
    a_ub = np.hstack([-payoff.T, np.ones((n_cols, 1))])
    a_eq = np.hstack([np.ones((1, n_rows)), np.zeros((1, 1))])
    bounds = [(0.0, 1.0)] * n_rows + [(None, None)]
    stage1 = linprog(
        cost, A_ub=a_ub, b_ub=np.zeros(n_cols), A_eq=a_eq, b_eq=[1.0], bounds=bounds, method="highs"
    )
    if stage1.status != 0:
        raise RuntimeError(f"Nash LP failed: {stage1.message}")
    fallback = _clean_mixture(stage1.x[:n_rows])
    value = float(np.min(fallback @ payoff))  # what the cleaned mixture guarantees

    weights = _closest_to_uniform(payoff, value)
    if weights is None:
        return fallback
    weights = _clean_mixture(weights)
    if np.min(weights @ payoff) < value - _VALUE_TOLERANCE:
        return fallback  # the tie-break lost value to round-off: keep the stage-1 vertex
    return weights


def _closest_to_uniform(payoff: np.ndarray, value: float) -> np.ndarray | None:
    """Projection of uniform onto ``{p >= 0, sum p = 1, M^T p >= value}``, or None.

    Least-distance programming by one non-negative least squares solve (Lawson & Hanson,
    *Solving Least Squares Problems*, ch. 23): ``min |x|`` s.t. ``G x >= h`` has
    ``x = -r[:n] / r[n]`` with ``r = E w - f``, ``E = [G^T; h^T]``, ``f = e_{n+1}`` and
    ``w = argmin_{w >= 0} |E w - f|``. Here ``x = p - uniform``. Exact active-set, finite.
    """
    n_rows = payoff.shape[0]
    centre = np.full(n_rows, 1.0 / n_rows)
    ones = np.ones((1, n_rows))
    constraints = np.vstack([payoff.T, np.eye(n_rows), ones, -ones])  # G
    bounds = np.concatenate([value - payoff.T @ centre, -centre, [0.0, 0.0]])  # h
    system = np.vstack([constraints.T, bounds[None, :]])  # E, (n + 1, m)
    target = np.zeros(n_rows + 1)
    target[-1] = 1.0
    try:
        multipliers, _ = nnls(system, target, maxiter=50 * system.shape[1])
    except RuntimeError:  # iteration limit: keep the LP vertex
        return None
    residual = system @ multipliers - target
    if abs(residual[-1]) < 1e-12:  # "infeasible": only round-off can cause it here
        return None
    return centre - residual[:n_rows] / residual[-1]


def nash(
    payoff: np.ndarray, *, tie_tolerance: float | None = None
) -> tuple[np.ndarray, np.ndarray, float]:
    """Nash equilibrium of the zero-sum restricted game ``M`` by linear programming.

    Returns ``(p, q, value)``: ``p`` over rows (commanders, maximising ``p^T M q``), ``q``
    over columns (adversaries, minimising it) and ``value = p^T M q``. Works for any
    shape including 1x1. Where the equilibrium is not unique, each mixture is the unique
    optimal one closest to uniform (Euclidean), so duplicate policies share weight
    equally; output is deterministic.

    Ties (module docstring): ``p`` is solved on the commander's tie-snapped view of ``M``
    and ``q`` on the adversary's, so near-duplicate policies and entries within
    ``tie_tolerance`` of each other count as equal (``nash([[3.129e-7], [3.278e-7]])``
    gives ``p = [0.5, 0.5]``). Against ``M`` itself the mixtures give up at most the
    largest snap (below the tolerance for a pair of near-tied entries) of the value.
    A strictly dominated strategy (by more than the tolerance) always gets weight 0.
    *(choice)* A slack of the tolerance on the value in the closest-to-uniform stage
    would also split such ties, but it moves every mixture by about the tolerance and
    puts weight of that order on dominated strategies; snapping changes only the games
    that have near-ties.
    """
    matrix = _as_payoff(payoff)
    commander_view, adversary_view = _views(matrix, tie_tolerance)
    p = _maximin_mixture(commander_view)
    q = _maximin_mixture(-adversary_view.T)  # the column player maximises -M
    return p, q, expected_value(p, matrix, q)


def expected_value(commander: np.ndarray, payoff: np.ndarray, adversary: np.ndarray) -> float:
    """``p^T M q`` over the entries both mixtures use: a NaN only matters with weight on it."""
    matrix = np.asarray(payoff, dtype=np.float64)
    weight = np.outer(commander, adversary)
    used = weight > 0.0
    return float(np.sum(weight[used] * matrix[used]))


# ---------------------------------------------------------------- uniform, latest, PFSP
def uniform(n: int) -> np.ndarray:
    """Equal weight on each of ``n`` policies (fictitious play over the pool)."""
    _check_count(n)
    return np.full(n, 1.0 / n)


def latest(n: int) -> np.ndarray:
    """All weight on the newest of ``n`` policies (naive self-play)."""
    _check_count(n)
    weights = np.zeros(n)
    weights[-1] = 1.0
    return weights


def _check_count(n: int) -> None:
    if int(n) != n or n < 1:
        raise ValueError(f"need at least one policy, got n={n!r}")


_PFSP_WEIGHTINGS: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "squared": lambda x: (1.0 - x) ** 2,
    "variance": lambda x: x * (1.0 - x),
}


def pfsp(win_rates: np.ndarray, weighting: PFSPWeighting = "squared") -> np.ndarray:
    """Prioritised fictitious self-play weights over opponents (AlphaStar, Vinyals 2019).

    ``win_rates[k] = x_k`` is the learner's probability of beating opponent ``k``. Weight
    ``w_k = f(x_k) / sum_j f(x_j)`` with

    - ``"squared"``: ``f(x) = (1 - x)^2``, focus on the opponents the learner loses to;
    - ``"variance"``: ``f(x) = x (1 - x)``, focus on opponents of the learner's level.

    If every ``f(x_k)`` is 0 (e.g. the learner beats everyone under ``"squared"``) the
    weights fall back to uniform.
    """
    x = np.asarray(win_rates, dtype=np.float64)
    if x.ndim != 1 or x.size < 1:
        raise ValueError(f"win_rates must be a non-empty 1-D array, got shape {x.shape}")
    if not np.all(np.isfinite(x)) or np.any(x < 0.0) or np.any(x > 1.0):
        raise ValueError(f"win_rates must lie in [0, 1], got {x.tolist()}")
    if weighting not in _PFSP_WEIGHTINGS:
        raise ValueError(
            f"unknown PFSP weighting {weighting!r}; allowed: {sorted(_PFSP_WEIGHTINGS)}"
        )
    weights = _PFSP_WEIGHTINGS[weighting](x)
    total = weights.sum()
    if total <= 0.0:
        return uniform(x.size)
    return weights / total


def win_probabilities(
    returns: np.ndarray,
    scale: float,
    *,
    learner: Learner = "commander",
    reference: float = 0.0,
) -> np.ndarray:
    """Learner's win probability from commander returns: ``sigmoid(±(R - reference) / scale)``.

    ``returns`` holds mean commander returns (any shape, e.g. one row or column of ``M``).
    For ``learner="commander"`` the result is ``1 / (1 + exp(-(R - reference) / scale))``;
    for ``learner="adversary"`` the sign flips (zero-sum). A return equal to
    ``reference`` is an even match (0.5); ``scale`` is the return gap that makes odds
    ``e : 1``. A logistic of a fixed scale is used rather than min-max normalisation so
    that an opponent's priority does not change when other opponents join the pool.
    """
    if not np.isfinite(scale) or scale <= 0.0:
        raise ValueError(f"scale must be a positive finite return gap, got {scale!r}")
    if learner not in SIDES:
        raise ValueError(f"unknown learner {learner!r}; allowed: ['adversary', 'commander']")
    margin = (np.asarray(returns, dtype=np.float64) - reference) / scale
    if learner == "adversary":
        margin = -margin
    # 0.5 * (1 + tanh(z / 2)) is the logistic without overflow for large |z|.
    return 0.5 * (1.0 + np.tanh(0.5 * margin))


def mixture_with_anchors(mixture: np.ndarray, anchor_weight: float, n_anchors: int) -> np.ndarray:
    """Append ``n_anchors`` scripted anchors sharing ``anchor_weight`` to a pool mixture.

    Returns ``[(1 - anchor_weight) * mixture, anchor_weight / n_anchors, ...]`` of length
    ``len(mixture) + n_anchors`` (pool first, anchors last, as in the payoff heatmap).
    With no anchors all weight stays on the pool; with an empty pool all weight goes to
    the anchors (generation 0).
    """
    pool = np.asarray(mixture, dtype=np.float64).reshape(-1)
    if not 0.0 <= anchor_weight <= 1.0:
        raise ValueError(f"anchor_weight must lie in [0, 1], got {anchor_weight!r}")
    if int(n_anchors) != n_anchors or n_anchors < 0:
        raise ValueError(f"n_anchors must be a non-negative integer, got {n_anchors!r}")
    if pool.size and (np.any(pool < 0.0) or not np.isclose(pool.sum(), 1.0)):
        raise ValueError(f"mixture must be a probability vector, got {pool.tolist()}")
    if pool.size == 0 and n_anchors == 0:
        raise ValueError("nothing to mix: the pool is empty and there are no anchors")
    if n_anchors == 0:
        return pool / pool.sum()
    if pool.size == 0:
        return uniform(int(n_anchors))
    anchors = np.full(int(n_anchors), anchor_weight / n_anchors)
    return np.concatenate([(1.0 - anchor_weight) * pool, anchors])


# ---------------------------------------------------------------- compiled loops
@functools.cache
def _compiled(function: Callable[..., Any]) -> Callable[..., Any]:
    """``function`` (plain loops over arrays) compiled by numba, which is imported on first
    use; the machine code is cached on disk, so a new process only loads it (numba
    compiles each function once, in a few seconds, after the source changes)."""
    from numba import njit  # numba loads only when a compiled solver is first used

    return njit(cache=True)(function)


# ---------------------------------------------------------------- α-Rank
def _fixation(u: np.ndarray, m: int) -> np.ndarray:
    """Fixation probability ``(1 - e^-u) / (1 - e^-mu)`` of a mutant with fitness
    advantage ``u = α (f_mutant - f_resident)`` in a population of ``m``; ``1/m`` at
    ``u = 0``. Written with ``expm1`` so that neither sign of ``u`` overflows."""
    out = np.full(u.shape, 1.0 / m)
    up, down = u > 0.0, u < 0.0
    out[up] = np.expm1(-u[up]) / np.expm1(-m * u[up])
    gap = -u[down]  # (e^g - 1) / (e^mg - 1) = e^-(m-1)g (1 - e^-g) / (1 - e^-mg)
    out[down] = np.exp(-(m - 1) * gap) * np.expm1(-gap) / np.expm1(-m * gap)
    return out


def _alpharank_rates(
    commander_view: np.ndarray, adversary_view: np.ndarray, alpha: float, m: int
) -> np.ndarray:
    """Transition probabilities between pure profiles ``(i, j)`` (id ``i * n_a + j``).

    One population changes its monomorphic strategy at a time: the commanders from
    ``i`` to ``k`` with fitness ``M[k, j]`` against ``M[i, j]``, the adversaries from
    ``j`` to ``l`` with ``-M[i, l]`` against ``-M[i, j]``; each move has probability
    ``eta * rho`` with ``eta = 1 / (n_c - 1 + n_a - 1)`` (Omidshafiei et al. 2019, eq. 9).
    The self-transition is left out (0): the stationary solve does not need it.
    """
    n_c, n_a = commander_view.shape
    eta = 1.0 / (n_c - 1 + n_a - 1)
    # commander[i, k, j]: fitness gain of commander k over i against adversary j.
    commander = _fixation(alpha * (commander_view[None, :, :] - commander_view[:, None, :]), m)
    # adversary[i, j, l]: fitness gain of adversary l over j against commander i.
    adversary = _fixation(alpha * (adversary_view[:, :, None] - adversary_view[:, None, :]), m)
    rates = np.zeros((n_c, n_a, n_c, n_a))
    i, k, j = np.meshgrid(np.arange(n_c), np.arange(n_c), np.arange(n_a), indexing="ij")
    rates[i, j, k, j] = eta * commander
    i, j, mutant = np.meshgrid(np.arange(n_c), np.arange(n_a), np.arange(n_a), indexing="ij")
    rates[i, j, i, mutant] = eta * adversary
    rates = rates.reshape(n_c * n_a, n_c * n_a)
    np.fill_diagonal(rates, 0.0)
    rates[rates < np.finfo(np.float64).tiny] = 0.0  # no subnormals: they carry no digits
    return rates


def _stationary(rates: np.ndarray) -> np.ndarray | None:
    """Unique stationary distribution of the chain with off-diagonal ``rates``, or None.

    None when the chain (as floating point holds it) has more than one closed class, i.e.
    transitions between them underflowed: the distribution is then not determined. The
    states outside the one closed class are transient (mass 0); on the class the
    Grassmann–Taksar–Heyman elimination (GTH, 1985) uses no subtractions, so even
    transition probabilities many orders of magnitude apart keep their relative accuracy.
    """
    n = rates.shape[0]
    if n == 1:
        return np.ones(1)
    graph = csr_matrix(rates > 0.0)
    _, labels = connected_components(graph, directed=True, connection="strong")
    rows, cols = graph.nonzero()
    leaving = labels[rows] != labels[cols]
    closed = np.setdiff1d(np.unique(labels), labels[rows[leaving]])
    if closed.size != 1:
        return None
    states = np.flatnonzero(labels == closed[0])
    mass = _compiled(_gth)(rates[np.ix_(states, states)])
    if mass.size == 0:
        return None  # underflow inside the elimination: not determined either
    pi = np.zeros(n)
    pi[states] = mass
    return pi


def _gth(block: np.ndarray) -> np.ndarray:
    """Stationary distribution of the irreducible chain with off-diagonal transition
    probabilities ``block`` (overwritten) by GTH elimination, or an empty array if a
    censored state has no way out left (underflow). Plain loops, for numba.

    State ``k = n-1, ..., 1`` is censored out in turn: with ``s`` its total probability
    of moving to a lower state, ``a_ik <- a_ik / s`` and ``a_ij <- a_ij + a_ik a_kj``
    for ``i, j < k``; then ``pi_0 = 1``, ``pi_k = sum_{i<k} pi_i a_ik`` and normalise.
    Only sums and products of non-negative numbers: no cancellation.
    """
    n = block.shape[0]
    for k in range(n - 1, 0, -1):
        out = 0.0
        for j in range(k):
            out += block[k, j]
        if out <= 0.0:
            return np.zeros(0)
        for i in range(k):
            block[i, k] /= out
        for i in range(k):
            factor = block[i, k]
            if factor != 0.0:
                for j in range(k):
                    block[i, j] += factor * block[k, j]
    mass = np.zeros(n)
    mass[0] = 1.0
    for k in range(1, n):
        value = 0.0
        for i in range(k):
            value += mass[i] * block[i, k]
        mass[k] = value
    return mass / mass.sum()


_SWEEP_START = 1e-4  # OpenSpiel's sweep_pi_vs_alpha start, here per unit of payoff span
_SWEEP_RTOL, _SWEEP_ATOL = 1e-5, 1e-8  # its np.allclose test of "pi stopped changing"
_SWEEP_STEPS = 200


def _alpharank_sweep(
    commander_view: np.ndarray, adversary_view: np.ndarray, m: int, span: float
) -> tuple[np.ndarray, float]:
    """OpenSpiel's ``sweep_pi_vs_alpha`` rule on a well-determined chain.

    α starts at ``1e-4 / span`` (OpenSpiel starts at 1e-4 whatever the payoff scale; per
    unit of span the sweep means the same for any return scale) and doubles until the
    profile distribution stops changing (``np.allclose``, rtol 1e-5, atol 1e-8): that α
    is returned. If a doubling makes the chain undetermined (:func:`_stationary` is None)
    before that, the multiplier shrinks to ``(multiplier + 1) / 2`` and the step is
    retried from the last good α; if the last two distributions already agreed, the last
    good α is returned. After 200 steps the last good α is returned.
    """
    alpha = _SWEEP_START / span
    multiplier = 2.0
    history: list[tuple[float, np.ndarray]] = []
    for _ in range(_SWEEP_STEPS):
        pi = _stationary(_alpharank_rates(commander_view, adversary_view, alpha, m))
        if pi is not None:
            if history and np.allclose(pi, history[-1][1], _SWEEP_RTOL, _SWEEP_ATOL):
                return pi, alpha
            history.append((alpha, pi))
            alpha *= multiplier
        elif not history:
            alpha /= 2.0
        elif len(history) >= 2 and np.allclose(
            history[-1][1], history[-2][1], _SWEEP_RTOL, _SWEEP_ATOL
        ):
            break
        else:
            multiplier = (multiplier + 1.0) / 2.0
            alpha = history[-1][0] * multiplier
    if not history:
        raise RuntimeError("α-Rank: no ranking intensity gives a determined chain")
    alpha, pi = history[-1]
    return pi, alpha


def alpharank(
    payoff: np.ndarray,
    *,
    alpha: float | Literal["auto"] = "auto",
    population_size: int = ALPHARANK_POPULATION,
    tie_tolerance: float | None = None,
) -> AlphaRankResult:
    """α-Rank of the two-population game: commanders get ``M``, adversaries ``-M``.

    Omidshafiei et al. 2019, *α-Rank: Multi-Agent Evaluation by Evolution*, multi-
    population model: a Markov chain over the ``n_c * n_a`` pure strategy profiles, in
    which one population at a time switches its monomorphic strategy to a mutant, which
    fixates in the population of ``population_size`` (``m``) with probability
    ``rho = (1 - e^-u) / (1 - e^-mu)``, ``u = α (f_mutant - f_resident)`` (``1/m`` when
    ``u = 0``); each mutant is chosen with ``eta = 1 / (n_c - 1 + n_a - 1)``. The
    stationary distribution ``pi`` over profiles ranks them; each role's mixture is the
    marginal of ``pi`` over its strategies. Same model and defaults as OpenSpiel's
    ``open_spiel.python.egt.alpharank.compute`` (``m = 50``) on ``[M, -M]``.

    ``alpha``: a positive ranking intensity, or ``"auto"`` (default): OpenSpiel's
    ``sweep_pi_vs_alpha`` rule (:func:`_alpharank_sweep`). α doubles from ``1e-4 / ptp(M)``
    and the first α at which ``pi`` stops changing (``np.allclose`` with the previous
    one, rtol 1e-5, atol 1e-8) is kept; if the chain becomes undetermined before that,
    the steps shrink and the largest α with a determined chain is kept. A chain is
    *undetermined* when transition probabilities between its recurrent parts underflow
    to 0 (more than one closed class): ``pi`` then depends on numbers that floating
    point cannot hold. For a fixed ``alpha`` with an undetermined chain, α is halved
    until it is determined; :attr:`AlphaRankResult.alpha` says which α was used. (In
    zero-sum games the chain keeps one closed class in practice, so this is a guard.)
    OpenSpiel's psro_v2 uses the infinite-α variant instead (``sweep_pi_vs_epsilon``);
    a large ``alpha`` approaches it.

    Ties: fitnesses are compared on each population's tie-snapped view of ``M``, so a
    near-tie is a neutral move (``rho = 1/m``) and tied strategies share mass.

    Cost: ``(n_c n_a)^2`` memory and up to ``(n_c n_a)^3 / 3`` operations per α
    (GTH elimination), times the sweep's steps for ``"auto"``.
    """
    matrix = _as_payoff(payoff)
    if isinstance(population_size, bool) or int(population_size) != population_size:
        raise ValueError(f"population_size must be an integer >= 2, got {population_size!r}")
    m = int(population_size)
    if m < 2:
        raise ValueError(f"population_size must be an integer >= 2, got {population_size!r}")
    if alpha != "auto" and (
        isinstance(alpha, str | bool) or not np.isfinite(alpha) or alpha <= 0.0
    ):
        raise ValueError(f"alpha must be a positive finite number or 'auto', got {alpha!r}")
    commander_view, adversary_view = _views(matrix, tie_tolerance)
    n_c, n_a = matrix.shape
    if n_c * n_a == 1:
        used = 1.0 if alpha == "auto" else float(alpha)
        return AlphaRankResult(np.ones(1), np.ones(1), np.ones((1, 1)), used)
    if alpha == "auto":
        span = max(float(np.ptp(commander_view)), float(np.ptp(adversary_view)))
        pi, used = _alpharank_sweep(commander_view, adversary_view, m, span if span > 0 else 1.0)
    else:
        used = float(alpha)
        for _ in range(_SWEEP_STEPS):
            pi = _stationary(_alpharank_rates(commander_view, adversary_view, used, m))
            if pi is not None:
                break
            used /= 2.0
        else:  # pragma: no cover - α -> 0 always gives an irreducible chain
            raise RuntimeError("α-Rank: no ranking intensity gives a determined chain")
    profiles = np.clip(pi, 0.0, None).reshape(n_c, n_a)
    profiles /= profiles.sum()
    return AlphaRankResult(profiles.sum(axis=1), profiles.sum(axis=0), profiles, used)


# ---------------------------------------------------------------- projected replicator dynamics
def _prd_average(
    game: np.ndarray, n_c: int, iterations: int, dt: float, gamma: float, window: int
) -> np.ndarray:
    """Average of the projected replicator trajectory from uniform, for numba.

    ``x = [p, q]`` (commanders first, ``n_c`` of them); ``game`` is the block matrix whose
    block ``[:n_c, n_c:]`` holds the commander's payoffs and ``[n_c:, :n_c]`` the
    adversary's (the diagonal blocks are not read). A step moves both players at once,
    ``x <- P(x + dt * x * (u - x.u))`` with ``u`` the payoffs against the other's current
    mixture and ``P`` the Euclidean projection onto ``{x >= gamma, sum x = 1}`` (Wang &
    Carreira-Perpiñán 2013, as OpenSpiel's ``_simplex_projection``): add the one scalar
    found on the sorted entries, clip at gamma. Returns the mean of the last ``window``
    points of the trajectory (all of them for ``window = 0``), the start included.
    Plain loops only, which numba compiles in a few seconds.
    """
    n = game.shape[0]
    keep = window if window > 0 else 1
    ring = np.zeros((keep, n))
    average = np.zeros(n)
    x = np.empty(n)
    for i in range(n):
        x[i] = 1.0 / n_c if i < n_c else 1.0 / (n - n_c)
    moved = np.empty(n)
    ordered = np.empty(n)
    for step in range(iterations + 1):
        if step > 0:
            mean_p, mean_q = 0.0, 0.0
            for i in range(n):
                low = n_c if i < n_c else 0
                high = n if i < n_c else n_c
                value = 0.0
                for j in range(low, high):
                    value += game[i, j] * x[j]
                moved[i] = value
                if i < n_c:
                    mean_p += value * x[i]
                else:
                    mean_q += value * x[i]
            for i in range(n):
                mean = mean_p if i < n_c else mean_q
                moved[i] = x[i] + dt * (x[i] * (moved[i] - mean))
            for player in range(2):
                start = 0 if player == 0 else n_c
                size = n_c if player == 0 else n - n_c
                for i in range(size):  # insertion sort, descending
                    value = moved[start + i]
                    k = i
                    while k > 0 and ordered[k - 1] < value:
                        ordered[k] = ordered[k - 1]
                        k -= 1
                    ordered[k] = value
                total, shift = 0.0, 0.0
                for j in range(size):  # the last j still above gamma after its shift sets it
                    total += ordered[j]
                    candidate = (1.0 - total - (size - 1 - j) * gamma) / (j + 1)
                    if ordered[j] + candidate <= gamma:
                        break
                    shift = candidate
                for i in range(size):
                    value = moved[start + i] + shift
                    moved[start + i] = value if value > gamma else gamma
            for i in range(n):
                x[i] = moved[i]
        if window > 0:
            slot = step % keep
            for i in range(n):
                ring[slot, i] = x[i]
        else:
            for i in range(n):
                average[i] += x[i]
    count = iterations + 1
    if window > 0:
        count = min(iterations + 1, keep)
        for i in range(n):
            average[i] = 0.0
        for k in range(count):
            for i in range(n):
                average[i] += ring[k, i]
    for i in range(n):
        average[i] /= count
    return average


def prd(
    payoff: np.ndarray,
    *,
    iterations: int = PRD_ITERATIONS,
    dt: float = PRD_DT,
    gamma: float = PRD_GAMMA,
    average_last: int | None = None,
    tie_tolerance: float | None = None,
) -> tuple[np.ndarray, np.ndarray, float]:
    """Projected replicator dynamics (Lanctot et al. 2017, *A Unified Game-Theoretic
    Approach to Multiagent Reinforcement Learning*), OpenSpiel's
    ``projected_replicator_dynamics`` on ``[M, -M]``.

    Both mixtures start uniform; each of ``iterations`` steps moves both at once,
    ``x <- P_gamma(x + dt * x * (u - x.u))`` with ``u`` the strategies' expected payoffs
    against the other mixture and ``P_gamma`` the Euclidean projection onto the simplex
    with every weight ``>= gamma`` (exploration). Returns ``(p, q, value)``, ``p`` and
    ``q`` the average of the trajectory, the uniform start included; ``average_last``
    averages only its last that many points (OpenSpiel's
    ``average_over_last_n_strategies``). Defaults as OpenSpiel's: ``1e5`` steps,
    ``dt = 1e-3``, ``gamma = 1e-6``, whole trajectory. The loop runs compiled by numba
    (about 0.05 s for a 10x10 matrix at the defaults, plus a few seconds to compile
    once per source version; the code is cached on disk).
    Every point of the trajectory has each weight ``>= gamma``, and the average keeps
    the early trajectory: a dominated strategy has about ``1 / (gap * iterations * dt)``
    of weight at the defaults (``gamma`` itself with a short ``average_last``). In
    zero-sum games the averages approach a Nash equilibrium as ``iterations * dt`` grows
    (exploitability ~ ``1 / (iterations * dt)``), while a large ``dt`` leaves a bias.

    Ties: each role's payoffs are its tie-snapped view of ``M``, so near-duplicate
    strategies follow the same trajectory and end with the same weight.
    """
    matrix = _as_payoff(payoff)
    if isinstance(iterations, bool) or int(iterations) != iterations or iterations < 0:
        raise ValueError(f"prd iterations must be an integer >= 0, got {iterations!r}")
    if not np.isfinite(dt) or dt <= 0.0:
        raise ValueError(f"prd dt must be a positive finite step, got {dt!r}")
    if not np.isfinite(gamma) or gamma < 0.0 or gamma * max(matrix.shape) >= 1.0:
        raise ValueError(f"prd gamma must lie in [0, 1 / n_strategies), got {gamma!r}")
    if average_last is not None and (int(average_last) != average_last or average_last < 1):
        raise ValueError(f"prd average_last must be None or an integer >= 1, got {average_last!r}")
    commander_view, adversary_view = _views(matrix, tie_tolerance)
    n_c, n_a = matrix.shape
    game = np.zeros((n_c + n_a, n_c + n_a))
    game[:n_c, n_c:] = commander_view
    game[n_c:, :n_c] = -adversary_view.T
    average = _compiled(_prd_average)(
        game, n_c, int(iterations), float(dt), float(gamma), int(average_last or 0)
    )
    p_avg, q_avg = average[:n_c], average[n_c:]
    return p_avg, q_avg, expected_value(p_avg, matrix, q_avg)


# ---------------------------------------------------------------- rectified Nash
_RECTIFIED_EPSILON = 1e-12  # OpenSpiel psro_v2: a kept mass at most this is "nothing kept"


def rectified(
    payoff: np.ndarray, *, win_reference: float = 0.0, tie_tolerance: float | None = None
) -> tuple[np.ndarray, np.ndarray, float]:
    """Rectified Nash training mixtures (Balduzzi et al. 2019, *Open-ended Learning in
    Symmetric Zero-sum Games*; OpenSpiel psro_v2's ``rectifier="rectified"``), adapted to
    one best response per role.

    Rectified Nash trains, for each strategy in a player's Nash support, a best response
    against the Nash-weighted opponents that this strategy beats or ties ("amplify
    strengths"). Our loop trains one best response per role per generation, so the
    per-strategy targets are pooled with the Nash weights *(adaptation)*: with ``(p, q)``
    from :func:`nash`, the mixture a commander best response trains against is

        ``w_j = q_j * sum_i p_i * [commander i beats or ties adversary j]``, renormalised,

    i.e. the Nash profile distribution ``p x q`` kept on the pairs where the learner's
    side wins, marginalised on the opponent; the adversary mixture is the mirror image
    (``p_i * sum_j q_j * [adversary j beats or ties commander i]``). "Beats or ties" is a
    win probability of at least 0.5 by :func:`win_probabilities` with
    ``reference=win_reference``, i.e. ``M_ij >= win_reference`` for the commander and
    ``M_ij <= win_reference`` for the adversary (any ``win_scale`` gives the same test),
    each up to the tie tolerance. Where nothing is beaten (kept mass <= 1e-12, as in
    OpenSpiel) the plain Nash mixture is used.

    Returns ``(p_rectified, q_rectified, value)`` with ``value = p_rectified^T M
    q_rectified``.
    """
    matrix = _as_payoff(payoff)
    tolerance = tie_tolerance_for(matrix, tie_tolerance)
    p, q, _ = nash(matrix, tie_tolerance=tolerance)
    commander_wins = matrix >= win_reference - tolerance
    adversary_wins = matrix <= win_reference + tolerance
    q_kept = q * (p @ commander_wins)
    p_kept = p * (adversary_wins @ q)
    p_out = p_kept / p_kept.sum() if p_kept.sum() > _RECTIFIED_EPSILON else p
    q_out = q_kept / q_kept.sum() if q_kept.sum() > _RECTIFIED_EPSILON else q
    return p_out, q_out, expected_value(p_out, matrix, q_out)


# ---------------------------------------------------------------- the solver table
def _solve_nash(
    payoff: np.ndarray, *, tie_tolerance: float | None = None, **_: Any
) -> MetaSolution:
    """Both roles at the Nash equilibrium of the restricted game (:func:`nash`)."""
    return MetaSolution(*nash(payoff, tie_tolerance=tie_tolerance))


def _solve_uniform(payoff: np.ndarray, **_: Any) -> MetaSolution:
    """Equal weight over each pool (fictitious play); ``payoff`` gives the sizes."""
    p, q = uniform(payoff.shape[0]), uniform(payoff.shape[1])
    return MetaSolution(p, q, expected_value(p, payoff, q))


def _solve_latest(payoff: np.ndarray, **_: Any) -> MetaSolution:
    """All weight on each pool's newest policy (naive self-play)."""
    p, q = latest(payoff.shape[0]), latest(payoff.shape[1])
    return MetaSolution(p, q, expected_value(p, payoff, q))


def _solve_pfsp(
    payoff: np.ndarray,
    *,
    pfsp_weighting: PFSPWeighting = "squared",
    win_scale: float = 1.0,
    win_reference: float = 0.0,
    tie_tolerance: float | None = None,
    **_: Any,
) -> MetaSolution:
    """PFSP weights from each role's newest policy, the learner (see :func:`solve`)."""
    commander_view, adversary_view = _views(payoff, tie_tolerance)
    adversary_wins = win_probabilities(
        commander_view[:, -1], win_scale, learner="adversary", reference=win_reference
    )
    commander_wins = win_probabilities(
        adversary_view[-1, :], win_scale, learner="commander", reference=win_reference
    )
    p = pfsp(adversary_wins, pfsp_weighting)
    q = pfsp(commander_wins, pfsp_weighting)
    return MetaSolution(p, q, expected_value(p, payoff, q))


def _solve_alpharank(
    payoff: np.ndarray,
    *,
    alpharank_alpha: float | Literal["auto"] = "auto",
    alpharank_population: int = ALPHARANK_POPULATION,
    tie_tolerance: float | None = None,
    **_: Any,
) -> MetaSolution:
    """Both roles at their α-Rank marginals (:func:`alpharank`)."""
    ranked = alpharank(
        payoff,
        alpha=alpharank_alpha,
        population_size=alpharank_population,
        tie_tolerance=tie_tolerance,
    )
    return MetaSolution(
        ranked.commander,
        ranked.adversary,
        expected_value(ranked.commander, payoff, ranked.adversary),
    )


def _solve_prd(
    payoff: np.ndarray,
    *,
    prd_iterations: int = PRD_ITERATIONS,
    prd_dt: float = PRD_DT,
    prd_gamma: float = PRD_GAMMA,
    prd_average_last: int | None = None,
    tie_tolerance: float | None = None,
    **_: Any,
) -> MetaSolution:
    """Both roles at the projected replicator dynamics' average (:func:`prd`)."""
    return MetaSolution(
        *prd(
            payoff,
            iterations=prd_iterations,
            dt=prd_dt,
            gamma=prd_gamma,
            average_last=prd_average_last,
            tie_tolerance=tie_tolerance,
        )
    )


def _solve_rectified(
    payoff: np.ndarray,
    *,
    win_reference: float = 0.0,
    tie_tolerance: float | None = None,
    **_: Any,
) -> MetaSolution:
    """Rectified Nash training mixtures (:func:`rectified`)."""
    return MetaSolution(
        *rectified(payoff, win_reference=win_reference, tie_tolerance=tie_tolerance)
    )


MetaSolver = Callable[..., MetaSolution]
"""``solver(payoff, **options) -> MetaSolution``; the options are :func:`solve`'s keywords,
each solver reads those it uses."""

META_SOLVERS: dict[str, MetaSolver] = {
    "nash": _solve_nash,
    "uniform": _solve_uniform,
    "latest": _solve_latest,
    "pfsp": _solve_pfsp,
    "alpharank": _solve_alpharank,
    "prd": _solve_prd,
    "rectified": _solve_rectified,
}
"""Meta-solvers by name (the self-play config's `meta_solver`)."""

SOLVER_NAMES = tuple(META_SOLVERS)

_TOLERATE_MISSING = ("uniform", "latest")
"""Solvers that only count the policies, so a payoff with missing entries is fine."""


def solve(
    name: str,
    payoff: np.ndarray,
    *,
    pfsp_weighting: PFSPWeighting = "squared",
    win_scale: float = 1.0,
    win_reference: float = 0.0,
    alpharank_alpha: float | Literal["auto"] = "auto",
    alpharank_population: int = ALPHARANK_POPULATION,
    prd_iterations: int = PRD_ITERATIONS,
    prd_dt: float = PRD_DT,
    prd_gamma: float = PRD_GAMMA,
    prd_average_last: int | None = None,
    tie_tolerance: float | None = None,
) -> MetaSolution:
    """Run the meta-solver ``name`` of :data:`META_SOLVERS` on ``payoff``: both roles' mixtures.

    - ``"nash"``: :func:`nash`.
    - ``"uniform"``, ``"latest"``: over each pool; ``payoff`` only gives the sizes (and
      the value, NaN where ``payoff`` has missing entries).
    - ``"pfsp"``: each role's newest policy is the learner. The adversary mixture weights
      adversaries by the newest commander's row, the commander mixture weights
      commanders by the newest adversary's column, via :func:`win_probabilities`
      (``win_scale``, ``win_reference``) and :func:`pfsp` (``pfsp_weighting``).
    - ``"alpharank"``: :func:`alpharank` marginals (``alpharank_alpha``,
      ``alpharank_population``).
    - ``"prd"``: :func:`prd` (``prd_iterations``, ``prd_dt``, ``prd_gamma``,
      ``prd_average_last``).
    - ``"rectified"``: :func:`rectified` (``win_reference``).

    ``tie_tolerance`` (None: ``1e-6 * max(1, max|M|)``) is the return difference below
    which entries tie, for every solver that compares payoffs (module docstring);
    ``uniform`` and ``latest`` compare none. ``value`` is ``commander^T M adversary``.
    """
    if name not in META_SOLVERS:
        raise ValueError(f"unknown meta-solver {name!r}; allowed: {list(SOLVER_NAMES)}")
    matrix = _as_payoff(payoff, allow_nan=name in _TOLERATE_MISSING)
    return META_SOLVERS[name](
        matrix,
        pfsp_weighting=pfsp_weighting,
        win_scale=win_scale,
        win_reference=win_reference,
        alpharank_alpha=alpharank_alpha,
        alpharank_population=alpharank_population,
        prd_iterations=prd_iterations,
        prd_dt=prd_dt,
        prd_gamma=prd_gamma,
        prd_average_last=prd_average_last,
        tie_tolerance=tie_tolerance,
    )


# ---------------------------------------------------------------- training-target selectors
def _alternate(generation: int) -> list[str]:
    """The adversary on odd generations, the commander on even ones."""
    return ["adversary"] if generation % 2 == 1 else ["commander"]


def _both(generation: int) -> list[str]:
    """Both roles every generation."""
    return list(SIDES)


TRAINING_TARGETS: dict[str, Callable[[int], list[str]]] = {
    "alternate": _alternate,
    "both": _both,
    "league": _both,  # both sides, three league agents each (`selfplay.league`)
}
"""Training-target selectors by name (the self-play config's `schedule`): generation
(>= 1) -> the roles that train a best response in it, in this order."""
