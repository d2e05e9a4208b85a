"""Self-play configuration (`curricula/selfplay*.yaml`): one validated `SelfPlayConfig`.

Every field has a one-line meaning; unknown keys, wrong types and out-of-range values
are errors naming the key (`--set key=value` overrides address the same fields).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field, field_validator, model_validator
from pydantic_core import PydanticCustomError

from swarm_marl.adversaries import available_strategies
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
from swarm_marl.core.rng import RUN_SEED_LIMIT, SEED_LIMIT
from swarm_marl.core.sides import SIDES
from swarm_marl.paths import resolve_config_path
from swarm_marl.selfplay.league import league_agents
from swarm_marl.selfplay.solvers import TRAINING_TARGETS
from swarm_marl.train.config import load_run_config

ALL_STRATEGIES = "all"
SEEDS_PER_GENERATION = 1000
"""Best responses of generation g train with `seed + 1000 * g` plus an offset below 1000
(`selfplay.plan`: the role, a league agent; `selfplay.exploitability`: `1000 * (g + 1) +
500 + role`), run seeds that must stay below 2**63 (`swarm_marl.core.rng.RUN_SEED_LIMIT`)."""


def seed_limit(generations: int) -> int:
    """The largest self-play `seed` plus one: every derived run seed stays below 2**63."""
    return RUN_SEED_LIMIT - SEEDS_PER_GENERATION * (generations + 1)


class JobsRayConfig(RayConfig):
    """The Ray cluster of `executor: ray` and what each job reserves there."""

    best_response_cpus: PositiveFloat = 1.0
    """CPUs a best-response (training) task reserves; its torch threads follow."""
    payoff_cpus: PositiveFloat = 1.0
    """CPUs a payoff-entry task reserves."""
    max_retries: Annotated[int, Field(ge=0)] = 3
    """Times a task whose worker died (process or node) is run again."""


class ExecutionConfig(Section):
    """Where independent jobs run (a tournament's `--set executor=ray --set ray.address=...`)."""

    executor: Literal["local", "ray"] = "local"
    """`local`: one job after another in this process; `ray`: Ray tasks, anywhere in the
    cluster of `ray.address` (see `swarm_marl.selfplay.ray_jobs`)."""
    ray: JobsRayConfig = JobsRayConfig()


class SelfPlayConfig(Section):
    """A PSRO-style self-play experiment (see `swarm_marl.selfplay.loop`)."""

    name: Name = "selfplay"
    description: str = ""
    kind: Literal["selfplay"] = "selfplay"
    """Marks the file as a self-play config (not a training curriculum)."""

    # ---- best responses
    curriculum: str = "s1_only"
    """Training curriculum (name or path) every best response runs through."""
    agent: str = "td3_small"
    """Agent preset (name or path) of every best response."""
    training_overrides: list[str] = Field(default_factory=list)
    """Run-config `key=value` overrides for every best response (`agent.collector.num_envs=8`)."""
    role_overrides: dict[Literal["commander", "adversary"], list[str]] = Field(default_factory=dict)
    """Run-config overrides for one role's best responses, after `training_overrides` (e.g.
    `commander: [agent.prior.source=heuristic]`: heuristic prior data for commanders only)."""
    br_budget_frames: PositiveInt = 20_000
    """Frames each best response trains for."""
    initial_commander_frames: PositiveInt | None = None
    """Frames of the generation-0 commander (None: `br_budget_frames`)."""
    br_init: Literal["scratch", "latest"] = "scratch"
    """`latest`: continue the role's previous best response (its checkpoint and replay)."""
    initial_commander: str = "train"
    """Generation 0 commander: `train` (against the scripted anchors) or a policy file or run
    folder to load."""

    # ---- the meta-game
    generations: PositiveInt = 4
    """Generations, generation 0 (the initial commander) included."""
    schedule: Literal["alternate", "both", "league"] = "alternate"
    """Roles trained per generation >= 1: `both`, or `alternate` (adversary on odd, commander on
    even generations); see `swarm_marl.selfplay.solvers.TRAINING_TARGETS`. `league`: three
    agents per side every generation (main, main exploiter, league exploiter; see
    `swarm_marl.selfplay.league`)."""
    league_self_play: Probability = 0.35
    """League main agents: share of their opponents that is the other side's current main
    agent (the rest by PFSP over the other side's strategy set; AlphaStar: 35%)."""
    meta_solver: Literal["nash", "uniform", "latest", "pfsp", "alpharank", "prd", "rectified"] = (
        "nash"
    )
    """Meta-solver over the strategy sets (see `swarm_marl.selfplay.solvers.META_SOLVERS`)."""
    pfsp_weighting: Literal["squared", "variance"] = "squared"
    alpharank_alpha: Annotated[float, Field(gt=0)] | Literal["auto"] = "auto"
    """α-Rank's ranking intensity, or `auto`: OpenSpiel's sweep (the first α where the
    stationary distribution stops changing)."""
    alpharank_population: Annotated[int, Field(ge=2)] = 50
    """α-Rank's population size m."""
    prd_iterations: Annotated[int, Field(ge=0)] = 100_000
    """Projected replicator dynamics: steps (OpenSpiel's defaults throughout)."""
    prd_dt: PositiveFloat = 1e-3
    prd_gamma: Annotated[float, Field(ge=0)] = 1e-6
    """PRD: the least weight every strategy keeps (the projection's floor)."""
    prd_average_last: PositiveInt | None = None
    """PRD: average the last this many steps (None: the whole trajectory)."""
    tie_tolerance: Annotated[float, Field(ge=0)] | None = None
    """Payoff entries closer than this share weight in every solver (None: 1e-6 times
    max(1, max |payoff|))."""
    win_scale: Annotated[float, Field(gt=0)] = 5.0
    """Commander-return gap that makes odds e:1 (win probabilities for PFSP and ratings)."""
    win_reference: float = 0.0
    """Commander return counted as an even match."""
    anchors: list[str] | Literal["all"] = ALL_STRATEGIES
    """Scripted adversary strategies kept as fixed anchors (`all`: every registered one)."""
    anchor_weight: Probability = 0.2
    """Share of a commander best response's opponents drawn from the scripted anchors."""

    # ---- evaluation
    scenario: str = "paper_s1"
    """Scenario (name or path) of the payoff evaluations."""
    scenario_overrides: list[str] = Field(default_factory=list)
    """Scenario overrides for payoff evaluations and every scenario of the training stages."""
    payoff_episodes: PositiveInt = 32
    """Episodes per payoff entry (one batched engine: environments 0..N-1 of `eval_seed`)."""
    eval_seed: int = 12_345
    """Engine seed of every payoff entry (environments 0..N-1 of it): in [0, 2**64)."""
    seed: int = 0
    """Base seed of the best responses (each job derives its own, see `seed_limit`): in
    [0, 2**63 - 1000 * (generations + 1))."""
    exploitability_frames: Annotated[int, Field(ge=0)] = 0
    """Frames of the fresh best responses that bound each generation's exploitability from
    below (0: none; the bounds from the payoff table are written every generation)."""
    exploitability_every: Annotated[int, Field(ge=0)] = 0
    """Fresh best responses on every k-th generation and the last (0: the last only)."""
    exploitability_init: Literal["scratch", "latest"] = "scratch"
    """Fresh best responses from scratch, or warm-started from the role's latest best
    response (`latest`: its checkpoint and replay; the budget counts on top)."""

    # ---- where the jobs run (may change on resume)
    executor: Literal["local", "ray"] = "local"
    """`local`: each job in this process, one after another; `ray`: every batch of independent
    jobs (a generation's best responses, its payoff entries) as Ray tasks at once."""
    ray: JobsRayConfig = JobsRayConfig()
    """Cluster address and per-job resources of `executor: ray`."""

    @field_validator("anchors")
    @classmethod
    def _known_strategies(cls, value: list[str] | str) -> list[str] | str:
        if value == ALL_STRATEGIES:
            return value
        known = available_strategies()
        unknown = [name for name in value if name not in known]
        if unknown:
            raise ValueError(f"unknown strategies {unknown}; available: {', '.join(known)}")
        if len(set(value)) != len(value):
            raise ValueError(f"anchors repeat a strategy: {value}")
        return value

    @field_validator("eval_seed")
    @classmethod
    def _engine_seed(cls, value: int) -> int:
        if not 0 <= value < SEED_LIMIT:
            raise ValueError("must lie in [0, 2**64) (an engine seed)")
        return value

    @model_validator(mode="after")
    def _derived_seeds_in_range(self) -> SelfPlayConfig:
        limit = seed_limit(self.generations)
        if not 0 <= self.seed < limit:
            raise PydanticCustomError(  # reported under `seed` (see format_validation_error)
                "seed_range",
                f"must lie in [0, 2**63 - 1000 * (generations + 1)) = [0, {limit}) with "
                f"{self.generations} generations: best responses train with seed + 1000 * "
                "generation + an offset below 1000, run seeds below 2**63",
                {"key": "seed", "value": self.seed},
            )
        return self

    @model_validator(mode="after")
    def _initial_commander_exists(self) -> SelfPlayConfig:
        if self.initial_commander != "train" and not Path(self.initial_commander).exists():
            raise ValueError(
                f"initial_commander: {self.initial_commander!r} is neither 'train' nor an "
                "existing policy file / run folder"
            )
        return self

    @property
    def anchor_strategies(self) -> list[str]:
        return list(available_strategies()) if self.anchors == ALL_STRATEGIES else self.anchors

    def roles(self, generation: int) -> list[str]:
        """Roles that train a best response in `generation` (generation 0: the commander)."""
        return list(dict.fromkeys(role for role, _ in self.agents(generation)))

    def agents(self, generation: int) -> list[tuple[str, str]]:
        """`(role, league agent)` pairs that train in `generation`; the agent is "" for a
        PSRO best response (generation 0 is PSRO's in a league too)."""
        if generation == 0:
            return [("commander", "")] if self.initial_commander == "train" else []
        if self.schedule == "league":
            return league_agents(generation)
        return [(role, "") for role in TRAINING_TARGETS[self.schedule](generation)]


def load_selfplay_config(
    name_or_path: str | Path, overrides: list[str] | tuple = ()
) -> SelfPlayConfig:
    """Read a self-play config (bare name: `curricula/<name>.yaml`) and apply overrides."""
    path = resolve_config_path("curricula", name_or_path)
    if path is None:
        raise ConfigError(not_found_message("self-play config", "curricula", name_or_path))
    data: dict[str, Any] = read_yaml(path)
    if data.get("kind") != "selfplay":
        raise ConfigError(
            f"{path}: not a self-play config (it needs `kind: selfplay`; training curricula "
            "go to `swarm-marl train`)"
        )
    data.setdefault("name", safe_name(path.stem))
    data = apply_overrides(data, list(overrides), SelfPlayConfig)
    config = validate_config(SelfPlayConfig, data, str(path))
    _check_references(config)
    return config


def load_saved_selfplay_config(
    run_dir: str | Path, overrides: list[str] | tuple = ()
) -> SelfPlayConfig:
    """A self-play run folder's `config.yaml`; only `generations` may change on resume."""
    path = Path(run_dir) / "config.yaml"
    if not path.is_file():
        raise ConfigError(f"{run_dir}: no config.yaml there (not a self-play run folder)")
    for text in overrides:
        key = text.partition("=")[0].strip()
        if key not in RESUME_OVERRIDABLE and not key.startswith("ray."):
            raise ConfigError(
                f"override {text!r}: a resumed self-play run keeps its config; only "
                f"{', '.join(RESUME_OVERRIDABLE)} may change"
            )
    data = apply_overrides(read_yaml(path), list(overrides), SelfPlayConfig)
    return validate_config(SelfPlayConfig, data, str(path))


RESUME_OVERRIDABLE = (
    "generations",
    "exploitability_frames",
    "exploitability_every",
    "exploitability_init",
    "executor",
    "ray.*",
)


def _check_references(config: SelfPlayConfig) -> None:
    """The named curriculum, agent and scenario must exist (clear error before any work)."""
    for folder, value, kind in (
        ("curricula", config.curriculum, "curriculum"),
        ("agents", config.agent, "agent"),
    ):
        if resolve_config_path(folder, value) is None:
            raise ConfigError(f"{kind}: " + not_found_message(kind, folder, value))
    load_scenario(config.scenario, config.scenario_overrides)
    _check_training_overrides(config)


def _check_training_overrides(config: SelfPlayConfig) -> None:
    """Each role's best-response run config must validate (errors name the role)."""
    for role in SIDES:
        overrides = [*config.training_overrides, *config.role_overrides.get(role, [])]
        if role == "adversary":  # validated as the run it becomes (its pool is made later)
            overrides = ["side=adversary", "opponent=pool:pool/commander", *overrides]
        try:
            load_run_config(config.curriculum, config.agent, overrides)
        except ConfigError as exc:
            raise ConfigError(f"{role} best responses: {exc}") from None


__all__ = [
    "RESUME_OVERRIDABLE",
    "SEEDS_PER_GENERATION",
    "ExecutionConfig",
    "JobsRayConfig",
    "SelfPlayConfig",
    "load_saved_selfplay_config",
    "load_selfplay_config",
    "seed_limit",
]
