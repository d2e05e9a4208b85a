"""The self-play loop end to end through the CLI at tiny budgets: artifacts, exact payoff
recomputation, resume after interruptions (between jobs and inside a best response)."""

from __future__ import annotations

import json
import os
import signal
from pathlib import Path

import pytest
import yaml

from swarm_marl.cli import main
from swarm_marl.selfplay import jobs
from swarm_marl.selfplay.config import load_saved_selfplay_config
from swarm_marl.selfplay.loop import STATE_FILE, run_selfplay
from swarm_marl.selfplay.payoff import PayoffTable
from swarm_marl.train import loop as train_loop

pytestmark = pytest.mark.slow  # whole self-play runs

REAL_RUN_JOB = jobs.run_job
# Small swarms and short episodes keep every job to about a second or two.
SMALL_SWARMS = ["commander.spawn.0.count=12", "adversary.spawn.0.count=6", "max_cycles=12"]

TINY = {
    "kind": "selfplay",
    "curriculum": "s1_only",
    "agent": "td3_small",
    "training_overrides": [
        "eval_every_frames=100000",
        "eval_episodes=1",
        "checkpoint_every_frames=64",
        "agent.collector.num_envs=8",
        "agent.collector.frames_per_batch=32",
        "agent.collector.init_random_frames=64",
        "agent.collector.updates_per_batch=2",
        "agent.network.features=16",
        "agent.network.hidden=[16]",
        "agent.replay.size=1024",
        "agent.replay.batch_size=32",
    ],
    "br_budget_frames": 128,
    "generations": 2,
    "schedule": "both",
    "meta_solver": "nash",
    "anchors": ["direct", "spread"],
    "anchor_weight": 0.3,
    "scenario": "paper_s1",
    "scenario_overrides": SMALL_SWARMS,
    "payoff_episodes": 3,
    "eval_seed": 7,
    "exploitability_frames": 64,
}


def write_config(folder: Path, **changes) -> Path:
    path = folder / "tiny_selfplay.yaml"
    path.write_text(yaml.safe_dump({**TINY, **changes}))
    return path


def counting_executor(monkeypatch, calls: list[str], stop_after: int | None = None):
    """Wrap the local executor: record job names; Ctrl-C before job `stop_after + 1`."""
    real = REAL_RUN_JOB

    def run(job, console=None):
        if stop_after is not None and len(calls) >= stop_after:
            raise KeyboardInterrupt
        calls.append(job.name)
        return real(job, console)

    monkeypatch.setattr(jobs, "run_job", run)


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    """One uninterrupted run; the jobs it executed, in order."""
    folder = tmp_path_factory.mktemp("selfplay")
    config = write_config(folder)
    calls: list[str] = []
    with pytest.MonkeyPatch.context() as monkeypatch:
        counting_executor(monkeypatch, calls)
        assert main(["selfplay", str(config), "--run-dir", str(folder / "run")]) == 0
    return folder / "run", calls


def test_a_run_writes_every_artifact(smoke):
    run, calls = smoke
    for name in (
        "config.yaml",
        "versions.json",
        STATE_FILE,
        "payoff.csv",
        "payoff.png",
        "nash.png",
        "ratings.png",
        "meta/g000.json",
        "meta/g001.json",
        "exploitability.json",
        "exploitability.csv",
        "exploitability.png",
        "training.png",
        "pool/commander/g000.pt",
        "pool/commander/g000.json",
        "pool/commander/g001.pt",
        "pool/adversary/g001.pt",
        "pool/adversary/g001.json",
        "pool/adversary/mixture.json",
    ):
        assert (run / name).is_file(), name
    versions = json.loads((run / "versions.json").read_text())
    assert {"torch", "torchrl", "swarm_marl"} <= set(versions)

    # 3 best responses, then new rows/columns only: 2 (gen 0) + 4 (gen 1) payoff entries,
    # then 2 exploitability best responses and their evaluations (one per mixture member).
    assert [c for c in calls if "/br-" in c] == [
        "g000/br-commander",
        "g001/br-commander",
        "g001/br-adversary",
        "exploit/br-g001-commander",
        "exploit/br-g001-adversary",
    ]
    table = PayoffTable.load(run)
    assert len(table) == 6 and len(set(calls)) == len(calls)
    main_payoffs = [c for c in calls if c.startswith("payoff/") and "exploit/" not in c]
    assert len(main_payoffs) == 6
    assert (
        table.missing(
            ["commander/g000", "commander/g001"],
            ["adversary/g001", "scripted:direct", "scripted:spread"],
        )
        == []
    )

    meta = json.loads((run / "meta/g001.json").read_text())
    assert meta["commanders"] == ["commander/g000", "commander/g001"]
    # The anchors are adversary strategies of the meta-game, first (the oldest).
    assert meta["adversaries"] == ["scripted:direct", "scripted:spread", "adversary/g001"]
    assert meta["anchors"] == ["scripted:direct", "scripted:spread"]
    assert sum(meta["commander_mixture"].values()) == pytest.approx(1.0)
    assert sum(meta["adversary_mixture"].values()) == pytest.approx(1.0)
    assert meta["value"] is not None and set(meta["ratings"]) == {"commander", "adversary"}
    assert meta["value_without_anchors"] is not None
    lows, highs = meta["payoff_ci_low"], meta["payoff_ci_high"]
    for row, low_row, high_row in zip(meta["payoff"], lows, highs, strict=True):
        for value, low, high in zip(row, low_row, high_row, strict=True):
            assert low <= value <= high
    first = json.loads((run / "meta/g000.json").read_text())
    # Generation 0 has a value: the initial commander against the anchors' mixture.
    assert first["value"] is not None and first["value_without_anchors"] is None

    # The gen-1 commander trained against generation 0's adversary mixture (anchors only),
    # with anchor_weight spread over the anchors on top; recorded as it was played.
    info = json.loads((run / "pool/commander/g001.json").read_text())
    assert info["opponent_mixture"] == first["next_training_mixtures"]["commander"]
    assert set(info["opponent_mixture"]) <= {"scripted:direct", "scripted:spread"}
    assert sum(info["opponent_mixture"].values()) == pytest.approx(1.0)
    assert min(info["opponent_mixture"].values()) >= 0.3 / 2 - 1e-12
    assert info["generation"] == 1 and info["frames"] >= 128 and len(info["sha256"]) == 64
    adversary = json.loads((run / "pool/adversary/g001.json").read_text())
    assert adversary["opponent_mixture"] == {"g000.pt": 1.0}

    report = json.loads((run / "exploitability.json").read_text())
    assert report["frames"] == 64 and report["generation"] == 1
    for role in ("commander", "adversary"):
        bound = report[role]
        assert bound["exploitability_lower_bound"] >= 0.0
        low, high = bound["interval"]
        assert 0.0 <= low <= bound["exploitability_lower_bound"] <= high
        assert "fresh" in bound and "table" in bound
    rows = (run / "exploitability.csv").read_text().splitlines()
    # generations 0 and 1: per role table (+ fresh at the last) and bound, and NashConv
    assert rows[0].startswith("generation,role,source,best_response")
    assert sum(",nash_conv,bound," in line for line in rows) == 2


def test_a_payoff_entry_recomputed_from_the_snapshots_is_identical(smoke):
    run, _ = smoke
    table = PayoffTable.load(run)
    for commander, adversary in [
        ("commander/g001", "adversary/g001"),
        ("commander/g000", "scripted:spread"),
    ]:
        stored = table.get(commander, adversary)
        spec = {
            name: name
            if name.startswith("scripted:")
            else f"policy:{run / 'pool' / name.split('/')[0] / name.split('/')[1]}.pt"
            for name in (commander, adversary)
        }
        job = jobs.payoff_job(
            "again",
            commander=commander,
            adversary=adversary,
            commander_spec=spec[commander],
            adversary_spec=spec[adversary],
            scenario="paper_s1",
            overrides=SMALL_SWARMS,
            episodes=3,
            seed=7,
            output=run.parent / "again" / "entry.json",
        )
        assert jobs.read_entry(jobs.run_job(job)) == stored


def _snapshot_hashes(run: Path) -> dict[str, str]:
    return {
        f"{path.parent.name}/{path.stem}": json.loads(path.read_text())["sha256"]
        for path in sorted((run / "pool").glob("*/g*.json"))
    }


def test_resume_after_ctrl_c_between_jobs_recomputes_nothing(smoke, tmp_path, monkeypatch):
    """Interrupted and resumed, a run (without the final exploitability step) ends with
    the same pool, payoff table and meta-games as the uninterrupted one."""
    reference, reference_calls = smoke
    config = write_config(tmp_path, exploitability_frames=0)
    run = tmp_path / "run"
    first: list[str] = []
    counting_executor(monkeypatch, first, stop_after=4)  # stops inside generation 1
    assert main(["selfplay", str(config), "--run-dir", str(run)]) == 130
    assert len(first) == 4
    state = json.loads((run / STATE_FILE).read_text())["completed"]
    assert set(first) <= set(state)
    kept = {name: (run / "pool" / name).read_bytes() for name in ("commander/g000.pt",)}

    # Resumed through the API with a job map that completes each batch of independent
    # jobs in reverse order, as a distributed engine might.
    second: list[str] = []

    def reversed_job_map(pending):
        for job in reversed(list(pending)):
            second.append(job.name)
            yield job, REAL_RUN_JOB(job)

    resumed = load_saved_selfplay_config(run)
    assert run_selfplay(resumed, run, resume=True, job_map=reversed_job_map) == 0
    assert not set(first) & set(second)  # nothing completed ran again
    expected = [name for name in reference_calls if "exploit/" not in name]
    assert sorted(first + second) == sorted(expected)  # and nothing was skipped

    rows = sorted((run / "payoff.csv").read_text().splitlines())
    assert rows == sorted((reference / "payoff.csv").read_text().splitlines())
    assert _snapshot_hashes(run) == _snapshot_hashes(reference)
    assert all((run / "pool" / name).read_bytes() == data for name, data in kept.items())
    for name in ("g000", "g001"):
        assert json.loads((run / f"meta/{name}.json").read_text()) == json.loads(
            (reference / f"meta/{name}.json").read_text()
        )
    # A finished run resumed again has nothing left to do.
    third: list[str] = []
    counting_executor(monkeypatch, third)
    assert main(["selfplay", "--resume", str(run)]) == 0
    assert third == []

    # Resumed with more generations, it only adds the new rows and columns.
    fourth: list[str] = []
    counting_executor(monkeypatch, fourth)
    assert main(["selfplay", "--resume", str(run), "--set", "generations=3"]) == 0
    payoffs = [name for name in fourth if name.startswith("payoff/")]
    assert [name for name in fourth if not name.startswith("payoff/")] == [
        "g002/br-commander",
        "g002/br-adversary",
    ]
    assert len(payoffs) == 3 * 4 - 2 * 3 and len(PayoffTable.load(run)) == 12
    assert json.loads((run / "meta/g002.json").read_text())["adversaries"] == [
        "scripted:direct",
        "scripted:spread",
        "adversary/g001",
        "adversary/g002",
    ]


def test_a_best_response_interrupted_midway_resumes_its_own_run(tmp_path, monkeypatch):
    config = write_config(tmp_path, generations=1, anchors=["direct"], exploitability_frames=0)
    run = tmp_path / "run"
    real_update = train_loop.Learner.update
    count = {"n": 0}

    def interrupted_update(self, *args, **kwargs):
        count["n"] += 1
        if count["n"] == 1:
            os.kill(os.getpid(), signal.SIGINT)
        return real_update(self, *args, **kwargs)

    monkeypatch.setattr(train_loop.Learner, "update", interrupted_update)
    assert main(["selfplay", str(config), "--run-dir", str(run)]) == 130
    br_run = run / "runs" / "g000-commander"
    assert (br_run / "checkpoint.pt").is_file()
    assert "g000/br-commander" not in json.loads((run / STATE_FILE).read_text())["completed"]
    frames_at_stop = train_loop.load_checkpoint(br_run)["frames"]
    assert 0 < frames_at_stop < 128

    monkeypatch.setattr(train_loop.Learner, "update", real_update)
    resumed = []
    original_train = train_loop.train

    def spy_train(config, run_dir, resume=False, **kwargs):
        resumed.append(resume)
        return original_train(config, run_dir, resume=resume, **kwargs)

    import swarm_marl.train as train_package

    monkeypatch.setattr(train_package, "train", spy_train)
    assert main(["selfplay", "--resume", str(run)]) == 0
    assert resumed == [True]
    assert train_loop.load_checkpoint(br_run)["frames"] >= 128
    completed = json.loads((run / STATE_FILE).read_text())["completed"]
    assert {"g000/br-commander", "g000/snapshot-commander", "g000/meta"} <= set(completed)
    assert len(PayoffTable.load(run)) == 1


def test_tournament_plays_every_pairing_and_writes_the_payoff_files(smoke, tmp_path):
    run, _ = smoke
    out = tmp_path / "tournament"
    command = [
        "tournament",
        str(run),  # a self-play run folder: every pool snapshot
        str(run / "runs" / "g001-adversary"),  # a training run folder: its policy.pt
        "--scripted",
        "direct",
        "--episodes",
        "2",
        "--scenario",
        "paper_s1",
        "--out",
        str(out),
        *[arg for override in SMALL_SWARMS for arg in ("--set", override)],
    ]
    assert main(command) == 0
    table = PayoffTable.load(out)
    commanders = [f"{run.name}/commander/g000", f"{run.name}/commander/g001"]
    adversaries = [f"{run.name}/adversary/g001", "g001-adversary", "scripted:direct"]
    assert table.commanders == commanders and len(table) == 6
    assert table.missing(commanders, adversaries) == []
    assert (out / "payoff.png").is_file() and (out / "ratings.json").is_file()
    # The run's snapshot and the training run's policy are the same weights.
    for commander in commanders:
        snapshot, run_policy = (table.get(commander, name) for name in adversaries[:2])
        assert snapshot.mean_return == run_policy.mean_return
    # Run again into the same folder: nothing left to play.
    assert main(command) == 0 and len(PayoffTable.load(out)) == 6


def test_tournament_without_an_adversary_is_a_clear_error(smoke, capsys):
    run, _ = smoke
    assert main(["tournament", str(run / "pool" / "commander" / "g000.pt")]) == 2
    assert "need at least one commander and one adversary" in capsys.readouterr().out


def test_alternate_schedule_with_warm_started_best_responses(tmp_path):
    config = write_config(
        tmp_path,
        generations=3,
        schedule="alternate",
        br_init="latest",
        meta_solver="pfsp",
        anchors=["direct"],
        exploitability_frames=0,
    )
    run = tmp_path / "run"
    assert main(["selfplay", str(config), "--run-dir", str(run)]) == 0
    assert sorted(p.name for p in (run / "pool" / "commander").glob("*.pt")) == [
        "g000.pt",
        "g002.pt",
    ]
    assert [p.name for p in (run / "pool" / "adversary").glob("*.pt")] == ["g001.pt"]
    info = json.loads((run / "pool/commander/g002.json").read_text())
    # Continued the generation-0 commander: its frames plus this generation's budget.
    assert info["parent"] == "commander/g000" and info["frames"] == 2 * 128
    # PFSP over the whole strategy set (the anchor too), plus the anchor's share.
    previous = json.loads((run / "meta/g001.json").read_text())
    assert info["opponent_mixture"] == previous["next_training_mixtures"]["commander"]
    assert set(info["opponent_mixture"]) == {"g001.pt", "scripted:direct"}
    assert info["opponent_mixture"]["scripted:direct"] >= 0.3
    meta = json.loads((run / "meta/g002.json").read_text())
    assert meta["meta_solver"] == "pfsp" and len(meta["commander_mixture"]) == 2


def test_a_loaded_initial_commander_needs_no_training(smoke, tmp_path):
    run, _ = smoke
    policy = run / "runs" / "g000-commander"  # a training run folder
    config = write_config(
        tmp_path, generations=1, initial_commander=str(policy), exploitability_frames=0
    )
    calls: list[str] = []
    with pytest.MonkeyPatch.context() as monkeypatch:
        counting_executor(monkeypatch, calls)
        assert main(["selfplay", str(config), "--run-dir", str(tmp_path / "loaded")]) == 0
    assert all(name.startswith("payoff/") for name in calls) and len(calls) == 2
    loaded = json.loads((tmp_path / "loaded/pool/commander/g000.json").read_text())
    assert loaded["sha256"] == json.loads((run / "pool/commander/g000.json").read_text())["sha256"]


def test_a_league_run_trains_main_agents_and_exploiters(tmp_path):
    config = write_config(
        tmp_path, generations=2, schedule="league", anchors=["direct"], exploitability_frames=0
    )
    run = tmp_path / "run"
    assert main(["selfplay", str(config), "--run-dir", str(run)]) == 0
    for role in ("commander", "adversary"):
        names = sorted(p.name for p in (run / "pool" / role).glob("*.pt"))
        expected = ["g001-league-exploiter.pt", "g001-main-exploiter.pt", "g001-main.pt"]
        assert names == (["g000.pt", *expected] if role == "commander" else expected)
    main_commander = json.loads((run / "pool/commander/g001-main.json").read_text())
    # the main commander continues the generation-0 commander
    assert main_commander["parent"] == "commander/g000" and main_commander["frames"] == 256
    assert main_commander["league_agent"] == "main"
    exploiter = json.loads((run / "pool/adversary/g001-main-exploiter.json").read_text())
    assert exploiter["opponent_mixture"] == {"g000.pt": 1.0}  # the main commander only
    assert exploiter["parent"] is None and exploiter["frames"] == 128
    meta = json.loads((run / "meta/g001.json").read_text())
    assert len(meta["commanders"]) == 4 and len(meta["adversaries"]) == 4  # anchor + 3
    assert len(PayoffTable.load(run)) == 16
    assert (run / "exploitability.csv").is_file() and (run / "training.png").is_file()


KILL_INSIDE = """
import os, signal, sys
from swarm_marl.train import loop
batches = {"n": 0}
real = loop.TrainingRun._after_batch
def after_batch(self, batch, stop):
    changed = real(self, batch, stop)
    if self.run_dir.name == os.environ["KILL_RUN"]:
        batches["n"] += 1
        if batches["n"] == int(os.environ["KILL_AFTER"]):
            os.kill(os.getpid(), signal.SIGKILL)  # no cleanup, no last save
    return changed
loop.TrainingRun._after_batch = after_batch
from swarm_marl.cli import main
sys.exit(main(sys.argv[1:]))
"""


@pytest.mark.parametrize(
    ("kill_run", "kill_after", "generations"),
    [("g000-commander", 3, 1), ("g001-adversary", 2, 2)],
    ids=["between-checkpoints", "after-a-checkpoint-against-a-pool"],
)
def test_a_kill_9_inside_a_best_response_then_resume_equals_the_uninterrupted_run(
    smoke, tmp_path, kill_run, kill_after, generations
):
    """SIGKILL after batch 3 of generation 0's commander best response (frame 96, between
    the checkpoints at 64 and 128), or after batch 2 (just after a checkpoint) of
    generation 1's adversary best response (its opponent a pool of commanders), then
    `--resume`: the same snapshots, payoff entries and meta-games as the uninterrupted run."""
    import subprocess  # the run must die for real, in a process of its own
    import sys

    reference, _ = smoke
    config = write_config(tmp_path, generations=generations, exploitability_frames=0)
    run = tmp_path / "run"
    env = {**os.environ, "KILL_RUN": kill_run, "KILL_AFTER": str(kill_after)}
    command = [sys.executable, "-c", KILL_INSIDE, "selfplay", str(config), "--run-dir", str(run)]
    killed = subprocess.run(command, env=env, capture_output=True, text=True, timeout=600)
    assert killed.returncode == -signal.SIGKILL, killed.stderr[-2000:]
    completed = json.loads((run / STATE_FILE).read_text())["completed"]
    generation, role = kill_run.split("-")
    assert f"{generation}/br-{role}" not in completed
    assert (run / "runs" / kill_run / "checkpoint.pt").is_file()

    assert main(["selfplay", "--resume", str(run)]) == 0
    hashes = _snapshot_hashes(run)
    assert hashes and hashes.items() <= _snapshot_hashes(reference).items()
    rows = (run / "payoff.csv").read_text().splitlines()
    reference_rows = (reference / "payoff.csv").read_text().splitlines()
    assert rows[0] == reference_rows[0] and set(rows) <= set(reference_rows)
    assert len(rows) - 1 == (2 if generations == 1 else 6)
    for name in [f"g{index:03d}" for index in range(generations)]:
        assert json.loads((run / f"meta/{name}.json").read_text()) == json.loads(
            (reference / f"meta/{name}.json").read_text()
        )
