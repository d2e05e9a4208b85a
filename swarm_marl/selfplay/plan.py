"""The jobs a generation plans: best responses and payoff entries.

Each is a pure function of the config, the run folder's paths and the outputs recorded so
far (a warm start reads its parent's checkpoint), so a resumed run plans the same jobs and
`selfplay_state.json` can tell which of them are done.

Seeds *(choice)*: a generation's best response of role `r` trains with
`seed + 1000 * generation + ROLES.index(r)`; payoff entries all play environments
0..N-1 of `eval_seed`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from swarm_marl.config.loading import validate_config
from swarm_marl.selfplay import jobs
from swarm_marl.selfplay.config import SelfPlayConfig
from swarm_marl.selfplay.league import CONTINUES, LEAGUE_AGENTS, league_mixture
from swarm_marl.selfplay.meta_game import Meta, training_mixture
from swarm_marl.selfplay.paths import (
    PAYOFF_JOBS,
    ROLES,
    RunPaths,
    generation_tag,
    other_role,
    policy_name,
)
from swarm_marl.train.checkpoint import load_checkpoint
from swarm_marl.train.config import RunConfig, load_run_config


def best_response_run_config(
    config: SelfPlayConfig, paths: RunPaths, role: str, seed: int, total_frames: int
) -> dict[str, Any]:
    """The `RunConfig` dump of a `role` best response against the other role's pool."""
    opponent = f"pool:{paths.pool_dir(other_role(role))}"
    overrides = [
        *config.training_overrides,
        *config.role_overrides.get(role, []),
        f"total_frames={total_frames}",
        f"seed={seed}",
        f"side={role}",
        f"opponent={opponent}",
    ]
    data = load_run_config(config.curriculum, config.agent, overrides).model_dump()
    if config.scenario_overrides:
        for stage in data["curriculum"]["stages"]:
            for scenario in stage["scenarios"]:
                own = stage["overrides"].get(scenario, [])
                stage["overrides"][scenario] = [*config.scenario_overrides, *own]
    return validate_config(RunConfig, data, f"{role} best response").model_dump()


def _continued(
    paths: RunPaths, role: str, generation: int, agent: str
) -> tuple[str | None, str | None, int]:
    """`(run folder, payoff name, frames)` of the run an agent continues, or Nones and 0.

    A PSRO best response (`br_init: latest`) or a league agent that continues (`main`,
    `league_exploiter`) picks up its own newest earlier run; the main commander starts
    from the generation-0 commander."""
    candidates = [(g, agent) for g in range(generation - 1, 0, -1)]
    if agent in ("", "main"):
        candidates.append((0, ""))
    for g, kind in candidates:
        run_dir = paths.br_run_dir(role, g, kind)
        if (run_dir / "checkpoint.pt").is_file():
            frames = int(load_checkpoint(run_dir / "checkpoint.pt")["frames"])
            return str(run_dir), policy_name(role, g, kind), frames
    return None, None, 0


def best_response_job(
    config: SelfPlayConfig,
    paths: RunPaths,
    anchors: list[str],
    role: str,
    generation: int,
    previous: Meta | None,
    agent: str = "",
) -> jobs.Job:
    """`role`'s best response of `generation` against the meta-strategy of `previous`
    (None in generation 0: the anchors only); with `br_init: latest` it continues the
    role's last trained best response, its budget on top of that one's frames. A league
    `agent` meets its league mixture and continues its own run where the league says so
    (`selfplay.league`)."""
    seed = config.seed + 1000 * generation + ROLES.index(role)
    if agent:
        seed += 100 + 2 * LEAGUE_AGENTS.index(agent)
    frames = config.br_budget_frames
    if generation == 0 and config.initial_commander_frames is not None:
        frames = config.initial_commander_frames
    continues = CONTINUES[agent] if agent else config.br_init == "latest"
    init_from, parent = None, None
    if continues and generation > 0:
        init_from, parent, earlier = _continued(paths, role, generation, agent)
        frames += earlier
    if agent and previous is not None:
        mixture = league_mixture(role, agent, previous, anchors, config)
    else:
        mixture = training_mixture(role, previous, anchors, config.anchor_weight)
    suffix = f"-{agent.replace('_', '-')}" if agent else ""
    return jobs.best_response_job(
        f"{generation_tag(generation)}/br-{role}{suffix}",
        run_config=best_response_run_config(config, paths, role, seed, frames),
        run_dir=paths.br_run_dir(role, generation, agent),
        pool_folder=paths.pool_dir(other_role(role)),
        mixture=mixture,
        init_from=init_from,
        parent=parent,
        seed=seed,
    )


def payoff_job(
    config: SelfPlayConfig,
    paths: RunPaths,
    commander: str,
    adversary: str,
    folder: str = PAYOFF_JOBS,
    specs: Callable[[str], str] | None = None,
) -> jobs.Job:
    """The payoff entry of `commander` against `adversary` (payoff names; `specs` maps a
    name to its driver spec, by default the pool snapshot or the scripted strategy)."""
    specs = specs or paths.spec
    return jobs.payoff_job(
        f"payoff/{commander}|{adversary}",
        commander=commander,
        adversary=adversary,
        commander_spec=specs(commander),
        adversary_spec=specs(adversary),
        scenario=config.scenario,
        overrides=config.scenario_overrides,
        episodes=config.payoff_episodes,
        seed=config.eval_seed,
        output=paths.entry_path(commander, adversary, folder),
    )


__all__ = ["best_response_job", "best_response_run_config", "payoff_job"]
