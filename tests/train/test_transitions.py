"""Replay rows from collector batches: scaling, n-step returns, and the TD target they give."""

import pytest
import torch
from tensordict import TensorDict

from swarm_marl.train import builders, load_run_config, train
from swarm_marl.train import loop as train_loop
from swarm_marl.train.transitions import STEPS_KEY, replay_rows

pytestmark = pytest.mark.slow  # training runs with n-step returns

REWARD = ("commander", "reward")
DONE = ("commander", "done")


def _batch(rewards, dones):
    """A [envs, T] batch laid out like the collector's (group dimension 1)."""
    reward = torch.tensor(rewards, dtype=torch.float32)[..., None, None]
    done = torch.tensor(dones)[..., None, None]
    envs, steps = reward.shape[:2]
    position = torch.arange(envs * steps, dtype=torch.float32).reshape(envs, steps, 1, 1)
    return TensorDict(
        {
            "commander": {"observation": position},
            "next": {
                "commander": {
                    "observation": position + 0.5,
                    "reward": reward,
                    "done": done,
                    "terminated": done.clone(),
                }
            },
        },
        batch_size=[envs, steps],
    )


def _reference(rewards, dones, n, gamma, scale):
    """Plain loops: (return, steps, index of the next observation) per row."""
    out = []
    for env, (row, ends) in enumerate(zip(rewards, dones, strict=True)):
        for t in range(len(row)):
            total, k = 0.0, 0
            while k < n and t + k < len(row):
                total += gamma**k * row[t + k] * scale
                k += 1
                if ends[t + k - 1]:
                    break
            out.append((total, k, env * len(row) + t + k - 1))
    return out


def test_one_step_rows_are_the_flat_batch_with_scaled_rewards():
    batch = _batch([[1.0, 2.0, 3.0]], [[False, True, False]])
    rows = replay_rows(batch, REWARD, DONE, reward_scale=0.1)
    assert rows.shape == (3,) and STEPS_KEY not in rows
    torch.testing.assert_close(rows["next", *REWARD].flatten(), torch.tensor([0.1, 0.2, 0.3]))
    assert batch["next", *REWARD].flatten().tolist() == [1.0, 2.0, 3.0]  # input untouched


@pytest.mark.parametrize("n", [2, 3, 5])
def test_n_step_rows_match_plain_loops_across_episode_ends_and_the_batch_edge(n):
    rewards = [[1.0, 2.0, 3.0, 4.0, 5.0, 6.0], [0.5, -1.0, 2.0, 0.0, 1.0, 3.0]]
    dones = [
        [False, False, True, False, False, False],
        [True, False, False, False, True, True],
    ]
    rows = replay_rows(_batch(rewards, dones), REWARD, DONE, 0.1, n_step=n, gamma=0.9)
    expected = _reference(rewards, dones, n, 0.9, 0.1)
    torch.testing.assert_close(
        rows["next", *REWARD].flatten(), torch.tensor([e[0] for e in expected])
    )
    assert rows[STEPS_KEY].flatten().tolist() == [float(e[1]) for e in expected]
    next_obs = rows["next", "commander", "observation"].flatten()
    assert next_obs.tolist() == [e[2] + 0.5 for e in expected]
    done_flat = torch.tensor(dones).flatten()
    assert rows["next", *DONE].flatten().tolist() == [bool(done_flat[e[2]]) for e in expected]
    # the row's own observation stays the one of step t
    assert rows["commander", "observation"].flatten().tolist() == list(range(12))


def test_bad_n_step_is_refused():
    with pytest.raises(ValueError, match="n_step"):
        replay_rows(_batch([[1.0]], [[False]]), REWARD, DONE, 1.0, n_step=0)


def test_td3_target_bootstraps_with_gamma_to_the_number_of_steps():
    config = load_run_config(
        "quick", "td3_small", ["agent.network.features=32", "agent.network.hidden=[32]"]
    )
    stage = config.curriculum.stages[0]
    env = builders.make_env(stage, 4)
    loss = train_loop.Learner.build(config, env).loss
    rows = env.rollout(3, break_when_any_done=False).reshape(-1)
    rows["next", "commander", "terminated"] = torch.zeros_like(rows["next", "commander", "done"])
    rows["next", "commander", "state_action_value"] = torch.ones_like(rows["next", *REWARD])
    reward = rows["next", *REWARD].flatten()
    gamma = config.agent.loss.gamma
    for steps in (1, 3):
        rows[STEPS_KEY] = torch.full((rows.shape[0], 1), float(steps))
        target = loss.value_estimator.value_estimate(rows.clone()).flatten()
        torch.testing.assert_close(target, reward + gamma**steps)


@pytest.mark.parametrize(
    "agent, extra",
    [
        ("td3_small", []),
        ("td3_prior", ["agent.prior.frames=128", "agent.prior.pretrain_updates=4"]),
    ],
)
def test_a_run_with_n_step_returns_trains_on_k_step_rows(tmp_path, monkeypatch, agent, extra):
    overrides = [
        *extra,
        "total_frames=256",
        "eval_every_frames=256",
        "eval_episodes=2",
        "agent.collector.num_envs=8",
        "agent.collector.frames_per_batch=64",
        "agent.collector.init_random_frames=64",
        "agent.collector.updates_per_batch=2",
        "agent.network.features=32",
        "agent.network.hidden=[32]",
        "agent.loss.n_step=3",
    ]
    config = load_run_config("quick", agent, overrides)
    seen = []
    real_update = train_loop.Learner.update

    def spying_update(self, *args, **kwargs):
        seen.append(self.replay[:].get(STEPS_KEY).flatten())
        if self.prior is not None:
            seen.append(self.prior.get(STEPS_KEY).flatten())
        return real_update(self, *args, **kwargs)

    monkeypatch.setattr(train_loop.Learner, "update", spying_update)
    result = train(config, tmp_path / "run")
    assert result.frames == 256 and result.updates > 0
    steps = torch.cat(seen)
    assert set(steps.tolist()) <= {1.0, 2.0, 3.0} and (steps == 3).any()
