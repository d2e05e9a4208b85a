"""Native batched TorchRL environment: B engagements in one `EnvBase`, no per-env loop.

Keys (TorchRL multi-agent convention: one group per acting side, agent axis of size 1).
Only the groups that act appear: `commander` with a scripted adversary (the script runs
inside the env), `commander` and `adversary` with `adversary="external"`. Per group:

* `(group, "observation")` (B, 1, D) float32 and `(group, "action")` (B, 1, 21);
* `(group, "reward")` (B, 1, 1) float32;
* `(group, "done" | "terminated" | "truncated")` (B, 1, 1) bool;
* `(group, "info", name)` (B, 1) int64: the PettingZoo infos of that agent (`groups` is
  the groups this side formed).

`env.group_map` names the agents of each group, as TorchRL's `PettingZooWrapper` and
`VmasEnv` do: `{"commander": ["commander_0"], "adversary": ["adversary_0"]}` with
`adversary="external"`, `{"commander": ["commander_0"]}` with a scripted adversary (the
groups `PettingZooWrapper(swarm_marl.parallel_env(...))` forms by default).

At the root: `done`, `terminated`, `truncated` (B, 1) bool and the episode figures
`("info", name)` (B,) int64: eliminated, leaked, lost, alive counts, and the
commander's groups.

Episode end (TorchRL's convention): a finished environment stays done until it is reset.
Stepping it again returns done, zero reward and its last observation and infos; its
state, random streams and picture do not change (the batch is simulated together and
its rows are put back). `_step` partial steps (from `rollout(break_when_all_done=True)`)
are honoured the same way. Partial resets go through `_reset`.

Seeds: `set_seed(s)`, `reset(seed=s)` and the `seed=` argument take an integer in
[0, 2**64) (int, numpy integer or 0-d integer tensor; `swarm_marl.core.rng.check_seed`)
and seed environment i from (s, i) like every other view; `seed=None` (the default)
starts from OS entropy. Actions: float16/32/64 tensors (see `swarm_marl.engine.control`);
one that requires grad (a policy run outside `torch.no_grad()`) is detached.

`render(mode="rgb_array", env_index=0)` draws one environment (an (H, W, 3) uint8
array), for `torchrl.record.PixelRenderTransform` and `VideoRecorder`.

`episode_state()` / `load_episode_state(state)` save and restore the episodes in
progress (the engine's `state_dict` plus the env's done flags and last output), so an
env built from the same arguments continues them exactly; `tensordict_state` and
`tensordict_from_state` turn a TensorDict into plain dicts (weights-only loadable)
and back.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from swarm_marl.config import ConfigError
from swarm_marl.core.observation_layout import observation_bounds
from swarm_marl.core.sides import SIDES
from swarm_marl.engine import SwarmEngagement
from swarm_marl.views.common import AGENT_OF, build_engine, optional_seed
from swarm_marl.views.common import INFO_KEYS as GROUP_INFO_KEYS
from swarm_marl.views.options import EXTERNAL

INFO_KEYS = ("eliminated", "leaked", "lost", "commander_alive", "adversary_alive", "groups")
"""Root `("info", name)` episode figures (`groups`: the commander's)."""
DONE_KEYS = ("done", "terminated", "truncated")
RENDER_MODES = ("rgb_array", "human")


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
        seed: int | None = None,
        overrides: Mapping[str, Any] | None = None,
        commander: str = EXTERNAL,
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
            seed=optional_seed(seed),
            commander=commander,
        )
        self._seeded = True  # the engine was just reset from `seed`
        self.acting_sides = self.engine.external_sides
        if not self.acting_sides:
            raise ConfigError("commander, adversary: at least one side must be 'external'")
        self.external_adversary = "adversary" in self.acting_sides
        self._make_specs()
        self._done = torch.zeros(num_envs, dtype=torch.bool, device=self.device)  # (B,)
        self._last: TensorDictBase | None = None  # (B,) last output: what done envs repeat
        self._frames = None  # FrameRenderer, built on the first render()

    @property
    def group_map(self) -> dict[str, list[str]]:
        """Group name -> its agents' names, one group per acting side (TorchRL's
        multi-agent `group_map`, e.g. `for group, agents in env.group_map.items()`)."""
        return {side: [AGENT_OF[side]] for side in self.acting_sides}

    def _make_specs(self) -> None:
        low, high = observation_bounds(self.engine.config)
        specs = build_specs(
            low, high, self.engine.action_size, self.batch_size[0], self.acting_sides, self.device
        )
        self.observation_spec, self.action_spec, self.reward_spec, self.done_spec = specs

    # ------------------------------------------------------------------ seeding
    def set_seed(self, seed: Any = None, static_seed: bool = False) -> int | None:
        """Seed environment i from (seed, i); returns TorchRL's next seed of the chain.

        `seed`: an integer in [0, 2**64) (int, numpy integer or 0-d integer tensor) or None.
        """
        return super().set_seed(optional_seed(seed), static_seed)

    def _set_seed(self, seed: int | None) -> None:
        """Reseed and respawn every environment now; the next `reset()` keeps this batch."""
        self.engine.reset(seed=optional_seed(seed))
        self._seeded = True
        self._done.zero_()
        self._last = None

    # ------------------------------------------------------------------ save / restore
    def episode_state(self) -> dict[str, Any]:
        """The episodes in progress as plain dicts of tensor copies: the engine's
        `state_dict()`, the done flags, the last output and whether the next reset
        keeps a freshly seeded batch."""
        return {
            "engine": self.engine.state_dict(),
            "done": self._done.clone(),
            "last": None if self._last is None else tensordict_state(self._last),
            "seeded": bool(self._seeded),
        }

    def load_episode_state(self, state: Mapping[str, Any]) -> None:
        """Continue the episodes `episode_state()` saved (in an env of the same scenario,
        batch and drivers; otherwise a ValueError, see `SwarmEngagement.load_state_dict`)."""
        done = state["done"]
        if tuple(done.shape) != tuple(self._done.shape):
            raise ValueError(f"episode state of {tuple(done.shape)} envs, not {self.batch_size[0]}")
        last = state["last"]
        last = None if last is None else tensordict_from_state(last).to(self.device)
        self.engine.load_state_dict(state["engine"])
        self._done = done.to(self.device, dtype=torch.bool).clone()
        self._last = last
        self._seeded = bool(state["seeded"])

    # ------------------------------------------------------------------ EnvBase hooks
    def _reset(
        self, tensordict: TensorDictBase | None = None, *, seed: Any = None, **kwargs: Any
    ) -> TensorDictBase:
        if kwargs:
            raise TypeError(f"reset() got unexpected keyword arguments {sorted(kwargs)}")
        seed = optional_seed(seed)
        mask = self._reset_mask(tensordict)
        engine = self.engine
        if mask is not None:
            engine.reset(seed=seed, env_ids=mask)
        elif seed is not None or not self._seeded:
            engine.reset(seed=seed)
        self._seeded = False  # a freshly seeded batch is reset already; use it as it is
        if mask is None:
            engine.clear_decoded()  # a partial reset keeps the other envs' groups
        observations = engine.observe(env_ids=mask)
        false = torch.zeros(self.batch_size[0], 1, dtype=torch.bool, device=self.device)
        out = self._output(observations, false, false)
        if mask is not None:
            out = torch.where(mask, out, self._last_output())  # the others as they were
            self._done &= ~mask
        else:
            self._done.zero_()
        self._last = out.clone()
        return out

    def _reset_mask(self, tensordict: TensorDictBase | None) -> torch.Tensor | None:
        """(B,) environments a partial reset asks for (any `_reset` entry), or None: all."""
        if tensordict is None:
            return None
        b = self.batch_size[0]
        mask = None
        for key in self.reset_keys:
            flags = tensordict.get(key, None)
            if flags is not None:
                flags = flags.reshape(b, -1).any(-1).to(self.device)
                mask = flags if mask is None else mask | flags
        return mask

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        b = self.batch_size[0]
        for side in self.acting_sides:
            # TorchRL 0.15's rollout(break_when_all_done=True) writes `_neg_step` beside
            # every done entry but pops only the root one; a group's copy left in the
            # carried data breaks its stacking of steps (KeyError), so it goes here.
            tensordict.pop((side, "_neg_step"), None)
        frozen = self._done.clone()  # (B,) envs that do not move this step
        partial = tensordict.get("_step", None)
        if partial is not None:
            frozen |= ~partial.reshape(b, -1).any(-1).to(self.device)
        if bool(frozen.all()):  # nothing to simulate
            return self._with_rewards(self._last_output().clone(), None, None)
        actions = {  # detached: a policy run outside no_grad hands over actions with grad
            side: tensordict.get((side, "action"))[:, 0].detach().to(self.device)
            for side in self.acting_sides
        }
        saved = None
        if bool(frozen.any()):
            # Finished envs' actions are not read (they may be anything, even NaN).
            actions = {side: a.masked_fill(frozen[:, None], 0) for side, a in actions.items()}
            saved = FrozenRows(self.engine, frozen)
        outcome = self.engine.step(actions.get("commander"), actions.get("adversary"))
        result = self._output(
            outcome.observations, outcome.terminated[:, None], outcome.truncated[:, None]
        )
        reward, adversary_reward = outcome.reward, outcome.adversary_reward
        if saved is not None:
            saved.restore()
            result = torch.where(frozen, self._last_output(), result)
            reward = reward.masked_fill(frozen, 0.0)
            adversary_reward = adversary_reward.masked_fill(frozen, 0.0)
        self._done = result.get("done").reshape(b).clone()
        self._last = result.clone()
        return self._with_rewards(result, reward, adversary_reward)

    def _with_rewards(
        self,
        result: TensorDictBase,
        reward: torch.Tensor | None,
        adversary_reward: torch.Tensor | None,
    ) -> TensorDictBase:
        """Add (B, 1, 1) rewards of the acting groups; None means zero."""
        zero = torch.zeros(self.batch_size[0], device=self.device)
        rewards = {"commander": reward, "adversary": adversary_reward}
        for side in self.acting_sides:
            value = rewards[side] if rewards[side] is not None else zero
            result.set((side, "reward"), value.to(torch.float32)[:, None, None])
        return result

    def _last_output(self) -> TensorDictBase:
        """The last output (before any step: the current observation, not done)."""
        if self._last is None:
            false = torch.zeros(self.batch_size[0], 1, dtype=torch.bool, device=self.device)
            observations = self.engine.last_observations or self.engine.observe()
            self._last = self._output(observations, false, false)
        return self._last

    def _output(
        self,
        observations: dict[str, torch.Tensor],
        terminated: torch.Tensor,
        truncated: torch.Tensor,
    ) -> TensorDictBase:
        """Observations, (B, 1) done flags and infos of the current engine state."""
        b = self.batch_size[0]
        engine = self.engine
        done = terminated | truncated
        flags = {"done": done, "terminated": terminated, "truncated": truncated}
        figures = {
            "eliminated": engine.episode_totals["eliminated"],
            "leaked": engine.episode_totals["leaked"],
            "lost": engine.episode_totals["lost"],
            **{f"{name}_alive": _alive_counts(side.alive) for name, side in engine.sides.items()},
            "step": engine.step_count,
        }
        # copies: the engine updates some of these tensors in place
        figures = {key: value.to(torch.int64, copy=True) for key, value in figures.items()}
        groups = {side: self._groups(side) for side in SIDES}
        out = TensorDict({}, batch_size=self.batch_size, device=self.device)
        for side in self.acting_sides:
            info = {**figures, "groups": groups[side]}
            group = {
                "observation": observations[side][:, None],
                "info": TensorDict(
                    {key: info[key][:, None] for key in GROUP_INFO_KEYS}, batch_size=(b, 1)
                ),
            }
            group.update({name: flag[:, None] for name, flag in flags.items()})
            out.set(side, TensorDict(group, batch_size=(b, 1), device=self.device))
        for name, flag in flags.items():
            out.set(name, flag)
        figures["groups"] = groups["commander"]
        for key in INFO_KEYS:
            out.set(("info", key), figures[key])
        return out

    def _groups(self, side: str) -> torch.Tensor:
        """(B,) int64 groups `side` formed this step (0 at the start of an episode)."""
        decoded = self.engine.groups(side)
        if decoded is None:
            return torch.zeros(self.batch_size[0], dtype=torch.int64, device=self.device)
        return torch.where(self.engine.step_count > 0, decoded.group_count, 0).to(torch.int64)

    # ------------------------------------------------------------------ pictures
    def render(self, mode: str = "rgb_array", env_index: int = 0) -> np.ndarray | None:
        """Picture of environment `env_index`: (H, W, 3) uint8, or a window for "human"."""
        if mode not in RENDER_MODES:
            raise ValueError(f"mode must be one of {RENDER_MODES}, got {mode!r}")
        if not 0 <= int(env_index) < self.batch_size[0]:
            raise ValueError(f"env_index must lie in 0..{self.batch_size[0] - 1}, got {env_index}")
        if self._frames is None:
            from swarm_marl.views.render import FrameRenderer  # matplotlib loads only to render

            self._frames = FrameRenderer()
        if mode == "human":
            self._frames.show(self.engine, int(env_index))
            return None
        return self._frames.rgb_array(self.engine, int(env_index))

    def close(self, *, raise_if_closed: bool = True) -> None:
        if self._frames is not None:
            self._frames.close()
            self._frames = None
        super().close(raise_if_closed=raise_if_closed)

    def __getstate__(self) -> dict:
        return {**super().__getstate__(), "_frames": None}  # figures do not pickle


def _alive_counts(alive: torch.Tensor) -> torch.Tensor:
    """(B,) int64 alive units per environment of a (B, N) mask.

    On the CPU through numpy: at large B torch would run this on its thread pool, whose
    threads then compete for the cores with the kernels' threads.
    """
    if alive.device.type == "cpu":
        return torch.from_numpy(np.count_nonzero(alive.numpy(), axis=1).astype(np.int64))
    return alive.sum(1)


class FrozenRows:
    """The rows of finished environments, taken before a batched step and put back after.

    Kept: `engine.step_state()` - unit states, alive masks, step counts, episode totals,
    random streams, and what the environment's picture and infos show (last
    observations, decoded actions, mixture fits). Strategy memory and k-means warm
    starts are not: the reset that must come before such an environment moves again
    starts them afresh.
    """

    def __init__(self, engine: SwarmEngagement, rows: torch.Tensor) -> None:
        self.engine, self.rows = engine, rows
        self.saved = _copy(engine.step_state())

    def restore(self) -> None:
        merged = _keep_rows(self.rows, self.saved, self.engine.step_state())
        self.engine.load_step_state(merged)


def _copy(value: Any) -> Any:
    """Clone every tensor inside dicts, lists and dataclasses (the structure is rebuilt)."""
    if isinstance(value, torch.Tensor):
        return value.clone()
    if isinstance(value, dict):
        return {key: _copy(item) for key, item in value.items()}
    if isinstance(value, list):
        return [_copy(item) for item in value]
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return dataclasses.replace(
            value, **{f.name: _copy(getattr(value, f.name)) for f in dataclasses.fields(value)}
        )
    return value


def _keep_rows(rows: torch.Tensor, old: Any, new: Any) -> Any:
    """`new` with the (B,) `rows` of every batched tensor taken from `old`."""
    if isinstance(new, torch.Tensor):
        if not isinstance(old, torch.Tensor) or old.shape != new.shape or new.ndim == 0:
            return new
        return torch.where(rows.view(-1, *[1] * (new.ndim - 1)), old, new)
    if isinstance(new, dict):
        if not isinstance(old, dict):
            return new
        return {key: _keep_rows(rows, old.get(key), item) for key, item in new.items()}
    if isinstance(new, list):
        return [_keep_rows(rows, a, b) for a, b in zip(old, new, strict=True)]
    if dataclasses.is_dataclass(new) and type(old) is type(new):
        fields = {
            f.name: _keep_rows(rows, getattr(old, f.name), getattr(new, f.name))
            for f in dataclasses.fields(new)
        }
        return dataclasses.replace(new, **fields)
    return new


def tensordict_state(data: TensorDictBase) -> dict[str, Any]:
    """A TensorDict as plain dicts: its batch size, device and entries in order (tensor
    copies, nested TensorDicts as states of their own); anything else is a TypeError."""
    entries: dict[str, Any] = {}
    for key, value in data.items():
        if isinstance(value, TensorDictBase):
            entries[key] = tensordict_state(value)
        elif isinstance(value, torch.Tensor):
            entries[key] = value.clone(memory_format=torch.contiguous_format)
        else:
            raise TypeError(f"tensordict_state: {key!r} holds a {type(value).__name__}")
    return {
        "batch_size": list(data.batch_size),
        "device": None if data.device is None else str(data.device),
        "entries": entries,
    }


def tensordict_from_state(state: Mapping[str, Any]) -> TensorDict:
    """Inverse of `tensordict_state` (the tensors are copies)."""
    data = TensorDict({}, batch_size=list(state["batch_size"]), device=state["device"])
    for key, value in state["entries"].items():
        data.set(
            key, value.clone() if isinstance(value, torch.Tensor) else tensordict_from_state(value)
        )
    return data


def build_specs(
    low: Sequence[float] | np.ndarray,
    high: Sequence[float] | np.ndarray,
    action_size: int,
    num_envs: int,
    acting_sides: Sequence[str],
    device: torch.device | str,
) -> tuple[Composite, Composite, Composite, Composite]:
    """(observation, action, reward, done) specs of `num_envs` engagements.

    Only `acting_sides` get a group (observation, action, reward, done flags, infos).
    """
    low = torch.as_tensor(low, device=device)
    high = torch.as_tensor(high, device=device)
    b, group = num_envs, (num_envs, 1)

    def composite(entries, shape=(b,)) -> Composite:
        return Composite(entries, shape=shape, device=device)

    def bounded(lo, hi, shape) -> Bounded:
        return Bounded(lo, hi, shape=shape, dtype=torch.float32, device=device)

    def flag(shape) -> Categorical:
        return Categorical(2, shape=shape, dtype=torch.bool, device=device)

    def counts(keys, shape) -> Composite:
        entries = {key: Unbounded(shape=shape, dtype=torch.int64, device=device) for key in keys}
        return composite(entries, shape)

    observation = composite(
        {
            side: composite(
                {
                    "observation": bounded(
                        low.expand(*group, -1), high.expand(*group, -1), (*group, len(low))
                    ),
                    "info": counts(GROUP_INFO_KEYS, group),
                },
                group,
            )
            for side in acting_sides
        }
    )
    observation["info"] = counts(INFO_KEYS, (b,))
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
            for side in acting_sides
        }
    )
    done = composite(
        {
            **{name: flag((b, 1)) for name in DONE_KEYS},
            **{
                side: composite({name: flag((*group, 1)) for name in DONE_KEYS}, group)
                for side in acting_sides
            },
        }
    )
    return observation, action, reward, done


def make_torchrl_env(
    scenario: str = "paper_s1",
    num_envs: int = 1,
    device: torch.device | str = "cpu",
    adversary: str | None = None,
    seed: int | None = None,
    **kwargs: Any,
) -> SwarmTorchRLEnv:
    """A native batched TorchRL env over `num_envs` engagements (see the module docs).

    `seed=None` starts from OS entropy (as the other views do); pass an integer in
    [0, 2**64) or call `set_seed` for reproducible episodes.
    """
    return SwarmTorchRLEnv(
        scenario, num_envs=num_envs, device=device, adversary=adversary, seed=seed, **kwargs
    )
