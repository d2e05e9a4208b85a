"""`swarm-marl tournament RUN` plays with the run's evaluation settings (scenario,
scenario overrides, episodes, seed), so it repeats the run's payoff entries; flags win,
runs that disagree are one error, and the output names every file and prints ratings."""

from __future__ import annotations

import contextlib
import io
import json
import shutil
from pathlib import Path

import pytest
import torch

from swarm_marl.cli import main
from swarm_marl.cli.parser import build_parser
from swarm_marl.config import load_scenario
from swarm_marl.config.loading import ConfigError
from swarm_marl.selfplay import jobs
from swarm_marl.selfplay.config import SelfPlayConfig
from swarm_marl.selfplay.meta_game import ratings_from_table
from swarm_marl.selfplay.paths import RunPaths
from swarm_marl.selfplay.payoff import PayoffTable
from swarm_marl.selfplay.plan import payoff_job
from swarm_marl.selfplay.state import write_header
from swarm_marl.selfplay.tournament import (
    DEFAULT_EPISODES,
    DEFAULT_SCENARIO,
    DEFAULT_SEED,
    OUTPUT_FILES,
    resolve_settings,
)
from swarm_marl.sides.policy_files import save_policy
from swarm_marl.train import load_run_config
from swarm_marl.train.builders import make_actor

# Small swarms and short episodes: a pairing takes well under a second.
SMALL = ["commander.spawn.0.count=20", "adversary.spawn.0.count=10", "max_cycles=12"]
PAIRS = [("commander/g000", "scripted:direct"), ("commander/g000", "adversary/g001")]


def _policy(path: Path, side: str, seed: int) -> Path:
    """An untrained actor of `side` saved as a policy file."""
    torch.manual_seed(seed)
    config = load_run_config(
        "s1_only", "td3_small", ["agent.network.features=16", "agent.network.hidden=[16]"]
    )
    scenario = load_scenario("paper_s1", SMALL)
    actor = make_actor(config.agent, scenario, side)
    return save_policy(
        path, actor.module.state_dict(), config.agent.model_dump(), scenario.model_dump(), side
    )


def fake_run(root: Path, **settings) -> tuple[Path, SelfPlayConfig]:
    """A self-play run folder as the loop leaves it, without training: `config.yaml`,
    a commander and an adversary snapshot, and `payoff.csv` computed by the loop's
    payoff jobs (`plan.payoff_job`, run by the local executor)."""
    defaults = {"scenario_overrides": SMALL, "payoff_episodes": 4, "eval_seed": 7}
    config = SelfPlayConfig(anchors=["direct"], scenario="paper_s1", **{**defaults, **settings})
    root.mkdir(parents=True)
    write_header(root, config)
    paths = RunPaths(root.resolve())
    _policy(paths.snapshot_path("commander", 0), "commander", 1)
    _policy(paths.snapshot_path("adversary", 1), "adversary", 2)
    table = PayoffTable(root)
    for commander, adversary in PAIRS:
        table.add(jobs.read_entry(jobs.run_job(payoff_job(config, paths, commander, adversary))))
    table.save()
    return root, config


@pytest.fixture(scope="module")
def played(tmp_path_factory):
    """A fake run, and `swarm-marl tournament RUN --scripted direct` with no other flag."""
    folder = tmp_path_factory.mktemp("tournament")
    run, config = fake_run(folder / "smoke")
    out = folder / "out"
    buffer = io.StringIO()  # capsys is function-scoped; the fixture is shared
    with contextlib.redirect_stdout(buffer):
        code = main(["tournament", str(run), "--scripted", "direct", "--out", str(out)])
    return run, config, out, code, buffer.getvalue()


def test_a_tournament_of_a_run_repeats_its_payoff_entries(played):
    run, config, out, code, text = played
    assert code == 0, text
    expected, got = PayoffTable.load(run), PayoffTable.load(out)
    assert len(got) == len(PAIRS)
    for commander, adversary in PAIRS:
        want = expected.get(commander, adversary)
        # The tournament names a run's snapshots after the run folder.
        named = adversary if adversary.startswith("scripted:") else f"{run.name}/{adversary}"
        entry = got.get(f"{run.name}/{commander}", named)
        assert entry is not None, (commander, adversary)
        assert entry.episodes == want.episodes == config.payoff_episodes
        assert entry.mean_return == want.mean_return  # exactly: the same episodes
        assert entry.std_return == want.std_return
        assert entry.elimination_rate == want.elimination_rate
        assert entry.leak_rate == want.leak_rate
    recorded = json.loads((out / "settings.json").read_text())
    assert recorded == {"scenario": "paper_s1", "overrides": SMALL, "episodes": 4, "seed": 7}


def test_the_settings_line_says_where_each_setting_came_from(played):
    run, _, _, _, text = played
    lines = [line for line in text.splitlines() if line.startswith("settings:")]
    assert len(lines) == 1
    line = " ".join(lines[0].split())
    label = f"[run {run}]"
    assert f"scenario paper_s1 {label}" in line
    assert f"overrides {' '.join(SMALL)} {label}" in line
    assert f"4 episodes {label}" in line and f"seed 7 {label}" in line


def test_the_rating_table_is_printed_sorted_and_ratings_json_has_intervals(played):
    run, _, out, _, text = played
    ratings = json.loads((out / "ratings.json").read_text())
    commanders = [f"{run.name}/commander/g000"]
    adversaries = [f"{run.name}/adversary/g001", "scripted:direct"]
    table = PayoffTable.load(out)
    same = ratings_from_table(table, commanders, adversaries, win_scale=5.0)
    for side in ("commander", "adversary"):
        assert ratings[side] == pytest.approx(same[side], abs=1e-9)
        for name, rating in ratings[side].items():
            low, high = ratings["interval"][side][name]
            half = 1.959963984540054 * ratings["standard_error"][side][name]
            assert low == pytest.approx(rating - half) and high == pytest.approx(rating + half)
            assert low < rating < high
    assert ratings["level"] == 0.95 and "Laplace" in ratings["method"]
    assert "Bradley–Terry ratings" in text
    rows = [
        line for line in text.splitlines() if any(n in line for n in (*commanders, *adversaries))
    ]
    rows = [line for line in rows if "│" in line]  # table rows, not the per-pairing lines
    assert len(rows) == 3
    order = sorted(
        (
            (rating, name)
            for side in ("commander", "adversary")
            for name, rating in ratings[side].items()
        ),
        reverse=True,
    )
    assert [name for _, name in order] == [
        next(n for n in (*commanders, *adversaries) if n in row) for row in rows
    ]
    assert all(("commander" in row) or ("adversary" in row) for row in rows)


def test_the_output_names_every_file_written(played):
    _, _, out, _, text = played
    tail = text.splitlines()[-len(OUTPUT_FILES) :]
    for name, line in zip(OUTPUT_FILES, tail, strict=True):
        path = out / name
        assert str(path) in line
        assert path.is_dir() if name.endswith("/") else path.is_file(), name
    assert len(list((out / "jobs").glob("*.json"))) == len(PAIRS)


def test_help_names_every_file_and_the_defaults(capsys):
    with pytest.raises(SystemExit):
        build_parser().parse_args(["tournament", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for name in OUTPUT_FILES:
        assert name in text, name
    for value in (DEFAULT_SCENARIO, str(DEFAULT_EPISODES), str(DEFAULT_SEED)):
        assert value in text
    for field in ("scenario_overrides", "payoff_episodes", "eval_seed"):
        assert field in text


def test_flags_override_the_run_settings(played):
    run = played[0]
    settings = resolve_settings([run], episodes=2, seed=99, overrides=["max_cycles=5"])
    assert (settings.scenario, settings.episodes, settings.seed) == ("paper_s1", 2, 99)
    assert settings.overrides == (*SMALL, "max_cycles=5")  # after the run's: it wins
    assert settings.sources == {
        "scenario": f"run {run}",
        "overrides": f"run {run} + --set",
        "episodes": "--episodes",
        "seed": "--seed",
    }
    # --scenario replaces the run's scenario and its overrides.
    other = resolve_settings([run], scenario="paper_s2", overrides=["executor=local"])
    assert (other.scenario, other.overrides, other.execution) == (
        "paper_s2",
        (),
        ("executor=local",),
    )
    assert (other.episodes, other.seed) == (4, 7)
    assert "--scenario" in other.sources["overrides"]


def test_plain_policy_files_get_the_defaults(played):
    run = played[0]
    settings = resolve_settings([run / "pool" / "commander" / "g000.pt"])
    assert (settings.scenario, settings.overrides) == (DEFAULT_SCENARIO, ())
    assert (settings.episodes, settings.seed) == (DEFAULT_EPISODES, DEFAULT_SEED)
    assert set(settings.sources.values()) == {"default"}
    assert "[default]" in settings.describe()


def test_runs_with_different_settings_are_one_error_naming_the_field_and_runs(
    played, tmp_path, capsys
):
    run = played[0]
    other = tmp_path / "other"
    shutil.copytree(run, other)
    saved = (other / "config.yaml").read_text()
    (other / "config.yaml").write_text(saved.replace("payoff_episodes: 4", "payoff_episodes: 8"))
    with pytest.raises(ConfigError, match="payoff_episodes") as error:
        resolve_settings([run, other])
    message = str(error.value)
    assert str(run) in message and str(other) in message and "--episodes" in message
    assert "eval_seed" not in message and "scenario" not in message
    # From the command line: exit code 2, one line, nothing played.
    out = tmp_path / "t"
    assert main(["tournament", str(run), str(other), "--out", str(out)]) == 2
    lines = [line for line in capsys.readouterr().out.splitlines() if line.strip()]
    assert len(lines) == 1 and "payoff_episodes" in lines[0]
    assert not out.exists()
    # The flag settles it.
    assert resolve_settings([run, other], episodes=3).episodes == 3


def test_a_rerun_with_other_settings_is_refused(played, tmp_path, capsys):
    run, _, out, _, _ = played
    again = tmp_path / "again"
    shutil.copytree(out, again)
    before = (again / "payoff.csv").read_bytes()
    command = ["tournament", str(run), "--scripted", "direct", "--out", str(again)]
    assert main([*command, "--episodes", "2"]) == 2
    message = capsys.readouterr().out
    assert "settings.json" in message and "episodes 4 there, 2 now" in " ".join(message.split())
    assert (again / "payoff.csv").read_bytes() == before
    # The same settings: nothing left to play.
    assert main(command) == 0
    assert (again / "payoff.csv").read_bytes() == before
    # A folder without settings.json (an older tournament) is refused too.
    (again / "settings.json").unlink()
    assert main(command) == 2
    assert "no settings.json" in capsys.readouterr().out


def test_ratings_use_the_runs_win_scale_and_reference(tmp_path):
    run, _ = fake_run(tmp_path / "scaled", win_scale=2.0, win_reference=1.0)
    settings = resolve_settings([run])
    assert (settings.win_scale, settings.win_reference) == (2.0, 1.0)
    out = tmp_path / "out"
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(["tournament", str(run), "--scripted", "direct", "--out", str(out)]) == 0
    ratings = json.loads((out / "ratings.json").read_text())
    assert (ratings["win_scale"], ratings["win_reference"]) == (2.0, 1.0)
    commanders = [f"{run.name}/commander/g000"]
    adversaries = [f"{run.name}/adversary/g001", "scripted:direct"]
    same = ratings_from_table(
        PayoffTable.load(out), commanders, adversaries, win_scale=2.0, win_reference=1.0
    )
    assert ratings["commander"] == pytest.approx(same["commander"], abs=1e-9)
    assert resolve_settings([]).win_scale == 5.0
