"""Reference commanders: valid actions, determinism, and heuristic > random on paper_s1."""

import torch

from swarm_marl import SwarmEngagement
from swarm_marl.sides.baselines import COMMANDERS, HeuristicCommander, RandomCommander


def episode_figures(scenario, commander, num_envs=48, seed=1):
    engine = SwarmEngagement(scenario, num_envs=num_envs, seed=seed)
    running = torch.ones(num_envs, dtype=torch.bool)
    returns = torch.zeros(num_envs)
    leaked = torch.zeros(num_envs)
    while running.any():
        out = engine.step(commander(engine))
        returns += torch.where(running, out.reward, 0.0)
        ended = running & (out.terminated | out.truncated)
        leaked = torch.where(ended, engine.episode_totals["leaked"].float(), leaked)
        running &= ~ended
    return returns.mean().item(), leaked.mean().item()


def test_heuristic_clearly_beats_random_on_paper_s1():
    heuristic_return, heuristic_leaks = episode_figures("paper_s1", HeuristicCommander())
    random_return, random_leaks = episode_figures("paper_s1", RandomCommander(seed=0))
    assert heuristic_return > random_return + 3.0, (heuristic_return, random_return)
    assert heuristic_leaks < 0.6 * random_leaks, (heuristic_leaks, random_leaks)


def test_commanders_give_valid_actions_in_every_scenario():
    for scenario in ("paper_easy", "paper_s1", "paper_s2", "paper_s3"):
        engine = SwarmEngagement(scenario, num_envs=3, seed=0)
        for make in COMMANDERS.values():
            commander = make()
            for _ in range(3):
                action = commander(engine)
                assert action.shape == (3, 21) and torch.isfinite(action).all()
                assert (action.abs() <= 1).all()
                engine.step(action)


def test_heuristic_forms_one_group_per_attacker_component():
    engine = SwarmEngagement("paper_s2", num_envs=2, seed=0)
    engine.observe()
    out = engine.step(HeuristicCommander()(engine))
    components = (engine.observer.latest["adversary"].fit.weights > 0.05).sum(1)
    assert (out.decoded["commander"].requested_groups >= 1).all()
    assert (out.decoded["commander"].requested_groups <= components.clamp(1, 5) + 1).all()


def test_random_commander_is_seeded():
    engine = SwarmEngagement("paper_s1", num_envs=2, seed=0)
    assert torch.equal(RandomCommander(3)(engine), RandomCommander(3)(engine))
    assert not torch.equal(RandomCommander(3)(engine), RandomCommander(4)(engine))


def _four_scattered_attackers(seed=0):
    engine = SwarmEngagement("paper_s1", num_envs=2, seed=seed)
    adversary = engine.sides["adversary"]
    alive = torch.zeros_like(adversary.alive)
    alive[:, :4] = True
    adversary.alive = alive
    corners = torch.tensor([[1500.0, 1500.0], [1500.0, -1500.0], [500.0, 1400.0], [500.0, -1400.0]])
    adversary.state[:, :4, :2] = corners
    engine.observe()
    return engine


def test_heuristic_chases_each_straggler_unless_told_not_to():
    """With four attackers left, one group each; without straggler chasing the groups
    follow the attacker mixture's components (three here) instead."""
    groups = {}
    for chase in (True, False):
        engine = _four_scattered_attackers()
        components = (engine.latest_fit("adversary").weights > 0.05).sum(1)
        out = engine.step(HeuristicCommander(chase_stragglers=chase)(engine))
        groups[chase] = out.decoded["commander"].requested_groups
    assert (groups[True] == 4).all()
    assert torch.equal(groups[False], components.clamp(1, 5))
    assert (groups[False] == 3).all()
