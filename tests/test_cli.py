"""The `swarm-marl` command line, through its entry function."""

import os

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
    assert "vs scripted:evasive" in capsys.readouterr().out


def test_bad_override_is_a_clear_error_with_exit_code_2(capsys):
    assert main(["play", "paper_s1", "--set", "engagement.kill_prob=1"]) == 2
    assert "unknown key 'kill_prob'" in capsys.readouterr().out


def test_unknown_scenario_exit_code_2(capsys):
    assert main(["play", "paper_s7"]) == 2
    out = capsys.readouterr().out
    assert "unknown scenario 'paper_s7'; available:" in out and "paper_easy, paper_s1" in out


@pytest.mark.slow
def test_bench_runs_small(capsys, monkeypatch):
    import swarm_marl.bench.compile_time as compile_time

    # a real cold compile takes ~1 min
    monkeypatch.setattr(compile_time, "_FIRST_STEP", "print(0.25)")
    argv = ["bench", "--sizes", "1", "2", "--steps", "3", "--worst-case", "--env-sizes", "2"]
    assert main([*argv, "--stats-sizes", "1"]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "env-steps/s" in out and "(worst)" in out
    assert "numba paper_s1" in out and "torch paper_s1" in out  # both backends, one run
    assert "0.2 s compiling into an empty cache, 0.2 s with the cache" in out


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


@pytest.mark.slow
def test_bench_env_with_steady_actions_and_batched_stats(capsys):
    argv = ["bench", "env", "--env-sizes", "2", "--scenario", "paper_easy", "--steps", "3"]
    assert main([*argv, "--actions", "steady", "--backends", "numba"]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "PettingZoo step on paper_easy (B = 1, steady actions)" in out
    assert "x paper pipeline" in out and "native TorchRL env on paper_easy" in out
    assert main(["bench", "stats", "--stats-sizes", "4"]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "fit_gmm" in out and "numba/sklearn" in out


# ---------------------------------------------------------------- user errors: one line, exit 2


def _argv_id(value: object) -> str | None:
    return " ".join(value) if isinstance(value, list) else None


def _error_lines(text: str) -> list[str]:
    return [line for line in text.splitlines() if "error" in line]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["play", "--episodes", "0"], "argument --episodes: expected a positive integer, got '0'"),
        (["play", "--episodes", "-1"], "argument --episodes: expected a positive integer"),
        (["play", "--episodes", "two"], "argument --episodes: expected a positive integer"),
        (["play", "--seed", "-1"], "argument --seed: expected an integer in [0, 2**64)"),
        (["eval", "heuristic", "--episodes", "0"], "argument --episodes: expected a positive"),
        (["render", "heuristic", "--out", "x.gif", "--seed", str(2**64)], "argument --seed"),
        (["bench", "engine", "--sizes", "0"], "argument --sizes: expected a positive integer"),
        (["bench", "engine", "--sizes", "1", "-2"], "argument --sizes: expected a positive"),
        (["bench", "engine", "--steps", "0"], "argument --steps: expected a positive integer"),
        (["bench", "stats", "--stats-sizes", "0"], "argument --stats-sizes: expected a positive"),
        (["bench", "env", "--env-sizes", "0"], "argument --env-sizes: expected a positive"),
        (["bench", "nothing"], "argument target: invalid choice: 'nothing'"),
        (["train", "--bogus"], "unrecognized arguments: --bogus"),
    ],
    ids=_argv_id,
)
def test_bad_arguments_are_one_line_with_exit_code_2(argv, message, capsys):
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    captured = capsys.readouterr()
    assert captured.err.count("\n") == 1 and message in captured.err
    assert "Traceback" not in captured.err and captured.out == ""


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["play", "paper_s7"], "unknown scenario 'paper_s7'; available: expended"),
        (["play", "--adversary", "kamikaze"], "unknown strategy 'kamikaze'; available:"),
        (["play", "--adversary", "external"], "adversary: 'external' needs a program"),
        (["eval", "heuristic", "--adversary", "external"], "adversary: 'external' needs"),
        (["render", "heuristic", "--out", "x.gif", "--adversary", "external"], "'external'"),
        (["play", "--commander", "nobody"], "commander: 'nobody' is neither one of heuristic"),
        (["eval", "nobody"], "RUN 'nobody': no such file or folder (expected a run folder"),
        (["render", "nobody", "--out", "x.gif"], "commander: 'nobody' is neither"),
        (["bench", "engine", "--scenario", "nope", "--sizes", "1"], "unknown scenario 'nope'"),
        (["eval", "heuristic", "--scenario", "nope"], "unknown scenario 'nope'"),
        (["play", "--set", "foo[/x]=1"], "unknown key 'foo[/x]' at top level"),
        (["play", "paper_s7[/x]"], "no scenario file at 'paper_s7[/x]'"),
        (["play", "--set", "[bold]x=1"], "unknown key '[bold]x'"),
        (
            ["play", "--set", "map.width=.inf"],
            "map.width: Input should be a finite number (got inf)",
        ),
        (["play", "--set", "name=../../x"], "name: Input should be a name matching"),
        (["train", "--agent", "nobody"], "unknown agent 'nobody'; available: td3"),
        (["train", "nocurriculum"], "unknown curriculum 'nocurriculum'; available:"),
        (["train", "--set", "foo[/x]=1"], "unknown key 'foo[/x]' at top level"),
        (["train", "--set", "agent.name=../../x"], "agent.name: Input should be a name matching"),
        (["train", "--set", "total_frames=0"], "curriculum.total_frames: Input should be greater"),
    ],
    ids=_argv_id,
)
def test_user_errors_are_one_escaped_line_with_exit_code_2(argv, message, capsys):
    assert main(argv) == 2
    out = capsys.readouterr().out
    assert _error_lines(out) == [line for line in out.splitlines() if message in line]
    assert len(_error_lines(out)) == 1 and "Traceback" not in out


def test_paths_that_are_folders_or_missing(tmp_path, capsys):
    assert main(["play", str(tmp_path)]) == 2
    assert f"scenario '{tmp_path}' is a folder; expected a YAML file" in capsys.readouterr().out
    assert main(["play", str(tmp_path / "none.yaml")]) == 2
    assert f"no scenario file at '{tmp_path / 'none.yaml'}'" in capsys.readouterr().out
    assert main(["train", "--agent", str(tmp_path)]) == 2
    assert f"agent '{tmp_path}' is a folder" in capsys.readouterr().out
    assert main(["eval", str(tmp_path)]) == 2  # a folder without a policy file
    out = capsys.readouterr().out
    assert len(_error_lines(out)) == 1 and out.startswith("checkpoint error:")


@pytest.mark.parametrize("command", ["play", "render"])
def test_video_paths_are_checked_before_playing(command, tmp_path, capsys, monkeypatch):
    def run(path: str) -> str:
        argv = ["play", "--gif", path] if command == "play" else ["render", "idle", "--out", path]
        with pytest.raises(SystemExit) as info:
            main(argv)
        assert info.value.code == 2
        captured = capsys.readouterr()
        assert captured.out == ""  # nothing was played
        assert captured.err.count("\n") == 1
        return captured.err

    assert "expected a file name ending in .gif or .mp4" in run(str(tmp_path / "out.txt"))
    folder = tmp_path / "folder.gif"
    folder.mkdir()
    assert f"'{folder}' is a folder; expected a file name" in run(str(folder))
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert f"'{blocker}' is not a folder" in run(str(blocker / "sub" / "x.gif"))
    monkeypatch.setattr("shutil.which", lambda name: None)
    assert "writing .mp4 needs ffmpeg on PATH" in run(str(tmp_path / "x.mp4"))


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write anywhere")
def test_unwritable_video_folder(tmp_path, capsys):
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o555)
    with pytest.raises(SystemExit):
        main(["play", "--gif", str(locked / "x.gif")])
    assert "permission denied" in capsys.readouterr().err


def test_checkpoint_with_the_right_tag_but_missing_keys(tmp_path, capsys):
    from swarm_marl.train.checkpoint import POLICY_FORMAT

    path = tmp_path / "policy.pt"
    torch.save({"format": POLICY_FORMAT}, path)
    for argv in (["eval", str(path)], ["play", "--commander", str(path)]):
        assert main(argv) == 2
        out = capsys.readouterr().out
        assert out.startswith("checkpoint error:") and len(out.splitlines()) == 1


def test_key_errors_from_loading_a_policy_are_one_line(tmp_path, capsys, monkeypatch):
    def broken(path):
        raise KeyError("rng")

    monkeypatch.setattr("swarm_marl.train.run_evaluation.load_policy", broken)
    path = tmp_path / "checkpoint.pt"
    path.write_bytes(b"")
    assert main(["eval", str(path)]) == 2
    out = capsys.readouterr().out
    assert out == f"checkpoint error: {path}: not a usable policy or checkpoint (KeyError: 'rng')\n"


def test_several_config_problems_are_one_line_each(tmp_path, capsys):
    path = tmp_path / "bad.yaml"
    path.write_text("extends: paper_s1\nmap: {width: .inf, height: -1.0}\n")
    assert main(["play", str(path)]) == 2
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "configuration error:"
    assert "map.width: Input should be a finite number" in lines[1]
    assert "map.height: Input should be greater than 0" in lines[2] and len(lines) == 3


def test_too_big_an_engine_is_a_config_error(capsys, monkeypatch):
    monkeypatch.setenv("SWARM_MARL_MEMORY_LIMIT_GB", "1")
    assert main(["play", "--episodes", "100000"]) == 2
    out = capsys.readouterr().out
    assert "num_envs=100000 with 100 controlled vs 50 adversary units" in out
    assert len(out.splitlines()) == 1
