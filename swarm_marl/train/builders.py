"""TorchRL TD3 pieces, one short builder each (after TorchRL's sota-implementations/td3).

The learning side's keys live in its group with an agent axis of size 1, e.g.
`("commander", "observation")` (B, 1, D) → `("commander", "action")` (B, 1, 21); every
builder takes `side` (`commander` or `adversary`).
"""

from __future__ import annotations

import logging
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from datetime import timedelta
from typing import Any

import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs import EnvBase
from torchrl.modules import AdditiveGaussianModule
from torchrl.objectives import SoftUpdate, TD3Loss, ValueEstimators

from swarm_marl.cluster import RayConfig, connect, require_ray, use_threads
from swarm_marl.config import ScenarioConfig, load_scenario
from swarm_marl.core.sides import SIDES
from swarm_marl.sides.networks import ActorNetwork, CriticNetwork, ObservationEncoder
from swarm_marl.train.config import AgentConfig, StageConfig
from swarm_marl.train.scenario_mix import ScenarioMixEnv
from swarm_marl.views.torchrl_env import tensordict_from_state, tensordict_state


def side_keys(side: str) -> dict[str, tuple[str, str]]:
    """TensorDict keys of the learning `side`'s group: observation, action, reward, flags."""
    if side not in SIDES:
        raise ValueError(f"side must be one of {SIDES}, got {side!r}")
    names = ("observation", "action", "state_action_value", "reward", "done", "terminated")
    return {name: (side, name) for name in names}


OBSERVATION = side_keys("commander")["observation"]
ACTION = side_keys("commander")["action"]
STATE_ACTION_VALUE = side_keys("commander")["state_action_value"]


def stage_scenario_config(stage: StageConfig) -> ScenarioConfig:
    """The first scenario's config (observation layout and action size are shared)."""
    name = next(iter(stage.scenarios))
    return load_scenario(name, stage.overrides.get(name, []))


def side_specs(side: str, opponent: str | None) -> dict[str, str | None]:
    """Engine driver specs when `side` learns against `opponent` (None: scripted default)."""
    if side == "commander":
        return {"commander": "external", "adversary": opponent}
    return {"commander": opponent, "adversary": "external"}


def make_env(
    stage: StageConfig,
    num_envs: int,
    device: str = "cpu",
    seed: int = 0,
    side: str = "commander",
    opponent: str | None = None,
) -> ScenarioMixEnv:
    """The batched environment of a curriculum stage (a weighted scenario mixture), in
    which `side` acts and `opponent` drives the other side."""
    return ScenarioMixEnv(
        stage.scenarios,
        num_envs,
        device=device,
        overrides=stage.overrides,
        seed=seed,
        **side_specs(side, opponent),
    )


def make_actor(
    agent: AgentConfig, scenario: ScenarioConfig, side: str = "commander"
) -> TensorDictModule:
    net, keys = agent.network, side_keys(side)
    network = ActorNetwork(
        ObservationEncoder(scenario), net.features, net.hidden, scenario.action.action_size
    )
    return TensorDictModule(network, in_keys=[keys["observation"]], out_keys=[keys["action"]])


def make_critic(
    agent: AgentConfig, scenario: ScenarioConfig, side: str = "commander"
) -> TensorDictModule:
    net, keys = agent.network, side_keys(side)
    network = CriticNetwork(
        ObservationEncoder(scenario),
        net.features,
        net.hidden,
        scenario.action.action_size,
        layer_norm=net.critic_layer_norm,
    )
    return TensorDictModule(
        network,
        in_keys=[keys["observation"], keys["action"]],
        out_keys=[keys["state_action_value"]],
    )


def make_loss(
    agent: AgentConfig,
    actor: TensorDictModule,
    critic: TensorDictModule,
    env: EnvBase,
    side: str = "commander",
) -> tuple[TD3Loss, SoftUpdate]:
    """TD3 loss (twin critics, target smoothing, delayed actor) and its target updater."""
    cfg = agent.loss
    loss = TD3Loss(
        actor_network=actor,
        qvalue_network=critic,
        bounds=(-1.0, 1.0),  # the action box; a spec would carry the env's batch shape
        num_qvalue_nets=2,
        policy_noise=cfg.policy_noise,
        noise_clip=cfg.noise_clip,
        loss_function="l2",
    )
    loss.make_value_estimator(ValueEstimators.TD0, gamma=cfg.gamma)
    keys = side_keys(side)
    loss.set_keys(
        action=keys["action"],
        state_action_value=keys["state_action_value"],
        reward=keys["reward"],
        done=keys["done"],
        terminated=keys["terminated"],
    )
    return loss, SoftUpdate(loss, tau=cfg.tau)


def make_exploration(
    agent: AgentConfig, env: EnvBase, side: str = "commander"
) -> AdditiveGaussianModule:
    cfg, action = agent.exploration, side_keys(side)["action"]
    return AdditiveGaussianModule(
        spec=env.full_action_spec[action],
        sigma_init=float(cfg.sigma_init),
        sigma_end=float(cfg.sigma_end),
        annealing_num_steps=cfg.annealing_frames,
        action_key=action,
    )


WEIGHT_SYNC_TIMEOUT = timedelta(minutes=10)
"""How long the learner waits for Ray collector workers to join its weight-sync group."""


def make_collector(
    agent: AgentConfig,
    env: EnvBase,
    policy: TensorDictSequential,
    total_frames: int,
    init_random_frames: int = 0,
    make_env_fn=None,
    ray: RayConfig | None = None,
):
    """A TorchRL collector over the batched env, by `collector.backend`:

    * `direct`: `Collector` stepping `env` in this process (its batch boundary can be saved
      and continued exactly: `collector_state`, `load_collector_state`);
    * `process`: `Collector(backend="process")`, `num_workers` processes of `make_env_fn`;
    * `ray`: `RayCollector`, `num_workers` remote `Collector`s (Ray actors of `worker_cpus`
      CPUs, on the cluster of `ray.address` or a local Ray instance), each stepping its own
      `make_env_fn()` batch; each batch stacks one slice per worker (`(workers, num_envs, T)`)
      and `update_policy_weights_()` pushes the policy's weights to every worker.
    """
    cfg = agent.collector
    # whole batches only (TorchRL warns otherwise)
    total_frames = -(-total_frames // cfg.frames_per_batch) * cfg.frames_per_batch
    if cfg.backend in ("process", "ray") and make_env_fn is None:
        raise ValueError(f"collector.backend={cfg.backend} needs an env factory")
    if cfg.backend == "process":
        return Collector(
            [make_env_fn] * cfg.num_workers,
            policy,
            backend="process",
            num_collectors=cfg.num_workers,
            sync=True,
            frames_per_batch=cfg.frames_per_batch,
            total_frames=total_frames,
            init_random_frames=init_random_frames,
            auto_register_policy_transforms=False,
        )
    if cfg.backend == "ray":
        return _make_ray_collector(
            agent, policy, total_frames, init_random_frames, make_env_fn, ray or RayConfig()
        )
    return Collector(
        env,
        policy,
        frames_per_batch=cfg.frames_per_batch,
        total_frames=total_frames,
        init_random_frames=init_random_frames,
        auto_register_policy_transforms=False,
    )


# ---------------------------------------------------------------------------- collection state
def env_episode_state(env: EnvBase) -> dict[str, Any]:
    """The episodes in progress of a training env (each part of a scenario mixture):
    `SwarmTorchRLEnv.episode_state()` per part."""
    return {"parts": [part.episode_state() for part in _env_parts(env)]}


def load_env_episode_state(env: EnvBase, state: Mapping[str, Any]) -> None:
    """Inverse of `env_episode_state`, into an env built from the same arguments."""
    parts = _env_parts(env)
    if len(parts) != len(state["parts"]):
        raise ValueError(f"episode state of {len(state['parts'])} scenarios, not {len(parts)}")
    for part, saved in zip(parts, state["parts"], strict=True):
        part.load_episode_state(saved)


def _env_parts(env: EnvBase) -> list:
    return list(getattr(env, "parts", None) or [env])


def saves_collection(collector: Any, env: EnvBase) -> bool:
    """Whether `collector_state` can save `collector`: a `direct` collector stepping `env`
    itself in this process (TorchRL's `Collector`, whose carried tensordict and
    trajectory-id pool are its `_carrier` and `_traj_pool`). The `process` and `ray`
    backends step copies of the env in other processes, whose episodes, carried
    observations and torch generators (exploration noise) this process cannot read."""
    return (
        getattr(collector, "env", None) is env
        and hasattr(collector, "_carrier")
        and hasattr(collector, "_traj_pool")
    )


def collector_state(collector: Any, env: EnvBase) -> dict[str, Any] | None:
    """What a `direct` collector carries from one batch to the next, as plain dicts of
    tensors: the env's episodes in progress (`env_episode_state`), the carried
    tensordict (the observation the next step acts on, with its trajectory ids) and the
    next trajectory id. None for a collector `saves_collection` refuses.

    With `load_collector_state` into a new collector of the same env and policy (and
    the global RNG states of the moment of saving), the next batch is the one the saved
    collector would have collected. Frame counts are not part of it: the new collector
    is made for the frames left (`total_frames`, `init_random_frames` less those done).
    """
    if not saves_collection(collector, env):
        return None
    return {
        "env": env_episode_state(env),
        "carrier": tensordict_state(collector._carrier),
        "traj_pool": {k: v.clone() for k, v in collector._traj_pool.state_dict().items()},
    }


def load_collector_state(collector: Any, env: EnvBase, state: Mapping[str, Any]) -> None:
    """Continue `collector_state`'s batch boundary in a freshly made `direct` collector
    over `env` (its construction reset `env`: this overwrites that). A ValueError where
    the state does not fit (the env may be part restored then: rebuild it)."""
    if not saves_collection(collector, env):
        raise ValueError("only a direct collector's state can be restored")
    carrier = tensordict_from_state(state["carrier"])
    if carrier.batch_size != collector._carrier.batch_size:
        raise ValueError(f"carried data of batch {tuple(carrier.batch_size)}")
    if collector._carrier.device is None:
        carrier.clear_device_()
    else:
        carrier = carrier.to(collector._carrier.device)
    load_env_episode_state(env, state["env"])
    collector._carrier = carrier
    collector._traj_pool.load_state_dict(state["traj_pool"])


class SeededWorkerEnv:
    """Env factory of one remote collector: seeds that worker's environments and its torch
    generator (exploration noise) apart from the other workers', and runs it on as many
    threads as the actor reserved CPUs."""

    def __init__(self, make_env_fn, seed: int, threads: int = 1) -> None:
        self.make_env_fn, self.seed, self.threads = make_env_fn, seed, threads

    def __call__(self) -> EnvBase:
        use_threads(self.threads)
        torch.manual_seed(self.seed)
        env = self.make_env_fn()
        env.set_seed(self.seed)
        return env


def _make_ray_collector(
    agent: AgentConfig,
    policy: TensorDictSequential,
    total_frames: int,
    init_random_frames: int,
    make_env_fn,
    ray: RayConfig,
):
    require_ray("collector.backend=ray")
    # after require_ray: TorchRL's distributed collectors need the optional `ray` extra
    from torchrl.collectors.distributed import RayCollector
    from torchrl.weight_update import _ray as ray_weight_sync  # the same optional extra

    # TorchRL 0.15 gives every Ray worker 60 s to join the learner's weight-sync group
    # (a module constant, read when the learner connects); on a loaded machine the
    # workers start slower than that and the run failed with a DistStoreError.
    ray_weight_sync._DIST_TIMEOUT = max(ray_weight_sync._DIST_TIMEOUT, WEIGHT_SYNC_TIMEOUT)

    connect(ray, "collector.backend=ray")
    cfg = agent.collector
    # Worker seeds from the run's torch generator (seeded by the run's seed).
    base = int(torch.randint(0, 2**31 - 1, ()).item())
    threads = max(1, int(cfg.worker_cpus))
    factories = [
        SeededWorkerEnv(make_env_fn, base + 7919 * i, threads) for i in range(cfg.num_workers)
    ]
    collector = RayCollector(
        factories,
        policy,
        collector_class=Collector,
        collector_kwargs={"auto_register_policy_transforms": False},
        remote_configs={"num_cpus": cfg.worker_cpus},
        num_collectors=cfg.num_workers,
        sync=True,
        frames_per_batch=cfg.frames_per_batch,
        total_frames=total_frames,
        init_random_frames=init_random_frames,
    )
    collector.update_policy_weights_(policy)  # the workers start from the learner's weights
    return collector


def check_workers_alive(collector: Any) -> None:
    """Raise Ray's own error at once where a Ray collector worker is dead (killed, out of
    memory), instead of waiting for it in the weight-sync group for up to
    `WEIGHT_SYNC_TIMEOUT`; other collectors have no remote workers and pass."""
    workers = getattr(collector, "remote_collectors", None)
    if workers:
        import ray  # only Ray collectors have remote workers

        ray.get([worker.__ray_ready__.remote() for worker in workers])


def online_batch_size(agent: AgentConfig) -> int:
    """Rows of an update batch drawn from online replay (the rest come from prior data)."""
    size = agent.replay.batch_size
    if agent.prior.source == "none":
        return size
    return size - prior_batch_size(agent)


def prior_batch_size(agent: AgentConfig) -> int:
    """Rows of an update batch drawn from prior data (`prior.ratio` of the batch)."""
    return round(agent.replay.batch_size * agent.prior.ratio) if agent.prior.source != "none" else 0


@contextmanager
def _torchrl_warnings_only() -> Iterator[None]:
    """TorchRL's logger passes only WARNING and above while the block runs (its INFO lines
    go to stdout with ANSI colour codes, into the training logs)."""
    logger = logging.getLogger("torchrl")

    def warnings_only(record: logging.LogRecord) -> bool:
        return record.levelno >= logging.WARNING

    logger.addFilter(warnings_only)
    try:
        yield
    finally:
        logger.removeFilter(warnings_only)


class QuietLazyTensorStorage(LazyTensorStorage):
    """`LazyTensorStorage` without TorchRL's INFO line `Initialized LazyTensorStorage with
    torch.Size([...]) shape` when the first write allocates it; its warnings still show."""

    def _init(self, data: Any) -> Any:
        with _torchrl_warnings_only():
            return super()._init(data)


def make_replay_buffer(agent: AgentConfig, device: str = "cpu") -> TensorDictReplayBuffer:
    return TensorDictReplayBuffer(
        storage=QuietLazyTensorStorage(agent.replay.size, device=device),
        batch_size=online_batch_size(agent),
    )


def make_optimizer(agent: AgentConfig, loss: TD3Loss) -> Mapping[str, torch.optim.Optimizer]:
    cfg = agent.optim
    actor_params = list(loss.actor_network_params.flatten_keys().values())
    critic_params = list(loss.qvalue_network_params.flatten_keys().values())
    return {
        "actor": torch.optim.Adam(actor_params, lr=cfg.actor_lr, weight_decay=cfg.weight_decay),
        "critic": torch.optim.Adam(critic_params, lr=cfg.critic_lr, weight_decay=cfg.weight_decay),
    }
