"""Parametrisation shared by the environment tests: every scenario × both adversary modes."""

import pytest

from swarm_marl.paths import available_names

SCENARIOS = available_names("envs")
FAST_SCENARIOS = ("paper_s1",)
"""The scenarios `make test-fast` checks; `make test` checks every one."""
every_scenario = pytest.mark.parametrize(
    "scenario",
    [pytest.param(s, marks=() if s in FAST_SCENARIOS else pytest.mark.slow) for s in SCENARIOS],
)
both_adversary_modes = pytest.mark.parametrize(
    "adversary", [None, "external"], ids=["scripted", "external"]
)
