"""Run files and run folders under hostile or unlucky conditions.

Crafted pickles must never run, real signals must leave a resumable checkpoint, run
folders are locked and never silently reused, metrics survive kills and torn writes,
and a full disk gives a clear error without stale temporary files.
"""

from __future__ import annotations

import csv
import errno
import os
import random
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import pytest
import torch

from swarm_marl.cli import main
from swarm_marl.files import FileWriteError, atomic_write_text, temporary_path
from swarm_marl.train import checkpoint as ckpt
from swarm_marl.train import load_checkpoint, load_policy, load_run_config, train
from swarm_marl.train.metrics import MetricsLog, read_metrics
from swarm_marl.train.run_folder import RunFolder, RunFolderError, default_run_dir
from tests.train.test_training import TINY

pytestmark = pytest.mark.slow  # training runs, signals and resumes

OVERRIDES = [a for a in TINY if a != "--set"]


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("hardening") / "run"
    result = train(load_run_config("quick", "td3_small", OVERRIDES), folder)
    assert not result.interrupted
    return folder


def _out(capsys) -> str:
    """Captured stdout with the console's line wrapping undone."""
    return " ".join(capsys.readouterr().out.split())


class _RunsAShellCommand:
    """Pickles as a call to os.system: loading it without weights_only runs the command."""

    def __init__(self, command: str) -> None:
        self.command = command

    def __reduce__(self):
        return (os.system, (self.command,))


def _malicious(path: Path, marker: Path, file_format: str) -> Path:
    torch.save({"format": file_format, "payload": _RunsAShellCommand(f"touch {marker}")}, path)
    return path


# ------------------------------------------------------------------ safe loading
def test_crafted_pickles_do_not_run_in_any_command(finished_run: Path, tmp_path: Path, capsys):
    marker = tmp_path / "pwned"
    probe = _malicious(tmp_path / "probe.pt", marker, ckpt.POLICY_FORMAT)
    torch.load(probe, weights_only=False)  # the file really is dangerous when unpickled
    assert marker.exists()
    marker.unlink()

    evil_policy = _malicious(tmp_path / "policy.pt", marker, ckpt.POLICY_FORMAT)
    evil_run = tmp_path / "evil_run"
    evil_run.mkdir()
    (evil_run / "config.yaml").write_text((finished_run / "config.yaml").read_text())
    _malicious(evil_run / "checkpoint.pt", marker, ckpt.FORMAT)
    _malicious(evil_run / "policy.pt", marker, ckpt.POLICY_FORMAT)
    gif = str(tmp_path / "out.gif")
    commands = [
        ["eval", str(evil_policy), "--episodes", "1"],
        ["eval", str(evil_run), "--episodes", "1"],
        ["play", "paper_easy", "--commander", str(evil_policy)],
        ["render", str(evil_run / "checkpoint.pt"), "--out", gif],
        ["train", "--resume", str(evil_run)],
    ]
    for command in commands:
        assert main(command) == 2, command
        out = _out(capsys)
        assert "refused to load" in out and "posix.system" in out, (command, out)
        assert not marker.exists(), command

    # a crafted replay file next to a genuine checkpoint
    resumable = tmp_path / "resumable"
    resumable.mkdir()
    for name in ("config.yaml", "checkpoint.pt", "metrics.csv"):
        (resumable / name).write_bytes((finished_run / name).read_bytes())
    replay = load_checkpoint(resumable)["replay_file"]
    _malicious(resumable / replay, marker, ckpt.REPLAY_FORMAT)
    assert main(["train", "--resume", str(resumable)]) == 2
    assert "refused to load" in _out(capsys)
    assert not marker.exists()


def test_checkpoints_and_policies_load_weights_only(finished_run: Path):
    for name in ("checkpoint.pt", "policy.pt", load_checkpoint(finished_run)["replay_file"]):
        payload = torch.load(finished_run / name, weights_only=True)  # raises on any object
        assert payload["format"].startswith("swarm_marl.")
    policy_size = (finished_run / "policy.pt").stat().st_size
    assert policy_size < (finished_run / "checkpoint.pt").stat().st_size / 3


def test_policy_file_is_a_frozen_deep_copy_with_a_checked_hash(finished_run, tmp_path):
    commander, payload = load_policy(finished_run)
    assert payload["side"] == "commander" and len(payload["sha256"]) == 64
    assert not any(p.requires_grad for p in commander.network.parameters())
    # the same actor from the full checkpoint (also loaded weights-only)
    _, from_checkpoint = load_policy(finished_run / "checkpoint.pt")
    assert from_checkpoint["sha256"] == payload["sha256"]
    damaged = dict(payload)
    damaged["actor"] = {k: v.clone() for k, v in payload["actor"].items()}
    weight = next(v for v in damaged["actor"].values() if v.is_floating_point() and v.numel())
    weight.add_(1.0)
    torch.save(damaged, tmp_path / "damaged.pt")
    with pytest.raises(ckpt.CheckpointError, match="do not match their recorded hash"):
        load_policy(tmp_path / "damaged.pt")


def test_checkpoint_with_missing_keys_is_a_clear_error(tmp_path: Path, capsys):
    path = tmp_path / "incomplete.pt"
    torch.save({"format": ckpt.FORMAT, "config": {}}, path)
    with pytest.raises(ckpt.CheckpointError, match=r"missing .*rng"):
        load_checkpoint(path)
    assert main(["eval", str(path), "--episodes", "1"]) == 2
    assert "incomplete file" in _out(capsys)
    torch.save({"format": ckpt.POLICY_FORMAT, "side": "commander"}, tmp_path / "policy.pt")
    assert main(["play", "paper_easy", "--commander", str(tmp_path / "policy.pt")]) == 2
    assert "missing actor, agent, scenario, sha256" in _out(capsys)


def test_rng_states_round_trip_as_plain_tensors():
    import numpy as np

    state = ckpt.rng_state()
    expected = (torch.rand(3), np.random.rand(3), random.random())
    ckpt.restore_rng_state(state)
    again = (torch.rand(3), np.random.rand(3), random.random())
    assert torch.equal(expected[0], again[0])
    assert np.array_equal(expected[1], again[1]) and expected[2] == again[2]


# ------------------------------------------------------------------ run folders
def test_a_fresh_run_refuses_a_folder_holding_a_run(finished_run: Path, tmp_path, capsys):
    copy = tmp_path / "copy"
    copy.mkdir()
    (copy / "metrics.csv").write_bytes((finished_run / "metrics.csv").read_bytes())
    config = load_run_config("quick", "td3_small", OVERRIDES)
    with pytest.raises(RunFolderError, match=r"already holds a run.*--resume.*--overwrite"):
        train(config, copy)
    argv = ["train", "quick", "--agent", "td3_small", *TINY, "--run-dir", str(copy)]
    assert main(argv) == 2
    assert "already holds a run" in _out(capsys)
    with pytest.raises(RunFolderError, match="holds no checkpoint"):
        train(config, tmp_path / "empty", resume=True)


def test_overwrite_starts_over(tmp_path: Path):
    folder = tmp_path / "run"
    folder.mkdir()
    (folder / "metrics.csv").write_text("frames,key,value\n999999,eval/return,1\n")
    (folder / "notes.txt").write_text("mine")
    overrides = [*OVERRIDES, "total_frames=128", "agent.collector.init_random_frames=64"]
    train(load_run_config("quick", "td3_small", overrides), folder, overwrite=True)
    frames = [f for series in read_metrics(folder / "metrics.csv").values() for f, _ in series]
    assert max(frames) < 999999
    assert (folder / "notes.txt").read_text() == "mine"  # only the run's own files go


def test_a_locked_folder_refuses_a_second_run(tmp_path: Path):
    busy = rf"in use by another run \(pid {os.getpid()}\)"
    with RunFolder.open(tmp_path / "busy", "new"), pytest.raises(RunFolderError, match=busy):
        train(load_run_config("quick", "td3_small", OVERRIDES), tmp_path / "busy")
    with RunFolder.open(tmp_path / "busy", "new"):  # released when the first one closed
        pass


def test_default_run_folders_are_unique_within_a_second(tmp_path: Path):
    made = {default_run_dir("quick", "td3_small", 0, root=tmp_path) for _ in range(5)}
    assert len(made) == 5 and all(path.is_dir() for path in made)
    assert len({temporary_path(tmp_path / "checkpoint.pt") for _ in range(5)}) == 5


# ------------------------------------------------------------------ metrics
def test_resume_cuts_metrics_logged_after_the_checkpoint_and_drops_a_torn_tail(
    finished_run: Path, tmp_path: Path
):
    run = tmp_path / "killed"
    run.mkdir()
    for name in ("config.yaml", "checkpoint.pt", "policy.pt", "metrics.csv"):
        (run / name).write_bytes((finished_run / name).read_bytes())
    saved = load_checkpoint(run)
    (run / saved["replay_file"]).write_bytes((finished_run / saved["replay_file"]).read_bytes())
    frames = saved["frames"]
    with open(run / "metrics.csv", "a") as handle:  # a kill -9 after the checkpoint...
        handle.write(f"{frames + 64},train/reward,0.5\n{frames + 64},loss/qvalue,1.0\n")
        handle.write(f"{frames + 128},train/rew")  # ...in the middle of a write
    config = load_run_config("quick", "td3_small", [*OVERRIDES, f"total_frames={frames + 256}"])
    with pytest.warns(UserWarning, match="torn last line"):
        train(config, run, resume=True)
    with open(run / "metrics.csv", newline="") as handle:
        rows = list(csv.reader(handle))[1:]
    pairs = Counter((int(f), key) for f, key, _ in rows)
    assert max(pairs.values()) == 1, [pair for pair, n in pairs.items() if n > 1]
    assert all(len(row) == 3 for row in rows)


def test_final_evaluation_is_logged_once(finished_run: Path):
    # TINY: total_frames 512 is a multiple of eval_every_frames 256
    frames = [f for f, _ in read_metrics(finished_run / "metrics.csv")["eval/return"]]
    assert len(frames) == len(set(frames)) and frames[-1] == 512


def test_metrics_log_keeps_rows_up_to_the_checkpoint(tmp_path: Path):
    path = tmp_path / "metrics.csv"
    log = MetricsLog(path)
    for frames in (0, 64, 128, 192):
        log.log(frames, {"train/reward": frames / 64})
    log.close()
    MetricsLog(path, keep_until_frames=128).close()
    assert [f for f, _ in read_metrics(path)["train/reward"]] == [0, 64, 128]


# ------------------------------------------------------------------ full disk
def test_a_full_disk_is_a_clear_error_and_leaves_no_temporary_file(
    finished_run: Path, tmp_path: Path, monkeypatch, capsys
):
    run = tmp_path / "full"
    run.mkdir()
    for path in finished_run.iterdir():
        if path.is_file() and not path.name.startswith("."):
            (run / path.name).write_bytes(path.read_bytes())
    before = (run / "checkpoint.pt").read_bytes()
    real_save = torch.save

    def disk_full(obj, target, *args, **kwargs):
        real_save(obj, target, *args, **kwargs)  # the bytes land, then the disk fills up
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(ckpt.torch, "save", disk_full)
    assert main(["train", "--resume", str(run), "--set", "total_frames=640"]) == 1
    out = _out(capsys)
    assert "No space left on device" in out and "free some space" in out
    assert "Traceback" not in out
    assert not list(run.glob(".*.tmp*")), "a temporary file was left behind"
    assert (run / "checkpoint.pt").read_bytes() == before  # the last good one is intact
    monkeypatch.setattr(ckpt.torch, "save", real_save)
    assert main(["train", "--resume", str(run), "--set", "total_frames=640"]) == 0


def test_an_unwritable_folder_is_a_clear_error(tmp_path: Path, monkeypatch):
    def read_only(self, *args, **kwargs):
        raise OSError(errno.EROFS, "Read-only file system")

    monkeypatch.setattr(Path, "write_text", read_only)
    with pytest.raises(FileWriteError, match=r"Read-only file system.*choose another folder"):
        atomic_write_text(tmp_path / "config.yaml", "x")
    assert not list(tmp_path.iterdir())


# ------------------------------------------------------------------ real signals
SIGNAL_RUN = [
    "train",
    "quick",
    "--agent",
    "td3_small",
    *TINY,
    "--set",
    "total_frames=100000",  # never finishes on its own within the test
    "--set",
    "agent.collector.updates_per_batch=16",
]


def _rows(path: Path) -> list[list[str]]:
    if not path.is_file():
        return []
    with open(path, newline="") as handle:
        return list(csv.reader(handle))[1:]


@pytest.mark.slow
@pytest.mark.parametrize(
    ("signum", "exit_code"),
    [(signal.SIGINT, 130), (signal.SIGTERM, 143)],
    ids=["sigint", "sigterm"],
)
def test_a_real_signal_at_a_random_moment_saves_and_resumes(tmp_path, signum, exit_code):
    run = tmp_path / "run"
    environment = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    process = subprocess.Popen(
        [sys.executable, "-m", "swarm_marl.cli", *SIGNAL_RUN, "--run-dir", str(run)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        env=environment,
    )
    try:
        deadline = time.monotonic() + 120
        while len(_rows(run / "metrics.csv")) < 30:  # training is under way
            assert process.poll() is None, process.stdout.read().decode()
            assert time.monotonic() < deadline, "training did not start"
            time.sleep(0.05)
        time.sleep(random.Random(signum * 7 + len(str(tmp_path))).uniform(0.0, 1.5))
        process.send_signal(signum)
        output = process.communicate(timeout=120)[0].decode()
    finally:
        process.kill()
    assert process.returncode == exit_code, output
    assert "Traceback" not in output, output
    saved = load_checkpoint(run)
    assert saved["frames"] > 0
    logged = max(int(row[0]) for row in _rows(run / "metrics.csv"))
    assert logged == saved["frames"], "metrics logged past the checkpoint"
    resumed = ["train", "--resume", str(run), "--set", f"total_frames={saved['frames'] + 128}"]
    assert main(resumed) == 0
    pairs = Counter((int(f), key) for f, key, _ in _rows(run / "metrics.csv"))
    assert max(pairs.values()) == 1
