"""Configuration: typed schema, YAML loading by name or path, dotted overrides."""

from swarm_marl.config.loading import (
    ConfigError,
    apply_overrides,
    load_scenario,
    parse_override,
    read_yaml,
    validate_config,
)
from swarm_marl.config.schema import (
    REWARD_PRESETS,
    STATE_FIELDS,
    AdversaryRewardConfig,
    AdversarySideConfig,
    AssetConfig,
    DynamicsConfig,
    EngagementConfig,
    MapConfig,
    RewardConfig,
    ScenarioConfig,
    SideConfig,
    SpawnGroup,
    StrategyConfig,
)

__all__ = [
    "REWARD_PRESETS",
    "STATE_FIELDS",
    "AdversaryRewardConfig",
    "AdversarySideConfig",
    "AssetConfig",
    "ConfigError",
    "DynamicsConfig",
    "EngagementConfig",
    "MapConfig",
    "RewardConfig",
    "ScenarioConfig",
    "SideConfig",
    "SpawnGroup",
    "StrategyConfig",
    "apply_overrides",
    "load_scenario",
    "parse_override",
    "read_yaml",
    "validate_config",
]
