"""Native TorchRL env after done: done stays set, no reward, nothing moves until a reset."""

import torch
from tensordict import TensorDict

from swarm_marl import make_torchrl_env


def zero_actions(env, td):
    for side in env.acting_sides:
        td[side, "action"] = torch.zeros(env.batch_size[0], 1, env.engine.action_size)
    return td


def engine_rows(env, index):
    """Everything about environment `index` that a step could change."""
    engine = env.engine
    return {
        "commander_state": engine.commander_state[index].clone(),
        "adversary_state": engine.adversary_state[index].clone(),
        "commander_alive": engine.commander_alive[index].clone(),
        "adversary_alive": engine.adversary_alive[index].clone(),
        "step_count": engine.step_count[index].clone(),
        **{f"total_{k}": v[index].clone() for k, v in engine.episode_totals.items()},
        **{
            f"counter_{i}": stream.counters[index].clone()
            for i, stream in enumerate(engine.random_streams)
        },
        **{f"obs_{k}": v[index].clone() for k, v in engine.last_observations.items()},
    }


def assert_rows_equal(a, b):
    assert a.keys() == b.keys()
    for key in a:
        assert torch.equal(a[key], b[key]), key


def test_a_done_env_stepped_again_repeats_its_last_output_without_reward():
    env = make_torchrl_env("paper_s2", num_envs=1, seed=0, max_cycles=2)
    td = env.reset()
    for _ in range(2):
        td = env.step(zero_actions(env, td))["next"]
    assert td["done"].all() and td["commander", "truncated"].all()
    final = td.clone()
    rows = engine_rows(env, 0)
    for _ in range(3):
        out = env.step(zero_actions(env, td.clone()))["next"]
        assert out["done"].all() and out["truncated"].all() and out["commander", "done"].all()
        assert (out["commander", "reward"] == 0).all()
        assert torch.equal(out["commander", "observation"], final["commander", "observation"])
        assert torch.equal(out["info", "eliminated"], final["info", "eliminated"])
        assert_rows_equal(engine_rows(env, 0), rows)
    td = env.reset()
    assert not td["done"].any() and int(env.engine.step_count[0]) == 0


def test_in_a_batch_only_the_finished_env_is_frozen():
    env = make_torchrl_env("paper_s2", num_envs=2, seed=0, max_cycles=3, adversary="external")
    td = zero_actions(env, env.reset())
    td = env.step(td)["next"]
    td = env.reset(TensorDict({"_reset": torch.tensor([[False], [True]])}, batch_size=[2]))
    for _ in range(2):
        td = env.step(zero_actions(env, td))["next"]
    assert td["done"].ravel().tolist() == [True, False]
    frozen = engine_rows(env, 0)
    moving = engine_rows(env, 1)
    actions = zero_actions(env, td.clone())
    actions["commander", "action"][0] = float("nan")  # a finished env's action is not read
    out = env.step(actions)["next"]
    assert out["done"].ravel().tolist() == [True, True]
    assert out["adversary", "done"].ravel().tolist() == [True, True]
    assert float(out["commander", "reward"][0]) == 0.0
    assert float(out["adversary", "reward"][0]) == 0.0
    assert_rows_equal(engine_rows(env, 0), frozen)
    assert int(env.engine.step_count[1]) == int(moving["step_count"]) + 1
    assert not torch.equal(env.engine.commander_state[1], moving["commander_state"])


def test_steps_after_done_do_not_change_the_next_episode():
    def next_episode(extra_steps):
        env = make_torchrl_env("paper_s2", num_envs=2, seed=4, max_cycles=2)
        td = env.reset()
        for _ in range(2 + extra_steps):
            td = env.step(zero_actions(env, td))["next"]
        td = env.reset(TensorDict({"_reset": torch.tensor([[True], [True]])}, batch_size=[2]))
        trace = [td["commander", "observation"]]
        for _ in range(2):
            td = env.step(zero_actions(env, td))["next"]
            trace.append(td["commander", "observation"])
        return torch.stack(trace)

    assert torch.equal(next_episode(0), next_episode(3))


def test_rollout_until_all_done_stops_each_env_where_it_ended():
    env = make_torchrl_env("paper_easy", num_envs=3, seed=1)
    rollout = env.rollout(60, break_when_any_done=False, break_when_all_done=True)
    done = rollout["next", "done"].squeeze(-1)  # (B, T)
    assert done[:, -1].all()
    first_done = done.int().argmax(dim=1)
    assert len(set(first_done.tolist())) > 1  # some envs wait for the others
    assert env.engine.step_count.tolist() == (first_done + 1).tolist()  # not simulated after


def test_collector_style_auto_reset_still_runs():
    env = make_torchrl_env("paper_easy", num_envs=3, seed=2)
    td = env.reset()
    dones = 0
    for _ in range(40):
        td = zero_actions(env, td)
        td, td = env.step_and_maybe_reset(td)
        dones += int(td["done"].sum())  # reset envs are not done any more
    assert dones == 0
    assert int(env.engine.step_count.min()) >= 0
