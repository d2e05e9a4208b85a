"""Meta-solvers: pure functions from a payoff matrix to opponent mixtures.

The payoff matrix ``M`` has shape ``(n_commanders, n_adversaries)``: rows are commander
policies, columns adversary policies, entries the mean commander return (zero-sum: the
adversary's return is ``-M``). Rows and columns are in generation order, newest last;
scripted anchors are kept out of ``M`` and mixed in afterwards with
:func:`mixture_with_anchors`.

Every solver gives one mixture per role: ``commander`` is a distribution over the
commander pool (what an adversary best response trains against) and ``adversary`` a
distribution over the adversary pool (what a commander best response trains against).

Two tables by name, as in OpenSpiel's psro_v2: :data:`META_SOLVERS` (the config's
``meta_solver``: payoff matrix -> both mixtures) and :data:`TRAINING_TARGETS` (the
config's ``schedule``: generation -> the roles that train a best response).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Literal, NamedTuple

import numpy as np
from scipy.optimize import linprog, nnls

from swarm_marl.core.sides import SIDES

PFSPWeighting = Literal["squared", "variance"]
Learner = Literal["commander", "adversary"]

# On payoffs rescaled to [0, 1]: the tie-breaking mixture may give up at most this much
# of the game value (HiGHS round-off), and weights below it are LP noise, set to 0.
_VALUE_TOLERANCE = 1e-9


class MetaSolution(NamedTuple):
    """Mixtures for both roles and the expected commander return under them."""

    commander: np.ndarray  # (n_commanders,) weights over the commander pool
    adversary: np.ndarray  # (n_adversaries,) weights over the adversary pool
    value: float  # commander^T M adversary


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


def nash(payoff: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Nash equilibrium of the zero-sum restricted game ``M`` by linear programming.

    Returns ``(p, q, value)``: ``p`` over rows (commanders, maximising ``p^T M q``), ``q``
    over columns (adversaries, minimising it) and ``value = p^T M q``. Works for any
    shape including 1x1. Where the equilibrium is not unique, each mixture is the unique
    optimal one closest to uniform (Euclidean), so duplicate policies share weight
    equally; output is deterministic.
    A strictly dominated strategy always gets weight 0.
    """
    matrix = _as_payoff(payoff)
    p = _maximin_mixture(matrix)
    q = _maximin_mixture(-matrix.T)  # the column player maximises -M
    return p, q, expected_value(p, matrix, q)


def expected_value(commander: np.ndarray, payoff: np.ndarray, adversary: np.ndarray) -> float:
    """``p^T M q`` over the entries both mixtures use: a NaN only matters with weight on it."""
    matrix = np.asarray(payoff, dtype=np.float64)
    weight = np.outer(commander, adversary)
    used = weight > 0.0
    return float(np.sum(weight[used] * matrix[used]))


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


def _solve_nash(payoff: np.ndarray, **_: Any) -> MetaSolution:
    """Both roles at the Nash equilibrium of the restricted game (:func:`nash`)."""
    return MetaSolution(*nash(payoff))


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
) -> MetaSolution:
    """PFSP weights from each role's newest policy, the learner (see :func:`solve`)."""
    adversary_wins = win_probabilities(
        payoff[:, -1], win_scale, learner="adversary", reference=win_reference
    )
    commander_wins = win_probabilities(
        payoff[-1, :], win_scale, learner="commander", reference=win_reference
    )
    p = pfsp(adversary_wins, pfsp_weighting)
    q = pfsp(commander_wins, pfsp_weighting)
    return MetaSolution(p, q, expected_value(p, payoff, q))


MetaSolver = Callable[..., MetaSolution]
"""``solver(payoff, *, pfsp_weighting, win_scale, win_reference) -> MetaSolution``."""

META_SOLVERS: dict[str, MetaSolver] = {
    "nash": _solve_nash,
    "uniform": _solve_uniform,
    "latest": _solve_latest,
    "pfsp": _solve_pfsp,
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
) -> MetaSolution:
    """Run the meta-solver ``name`` of :data:`META_SOLVERS` on ``payoff``: both roles' mixtures.

    - ``"nash"``: :func:`nash`.
    - ``"uniform"``, ``"latest"``: over each pool; ``payoff`` only gives the sizes (and
      the value, NaN where ``payoff`` has missing entries).
    - ``"pfsp"``: each role's newest policy is the learner. The adversary mixture weights
      adversaries by the newest commander's row, the commander mixture weights
      commanders by the newest adversary's column, via :func:`win_probabilities`
      (``win_scale``, ``win_reference``) and :func:`pfsp` (``pfsp_weighting``).
    """
    if name not in META_SOLVERS:
        raise ValueError(f"unknown meta-solver {name!r}; allowed: {list(SOLVER_NAMES)}")
    matrix = _as_payoff(payoff, allow_nan=name in _TOLERATE_MISSING)
    return META_SOLVERS[name](
        matrix, pfsp_weighting=pfsp_weighting, win_scale=win_scale, win_reference=win_reference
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
}
"""Training-target selectors by name (the self-play config's `schedule`): generation
(>= 1) -> the roles that train a best response in it, in this order."""
