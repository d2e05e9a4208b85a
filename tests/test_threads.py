"""The thread policy: idle OpenMP threads sleep unless the user or torch decided first."""

from __future__ import annotations

import subprocess
import sys

import pytest

from swarm_marl import threads


def _policy_of_fresh_process(env: dict[str, str], code: str = "import swarm_marl") -> str:
    done = subprocess.run(
        [
            sys.executable,
            "-c",
            f"{code}; import os, swarm_marl.threads as t; "
            "print(t.POLICY, os.environ.get('OMP_WAIT_POLICY'))",
        ],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    return done.stdout.split("\n")[-2]


@pytest.mark.slow  # fresh processes importing torch
def test_importing_swarm_marl_first_makes_idle_threads_sleep():
    env = threads.policy_environment(threads.TORCH_DEFAULT)
    del env[threads.SWITCH]
    assert _policy_of_fresh_process(env) == "passive PASSIVE"


@pytest.mark.slow
def test_the_switch_and_a_users_own_policy_are_left_alone():
    env = threads.policy_environment(threads.TORCH_DEFAULT)
    assert _policy_of_fresh_process(env) == "torch None"
    del env[threads.SWITCH]
    assert _policy_of_fresh_process({**env, "OMP_WAIT_POLICY": "active"}) == (
        "OMP_WAIT_POLICY=active active"
    )


@pytest.mark.slow
def test_torch_imported_first_is_reported_not_changed():
    env = threads.policy_environment(threads.TORCH_DEFAULT)
    del env[threads.SWITCH]
    assert _policy_of_fresh_process(env, "import torch; import swarm_marl") == "torch None"


def test_policy_environment_names_the_allowed_policies():
    assert threads.policy_environment("passive")["OMP_WAIT_POLICY"] == "PASSIVE"
    assert "OMP_WAIT_POLICY" not in threads.policy_environment("torch")
    with pytest.raises(ValueError, match="'passive' or 'torch'"):
        threads.policy_environment("spin")
