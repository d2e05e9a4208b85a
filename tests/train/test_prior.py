"""Prior data from the heuristic commander or a saved policy: collection, mixed batches,
cloning, a run."""

import pytest
import torch

from swarm_marl.cli import main
from swarm_marl.config import ConfigError
from swarm_marl.sides.baselines import HeuristicCommander
from swarm_marl.sides.policy_files import save_policy
from swarm_marl.train import builders, load_run_config
from swarm_marl.train.learner import cloning_weight
from swarm_marl.train.loop import Learner
from swarm_marl.train.metrics import read_metrics
from swarm_marl.train.prior import (
    HeuristicPolicy,
    TeacherLabels,
    behaviour_cloning_loss,
    collect_prior,
    stored_action_values,
    teacher_key,
)
from swarm_marl.train.stopping import StopRequest

pytestmark = pytest.mark.slow  # training runs with prior data

ACTION = builders.side_keys("commander")["action"]
REWARD = ("next", *builders.side_keys("commander")["reward"])
PRIOR = [
    "agent.prior.source=heuristic",
    "agent.prior.frames=256",
    "agent.replay.batch_size=32",
    "agent.network.features=32",
    "agent.network.hidden=[32]",
]


def _config(*extra: str):
    return load_run_config("quick", "td3_small", [*PRIOR, *extra])


def _stage_env(config, num_envs: int = 4, seed: int = 3):
    return builders.make_env(config.curriculum.stages[1], num_envs, seed=seed)


def test_heuristic_policy_writes_the_heuristic_action_of_every_part():
    config = _config()
    stage = config.curriculum.stages[1].model_copy(
        update={"scenarios": {"paper_s1": 1.0, "paper_s2": 1.0}}
    )
    env = builders.make_env(stage, 4, seed=5)
    td = env.reset()
    commanders = [HeuristicCommander(seed=i) for i in range(len(env.parts))]
    expected = torch.cat([c(part.engine) for c, part in zip(commanders, env.parts, strict=True)])
    action = HeuristicPolicy(env)(td).get(ACTION)
    assert action.shape == (4, 1, 21)
    torch.testing.assert_close(action[:, 0], expected)


def test_collect_prior_gives_flat_scaled_transitions_inside_the_action_box():
    config = _config()
    prior = collect_prior(_stage_env(config), 100, 32, reward_scale=0.1, seed=0)
    assert prior.shape == (128,)  # rounded up to whole batches
    action = prior.get(ACTION)
    assert action.abs().max() <= 1.0 and torch.isfinite(action).all()
    unscaled = collect_prior(_stage_env(config), 100, 32, reward_scale=1.0, seed=0)
    torch.testing.assert_close(prior.get(REWARD), 0.1 * unscaled.get(REWARD))


def test_update_batches_mix_online_and_prior_rows():
    config = _config("agent.prior.ratio=0.25")
    env = _stage_env(config)
    learner = Learner.build(config, env)
    online = collect_prior(env, 64, 32, 0.1)
    online.get(ACTION).zero_()  # mark the online rows
    learner.replay.extend(online)
    learner.set_prior(collect_prior(_stage_env(config, seed=9), 64, 32, 0.1))
    sample = learner.sample(config.agent)
    assert sample.shape == (32,)
    assert builders.prior_batch_size(config.agent) == 8
    assert (sample.get(ACTION)[:24] == 0).all()
    assert (sample.get(ACTION)[24:] != 0).any(dim=-1).all()


def test_warm_start_clones_the_heuristic_and_td3_bc_adds_the_cloning_term():
    torch.manual_seed(0)
    config = _config("agent.prior.bc_alpha=2.5", "agent.optim.actor_lr=0.001")
    env = _stage_env(config)
    learner = Learner.build(config, env)
    learner.set_prior(collect_prior(env, 256, 32, 0.1))
    before = behaviour_cloning_loss(learner.actor, learner.prior).item()
    with StopRequest() as stop:
        figures = learner.pretrain(config.agent, 150, stop)
    after = behaviour_cloning_loss(learner.actor, learner.prior).item()
    assert after < 0.5 * before, (before, after)
    assert set(figures) == {"pretrain/bc", "pretrain/qvalue"}
    learner.replay.extend(learner.prior)
    with StopRequest() as stop:
        losses, steps = learner.update(config.agent, 0, stop)
    assert steps == config.agent.collector.updates_per_batch
    assert {"loss/qvalue", "loss/actor", "loss/bc"} <= set(losses)


def test_heuristic_prior_is_refused_when_the_adversary_learns():
    with pytest.raises(ConfigError, match=r"agent\.prior\.source"):
        load_run_config(
            "s1_only",
            "td3_small",
            ["agent.prior.source=heuristic", "side=adversary", "opponent=scripted:direct"],
        )


def _saved_policy(path, side: str, seed: int = 0):
    """An untrained small actor of `side`, saved as a policy file."""
    torch.manual_seed(seed)
    config = _config()
    scenario = builders.stage_scenario_config(config.curriculum.stages[1])
    actor = builders.make_actor(config.agent, scenario, side)
    save_policy(
        path, actor.module.state_dict(), config.agent.model_dump(), scenario.model_dump(), side
    )
    return actor


@pytest.mark.parametrize(
    ("source", "message"),
    [
        ("'policy:'", "is not a prior source"),
        ("scripted:direct", "is not a prior source"),
        ("policy:/no/such/file.pt", "no policy file"),
    ],
)
def test_bad_prior_sources_are_refused_by_name(source, message):
    with pytest.raises(ConfigError, match=rf"agent\.prior\.source.*{message}"):
        _config(f"agent.prior.source={source}")


def test_a_policy_prior_must_act_for_the_learning_side(tmp_path):
    _saved_policy(tmp_path / "attacker.pt", "adversary")
    with pytest.raises(ConfigError, match="is a policy of the adversary, and the commander learns"):
        _config(f"agent.prior.source=policy:{tmp_path / 'attacker.pt'}")
    config = load_run_config(
        "s1_only",
        "td3_small",
        [
            f"agent.prior.source=policy:{tmp_path / 'attacker.pt'}",
            "side=adversary",
            "opponent=pool:pool/commander",
        ],
    )
    assert config.agent.prior.source.startswith("policy:")


def test_a_policy_prior_of_another_observation_size_is_refused_before_collecting(tmp_path):
    config = _config()
    scenario = builders.stage_scenario_config(config.curriculum.stages[1])
    other = scenario.model_copy(update={"observation": scenario.observation.model_copy(
        update={"n_components": scenario.observation.n_components + 1})})  # fmt: skip
    actor = builders.make_actor(config.agent, other, "commander")
    path = tmp_path / "wider.pt"
    save_policy(path, actor.module.state_dict(), config.agent.model_dump(), other.model_dump())
    source = f"policy:{path}"
    with pytest.raises(ValueError, match=r"takes observations of \d+ and actions of \d+"):
        collect_prior(
            _stage_env(_config(f"agent.prior.source={source}")), 64, 32, 0.1, source=source
        )


def test_policy_prior_transitions_carry_the_saved_actor_deterministic_actions(tmp_path):
    actor = _saved_policy(tmp_path / "commander.pt", "commander", seed=4)
    config = _config(f"agent.prior.source=policy:{tmp_path / 'commander.pt'}")
    prior = collect_prior(
        _stage_env(config), 64, 32, 0.1, source=config.agent.prior.source, side="commander"
    )
    with torch.no_grad():
        expected = actor(prior.exclude(ACTION)).get(ACTION)
    torch.testing.assert_close(prior.get(ACTION), expected)
    heuristic = collect_prior(_stage_env(config), 64, 32, 0.1)
    assert not torch.allclose(prior.get(ACTION), heuristic.get(ACTION))


def _tiny_run(folder, frames: int, *options: str) -> None:
    """`swarm-marl train quick` with prior data, a tiny network and `frames` frames."""
    options = (
        *PRIOR,
        *options,
        f"total_frames={frames}",
        f"eval_every_frames={frames}",
        "eval_episodes=2",
        "agent.collector.num_envs=8",
        "agent.collector.frames_per_batch=64",
        "agent.collector.init_random_frames=0",
        "agent.collector.updates_per_batch=2",
    )
    sets = [arg for option in options for arg in ("--set", option)]
    assert main(["train", "quick", "--agent", "td3_small", *sets, "--run-dir", str(folder)]) == 0


def test_a_run_with_prior_data_logs_the_warm_start_and_the_cloning_loss(tmp_path, capsys):
    folder = tmp_path / "prior"
    _tiny_run(folder, 256, "agent.prior.pretrain_updates=8", "agent.prior.bc_alpha=2.5")
    out = " ".join(capsys.readouterr().out.split())
    assert "prior: 256 frames of heuristic" in out and "warm start 8 updates" in out
    series = read_metrics(folder / "metrics.csv")
    assert "pretrain/bc" in series and "loss/bc" in series


TEACHER = teacher_key("commander")


@pytest.mark.parametrize(
    ("options", "message"),
    [
        (["agent.prior.source=none", "agent.prior.bc_alpha=0.5"], "needs a prior source"),
        (["agent.prior.bc_alpha=0"], "bc_alpha > 0"),
        (
            ["agent.prior.bc_alpha=0.5", "agent.collector.backend=process"],
            "needs collector.backend 'direct', got 'process'",
        ),
    ],
)
def test_online_labels_need_a_source_a_cloning_term_and_a_direct_collector(options, message):
    with pytest.raises(ConfigError, match=rf"agent\.prior\.label_online.*{message}"):
        _config("agent.prior.label_online=true", *options)


def test_teacher_labels_write_the_heuristic_action_and_leave_the_action_alone():
    env = _stage_env(_config())
    td = env.reset()
    td.set(ACTION, torch.zeros(4, 1, 21))
    expected = HeuristicPolicy(env)(td.clone()).get(ACTION)
    labelled = TeacherLabels(HeuristicPolicy(env))(td)
    torch.testing.assert_close(labelled.get(TEACHER), expected)
    assert (labelled.get(ACTION) == 0).all()


def test_with_online_labels_the_cloning_term_covers_every_row_of_a_batch():
    torch.manual_seed(0)
    config = _config("agent.prior.bc_alpha=0.5", "agent.prior.label_online=true")
    env = _stage_env(config)
    learner = Learner.build(config, env)
    prior = collect_prior(env, 64, 32, 0.1, labelled=True)
    torch.testing.assert_close(prior.get(TEACHER), prior.get(ACTION))
    online = collect_prior(_stage_env(config, seed=9), 64, 32, 0.1, labelled=True)
    online.get(TEACHER).zero_()  # online rows: a teacher action unlike the behaviour's
    learner.replay.extend(online)
    learner.set_prior(prior)
    sample = learner.sample(config.agent)
    _, parts = learner.actor_objective(config.agent, sample)
    expected = behaviour_cloning_loss(learner.actor, sample, "commander", TEACHER).item()
    assert parts["loss/bc"] == pytest.approx(expected)
    first_prior_row = sample.shape[0] - builders.prior_batch_size(config.agent)
    prior_rows_only = behaviour_cloning_loss(learner.actor, sample[first_prior_row:]).item()
    assert parts["loss/bc"] != pytest.approx(prior_rows_only)


def _q_filter_learner():
    return _learner_with_prior("agent.prior.bc_alpha=0.5", "agent.prior.q_filter=true")


def _learner_with_prior(*options: str):
    """A learner with 64 online and 64 prior rows (other seeds), built from `options`."""
    torch.manual_seed(0)
    config = _config(*options)
    env = _stage_env(config)
    learner = Learner.build(config, env)
    learner.replay.extend(collect_prior(_stage_env(config, seed=9), 64, 32, 0.1))
    learner.set_prior(collect_prior(env, 64, 32, 0.1))
    return config, learner


def test_the_q_filter_clones_only_the_prior_rows_the_critic_rates_above_the_actor():
    config, learner = _q_filter_learner()
    sample = learner.sample(config.agent)
    rows = sample[sample.shape[0] - builders.prior_batch_size(config.agent) :]
    _, parts = learner.actor_objective(config.agent, sample)
    # the critic's own view, computed here without the loss's vmap
    params, value = (
        learner.loss.qvalue_network_params[0],
        learner.loss.tensor_keys.state_action_value,
    )
    with torch.no_grad(), params.to_module(learner.loss.qvalue_network):
        stored = learner.loss.qvalue_network(rows.clone()).get(value)
        acted = learner.loss.qvalue_network(learner.actor(rows.exclude(ACTION))).get(value)
    keep = stored.squeeze(-1) > acted.squeeze(-1)
    assert 0 < keep.sum() < keep.numel(), "the check needs rows on both sides"
    torch.testing.assert_close(stored_action_values(learner.loss, rows), stored.squeeze(-1))
    predicted = learner.actor(rows.exclude(ACTION)).get(ACTION).detach()
    per_row = (predicted - rows.get(ACTION)).pow(2).flatten(1).mean(1)
    assert parts["loss/bc"].item() == pytest.approx((per_row * keep).mean().item(), rel=1e-5)
    assert parts["loss/bc_kept"].item() == pytest.approx(keep.float().mean().item())
    unfiltered = behaviour_cloning_loss(learner.actor, rows).item()
    assert parts["loss/bc"].item() < unfiltered


def test_a_q_filtered_update_logs_the_share_of_prior_rows_kept():
    config, learner = _q_filter_learner()
    with StopRequest() as stop:
        losses, _ = learner.update(config.agent, 0, stop)
    assert 0.0 <= losses["loss/bc_kept"] <= 1.0
    assert {"loss/qvalue", "loss/actor", "loss/bc"} <= set(losses)


@pytest.mark.parametrize(
    ("options", "message"),
    [
        (["agent.prior.source=none", "agent.prior.bc_alpha=0.5"], "needs a prior source"),
        (["agent.prior.bc_alpha=0"], "bc_alpha > 0"),
        (["agent.prior.bc_alpha=0.5", "agent.prior.label_online=true"], "choose one"),
    ],
)
def test_the_q_filter_needs_prior_rows_and_a_cloning_term(options, message):
    with pytest.raises(ConfigError, match=rf"agent\.prior\.q_filter.*{message}"):
        _config("agent.prior.q_filter=true", *options)


def test_the_cloning_weight_falls_linearly_to_zero_and_stays_there():
    assert [cloning_weight(4, n) for n in (0, 1, 2, 4, 9)] == [1.0, 0.75, 0.5, 0.0, 0.0]
    assert cloning_weight(0, 10**6) == 1.0


def test_a_decayed_cloning_term_leaves_the_normalised_critic_term_alone():
    config, learner = _learner_with_prior(
        "agent.prior.bc_alpha=0.5", "agent.prior.bc_decay_updates=8"
    )
    sample = learner.sample(config.agent)
    full, full_parts = learner.actor_objective(config.agent, sample, updates_done=0)
    half, parts = learner.actor_objective(config.agent, sample, updates_done=4)
    gone, gone_parts = learner.actor_objective(config.agent, sample, updates_done=8)
    bc = parts["loss/bc"]
    assert bc > 0
    torch.testing.assert_close(full_parts["loss/bc"], bc)
    torch.testing.assert_close(half, full - 0.5 * bc)
    torch.testing.assert_close(gone, full - bc)
    weights = [p["loss/bc_weight"].item() for p in (full_parts, parts, gone_parts)]
    assert weights == [1.0, 0.5, 0.0] and "loss/bc" not in gone_parts


def test_an_update_batch_averages_the_cloning_loss_over_the_steps_that_had_it():
    config, learner = _learner_with_prior(
        "agent.prior.bc_alpha=0.5",
        "agent.prior.bc_decay_updates=4",
        "agent.collector.updates_per_batch=8",
        "agent.loss.policy_delay=1",
    )
    with StopRequest() as stop:
        losses, steps = learner.update(config.agent, 0, stop)
        later, _ = learner.update(config.agent, 8, stop)
    assert steps == 8
    assert losses["loss/bc_weight"] == pytest.approx((1 + 0.75 + 0.5 + 0.25) / 8)
    assert later["loss/bc_weight"] == 0 and "loss/bc" not in later
    real = learner.actor_objective

    def every_other_step(agent, sample, updates_done=0):
        objective, _ = real(agent, sample, updates_done)
        return objective, {"part": torch.tensor(3.0)} if updates_done % 2 else {}

    learner.actor_objective = every_other_step
    with StopRequest() as stop:
        losses, _ = learner.update(config.agent, 0, stop)
    assert losses["part"] == 3.0  # the mean over the four steps that logged it


def test_the_cloning_decay_needs_a_cloning_term():
    with pytest.raises(ConfigError, match=r"agent\.prior\.bc_decay_updates.*bc_alpha > 0"):
        _config("agent.prior.bc_decay_updates=100", "agent.prior.bc_alpha=0")


def test_a_run_with_online_labels_stores_the_heuristic_action_of_every_state(tmp_path):
    from swarm_marl.train.checkpoint import load_replay

    folder = tmp_path / "labelled"
    _tiny_run(folder, 128, "agent.prior.bc_alpha=0.5", "agent.prior.label_online=true")
    rows = load_replay(next(folder.glob("replay-*.pt")))
    teacher, action = rows.get(TEACHER), rows.get(ACTION)
    assert teacher.shape == action.shape and torch.isfinite(teacher).all()
    assert not torch.allclose(teacher, action)  # noisy actions of the learner, labels
    assert "loss/bc" in read_metrics(folder / "metrics.csv")


def test_seed_curves_average_the_frames_every_run_evaluated(tmp_path):
    from swarm_marl.train.metrics import plot_seed_curves, seed_curves

    runs = []
    for index, rows in enumerate([[(0, 1.0), (10, 3.0)], [(0, 3.0), (10, 5.0), (20, 9.0)]]):
        folder = tmp_path / f"seed{index}"
        folder.mkdir()
        lines = ["frames,key,value"] + [f"{f},eval/return,{v}" for f, v in rows]
        lines += [f"{f},loss/qvalue,{v / 10}" for f, v in rows]
        (folder / "metrics.csv").write_text("\n".join(lines) + "\n")
        runs.append(folder)
    assert seed_curves(runs) == ([0, 10], [2.0, 4.0], [1.0, 3.0], [3.0, 5.0])
    assert seed_curves(runs, "loss/qvalue") == ([0, 10], [0.2, 0.4], [0.1, 0.3], [0.3, 0.5])
    out = plot_seed_curves({"td3": runs}, tmp_path / "curves.png", {"heuristic": 4.5})
    assert out is not None and (tmp_path / "curves.png").read_bytes()[:4] == b"\x89PNG"
    out = plot_seed_curves(
        {"td3": runs}, tmp_path / "loss.png", key="loss/qvalue", ylabel="TD loss"
    )
    assert out is not None and (tmp_path / "loss.png").read_bytes()[:4] == b"\x89PNG"
    assert plot_seed_curves({"td3": runs}, tmp_path / "none.png", key="no/such/metric") is None


def test_the_same_config_and_seed_give_the_same_metrics(tmp_path):
    """Reproducibility on one machine: every logged figure but the timings is equal."""
    options = [
        *PRIOR,
        "agent.prior.pretrain_updates=4",
        "agent.prior.bc_alpha=0.5",
        "total_frames=256",
        "eval_every_frames=128",
        "eval_episodes=2",
        "agent.collector.num_envs=8",
        "agent.collector.frames_per_batch=64",
        "agent.collector.init_random_frames=64",
        "agent.collector.updates_per_batch=2",
        "seed=3",
    ]
    sets = [arg for option in options for arg in ("--set", option)]
    rows = []
    for name in ("a", "b"):
        folder = tmp_path / name
        command = ["train", "quick", "--agent", "td3_small", *sets, "--run-dir", str(folder)]
        assert main(command) == 0
        series = read_metrics(folder / "metrics.csv")
        rows.append({key: value for key, value in series.items() if not key.startswith("perf/")})
    assert rows[0] == rows[1]
    assert "eval/return" in rows[0] and "loss/bc" in rows[0]
