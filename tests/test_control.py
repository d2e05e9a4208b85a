"""Action decoding: group counts, slot order, sampled control statistics, bad actions."""

import math

import pytest
import torch

from swarm_marl import SwarmEngagement
from swarm_marl.core.rng import BatchRandom
from tests.conftest import duel_scenario


def two_blob_engine(units=2000, num_envs=1, seed=0):
    """Controlled units in two tight blobs, west (x=-1000) and east (x=+1000)."""
    scenario = duel_scenario()
    scenario["commander"]["spawn"] = [
        {"count": units // 2, "mean": [-1000.0, 0.0, 0.0, 100.0, 0.0], "std": [50, 50, 0, 0, 0]},
        {"count": units // 2, "mean": [1000.0, 0.0, 0.0, 100.0, 0.0], "std": [50, 50, 0, 0, 0]},
    ]
    return SwarmEngagement(scenario, num_envs=num_envs, seed=seed)


def action_for(engine, groups, slots):
    """Build a raw action: `groups` groups, slot params given in control units."""
    cfg, limits = engine.config.action, engine.config.dynamics
    action = torch.zeros(engine.num_envs, cfg.action_size)
    action[:, 0] = -1 + (2 * groups - 1) / cfg.max_groups  # centre of the group-count bin
    var_max = torch.tensor(cfg.std_max) ** 2
    for g, (mean_v, mean_w, std_v, std_w) in enumerate(slots):
        action[:, 1 + 4 * g] = mean_v / limits.u_v_max
        action[:, 2 + 4 * g] = mean_w / limits.u_omega_max
        action[:, 3 + 4 * g] = 2 * std_v**2 / var_max[0] - 1
        action[:, 4 + 4 * g] = 2 * std_w**2 / var_max[1] - 1
    return action


@pytest.mark.parametrize(
    ("a0", "groups"), [(-1.0, 1), (-0.61, 1), (-0.59, 2), (0.0, 3), (0.99, 5), (1.0, 5), (7.0, 5)]
)
def test_group_count_bins(a0, groups):
    engine = SwarmEngagement("paper_s1", seed=0)
    action = torch.zeros(1, engine.action_size)
    action[0, 0] = a0
    assert engine.decode("commander", action).requested_groups.item() == groups


def test_requested_means_and_variances_show_up_in_the_sampled_controls():
    engine = two_blob_engine()
    slots = [(40.0, -0.2, 20.0, 0.1), (-30.0, 0.3, 35.0, 0.25)]
    decoded = engine.decode("commander", action_for(engine, 2, slots))
    x = engine.commander_state[0, :, 0]
    # slot 0 is the western group, slot 1 the eastern one
    assert (decoded.slots[0][x < 0] == 0).all() and (decoded.slots[0][x > 0] == 1).all()
    for slot, (mean_v, mean_w, std_v, std_w) in enumerate(slots):
        u = decoded.controls[0][decoded.slots[0] == slot]  # (1000, 2)
        n = len(u)
        for axis, mean, std in ((0, mean_v, std_v), (1, mean_w, std_w)):
            sample_mean, sample_std = u[:, axis].mean().item(), u[:, axis].std().item()
            assert abs(sample_mean - mean) < 5 * std / math.sqrt(n)  # 5 standard errors
            assert abs(sample_std - std) < 5 * std / math.sqrt(2 * n)


def test_unused_slots_are_ignored():
    engine = two_blob_engine(units=200)
    slots = [(10.0, 0.0, 1.0, 0.01), (20.0, 0.0, 1.0, 0.01), (90.0, 0.5, 40.0, 0.3)]
    a = engine.decode("commander", action_for(engine, 2, slots))
    b_action = action_for(engine, 2, [*slots[:2], (-90.0, -0.5, 1.0, 0.01)])
    engine2 = two_blob_engine(units=200)
    b = engine2.decode("commander", b_action)
    assert torch.equal(a.slots, b.slots)
    torch.testing.assert_close(a.controls, b.controls)


def test_decoded_groups_do_not_depend_on_unit_order():
    a, b = two_blob_engine(units=300, seed=2), two_blob_engine(units=300, seed=2)
    state = torch.randn(1, 300, 5) * torch.tensor([800.0, 800.0, 1.0, 10.0, 0.1])
    perm = torch.randperm(300, generator=torch.Generator().manual_seed(0))
    a.commander_state, b.commander_state = state.clone(), state[:, perm].clone()
    action = action_for(a, 4, [(10.0 * g, 0.0, 5.0, 0.05) for g in range(4)])
    da, db = a.decode("commander", action), b.decode("commander", action)
    assert torch.equal(da.slots[:, perm], db.slots)
    sizes_a = torch.bincount(da.slots[0], minlength=4)
    sizes_b = torch.bincount(db.slots[0], minlength=4)
    assert torch.equal(sizes_a, sizes_b)


def test_fewer_alive_units_than_groups():
    engine = SwarmEngagement("paper_s1", seed=0)
    engine.commander_alive[0, 2:] = False
    decoded = engine.decode("commander", action_for(engine, 5, [(0, 0, 1, 0.01)] * 5))
    assert decoded.group_count.item() == 2
    assert (decoded.slots[0, 2:] == -1).all()
    assert (decoded.controls[0, 2:] == 0).all()
    assert set(decoded.slots[0, :2].tolist()) == {0, 1}


def test_no_alive_unit():
    engine = SwarmEngagement("paper_s1", seed=0)
    engine.commander_alive[:] = False
    decoded = engine.decode("commander", torch.zeros(1, engine.action_size))
    assert decoded.group_count.item() == 0 and (decoded.controls == 0).all()


def test_out_of_range_actions_are_clipped():
    engine = SwarmEngagement("paper_s1", seed=0)
    big = torch.full((1, engine.action_size), 5.0)
    one = torch.ones(1, engine.action_size)
    a = engine.decode("commander", big)
    engine2 = SwarmEngagement("paper_s1", seed=0)
    b = engine2.decode("commander", one)
    torch.testing.assert_close(a.controls, b.controls)
    torch.testing.assert_close(a.means, b.means)


@pytest.mark.parametrize(
    ("action", "error", "message"),
    [
        (torch.zeros(1, 20), ValueError, r"commander: action must have shape \(1, 21\)"),
        (torch.full((1, 21), float("nan")), ValueError, "commander: action contains NaN"),
        (torch.zeros(1, 21, dtype=torch.int64), TypeError, "dtype must be floating point"),
        ([0.0] * 21, TypeError, "must be a torch.Tensor"),
    ],
)
def test_malformed_actions_are_rejected_and_the_engine_keeps_working(action, error, message):
    engine = SwarmEngagement("paper_s1", seed=0)
    before = engine.commander_state.clone()
    with pytest.raises(error, match=message):
        engine.step(action)
    assert torch.equal(before, engine.commander_state)
    engine.step(torch.zeros(1, engine.action_size))


def test_same_seed_same_decoded_controls():
    def run(seed):
        engine = SwarmEngagement("paper_s1", num_envs=2, seed=seed)
        return engine.decode(
            "commander", torch.rand(2, 21, generator=torch.Generator().manual_seed(0)) * 2 - 1
        ).controls

    assert torch.equal(run(4), run(4))
    assert not torch.equal(run(4), run(5))


def test_external_adversary_needs_an_action_and_uses_its_groups():
    engine = SwarmEngagement("paper_s1", num_envs=2, seed=0, adversary_strategy="external")
    with pytest.raises(ValueError, match="adversary is external"):
        engine.step(torch.zeros(2, 21))
    out = engine.step(torch.zeros(2, 21), torch.ones(2, 21))
    assert out.decoded["adversary"].requested_groups.tolist() == [5, 5]
    assert "adversary" in out.observations


def test_scripted_adversary_ignores_an_adversary_action():
    engine = SwarmEngagement("paper_s1", seed=0)
    out = engine.step(torch.zeros(1, 21), torch.ones(1, 21))
    assert set(out.decoded) == {"commander"}


def test_velocity_features_option():
    engine = SwarmEngagement(
        "paper_s1", seed=0, overrides=["action.group_features=positions_velocities"]
    )
    decoded = engine.decode("commander", torch.ones(1, 21))
    assert decoded.group_count.item() == 5
    assert isinstance(engine.commander_rng, BatchRandom)


def test_groups_persist_between_steps_and_a_reset_forgets_them():
    engine = two_blob_engine(units=300, num_envs=2, seed=3)
    action = action_for(engine, 2, [(0.0, 0.0, 1.0, 0.01)] * 2)
    first = engine.decode("commander", action)
    controller = engine.group_controller
    features = controller.features(engine.commander_state)
    alive = engine.commander_alive
    _, warm = controller.warm_start("commander", first.group_count, features, alive)
    assert warm.all()
    # same state, warm start from the last groups: the same groups, found at once
    again = engine.decode("commander", action)
    assert torch.equal(first.slots, again.slots)
    engine.reset(env_ids=[1])
    _, warm = controller.warm_start("commander", first.group_count, features, alive)
    assert warm.tolist() == [True, False]
    # another group count starts cold
    assert controller.warm_start("commander", torch.tensor([3, 3]), features, alive) == (
        None,
        None,
    )


def test_warm_start_moves_each_group_with_its_units():
    engine = two_blob_engine(units=300, num_envs=2, seed=3)
    action = action_for(engine, 2, [(0.0, 0.0, 1.0, 0.01)] * 2)
    first = engine.decode("commander", action)
    controller = engine.group_controller
    shift = torch.tensor([0.05, -0.02])  # every unit moves, and group 1 loses its units
    features = controller.features(engine.commander_state) + shift
    labels = controller.memory["commander"][1]
    alive = engine.commander_alive & ~((labels == 1) & (torch.arange(2)[:, None] == 1))
    init, warm = controller.warm_start("commander", first.group_count, features, alive)
    assert warm.all()
    for env in range(2):
        for group in range(2):
            members = (labels[env] == group) & alive[env]
            if members.any():
                expected = features[env][members].mean(0)
            else:  # no unit left: the old centroid
                expected = controller.memory["commander"][0][env, group]
            torch.testing.assert_close(init[env, group], expected)


def test_a_bad_adversary_action_leaves_the_commander_groups_alone():
    scenario = duel_scenario()
    engine = SwarmEngagement(scenario, num_envs=1, seed=0, adversary_strategy="external")
    action = action_for(engine, 2, [(0.0, 0.0, 1.0, 0.01)] * 2)
    engine.step(action, action)
    before = engine.group_controller.memory["commander"][0].clone()
    with pytest.raises(ValueError, match="adversary"):
        engine.step(action, torch.full_like(action, float("nan")))
    assert torch.equal(engine.group_controller.memory["commander"][0], before)
