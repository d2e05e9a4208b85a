"""The replay file holds the filled part of the buffer, not its whole storage."""

import torch
from tensordict import TensorDict

from swarm_marl.train.checkpoint import load_replay, save_replay


def test_a_replay_slice_is_saved_at_its_own_size(tmp_path):
    storage = TensorDict({"obs": torch.zeros(100_000, 63)}, batch_size=[100_000])
    storage["obs"][:1000] = torch.arange(1000.0)[:, None]
    path = save_replay(tmp_path / "replay-1000.pt", storage[:1000])
    assert path.stat().st_size < 2 * 1000 * 63 * 4  # the slice (252 kB), not the 25 MB storage
    loaded = load_replay(path)
    assert loaded.shape == torch.Size([1000])
    assert torch.equal(loaded["obs"], storage["obs"][:1000])
