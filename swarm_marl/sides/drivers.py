"""Side drivers: what acts for a side the caller does not drive (specs: `sides.policies`).

A driver turns the engine's current state into that side's per-unit controls each
decision step: a scripted strategy directly, a frozen policy through the same group
decoding a learner's action goes through, a pool by drawing one member per environment
at reset. Every driver consumes the same random draws per environment whatever the
other environments do, so an episode does not depend on its neighbours in the batch.

`Driver.state_dict()` / `load_state_dict()` save and restore what a driver carries
between decision steps (a pool's member per environment and its stream, a scripted
strategy's memory), so an engine can continue its episodes exactly after a restore.
A scripted strategy's memory is taken to be its tensor attributes (`Waves.wave`,
`Zigzag.phase`); a strategy keeping memory in anything else defines `state_dict()`
and `load_state_dict(state)` itself.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import torch

from swarm_marl.adversaries import AttackStrategy, make_strategy
from swarm_marl.core.rng import BatchRandom
from swarm_marl.sides.baselines import HeuristicCommander
from swarm_marl.sides.policies import FrozenPolicy, PolicyCache, read_pool, sampling_probabilities
from swarm_marl.sides.specs import SideSpec
from swarm_marl.sides.view import DriverView

if TYPE_CHECKING:
    from swarm_marl.engine.control import DecodedAction

Step = tuple[torch.Tensor, "DecodedAction | None"]  # (B, N, 2) controls, decoded group action


class Driver:
    """Acts for one side; `spec` says what it is."""

    def __init__(self, side: str, spec: SideSpec) -> None:
        self.side, self.spec = side, spec

    def reset(self, engine: DriverView, env_ids: torch.Tensor) -> None:
        """Called after environments `env_ids` are respawned."""

    def step(self, engine: DriverView) -> Step:
        raise NotImplementedError

    def streams(self) -> tuple[BatchRandom, ...]:
        """The driver's own random streams, seeded with the engine's at reset."""
        return ()

    def identity(self) -> str:
        """What the driver plays, independent of where its files lie (a state saved
        under one folder loads into the same driver staged under another)."""
        return self.spec.kind

    def state_dict(self) -> dict[str, Any]:
        """What the driver carries between decision steps, as plain dicts of tensor
        copies, with its `identity`; `load_state_dict` puts it back."""
        return {"identity": self.identity()}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Set what `state_dict` returned; a state of another driver is a ValueError."""
        if state.get("identity") != self.identity():
            raise ValueError(
                f"{self.side} driver: state of {state.get('identity')!r}, "
                f"this driver plays {self.identity()!r}"
            )


def strategy_state(strategy: AttackStrategy) -> dict[str, Any]:
    """A scripted strategy's memory: its own `state_dict()`, else copies of its tensor
    attributes (see the module docstring)."""
    own = getattr(strategy, "state_dict", None)
    if callable(own):
        return own()
    return {name: value.clone() for name, value in vars(strategy).items() if torch.is_tensor(value)}


def load_strategy_state(strategy: AttackStrategy, state: Mapping[str, Any]) -> None:
    """Inverse of `strategy_state`."""
    own = getattr(strategy, "load_state_dict", None)
    if callable(own):
        own(state)
        return
    for name, value in state.items():
        current = getattr(strategy, name, None)
        if torch.is_tensor(current) and current.shape != value.shape:
            raise ValueError(f"{strategy.name}.{name}: state of shape {tuple(value.shape)}")
        device = current.device if torch.is_tensor(current) else value.device
        setattr(strategy, name, value.to(device).clone())


class ScriptedDriver(Driver):
    """A registered attack strategy (adversary side)."""

    def __init__(self, spec: SideSpec, strategy: AttackStrategy) -> None:
        super().__init__("adversary", spec)
        self.strategy = strategy

    def identity(self) -> str:
        return f"scripted:{self.spec.target}"

    def reset(self, engine: DriverView, env_ids: torch.Tensor) -> None:
        self.strategy.reset(env_ids, engine.adversary_view(), engine.sides[self.side].rng)

    def step(self, engine: DriverView) -> Step:
        return self.strategy.controls(engine.adversary_view(), engine.sides[self.side].rng), None

    def state_dict(self) -> dict[str, Any]:
        return {**super().state_dict(), "strategy": strategy_state(self.strategy)}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        super().load_state_dict(state)
        load_strategy_state(self.strategy, state["strategy"])


def _observation(engine: DriverView, side: str) -> torch.Tensor:
    observation = engine.last_observations.get(side)
    return observation if observation is not None else engine.observe()[side]


class PolicyDriver(Driver):
    """A frozen policy: deterministic action on the side's observation, then decoding."""

    def __init__(self, side: str, spec: SideSpec, policy: FrozenPolicy) -> None:
        super().__init__(side, spec)
        self.policy = policy

    def identity(self) -> str:
        return f"policy:{self.policy.sha256}"

    def step(self, engine: DriverView) -> Step:
        action = self.policy.act(_observation(engine, self.side))
        decoded = engine.decode(self.side, action)
        return decoded.controls, decoded


class HeuristicDriver(Driver):
    """The heuristic commander (`scripted:heuristic`) through the group decoding.

    It reads the engine's state like `HeuristicCommander` does in an evaluation, and
    keeps nothing between decision steps (its k-means draws are seeded per step).
    """

    def __init__(self, spec: SideSpec) -> None:
        super().__init__("commander", spec)
        self.commander = HeuristicCommander()

    def identity(self) -> str:
        return "scripted:heuristic"

    def step(self, engine: DriverView) -> Step:
        decoded = engine.decode("commander", self.commander(engine))  # type: ignore[arg-type]
        return decoded.controls, decoded


class RandomDriver(Driver):
    """Uniform random commander actions in [-1, 1] (`scripted:random`), drawn from a
    stream of its own per environment, through the group decoding."""

    def __init__(self, spec: SideSpec, engine: DriverView, salt: int) -> None:
        super().__init__("commander", spec)
        self.rng = BatchRandom(engine.num_envs, engine.device, salt=salt)

    def identity(self) -> str:
        return "scripted:random"

    def streams(self) -> tuple[BatchRandom, ...]:
        return (self.rng,)

    def step(self, engine: DriverView) -> Step:
        action = self.rng.uniform((engine.action_size,)).mul_(2).sub_(1)
        decoded = engine.decode("commander", action)
        return decoded.controls, decoded

    def state_dict(self) -> dict[str, Any]:
        return {**super().state_dict(), "rng": self.rng.get_state()}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        super().load_state_dict(state)
        self.rng.set_state({key: value.to(self.rng.device) for key, value in state["rng"].items()})


class PoolDriver(Driver):
    """One pool member per environment, drawn at reset from the environment's own stream."""

    def __init__(self, side: str, spec: SideSpec, engine: DriverView, salt: int) -> None:
        super().__init__(side, spec)
        self.members = read_pool(spec.target)
        self.cumulative = sampling_probabilities(self.members).cumsum(0).to(torch.float32)
        self.rng = BatchRandom(engine.num_envs, engine.device, salt=salt)
        self.cache = PolicyCache(engine.device)
        self.strategies: dict[int, AttackStrategy] = {}
        self.member_names: list[str] = []
        """Each member as `scripted:<name>` or `policy:<sha256>`, with its weight."""
        for index, member in enumerate(self.members):
            if member.spec.kind == "scripted":
                if side != "adversary":
                    raise ValueError(f"pool {spec.target}: scripted members play the adversary")
                self.strategies[index] = make_strategy(
                    member.spec.target, {}, engine.config, engine.num_envs
                )
                name = f"scripted:{member.spec.target}"
            else:  # load once now: a broken file fails at construction, not mid-episode
                policy = self.cache.get(member.spec.target)
                policy.check_fits(engine.config, side)
                name = f"policy:{policy.sha256}"
            self.member_names.append(f"{name}={member.weight!r}")
        self.member_of = torch.zeros(engine.num_envs, dtype=torch.int64, device=engine.device)

    def seed(self, seed, env_ids: torch.Tensor) -> None:
        self.rng.seed(seed, env_ids)

    def streams(self) -> tuple[BatchRandom, ...]:
        return (self.rng,)

    def reset(self, engine: DriverView, env_ids: torch.Tensor) -> None:
        draw = self.rng.uniform((1,), env_ids)[:, 0]
        picked = torch.searchsorted(self.cumulative.to(draw.device), draw)
        self.member_of[env_ids] = picked.clamp(max=len(self.members) - 1)
        for strategy in self.strategies.values():
            strategy.reset(env_ids, engine.adversary_view(), engine.sides["adversary"].rng)

    def step(self, engine: DriverView) -> Step:
        observation = _observation(engine, self.side)
        action = torch.zeros(engine.num_envs, engine.action_size, device=engine.device)
        in_use: set[str] = set()
        for index in self.member_of.unique().tolist():
            member = self.members[index]
            if member.spec.kind == "policy":
                rows = self.member_of == index
                action[rows] = self.cache.get(member.spec.target).act(observation[rows])
                in_use.add(member.spec.target)
        self.cache.keep_only(in_use)
        decoded = engine.decode(self.side, action)
        controls = decoded.controls
        for index, strategy in self.strategies.items():  # all of them, every step: same draws
            scripted = strategy.controls(engine.adversary_view(), engine.sides["adversary"].rng)
            controls = torch.where((self.member_of == index)[:, None, None], scripted, controls)
        return controls, decoded

    def identity(self) -> str:
        return "pool:" + ",".join(self.member_names)

    def state_dict(self) -> dict[str, Any]:
        """The member of each environment, the draw stream and the scripted members'
        memory (the identity lists the members: a pool that changed is refused)."""
        return {
            **super().state_dict(),
            "member_of": self.member_of.clone(),
            "rng": self.rng.get_state(),
            "strategies": {
                str(index): strategy_state(strategy) for index, strategy in self.strategies.items()
            },
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        super().load_state_dict(state)
        member_of = state["member_of"]
        if member_of.shape != self.member_of.shape:
            raise ValueError(f"pool state of {tuple(member_of.shape)} envs")
        self.member_of.copy_(member_of)
        self.rng.set_state({key: value.to(self.rng.device) for key, value in state["rng"].items()})
        for index, strategy in self.strategies.items():
            load_strategy_state(strategy, state["strategies"][str(index)])


def make_driver(
    side: str, spec: SideSpec, engine: DriverView, strategy_params=None, salt: int = 0
) -> Driver | None:
    """The driver of `spec` for `side`, or None for `external`."""
    if spec.kind == "external":
        return None
    if spec.kind == "scripted" and side == "commander":
        if spec.target == "heuristic":
            return HeuristicDriver(spec)
        return RandomDriver(spec, engine, salt)
    if spec.kind == "scripted":
        strategy = make_strategy(spec.target, strategy_params or {}, engine.config, engine.num_envs)
        return ScriptedDriver(spec, strategy)
    if spec.kind == "policy":
        policy = FrozenPolicy.load(spec.target, engine.device)
        policy.check_fits(engine.config, side)
        return PolicyDriver(side, spec, policy)
    return PoolDriver(side, spec, engine, salt)


__all__ = [
    "Driver",
    "DriverView",
    "HeuristicDriver",
    "PolicyDriver",
    "PoolDriver",
    "RandomDriver",
    "ScriptedDriver",
    "load_strategy_state",
    "make_driver",
    "strategy_state",
]
