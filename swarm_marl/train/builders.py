"""TorchRL TD3 pieces, one short builder each (after TorchRL's sota-implementations/td3).

The commander's keys live in the `commander` group with an agent axis of size 1:
`("commander", "observation")` (B, 1, D) → `("commander", "action")` (B, 1, 21).
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence

import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs import EnvBase
from torchrl.modules import AdditiveGaussianModule
from torchrl.objectives import SoftUpdate, TD3Loss, ValueEstimators

from swarm_marl.config import ScenarioConfig, load_scenario
from swarm_marl.observation import observation_size
from swarm_marl.train.config import AgentConfig, StageConfig
from swarm_marl.train.mixture import ScenarioMixtureEnv

OBSERVATION = ("commander", "observation")
ACTION = ("commander", "action")
STATE_ACTION_VALUE = ("commander", "state_action_value")


class ObservationEncoder(nn.Module):
    """Fixed rescaling of the observation so every feature is of order one.

    Means (normalised positions in about [-0.6, 0.6]) are doubled; covariance entries
    (variances of order 1e-4) become signed square roots (a standard-deviation scale)
    times 4; weights, fractions, time and motion (already in [-1, 1]) are kept. No
    learned statistics, so nothing to fit before training and nothing to get out of date
    between curriculum stages.
    """

    def __init__(self, config: ScenarioConfig) -> None:
        super().__init__()
        k = config.observation.n_components
        size = observation_size(config)
        is_cov = torch.zeros(size, dtype=torch.bool)
        scale = torch.ones(size)
        for block in range(2 * k):
            start = 6 * block
            scale[start : start + 2] = 2.0
            is_cov[start + 2 : start + 6] = True
            scale[start + 2 : start + 6] = 4.0
        self.register_buffer("is_cov", is_cov)
        self.register_buffer("scale", scale)
        self.size = size

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        signed_root = torch.sign(observation) * torch.sqrt(observation.abs() + 1e-12)
        return torch.where(self.is_cov, signed_root, observation) * self.scale


def _mlp(sizes: Sequence[int], out: int, activation=nn.ReLU) -> nn.Sequential:
    layers: list[nn.Module] = []
    for a, b in itertools.pairwise(sizes):
        layers += [nn.Linear(a, b), activation()]
    layers.append(nn.Linear(sizes[-1], out))
    return nn.Sequential(*layers)


class ActorNetwork(nn.Module):
    """Observation → feature extractor → hidden layers → tanh action in [-1, 1]."""

    def __init__(self, encoder: ObservationEncoder, agent: AgentConfig, action_size: int):
        super().__init__()
        net = agent.network
        self.encoder = encoder
        self.body = _mlp([encoder.size, net.features, *net.hidden], action_size)
        with torch.no_grad():  # start near the centre of the action box
            self.body[-1].weight.mul_(0.1)
            self.body[-1].bias.zero_()

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.body(self.encoder(observation)))


class CriticNetwork(nn.Module):
    """Q(observation, action): observation features, then with the action, hidden layers."""

    def __init__(self, encoder: ObservationEncoder, agent: AgentConfig, action_size: int):
        super().__init__()
        net = agent.network
        self.encoder = encoder
        self.features = nn.Sequential(nn.Linear(encoder.size, net.features), nn.ReLU())
        self.head = _mlp([net.features + action_size, *net.hidden], 1)

    def forward(self, observation: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        features = self.features(self.encoder(observation))
        return self.head(torch.cat([features, action], dim=-1))


def stage_scenario_config(stage: StageConfig) -> ScenarioConfig:
    """The first scenario's config (observation layout and action size are shared)."""
    name = next(iter(stage.scenarios))
    return load_scenario(name, stage.overrides.get(name, []))


def make_env(
    stage: StageConfig, num_envs: int, device: str = "cpu", seed: int = 0
) -> ScenarioMixtureEnv:
    """The batched environment of a curriculum stage (a weighted scenario mixture)."""
    return ScenarioMixtureEnv(
        stage.scenarios, num_envs, device=device, overrides=stage.overrides, seed=seed
    )


def make_actor(agent: AgentConfig, scenario: ScenarioConfig) -> TensorDictModule:
    network = ActorNetwork(ObservationEncoder(scenario), agent, scenario.action.action_size)
    return TensorDictModule(network, in_keys=[OBSERVATION], out_keys=[ACTION])


def make_critic(agent: AgentConfig, scenario: ScenarioConfig) -> TensorDictModule:
    network = CriticNetwork(ObservationEncoder(scenario), agent, scenario.action.action_size)
    return TensorDictModule(network, in_keys=[OBSERVATION, ACTION], out_keys=[STATE_ACTION_VALUE])


def make_loss(
    agent: AgentConfig, actor: TensorDictModule, critic: TensorDictModule, env: EnvBase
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
    loss.set_keys(
        action=ACTION,
        state_action_value=STATE_ACTION_VALUE,
        reward=("commander", "reward"),
        done=("commander", "done"),
        terminated=("commander", "terminated"),
    )
    return loss, SoftUpdate(loss, tau=cfg.tau)


def make_exploration(agent: AgentConfig, env: EnvBase) -> AdditiveGaussianModule:
    cfg = agent.exploration
    return AdditiveGaussianModule(
        spec=env.full_action_spec[ACTION],
        sigma_init=float(cfg.sigma_init),
        sigma_end=float(cfg.sigma_end),
        annealing_num_steps=cfg.annealing_frames,
        action_key=ACTION,
    )


def make_collector(
    agent: AgentConfig,
    env: EnvBase,
    policy: TensorDictSequential,
    total_frames: int,
    init_random_frames: int = 0,
    make_env_fn=None,
) -> Collector:
    """TorchRL `Collector` over the batched env (or `num_collectors` processes)."""
    cfg = agent.collector
    # whole batches only (TorchRL warns otherwise)
    total_frames = -(-total_frames // cfg.frames_per_batch) * cfg.frames_per_batch
    if cfg.backend == "process":
        if make_env_fn is None:
            raise ValueError("collector.backend=process needs an env factory")
        return Collector(
            [make_env_fn] * cfg.num_collectors,
            policy,
            backend="process",
            num_collectors=cfg.num_collectors,
            sync=True,
            frames_per_batch=cfg.frames_per_batch,
            total_frames=total_frames,
            init_random_frames=init_random_frames,
            auto_register_policy_transforms=False,
        )
    return Collector(
        env,
        policy,
        frames_per_batch=cfg.frames_per_batch,
        total_frames=total_frames,
        init_random_frames=init_random_frames,
        auto_register_policy_transforms=False,
    )


def make_replay_buffer(agent: AgentConfig, device: str = "cpu") -> TensorDictReplayBuffer:
    cfg = agent.replay
    return TensorDictReplayBuffer(
        storage=LazyTensorStorage(cfg.size, device=device), batch_size=cfg.batch_size
    )


def make_optimizer(agent: AgentConfig, loss: TD3Loss) -> Mapping[str, torch.optim.Optimizer]:
    cfg = agent.optim
    actor_params = list(loss.actor_network_params.flatten_keys().values())
    critic_params = list(loss.qvalue_network_params.flatten_keys().values())
    return {
        "actor": torch.optim.Adam(actor_params, lr=cfg.actor_lr, weight_decay=cfg.weight_decay),
        "critic": torch.optim.Adam(critic_params, lr=cfg.critic_lr, weight_decay=cfg.weight_decay),
    }
