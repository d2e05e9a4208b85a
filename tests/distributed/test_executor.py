"""Self-play jobs as Ray tasks: the same files as the local executor, retries after a
worker dies, and clear errors for a missing cluster."""

from __future__ import annotations

import json
import os
import signal
import socket
from pathlib import Path

import pytest
import yaml

from swarm_marl.cli import main
from swarm_marl.config.loading import ConfigError
from swarm_marl.selfplay import jobs
from swarm_marl.selfplay.config import JobsRayConfig, load_selfplay_config
from swarm_marl.selfplay.loop import run_selfplay
from swarm_marl.selfplay.payoff import PayoffTable
from swarm_marl.selfplay.ray_jobs import RayJobMap
from swarm_marl.selfplay.tournament import gather_entrants, run_tournament
from tests.selfplay.test_loop import SMALL_SWARMS, TINY

pytestmark = pytest.mark.slow  # a local Ray instance and self-play runs

pytest.importorskip("ray")

# Two generations (a commander, then an attacker) and three payoff entries; the
# exploitability check runs through the same job map (tests/selfplay cover it locally).
RAY_TINY = {**TINY, "schedule": "alternate", "generations": 2, "exploitability_frames": 0}


def selfplay_config(folder: Path, **changes):
    path = folder / "tiny_selfplay.yaml"
    path.write_text(yaml.safe_dump({**RAY_TINY, **changes}))
    return load_selfplay_config(path)


@pytest.fixture(scope="module")
def local_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("local")
    assert run_selfplay(selfplay_config(folder), folder / "run") == 0
    return folder / "run"


def _files(run: Path, pattern: str) -> dict[str, bytes]:
    return {str(p.relative_to(run)): p.read_bytes() for p in sorted(run.glob(pattern))}


def _snapshot_hashes(run: Path) -> dict[str, str]:
    return {
        str(path.relative_to(run)): json.loads(path.read_text())["sha256"]
        for path in sorted((run / "pool").glob("*/g*.json"))
    }


def test_a_selfplay_run_on_ray_writes_the_local_payoff_table(local_run, ray_instance, tmp_path):
    config = selfplay_config(tmp_path, executor="ray")
    run = tmp_path / "run"
    assert run_selfplay(config, run) == 0
    assert (run / "payoff.csv").read_bytes() == (local_run / "payoff.csv").read_bytes()
    assert len(PayoffTable.load(run)) == 3
    for pattern in ("meta/*.json", "jobs/*/*.json"):
        ray_files, local_files = _files(run, pattern), _files(local_run, pattern)
        assert ray_files and ray_files == local_files, pattern
    assert _snapshot_hashes(run) == _snapshot_hashes(local_run)  # the same weights
    # Best-response run folders came back through the driver, with the driver's paths.
    for name in ("g000-commander", "g001-adversary"):
        folder = run / "runs" / name
        assert {"policy.pt", "checkpoint.pt", "metrics.csv", "config.yaml"} <= {
            p.name for p in folder.iterdir()
        }
        saved = yaml.safe_load((folder / "config.yaml").read_text())
        assert saved["opponent"].startswith(f"pool:{run}/pool/")
    assert (run / "pool" / "adversary" / "mixture.json").is_file()
    # A finished run resumed on Ray has nothing left to run.
    resumed = selfplay_config(tmp_path, executor="ray")
    calls: list[str] = []

    def counting(pending):
        calls.extend(job.name for job in pending)
        yield from RayJobMap(resumed.ray)(pending)

    assert run_selfplay(resumed, run, resume=True, job_map=counting) == 0
    assert calls == []


def test_a_tournament_on_ray_equals_the_local_one(local_run, ray_instance, tmp_path):
    entrants = gather_entrants([local_run], ["direct", "zigzag"])
    options = {"scenario": "paper_s1", "episodes": 2, "seed": 3}
    local = run_tournament(entrants, tmp_path / "local", overrides=SMALL_SWARMS, **options)
    on_ray = run_tournament(
        entrants, tmp_path / "ray", overrides=[*SMALL_SWARMS, "executor=ray"], **options
    )
    assert len(local) == 1 * 3  # commander g000 x (attacker g001, two scripted)
    assert on_ray.to_csv() == local.to_csv()
    assert (tmp_path / "ray" / "payoff.csv").read_bytes() == (
        tmp_path / "local" / "payoff.csv"
    ).read_bytes()


def _attempts(folder: Path, job: jobs.Job) -> list[int]:
    path = folder / (job.name.replace("/", "_").replace("|", "_") + ".log")
    return [int(line) for line in path.read_text().split()] if path.exists() else []


class KillFirstAttempt:
    """Worker hook: log each attempt's pid; SIGKILL the worker on a job's first attempt."""

    def __init__(self, folder: Path, victim: str) -> None:
        self.folder, self.victim = folder, victim

    def __call__(self, job: jobs.Job) -> None:
        path = self.folder / (job.name.replace("/", "_").replace("|", "_") + ".log")
        first = not path.exists()
        with path.open("a") as log:
            log.write(f"{os.getpid()}\n")
        if job.name == self.victim and first:
            os.kill(os.getpid(), signal.SIGKILL)  # the worker dies with the job in flight


def test_a_job_whose_worker_dies_is_retried_and_recorded_once(local_run, ray_instance, tmp_path):
    entrants = gather_entrants([local_run], ["direct"])
    victim = f"payoff/{local_run.name}/commander/g000|scripted:direct"
    hook = KillFirstAttempt(tmp_path, victim)
    job_map = RayJobMap(JobsRayConfig(max_retries=2), worker_hook=hook)
    options = {"scenario": "paper_s1", "episodes": 2, "seed": 3, "overrides": SMALL_SWARMS}
    table = run_tournament(entrants, tmp_path / "ray", job_map=job_map, **options)
    reference = run_tournament(entrants, tmp_path / "local", **options)
    assert table.to_csv() == reference.to_csv()
    rows = (tmp_path / "ray" / "payoff.csv").read_text().splitlines()[1:]
    assert len(rows) == len(reference) == 2 and len(set(rows)) == 2
    logs = {path.name: path.read_text().split() for path in tmp_path.glob("*.log")}
    (victim_log,) = [pids for name, pids in logs.items() if "g000" in name and "direct" in name]
    assert len(victim_log) == 2 and victim_log[0] != victim_log[1]  # killed, then retried
    assert all(len(pids) == 1 for name, pids in logs.items() if pids is not victim_log)


def test_a_job_that_fails_by_itself_is_not_retried(ray_instance, tmp_path):
    job = jobs.payoff_job(
        "payoff/missing|scripted:direct",
        commander="missing",
        adversary="scripted:direct",
        commander_spec="heuristic-not-a-spec",
        adversary_spec="scripted:direct",
        scenario="paper_s1",
        overrides=SMALL_SWARMS,
        episodes=1,
        seed=0,
        output=tmp_path / "entry.json",
    )
    job_map = RayJobMap(JobsRayConfig(), worker_hook=KillFirstAttempt(tmp_path, ""))
    with pytest.raises(ConfigError, match="not a driver spec"):
        list(job_map([job]))
    assert len(_attempts(tmp_path, job)) == 1


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def test_a_ray_address_where_nothing_listens_is_a_clear_error(local_run, tmp_path, capsys):
    address = f"127.0.0.1:{_free_port()}"
    policy = local_run / "pool" / "commander" / "g000.pt"
    command = ["tournament", str(policy), "--scripted", "direct", "--out", str(tmp_path / "t")]
    settings = ["--set", "executor=ray", "--set", f"ray.address={address}"]
    assert main([*command, *settings]) == 2
    assert f"ray.address={address!r}: no Ray cluster answers there" in capsys.readouterr().out
    config = selfplay_config(tmp_path, executor="ray", ray={"address": f"ray://{address}"})
    with pytest.raises(ConfigError, match="no Ray cluster answers there"):
        run_selfplay(config, tmp_path / "run")
    assert not (tmp_path / "run" / "payoff.csv").exists()
