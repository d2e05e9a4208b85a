"""Several runs: `train --seeds N` (interrupted, then continued by the same command) and
`eval RUN...` with baselines in place of runs, intervals over runs, and bad inputs."""

import json
import os
import shutil
import signal
from pathlib import Path

import pytest

from swarm_marl.cli import main
from swarm_marl.train import TrainResult, load_checkpoint
from swarm_marl.train import loop as train_loop
from swarm_marl.train.config import StageConfig
from swarm_marl.train.multiseed import SeedEvaluation
from swarm_marl.train.run_evaluation import evaluate_baselines

# A tiny job: 20 vs 10 units, 6 decision steps, 128 frames of which the first 64 random.
SMALL = ["commander.spawn.0.count=20", "adversary.spawn.0.count=10", "max_cycles=6"]
CURRICULUM = f"""\
description: two seeds in seconds
total_frames: 128
eval_every_frames: 128
eval_episodes: 2
stages:
  - name: only
    scenarios: {{paper_easy: 1.0}}
    overrides: {{paper_easy: {json.dumps(SMALL)}}}
    promotion: {{frames: 128}}
"""
AGENT = [
    "checkpoint_every_frames=64",
    "agent.collector.num_envs=8",
    "agent.collector.frames_per_batch=64",
    "agent.collector.init_random_frames=64",
    "agent.collector.updates_per_batch=2",
    "agent.network.features=16",
    "agent.network.hidden=[16]",
]
EVAL = ["--scenario", "paper_easy", "--episodes", "3", *[x for s in SMALL for x in ("--set", s)]]


def _train_argv(curriculum: Path, run_dir: Path, *extra: str) -> list[str]:
    sets = [x for s in AGENT for x in ("--set", s)]
    return [
        "train",
        str(curriculum),
        "--agent",
        "td3_small",
        *sets,
        *extra,
        "--run-dir",
        str(run_dir),
    ]


@pytest.fixture(scope="module")
def job(tmp_path_factory):
    """`train --seeds 2` stopped by a real SIGINT in seed 1, then the same command again."""
    root = tmp_path_factory.mktemp("multiseed")
    curriculum = root / "tiny.yaml"
    curriculum.write_text(CURRICULUM)
    run_dir = root / "job"
    argv = _train_argv(curriculum, run_dir, "--seeds", "2")
    real_update = train_loop.Learner.update
    calls = {"n": 0}

    def interrupted_update(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 3:  # seed 0 updates twice (two batches); this is seed 1's first
            os.kill(os.getpid(), signal.SIGINT)
        return real_update(self, *args, **kwargs)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(train_loop.Learner, "update", interrupted_update)
        with _Capture() as first:
            first["code"] = main(argv)
        frames = {k: load_checkpoint(run_dir / f"seed{k}")["frames"] for k in (0, 1)}
        seed0_bytes = (run_dir / "seed0" / "checkpoint.pt").read_bytes()
        patch.setattr(train_loop.Learner, "update", real_update)
        with _Capture() as second:
            second["code"] = main(argv)
    return {
        "dir": run_dir,
        "first": first,
        "second": second,
        "frames_after_stop": frames,
        "seed0_bytes": seed0_bytes,
    }


class _Capture:
    """Capture the CLI console's output (module fixtures cannot use capsys)."""

    def __enter__(self) -> dict:
        from swarm_marl.cli import console

        self.record = {}
        console.begin_capture()
        return self.record

    def __exit__(self, *exc_info) -> None:
        from swarm_marl.cli import console

        self.record["out"] = console.end_capture()


def test_a_stopped_seed_is_resumable_and_the_command_says_how(job):
    first = job["first"]
    assert first["code"] == 130
    command = f"--seeds 2 --run-dir {job['dir']}"
    assert "seed 1 stopped; continue the job with: swarm-marl train" in first["out"]
    assert command in first["out"]
    assert job["frames_after_stop"][0] >= 128 > job["frames_after_stop"][1]
    for seed in (0, 1):
        assert f"seed: {seed}\n" in (job["dir"] / f"seed{seed}" / "config.yaml").read_text()


def test_rerunning_skips_finished_seeds_and_resumes_the_stopped_one(job):
    second, run_dir = job["second"], job["dir"]
    assert second["code"] == 0
    assert f"seed 0: finished in {run_dir / 'seed0'}, skipped" in second["out"]
    assert f"seed 1: resume in {run_dir / 'seed1'}" in second["out"]
    assert "resumed" in second["out"]
    assert (run_dir / "seed0" / "checkpoint.pt").read_bytes() == job["seed0_bytes"]
    assert load_checkpoint(run_dir / "seed1")["frames"] >= 128


def test_the_job_ends_with_all_seeds_next_to_the_baselines(job):
    out = job["second"]["out"]
    for row in ("paper_easy: seed0", "paper_easy: seed1", "paper_easy: heuristic"):
        assert row in out
    assert "P(return > heuristic)" in out
    payload = json.loads((job["dir"] / "evaluation.json").read_text())
    assert payload["scenarios"] == ["paper_easy"] and payload["episodes"] == 2
    groups = payload["aggregate"]["groups"]
    assert list(groups) == ["TD3", "heuristic", "random"]
    assert groups["TD3"]["runs"] == 2 and groups["TD3"]["members"] == ["seed0", "seed1"]
    for name in ("TD3", "random"):
        improvement = groups[name]["probability_of_improvement"]
        assert improvement["over"] == "heuristic" and improvement["metric"] == "return"
        assert 0.0 <= improvement["ci"][0] <= improvement["value"] <= improvement["ci"][1] <= 1.0
        difference = groups[name]["difference"]
        expected = groups[name]["metrics"]["return"]["iqm"]
        expected -= groups["heuristic"]["metrics"]["return"]["iqm"]
        assert difference["value"] == pytest.approx(expected)
        assert difference["ci"][0] <= difference["value"] <= difference["ci"][1]
    assert "probability_of_improvement" not in groups["heuristic"]
    assert "difference" not in groups["heuristic"]
    for group in groups.values():
        steps = group["metrics"]["steps_to_clear"]
        assert steps["cleared_episodes"] >= 0
        if steps["cleared_episodes"]:
            assert steps["ci"][0] <= steps["mean"] <= steps["ci"][1]
        else:
            assert steps["mean"] is None
    assert (job["dir"] / "reward_curves.png").read_bytes()[:4] == b"\x89PNG"
    # two runs: the IQM is their mean
    returns = [payload["results"][f"paper_easy: seed{k}"]["return"] for k in (0, 1)]
    assert groups["TD3"]["metrics"]["return"]["iqm"] == pytest.approx(sum(returns) / 2)


def _eval_json(capsys, *argv: str) -> dict:
    assert main(["eval", *argv, *EVAL, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_eval_several_runs_on_the_same_episodes(job, capsys):
    runs = [str(job["dir"] / "seed0"), str(job["dir"] / "seed1" / "policy.pt")]
    both = _eval_json(capsys, *runs, "heuristic")
    assert list(both["results"]) == [*runs, "heuristic"]
    assert both["aggregate"]["groups"]["runs"]["members"] == runs
    assert both["aggregate"]["method"]["resampled"].startswith("runs with replacement")
    assert "probability_of_improvement" in both["aggregate"]["groups"]["runs"]
    one = _eval_json(capsys, runs[0])
    assert list(one["results"]) == ["checkpoint"]  # one run: today's key
    assert one["results"]["checkpoint"] == both["results"][runs[0]]  # the same episodes
    assert main(["eval", *runs, "--baselines", *EVAL]) == 0
    out = capsys.readouterr().out
    assert "IQM [95% interval] over runs" in out and "P(return > heuristic)" in out


def _stage(**overrides) -> StageConfig:
    return StageConfig(
        name="check",
        scenarios={"paper_easy": 1.0},
        overrides={"paper_easy": SMALL},
        promotion={"frames": 1},
        **overrides,
    )


@pytest.mark.parametrize("adversary", [None, "evasive"])
def test_eval_baselines_equal_evaluate_baselines(adversary, capsys):
    extra = [] if adversary is None else ["--adversary", adversary]
    opponent = None if adversary is None else f"scripted:{adversary}"
    reference = evaluate_baselines(_stage(), 3, opponent=opponent)
    for name in ("heuristic", "random"):
        result = _eval_json(capsys, name, *extra)
        assert list(result["results"]) == [name]
        expected = {
            key.removeprefix("eval/paper_easy/"): value
            for key, value in reference[name].items()
            if key.startswith("eval/paper_easy/") and not key.endswith("commander_return")
        }
        got = {k: v for k, v in result["results"][name].items() if v is not None}
        assert got == pytest.approx({k: v for k, v in expected.items() if v == v})
    mixed = _eval_json(capsys, "random", "heuristic", *extra)
    assert list(mixed["results"]) == ["random", "heuristic"]
    assert "runs" not in mixed["aggregate"]["groups"]


def test_a_bare_baseline_name_wins_over_a_path_of_that_name(job, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    shutil.copytree(
        job["dir"] / "seed0", tmp_path / "heuristic", ignore=shutil.ignore_patterns(".lock")
    )
    assert main(["eval", "heuristic", *EVAL, "--json"]) == 0
    captured = capsys.readouterr()
    assert "write ./heuristic for the path" in captured.err
    named = json.loads(captured.out)
    assert list(named["results"]) == ["heuristic"] and "runs" not in named["aggregate"]["groups"]
    trained = _eval_json(capsys, str(job["dir"] / "seed0"))["results"]["checkpoint"]
    assert named["results"]["heuristic"] != trained
    assert _eval_json(capsys, "./heuristic")["results"]["checkpoint"] == trained


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda tmp: tmp / "missing", "RUN '{path}': no such file or folder"),
        (lambda tmp: tmp, "checkpoint error: no policy file at {path}/policy.pt"),
        (lambda tmp: _write(tmp / "notes.txt", "hello"), "checkpoint error: {path}: not a"),
    ],
    ids=["missing", "folder-without-policy", "not-a-policy-file"],
)
def test_bad_runs_are_one_line_naming_the_argument_with_exit_code_2(
    make, message, tmp_path, capsys
):
    path = make(tmp_path)
    assert main(["eval", "heuristic", str(path), *EVAL]) == 2
    out = capsys.readouterr().out
    assert message.format(path=path) in out and len(out.splitlines()) == 1


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def test_the_same_run_twice_is_an_error(capsys):
    assert main(["eval", "heuristic", "random", "--baselines", *EVAL]) == 0  # deduplicated
    capsys.readouterr()
    assert main(["eval", "random", "random", *EVAL]) == 2
    assert "RUN 'random' is given twice" in capsys.readouterr().out


def test_seeds_with_resume_is_an_error(tmp_path, capsys):
    assert main(["train", "--seeds", "2", "--resume", str(tmp_path)]) == 2
    assert "rerun the same command with --run-dir DIR" in capsys.readouterr().out


def _no_evaluation(base, folders) -> SeedEvaluation:
    return SeedEvaluation("only", ["paper_easy"], 0, 0, dict(folders), {}, {})


def test_seed_folders_new_restart_and_overwrite(tmp_path, monkeypatch, capsys):
    """Which seeds start, restart or resume (training itself replaced by a recorder)."""
    calls = []

    def fake_train(config, folder, resume=False, console=None, overwrite=False):
        calls.append((config.seed, Path(folder).name, resume, overwrite))
        return TrainResult(0, 0, 0)

    monkeypatch.setattr("swarm_marl.train.multiseed.train", fake_train)
    monkeypatch.setattr("swarm_marl.train.multiseed.evaluate_seeds", _no_evaluation)
    curriculum = tmp_path / "tiny.yaml"
    curriculum.write_text(CURRICULUM)
    run_dir = tmp_path / "job"
    (run_dir / "seed6").mkdir(parents=True)
    (run_dir / "seed6" / "metrics.csv").write_text("")  # killed before its first checkpoint
    argv = _train_argv(curriculum, run_dir, "--seeds", "2", "--set", "seed=5")
    assert main(argv) == 0
    assert calls == [(5, "seed5", False, False), (6, "seed6", False, True)]
    assert "seed 6: restart in" in capsys.readouterr().out
    calls.clear()
    assert main([*argv, "--overwrite"]) == 0
    assert calls == [(5, "seed5", False, True), (6, "seed6", False, True)]
