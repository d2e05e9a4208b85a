"""The one-kernel decision step (`kernels.step`) against the separate numba kernels.

The fused step composes the same per-environment functions, so everything a step
leaves behind must be bit-identical to the separate path's: outcome, observations,
decoded groups, unit states, mixture fits, group memory, step counts, totals and
every random stream.
"""

from __future__ import annotations

import pytest
import torch

from swarm_marl.adversaries.strategies import Spread, strategy_kernel
from swarm_marl.bench import BenchActions, worst_case_overrides
from swarm_marl.engine import SwarmEngagement
from swarm_marl.kernels.parallel import PARALLEL_FROM
from swarm_marl.kernels.step import BLOCK

PROBABILISTIC = {
    "engagement.kill_probability": 0.5,
    "engagement.adversary_lethality": 0.3,
    "engagement.expend_interceptors": True,
}
CASES = {
    "spread-B1": ("paper_s1", 1, {}),
    "spread-parallel": ("paper_s1", max(PARALLEL_FROM, BLOCK) + 3, {}),
    "direct-probabilistic": (
        "paper_s1",
        PARALLEL_FROM + 1,
        {**PROBABILISTIC, "adversary.strategy": {"name": "direct"}},
    ),
    "overlapping-swarms": ("paper_s1", 5, worst_case_overrides("paper_s1")),
    "easy-B1": ("paper_easy", 1, {}),
}


def _engines(scenario: str, num_envs: int, overrides: dict) -> tuple:
    fused, separate = (
        SwarmEngagement(scenario, num_envs=num_envs, seed=7, overrides=overrides) for _ in range(2)
    )
    assert fused.use_fused_step
    separate.use_fused_step = False  # the kernels one by one
    return fused, separate


def _snapshot(engine: SwarmEngagement, outcome) -> list[torch.Tensor]:
    """Every tensor a step leaves behind."""
    tensors = [outcome.reward, outcome.adversary_reward, outcome.terminated, outcome.truncated]
    tensors += [*outcome.counters.values(), *outcome.reward_terms.values()]
    tensors += list(outcome.observations.values())
    decoded = outcome.decoded["commander"]
    tensors += [decoded.controls, decoded.slots, decoded.group_count, decoded.requested_groups]
    tensors += [decoded.means, decoded.stds]
    for side in engine.sides.values():
        tensors += [side.state, side.alive]
    for summary in engine.observer.latest.values():
        fit = summary.fit
        tensors += [fit.weights, fit.means, fit.covariances, fit.mean_log_likelihood]
        tensors += [fit.converged, fit.responsibilities, summary.alive_fraction, summary.motion]
    tensors += [engine.observer.warm, engine.step_count, *engine.episode_totals.values()]
    tensors += list(engine.group_controller.memory["commander"])
    for stream in engine.random_streams:
        tensors += list(stream.get_state().values())
    return tensors


@pytest.mark.parametrize("case", list(CASES), ids=list(CASES))
def test_fused_step_equals_the_separate_kernels(case):
    scenario, num_envs, overrides = CASES[case]
    fused, separate = _engines(scenario, num_envs, overrides)
    for engine in (fused, separate):
        engine.observe()
    actions = BenchActions("random", num_envs, fused.action_size, seed=5)
    finished = 0
    for _ in range(60):  # past max_cycles: partial resets and cold restarts included
        action = actions()
        outcomes = [engine.step(action) for engine in (fused, separate)]
        a, b = (_snapshot(e, o) for e, o in zip((fused, separate), outcomes, strict=True))
        assert list(outcomes[0].counters) == list(outcomes[1].counters)
        assert len(a) == len(b)
        for x, y in zip(a, b, strict=True):
            assert x.dtype == y.dtype and torch.equal(x, y)
        done = outcomes[0].terminated | outcomes[0].truncated
        if bool(done.any()):
            finished += int(done.sum())
            for engine in (fused, separate):
                engine.reset(env_ids=done)
                engine.observe(env_ids=done)
    assert finished > 0


def test_fused_step_only_where_the_sides_allow_it():
    assert SwarmEngagement("paper_s1").use_fused_step  # spread
    assert SwarmEngagement("paper_s1", adversary="scripted:direct").use_fused_step
    assert SwarmEngagement("paper_s2").use_fused_step is False  # waves: no kernel
    assert SwarmEngagement("paper_s1", adversary="external").use_fused_step is False
    assert SwarmEngagement("paper_s1", backend="torch").use_fused_step is False


def test_only_the_built_in_classes_have_a_kernel():
    engine = SwarmEngagement("paper_s1")
    strategy = engine.strategy
    assert strategy_kernel(strategy) is not None

    class Held(Spread):  # a user's variant may steer otherwise: no kernel for it
        def controls(self, view, rng):
            return torch.zeros(view.own.shape[0], view.own.shape[1], 2)

    variant = Held(strategy.scenario, strategy.params, strategy.num_envs)
    assert strategy_kernel(variant) is None


def test_the_phase_timer_still_sees_every_phase():
    engine = SwarmEngagement("paper_s1", seed=2)
    engine.timer.enabled = True
    engine.observe()
    engine.step(torch.zeros(1, engine.action_size))
    assert {"simulation", "observation"} <= set(engine.timer.seconds)
