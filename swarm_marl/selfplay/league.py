"""A league (`schedule: league`), after AlphaStar (Vinyals et al. 2019) and RLlib's league
example: three agents per side instead of one best response.

Every generation >= 1 trains, for each side, independently and for `br_budget_frames`:

* `main`: the side's main agent. It continues its own previous run every generation
  (never reset) and meets `league_self_play` of the other side's current main agent and
  the rest by PFSP over the other side's whole strategy set (snapshots and anchors).
* `main_exploiter`: a best response to the other side's current main agent only, from
  scratch every generation (AlphaStar resets main exploiters; it finds the main agent's
  weaknesses, not the league's).
* `league_exploiter`: PFSP over the other side's whole strategy set, continuing its own
  previous run (it finds what no one in the league answers).

PFSP *(as in AlphaStar)*: opponent `k` gets weight `f(x_k)`, where `x_k` is the
learner's win probability against it, read from the previous generation's payoff table
(`solvers.win_probabilities`, `win_scale`, `win_reference`) for the learner's own latest
snapshot, and `f` is `pfsp_weighting` (`squared`: `(1 - x)^2`, the opponents it loses
to). Without a previous snapshot of the learner every opponent weighs the same.
A commander agent also meets `anchor_weight` spread over the anchors, as in PSRO.

Snapshot rule *(choice)*: each agent enters its side's pool after every generation, i.e.
after each `br_budget_frames` of its training (AlphaStar adds a snapshot after a fixed
number of steps; its alternative rule for main exploiters, a win rate above 70% against
the main agent, is not used). Generation 0 is PSRO's: the initial commander, which the
main commander then continues. The payoff table, meta-game, ratings and exploitability
are the same as PSRO's: the meta-solver's mixture over the league's snapshots is what
the exploitability check answers.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from swarm_marl.core.sides import SIDES
from swarm_marl.selfplay.paths import is_anchor, other_role, pool_member
from swarm_marl.selfplay.solvers import pfsp, win_probabilities

LEAGUE_AGENTS = ("main", "main_exploiter", "league_exploiter")
"""The league agents of each side, in training (and pool) order."""
CONTINUES = {"main": True, "main_exploiter": False, "league_exploiter": True}
"""Whether an agent continues its own previous run (True) or restarts every generation."""

Meta = dict[str, Any]


def league_agents(generation: int) -> list[tuple[str, str]]:
    """`(role, agent)` pairs a league trains in `generation` (>= 1)."""
    return [(role, agent) for role in SIDES for agent in LEAGUE_AGENTS]


def latest_snapshot(names: list[str], agent: str) -> str | None:
    """The newest payoff name of `agent`'s snapshots among `names` (e.g. `.../g002-main`)."""
    suffix = "-" + agent.replace("_", "-")
    found = [name for name in names if name.endswith(suffix)]
    return found[-1] if found else None


def current_main(role: str, meta: Meta) -> str | None:
    """`role`'s current main agent in the strategy sets of `meta`: its newest main
    snapshot, or for the commander before one exists the generation-0 commander."""
    names = meta["commanders"] if role == "commander" else meta["adversaries"]
    main = latest_snapshot(names, "main")
    if main is None and role == "commander" and names:
        return names[0]
    return main


def pfsp_weights(
    role: str, learner: str | None, opponents: list[str], meta: Meta, config: Any
) -> np.ndarray:
    """PFSP weights of `opponents` for `learner` (a payoff name of `role`, or None)."""
    if learner is None or not opponents:
        return np.full(len(opponents), 1.0 / max(len(opponents), 1))
    payoff = np.asarray(meta["payoff"], dtype=np.float64)
    rows, cols = meta["commanders"], meta["adversaries"]
    if role == "commander":
        returns = payoff[rows.index(learner), [cols.index(o) for o in opponents]]
    else:
        returns = payoff[[rows.index(o) for o in opponents], cols.index(learner)]
    if not np.all(np.isfinite(returns)):
        return np.full(len(opponents), 1.0 / len(opponents))
    rates = win_probabilities(
        returns, config.win_scale, learner=role, reference=config.win_reference
    )
    return pfsp(rates, config.pfsp_weighting)


def league_mixture(
    role: str, agent: str, meta: Meta, anchors: list[str], config: Any
) -> dict[str, float]:
    """Pool-folder weights (`gNNN-main.pt`, `scripted:<name>`) a league `agent` of `role`
    meets in the generation after `meta`'s (see the module docstring)."""
    opponents_role = other_role(role)
    opponents = list(meta["commanders"] if opponents_role == "commander" else meta["adversaries"])
    names = meta["commanders"] if role == "commander" else meta["adversaries"]
    main = current_main(opponents_role, meta)
    weights = dict.fromkeys(opponents, 0.0)
    if agent == "main_exploiter" and main is not None:
        weights[main] = 1.0
    else:
        learner = latest_snapshot(names, agent)
        if learner is None and agent == "main" and role == "commander" and names:
            learner = names[0]  # the main commander continues the generation-0 one
        share = config.league_self_play if agent == "main" and main is not None else 0.0
        priorities = pfsp_weights(role, learner, opponents, meta, config)
        for name, w in zip(opponents, priorities, strict=True):
            weights[name] += (1.0 - share) * float(w)
        if share:
            weights[main] += share
    if opponents_role == "adversary" and anchors:
        weights = {
            name: (1.0 - config.anchor_weight) * w
            + (config.anchor_weight / len(anchors) if name in anchors else 0.0)
            for name, w in weights.items()
        }
    total = sum(weights.values())
    return {
        (name if is_anchor(name) else pool_member(name)): w / total
        for name, w in weights.items()
        if w > 0.0
    }


__all__ = [
    "CONTINUES",
    "LEAGUE_AGENTS",
    "current_main",
    "latest_snapshot",
    "league_agents",
    "league_mixture",
    "pfsp_weights",
]
