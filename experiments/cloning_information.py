"""Cloning check: can a network read the heuristic's action from the commander's inputs?

Usage:

    python experiments/cloning_information.py [--fit-seeds 0 1 2] [--rounds 3] \
        [--results docs/results/heuristic_gaps/cloning.csv]

Question: the heuristic commander reads each group's heading, speed and turn rate from
the engine (`ObservedHeuristicCommander` loses 3-10 return without them). Does a network
cloning the heuristic get closer to it when its input holds the motion of the groups
the last decode formed, next to the observation?

For each input set (`observation`: the commander's observation vector; `observation +
groups`: the same and, per group slot of the last decode, the alive fraction, mean
position, mean heading vector, mean speed and turn rate of its units), and each fit
seed: collects the heuristic's actions on `paper_s1` (`reward.exited=1.0`) against the
six scripted attacks, fits an MLP (2 × 256, tanh output) by mean squared error, then
`--rounds` DAgger rounds (the clone plays, the heuristic labels the states it visits,
the clone refits on everything). Reports the held-out error (states of the heuristic's
own episodes, other seeds) and the clone's return minus the heuristic's on 128 paired
episodes per attack (evaluation seeds 12345 and 777), with paired bootstrap intervals.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from heuristic_gaps import paired_returns
from result_files import default_results, write_results

from swarm_marl.adversaries import available_strategies
from swarm_marl.core.observation_layout import observation_size
from swarm_marl.engine import SwarmEngagement
from swarm_marl.engine.observation import group_block
from swarm_marl.evaluation.intervals import mean_ci
from swarm_marl.sides import HeuristicCommander

SETS = ["reward.exited=1.0"]
INPUTS = ("observation", "observation + groups")
GROUP_FIELDS = 7  # alive fraction, x, y, cos, sin, v / v_max, ω / ω_max


def group_motion(engine: SwarmEngagement) -> torch.Tensor:
    """(B, 7G) per slot of the commander's last decode: what its alive units do now
    (`observation.groups`' block, computed here so one engine serves both input sets)."""
    side, decoded = engine.sides["commander"], engine.last_decoded.get("commander")
    if decoded is None:
        return torch.zeros(engine.num_envs, GROUP_FIELDS * engine.config.action.max_groups)
    return group_block(engine.config, side.state, side.alive, decoded.slots)


def features(engine: SwarmEngagement, inputs: str) -> torch.Tensor:
    observation = engine.last_observations["commander"]
    if inputs == "observation":
        return observation
    return torch.cat([observation, group_motion(engine)], dim=1)


class Clone(torch.nn.Module):
    """MLP from standardised features to a (B, 21) action in [-1, 1]."""

    def __init__(self, mean: torch.Tensor, std: torch.Tensor, size: int) -> None:
        super().__init__()
        self.register_buffer("mean", mean)
        self.register_buffer("std", std)
        self.net = torch.nn.Sequential(
            torch.nn.Linear(mean.numel(), 256),
            torch.nn.ReLU(),
            torch.nn.Linear(256, 256),
            torch.nn.ReLU(),
            torch.nn.Linear(256, size),
            torch.nn.Tanh(),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net((x - self.mean) / self.std)


class ClonedCommander:
    def __init__(self, clone: Clone, inputs: str) -> None:
        self.clone, self.inputs = clone, inputs

    def __call__(self, engine) -> torch.Tensor:
        with torch.no_grad():
            return self.clone(features(engine, self.inputs))


def collect(actor, seed: int, num_envs: int):
    """(every feature, heuristic actions) of every running step, `actor` (None: the
    heuristic) playing each attack; `select` picks an input set's columns."""
    label = HeuristicCommander(seed=0)
    xs, ys = [], []
    for index, name in enumerate(available_strategies()):
        engine = SwarmEngagement(
            "paper_s1",
            num_envs=num_envs,
            seed=seed * 100 + index,
            adversary=f"scripted:{name}",
            overrides=SETS,
        )
        engine.observe()
        running = torch.ones(num_envs, dtype=torch.bool)
        while running.any():
            target = label(engine)
            xs.append(features(engine, INPUTS[-1])[running])
            ys.append(target[running])
            action = target if actor is None else actor(engine)
            out = engine.step(action)
            running &= ~(out.terminated | out.truncated)
    return torch.cat(xs), torch.cat(ys)


def select(x: torch.Tensor, inputs: str, observation_size: int) -> torch.Tensor:
    return x[:, :observation_size] if inputs == "observation" else x


def fit(x: torch.Tensor, y: torch.Tensor, seed: int, steps: int) -> Clone:
    torch.manual_seed(seed)
    clone = Clone(x.mean(0), x.std(0).clamp_min(1e-3), y.shape[1])
    optimiser = torch.optim.Adam(clone.parameters(), lr=1e-3)
    generator = torch.Generator().manual_seed(seed)
    for _ in range(steps):
        batch = torch.randint(len(x), (256,), generator=generator)
        loss = torch.nn.functional.mse_loss(clone(x[batch]), y[batch])
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
    return clone


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fit-seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--rounds", type=int, default=3, help="DAgger rounds after the first fit")
    parser.add_argument("--steps", type=int, default=4000, help="Adam steps per fit")
    parser.add_argument("--envs", type=int, default=32, help="episodes per attack and round")
    parser.add_argument("--episodes", type=int, default=64, help="per evaluation seed")
    parser.add_argument("--eval-seeds", type=int, nargs="+", default=[12_345, 777])
    parser.add_argument(
        "--results", type=Path, default=default_results("heuristic_gaps", "cloning")
    )
    args = parser.parse_args()
    attacks = available_strategies()
    play = {"episodes": args.episodes, "seeds": args.eval_seeds}
    heuristic = {
        name: paired_returns(HeuristicCommander(seed=0), f"scripted:{name}", SETS, **play)
        for name in attacks
    }
    rows = []
    size = observation_size(SwarmEngagement("paper_s1", num_envs=1, overrides=SETS).config)
    held_x, held_y = collect(None, seed=900, num_envs=16)
    for seed in args.fit_seeds:  # seed by seed, both inputs: comparable figures early
        first = collect(None, seed=1 + seed, num_envs=args.envs)
        for inputs in INPUTS:
            x, y = first
            clone = fit(select(x, inputs, size), y, seed, args.steps)
            for round_ in range(args.rounds):
                actor = ClonedCommander(clone, inputs)
                more = collect(actor, 50 + 10 * seed + round_, args.envs)
                x, y = torch.cat([x, more[0]]), torch.cat([y, more[1]])
                clone = fit(select(x, inputs, size), y, seed, args.steps)
            with torch.no_grad():
                error = float(
                    torch.nn.functional.mse_loss(clone(select(held_x, inputs, size)), held_y)
                )
            base = {"inputs": inputs, "fit_seed": seed, "rows": len(x), "held_out_mse": error}
            print(
                f"{inputs:22s} seed {seed}: {len(x):,} rows, held-out MSE {error:.4f}", flush=True
            )
            for name in attacks:
                commander = ClonedCommander(clone, inputs)
                gap = paired_returns(commander, f"scripted:{name}", SETS, **play) - heuristic[name]
                mean, low, high = mean_ci(gap.astype(np.float64), reps=10_000, seed=2)
                rows.append(
                    {
                        **base,
                        "attack": name,
                        "gap": mean,
                        "gap_ci95_low": low,
                        "gap_ci95_high": high,
                        "episodes": len(gap),
                    }
                )
                print(f"    {name:9s} {mean:+.2f} [{low:+.2f}, {high:+.2f}]", flush=True)
    write_results(args.results, rows)


if __name__ == "__main__":
    main()
