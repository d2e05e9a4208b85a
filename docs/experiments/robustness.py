"""Robustness check: how far can a fresh attacker push each commander down?

Usage (see README "Self-play results"):

    python docs/experiments/robustness.py --commander curriculum=POLICY \
        --commander selfplay=POLICY --frames 24000 --seeds 0 1 2 \
        --set reward.exited=1.0 --out runs/robustness

For every commander (a policy file or run folder), trains one fresh TD3 attacker best
response per seed for `--frames` frames against it (`s1_only`, `td3_small`, zero-sum;
resumable: finished runs are kept), then plays 64 episodes (seed 12345, deterministic
policies) of each commander against each of its best responses and against every
scripted strategy, and the heuristic commander against every scripted strategy.

In a zero-sum game a commander's exploitability is the game value minus its worst-case
return, so the commander that the same attacker budget holds higher is the less
exploitable one *for that budget*. The report gives each commander's return against its
best responses (mean over seeds, with a hierarchical bootstrap 95% interval: seeds, then
episodes) and the difference between each later commander and the first, with its
interval.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from swarm_marl.adversaries import available_strategies
from swarm_marl.baselines import HeuristicCommander
from swarm_marl.engine import SwarmEngagement
from swarm_marl.evaluation import play_episodes
from swarm_marl.train import load_run_config, train
from swarm_marl.train.policy import load_policy


def train_best_response(commander: str, seed: int, frames: int, sets: list[str], out: Path):
    """A fresh attacker against `commander` (kept if already trained); its folder."""
    if (out / "policy.pt").is_file() and not (out / "checkpoint.pt").is_file():
        return out
    overrides = [
        "side=adversary",
        f"opponent=policy:{commander}",
        f"total_frames={frames}",
        f"eval_every_frames={max(frames // 3, 1)}",
        "eval_episodes=16",
        f"seed={seed}",
    ]
    if sets:
        stage_sets = ", ".join(json.dumps(s) for s in sets)
        overrides.append(f"curriculum.stages.0.overrides={{paper_s1: [{stage_sets}]}}")
    config = load_run_config("s1_only", "td3_small", overrides)
    resume = (out / "checkpoint.pt").is_file()
    if resume:
        payload = torch.load(out / "checkpoint.pt", weights_only=True)
        if payload["frames"] >= frames:
            return out
    result = train(config, out, resume=resume)
    if result.exit_code:
        raise SystemExit(result.exit_code)
    return out


def returns(commander, adversary: str, scenario: str, sets: list[str], episodes: int, seed: int):
    engine = SwarmEngagement(
        scenario, num_envs=episodes, seed=seed, adversary=adversary, overrides=sets
    )
    with torch.no_grad():
        figures = play_episodes(engine, commander)
    summary = figures.summary()
    return figures.returns.double().numpy(), {
        "return": float(figures.returns.mean()),
        "elimination_rate": summary["elimination_rate"],
        "leak_rate": summary["leak_rate"],
        "lost": summary["lost"],
    }


def hierarchical_bootstrap(scores: list[np.ndarray], draws: int, rng) -> np.ndarray:
    """Means of `draws` resamples: seeds with replacement, then episodes within each."""
    runs = np.stack(scores)  # (R, E)
    r, e = runs.shape
    pick_run = rng.integers(0, r, size=(draws, r))
    pick_episode = rng.integers(0, e, size=(draws, r, e))
    return runs[pick_run[..., None], pick_episode].mean(axis=(1, 2))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--commander", action="append", required=True, help="LABEL=POLICY")
    parser.add_argument("--frames", type=int, default=24_000)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--episodes", type=int, default=64)
    parser.add_argument("--eval-seed", type=int, default=12_345)
    parser.add_argument("--scenario", default="paper_s1")
    parser.add_argument("--set", dest="sets", action="append", default=[])
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    commanders = dict(item.split("=", 1) for item in args.commander)
    play = {"scenario": args.scenario, "sets": args.sets, "episodes": args.episodes}
    play["seed"] = args.eval_seed

    report: dict = {"frames": args.frames, "seeds": args.seeds, "overrides": args.sets}
    report["episodes"], report["commanders"] = args.episodes, {}
    held: dict[str, list[np.ndarray]] = {}
    for label, path in commanders.items():
        agent, _ = load_policy(path)
        rows = {}
        for name in available_strategies():
            rows[f"scripted:{name}"] = returns(agent, f"scripted:{name}", **play)[1]
        held[label] = []
        for seed in args.seeds:
            folder = train_best_response(
                path, seed, args.frames, args.sets, args.out / label / f"br{seed}"
            )
            scores, summary = returns(agent, f"policy:{folder}", **play)
            held[label].append(scores)
            rows[f"best_response:{seed}"] = summary
        rng = np.random.default_rng(0)
        means = hierarchical_bootstrap(held[label], 10_000, rng)
        report["commanders"][label] = {
            "policy": path,
            "rows": rows,
            "vs_best_responses": {
                "mean": float(np.mean([s.mean() for s in held[label]])),
                "ci95": [float(np.quantile(means, 0.025)), float(np.quantile(means, 0.975))],
            },
            "worst_scripted": min(
                (v["return"], k) for k, v in rows.items() if k.startswith("scripted")
            ),
        }
    heuristic = {
        f"scripted:{name}": returns(HeuristicCommander(seed=0), f"scripted:{name}", **play)[1]
        for name in available_strategies()
    }
    report["heuristic"] = heuristic
    labels = list(commanders)
    report["differences"] = {}
    for later in labels[1:]:  # each later commander against the first
        rng = np.random.default_rng(1)
        a = hierarchical_bootstrap(held[later], 10_000, rng)
        b = hierarchical_bootstrap(held[labels[0]], 10_000, rng)
        diff = a - b
        report["differences"][f"{later} - {labels[0]}"] = {
            "of": "return against own best responses",
            "mean": float(np.mean([s.mean() for s in held[later]]))
            - float(np.mean([s.mean() for s in held[labels[0]]])),
            "ci95": [float(np.quantile(diff, 0.025)), float(np.quantile(diff, 0.975))],
        }
    args.out.mkdir(parents=True, exist_ok=True)
    text = json.dumps(report, indent=2)
    (args.out / "robustness.json").write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
