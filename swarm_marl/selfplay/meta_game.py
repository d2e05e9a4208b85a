"""The meta-game of a generation: pools, the solved restricted game, training targets, ratings.

The meta-game is the restricted game between the *learned* pools; the scripted anchors
are mixed into a commander best response's opponents afterwards
(`solvers.mixture_with_anchors`). Generation 0 has no learned adversary, so its value is
undefined and only `value_vs_anchors` (the commander mixture against uniform anchors) is
reported.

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
from swarm_marl.selfplay.paths import ROLES, other_role, policy_name, pool_member
from swarm_marl.selfplay.payoff import PayoffTable
from swarm_marl.selfplay.ratings import fit_bipartite
from swarm_marl.selfplay.solvers import mixture_with_anchors, solve, win_probabilities

Meta = dict[str, Any]
"""One generation's `meta/gNNN.json`."""


def pool_generations(config: SelfPlayConfig, generation: int) -> dict[str, list[int]]:
    """Generations that put a policy into each role's pool, up to `generation`."""
    pools: dict[str, list[int]] = {"commander": [], "adversary": []}
    for g in range(generation + 1):
        roles = config.roles(g)
        if g == 0:
            roles = ["commander"]  # trained or loaded
        for role in roles:
            pools[role].append(g)
    return pools


def pool_names(config: SelfPlayConfig, generation: int) -> dict[str, list[str]]:
    """The payoff names of each role's pool after `generation`."""
    return {
        role: [policy_name(role, g) for g in gens]
        for role, gens in pool_generations(config, generation).items()
    }


def training_mixture(
    role: str, meta: Meta | None, anchors: list[str], anchor_weight: float
) -> dict[str, float]:
    """Pool-folder weights (`gNNN.pt` or `scripted:<name>`) a `role` best response meets:
    the other role's meta-strategy, with the anchors' share when the adversaries are met."""
    opponents = other_role(role)
    learned = meta[f"{opponents}_mixture"] if meta is not None else {}
    names = list(learned)
    weights = np.array([learned[n] for n in names], dtype=np.float64)
    met_anchors = anchors if opponents == "adversary" else []
    mixed = mixture_with_anchors(weights, anchor_weight, len(met_anchors))
    members = [pool_member(n) for n in names] + met_anchors
    return {m: float(w) for m, w in zip(members, mixed, strict=True) if w > 0.0}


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


def solve_meta_game(
    config: SelfPlayConfig, table: PayoffTable, generation: int, anchors: list[str]
) -> Meta:
    """`meta/gNNN.json` of `generation`: the restricted payoff between the pools, both
    meta-strategies by `config.meta_solver`, the game value, ratings and the next
    generation's training mixtures."""
    names = pool_names(config, generation)
    commanders, adversaries = names["commander"], names["adversary"]
    vs_anchors = table.matrix(commanders, anchors)
    if adversaries:
        payoff = table.matrix(commanders, adversaries)
        solution = solve(
            config.meta_solver,
            payoff,
            pfsp_weighting=config.pfsp_weighting,
            win_scale=config.win_scale,
            win_reference=config.win_reference,
        )
        p, q, value = solution.commander, solution.adversary, float(solution.value)
    else:  # generation 0: no learned adversary yet
        payoff = np.zeros((len(commanders), 0))
        p, q, value = np.full(len(commanders), 1.0 / len(commanders)), np.zeros(0), None
    meta: Meta = {
        "generation": generation,
        "meta_solver": config.meta_solver,
        "commanders": commanders,
        "adversaries": adversaries,
        "anchors": anchors,
        "payoff": payoff.tolist(),
        "payoff_vs_anchors": vs_anchors.tolist(),
        "commander_mixture": dict(zip(commanders, p.tolist(), strict=True)),
        "adversary_mixture": dict(zip(adversaries, q.tolist(), strict=True)),
        "value": value,
        "value_vs_anchors": float(p @ vs_anchors.mean(axis=1)) if anchors else None,
        "ratings": ratings_from_table(
            table,
            commanders,
            [*adversaries, *anchors],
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
    "pool_generations",
    "pool_names",
    "ratings_from_table",
    "solve_meta_game",
    "training_mixture",
]
