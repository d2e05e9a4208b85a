"""A full disk during `torch.save` (checkpoints, policy files, replays) is one clear line.

torch reports a failed write as a `RuntimeError` (`[enforce fail at inline_container.cc:672]
. unexpected pos ...`, `PytorchStreamWriter failed writing file ...`), not an `OSError`;
`atomic_write` turns it into `FileWriteError` naming the file, says when the disk is
full, and leaves the old file as it was.
"""

from __future__ import annotations

import errno
import os
import subprocess
from collections import namedtuple
from pathlib import Path

import pytest
import torch

from swarm_marl import files
from swarm_marl.cli import main
from swarm_marl.files import FileWriteError, atomic_write, describe_file_error
from swarm_marl.train import checkpoint as ckpt

TORCH_DISK_FULL = "[enforce fail at inline_container.cc:672] . unexpected pos 832 vs 726"
TORCH_WRITE_FAILED = (
    "PytorchStreamWriter failed writing file data/0: file write failed\n"
    "Exception raised from writeRecord at ../caffe2/serialize/inline_container.cc:770"
)
FULL_LINE = "No space left on device (the disk is full; free some space and resume)"

StatVfs = namedtuple("StatVfs", "f_bavail f_frsize")


def _torch_writer(message: str):
    """A writer that writes part of the file, then fails as torch.save does."""

    def write(temporary: Path) -> None:
        temporary.write_bytes(b"partial")
        raise RuntimeError(message)

    return write


def _free_space(monkeypatch, free_bytes: int) -> None:
    monkeypatch.setattr(files.os, "statvfs", lambda folder: StatVfs(free_bytes // 4096, 4096))


def test_a_full_disk_during_torch_save_is_a_write_error_naming_the_file(tmp_path, monkeypatch):
    target = tmp_path / "checkpoint.pt"
    target.write_bytes(b"the last good checkpoint")
    _free_space(monkeypatch, 0)
    with pytest.raises(FileWriteError) as info:
        atomic_write(target, _torch_writer(TORCH_DISK_FULL))
    assert str(info.value) == f"cannot write {target}: {FULL_LINE}"
    assert info.value.errno == errno.ENOSPC
    assert target.read_bytes() == b"the last good checkpoint"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["checkpoint.pt"]  # no temporary


def test_another_torch_write_failure_gives_the_writers_first_line(tmp_path, monkeypatch):
    target = tmp_path / "policy.pt"
    _free_space(monkeypatch, 10 << 30)
    with pytest.raises(FileWriteError) as info:
        atomic_write(target, _torch_writer(TORCH_WRITE_FAILED))
    assert str(info.value) == (
        f"cannot write {target}: PytorchStreamWriter failed writing file data/0: file write failed"
    )
    assert info.value.errno is None
    assert not list(tmp_path.iterdir())


def test_the_cli_reports_a_failed_torch_save_in_one_line(tmp_path, monkeypatch, capsys):
    """`train` with torch.save failing at the first checkpoint (disk full): exit 1, one line."""
    _free_space(monkeypatch, 0)

    def full(obj, target, *args, **kwargs):
        Path(target).write_bytes(b"partial")
        raise RuntimeError(TORCH_DISK_FULL)

    monkeypatch.setattr(ckpt.torch, "save", full)
    run = tmp_path / "run"
    argv = ["train", "quick", "--agent", "td3_small", "--set", "total_frames=64"]
    for override in (
        "eval_every_frames=64",
        "eval_episodes=1",
        "checkpoint_every_frames=32",
        "agent.collector.num_envs=4",
        "agent.collector.frames_per_batch=32",
        "agent.collector.init_random_frames=32",
        "agent.collector.updates_per_batch=1",
        "agent.network.features=8",
        "agent.network.hidden=[8]",
        "agent.replay.size=256",
        "agent.replay.batch_size=16",
        "agent.prior.source=none",
    ):
        argv += ["--set", override]
    assert main([*argv, "--run-dir", str(run)]) == 1
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert last.startswith(f"write error: cannot write {run}/")
    assert last.endswith(f".pt: {FULL_LINE}")
    assert not list(run.glob(".*.tmp*"))


def test_an_os_error_is_one_line_with_the_file_and_a_remedy():
    exc = OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), "/runs/x/pool/commander/g001.pt")
    assert describe_file_error(exc) == f"/runs/x/pool/commander/g001.pt: {FULL_LINE}"
    # shutil.copyfile (a self-play snapshot) names the source first, the target second
    copy = OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), "/runs/x/policy.pt", None, "/p.pt")
    assert describe_file_error(copy) == f"/runs/x/policy.pt -> /p.pt: {FULL_LINE}"


def test_the_cli_reports_an_os_error_with_its_file(tmp_path, monkeypatch, capsys):
    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(tmp_path / "out.gif"))

    monkeypatch.setattr("swarm_marl.cli.commands.play_episodes", full)
    assert main(["play", "paper_s1", "--set", "max_cycles=1"]) == 1
    assert capsys.readouterr().out == f"file error: {tmp_path / 'out.gif'}: {FULL_LINE}\n"


@pytest.fixture
def small_tmpfs(tmp_path):
    """A real 2 MiB file system (tmpfs); skipped where mounting is not permitted."""
    mount = tmp_path / "small"
    mount.mkdir()
    result = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(mount)],
        capture_output=True,
        check=False,
    )
    if result.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {result.stderr.decode().strip()}")
    yield mount
    if subprocess.run(["umount", str(mount)], capture_output=True, check=False).returncode:
        subprocess.run(["umount", "-l", str(mount)], check=False)  # a file still open: lazily


def test_a_real_full_disk_keeps_the_old_checkpoint(small_tmpfs):
    path = small_tmpfs / "checkpoint.pt"
    ckpt.save_checkpoint(path, {"frames": 1, "weights": torch.zeros(100)})
    before = path.read_bytes()
    with pytest.raises(FileWriteError) as info:  # 4 MB into 2 MiB
        ckpt.save_checkpoint(path, {"frames": 2, "weights": torch.zeros(1_000_000)})
    assert str(info.value) == f"cannot write {path}: {FULL_LINE}"
    assert path.read_bytes() == before
    assert [p.name for p in small_tmpfs.iterdir()] == ["checkpoint.pt"]
    ckpt.save_checkpoint(path, {"frames": 3, "weights": torch.zeros(100)})  # space is back
    assert torch.load(path, weights_only=True)["frames"] == 3
