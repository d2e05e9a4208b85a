"""Difficulty table of the scenario suite: random, heuristic and trained commanders.

Usage:

    python experiments/scenario_table.py [--scenarios NAME ...] [--episodes 32]
        [--run RUN_DIR [--run-label td3]] [--json out.json] [--markdown]
        [--results docs/results/scenario_suite/scenario_table.csv]

Every commander plays the same episodes of every scenario (`SwarmEngagement(name,
num_envs=episodes, seed=seed)`, the scenario's scripted attackers, seed 12345 by default),
exactly as `swarm-marl eval RUN --scenario NAME --episodes N --baselines` does, so each row
can be checked against that command. Per commander: elimination and leak rates (per
attacker) and the commander's return, each the mean over episodes with a percentile
bootstrap 95% interval over episodes (2,000 resamples, seed 0,
`swarm_marl.evaluation.intervals.mean_ci`). The intervals are over episodes of one
commander only: a trained row is one training seed. The result table (`--results`, CSV)
holds every row with the hardware and the command.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from result_files import default_results, write_results

from swarm_marl.engine import SwarmEngagement
from swarm_marl.evaluation import play_episodes
from swarm_marl.evaluation.intervals import mean_ci
from swarm_marl.sides import COMMANDERS

SUITE = (
    "paper_s1",
    "flank",
    "imperfect_kill",
    "expended",
    "shoot_back",
    "outnumbered",
    "forward_asset",
    "fast_evasive",
    "two_fronts",
    "three_fronts",
    "gauntlet",
)
"""`paper_s1` as the reference row, then the suite's harder scenarios, easiest family first."""

BOOTSTRAP_DRAWS = 2_000
METRICS = ("elimination", "leaks", "return")


def play(scenario: str, commander, episodes: int, seed: int) -> dict[str, np.ndarray]:
    """Per-episode elimination rate, leak rate and return of one commander."""
    engine = SwarmEngagement(scenario, num_envs=episodes, seed=seed)
    with torch.no_grad():
        figures = play_episodes(engine, commander)
    attackers = figures.num_attackers
    return {
        "elimination": (figures.eliminated / attackers).double().numpy(),
        "leaks": (figures.leaked / attackers).double().numpy(),
        "return": figures.returns.double().numpy(),
    }


def reproduce_command(scenario: str, label: str, run: str | None, episodes: int, seed: int):
    """The shell command that gives this row's figures."""
    common = f"--scenario {scenario} --episodes {episodes} --seed {seed}"
    if label in COMMANDERS:
        return (
            f"python experiments/scenario_table.py --scenarios {scenario} "
            f"--episodes {episodes} --seed {seed}"
        )
    return f"swarm-marl eval {run} {common} --baselines --json"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenarios", nargs="+", default=list(SUITE))
    parser.add_argument("--episodes", type=int, default=32)
    parser.add_argument("--seed", type=int, default=12_345)
    parser.add_argument("--run", help="a training run folder or policy file to add as a row")
    parser.add_argument("--run-label", default="td3")
    parser.add_argument("--json", type=Path, help="also write every figure to this file")
    parser.add_argument("--markdown", action="store_true", help="print a markdown table")
    parser.add_argument("--threads", type=int, help="torch CPU threads (default: torch's)")
    parser.add_argument(
        "--results",
        type=Path,
        default=default_results("scenario_suite", "scenario_table"),
        help="result table (CSV; default: %(default)s)",
    )
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)

    # Factories: every row gets a fresh commander, so a row does not depend on the rows
    # before it (the random commander's generator would otherwise carry over).
    commanders = {
        name: (lambda make=make: make(seed=args.seed)) for name, make in COMMANDERS.items()
    }
    if args.run:
        from swarm_marl.train import load_policy

        commanders[args.run_label] = lambda: load_policy(args.run)[0]

    rows = []
    for scenario in args.scenarios:
        for label, make_commander in commanders.items():
            start = time.perf_counter()
            episodes = play(scenario, make_commander(), args.episodes, args.seed)
            row = {"scenario": scenario, "commander": label, "episodes": args.episodes}
            for metric in METRICS:
                mean, low, high = mean_ci(episodes[metric], reps=BOOTSTRAP_DRAWS, seed=0)
                row[metric] = {"mean": mean, "ci95": [low, high]}
            row["seconds"] = time.perf_counter() - start
            row["command"] = reproduce_command(scenario, label, args.run, args.episodes, args.seed)
            rows.append(row)
            if not args.markdown:
                figures = "  ".join(
                    f"{m} {row[m]['mean']:.3f} [{row[m]['ci95'][0]:.3f}, {row[m]['ci95'][1]:.3f}]"
                    for m in METRICS
                )
                print(f"{scenario:15s} {label:10s} {figures}  ({row['seconds']:.1f} s)", flush=True)

    if args.markdown:
        print("| scenario | commander | eliminated | leaked | return |")
        print("|---|---|---|---|---|")
        for row in rows:
            cells = []
            for metric in METRICS:
                mean, (low, high) = row[metric]["mean"], row[metric]["ci95"]
                if metric == "return":
                    cells.append(f"{mean:.1f} [{low:.1f}, {high:.1f}]")
                else:
                    cells.append(f"{100 * mean:.0f}% [{100 * low:.0f}, {100 * high:.0f}]")
            print(f"| `{row['scenario']}` | {row['commander']} | " + " | ".join(cells) + " |")
    if args.json:
        payload = {"seed": args.seed, "episodes": args.episodes, "run": args.run, "rows": rows}
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(payload, indent=2) + "\n")
    table = [{**row, "row_command": row["command"], "seed": args.seed} for row in rows]
    for row in table:
        del row["command"]  # the file's `command` column is this script's invocation
    write_results(args.results, table)


if __name__ == "__main__":
    main()
