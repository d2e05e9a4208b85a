"""Engine step: counters, rewards, episode end, determinism, partial resets, bad input."""

import math

import pytest
import torch

from swarm_marl import COUNTER_KEYS, SwarmEngagement
from swarm_marl.adversaries import heading_towards, steer
from tests.conftest import duel_scenario


def pursue(engine):
    """Per-unit controls steering every controlled unit at the adversary centroid."""
    alive = engine.adversary_alive[..., None].float()
    centroid = (engine.adversary_state[..., :2] * alive).sum(1) / alive.sum(1).clamp_min(1)
    heading = heading_towards(engine.commander_state[..., :2], centroid[:, None])
    return steer(engine.commander_state, heading, 300.0, engine.config.dynamics)


def run_episode(engine, steps=12):
    history = []
    for _ in range(steps):
        out = engine.step_controls(pursue(engine))
        history.append(
            (
                engine.commander_state.clone(),
                engine.adversary_state.clone(),
                out.reward.clone(),
                {k: v.clone() for k, v in out.counters.items()},
            )
        )
    return history


def test_counters_have_fixed_keys_and_batch_shape():
    engine = SwarmEngagement("paper_s1", num_envs=3, seed=0)
    out = engine.step_controls(pursue(engine))
    assert set(COUNTER_KEYS) <= set(out.counters)
    for value in [*out.counters.values(), out.reward, out.terminated, out.truncated]:
        assert value.shape == (3,)
    assert out.reward.dtype == torch.float32 and out.terminated.dtype == torch.bool


def test_reward_is_the_sum_of_weighted_terms_on_a_hand_built_state():
    scenario = duel_scenario(
        reward={"elimination": 2.0, "superiority": 0.5, "leak": -3.0, "time": -0.1, "lost": -0.25}
    )
    scenario["commander"]["spawn"][0]["count"] = 3
    scenario["adversary"]["spawn"][0]["count"] = 3
    scenario["engagement"] = {"expend_interceptors": True}
    engine = SwarmEngagement(scenario, seed=0)
    v = engine.config.dynamics.v_max
    engine.commander_state[0] = torch.tensor(
        [
            [0.0, 5.0, 0.0, v, 0.0],  # two interceptors on adversary 0 -> superiority kill
            [0.0, -5.0, 0.0, v, 0.0],
            [0.0, 2000.0, 0.0, 30.0, 0.0],  # far away
        ]
    )
    engine.adversary_state[0] = torch.tensor(
        [
            [330.0, 0.0, math.pi, v, 0.0],
            [-3850.0, 0.0, math.pi, 150.0, 0.0],  # leaks this step
            [0.0, -2000.0, 0.0, 30.0, 0.0],  # stays alive
        ]
    )
    out = engine.step_controls(engine.zero_controls(), engine.zero_controls("adversary"))
    c = {k: v.item() for k, v in out.counters.items()}
    assert c["eliminated"] == 1 and c["superiority_kills"] == 1 and c["leaked"] == 1
    assert c["commander_expended"] == 2  # both interceptors struck
    assert c["lost"] == 2 and c["commander_alive"] == 1 and c["adversary_alive"] == 1
    assert out.reward.item() == pytest.approx(2.0 + 0.5 - 3.0 - 0.1 - 0.25 * 2)
    assert sum(t.item() for t in out.reward_terms.values()) == pytest.approx(out.reward.item())
    assert not out.terminated.item() and not out.truncated.item()
    assert engine.episode_totals["eliminated"].item() == 1


def test_zero_sum_adversary_reward():
    engine = SwarmEngagement("paper_s1", num_envs=2, seed=0)
    out = engine.step_controls(pursue(engine))
    assert torch.equal(out.adversary_reward, -out.reward)


def test_weighted_adversary_reward():
    engine = SwarmEngagement(
        duel_scenario(adversary_reward={"mode": "weights", "leak": 4.0, "time": -1.0}), seed=0
    )
    engine.adversary_state[0, 0] = torch.tensor([-3800.0, 0.0, math.pi, 150.0, 0.0])
    out = engine.step_controls(engine.zero_controls(), engine.zero_controls("adversary"))
    assert out.adversary_reward.item() == pytest.approx(4.0 - 1.0)


def test_truncation_at_max_cycles_without_termination():
    engine = SwarmEngagement(duel_scenario(max_cycles=3), seed=0)
    engine.adversary_state[0, 0] = torch.tensor([0.0, 3000.0, 0.0, 30.0, 0.0])
    flags = []
    for _ in range(3):
        out = engine.step_controls(engine.zero_controls(), engine.zero_controls("adversary"))
        flags.append((out.terminated.item(), out.truncated.item()))
    assert flags == [(False, False), (False, False), (False, True)]


def test_same_seed_same_trajectory_different_seed_different():
    a = run_episode(SwarmEngagement("paper_s1", num_envs=2, seed=11))
    b = run_episode(SwarmEngagement("paper_s1", num_envs=2, seed=11))
    c = run_episode(SwarmEngagement("paper_s1", num_envs=2, seed=12))
    for (ca, aa, ra, _), (cb, ab, rb, _) in zip(a, b, strict=True):
        assert torch.equal(ca, cb) and torch.equal(aa, ab) and torch.equal(ra, rb)
    assert not torch.equal(a[0][0], c[0][0])


def test_stochastic_engagement_is_deterministic_per_seed():
    overrides = ["engagement.kill_probability=0.5", "engagement.adversary_lethality=0.3"]
    a = run_episode(SwarmEngagement("paper_easy", num_envs=3, seed=5, overrides=overrides), 8)
    b = run_episode(SwarmEngagement("paper_easy", num_envs=3, seed=5, overrides=overrides), 8)
    assert sum(h[3]["eliminated"].sum().item() for h in a) > 0
    for ha, hb in zip(a, b, strict=True):
        assert all(torch.equal(ha[3][k], hb[3][k]) for k in ha[3])


def test_env_trajectory_does_not_depend_on_batch_size_or_neighbours():
    single = SwarmEngagement("paper_s1", num_envs=1, seed=21)
    batch = SwarmEngagement("paper_s1", num_envs=4, seed=21)
    assert torch.equal(single.commander_state[0], batch.commander_state[0])
    for _ in range(10):
        controls = pursue(batch)
        controls[1:] = torch.randn_like(controls[1:]) * 50  # neighbours do something else
        batch.step_controls(controls)
        single.step_controls(pursue(single))
    torch.testing.assert_close(single.commander_state[0], batch.commander_state[0])
    torch.testing.assert_close(single.adversary_state[0], batch.adversary_state[0])
    assert torch.equal(single.adversary_alive[0], batch.adversary_alive[0])


def test_batch_entries_get_different_spawns():
    engine = SwarmEngagement("paper_s1", num_envs=3, seed=0)
    assert not torch.equal(engine.commander_state[0], engine.commander_state[1])


def test_partial_reset_touches_only_the_chosen_envs():
    engine = SwarmEngagement("paper_s1", num_envs=3, seed=2)
    for _ in range(6):
        engine.step_controls(pursue(engine))
    before = {
        name: getattr(engine, name).clone()
        for name in ("commander_state", "adversary_state", "commander_alive", "step_count")
    }
    totals = {k: v.clone() for k, v in engine.episode_totals.items()}
    engine.reset(seed=9, env_ids=[1])
    for name, value in before.items():
        now = getattr(engine, name)
        assert torch.equal(now[[0, 2]], value[[0, 2]]), name
    assert engine.step_count.tolist() == [6, 0, 6]
    assert all(engine.episode_totals[k][1] == 0 for k in totals)
    assert all(torch.equal(engine.episode_totals[k][[0, 2]], totals[k][[0, 2]]) for k in totals)
    fresh = SwarmEngagement("paper_s1", num_envs=3, seed=9)
    assert torch.equal(engine.commander_state[1], fresh.commander_state[1])
    assert engine.commander_alive[1].all()


def test_reset_without_seed_continues_streams_to_a_new_episode():
    engine = SwarmEngagement("paper_s1", num_envs=1, seed=2)
    first = engine.commander_state.clone()
    engine.reset()
    assert not torch.equal(first, engine.commander_state)
    engine.reset(seed=2)
    assert torch.equal(first, engine.commander_state)


def test_reset_with_boolean_mask():
    engine = SwarmEngagement("paper_s1", num_envs=3, seed=2)
    engine.step_controls(pursue(engine))
    engine.reset(env_ids=torch.tensor([True, False, True]))
    assert engine.step_count.tolist() == [0, 1, 0]


@pytest.mark.parametrize(
    ("controls", "error", "message"),
    [
        (torch.zeros(2, 99, 2), ValueError, r"commander_controls must have shape \(2, 100, 2\)"),
        (torch.zeros(2, 100), ValueError, r"got \(2, 100\)"),
        (torch.full((2, 100, 2), float("nan")), ValueError, "NaN or inf"),
        ([[0.0, 0.0]], TypeError, "must be a torch.Tensor"),
    ],
)
def test_bad_controls_are_rejected_without_changing_state(controls, error, message):
    engine = SwarmEngagement("paper_s1", num_envs=2, seed=0)
    before = engine.commander_state.clone(), engine.step_count.clone()
    with pytest.raises(error, match=message):
        engine.step_controls(controls)
    assert torch.equal(engine.commander_state, before[0])
    assert torch.equal(engine.step_count, before[1])
    engine.step_controls(pursue(engine))  # still works


def test_external_adversary_must_supply_controls():
    engine = SwarmEngagement("paper_s1", seed=0, adversary_strategy="external")
    with pytest.raises(RuntimeError, match="adversary is external"):
        engine.step_controls(pursue(engine))
    engine.step_controls(pursue(engine), engine.zero_controls("adversary"))


def test_bad_env_ids_and_batch_size():
    engine = SwarmEngagement("paper_s1", num_envs=2, seed=0)
    with pytest.raises(ValueError, match=r"env_ids must lie in 0\.\.1"):
        engine.reset(env_ids=[2])
    with pytest.raises(ValueError, match="num_envs must be a positive int"):
        SwarmEngagement("paper_s1", num_envs=0)


def test_spawned_states_respect_limits_and_the_map():
    engine = SwarmEngagement("paper_s1", num_envs=64, seed=0)
    limits = engine.config.dynamics
    for state in (engine.commander_state, engine.adversary_state):
        assert (state[..., 3] >= limits.v_min).all() and (state[..., 3] <= limits.v_max).all()
        assert (state[..., 2] >= -math.pi).all() and (state[..., 2] < math.pi).all()
        assert (state[..., :2].abs() <= torch.tensor([2500.0, 2500.0])).all()


def test_a_full_episode_ends_and_clears_the_easy_stage_with_pursuit():
    engine = SwarmEngagement("paper_easy", num_envs=4, seed=1)
    for _ in range(engine.config.max_cycles):
        out = engine.step_controls(pursue(engine))
        if (out.terminated | out.truncated).all():
            break
    assert out.terminated.all()
    assert (engine.episode_totals["eliminated"] > 40).all()


def test_reset_seeds_follow_the_one_seed_rule():
    import numpy as np

    def spawn(seed, **kwargs):
        engine = SwarmEngagement("paper_s1", num_envs=2, seed=0)
        engine.reset(seed=seed, **kwargs)
        return engine.commander_state.clone()

    reference = spawn(3)
    for seed in (np.int64(3), np.uint16(3), torch.tensor(3), np.array(3)):
        assert torch.equal(spawn(seed), reference)
    per_env = spawn([np.int64(3), torch.tensor(4)], env_ids=[0, 1])
    assert torch.equal(per_env, spawn([3, 4], env_ids=[0, 1]))
    assert torch.equal(spawn(2**64 - 1), spawn(2**64 - 1))
    engine = SwarmEngagement("paper_s1", num_envs=2, seed=0)
    before = engine.commander_state.clone(), engine.spawn_rng.get_state()
    for seed, error in ((-1, ValueError), (2**64, ValueError), (True, TypeError), (1.5, TypeError)):
        with pytest.raises(error, match="seed"):
            engine.reset(seed=seed)
        with pytest.raises(error, match="seed"):
            engine.reset(seed=seed, env_ids=[])  # checked even when nothing is reset
    assert torch.equal(engine.commander_state, before[0])
    assert torch.equal(engine.spawn_rng.keys, before[1]["keys"])
    with pytest.raises(ValueError, match="seed must lie"):
        SwarmEngagement("paper_s1", seed=-1)


def test_exited_weight_counts_attackers_that_leave_the_map():
    def step(**weights):
        engine = SwarmEngagement(
            duel_scenario(reward={"elimination": 1.0, "time": 0.0, **weights}, **extra), seed=0
        )
        engine.adversary_state[0, 0] = torch.tensor([0.0, 7000.0, math.pi / 2, 150.0, 0.0])
        return engine.step_controls(engine.zero_controls(), engine.zero_controls("adversary"))

    extra = {"adversary_reward": {"mode": "weights", "leak": 0.0, "time": 0.0, "exited": -2.0}}
    paper, repelled = step(), step(exited=1.0)
    assert paper.counters["adversary_exited"].item() == 1
    assert paper.reward.item() == 0.0 and repelled.reward.item() == 1.0
    assert repelled.reward_terms["exited"].item() == 1.0
    assert paper.adversary_reward.item() == -2.0
