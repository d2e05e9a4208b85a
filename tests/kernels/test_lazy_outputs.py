"""The numba backend wraps its outputs as tensors only when they are read: what is read
must be what the eager wrapping gave (same values, shared memory, one tensor per read)."""

import numpy as np
import pytest
import torch

from swarm_marl.engine import HostTensors, SwarmEngagement
from swarm_marl.engine.numba_parts import HostDecodedAction


def test_host_tensors_is_a_read_only_mapping_of_shared_tensors():
    arrays = {"eliminated": np.array([3, 1]), "leaked": np.array([0, 2])}
    mapping = HostTensors(arrays)
    assert list(mapping) == ["eliminated", "leaked"] and len(mapping) == 2
    first = mapping["eliminated"]
    assert first is mapping["eliminated"]  # made once
    assert torch.equal(first, torch.tensor([3, 1]))
    arrays["eliminated"][0] = 7  # shares the array's memory, as torch.from_numpy does
    assert int(first[0]) == 7
    assert dict(mapping).keys() == arrays.keys()
    with pytest.raises(KeyError):
        mapping["nothing"]
    with pytest.raises(TypeError):
        mapping["leaked"] = torch.zeros(2)  # type: ignore[index]


def test_host_decoded_action_fields_become_tensors_on_read():
    decoded = HostDecodedAction(
        controls=np.zeros((1, 3, 2), np.float32),
        slots=np.zeros((1, 3), np.int64),
        group_count=np.array([2]),
        requested_groups=np.array([3]),
        means=np.zeros((1, 5, 2), np.float32),
        stds=np.ones((1, 5, 2), np.float32),
    )
    assert isinstance(decoded.group_count, torch.Tensor)
    assert decoded.group_count is decoded.group_count
    assert int(decoded.requested_groups[0]) == 3
    with pytest.raises(AttributeError):
        decoded.nothing  # noqa: B018


def test_numba_step_outputs_match_the_torch_backend_types_and_fits():
    engines = {
        backend: SwarmEngagement("paper_s1", num_envs=2, seed=3, backend=backend)
        for backend in ("numba", "torch")
    }
    action = torch.zeros(2, engines["numba"].action_size)
    outcomes = {backend: engine.step(action) for backend, engine in engines.items()}
    fast, slow = outcomes["numba"], outcomes["torch"]
    assert list(fast.counters) == list(slow.counters)
    assert list(fast.reward_terms) == list(slow.reward_terms)
    for key in fast.counters:
        assert fast.counters[key].dtype == slow.counters[key].dtype, key
    for key in fast.reward_terms:
        assert fast.reward_terms[key].dtype == slow.reward_terms[key].dtype, key
    # the fits behind the observation are made from the kernel's arrays when read
    fit = engines["numba"].latest_fit("commander")
    observation = fast.observations["commander"]
    assert torch.equal(fit.means[0, :, 0], observation[0, 0 : 6 * fit.weights.shape[1] : 6])
    assert fit.responsibilities.shape == (2, 100, fit.weights.shape[1])
