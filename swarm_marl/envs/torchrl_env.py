"""Native batched TorchRL environment: B engagements in one `EnvBase`, no per-env loop.

Keys (TorchRL multi-agent convention: one group per side, agent dimension of size 1):

* `("commander", "observation")` (B, 1, D) and `("adversary", "observation")` (B, 1, D);
* `("commander", "action")` (B, 1, 21), plus `("adversary", "action")` when the
  adversary is external (otherwise its scripted strategy runs inside the env);
* `("commander", "reward")`, `("adversary", "reward")` (B, 1, 1) float32;
* `done`, `terminated`, `truncated` (B, 1) bool, also per group;
* `("info", name)` (B,) int64 episode figures: eliminated, leaked, lost, alive counts, groups.

Partial resets go through `_reset` (B, 1); `set_seed(s)` seeds environment i from
(s, i) like every other view.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from swarm_marl.engine import SIDES
from swarm_marl.envs.common import build_engine
from swarm_marl.envs.options import EXTERNAL
from swarm_marl.observation import observation_bounds

INFO_KEYS = ("eliminated", "leaked", "lost", "commander_alive", "adversary_alive", "groups")


class SwarmTorchRLEnv(EnvBase):
    """B engagements stepped together by one `SwarmEngagement`; see the module docs."""

    batch_locked = True

    def __init__(
        self,
        scenario: str = "paper_s1",
        num_envs: int = 1,
        device: torch.device | str = "cpu",
        adversary: str | None = None,
        max_cycles: int | None = None,
        seed: int | None = 0,
        overrides: Mapping[str, Any] | None = None,
        **config_keys: Any,
    ) -> None:
        super().__init__(device=device, batch_size=torch.Size([num_envs]))
        self.engine = build_engine(
            scenario,
            adversary,
            max_cycles,
            overrides,
            config_keys,
            num_envs=num_envs,
            device=device,
            seed=seed,
        )
        self._seeded = True  # the engine was just reset from `seed`
        self.external_adversary = adversary == EXTERNAL
        self.acting_sides = SIDES if self.external_adversary else ("commander",)
        self._make_specs()

    def _make_specs(self) -> None:
        low, high = observation_bounds(self.engine.config)
        specs = build_specs(
            low, high, self.engine.action_size, self.batch_size[0], self.acting_sides, self.device
        )
        self.observation_spec, self.action_spec, self.reward_spec, self.done_spec = specs

    # ------------------------------------------------------------------ EnvBase hooks
    def _set_seed(self, seed: int | None) -> None:
        """Seed every environment from (seed, i) at the next reset (as `reset(seed=...)`)."""
        self.engine.reset(seed=seed)
        self._seeded = True

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs: Any) -> TensorDictBase:
        partial = None
        if tensordict is not None and "_reset" in tensordict:
            mask = tensordict.get("_reset").reshape(self.batch_size[0], -1).any(-1)
            self.engine.reset(env_ids=mask)
            partial = mask
        elif not self._seeded:
            self.engine.reset()
        self._seeded = False  # a freshly seeded batch is reset already; use it as it is
        self.engine.last_decoded = {}
        observations = self.engine.observe(env_ids=partial)
        done = torch.zeros(self.batch_size[0], 1, dtype=torch.bool, device=self.device)
        return self._output(observations, done, done)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        commander = tensordict.get(("commander", "action"))[:, 0]
        adversary = (
            tensordict.get(("adversary", "action"))[:, 0] if self.external_adversary else None
        )
        outcome = self.engine.step(commander, adversary)
        result = self._output(
            outcome.observations, outcome.terminated[:, None], outcome.truncated[:, None]
        )
        result.set(("commander", "reward"), outcome.reward[:, None, None])
        result.set(("adversary", "reward"), outcome.adversary_reward[:, None, None])
        return result

    def _output(
        self,
        observations: dict[str, torch.Tensor],
        terminated: torch.Tensor,
        truncated: torch.Tensor,
    ) -> TensorDictBase:
        b = self.batch_size[0]
        done = terminated | truncated
        out = TensorDict({}, batch_size=self.batch_size, device=self.device)
        flags = {"done": done, "terminated": terminated, "truncated": truncated}
        for side in SIDES:
            group = {"observation": observations[side][:, None]}
            group.update({name: flag[:, None] for name, flag in flags.items()})
            out.set(side, TensorDict(group, batch_size=(b, 1), device=self.device))
        for name, flag in flags.items():
            out.set(name, flag)
        engine = self.engine
        decoded = engine.last_decoded.get("commander")
        groups = decoded.group_count if decoded is not None else torch.zeros(b, dtype=torch.int64)
        info = {
            "eliminated": engine.episode_totals["eliminated"],
            "leaked": engine.episode_totals["leaked"],
            "lost": engine.episode_totals["lost"],
            "commander_alive": engine.commander_alive.sum(1),
            "adversary_alive": engine.adversary_alive.sum(1),
            "groups": groups.to(device=self.device),
        }
        for key, value in info.items():
            out.set(("info", key), value.clone())
        return out


def build_specs(low, high, action_size: int, num_envs: int, acting_sides, device):
    """(observation, action, reward, done) specs of a batch of `num_envs` engagements."""
    low = torch.as_tensor(low, device=device)
    high = torch.as_tensor(high, device=device)
    b, group = num_envs, (num_envs, 1)

    def composite(entries, shape=(b,)) -> Composite:
        return Composite(entries, shape=shape, device=device)

    def bounded(lo, hi, shape) -> Bounded:
        return Bounded(lo, hi, shape=shape, dtype=torch.float32, device=device)

    def flag(shape) -> Categorical:
        return Categorical(2, shape=shape, dtype=torch.bool, device=device)

    observation = composite(
        {
            side: composite(
                {
                    "observation": bounded(
                        low.expand(*group, -1), high.expand(*group, -1), (*group, len(low))
                    )
                },
                group,
            )
            for side in SIDES
        }
    )
    observation["info"] = composite(
        {key: Unbounded(shape=(b,), dtype=torch.int64, device=device) for key in INFO_KEYS}
    )
    action = composite(
        {
            side: composite({"action": bounded(-1.0, 1.0, (*group, action_size))}, group)
            for side in acting_sides
        }
    )
    reward = composite(
        {
            side: composite(
                {"reward": Unbounded(shape=(*group, 1), dtype=torch.float32, device=device)}, group
            )
            for side in SIDES
        }
    )
    names = ("done", "terminated", "truncated")
    done = composite(
        {
            **{name: flag((b, 1)) for name in names},
            **{
                side: composite({name: flag((*group, 1)) for name in names}, group)
                for side in SIDES
            },
        }
    )
    return observation, action, reward, done


def make_torchrl_env(
    scenario: str = "paper_s1",
    num_envs: int = 1,
    device: torch.device | str = "cpu",
    adversary: str | None = None,
    **kwargs: Any,
) -> SwarmTorchRLEnv:
    """A native batched TorchRL env over `num_envs` engagements (see the module docs)."""
    return SwarmTorchRLEnv(
        scenario, num_envs=num_envs, device=device, adversary=adversary, **kwargs
    )
