"""Native batched TorchRL env and the PettingZooWrapper route: specs, resets, seeds."""

import numpy as np
import pytest
import torch
from torchrl.envs import PettingZooWrapper
from torchrl.envs.utils import check_env_specs

import swarm_marl
from swarm_marl import make_torchrl_env, swarm_engagement_v0
from tests.envs.cases import both_adversary_modes, every_scenario


@both_adversary_modes
@every_scenario
def test_native_env_passes_check_env_specs(scenario, adversary):
    env = make_torchrl_env(scenario=scenario, num_envs=3, adversary=adversary)
    check_env_specs(env, seed=0)
    assert env.batch_size == torch.Size([3])
    assert ("commander", "action") in env.full_action_spec.keys(True)
    assert (("adversary", "action") in env.full_action_spec.keys(True)) == (adversary is not None)


@both_adversary_modes
@every_scenario
def test_pettingzoo_wrapper_route_passes_check_env_specs(scenario, adversary):
    env = PettingZooWrapper(
        swarm_engagement_v0.parallel_env(scenario=scenario, adversary=adversary), use_mask=True
    )
    check_env_specs(env, seed=0)


def test_rollout_with_auto_reset_and_rewards():
    env = make_torchrl_env("paper_easy", num_envs=4, adversary="external", seed=0)
    rollout = env.rollout(30, break_when_any_done=False)
    assert rollout.batch_size == torch.Size([4, 30])
    assert rollout["next", "done"].any()  # paper_easy ends quickly
    reward = rollout["next", "commander", "reward"]
    torch.testing.assert_close(rollout["next", "adversary", "reward"], -reward)
    assert rollout["next", "info", "eliminated"].max() > 0


@both_adversary_modes
def test_only_acting_groups_appear(adversary):
    env = make_torchrl_env("paper_s2", num_envs=2, adversary=adversary, seed=0)
    groups = {"commander"} if adversary is None else {"commander", "adversary"}
    specs = (env.full_observation_spec, env.full_action_spec, env.full_reward_spec)
    for spec in (*specs, env.full_done_spec):
        assert {key for key in spec.keys() if key in ("commander", "adversary")} == groups  # noqa: SIM118
    rollout = env.rollout(3)
    assert set(rollout["next"].keys()) & {"commander", "adversary"} == groups


@both_adversary_modes
def test_infos_per_group_and_episode_figures_at_the_root(adversary):
    env = make_torchrl_env("paper_s2", num_envs=2, adversary=adversary, seed=0)
    td = env.reset()
    assert td["commander", "info", "groups"].shape == (2, 1)
    assert (td["commander", "info", "groups"] == 0).all()  # nothing formed before a step
    td = env.rand_step(td)["next"]
    info = td["commander", "info"]
    assert set(info.keys()) == {
        "eliminated", "leaked", "lost", "commander_alive", "adversary_alive", "groups", "step"
    }  # fmt: skip
    assert torch.equal(info["groups"][:, 0], td["info", "groups"])
    assert ((info["groups"] >= 1) & (info["groups"] <= 5)).all()
    assert torch.equal(info["eliminated"][:, 0], td["info", "eliminated"])
    assert (info["step"] == 1).all()
    if adversary == "external":
        groups = td["adversary", "info", "groups"]
        assert ((groups >= 1) & (groups <= 5)).all()
        assert torch.equal(groups[:, 0], env.engine.last_decoded["adversary"].group_count)


def test_render_draws_a_chosen_env():
    env = make_torchrl_env("paper_s2", num_envs=2, seed=0)
    env.reset()
    first, second = env.render(), env.render(env_index=1)
    assert first.dtype == np.uint8 and first.ndim == 3 and first.shape[2] == 3
    assert not np.array_equal(first, second)
    assert np.array_equal(env.render(mode="rgb_array", env_index=0), first)
    with pytest.raises(ValueError, match=r"env_index must lie in 0\.\.1"):
        env.render(env_index=2)
    with pytest.raises(ValueError, match="mode must be one of"):
        env.render(mode="ansi")
    env.close()


def test_torchrl_video_recording(tmp_path):
    from torchrl.record import PixelRenderTransform, VideoRecorder
    from torchrl.record.loggers import CSVLogger

    logger = CSVLogger("swarm", log_dir=str(tmp_path), video_format="pt")
    env = make_torchrl_env("paper_easy", num_envs=2, seed=0)
    env = env.append_transform(PixelRenderTransform())
    env = env.append_transform(VideoRecorder(logger=logger, tag="episode"))
    env.rollout(3)
    env.transform[-1].dump()
    (path,) = tmp_path.rglob("episode_*.pt")
    video = torch.load(path)
    assert video.dtype == torch.uint8 and video.shape[:3] == (1, 4, 3)  # reset + 3 steps


def test_partial_reset_touches_only_flagged_envs():
    env = make_torchrl_env("paper_s1", num_envs=3)
    td = env.reset()
    td = env.rand_step(td)
    before = env.engine.commander_state.clone()
    steps_before = env.engine.step_count.clone()
    reset = torch.tensor([[False], [True], [False]])
    from tensordict import TensorDict

    env.reset(TensorDict({"_reset": reset}, batch_size=[3]))
    assert env.engine.step_count.tolist() == [int(steps_before[0]), 0, int(steps_before[2])]
    assert torch.equal(env.engine.commander_state[[0, 2]], before[[0, 2]])


def test_same_seed_same_rollout():
    def run():
        env = make_torchrl_env("paper_s2", num_envs=2)
        env.set_seed(5)
        gen = torch.Generator().manual_seed(0)
        td = env.reset()
        rewards = []
        for _ in range(6):
            td["commander", "action"] = torch.rand(2, 1, 21, generator=gen) * 2 - 1
            td = env.step(td)
            rewards.append(td["next", "commander", "reward"].clone())
            td = td["next"]
        return torch.stack(rewards), td["commander", "observation"]

    (ra, oa), (rb, ob) = run(), run()
    assert torch.equal(ra, rb) and torch.equal(oa, ob)


def test_every_adapter_gives_the_same_trajectory_for_the_same_seed():
    """PettingZoo, Gymnasium and env 0 of the batched TorchRL env: identical observations."""
    import gymnasium

    gen = np.random.default_rng(0)
    actions = [gen.uniform(-1, 1, 21).astype(np.float32) for _ in range(6)]

    pz = swarm_engagement_v0.parallel_env(scenario="paper_s1")
    pz_obs = [pz.reset(seed=9)[0]["commander_0"]]
    pz_obs += [pz.step({"commander_0": a})[0]["commander_0"] for a in actions]

    gym = gymnasium.make("swarm_marl/Commander-v0", scenario="paper_s1")
    gym_obs = [gym.reset(seed=9)[0]] + [gym.step(a)[0] for a in actions]

    trl = swarm_marl.make_torchrl_env("paper_s1", num_envs=3)
    trl.set_seed(9)
    td = trl.reset()
    trl_obs = [td["commander", "observation"][0, 0].numpy()]
    for a in actions:
        batch = torch.rand(3, 1, 21) * 2 - 1  # the other envs do something else
        batch[0, 0] = torch.as_tensor(a)
        td["commander", "action"] = batch
        td = trl.step(td)["next"]
        trl_obs.append(td["commander", "observation"][0, 0].numpy())

    for p, g, t in zip(pz_obs, gym_obs, trl_obs, strict=True):
        np.testing.assert_array_equal(p, g)
        np.testing.assert_allclose(p, t, atol=1e-5)
