"""The meta-game of a generation: strategy sets, the solved game, training targets, ratings.

Strategy sets are what the players face: the commander's are its pool's snapshots, the
adversary's are the scripted anchors (`scripted:<name>`) *and* its pool's snapshots. The
anchors come first, as the oldest strategies, so `latest` and `pfsp` (which read the
newest strategy as the last one) still mean the newest snapshot.
The meta-solver sees the whole `commanders x adversaries` table, so the adversary mixture
may put weight on an anchor, and the game value counts them. `value_without_anchors` is
the value of the game between the learned pools alone (None before a learned adversary
exists; without anchors, generation 0 has no value at all).

A commander best response trains against the adversary mixture with `anchor_weight`
more spread uniformly over the anchors, an adversary
best response against the commander mixture; `next_training_mixtures` records both
exactly as the pool driver plays them.

Ratings *(choice)*: one Bradley–Terry fit (`ratings.fit_bipartite`) over every payoff
entry, anchors included, where the commander's win rate in an entry is the logistic of
its mean return, `solvers.win_probabilities(mean_return, win_scale, reference=win_reference)`,
counted over the entry's episodes. Returns are what the payoff table keeps, so ratings
need no extra per-episode outcome data.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from swarm_marl.selfplay.config import SelfPlayConfig
from swarm_marl.selfplay.paths import ROLES, is_anchor, other_role, policy_name, pool_member
from swarm_marl.selfplay.payoff import PayoffTable
from swarm_marl.selfplay.ratings import fit_bipartite
from swarm_marl.selfplay.solvers import MetaSolution, solve, win_probabilities

Meta = dict[str, Any]
"""One generation's `meta/gNNN.json`."""


def pool_names(config: SelfPlayConfig, generation: int) -> dict[str, list[str]]:
    """The payoff names of each role's pool after `generation`, oldest first."""
    pools: dict[str, list[str]] = {"commander": [], "adversary": []}
    for g in range(generation + 1):
        agents = config.agents(g) if g > 0 else [("commander", "")]  # trained or loaded
        for role, agent in agents:
            pools[role].append(policy_name(role, g, agent))
    return pools


def strategy_sets(
    config: SelfPlayConfig, generation: int, anchors: list[str]
) -> dict[str, list[str]]:
    """Each role's strategies after `generation`: the pool, for the adversary after the anchors."""
    names = pool_names(config, generation)
    return {"commander": names["commander"], "adversary": [*anchors, *names["adversary"]]}


def member_name(name: str) -> str:
    """The pool-driver member of a payoff name (an anchor is its own spec)."""
    return name if is_anchor(name) else pool_member(name)


def training_mixture(
    role: str, meta: Meta | None, anchors: list[str], anchor_weight: float
) -> dict[str, float]:
    """Pool-folder weights (`gNNN.pt` or `scripted:<name>`) a `role` best response meets:
    the other role's meta-strategy; a commander's also `anchor_weight` over the anchors."""
    opponents = other_role(role)
    mixture = meta[f"{opponents}_mixture"] if meta is not None else {}
    learned = {n: w for n, w in mixture.items() if not is_anchor(n)}
    names = list(mixture)
    weights = np.array([mixture[n] for n in names], dtype=np.float64)
    if opponents == "adversary" and anchors:
        extra = [a for a in anchors if a not in mixture]
        names += extra
        weights = np.concatenate([weights, np.zeros(len(extra))])
        if not learned and weights.sum() == 0.0:
            weights = np.ones(len(names))  # no meta-game yet: the anchors alike
        floor = np.array([1.0 if is_anchor(n) else 0.0 for n in names])
        weights = (1.0 - anchor_weight) * weights / weights.sum()
        weights += anchor_weight * floor / floor.sum()
    elif weights.size:
        weights = weights / weights.sum()
    return {member_name(n): float(w) for n, w in zip(names, weights, strict=True) if w > 0.0}


def ratings_from_table(
    table: PayoffTable,
    commanders: list[str],
    adversaries: list[str],
    *,
    win_scale: float,
    win_reference: float = 0.0,
) -> dict[str, dict[str, float]]:
    """Bradley–Terry ratings of both sides from commander win rates (see module docstring)."""
    returns = table.matrix(commanders, adversaries, "mean_return")
    counts = np.nan_to_num(table.matrix(commanders, adversaries, "episodes"), nan=0.0)
    rates = np.where(
        counts > 0,
        win_probabilities(np.nan_to_num(returns), win_scale, reference=win_reference),
        np.nan,
    )
    commander_ratings, adversary_ratings = fit_bipartite(rates, counts)
    return {
        "commander": dict(zip(commanders, commander_ratings.tolist(), strict=True)),
        "adversary": dict(zip(adversaries, adversary_ratings.tolist(), strict=True)),
    }


def _solve(config: SelfPlayConfig, payoff: np.ndarray) -> MetaSolution:
    return solve(
        config.meta_solver,
        payoff,
        pfsp_weighting=config.pfsp_weighting,
        win_scale=config.win_scale,
        win_reference=config.win_reference,
        alpharank_alpha=config.alpharank_alpha,
        alpharank_population=config.alpharank_population,
        prd_iterations=config.prd_iterations,
        prd_dt=config.prd_dt,
        prd_gamma=config.prd_gamma,
        prd_average_last=config.prd_average_last,
        tie_tolerance=config.tie_tolerance,
    )


def solve_meta_game(
    config: SelfPlayConfig, table: PayoffTable, generation: int, anchors: list[str]
) -> Meta:
    """`meta/gNNN.json` of `generation`: the payoff between the strategy sets (anchors
    included) with its 95% intervals, both meta-strategies by `config.meta_solver`, the
    game value with and without the anchors, ratings and the next training mixtures."""
    sets = strategy_sets(config, generation, anchors)
    commanders, adversaries = sets["commander"], sets["adversary"]
    learned = [name for name in adversaries if not is_anchor(name)]
    payoff = table.matrix(commanders, adversaries)
    value: float | None = None
    without_anchors: float | None = None
    if adversaries:
        solution = _solve(config, payoff)
        p, q, value = solution.commander, solution.adversary, float(solution.value)
    else:  # no anchors and no learned adversary yet: nothing to play against
        p, q = np.full(len(commanders), 1.0 / len(commanders)), np.zeros(0)
    if learned and anchors:
        without_anchors = float(_solve(config, table.matrix(commanders, learned)).value)
    elif learned:
        without_anchors = value
    anchor_columns = [adversaries.index(a) for a in anchors]
    meta: Meta = {
        "generation": generation,
        "meta_solver": config.meta_solver,
        "commanders": commanders,
        "adversaries": adversaries,
        "anchors": anchors,
        "payoff": payoff.tolist(),
        "payoff_ci_low": table.matrix(commanders, adversaries, "ci_low").tolist(),
        "payoff_ci_high": table.matrix(commanders, adversaries, "ci_high").tolist(),
        "payoff_episodes": table.matrix(commanders, adversaries, "episodes").tolist(),
        "commander_mixture": dict(zip(commanders, p.tolist(), strict=True)),
        "adversary_mixture": dict(zip(adversaries, q.tolist(), strict=True)),
        "value": value,
        "value_without_anchors": without_anchors,
        "value_vs_anchors": (
            float(p @ payoff[:, anchor_columns].mean(axis=1)) if anchors else None
        ),
        "ratings": ratings_from_table(
            table,
            commanders,
            adversaries,
            win_scale=config.win_scale,
            win_reference=config.win_reference,
        ),
    }
    meta["next_training_mixtures"] = {
        role: training_mixture(role, meta, anchors, config.anchor_weight) for role in ROLES
    }
    return meta


__all__ = [
    "Meta",
    "member_name",
    "pool_names",
    "ratings_from_table",
    "solve_meta_game",
    "strategy_sets",
    "training_mixture",
]
