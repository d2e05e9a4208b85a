"""The learner of a TD3 run: networks, TD3 loss, exploration, optimisers, replay buffer.

`Learner.update` is one batch's gradient steps (critic every step; actor and targets every
`policy_delay`), `Learner.pretrain` the warm start on prior data alone; with prior data
the actor's objective is TD3+BC's (`swarm_marl.train.prior`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch

import swarm_marl.train.builders as builders
from swarm_marl.train.config import RunConfig
from swarm_marl.train.prior import behaviour_cloning_loss, stored_action_values, teacher_key
from swarm_marl.train.stopping import StopRequest


@dataclass
class Learner:
    """The networks, TD3 loss, exploration, optimisers and replay buffer of a run."""

    actor: Any
    loss: Any
    target_updater: Any
    exploration: Any
    optimizers: dict[str, torch.optim.Optimizer]
    replay: Any
    prior: Any = None
    """Prior transitions (a flat TensorDict) of the current stage, or None."""
    prior_stage: int = -1
    """The stage `prior` was collected on."""
    side: str = "commander"
    """The learning side (its action key is the cloning target)."""

    @classmethod
    def build(cls, config: RunConfig, env) -> Learner:
        agent, side, device = config.agent, config.side, torch.device(config.device)
        scenario = builders.stage_scenario_config(config.curriculum.stages[0])
        actor = builders.make_actor(agent, scenario, side).to(device)
        critic = builders.make_critic(agent, scenario, side).to(device)
        loss, target_updater = builders.make_loss(agent, actor, critic, env, side)
        return cls(
            actor=actor,
            loss=loss,
            target_updater=target_updater,
            exploration=builders.make_exploration(agent, env, side).to(device),
            optimizers=dict(builders.make_optimizer(agent, loss)),
            replay=builders.make_replay_buffer(agent, config.device),
            side=side,
        )

    def state_dict(self) -> dict[str, Any]:
        return {
            "actor": self.actor.module.state_dict(),
            "loss": self.loss.state_dict(),
            "optimizers": {name: opt.state_dict() for name, opt in self.optimizers.items()},
            "exploration": self.exploration.state_dict(),
        }

    def load_state_dict(self, payload: dict[str, Any]) -> None:
        self.loss.load_state_dict(payload["loss"])
        for name, optimizer in self.optimizers.items():
            optimizer.load_state_dict(payload["optimizers"][name])
        self.exploration.load_state_dict(payload["exploration"])

    def sample(self, agent) -> Any:
        """An update batch: online replay, with `prior.ratio` of its rows from prior data.

        The prior rows come last (`behaviour_cloning_loss` uses them)."""
        if self.prior is None:
            return self.replay.sample()
        rows = self._prior_rows(builders.prior_batch_size(agent))
        online = self.replay.sample().select(*self._prior_keys)
        return torch.cat([online, self.prior[rows]], 0)

    def _prior_rows(self, count: int) -> torch.Tensor:
        """`count` random row indices of the prior data (drawn on the CPU generator, so a
        run draws the same rows on every device)."""
        return torch.randint(0, self.prior.shape[0], (count,)).to(self.prior.device)

    def set_prior(self, prior: Any) -> None:
        self.prior = prior
        self._prior_keys = list(prior.keys(include_nested=True, leaves_only=True))

    def actor_objective(
        self, agent, sample, updates_done: int = 0
    ) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """TD3's actor loss, or TD3+BC's (normalised Q term + cloning on the prior rows, or
        on every row when online states are labelled; with `q_filter` only on the prior rows
        whose stored action the critic rates above the actor's; weighted by
        `cloning_weight`), and its parts (detached)."""
        actor_loss, metadata = self.loss.actor_loss(sample)
        alpha = agent.prior.bc_alpha
        if self.prior is None or alpha == 0:
            return actor_loss, {"loss/actor": actor_loss.detach()}
        scale = alpha / actor_loss.detach().abs().clamp_min(1e-6)
        weight = cloning_weight(agent.prior.bc_decay_updates, updates_done)
        parts = {"loss/actor": actor_loss.detach()}
        if agent.prior.bc_decay_updates:
            parts["loss/bc_weight"] = torch.tensor(weight)
        if weight == 0:  # decayed: the critic alone
            return scale * actor_loss, parts
        if agent.prior.label_online:  # every row carries the reference's action
            bc = behaviour_cloning_loss(self.actor, sample, self.side, teacher_key(self.side))
        else:
            from_prior = builders.prior_batch_size(agent)
            rows = sample[sample.shape[0] - from_prior :]
            keep = None
            if agent.prior.q_filter:  # clone only where the critic prefers the prior's action
                actor_values = metadata["state_action_value_actor"][0, -from_prior:]
                keep = stored_action_values(self.loss, rows) > actor_values
                parts["loss/bc_kept"] = keep.float().mean()
            bc = behaviour_cloning_loss(self.actor, rows, self.side, keep=keep)
        return scale * actor_loss + weight * bc, {**parts, "loss/bc": bc.detach()}

    def update(self, agent, updates_done: int, stop: StopRequest) -> tuple[dict[str, float], int]:
        """Up to `updates_per_batch` TD3 steps (critic every step; actor and targets every
        `policy_delay`), stopping early on a stop request. Returns losses and steps done.

        The losses are summed where they are computed (on the learner's device) and read
        once per batch, not once per step (each read waits for a GPU to finish)."""
        total_q: torch.Tensor | float = 0.0
        actor_totals: dict[str, torch.Tensor] = {}
        actor_counts: dict[str, int] = {}
        steps = 0
        clip = agent.optim.grad_clip
        for index in range(agent.collector.updates_per_batch):
            if stop.requested:
                break
            sample = self.sample(agent)
            q_loss, _ = self.loss.value_loss(sample)
            _step(self.optimizers["critic"], q_loss, clip)
            total_q = total_q + q_loss.detach()
            steps += 1
            if (updates_done + index) % agent.loss.policy_delay == 0:
                objective, parts = self.actor_objective(agent, sample, updates_done + index)
                _step(self.optimizers["actor"], objective, clip)
                self.target_updater.step()
                for key, value in parts.items():
                    actor_totals[key] = actor_totals.get(key, 0.0) + value
                    actor_counts[key] = actor_counts.get(key, 0) + 1
        losses = {"loss/qvalue": float(total_q) / steps} if steps else {}
        # each part over the steps that had it (a decayed cloning term drops out mid-batch)
        losses.update(
            {key: float(total) / actor_counts[key] for key, total in actor_totals.items()}
        )
        return losses, steps

    def pretrain(self, agent, steps: int, stop: StopRequest) -> dict[str, float]:
        """Warm start on prior data alone: behaviour cloning for the actor, TD updates for
        the critics (evaluating the cloned policy), targets every `policy_delay`."""
        clip = agent.optim.grad_clip
        actor_params = self.optimizers["actor"].param_groups[0]["params"]
        cloning = torch.optim.Adam(actor_params, lr=agent.prior.pretrain_lr)
        bc: torch.Tensor | float = 0.0
        q: torch.Tensor | float = 0.0
        done = 0
        for index in range(steps):
            if stop.requested:
                break
            sample = self.prior[self._prior_rows(agent.replay.batch_size)]
            bc_loss = behaviour_cloning_loss(self.actor, sample, self.side)
            _step(cloning, bc_loss, clip)
            q_loss, _ = self.loss.value_loss(sample)
            _step(self.optimizers["critic"], q_loss, clip)
            if index % agent.loss.policy_delay == 0:
                self.target_updater.step()
            bc, q, done = bc + bc_loss.detach(), q + q_loss.detach(), done + 1
        done = max(done, 1)
        return {"pretrain/bc": float(bc) / done, "pretrain/qvalue": float(q) / done}


def cloning_weight(decay_updates: int, updates_done: int) -> float:
    """The cloning term's weight after `updates_done` online updates: 1, falling linearly
    to 0 over `decay_updates` (0: no decay)."""
    if decay_updates == 0:
        return 1.0
    return max(0.0, 1.0 - updates_done / decay_updates)


def _step(optimizer: torch.optim.Optimizer, objective: torch.Tensor, clip: float) -> None:
    optimizer.zero_grad(set_to_none=True)
    objective.backward()
    params = [p for group in optimizer.param_groups for p in group["params"]]
    torch.nn.utils.clip_grad_norm_(params, clip)
    optimizer.step()


__all__ = ["Learner", "cloning_weight"]
