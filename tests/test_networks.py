"""ObservationEncoder: mixture means doubled, covariances as scaled signed roots."""

import pytest
import torch

from swarm_marl.config import load_scenario
from swarm_marl.networks import ObservationEncoder
from swarm_marl.observation import observation_size


@pytest.mark.parametrize("k", [1, 3, 5], ids=lambda k: f"K={k}")
@pytest.mark.parametrize("layout", ["paper", "extended"])
def test_encoder_rescales_the_documented_fields(layout, k):
    cfg = load_scenario("paper_s1", {"observation.layout": layout, "observation.n_components": k})
    encoder = ObservationEncoder(cfg)
    size = observation_size(cfg)
    assert encoder.size == size
    # The paper part (module docs of swarm_marl.observation): 2K blocks of
    # [μx, μy, σxx, σxy, σyx, σyy], written out here independently of the layout code.
    scale, is_cov = torch.ones(size), torch.zeros(size, dtype=torch.bool)
    for block in range(2 * k):
        scale[6 * block : 6 * block + 2] = 2.0
        scale[6 * block + 2 : 6 * block + 6] = 4.0
        is_cov[6 * block + 2 : 6 * block + 6] = True
    assert torch.equal(encoder.scale, scale)
    assert torch.equal(encoder.is_cov, is_cov)

    observation = torch.linspace(-0.5, 0.5, size)[None]
    expected = (
        torch.where(
            is_cov, torch.sign(observation) * torch.sqrt(observation.abs() + 1e-12), observation
        )
        * scale
    )
    assert torch.equal(encoder(observation), expected)
