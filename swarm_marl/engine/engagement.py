"""SwarmEngagement: the one batched engine every environment view runs on.

Two levels of stepping:
* `step(commander_action, adversary_action=None)`: the paper's full decision step -
  decode the group actions into per-unit controls (`control`), then `step_controls`,
  then observe both swarms (`observation`);
* `step_controls(commander_controls, adversary_controls=None)`: clip per-unit controls,
  roll the unicycle model through `substeps` substeps, resolve contacts and leaks
  substep by substep, remove units that left the map, count events, weight rewards
  and decide termination.
All tensors carry a leading batch axis B; there is no Python loop over environments.

Finished environments are not frozen: callers reset them (`reset(env_ids=...)`)
before stepping them again, as the environment adapters do.

`state_dict()` / `load_state_dict()` save and restore the whole per-environment state
between decision steps (units, counters, every random stream, the backend's warm starts
and group memory, the drivers' state), as plain dicts of tensors: an engine built from
the same scenario, batch and drivers continues the episodes in progress exactly as the
saved one would have.

The module is one class of about 600 lines: its methods are the engine API every view,
driver and trainer calls (reset, the two step levels, observation, state save and load);
what differs between backends lives behind `engine.backend.Backend`.
"""

from __future__ import annotations

import hashlib
import json
import random
from collections.abc import Iterable, Mapping, Sequence
from contextlib import AbstractContextManager, nullcontext
from pathlib import Path
from typing import Any

import numpy as np
import torch

from swarm_marl.adversaries import AttackStrategy, EngagementView
from swarm_marl.config import ConfigError, ScenarioConfig, load_scenario
from swarm_marl.core import BatchRandom, SpawnDistribution
from swarm_marl.core.memory import check_memory
from swarm_marl.core.observation_layout import observation_layout, observation_size
from swarm_marl.core.rng import Seed, check_seeds
from swarm_marl.core.sides import SIDES, Side
from swarm_marl.engine.backend import BACKENDS, Backend, choose_backend, make_backend
from swarm_marl.engine.control import DecodedAction
from swarm_marl.engine.observation import copy_tensor, group_block
from swarm_marl.engine.outcome import COUNTER_KEYS, STEP_COUNTERS, StepOutcome
from swarm_marl.engine.rewards import adversary_reward, commander_reward_terms
from swarm_marl.profiling import PhaseTimer
from swarm_marl.sides.drivers import Driver, PoolDriver, ScriptedDriver, make_driver
from swarm_marl.sides.specs import SideSpec, parse_side_spec
from swarm_marl.stats import GaussianMixtureFit

# Salts keep the random streams of different consumers apart under one seed.
_SPAWN_SALT, _ENGAGEMENT_SALT, _ADVERSARY_SALT, _COMMANDER_SALT, _STATS_SALT = 11, 23, 37, 41, 53
_POOL_SALTS = {"commander": 61, "adversary": 67}  # per-side streams of pool draws
_NO_PHASE = nullcontext()
STATE_FORMAT = "swarm_marl.engine_state.v1"
"""Tag of `SwarmEngagement.state_dict()`."""
_DECODED_FIELDS = ("controls", "slots", "group_count", "requested_groups", "means", "stds")


class SwarmEngagement:
    """B engagement environments simulated together in torch.

    Args:
        scenario: bare name (`"paper_s1"`), YAML path, mapping or `ScenarioConfig`.
        num_envs: batch size B.
        device: torch device of every state tensor.
        seed: seed of the first reset; None draws one from the OS.
        overrides: dotted config overrides (`["engagement.kill_probability=0.5"]`).
        adversary: who drives the attackers (see `swarm_marl.sides.policies`): None (the
            scenario's scripted strategy), `"scripted:<name>"`, `"policy:<path>"`,
            `"pool:<folder>"`, or `"external"` (the caller passes its action every step).
        commander: who drives the controlled swarm: `"external"` (default),
            `"policy:<path>"` or `"pool:<folder>"`.
        adversary_strategy: older spelling of `adversary` as a bare strategy name (or
            `"external"`).
        backend: `"numba"` (compiled CPU kernels), `"torch"` (any device) or `"auto"`
            (numba on a CPU); None keeps the scenario's `backend` option (default auto).
    """

    def __init__(
        self,
        scenario: str | Path | Mapping[str, Any] | ScenarioConfig,
        num_envs: int = 1,
        device: torch.device | str = "cpu",
        seed: int | None = None,
        overrides: Iterable[str] | Mapping[str, Any] = (),
        adversary_strategy: str | None = None,
        adversary: str | SideSpec | None = None,
        commander: str | SideSpec = "external",
        backend: str | None = None,
    ) -> None:
        if not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive int, got {num_envs!r}")
        self.config = load_scenario(scenario, overrides)
        if backend is not None:
            self.config = load_scenario(self.config, {"backend": backend})
        self.num_envs = num_envs
        self.device = torch.device(device)
        cfg = self.config
        self.backend = choose_backend(cfg, self.device)
        """`"numba"` (compiled CPU kernels) or `"torch"`: who runs the decision step."""
        # before any (B, N) tensor exists; numba's contact search has no dense pair pass
        check_memory(cfg, num_envs, self.device, dense_pairs=BACKENDS[self.backend].dense_pairs)
        self.sides: dict[str, Side] = {
            name: Side(
                name,
                SpawnDistribution(getattr(cfg, name), cfg.dynamics, cfg.map, self.device),
                BatchRandom(num_envs, self.device, salt=salt),
                num_envs,
            )
            for name, salt in (("commander", _COMMANDER_SALT), ("adversary", _ADVERSARY_SALT))
        }
        """Each swarm's units (state, alive mask), spawn distribution and decoding stream."""
        self.asset = torch.tensor(cfg.asset.position, device=self.device)

        self.timer = PhaseTimer(enabled=False)
        """Set `timer.enabled = True` to account step time per phase (benchmarks)."""
        specs = {
            "commander": parse_side_spec(commander, "commander"),
            "adversary": self._adversary_spec(adversary, adversary_strategy),
        }
        self.specs: dict[str, SideSpec] = specs
        """Who drives each side (`str(spec)` gives the spec text back)."""

        self.spawn_rng = BatchRandom(num_envs, self.device, salt=_SPAWN_SALT)
        self.engagement_rng = BatchRandom(num_envs, self.device, salt=_ENGAGEMENT_SALT)
        self.stats_rng = BatchRandom(num_envs, self.device, salt=_STATS_SALT)
        self._backend: Backend = make_backend(
            self.backend, cfg, num_envs, self.device, self.stats_rng, self.timer
        )
        self.observer = self._backend.observer
        self.group_controller = self._backend.group_controller
        self.observation_size = observation_size(cfg)
        self.action_size = cfg.action.action_size
        self.last_decoded: dict[str, DecodedAction] = {}
        self._groups_part = observation_layout(self.config).get("own_groups")
        self.last_observations: dict[str, torch.Tensor] = {}
        strategy = cfg.adversary.strategy
        self.drivers: dict[str, Driver | None] = {
            side: make_driver(
                side,
                spec,
                self,
                strategy_params=strategy.params if spec.target == strategy.name else {},
                salt=_POOL_SALTS[side],
            )
            for side, spec in specs.items()
        }
        """The driver of each side the caller does not act for (None: external)."""
        commander_external = self.drivers["commander"] is None
        self.use_fused_step = commander_external and self._backend.fuses(self.strategy)
        """Whether `step` runs as one fused call of the backend (same outcome, draws and
        state as the phases one by one); set False to run the phases one by one."""

        self.step_count = torch.zeros(num_envs, dtype=torch.int64, device=self.device)
        self.episode_totals = {
            key: torch.zeros(num_envs, dtype=torch.int64, device=self.device)
            for key in COUNTER_KEYS
        }
        self.reset(seed=random.SystemRandom().randrange(2**31) if seed is None else seed)

    # ------------------------------------------------------------------ state access
    def _adversary_spec(
        self, adversary: str | SideSpec | None, adversary_strategy: str | None
    ) -> SideSpec:
        if adversary is not None and adversary_strategy is not None:
            raise ConfigError("adversary: give `adversary` or `adversary_strategy`, not both")
        if adversary is None and adversary_strategy not in (None, "external"):
            adversary = f"scripted:{adversary_strategy}"
        elif adversary is None:
            adversary = adversary_strategy or f"scripted:{self.config.adversary.strategy.name}"
        return parse_side_spec(adversary, "adversary")

    @property
    def random_streams(self) -> tuple[BatchRandom, ...]:
        own = tuple(s for d in self.drivers.values() if d is not None for s in d.streams())
        return (
            self.spawn_rng,
            self.engagement_rng,
            self.sides["adversary"].rng,
            self.sides["commander"].rng,
            self.stats_rng,
            *own,
        )

    @property
    def external_sides(self) -> tuple[str, ...]:
        """Sides whose action the caller passes to `step` (their drivers are None)."""
        return tuple(side for side in SIDES if self.drivers[side] is None)

    @property
    def strategy(self) -> AttackStrategy | None:
        """The adversary's scripted strategy, when a single one drives it."""
        driver = self.drivers["adversary"]
        return driver.strategy if isinstance(driver, ScriptedDriver) else None

    @property
    def time(self) -> torch.Tensor:
        """(B,) seconds since each episode began."""
        return self._backend.elapsed(self.step_count, self.config.dynamics.decision_dt)

    # One swarm's fields under their older names (the sides own them).
    commander_state = Side.field("commander", "state")
    adversary_state = Side.field("adversary", "state")
    commander_alive = Side.field("commander", "alive")
    adversary_alive = Side.field("adversary", "alive")
    commander_rng = Side.field("commander", "rng", settable=False)
    adversary_rng = Side.field("adversary", "rng", settable=False)
    commander_spawn = Side.field("commander", "spawn", settable=False)
    adversary_spawn = Side.field("adversary", "spawn", settable=False)
    num_commander_units = Side.field("commander", "num_units", settable=False)
    num_adversary_units = Side.field("adversary", "num_units", settable=False)

    def latest_fit(self, side: str) -> GaussianMixtureFit | None:
        """`side`'s mixture fit behind the latest observation (None before any)."""
        summary = self.observer.latest.get(side)
        return None if summary is None else summary.fit

    def groups(self, side: str) -> DecodedAction | None:
        """`side`'s latest decoded group action (None before its first decode)."""
        return self.last_decoded.get(side)

    def adversary_view(self) -> EngagementView:
        """The batched state as a scripted strategy sees it."""
        return EngagementView(
            own=self.adversary_state,
            own_alive=self.adversary_alive,
            opponent=self.commander_state,
            opponent_alive=self.commander_alive,
            asset=self.asset,
            time=self.time,
            group_id=self.adversary_spawn.group_id,
            limits=self.config.dynamics,
            backend=self.backend,
        )

    def _env_ids(self, env_ids: torch.Tensor | Sequence[int] | None) -> torch.Tensor:
        if env_ids is None:
            return torch.arange(self.num_envs, device=self.device)
        ids = torch.as_tensor(env_ids, device=self.device).flatten()
        if ids.dtype == torch.bool:
            ids = torch.nonzero(ids).squeeze(-1)
        ids = ids.to(torch.int64)
        if ids.numel() and (ids.min() < 0 or ids.max() >= self.num_envs):
            raise ValueError(f"env_ids must lie in 0..{self.num_envs - 1}, got {ids.tolist()}")
        return ids

    # ------------------------------------------------------------------ reset / step
    def reset(
        self,
        seed: Seed | Sequence[Seed] | None = None,
        env_ids: torch.Tensor | Sequence[int] | None = None,
    ) -> None:
        """Respawn environments `env_ids` (all by default).

        `seed`: one seed seeds environment i from (seed, i), so the same seed gives the same
        episode whatever the batch size; a sequence gives one seed per listed environment;
        None continues each environment's random streams (a new, different episode). A
        seed is an integer in [0, 2**64) (`swarm_marl.core.rng.check_seed`); a bad one
        raises before anything changes.
        """
        ids = self._env_ids(env_ids)
        if seed is not None:
            seed = check_seeds(seed)
        if ids.numel() == 0:
            return
        if seed is not None:
            for stream in self.random_streams:
                stream.seed(seed, ids)
        for side in self.sides.values():  # commander first: the spawn stream's draw order
            side.respawn(self.spawn_rng, ids)
        self.step_count[ids] = 0
        for total in self.episode_totals.values():
            total[ids] = 0
        self.observer.reset(ids)
        self.group_controller.forget(ids)
        for driver in self.drivers.values():
            if driver is not None:
                driver.reset(self, ids)

    def scripted_adversary_controls(self) -> torch.Tensor:
        """(B, Na, 2) controls from the adversary's driver for the current state."""
        driver = self.drivers["adversary"]
        if driver is None:
            raise RuntimeError("adversary is external: pass adversary_controls to step_controls")
        return driver.step(self)[0]

    def _check_controls(self, name: str, controls: torch.Tensor, num_units: int) -> torch.Tensor:
        expected = (self.num_envs, num_units, 2)
        if not isinstance(controls, torch.Tensor):
            raise TypeError(f"{name} must be a torch.Tensor of shape {expected}")
        if tuple(controls.shape) != expected:
            raise ValueError(
                f"{name} must have shape {expected} (B, N, [u_v, u_ω]), got {tuple(controls.shape)}"
            )
        controls = controls.to(device=self.device, dtype=torch.float32)
        finite = np.isfinite(controls.numpy()).all() if self.device.type == "cpu" else None
        if not (finite if finite is not None else bool(torch.isfinite(controls).all())):
            raise ValueError(f"{name} contains NaN or inf")
        return controls

    def step_controls(
        self, commander_controls: torch.Tensor, adversary_controls: torch.Tensor | None = None
    ) -> StepOutcome:
        """Advance every environment one decision step under per-unit controls.

        commander_controls (B, Nc, 2) and adversary_controls (B, Na, 2) are `[u_v, u_ω]`
        accelerations held for the decision step, clipped to the control bounds. Without
        `adversary_controls` the scripted strategy supplies them.
        """
        commander_controls = self._check_controls(
            "commander_controls", commander_controls, self.num_commander_units
        )
        if adversary_controls is None:
            adversary_controls = self.scripted_adversary_controls()
        adversary_controls = self._check_controls(
            "adversary_controls", adversary_controls, self.num_adversary_units
        )
        return self._advance(commander_controls, adversary_controls)

    def _phase(self, name: str) -> AbstractContextManager:
        """`timer.phase(name)`, or a shared no-op context while the timer is off (the
        generator-based context costs microseconds, a fair share of a B = 1 step)."""
        return self.timer.phase(name) if self.timer.enabled else _NO_PHASE

    def _advance(
        self, commander_controls: torch.Tensor, adversary_controls: torch.Tensor
    ) -> StepOutcome:
        """`step_controls` on controls known to be valid (B, N, 2) float32 tensors."""
        controls = {"commander": commander_controls, "adversary": adversary_controls}
        events = self._backend.simulate(self.sides, controls, self.engagement_rng)  # timed by phase
        with self._phase("bookkeeping"):
            return self._score(events)

    def _score(self, events: dict[str, Any]) -> StepOutcome:
        """Count a simulated step's (B,) events, weight rewards and end episodes, on the
        backend's arrays (numba: numpy views of the engine's CPU tensors, a tenth of the
        per-op cost of torch at small B)."""
        backend = self._backend
        step_count = backend.array("step_count", self.step_count)
        step_count += 1
        counters = dict(events)
        destroyed, expended = events["commander_destroyed"], events["commander_expended"]
        counters["lost"] = destroyed + expended + events["commander_exited"]
        for key in COUNTER_KEYS:
            total = backend.array(key, self.episode_totals[key])
            total += counters[key]
        for name, side in self.sides.items():
            counters[f"{name}_alive"] = backend.array(f"{name}.alive", side.alive).sum(1)
        return self._outcome(counters)

    def _outcome(self, counters: dict[str, Any]) -> StepOutcome:
        """Weight a counted step's rewards and end episodes (`STEP_COUNTERS` in, (B,) each)."""
        cfg, backend = self.config, self._backend
        step_count = backend.array("step_count", self.step_count)
        terms = commander_reward_terms(counters, cfg.reward)
        reward = sum(terms.values())
        terminated = (counters["adversary_alive"] == 0) | (counters["commander_alive"] == 0)
        truncated = (step_count >= cfg.max_cycles) & ~terminated
        adversary = adversary_reward(counters, reward, cfg.adversary_reward)
        return StepOutcome(
            reward=backend.tensor(reward),
            adversary_reward=backend.tensor(adversary),
            reward_terms=backend.tensors(terms),
            terminated=backend.tensor(terminated),
            truncated=backend.tensor(truncated),
            counters=backend.tensors(counters),
        )

    # ------------------------------------------------------------------ high level
    @property
    def external_adversary(self) -> bool:
        return self.drivers["adversary"] is None

    def observe(
        self, env_ids: torch.Tensor | Sequence[int] | None = None
    ) -> dict[str, torch.Tensor]:
        """(B, D) float32 observations of both sides for the current state.

        `env_ids`: only these environments changed since the last observation (a partial
        reset); the others' mixture fits are reused instead of refitted.
        """
        only = None
        if env_ids is not None and self.last_observations:
            only = self._env_ids(env_ids)
        time_left = self._time_left()
        commander, adversary = self.sides["commander"], self.sides["adversary"]
        self.last_observations = self.observer.observe(
            (commander.state, commander.alive),
            (adversary.state, adversary.alive),
            time_left,
            only=only,
        )
        self._write_groups(self.last_observations, self.last_decoded)
        return self.last_observations

    def _write_groups(
        self, observations: dict[str, torch.Tensor], decoded: Mapping[str, DecodedAction]
    ) -> None:
        """Fill each side's `own_groups` part (`observation.groups`) in place: the groups
        of its last decoded action, zeros where it has none in this episode yet."""
        where = self._groups_part
        if where is None:
            return
        started = (self.step_count > 0)[:, None]  # a decode since the episode began
        for side, vector in observations.items():
            side_decoded = decoded.get(side)
            if side_decoded is None:
                vector[:, where] = 0.0
                continue
            units = self.sides[side]
            block = group_block(self.config, units.state, units.alive, side_decoded.slots)
            vector[:, where] = torch.where(started, block, 0.0).to(vector.dtype)

    def _time_left(self) -> Any:
        """(B,) float32 fraction of the episode's decision steps left."""
        return self._backend.time_left(self.step_count, self.config.max_cycles)

    def _check_action(self, side: str, action: Any) -> torch.Tensor:
        """`control.check_action` (the backend's, which may take a faster path)."""
        return self._backend.check_action(side, action, self.num_envs, self.action_size)

    def decode(self, side: str, action: torch.Tensor) -> DecodedAction:
        """Turn one side's (B, 1+4G) action into per-unit controls (see `control`)."""
        return self._decode_checked(side, self._check_action(side, action))

    def _decode_checked(self, side: str, action: torch.Tensor) -> DecodedAction:
        units = self.sides[side]
        return self.group_controller.decode(action, units.state, units.alive, units.rng, side=side)

    def step(
        self,
        commander_action: torch.Tensor | None = None,
        adversary_action: torch.Tensor | None = None,
    ) -> StepOutcome:
        """One full decision step from high-level actions (paper Algorithm 1).

        Decodes each external side's action into per-unit controls (a driven side's
        driver acts instead, and an action given for it is ignored), advances the
        simulation, and observes the new state. Every external action is checked before
        anything changes.
        """
        given = {"commander": commander_action, "adversary": adversary_action}
        checked: dict[str, torch.Tensor] = {}
        for side in self.external_sides:
            if given[side] is None:
                raise ValueError(f"{side} is external: pass {side}_action to step")
            checked[side] = self._check_action(side, given[side])
        if self.use_fused_step and not self.timer.enabled:  # the timer needs phases
            return self._step_fused(checked["commander"])
        decoded: dict[str, DecodedAction] = {}
        controls: dict[str, torch.Tensor] = {}
        for side, action in checked.items():
            decoded[side] = self._decode_checked(side, action)
            controls[side] = decoded[side].controls
        for side, driver in self.drivers.items():
            if driver is None:
                continue
            controls[side], side_decoded = driver.step(self)
            if side_decoded is not None:
                decoded[side] = side_decoded
            if side_decoded is None or isinstance(driver, PoolDriver):
                # scripted (user-written) strategies' controls; decoded ones are valid
                name = f"{side} controls from {driver.spec}"
                controls[side] = self._check_controls(
                    name, controls[side], self.sides[side].num_units
                )
        outcome = self._advance(controls["commander"], controls["adversary"])
        self.last_decoded = decoded
        with self._phase("observation"):
            outcome.observations = self.observe()
        outcome.decoded = decoded
        return outcome

    def _step_fused(self, commander_action: torch.Tensor) -> StepOutcome:
        """`step` in one backend call: the same outcome, draws and state."""
        decoded, counters, observations = self._backend.step_fused(
            commander_action, self.sides, self.engagement_rng, self.step_count, self.episode_totals
        )
        outcome = self._outcome(counters)
        outcome.decoded = self.last_decoded = {"commander": decoded}
        self._write_groups(observations, self.last_decoded)
        self.last_observations = outcome.observations = observations
        return outcome

    def zero_controls(self, side: str = "commander") -> torch.Tensor:
        """(B, N, 2) zero controls for `side` (units keep their speed and turn rate)."""
        return torch.zeros(self.num_envs, self.sides[side].num_units, 2, device=self.device)

    # ------------------------------------------------------------------ for the views
    def clear_decoded(self) -> None:
        """Forget every side's latest decoded group action (`groups(side)` is None again).

        For a view's full reset; a partial reset keeps the other environments' groups.
        """
        self.last_decoded = {}

    def group_warm_start(
        self, side: str, k: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor | None, torch.Tensor | None]:
        """What `side`'s next decode would cluster its units with into (B,) `k` groups.

        Returns the (B, N, D) k-means features of its units and the decoder's warm start
        `(init, warm)` (`GroupController.warm_start`; None, None where it starts cold),
        so a caller can predict the groups the decoder will form.
        """
        units = self.sides[side]
        features = self.group_controller.features(units.state)
        init, warm = self.group_controller.warm_start(side, k, features, units.alive)
        return features, init, warm

    def step_state(self) -> dict[str, Any]:
        """Everything a decision step changes per environment, as (B, ...) tensors.

        Units (state, alive) per side, step counts, episode totals, random stream
        states, and what observations, pictures and infos show: the last observations,
        decoded actions and mixture fits (with the observer's warm starts). Not the
        decoders' group memory nor strategy memory (`state_dict` holds everything). The
        tensors are the engine's own (except the stream states): copy them to keep
        them. `load_step_state` puts a (possibly row-merged) copy back.
        """
        return {
            "sides": {name: {"state": s.state, "alive": s.alive} for name, s in self.sides.items()},
            "step_count": self.step_count,
            "episode_totals": dict(self.episode_totals),
            "random": [stream.get_state() for stream in self.random_streams],
            "last_observations": dict(self.last_observations),
            "last_decoded": dict(self.last_decoded),
            "latest": dict(self.observer.latest),
            "previous": dict(self.observer.previous),
        }

    def load_step_state(self, saved: Mapping[str, Any]) -> None:
        """Set what `step_state` returned (the same structure) as the engine's state."""
        for name, units in saved["sides"].items():
            self.sides[name].state = units["state"]
            self.sides[name].alive = units["alive"]
        self.step_count = saved["step_count"]
        self.episode_totals = saved["episode_totals"]
        for stream, state in zip(self.random_streams, saved["random"], strict=True):
            stream.set_state(state)
        self.last_observations = saved["last_observations"]
        self.last_decoded = saved["last_decoded"]
        self.observer.latest = saved["latest"]
        self.observer.previous = saved["previous"]

    # ------------------------------------------------------------------ save / restore
    def _named_streams(self) -> dict[str, BatchRandom]:
        """The engine's own random streams by name (a pool driver saves its own)."""
        return {
            "spawn": self.spawn_rng,
            "engagement": self.engagement_rng,
            "adversary": self.sides["adversary"].rng,
            "commander": self.sides["commander"].rng,
            "stats": self.stats_rng,
        }

    def config_hash(self) -> str:
        """sha256 of the resolved scenario config (a state loads into the same config)."""
        text = json.dumps(self.config.model_dump(mode="json"), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()

    def state_dict(self) -> dict[str, Any]:
        """Everything that decides how the episodes in progress continue, as copies in
        plain dicts of tensors, numbers and strings (weights-only loadable): units, step
        counts, episode totals, every random stream, the last observations and decoded
        actions, the backend's state (`Backend.state_dict`: observer warm starts, group
        memory) and each driver's (`Driver.state_dict`: pool members, strategy memory).

        Unlike `step_state` (rows of one step, for views freezing finished
        environments) this is the complete state; `load_state_dict` restores it.
        """
        return {
            "format": STATE_FORMAT,
            "backend": self.backend,
            "num_envs": self.num_envs,
            "config_sha256": self.config_hash(),
            "sides": {
                name: {"state": copy_tensor(side.state), "alive": copy_tensor(side.alive)}
                for name, side in self.sides.items()
            },
            "step_count": copy_tensor(self.step_count),
            "episode_totals": {k: copy_tensor(v) for k, v in self.episode_totals.items()},
            "random": {name: s.get_state() for name, s in self._named_streams().items()},
            "last_observations": {k: copy_tensor(v) for k, v in self.last_observations.items()},
            "last_decoded": {
                side: {name: copy_tensor(getattr(decoded, name)) for name in _DECODED_FIELDS}
                for side, decoded in self.last_decoded.items()
            },
            "backend_state": self._backend.state_dict(),
            "drivers": {
                side: driver.state_dict()
                for side, driver in self.drivers.items()
                if driver is not None
            },
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Set what `state_dict` returned as this engine's state.

        The engine must have the saved one's scenario config, batch size, backend and
        drivers (a pool of the same members); anything else is a ValueError raised
        before the engine changes, except for a driver state that does not fit, which is
        found while loading (the engine is then part restored: rebuild it).
        """
        if state.get("format") != STATE_FORMAT:
            raise ValueError(f"not an engine state (format {state.get('format')!r})")
        expected = {
            "backend": self.backend,
            "num_envs": self.num_envs,
            "config_sha256": self.config_hash(),
        }
        for key, value in expected.items():
            if state[key] != value:
                raise ValueError(f"engine state of {key} {state[key]!r}, this engine has {value!r}")
        drivers = {side for side, driver in self.drivers.items() if driver is not None}
        if set(state["drivers"]) != drivers:
            found, wanted = sorted(state["drivers"]), sorted(drivers)
            raise ValueError(f"engine state has drivers for {found}, this engine for {wanted}")
        for name, side in self.sides.items():
            shape = tuple(state["sides"][name]["state"].shape)
            if shape != tuple(side.state.shape):
                raise ValueError(f"{name}: units of shape {shape}, this engine's are not")
        state = _copy_to(state, self.device)  # copies: the engine updates its tensors in place
        for name, side in self.sides.items():
            side.state, side.alive = state["sides"][name]["state"], state["sides"][name]["alive"]
        self.step_count.copy_(state["step_count"])  # in place: the numba glue holds views
        for key, total in self.episode_totals.items():
            total.copy_(state["episode_totals"][key])
        for name, stream in self._named_streams().items():
            stream.set_state(state["random"][name])
        self.last_observations = dict(state["last_observations"])
        self.last_decoded = {
            side: DecodedAction(**fields) for side, fields in state["last_decoded"].items()
        }
        self._backend.load_state_dict(state["backend_state"])
        for side, saved in state["drivers"].items():
            self.drivers[side].load_state_dict(saved)


def _copy_to(value: Any, device: torch.device) -> Any:
    """`value` (nested dicts and lists) with every tensor a contiguous copy on `device`."""
    if isinstance(value, torch.Tensor):
        return copy_tensor(value.to(device))
    if isinstance(value, Mapping):
        return {key: _copy_to(item, device) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [_copy_to(item, device) for item in value]
    return value


__all__ = [
    "COUNTER_KEYS",
    "STATE_FORMAT",
    "STEP_COUNTERS",
    "StepOutcome",
    "SwarmEngagement",
    "choose_backend",
]
