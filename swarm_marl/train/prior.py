"""Prior data: a reference policy's transitions, for replay and behaviour cloning.

The reference is the heuristic commander (`agent.prior.source=heuristic`) or a saved
policy of the learning side (`policy:<file or run folder>`, e.g. a commander trained on
a longer curriculum). Both act in the side's own 21-number action space, so their
transitions are ordinary TD3 data. `collect_prior` plays the reference in the training
environment (same stage, same opponent) through a TorchRL `Collector`; the learner keeps
them in a buffer of their own, samples every update batch half from it and half from
online data (RLPD's symmetric sampling, Ball et al. 2023) and can add a behaviour-cloning
term towards the reference's actions to the actor loss (TD3+BC, Fujimoto & Gu 2021).
With `label_online` the reference also labels every state the collector visits
(`TeacherLabels`, under `teacher_key`), and the cloning term covers online rows too
(DAgger's fix for cloning only on the reference's own states, Ross et al. 2011).
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictModuleBase
from torchrl.collectors import Collector
from torchrl.envs import EnvBase

from swarm_marl.config import ScenarioConfig
from swarm_marl.core.observation_layout import observation_size
from swarm_marl.sides.baselines import HeuristicCommander
from swarm_marl.train.builders import side_keys
from swarm_marl.train.policy import load_policy
from swarm_marl.train.transitions import replay_rows


class HeuristicPolicy(TensorDictModuleBase):
    """A collector policy that writes the heuristic commander's action for every part of a
    (mixture) environment, computed from that part's engine state."""

    def __init__(self, env: EnvBase, seed: int = 0) -> None:
        super().__init__()
        self.parts = getattr(env, "parts", None) or [env]
        self.commanders = [HeuristicCommander(seed=seed + i) for i in range(len(self.parts))]
        self.action_key = side_keys("commander")["action"]
        self.in_keys = [side_keys("commander")["observation"]]
        self.out_keys = [self.action_key]

    @torch.no_grad()
    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        actions = [
            commander(part.engine)
            for commander, part in zip(self.commanders, self.parts, strict=True)
        ]
        action = torch.cat(actions, 0)[:, None].to(tensordict.device)
        tensordict.set(self.action_key, action)
        return tensordict


def teacher_key(side: str) -> tuple[str, str]:
    """Where `TeacherLabels` writes the reference's action for a row's state."""
    return (side_keys(side)["action"][0], "teacher_action")


class TeacherLabels(TensorDictModuleBase):
    """A collector module that writes a reference policy's action for the current states
    under `teacher_key(side)` and leaves everything else alone (the learning actor acts
    after it)."""

    def __init__(self, teacher: TensorDictModuleBase, side: str = "commander") -> None:
        super().__init__()
        keys = side_keys(side)
        self.teacher, self.action_key, self.label_key = teacher, keys["action"], teacher_key(side)
        self.in_keys = [keys["observation"]]
        self.out_keys = [self.label_key]

    @torch.no_grad()
    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        labelled = self.teacher(tensordict.select(*self.in_keys).clone(False))
        tensordict.set(self.label_key, labelled.get(self.action_key))
        return tensordict


def prior_policy(source: str, env: EnvBase, side: str = "commander", seed: int = 0):
    """The collector policy of a prior `source`: `heuristic` or `policy:<path>`."""
    if source == "heuristic":
        return HeuristicPolicy(env, seed)
    if source.startswith("policy:"):
        policy, payload = load_policy(source.partition(":")[2], side)
        _check_policy_fits(source, ScenarioConfig.model_validate(payload["scenario"]), env)
        keys = side_keys(side)
        return TensorDictModule(
            policy.network, in_keys=[keys["observation"]], out_keys=[keys["action"]]
        )
    raise ValueError(f"agent.prior.source: {source!r} has no policy to collect from")


def _check_policy_fits(source: str, trained_on: ScenarioConfig, env: EnvBase) -> None:
    """Refuse a prior policy whose observation or action size differs from a scenario of
    `env` (a mixture env: from any of its parts), naming both sizes."""
    expected = (observation_size(trained_on), trained_on.action.action_size)
    for part in getattr(env, "parts", None) or [env]:
        config = part.engine.config
        sizes = (observation_size(config), config.action.action_size)
        if sizes != expected:
            raise ValueError(
                f"agent.prior.source: {source!r} takes observations of {expected[0]} and "
                f"actions of {expected[1]} numbers; scenario {config.name!r} has {sizes[0]} "
                f"and {sizes[1]}"
            )


def collect_prior(
    env: EnvBase,
    frames: int,
    frames_per_batch: int,
    reward_scale: float,
    seed: int = 0,
    source: str = "heuristic",
    side: str = "commander",
    n_step: int = 1,
    gamma: float = 1.0,
    labelled: bool = False,
) -> TensorDictBase:
    """`frames` transitions of the prior `source` in `env`, as replay rows like online data
    (rewards scaled, `n_step` returns); `labelled`: with the action also under
    `teacher_key` (the rows of online data collected with `TeacherLabels`)."""
    frames = -(-frames // frames_per_batch) * frames_per_batch
    collector = Collector(
        env,
        prior_policy(source, env, side, seed),
        frames_per_batch=frames_per_batch,
        total_frames=frames,
        auto_register_policy_transforms=False,
    )
    keys = side_keys(side)
    batches = []
    try:
        for batch in collector:
            batches.append(
                replay_rows(batch, keys["reward"], keys["done"], reward_scale, n_step, gamma)
            )
    finally:
        collector.shutdown()
    rows = torch.cat(batches, 0)
    if labelled:
        rows.set(teacher_key(side), rows.get(keys["action"]).clone())
    return rows


def behaviour_cloning_loss(
    actor,
    sample: TensorDictBase,
    side: str = "commander",
    target_key=None,
    keep: torch.Tensor | None = None,
) -> torch.Tensor:
    """Mean squared distance between the actor's action and the stored one on `sample`
    (the row's action, or the entry at `target_key`, e.g. `teacher_key(side)`); with
    `keep` (one bool per row) the rows left out count as zero distance."""
    action_key = side_keys(side)["action"]
    target = sample.get(action_key if target_key is None else target_key)
    predicted = actor(sample.exclude(action_key)).get(action_key)
    if keep is None:
        return (predicted - target).pow(2).mean()
    per_row = (predicted - target).pow(2).flatten(1).mean(1)
    return (per_row * keep).mean()


def stored_action_values(loss, sample: TensorDictBase) -> torch.Tensor:
    """The first critic's Q(s, a) of the rows' stored actions, without gradient (the
    Q-filter of Nair et al. 2018 compares it with Q(s, pi(s)))."""
    inputs = sample.select(*loss.qvalue_network.in_keys, strict=False)
    with torch.no_grad(), loss.qvalue_network_params[0].to_module(loss.qvalue_network):
        values = loss.qvalue_network(inputs).get(loss.tensor_keys.state_action_value)
    return values.squeeze(-1)


__all__ = [
    "HeuristicPolicy",
    "TeacherLabels",
    "behaviour_cloning_loss",
    "collect_prior",
    "prior_policy",
    "stored_action_values",
    "teacher_key",
]
