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
interval; the same for the strongest of the fresh attackers (the lowest return over
seeds, the budget's worst case; interval: episodes resampled within each seed); and each
commander minus the heuristic against every scripted strategy (paired by episode).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from swarm_marl.adversaries import available_strategies
from swarm_marl.engine import SwarmEngagement
from swarm_marl.evaluation import play_episodes
from swarm_marl.sides.baselines import HeuristicCommander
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


def worst_case_bootstrap(scores: list[np.ndarray], draws: int, rng) -> np.ndarray:
    """The lowest seed mean of `draws` resamples of episodes within each (fixed) seed."""
    runs = np.stack(scores)  # (R, E)
    r, e = runs.shape
    pick_episode = rng.integers(0, e, size=(draws, r, e))
    return runs[np.arange(r)[None, :, None], pick_episode].mean(axis=2).min(axis=1)


def interval(values: np.ndarray) -> list[float]:
    return [float(np.quantile(values, 0.025)), float(np.quantile(values, 0.975))]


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
    scripted: dict[tuple[str, str], np.ndarray] = {}  # per-episode returns
    for label, path in commanders.items():
        agent, _ = load_policy(path)
        rows = {}
        for name in available_strategies():
            scripted[label, name], rows[f"scripted:{name}"] = returns(
                agent, f"scripted:{name}", **play
            )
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
        seed_means = [float(s.mean()) for s in held[label]]
        worst = int(np.argmin(seed_means))
        report["commanders"][label] = {
            "policy": path,
            "rows": rows,
            "vs_best_responses": {"mean": float(np.mean(seed_means)), "ci95": interval(means)},
            # the strongest fresh attacker: its return is the budget's worst case
            "vs_strongest_best_response": {
                "seed": args.seeds[worst],
                "return": seed_means[worst],
                "ci95": interval(worst_case_bootstrap(held[label], 10_000, rng)),
            },
            "worst_scripted": min(
                (v["return"], k) for k, v in rows.items() if k.startswith("scripted")
            ),
        }
    heuristic = {}
    for name in available_strategies():
        scores, heuristic[f"scripted:{name}"] = returns(
            HeuristicCommander(seed=0), f"scripted:{name}", **play
        )
        rng = np.random.default_rng(2)
        pick = rng.integers(0, len(scores), size=(10_000, len(scores)))
        for label in commanders:  # paired by episode: the same seeds and attackers
            gap = scripted[label, name] - scores
            report["commanders"][label]["rows"][f"scripted:{name}"]["minus_heuristic"] = {
                "mean": float(gap.mean()),
                "ci95": interval(gap[pick].mean(axis=1)),
            }
    report["heuristic"] = heuristic
    labels = list(commanders)
    report["differences"] = {}
    for later in labels[1:]:  # each later commander against the first
        rng = np.random.default_rng(1)
        a = hierarchical_bootstrap(held[later], 10_000, rng)
        b = hierarchical_bootstrap(held[labels[0]], 10_000, rng)
        diff = a - b
        worst = worst_case_bootstrap(held[later], 10_000, rng) - worst_case_bootstrap(
            held[labels[0]], 10_000, rng
        )
        first, own = report["commanders"][labels[0]], report["commanders"][later]
        report["differences"][f"{later} - {labels[0]}"] = {
            "of": "return against own best responses",
            "mean": own["vs_best_responses"]["mean"] - first["vs_best_responses"]["mean"],
            "ci95": interval(diff),
            "strongest": own["vs_strongest_best_response"]["return"]
            - first["vs_strongest_best_response"]["return"],
            "strongest_ci95": interval(worst),
        }
    args.out.mkdir(parents=True, exist_ok=True)
    text = json.dumps(report, indent=2)
    (args.out / "robustness.json").write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
