"""The numba and torch backends of the engine: same streams, same steps, same episodes."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from scipy import stats

from swarm_marl.config import ConfigError
from swarm_marl.engine import SwarmEngagement
from swarm_marl.evaluation import play_episodes
from swarm_marl.sides.baselines import HeuristicCommander, RandomCommander

SHIPPED = ("paper_easy", "paper_s1", "paper_s2", "paper_s3")


def test_auto_picks_numba_on_the_cpu_and_the_choice_is_validated():
    assert SwarmEngagement("paper_s1").backend == "numba"
    assert SwarmEngagement("paper_s1", backend="torch").backend == "torch"
    sklearn = SwarmEngagement("paper_s1", overrides={"stats_backend": "sklearn"})
    assert sklearn.backend == "torch"  # the scikit-learn reference is a torch-backend path
    with pytest.raises(ConfigError, match="backend"):
        SwarmEngagement("paper_s1", backend="jax")
    with pytest.raises(ConfigError, match="sklearn needs backend torch"):
        SwarmEngagement("paper_s1", backend="numba", overrides={"stats_backend": "sklearn"})


def _pair(scenario: str, num_envs: int, seed: int, **kwargs):
    return tuple(
        SwarmEngagement(scenario, num_envs=num_envs, seed=seed, backend=b, **kwargs)
        for b in ("numba", "torch")
    )


@pytest.mark.parametrize("strategy", ["direct", "spread"])
def test_attacker_kernels_give_the_torch_controls(strategy):
    fast, reference = _pair("paper_s1", 16, 4, adversary=f"scripted:{strategy}")
    for _ in range(6):
        controls = reference.scripted_adversary_controls()
        torch.testing.assert_close(fast.scripted_adversary_controls(), controls, atol=1e-4, rtol=0)
        for engine in (fast, reference):
            engine.step_controls(engine.zero_controls(), controls)
        fast.adversary_state = reference.adversary_state.clone()


def test_first_decision_step_agrees_to_float_rounding():
    """Same observation, groups, sampled controls and events from the same seed."""
    fast, reference = _pair("paper_s1", 8, 11)
    first = [engine.observe() for engine in (fast, reference)]
    for side in ("commander", "adversary"):
        torch.testing.assert_close(first[0][side], first[1][side], atol=1e-5, rtol=0)
    action = RandomCommander(seed=3)(fast)
    outs = [engine.step(action) for engine in (fast, reference)]
    decoded = [out.decoded["commander"] for out in outs]
    assert torch.equal(decoded[0].slots, decoded[1].slots)
    assert torch.equal(decoded[0].group_count, decoded[1].group_count)
    torch.testing.assert_close(decoded[0].controls, decoded[1].controls, atol=1e-3, rtol=0)
    for key in outs[1].counters:
        assert torch.equal(outs[0].counters[key], outs[1].counters[key]), key
    torch.testing.assert_close(outs[0].reward, outs[1].reward)
    for side in ("commander", "adversary"):
        torch.testing.assert_close(
            outs[0].observations[side], outs[1].observations[side], atol=1e-3, rtol=0
        )
    streams = [[s.counters.clone() for s in engine.random_streams] for engine in (fast, reference)]
    for a, b in zip(*streams, strict=True):
        assert torch.equal(a, b), "both backends consume the same draws"


def _episodes(scenario: str, backend: str, episodes: int, seed: int, commander_kind: str):
    engine = SwarmEngagement(scenario, num_envs=episodes, seed=seed, backend=backend)
    commander = HeuristicCommander() if commander_kind == "heuristic" else RandomCommander(seed)
    figures = play_episodes(engine, commander)
    n = figures.num_attackers
    return {
        "elimination": (figures.eliminated / n).numpy(),
        "leaks": (figures.leaked / n).numpy(),
        "length": figures.steps.numpy(),
    }


def _agree(a: np.ndarray, b: np.ndarray) -> tuple[bool, str]:
    """Two samples of one figure agree: means within 4 standard errors, KS p > 1e-3."""
    se = math.sqrt(a.var(ddof=1) / len(a) + b.var(ddof=1) / len(b)) + 1e-9
    gap = abs(a.mean() - b.mean())
    ks = stats.ks_2samp(a, b).pvalue if (a.std() + b.std()) > 0 else 1.0
    return (
        gap <= 4 * se + 1e-6 and ks > 1e-3,
        f"means {a.mean():.4f} vs {b.mean():.4f}, KS p={ks:.2g}",
    )


@pytest.mark.slow
@pytest.mark.parametrize("scenario", SHIPPED)
@pytest.mark.parametrize("commander_kind", ["random", "heuristic"])
def test_whole_episode_distributions_agree_between_backends(scenario, commander_kind):
    """200 seeded episodes per backend: elimination, leaks and length distributions agree.

    The backends draw the same random numbers, so most episodes are identical; the rest
    differ by float rounding that tipped a decision. A different kill or leak rule moves
    these distributions far beyond the tolerance (see the negative control below).
    """
    fast = _episodes(scenario, "numba", 200, 5, commander_kind)
    reference = _episodes(scenario, "torch", 200, 5, commander_kind)
    for figure in ("elimination", "leaks", "length"):
        ok, detail = _agree(fast[figure], reference[figure])
        assert ok, f"{scenario} {commander_kind} {figure}: {detail}"


def test_the_episode_comparison_detects_a_different_kill_rule():
    """Negative control: a kill probability of 0.5 instead of 1 fails the comparison."""
    fast = _episodes("paper_s1", "numba", 200, 5, "random")
    engine = SwarmEngagement(
        "paper_s1",
        num_envs=200,
        seed=5,
        backend="torch",
        overrides={"engagement.kill_probability": 0.5},
    )
    figures = play_episodes(engine, RandomCommander(5))
    n = figures.num_attackers
    changed = {
        "elimination": (figures.eliminated / n).numpy(),
        "leaks": (figures.leaked / n).numpy(),
        "length": figures.steps.numpy(),
    }
    assert not all(_agree(fast[f], changed[f])[0] for f in changed)


def test_a_partial_observation_keeps_the_other_environments_vectors_and_motion():
    engine = SwarmEngagement("paper_s1", num_envs=6, seed=3, backend="numba")
    engine.observe()
    commander = RandomCommander(0)
    for _ in range(3):
        engine.step(commander(engine))
    before = {side: obs.clone() for side, obs in engine.last_observations.items()}
    motion = {side: engine.observer.latest[side].motion.clone() for side in before}
    engine.reset(seed=9, env_ids=[1, 4])
    after = engine.observe([1, 4])
    kept = [0, 2, 3, 5]
    for side in before:
        torch.testing.assert_close(after[side][kept], before[side][kept], rtol=0, atol=0)
        latest = engine.observer.latest[side].motion
        torch.testing.assert_close(latest[kept], motion[side][kept], rtol=0, atol=0)
        assert not torch.equal(after[side][[1, 4]], before[side][[1, 4]])
