"""Stable-Baselines3 on the Gymnasium view, and SB3 through SuperSuit on the parallel view.

Small on purpose (`max_cycles=5`, 64 learning steps, tiny networks): these check the glue
of docs/other_libraries.md, not learning. Skipped when the `integrations` extra is absent.
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import subprocess
import sys
import textwrap
import warnings

import numpy as np
import pytest

sb3 = pytest.importorskip("stable_baselines3")
ss = pytest.importorskip("supersuit")

import gymnasium  # noqa: E402
from stable_baselines3 import PPO, TD3  # noqa: E402
from stable_baselines3.common.env_checker import check_env  # noqa: E402
from stable_baselines3.common.logger import KVWriter, Logger  # noqa: E402
from stable_baselines3.common.utils import set_random_seed  # noqa: E402
from stable_baselines3.common.vec_env import VecMonitor  # noqa: E402

import swarm_marl  # noqa: E402
from tests.integration.sb3_glue import PerAgentReturns, SB3SwarmVecEnv  # noqa: E402

pytestmark = pytest.mark.slow  # third-party trainers and forked workers

SCENARIO = "paper_s1"
MAX_CYCLES = 5
SMALL_NET = {"net_arch": [32, 32]}


@pytest.fixture(autouse=True)
def _sb3_logs_in_tmp_path(tmp_path, monkeypatch):
    """SB3 writes each `learn()`'s logger folder to $SB3_LOGDIR, else a new
    `SB3-<time>` folder in the system's temp dir that nothing removes."""
    monkeypatch.setenv("SB3_LOGDIR", str(tmp_path / "sb3"))


def small_ppo(env, **kwargs):
    """PPO whose first rollout is 64 transitions in all (n_steps x num_envs)."""
    n_steps = max(64 // env.num_envs, 2)
    return PPO(
        "MlpPolicy",
        env,
        n_steps=n_steps,
        batch_size=n_steps * env.num_envs,
        n_epochs=1,
        policy_kwargs=SMALL_NET,
        device="cpu",
        **kwargs,
    )


def random_actions(vec) -> np.ndarray:
    return np.stack([vec.action_space.sample() for _ in range(vec.num_envs)])


# ---------------------------------------------------------------- Gymnasium view + SB3
def test_sb3_check_env_on_gymnasium_view():
    env = gymnasium.make("swarm_marl/Commander-v0", scenario=SCENARIO, max_cycles=MAX_CYCLES)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, warn=True)
    sb3_warnings = [w for w in caught if "stable_baselines3" in w.filename]
    assert not sb3_warnings, [str(w.message) for w in sb3_warnings]
    env.close()


def test_sb3_td3_learns_and_predicts_on_gymnasium_view():
    env = gymnasium.make("swarm_marl/Commander-v0", scenario=SCENARIO, max_cycles=MAX_CYCLES)
    model = TD3(
        "MlpPolicy",
        env,
        learning_starts=32,
        batch_size=16,
        train_freq=8,
        gradient_steps=1,
        policy_kwargs=SMALL_NET,
        seed=0,
        device="cpu",
    )
    model.learn(total_timesteps=64)
    assert model.num_timesteps == 64
    observation, _ = env.reset(seed=1)
    action, _ = model.predict(observation, deterministic=True)
    assert action.shape == env.action_space.shape and action.dtype == np.float32
    assert env.action_space.contains(action)
    observation, reward, *_ = env.step(action)
    assert env.observation_space.contains(observation) and np.isfinite(reward)
    env.close()


# ---------------------------------------------------------------- SuperSuit, in process
def supersuit_vec(base_class: str = "stable_baselines3", **env_kwargs):
    """Two copies of the parallel env, SuperSuit's way (one vec slot per agent per copy)."""
    parallel = swarm_marl.parallel_env(scenario=SCENARIO, max_cycles=MAX_CYCLES, **env_kwargs)
    vec = ss.pettingzoo_env_to_vec_env_v1(parallel)
    return ss.concat_vec_envs_v1(vec, 2, num_cpus=0, base_class=base_class)


def test_supersuit_random_steps_through_episode_ends():
    vec = supersuit_vec()
    assert vec.num_envs == 2
    observations, _ = vec.venv.reset(seed=0)  # SB3's reset() does not take a seed here
    assert observations.shape == (2, *vec.observation_space.shape)
    assert not np.array_equal(observations[0], observations[1]), "copies must differ once seeded"
    episode_ends = np.zeros(2, dtype=int)
    for _ in range(3 * MAX_CYCLES):
        observations, rewards, dones, infos = vec.step(random_actions(vec))
        assert observations.dtype == np.float32 and np.isfinite(observations).all()
        assert all(vec.observation_space.contains(o) for o in observations)
        assert rewards.shape == (2,) and np.isfinite(rewards).all()
        for i in np.flatnonzero(dones):
            assert vec.observation_space.contains(infos[i]["terminal_observation"])
        episode_ends += dones
    assert (episode_ends >= 2).all(), episode_ends  # auto-reset kept going past each end
    vec.close()


def test_supersuit_ppo_learns():
    vec = supersuit_vec()
    set_random_seed(0)  # PPO(seed=...) would call vec.seed(), which SuperSuit's wrapper lacks
    vec.venv.reset(seed=0)
    model = small_ppo(vec)
    model.learn(total_timesteps=64)
    assert model.num_timesteps >= 64
    action, _ = model.predict(vec.reset(), deterministic=True)
    assert action.shape == (2, *vec.action_space.shape)
    vec.close()


def test_glue_wrapper_seeds_copies_and_marks_truncation():
    vec = SB3SwarmVecEnv(supersuit_vec(base_class="gymnasium"))
    vec.seed(7)
    first = vec.reset()
    vec.seed(7)
    again = vec.reset()
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first[0], first[1])
    truncations = 0
    for _ in range(MAX_CYCLES):
        _, _, dones, infos = vec.step(random_actions(vec))
        truncations += sum(bool(info.get("TimeLimit.truncated")) for info in infos)
    assert dones.all() and truncations >= 1  # 5 steps of paper_s1 end by max_cycles
    model = small_ppo(vec, seed=0)  # seed= works through the glue
    model.learn(total_timesteps=64)
    vec.close()


class _MemoryWriter(KVWriter):
    def __init__(self) -> None:
        self.rows: list[dict] = []

    def write(self, key_values, key_excluded, step=0) -> None:
        self.rows.append(dict(key_values))


def test_zero_sum_self_play_logs_per_agent_returns():
    vec = VecMonitor(SB3SwarmVecEnv(supersuit_vec("gymnasium", adversary="external")))
    assert vec.num_envs == 4  # 2 copies x (commander_0, adversary_0)
    writer = _MemoryWriter()
    model = small_ppo(vec, seed=0)
    model.set_logger(Logger(folder=None, output_formats=[writer]))
    model.learn(total_timesteps=64, callback=PerAgentReturns(["commander_0", "adversary_0"]))
    row = writer.rows[-1]
    commander, adversary = row["rollout/return_commander_0"], row["rollout/return_adversary_0"]
    assert commander == pytest.approx(-adversary, abs=1e-4)
    assert row["rollout/ep_rew_mean"] == pytest.approx(0.0, abs=1e-4)  # the pitfall
    vec.close()


# ---------------------------------------------------------------- SuperSuit, forked workers
FORKED_WORKERS = textwrap.dedent(
    """
    import multiprocessing
    import numpy as np
    import torch
    import supersuit as ss
    from stable_baselines3 import PPO
    import swarm_marl
    from swarm_marl.sides.baselines import RandomCommander

    multiprocessing.set_start_method("fork", force=True)
    # The parent runs torch ops on its thread pool before SuperSuit forks its workers.
    engine = swarm_marl.SwarmEngagement("paper_s1", num_envs=256)
    engine.reset(seed=0)
    commander = RandomCommander(seed=0)
    for _ in range(2):
        engine.step(commander(engine))
    print("parent threads", torch.get_num_threads(), flush=True)

    parallel = swarm_marl.parallel_env(scenario="paper_s1", max_cycles=5)
    vec = ss.concat_vec_envs_v1(
        ss.pettingzoo_env_to_vec_env_v1(parallel), 2, num_cpus=2, base_class="stable_baselines3"
    )
    observations, _ = vec.venv.reset(seed=0)
    assert not np.array_equal(observations[0], observations[1])
    ends = 0
    for _ in range(12):
        actions = np.stack([vec.action_space.sample() for _ in range(vec.num_envs)])
        observations, rewards, dones, infos = vec.step(actions)
        ends += int(dones.sum())
    assert ends >= 4, ends
    model = PPO("MlpPolicy", vec, n_steps=32, batch_size=64, n_epochs=1,
                policy_kwargs={"net_arch": [32, 32]}, device="cpu")
    model.learn(total_timesteps=64)
    vec.close()
    print("FORKED WORKERS OK", flush=True)
    """
)


@pytest.mark.skipif(not hasattr(os, "fork"), reason="needs the fork start method")
def test_supersuit_forked_workers_after_threaded_parent_step():
    """A deadlock fails after 120 s instead of hanging; its whole process group is killed."""
    script = subprocess.Popen(
        [sys.executable, "-c", FORKED_WORKERS],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # the script and its forked workers share one process group
    )
    try:
        stdout, stderr = script.communicate(timeout=120)
    except subprocess.TimeoutExpired:
        os.killpg(script.pid, signal.SIGKILL)
        stdout, stderr = script.communicate()
        pytest.fail(
            "SuperSuit workers forked after a threaded parent step did not finish within "
            f"120 s (deadlock in the child's torch thread pool?). stdout:\n{stdout}"
        )
    finally:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(script.pid, signal.SIGKILL)  # leftover workers, if any
    assert script.returncode == 0 and "FORKED WORKERS OK" in stdout, (
        f"rc={script.returncode}\nstdout:\n{stdout}\nstderr:\n{stderr[-4000:]}"
    )


# ---------------------------------------------------------------- AEC view warnings
def test_aec_env_warns_at_most_once_on_out_of_range_actions(caplog):
    env = swarm_marl.env(scenario=SCENARIO, max_cycles=30)
    env.reset(seed=0)
    action = np.full(env.action_space("commander_0").shape, 1.5, dtype=np.float32)
    steps = 0
    with caplog.at_level(logging.WARNING), warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for _agent in env.agent_iter():
            *_, terminated, truncated, _ = env.last()
            env.step(None if terminated or truncated else action)
            steps += 1
            if steps == 20:
                break
    assert steps == 20
    messages = [str(w.message) for w in caught] + [r.getMessage() for r in caplog.records]
    about_actions = [m for m in messages if "action" in m.lower()]
    assert len(about_actions) <= 1, about_actions[:3]
    env.close()
