"""`observation_layout`: the one owner of where each part of an observation lies."""

import pytest
import torch

from swarm_marl import SwarmEngagement
from swarm_marl.config import load_scenario
from swarm_marl.core.rng import BatchRandom
from swarm_marl.engine.observation import (
    GMM_FIELDS,
    MOTION_FIELDS,
    SwarmObserver,
    SwarmSummary,
    observation_bounds,
    observation_layout,
    observation_size,
)
from swarm_marl.stats import GaussianMixtureFit

PAPER_PARTS = ["own_mixture", "other_mixture"]
EXTENDED_PARTS = [
    *PAPER_PARTS,
    *("own_weights", "other_weights", "own_alive", "other_alive", "time_left"),
    *("own_motion", "other_motion"),
]
LAYOUTS = [("paper", PAPER_PARTS), ("extended", EXTENDED_PARTS)]


def config(layout: str, k: int = 3):
    overrides = {"observation.layout": layout, "observation.n_components": k}
    return load_scenario("paper_s1", overrides)


@pytest.mark.parametrize("k", [1, 3, 5], ids=lambda k: f"K={k}")
@pytest.mark.parametrize(("layout", "parts"), LAYOUTS, ids=[name for name, _ in LAYOUTS])
def test_slices_tile_the_vector_in_the_documented_order(layout, parts, k):
    cfg = config(layout, k)
    slices = observation_layout(cfg)
    assert list(slices) == parts
    sizes = {
        "mixture": len(GMM_FIELDS) * k,
        "weights": k,
        "alive": 1,
        "time_left": 1,
        "motion": len(MOTION_FIELDS) * k,
    }
    start = 0
    for name, where in slices.items():
        assert where.start == start and where.step is None, name
        assert where.stop - where.start == sizes[name.removeprefix("own_").removeprefix("other_")]
        start = where.stop
    assert start == observation_size(cfg)
    assert all(len(bound) == start for bound in observation_bounds(cfg))
    covered = torch.zeros(start, dtype=torch.int64)
    for where in slices.values():
        covered[where] += 1
    assert (covered == 1).all()  # every entry in exactly one part


def summary(num_envs: int, k: int, n: int, mean: float, weight: float, alive: float, motion):
    """A crafted side summary whose parts are told apart by their values."""
    component = torch.arange(k, dtype=torch.float32)
    means = torch.stack([mean + 0.01 * component, -mean - 0.01 * component], -1)
    scale = (1 + component)[:, None, None]
    covariances = torch.tensor([[1e-3, 2e-4], [3e-4, 4e-3]]) * scale  # (K, 2, 2)
    fit = GaussianMixtureFit(
        weights=torch.full((num_envs, k), weight),
        means=means.expand(num_envs, k, 2).clone(),
        covariances=covariances.expand(num_envs, k, 2, 2).clone(),
        mean_log_likelihood=torch.zeros(num_envs),
        n_iter=0,
        converged=torch.ones(num_envs, dtype=torch.bool),
        responsibilities=torch.full((num_envs, n, k), 1.0 / k),
    )
    motion = torch.tensor(motion).expand(num_envs, k, 3).clone()
    return SwarmSummary(fit=fit, alive_fraction=torch.full((num_envs,), alive), motion=motion)


@pytest.mark.parametrize(("layout", "parts"), LAYOUTS, ids=[name for name, _ in LAYOUTS])
def test_observer_writes_each_part_where_the_layout_says(layout, parts):
    cfg = config(layout)
    k, num_envs = cfg.observation.n_components, 2
    observer = SwarmObserver(cfg, num_envs, torch.device("cpu"), BatchRandom(num_envs, "cpu"))
    own = summary(num_envs, k, 4, mean=0.1, weight=0.25, alive=0.5, motion=[0.3, -0.2, 0.1])
    other = summary(num_envs, k, 4, mean=-0.2, weight=0.75, alive=0.2, motion=[-0.4, 0.6, -0.5])
    time_left = torch.full((num_envs,), 0.9)
    vector = observer._vector(own, other, time_left)

    def mixture(side: SwarmSummary) -> torch.Tensor:  # per component: GMM_FIELDS
        fit = side.fit
        fields = [fit.means[..., 0], fit.means[..., 1]]
        fields += [fit.covariances[..., i, j] for i in range(2) for j in range(2)]
        return torch.stack(fields, -1).flatten(1)

    expected = {"own_mixture": mixture(own), "other_mixture": mixture(other)}
    if layout == "extended":
        expected.update(
            own_weights=own.fit.weights,
            other_weights=other.fit.weights,
            own_alive=own.alive_fraction[:, None],
            other_alive=other.alive_fraction[:, None],
            time_left=time_left[:, None],
            own_motion=own.motion.flatten(1),
            other_motion=other.motion.flatten(1),
        )
    slices = observation_layout(cfg)
    assert vector.shape == (num_envs, observation_size(cfg))
    for name in parts:
        torch.testing.assert_close(vector[:, slices[name]], expected[name], msg=name)


@pytest.mark.parametrize("backend", ["torch", "numba"])
def test_engine_observations_follow_the_layout(backend):
    engine = SwarmEngagement("paper_s2", num_envs=3, seed=2, backend=backend)
    gen = torch.Generator().manual_seed(0)
    for _ in range(3):
        out = engine.step(torch.rand(3, engine.action_size, generator=gen) * 2 - 1)
    slices = observation_layout(engine.config)
    time_left = 1.0 - engine.step_count.float() / engine.config.max_cycles
    for side, other in (("commander", "adversary"), ("adversary", "commander")):
        vector = out.observations[side]
        for prefix, name in (("own", side), ("other", other)):
            fit = engine.latest_fit(name)
            mixture = torch.cat([fit.means, fit.covariances.flatten(-2)], -1).flatten(1)
            alive = engine.sides[name].alive.float().mean(1, keepdim=True)
            motion = engine.observer.latest[name].motion.flatten(1)
            torch.testing.assert_close(vector[:, slices[f"{prefix}_mixture"]], mixture)
            torch.testing.assert_close(vector[:, slices[f"{prefix}_weights"]], fit.weights)
            torch.testing.assert_close(vector[:, slices[f"{prefix}_alive"]], alive)
            torch.testing.assert_close(vector[:, slices[f"{prefix}_motion"]], motion)
        torch.testing.assert_close(vector[:, slices["time_left"]], time_left[:, None])
