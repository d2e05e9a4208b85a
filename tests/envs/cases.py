"""Parametrisation shared by the environment tests: every scenario × both adversary modes."""

import pytest

from swarm_marl.paths import available_names

SCENARIOS = available_names("envs")
every_scenario = pytest.mark.parametrize("scenario", SCENARIOS)
both_adversary_modes = pytest.mark.parametrize(
    "adversary", [None, "external"], ids=["scripted", "external"]
)
