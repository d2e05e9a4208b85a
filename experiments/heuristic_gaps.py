"""Heuristic check: each commander minus the heuristic commander, per scripted attack.

Usage (see README "Self-play results: robustness after self-play"):

    python docs/experiments/heuristic_gaps.py --commander runs/sp/k5anchor/pool/commander/g006.pt \
        --commander runs/sp/k5anchor_s1/pool/commander/g006.pt \
        --set observation.n_components=5 --eval-seeds 12345 777 --out runs/gaps.json

For every scripted strategy, plays the standard heuristic commander (`paper_s1` with
`reward.exited=1.0`) and every commander (the same plus `--set` overrides, e.g. its
observation's component count) on the same episodes: `--episodes` per evaluation seed,
deterministic policies, so the returns pair episode by episode. Reports per commander
the mean gap with a paired bootstrap 95% interval, and over all commanders (e.g. the
training seeds of one recipe) the mean and IQM of their mean gaps with a hierarchical
bootstrap interval (commanders, then episodes). 10,000 resamples each.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from robustness import interval, returns

from swarm_marl.adversaries import available_strategies
from swarm_marl.sides.baselines import HeuristicCommander
from swarm_marl.train.policy import load_policy

BASE_SETS = ["reward.exited=1.0"]
MIXTURE_ONLY = "heuristic:mixture-only"
"""`--commander` value for the heuristic without its straggler chase (targets from the
attacker mixture only, even with five or fewer attackers left)."""


def commander_from(spec: str):
    """A saved policy or run folder, or `MIXTURE_ONLY`."""
    if spec == MIXTURE_ONLY:
        return HeuristicCommander(seed=0, chase_stragglers=False)
    return load_policy(spec)[0]


def iqm(values: np.ndarray) -> np.ndarray:
    """Interquartile mean over the last axis (the middle half of the sorted values)."""
    ordered = np.sort(values, axis=-1)
    n = ordered.shape[-1]
    return ordered[..., n // 4 : n - n // 4].mean(axis=-1)


def paired_returns(commander, adversary: str, sets: list[str], episodes: int, seeds) -> np.ndarray:
    """Per-episode returns over every evaluation seed, concatenated in seed order."""
    return np.concatenate(
        [returns(commander, adversary, "paper_s1", sets, episodes, seed)[0] for seed in seeds]
    )


def summarise(gaps: np.ndarray, draws: int = 10_000) -> dict:
    """Per-commander and pooled statistics of (commanders, episodes) gaps."""
    rng = np.random.default_rng(2)
    commanders, episodes = gaps.shape
    per_commander = []
    for row in gaps:
        means = row[rng.integers(0, episodes, (draws, episodes))].mean(axis=1)
        per_commander.append({"mean": float(row.mean()), "ci95": interval(means)})
    pick_commander = rng.integers(0, commanders, (draws, commanders))
    pick_episode = rng.integers(0, episodes, (draws, commanders, episodes))
    resampled = gaps[pick_commander[..., None], pick_episode].mean(axis=-1)  # (draws, C)
    return {
        "per_commander": per_commander,
        "mean": float(gaps.mean()),
        "mean_ci95": interval(resampled.mean(axis=1)),
        "iqm": float(iqm(gaps.mean(axis=1))),
        "iqm_ci95": interval(iqm(resampled)),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--commander", action="append", required=True, help=f"policy, run or {MIXTURE_ONLY}"
    )
    parser.add_argument("--set", dest="sets", action="append", default=[])
    parser.add_argument("--episodes", type=int, default=64, help="per evaluation seed")
    parser.add_argument("--eval-seeds", type=int, nargs="+", default=[12_345, 777])
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    agents = [commander_from(spec) for spec in args.commander]
    report = {"commanders": args.commander, "overrides": args.sets, "episodes": args.episodes}
    report["eval_seeds"], report["attacks"] = args.eval_seeds, {}
    play = {"episodes": args.episodes, "seeds": args.eval_seeds}
    for name in available_strategies():
        adversary = f"scripted:{name}"
        heuristic = paired_returns(HeuristicCommander(seed=0), adversary, BASE_SETS, **play)
        gaps = np.stack(
            [
                paired_returns(agent, adversary, BASE_SETS + args.sets, **play) - heuristic
                for agent in agents
            ]
        )
        row = {"heuristic": float(heuristic.mean()), **summarise(gaps)}
        report["attacks"][name] = row
        cells = " | ".join(
            f"{c['mean']:+.2f} [{c['ci95'][0]:+.2f}, {c['ci95'][1]:+.2f}]"
            for c in row["per_commander"]
        )
        print(
            f"{name:9s} heuristic {row['heuristic']:.1f} | {cells} || mean {row['mean']:+.2f} "
            f"[{row['mean_ci95'][0]:+.2f}, {row['mean_ci95'][1]:+.2f}]",
            flush=True,
        )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=2) + "\n")


if __name__ == "__main__":
    main()
