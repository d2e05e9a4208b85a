"""The `swarm-marl` command line, through its entry function."""

import pytest
import torch

from swarm_marl.cli import main


def test_play_prints_a_summary(capsys):
    assert main(["play", "paper_s2", "--episodes", "2", "--seed", "3"]) == 0
    out = capsys.readouterr().out
    assert "elimination rate" in out and "2 episode(s) of 50 controlled vs 50 attackers" in out


def test_play_with_another_strategy_and_override(capsys):
    code = main(["play", "paper_s1", "--adversary", "evasive", "--set", "max_cycles=3"])
    assert code == 0
    assert "vs evasive" in capsys.readouterr().out


def test_bad_override_is_a_clear_error_with_exit_code_2(capsys):
    assert main(["play", "paper_s1", "--set", "engagement.kill_prob=1"]) == 2
    assert "unknown key 'kill_prob'" in capsys.readouterr().out


def test_unknown_scenario_exit_code_2(capsys):
    assert main(["play", "paper_s7"]) == 2
    assert "available: paper_easy" in capsys.readouterr().out


def test_bench_runs_small(capsys):
    assert main(["bench", "--sizes", "1", "2", "--steps", "3", "--worst-case"]) == 0
    out = capsys.readouterr().out
    assert "env-steps/s" in out and "(worst)" in out


def test_bench_env_with_steady_actions(capsys):
    assert main(["bench", "env", "--env-sizes", "2", "--actions", "steady"]) == 0
    out = capsys.readouterr().out
    assert "steady actions" in out and "faster than the scikit-learn backend" in out


def test_steady_bench_actions_hold_the_group_count():
    from swarm_marl.bench import BenchActions

    draw = BenchActions("steady", 4, 21)
    first, second = draw(), draw()
    assert torch.equal(first[:, 0], second[:, 0]) and not torch.equal(first[:, 1:], second[:, 1:])
    with pytest.raises(ValueError, match="actions: unknown 'calm'; available: random, steady"):
        BenchActions("calm", 1, 21)


def test_list(capsys):
    assert main(["list"]) == 0
    assert "zigzag" in capsys.readouterr().out


def test_unknown_subcommand_exits():
    with pytest.raises(SystemExit):
        main(["fly"])


def test_play_high_level_commanders_and_gif(tmp_path, capsys):
    gif = tmp_path / "episode.gif"
    code = main(
        ["play", "paper_s1", "--commander", "random", "--set", "max_cycles=3", "--gif", str(gif)]
    )
    assert code == 0 and gif.is_file()
    assert "4 frames" in capsys.readouterr().out  # the start plus three steps


def test_bench_env_and_stats_small(capsys):
    assert main(["bench", "env", "--env-sizes", "2", "--scenario", "paper_easy"]) == 0
    assert main(["bench", "stats", "--stats-sizes", "4"]) == 0
    out = capsys.readouterr().out
    assert "faster than the scikit-learn backend" in out and "fit_gmm" in out
