"""Heuristic check: each commander minus the heuristic commander, per scripted attack.

Usage:

    python experiments/heuristic_gaps.py --commander runs/sp/k5anchor/pool/commander/g006.pt \
        --commander runs/sp/k5anchor_s1/pool/commander/g006.pt \
        --set observation.n_components=5 --eval-seeds 12345 777 \
        [--out docs/results/heuristic_gaps/heuristic_gaps.json] \
        [--results docs/results/heuristic_gaps/heuristic_gaps.csv]

For every scripted strategy, plays the standard heuristic commander (`paper_s1` with
`reward.exited=1.0`) and every commander (the same plus `--set` overrides, e.g. its
observation's component count) on the same episodes: `--episodes` per evaluation seed,
deterministic policies, so the returns pair episode by episode. Reports per commander
the mean gap with a paired bootstrap 95% interval, and over all commanders (e.g. the
training seeds of one recipe) the mean and IQM of their mean gaps with a two-stage
bootstrap interval (commanders, then episodes). 10,000 resamples each
(`swarm_marl.evaluation.intervals`).

Writes the report (`--out`, JSON) and the result table (`--results`, CSV: one row per
attack and commander, with the hardware and the command).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from result_files import default_results, hardware, write_results
from robustness import returns

from swarm_marl.adversaries import available_strategies
from swarm_marl.evaluation.intervals import (
    aggregate_iqm,
    aggregate_mean,
    iqm,
    mean_ci,
    stratified_bootstrap_ci,
)
from swarm_marl.sides import HeuristicCommander
from swarm_marl.sides.observed_heuristic import ObservedHeuristicCommander
from swarm_marl.train import load_policy

BASE_SETS = ["reward.exited=1.0"]
MIXTURE_ONLY = "heuristic:mixture-only"
"""`--commander` value for the heuristic without its straggler chase (targets from the
attacker mixture only, even with five or fewer attackers left)."""
OBSERVED = "heuristic:observed"
"""`--commander` value for the heuristic held to the commander's observation
(`ObservedHeuristicCommander`); `heuristic:observed:exact=heading+speed` reads the named
`EXACT_FIELDS` from the engine instead."""
DRAWS = 10_000


def commander_from(spec: str):
    """A saved policy or run folder, `MIXTURE_ONLY`, or `OBSERVED` (with `:exact=...`)."""
    if spec == MIXTURE_ONLY:
        return HeuristicCommander(seed=0, chase_stragglers=False)
    if spec == OBSERVED or spec.startswith(OBSERVED + ":"):
        rest = spec.removeprefix(OBSERVED).removeprefix(":")
        if rest and not rest.startswith("exact="):
            raise SystemExit(f"--commander {spec}: expected {OBSERVED}[:exact=field+field]")
        exact = [f for f in rest.removeprefix("exact=").split("+") if f]
        try:
            return ObservedHeuristicCommander(exact=exact)
        except ValueError as error:
            raise SystemExit(f"--commander {spec}: {error}") from None
    return load_policy(spec)[0]


def paired_returns(commander, adversary: str, sets: list[str], episodes: int, seeds) -> np.ndarray:
    """Per-episode returns over every evaluation seed, concatenated in seed order."""
    return np.concatenate(
        [returns(commander, adversary, "paper_s1", sets, episodes, seed)[0] for seed in seeds]
    )


def summarise(gaps: np.ndarray, draws: int = DRAWS) -> dict:
    """Per-commander and pooled statistics of (commanders, episodes) gaps."""
    per_commander = []
    for row in gaps:
        mean, low, high = mean_ci(row, reps=draws, seed=2)
        per_commander.append({"mean": mean, "ci95": [low, high]})
    runs = gaps[:, None, :]  # (commanders as runs, one task, episodes)
    pooled = {"reps": draws, "seed": 2}
    return {
        "per_commander": per_commander,
        "mean": float(gaps.mean()),
        "mean_ci95": list(stratified_bootstrap_ci(runs, statistic=aggregate_mean, **pooled)),
        "iqm": iqm(gaps.mean(axis=1)),
        "iqm_ci95": list(stratified_bootstrap_ci(runs, statistic=aggregate_iqm, **pooled)),
    }


def result_rows(report: dict) -> list[dict]:
    """One row per attack and commander, then the pooled mean and IQM over commanders."""
    shared = {"episodes": report["episodes"] * len(report["eval_seeds"])}
    shared["eval_seeds"] = " ".join(str(seed) for seed in report["eval_seeds"])
    shared["overrides"] = " ".join(report["overrides"])
    rows = []
    for attack, row in report["attacks"].items():
        cells = [
            (commander, "mean gap", figures["mean"], figures["ci95"])
            for commander, figures in zip(report["commanders"], row["per_commander"], strict=True)
        ]
        if len(report["commanders"]) > 1 and report.get("pooled", True):
            cells.append(("all commanders", "mean of the mean gaps", row["mean"], row["mean_ci95"]))
            cells.append(("all commanders", "IQM of the mean gaps", row["iqm"], row["iqm_ci95"]))
        for commander, statistic, value, (low, high) in cells:
            rows.append(
                {
                    "attack": attack,
                    "commander": commander,
                    "statistic": statistic,
                    "gap": value,
                    "gap_ci95_low": low,
                    "gap_ci95_high": high,
                    "heuristic_return": row["heuristic"],
                    **shared,
                }
            )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--commander",
        action="append",
        required=True,
        help=f"policy, run, {MIXTURE_ONLY} or {OBSERVED}[:exact=...]",
    )
    parser.add_argument(
        "--variants",
        action="store_true",
        help="the commanders are different commanders, not training seeds of one recipe: "
        "no pooled rows",
    )
    parser.add_argument("--set", dest="sets", action="append", default=[])
    parser.add_argument("--episodes", type=int, default=64, help="per evaluation seed")
    parser.add_argument("--eval-seeds", type=int, nargs="+", default=[12_345, 777])
    parser.add_argument(
        "--out",
        type=Path,
        default=default_results("heuristic_gaps").with_suffix(".json"),
        help="report (JSON; default: %(default)s)",
    )
    parser.add_argument(
        "--results",
        type=Path,
        default=default_results("heuristic_gaps"),
        help="result table (CSV; default: %(default)s)",
    )
    args = parser.parse_args()
    agents = [commander_from(spec) for spec in args.commander]
    report = {"commanders": args.commander, "overrides": args.sets, "episodes": args.episodes}
    report["eval_seeds"], report["attacks"] = args.eval_seeds, {}
    report["pooled"] = not args.variants
    report["hardware"] = hardware()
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
        pooled = (
            f" || mean {row['mean']:+.2f} [{row['mean_ci95'][0]:+.2f}, {row['mean_ci95'][1]:+.2f}]"
        )
        cells = " | ".join(
            f"{c['mean']:+.2f} [{c['ci95'][0]:+.2f}, {c['ci95'][1]:+.2f}]"
            for c in row["per_commander"]
        )
        print(
            f"{name:9s} heuristic {row['heuristic']:.1f} | {cells}{pooled * report['pooled']}",
            flush=True,
        )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=2) + "\n")
    write_results(args.results, result_rows(report))


if __name__ == "__main__":
    main()
