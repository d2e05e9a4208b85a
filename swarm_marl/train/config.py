"""Training configuration: agent presets (`agents/`), curricula (`curricula/`), run options.

Each field has a one-line meaning; all are validated (unknown keys, wrong types and
out-of-range values are errors naming the key). `--set key=value` overrides address
the merged run config: `total_frames=20000`, `agent.optim.actor_lr=3e-4`, ...
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated, Any, Literal

import torch
from pydantic import Field, field_validator, model_validator

from swarm_marl.cluster import RayConfig
from swarm_marl.config.loading import (
    ConfigError,
    apply_overrides,
    load_scenario,
    not_found_message,
    read_yaml,
    validate_config,
)
from swarm_marl.config.schema import (
    Name,
    PositiveFloat,
    PositiveInt,
    Probability,
    Section,
    safe_name,
)
from swarm_marl.core.memory import MEMORY_LIMIT_ENV, memory_limit_bytes
from swarm_marl.core.observation_layout import observation_size
from swarm_marl.core.rng import RUN_SEED_LIMIT
from swarm_marl.paths import available_names, resolve_config_path
from swarm_marl.sides.policy_files import CheckpointError, load_policy_file
from swarm_marl.sides.specs import parse_side_spec


class NetworkConfig(Section):
    features: PositiveInt = 1024
    """Width of the feature extractor (paper: 1024)."""
    hidden: Annotated[list[PositiveInt], Field(min_length=1)] = Field(
        default_factory=lambda: [500, 300, 100]
    )
    """Hidden layers after the extractor (paper: 500-300-100), actor and critics alike."""
    critic_layer_norm: bool = False
    """LayerNorm before each ReLU of the critics (not in the paper; policy files unchanged)."""


class OptimConfig(Section):
    actor_lr: PositiveFloat = 3e-4
    critic_lr: PositiveFloat = 3e-4
    weight_decay: Annotated[float, Field(ge=0)] = 0.0
    grad_clip: PositiveFloat = 10.0


class LossConfig(Section):
    gamma: Probability = 0.98
    tau: Probability = 0.005
    """Soft target update rate (target ← (1 - tau)·target + tau·online)."""
    policy_noise: Annotated[float, Field(ge=0)] = 0.2
    noise_clip: Annotated[float, Field(ge=0)] = 0.5
    policy_delay: PositiveInt = 2
    """Actor (and target) updates once per this many critic updates."""
    reward_scale: PositiveFloat = 0.1
    """Rewards are multiplied by this before storage (keeps Q and its gradients moderate)."""
    n_step: PositiveInt = 1
    """Critic targets from n-step returns (1: TD3's one-step targets); see
    `swarm_marl.train.transitions`."""


class ExplorationConfig(Section):
    sigma_init: Annotated[float, Field(ge=0)] = 0.4
    sigma_end: Annotated[float, Field(ge=0)] = 0.05
    annealing_frames: PositiveInt = 100_000


class ReplayConfig(Section):
    size: PositiveInt = 200_000
    batch_size: PositiveInt = 256


class CollectorConfig(Section):
    num_envs: PositiveInt = 32
    """Environments stepped together in the batched engine."""
    frames_per_batch: PositiveInt = 256
    init_random_frames: Annotated[int, Field(ge=0)] = 2_048
    updates_per_batch: PositiveInt = 64
    """Gradient steps (critic) after each collected batch."""
    backend: Literal["direct", "process", "ray"] = "direct"
    """`direct`: one `Collector` in this process; `process`: a multi-process `Collector` with
    `num_workers` processes; `ray`: TorchRL's `RayCollector` with `num_workers` remote collectors
    (Ray actors, anywhere in the cluster of `ray.address`), weights pushed after every update."""
    num_workers: PositiveInt = 1
    """Collector workers (processes or Ray actors), each stepping its own `num_envs` environments
    (`process`, `ray`; `direct` ignores it)."""
    worker_cpus: PositiveFloat = 1.0
    """CPUs each Ray collector actor reserves (`ray` only)."""

    @model_validator(mode="before")
    @classmethod
    def _old_name(cls, data: Any) -> Any:
        # Configs and checkpoints written before the Ray backend call it num_collectors.
        if isinstance(data, dict) and "num_collectors" in data and "num_workers" not in data:
            data = {**data, "num_workers": data["num_collectors"]}
            del data["num_collectors"]
        return data

    @model_validator(mode="after")
    def _whole_batches_per_worker(self) -> CollectorConfig:
        if self.backend == "ray" and self.frames_per_batch % (self.num_workers * self.num_envs):
            raise ValueError(
                f"frames_per_batch ({self.frames_per_batch}) must be a multiple of "
                f"num_workers x num_envs ({self.num_workers} x {self.num_envs}) with the ray "
                "backend: every worker collects the same whole number of steps per batch"
            )
        return self


def _check_prior_side(source: str, side: str) -> None:
    """The prior's policy must act for the learning side (the heuristic: the commander)."""
    if source == "heuristic" and side != "commander":
        raise ValueError(
            "agent.prior.source='heuristic' is the commander's heuristic; use "
            "agent.prior.source=none or policy:<an adversary policy> when the adversary learns"
        )
    if source.startswith("policy:"):
        try:
            policy_side = load_policy_file(source.partition(":")[2])["side"]
        except CheckpointError as exc:
            raise ValueError(f"agent.prior.source: {exc}") from None
        if policy_side != side:
            raise ValueError(
                f"agent.prior.source: {source!r} is a policy of the {policy_side}, and the "
                f"{side} learns (the prior must act for the learning side)"
            )


class PriorConfig(Section):
    """Prior data from a reference policy (see `train/prior.py`)."""

    source: str = "none"
    """`none`, `heuristic` (the heuristic commander; commander runs only) or
    `policy:<file or run folder>` (a saved policy of the learning side, played
    deterministically)."""
    frames: PositiveInt = 16_384
    """Prior transitions collected at the start of each stage (their own buffer)."""
    ratio: Annotated[float, Field(ge=0, lt=1)] = 0.5
    """Share of every update batch drawn from the prior buffer (RLPD: 0.5)."""
    bc_alpha: Annotated[float, Field(ge=0)] = 0.0
    """TD3+BC: the actor minimises alpha·(-Q)/mean|Q| + (pi(s) - a)^2 on the prior rows
    (Fujimoto & Gu: 2.5); 0 turns the term off."""
    bc_decay_updates: Annotated[int, Field(ge=0)] = 0
    """The cloning term's weight falls linearly from 1 to 0 over this many online updates
    (counted over the whole run), after which the actor follows the critic alone; 0 keeps
    the weight at 1 (needs `bc_alpha` > 0)."""
    pretrain_updates: Annotated[int, Field(ge=0)] = 0
    """Before the first online batch: this many steps of behaviour cloning for the actor and
    TD updates for the critics on prior data alone (a warm start)."""
    pretrain_lr: PositiveFloat = 1e-3
    """Learning rate of the warm start's cloning steps (an optimiser of their own; the
    actor's TD3 optimiser starts afterwards)."""
    q_filter: bool = False
    """The Q-filter (Nair et al. 2018): the cloning term covers only the prior rows where
    the first critic rates the stored action above the actor's, so the actor may leave the
    reference where the critic finds better (needs `bc_alpha` > 0; not with
    `label_online`)."""
    label_online: bool = False
    """DAgger-style cloning (Ross et al. 2011): the source also labels every state the
    collector visits with its own action, and the cloning term covers every row of an
    update batch, not only the prior rows (needs `bc_alpha` > 0 and `collector.backend:
    direct`: the heuristic reads the collected environments' engines)."""

    @model_validator(mode="after")
    def _known_source(self) -> PriorConfig:
        kind, _, target = self.source.partition(":")
        if self.source in ("none", "heuristic") or (kind == "policy" and target):
            return self
        raise ValueError(
            f"agent.prior.source: {self.source!r} is not a prior source; expected 'none', "
            "'heuristic' or 'policy:<file or run folder>'"
        )


class AgentConfig(Section):
    """A TD3 commander preset (`agents/<name>.yaml`)."""

    name: Name = "td3"
    description: str = ""
    network: NetworkConfig = NetworkConfig()
    optim: OptimConfig = OptimConfig()
    loss: LossConfig = LossConfig()
    exploration: ExplorationConfig = ExplorationConfig()
    replay: ReplayConfig = ReplayConfig()
    collector: CollectorConfig = CollectorConfig()
    prior: PriorConfig = PriorConfig()

    @model_validator(mode="after")
    def _cloning_options_need_a_cloning_term(self) -> AgentConfig:
        prior = self.prior
        options = {  # field -> what it does to the cloning term
            "bc_decay_updates": "decays the cloning term",
            "q_filter": "filters the cloning term",
            "label_online": "labels every collected state for the cloning term",
        }
        for field, what in options.items():
            if getattr(prior, field) and (prior.source == "none" or prior.bc_alpha == 0):
                raise ValueError(
                    f"agent.prior.{field}: {what}; needs a prior source ('heuristic' or "
                    "'policy:<path>') and agent.prior.bc_alpha > 0"
                )
        if prior.q_filter and prior.label_online:
            raise ValueError(
                "agent.prior.q_filter: filters the prior rows' cloning; "
                "agent.prior.label_online clones every row: choose one"
            )
        return self

    @model_validator(mode="after")
    def _online_labels_need_a_labeller(self) -> AgentConfig:
        if not self.prior.label_online:
            return self
        if self.collector.backend != "direct":
            raise ValueError(
                "agent.prior.label_online: states are labelled where they are collected, in "
                f"this process; needs collector.backend 'direct', got {self.collector.backend!r}"
            )
        return self


class PromotionConfig(Section):
    """When a stage ends: an evaluation threshold held `hold` times, or a frame budget."""

    metric: Literal["elimination_rate", "return", "leak_rate"] = "elimination_rate"
    threshold: float | None = None
    hold: PositiveInt = 2
    frames: PositiveInt | None = None
    """Frame budget of the stage (the stage also ends here if the threshold is not met)."""

    @model_validator(mode="after")
    def _some_rule(self) -> PromotionConfig:
        if self.threshold is None and self.frames is None:
            raise ValueError("give a threshold, a frames budget, or both")
        return self


class StageConfig(Section):
    name: Name
    scenarios: Annotated[dict[str, PositiveFloat], Field(min_length=1)]
    """Scenario name or path -> weight (share of the environments)."""
    overrides: dict[str, list[str]] = Field(default_factory=dict)
    """Per scenario of the stage, dotted overrides (e.g. a smaller controlled swarm)."""

    @model_validator(mode="after")
    def _overrides_name_stage_scenarios(self) -> StageConfig:
        unknown = set(self.overrides) - set(self.scenarios)
        if unknown:
            raise ValueError(f"overrides for scenarios not in the stage: {sorted(unknown)}")
        return self

    promotion: PromotionConfig


class CurriculumConfig(Section):
    """`curricula/<name>.yaml`: ordered stages and the run's budgets."""

    name: Name = "curriculum"
    description: str = ""
    total_frames: PositiveInt = 100_000
    """Frame budget of the whole run (over all stages)."""
    stages: Annotated[list[StageConfig], Field(min_length=1)]
    eval_every_frames: PositiveInt = 10_000
    eval_episodes: PositiveInt = 16
    """Episodes per scenario of the current stage at each evaluation."""
    gif_every_evals: Annotated[int, Field(ge=0)] = 0
    """Write an episode GIF every this many evaluations (0: only at the end)."""


DEVICE_TYPES = ("cpu", "cuda", "mps")
DEVICES_ALLOWED = "cpu, cuda, cuda:<index> or mps"


def device_problem(device: str) -> str | None:
    """Why `device` (a valid device name) cannot run here, or None when it can."""
    parsed = torch.device(device)
    if parsed.type == "cuda":
        if not torch.cuda.is_available():
            return "CUDA is not available here (torch.cuda.is_available() is False); use cpu"
        count = torch.cuda.device_count()
        if parsed.index is not None and parsed.index >= count:
            return f"no CUDA device {parsed.index} here ({count} found: cuda:0..cuda:{count - 1})"
    if parsed.type == "mps" and not torch.backends.mps.is_available():
        return "MPS is not available here (torch.backends.mps.is_available() is False); use cpu"
    return None


def check_device(config: RunConfig, source: str) -> RunConfig:
    """`config` if its device exists on this machine, else a ConfigError naming `device`.

    Loading a config to run it checks this; a checkpoint's own config (another machine's
    device, say) is only checked for the form of the name."""
    problem = device_problem(config.device)
    if problem is not None:
        raise ConfigError(f"{source}: device: {problem} (got {config.device!r})")
    return config


REPLAY_FLAG_BYTES = 3  # done, terminated, truncated: one byte each


def replay_bytes(config: RunConfig) -> int:
    """A lower bound of the replay buffer's bytes once full: `agent.replay.size` rows of
    float32 observation and next observation, action and reward, and the done flags
    (the largest observation of any stage's scenarios; TorchRL's own entries on top)."""
    largest = 0
    for stage in config.curriculum.stages:
        for name in stage.scenarios:
            try:
                scenario = load_scenario(name, stage.overrides.get(name, []))
            except ConfigError:
                continue  # reported where the scenario is built
            largest = max(largest, 2 * observation_size(scenario) + scenario.action.action_size)
    return config.agent.replay.size * (4 * (largest + 1) + REPLAY_FLAG_BYTES)


def check_replay_memory(config: RunConfig, source: str) -> RunConfig:
    """`config` if its full replay buffer fits the memory limit of its device (the
    engine's limit, `swarm_marl.core.memory`), else a ConfigError naming
    `agent.replay.size`, the estimate and the limit. Off CPU only an explicit
    `SWARM_MARL_MEMORY_LIMIT_GB` is checked: reading a GPU's memory would initialise
    CUDA while the config loads (before collector workers start)."""
    if torch.device(config.device).type != "cpu" and not os.environ.get(MEMORY_LIMIT_ENV):
        return config
    limit = memory_limit_bytes(config.device)
    if limit is None:
        return config
    need = replay_bytes(config)
    if need > limit:
        raise ConfigError(
            f"{source}: agent.replay.size={config.agent.replay.size:,} needs at least "
            f"{need / 1e9:.1f} GB of replay memory, over the limit of {limit / 1e9:.1f} GB on "
            f"{config.device}; use a smaller agent.replay.size (or set {MEMORY_LIMIT_ENV})"
        )
    return config


class RunConfig(Section):
    """Everything a run needs; written to `<run>/config.yaml`."""

    agent: AgentConfig
    curriculum: CurriculumConfig
    seed: int = 0
    """In [0, 2**63): the run derives the seeds of its environments from it (`seed +
    frames`, `seed + 1_000_003 + stage`), which must stay below 2**64."""
    device: str = "cpu"
    """`cpu`, `cuda`, `cuda:<index>` or `mps`; loading a config checks that it is there
    (`check_device`)."""
    save_replay: bool = True
    """Keep the replay buffer in checkpoints (exact resume; larger files)."""
    checkpoint_every_frames: PositiveInt = 20_000
    tensorboard: bool = False
    """Also log every metric to TensorBoard (TorchRL's TensorboardLogger) in `<run>/tensorboard`;
    needs the `tensorboard` extra (`pip install "swarm-marl[tensorboard]"`)."""
    ray: RayConfig = RayConfig()
    """The Ray cluster of `collector.backend=ray` (deployment only: not part of the agent)."""
    side: Literal["commander", "adversary"] = "commander"
    """Which side learns; the other is driven by `opponent`."""
    opponent: str | None = None
    """Driver of the other side: `scripted:<name>`, `policy:<file or run folder>` or
    `pool:<folder>` (see `swarm_marl.sides.policies`); None: each scenario's scripted strategy
    (only when the commander learns)."""

    @field_validator("seed")
    @classmethod
    def _seed_in_range(cls, value: int) -> int:
        if not 0 <= value < RUN_SEED_LIMIT:
            raise ValueError(
                "must lie in [0, 2**63): the run derives further seeds from it (seed + "
                "frames, seed + 1_000_003 + stage), and those must stay below 2**64"
            )
        return value

    @field_validator("device")
    @classmethod
    def _known_device(cls, value: str) -> str:
        try:
            device = torch.device(value)
        except (RuntimeError, ValueError):
            device = None
        if device is None or device.type not in DEVICE_TYPES:
            raise ValueError(f"expected {DEVICES_ALLOWED}")
        return value

    @model_validator(mode="after")
    def _opponent_fits_the_side(self) -> RunConfig:
        other = "adversary" if self.side == "commander" else "commander"
        _check_prior_side(self.agent.prior.source, self.side)
        if self.opponent is None:
            if self.side == "adversary":
                raise ValueError(
                    "training the adversary needs an opponent commander: "
                    "opponent=policy:<file or run folder>, pool:<folder>, "
                    "scripted:heuristic or scripted:random"
                )
            return self
        try:
            spec = parse_side_spec(self.opponent, other)
        except ConfigError as exc:
            raise ValueError(str(exc)) from None
        if spec.kind == "external":
            raise ValueError("opponent: 'external' cannot be trained against (nothing would act)")
        return self

    @property
    def total_frames(self) -> int:
        return self.curriculum.total_frames

    @property
    def other_side(self) -> str:
        return "adversary" if self.side == "commander" else "commander"


def _load_named(folder: str, name_or_path: str | Path) -> dict[str, Any]:
    path = resolve_config_path(folder, name_or_path)
    if path is None:
        kind = "agent" if folder == "agents" else "curriculum"
        raise ConfigError(not_found_message(kind, folder, name_or_path))
    data = read_yaml(path)
    if data.get("kind") == "selfplay":
        raise ConfigError(
            f"{path}: a self-play config, not a training curriculum; "
            f"run it with `swarm-marl selfplay {name_or_path}`"
        )
    data.setdefault("name", safe_name(path.stem))
    return data


def is_selfplay_config(name: str) -> bool:
    """True for a shipped `curricula/` file that configures self-play (`kind: selfplay`)."""
    path = resolve_config_path("curricula", name)
    return path is not None and read_yaml(path).get("kind") == "selfplay"


def training_curricula() -> list[str]:
    """Shipped curricula that `swarm-marl train` runs (self-play configs apart)."""
    return [name for name in available_names("curricula") if not is_selfplay_config(name)]


_TOP_LEVEL_SHORTCUTS = {"total_frames": "curriculum.total_frames",
                        "eval_every_frames": "curriculum.eval_every_frames",
                        "eval_episodes": "curriculum.eval_episodes"}  # fmt: skip


_SECTION_SHORTCUTS = {"collector.": "agent.collector."}  # `collector.backend=ray`


def _expand_shortcuts(overrides) -> list[str]:
    fixed = []
    for text in overrides:
        key, sep, value = text.partition("=")
        key = _TOP_LEVEL_SHORTCUTS.get(key.strip(), key.strip())
        for short, full in _SECTION_SHORTCUTS.items():
            if key.startswith(short):
                key = full + key.removeprefix(short)
        fixed.append(f"{key}{sep}{value}")
    return fixed


def load_saved_run_config(run_dir: str | Path, overrides: list[str] | tuple = ()) -> RunConfig:
    """A run folder's `config.yaml` with `key=value` overrides (e.g. a larger total_frames)."""
    path = Path(run_dir) / "config.yaml"
    if not path.is_file():
        raise ConfigError(f"{run_dir}: no config.yaml there (not a run folder)")
    data = apply_overrides(read_yaml(path), _expand_shortcuts(overrides), RunConfig)
    config = check_device(validate_config(RunConfig, data, str(path)), str(path))
    return check_replay_memory(config, str(path))


def free_exit_warning(config: RunConfig) -> str | None:
    """One line when a learned attacker would find fleeing free, else None.

    A zero-sum attacker's reward is the commander's, negated; with `reward.exited` at 0
    (the paper's reward) an attacker that leaves the map costs its side nothing, and
    learned attackers find that first. Attackers with their own weights
    (`adversary_reward.mode: weights`) are checked on `adversary_reward.exited`.
    """
    if config.side != "adversary":
        return None
    free = []
    for stage in config.curriculum.stages:
        for name in stage.scenarios:
            scenario = load_scenario(name, stage.overrides.get(name, []))
            own = scenario.adversary_reward.mode == "weights"
            weight = scenario.adversary_reward.exited if own else -scenario.reward.exited
            if weight >= 0.0:
                key = "adversary_reward.exited" if own else "reward.exited"
                free.append((stage.name, name, key))
    if not free:
        return None
    stage, name, key = free[0]
    suggestion = "1.0 counts an exit as repelled" if key == "reward.exited" else "-1.0"
    return (
        f"warning: {key} leaves fleeing free for the learned attacker in {name} (stage "
        f"{stage}): an attacker that leaves the map costs its side nothing; set {key} "
        f"({suggestion})"
    )


def load_run_config(
    curriculum: str | Path, agent: str | Path = "td3", overrides: list[str] | tuple = ()
) -> RunConfig:
    """Merge an agent preset and a curriculum, then apply `key=value` overrides."""
    data = {
        "agent": _load_named("agents", agent),
        "curriculum": _load_named("curricula", curriculum),
    }
    data = apply_overrides(data, _expand_shortcuts(overrides), RunConfig)
    source = f"{curriculum} + {agent}"
    config = check_device(validate_config(RunConfig, data, source), source)
    return check_replay_memory(config, source)
