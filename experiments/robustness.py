"""Robustness check: how far can a fresh attacker push each commander down?

Usage:

    python experiments/robustness.py --commander curriculum=POLICY \
        --commander selfplay=POLICY --frames 24000 --seeds 0 1 2 \
        --set reward.exited=1.0 --out runs/robustness \
        [--results docs/results/robustness/robustness.csv]

For every commander (a policy file or run folder, or `scripted:heuristic`), trains one
fresh TD3 attacker best response per seed for `--frames` frames against it (`s1_only`,
`td3_small`, zero-sum; resumable: finished runs are kept), then plays 64 episodes
(seed 12345, deterministic policies) of each commander against each of its best
responses and against every scripted strategy, and the heuristic commander against
every scripted strategy and against each commander's fresh attackers (cross-play: are
the weaknesses they found the commander's own?).

In a zero-sum game a commander's exploitability is the game value minus its worst-case
return, so the commander that the same attacker budget holds higher is the less
exploitable one *for that budget*. The report gives each commander's return against its
best responses (mean over seeds, with a two-stage bootstrap 95% interval: seeds, then
episodes) and the difference between each later commander and the first, with its
interval; the same for the strongest of the fresh attackers (the lowest return over
seeds, the budget's worst case; interval: episodes resampled within each seed); and each
commander minus the heuristic against every scripted strategy (paired by episode).
Intervals: `swarm_marl.evaluation.intervals`, 10,000 resamples each.

Writes `OUT/robustness.json` (the whole report, printed too) and the result table
`--results` (CSV, one figure per row, with the hardware and the command).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from result_files import default_results, hardware, write_results

from swarm_marl.adversaries import available_strategies
from swarm_marl.engine import SwarmEngagement
from swarm_marl.evaluation import play_episodes
from swarm_marl.evaluation.intervals import (
    aggregate_mean,
    aggregate_min,
    mean_ci,
    stratified_bootstrap_ci,
)
from swarm_marl.sides import COMMANDERS, HeuristicCommander, parse_side_spec
from swarm_marl.train import load_policy, load_run_config, train

DRAWS = 10_000  # bootstrap resamples of every interval


def commander_of(text: str):
    """`(agent, driver spec)` of a `--commander` value: a policy file or run folder, or
    a reference commander `scripted:heuristic` / `scripted:random`."""
    kind, _, name = text.partition(":")
    if kind == "scripted":
        parse_side_spec(text, "commander")  # one line naming the allowed values
        return COMMANDERS[name](seed=0), text
    return load_policy(text)[0], f"policy:{text}"


def train_best_response(commander: str, seed: int, frames: int, sets: list[str], out: Path):
    """A fresh attacker against the driver spec `commander` (kept if already trained);
    its folder."""
    if (out / "policy.pt").is_file() and not (out / "checkpoint.pt").is_file():
        return out
    overrides = [
        "side=adversary",
        f"opponent={commander}",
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


def seeds_as_runs(scores: list[np.ndarray]) -> np.ndarray:
    """`(R, 1, E)`: each attacker seed a run of one task (seeds, then episodes resampled)."""
    return np.stack(scores)[:, None, :]


def seeds_as_tasks(scores: list[np.ndarray]) -> np.ndarray:
    """`(1, R, E)`: each attacker seed a task of its own (the seeds are kept, only their
    episodes are resampled), so `aggregate_min` is the strongest attacker's return."""
    return np.stack(scores)[None]


def mean_difference(later: np.ndarray, first: np.ndarray) -> np.ndarray:
    return aggregate_mean(later) - aggregate_mean(first)


def strongest_difference(later: np.ndarray, first: np.ndarray) -> np.ndarray:
    return aggregate_min(later) - aggregate_min(first)


def mean_over_seeds_ci(scores: list[np.ndarray], seed: int = 0) -> list[float]:
    """95% interval of the mean return over attacker seeds (seeds, then episodes)."""
    interval = stratified_bootstrap_ci(
        seeds_as_runs(scores), statistic=aggregate_mean, reps=DRAWS, seed=seed
    )
    return list(interval)


def strongest_ci(scores: list[np.ndarray], seed: int = 0) -> list[float]:
    """95% interval of the lowest seed mean (episodes resampled within each seed)."""
    interval = stratified_bootstrap_ci(
        seeds_as_tasks(scores), statistic=aggregate_min, reps=DRAWS, seed=seed
    )
    return list(interval)


def difference_cis(later: list[np.ndarray], first: list[np.ndarray], seed: int = 1):
    """Intervals of `later - first`: of the mean over seeds, and of the strongest attacker."""
    mean = stratified_bootstrap_ci(
        seeds_as_runs(later), seeds_as_runs(first), statistic=mean_difference, reps=DRAWS, seed=seed
    )
    strongest = stratified_bootstrap_ci(
        seeds_as_tasks(later),
        seeds_as_tasks(first),
        statistic=strongest_difference,
        reps=DRAWS,
        seed=seed,
    )
    return list(mean), list(strongest)


def result_rows(report: dict) -> list[dict]:
    """The report as table rows: one figure (and its interval) per row."""
    shared = {"scenario": report["scenario"], "episodes": report["episodes"]}
    shared.update(eval_seed=report["eval_seed"], frames=report["frames"])
    shared["overrides"] = " ".join(report["overrides"])

    def row(commander, opponent, statistic, value, ci95=("", "")):
        return {
            "commander": commander,
            "opponent": opponent,
            "statistic": statistic,
            "value": value,
            "value_ci95_low": ci95[0],
            "value_ci95_high": ci95[1],
            **shared,
        }

    rows = []
    for label, entry in report["commanders"].items():
        best = entry["vs_best_responses"]
        rows.append(
            row(label, "fresh attackers, mean over seeds", "return", best["mean"], best["ci95"])
        )
        strongest = entry["vs_strongest_best_response"]
        rows.append(
            row(
                label,
                f"strongest fresh attacker (seed {strongest['seed']})",
                "return",
                strongest["return"],
                strongest["ci95"],
            )
        )
        cross = entry.get("heuristic_vs_best_responses")
        if cross:
            opponent = "fresh attackers, mean over seeds"
            rows.append(row(label, opponent, "heuristic's return", cross["mean"], cross["ci95"]))
        for opponent, figures in entry["rows"].items():
            rows.append(row(label, opponent, "return", figures["return"]))
            if "heuristic_return" in figures:
                rows.append(row(label, opponent, "heuristic's return", figures["heuristic_return"]))
            if "minus_heuristic" in figures:
                gap = figures["minus_heuristic"]
                rows.append(
                    row(label, opponent, "return minus heuristic", gap["mean"], gap["ci95"])
                )
    for opponent, figures in report["heuristic"].items():
        rows.append(row("heuristic", opponent, "return", figures["return"]))
    for pair, difference in report["differences"].items():
        rows.append(
            row(
                pair,
                "fresh attackers, mean over seeds",
                "return difference",
                difference["mean"],
                difference["ci95"],
            )
        )
        rows.append(
            row(
                pair,
                "strongest fresh attacker",
                "return difference",
                difference["strongest"],
                difference["strongest_ci95"],
            )
        )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--commander", action="append", required=True, help="LABEL=POLICY")
    parser.add_argument("--frames", type=int, default=24_000)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--episodes", type=int, default=64)
    parser.add_argument("--eval-seed", type=int, default=12_345)
    parser.add_argument("--scenario", default="paper_s1")
    parser.add_argument("--set", dest="sets", action="append", default=[])
    parser.add_argument("--out", type=Path, required=True, help="best-response runs, JSON")
    parser.add_argument(
        "--results",
        type=Path,
        default=default_results("robustness"),
        help="result table (CSV; default: %(default)s)",
    )
    args = parser.parse_args()
    commanders = dict(item.split("=", 1) for item in args.commander)
    play = {"scenario": args.scenario, "sets": args.sets, "episodes": args.episodes}
    play["seed"] = args.eval_seed

    report: dict = {"frames": args.frames, "seeds": args.seeds, "overrides": args.sets}
    report["episodes"], report["commanders"] = args.episodes, {}
    report["scenario"], report["eval_seed"] = args.scenario, args.eval_seed
    report["hardware"] = hardware()
    held: dict[str, list[np.ndarray]] = {}
    scripted: dict[tuple[str, str], np.ndarray] = {}  # per-episode returns
    for label, path in commanders.items():
        agent, opponent = commander_of(path)
        rows = {}
        for name in available_strategies():
            scripted[label, name], rows[f"scripted:{name}"] = returns(
                agent, f"scripted:{name}", **play
            )
        held[label], heuristic_held = [], []
        for seed in args.seeds:
            folder = train_best_response(
                opponent, seed, args.frames, args.sets, args.out / label / f"br{seed}"
            )
            scores, summary = returns(agent, f"policy:{folder}", **play)
            held[label].append(scores)
            rows[f"best_response:{seed}"] = summary
            if opponent != "scripted:heuristic":  # cross-play: the heuristic meets them too
                other, cross = returns(HeuristicCommander(seed=0), f"policy:{folder}", **play)
                heuristic_held.append(other)
                summary["heuristic_return"] = cross["return"]
        seed_means = [float(s.mean()) for s in held[label]]
        worst = int(np.argmin(seed_means))
        report["commanders"][label] = {
            "policy": path,
            "rows": rows,
            "vs_best_responses": {
                "mean": float(np.mean(seed_means)),
                "ci95": mean_over_seeds_ci(held[label]),
            },
            # the strongest fresh attacker: its return is the budget's worst case
            "vs_strongest_best_response": {
                "seed": args.seeds[worst],
                "return": seed_means[worst],
                "ci95": strongest_ci(held[label]),
            },
            # the same attackers against the heuristic: are the weaknesses the commander's?
            "heuristic_vs_best_responses": {
                "mean": float(np.mean([h.mean() for h in heuristic_held])),
                "ci95": mean_over_seeds_ci(heuristic_held),
            }
            if heuristic_held
            else None,
            "worst_scripted": min(
                (v["return"], k) for k, v in rows.items() if k.startswith("scripted")
            ),
        }
    heuristic = {}
    for name in available_strategies():
        scores, heuristic[f"scripted:{name}"] = returns(
            HeuristicCommander(seed=0), f"scripted:{name}", **play
        )
        for label in commanders:  # paired by episode: the same seeds and attackers
            mean, low, high = mean_ci(scripted[label, name] - scores, reps=DRAWS, seed=2)
            report["commanders"][label]["rows"][f"scripted:{name}"]["minus_heuristic"] = {
                "mean": mean,
                "ci95": [low, high],
            }
    report["heuristic"] = heuristic
    labels = list(commanders)
    report["differences"] = {}
    for later in labels[1:]:  # each later commander against the first
        mean_ci95, strongest_ci95 = difference_cis(held[later], held[labels[0]])
        first, own = report["commanders"][labels[0]], report["commanders"][later]
        report["differences"][f"{later} - {labels[0]}"] = {
            "of": "return against own best responses",
            "mean": own["vs_best_responses"]["mean"] - first["vs_best_responses"]["mean"],
            "ci95": mean_ci95,
            "strongest": own["vs_strongest_best_response"]["return"]
            - first["vs_strongest_best_response"]["return"],
            "strongest_ci95": strongest_ci95,
        }
    args.out.mkdir(parents=True, exist_ok=True)
    text = json.dumps(report, indent=2)
    (args.out / "robustness.json").write_text(text + "\n")
    print(text)
    write_results(args.results, result_rows(report))


if __name__ == "__main__":
    main()
