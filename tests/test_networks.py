"""ObservationEncoder: mixture means doubled, covariances as scaled signed roots."""

from pathlib import Path

import pytest
import torch

from swarm_marl.config import load_scenario
from swarm_marl.core.observation_layout import observation_size
from swarm_marl.sides.networks import ObservationEncoder

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("k", [1, 3, 5], ids=lambda k: f"K={k}")
@pytest.mark.parametrize("layout", ["paper", "extended"])
def test_encoder_rescales_the_documented_fields(layout, k):
    cfg = load_scenario("paper_s1", {"observation.layout": layout, "observation.n_components": k})
    encoder = ObservationEncoder(cfg)
    size = observation_size(cfg)
    assert encoder.size == size
    # The paper part (module docs of swarm_marl.engine.observation): 2K blocks of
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


@pytest.mark.parametrize("layer_norm", [False, True])
def test_critic_layer_norm_normalises_every_hidden_layer(layer_norm):
    from torch import nn

    from swarm_marl.sides.networks import CriticNetwork

    cfg = load_scenario("paper_s1")
    torch.manual_seed(0)
    critic = CriticNetwork(ObservationEncoder(cfg), 32, [16, 8], 21, layer_norm=layer_norm)
    modules = [*critic.features, *critic.head]
    norms = [m for m in modules if isinstance(m, nn.LayerNorm)]
    assert len(norms) == (3 if layer_norm else 0)
    for index, module in enumerate(modules):  # each LayerNorm sits between Linear and ReLU
        if isinstance(module, nn.LayerNorm):
            assert isinstance(modules[index - 1], nn.Linear)
            assert isinstance(modules[index + 1], nn.ReLU)
    observation, action = torch.rand(4, ObservationEncoder(cfg).size) * 0.1, torch.rand(4, 21)
    before = critic(observation, action)
    with torch.no_grad():  # a normalised layer does not see the scale of its input layer
        critic.features[0].weight.mul_(10.0)
        critic.features[0].bias.mul_(10.0)
    after = critic(observation, action)
    assert before.shape == (4, 1)
    assert torch.allclose(before, after, atol=1e-4) == layer_norm


def test_critic_layer_norm_comes_from_the_agent_config():
    from torch import nn

    from swarm_marl.train.builders import make_critic
    from swarm_marl.train.config import AgentConfig

    cfg = load_scenario("paper_s1")
    agent = AgentConfig.model_validate({"network": {"features": 32, "hidden": [16]}})
    assert not any(isinstance(m, nn.LayerNorm) for m in make_critic(agent, cfg).modules())
    agent = AgentConfig.model_validate(
        {"network": {"features": 32, "hidden": [16], "critic_layer_norm": True}}
    )
    assert sum(isinstance(m, nn.LayerNorm) for m in make_critic(agent, cfg).modules()) == 2
    with pytest.raises(ValueError, match="critic_layer_norm"):
        AgentConfig.model_validate({"network": {"critic_layer_norm": "sometimes"}})


@pytest.mark.parametrize(
    "preset", sorted(path.stem for path in (REPO / "agents").glob("*.yaml")), ids=str
)
def test_every_agent_preset_builds_its_actor_and_critics(preset):
    from torch import nn

    from swarm_marl.train.builders import make_actor, make_critic
    from swarm_marl.train.config import load_run_config

    config = load_run_config("quick", preset, [])
    scenario = load_scenario("paper_s1")
    actor, critic = make_actor(config.agent, scenario), make_critic(config.agent, scenario)
    norms = sum(isinstance(m, nn.LayerNorm) for m in critic.modules())
    expected = 1 + len(config.agent.network.hidden) if config.agent.network.critic_layer_norm else 0
    assert norms == expected
    assert not any(isinstance(m, nn.LayerNorm) for m in actor.modules())
