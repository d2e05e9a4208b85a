"""Where one TD3 update's time goes, and what Adam's implementations change.

Question: of one `td3_prior` update (the main job's learner: twin LayerNorm critics,
batch 256, TD3+BC on half prior rows), how much is matrix products, LayerNorm, Adam,
replay sampling and TensorDict/TorchRL glue; is `foreach` or `fused` Adam faster
than the default on this CPU; and how much cheaper is an update with narrower networks,
how much more do larger batches push through per second?

    python experiments/learner_profile.py [--agent td3_prior] [--batches 4]
        [--tables profile adam shapes]

Writes `docs/results/learner/profile.csv` (self CPU time per category, share of the
total, from `torch.profiler` over `--batches` update batches),
`docs/results/learner/adam.csv` (updates/s per Adam implementation, interleaved
repeats in one process) and `docs/results/learner/shapes.csv` (ms per update and
samples/s per network width and batch size, interleaved repeats). Run it with nothing
else on the machine.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections import defaultdict

import torch
from result_files import default_results, write_results
from torch.profiler import ProfilerActivity, profile

from swarm_marl.bench.train import CURRICULUM
from swarm_marl.train import builders
from swarm_marl.train.config import load_run_config
from swarm_marl.train.learner import Learner
from swarm_marl.train.prior import collect_prior
from swarm_marl.train.stopping import StopRequest

CATEGORIES = (  # (category, substrings of aten op names), first match wins
    ("matrix products", ("addmm", "aten::mm", "aten::bmm", "matmul", "linear")),
    ("LayerNorm", ("layer_norm",)),
    ("Adam", ("_foreach", "adam", "lerp", "addcdiv", "addcmul", "sqrt")),
    ("sampling and indexing", ("index", "randint", "gather", "cat", "stack")),
    ("elementwise", ("relu", "threshold", "tanh", "mul", "add", "sub", "div", "clamp")),
    ("reductions", ("sum", "mean", "norm", "max", "min")),
    ("copies and allocation", ("copy", "empty", "zeros", "ones", "fill", "clone", "to")),
)


def category(name: str) -> str:
    lowered = name.lower()
    for label, needles in CATEGORIES:
        if any(needle in lowered for needle in needles):
            return label
    return "other"


SHAPES = {  # name -> overrides of the agent
    "as configured": [],
    "features 128, hidden [128, 64]": [
        "agent.network.features=128",
        "agent.network.hidden=[128,64]",
    ],
    "features 64, hidden [64, 64]": ["agent.network.features=64", "agent.network.hidden=[64,64]"],
    "batch 512": ["agent.replay.batch_size=512"],
    "batch 1024": ["agent.replay.batch_size=1024"],
}


def build(
    agent: str, adam: dict[str, bool] | None = None, overrides: list[str] | None = None
) -> tuple[Learner, object]:
    config = load_run_config(CURRICULUM, agent, overrides or [])
    cfg = config.agent
    env = builders.make_env(config.curriculum.stages[0], cfg.collector.num_envs, seed=0)
    learner = Learner.build(config, env)
    rows = collect_prior(env, 2048, cfg.collector.frames_per_batch, cfg.loss.reward_scale)
    learner.replay.extend(rows)
    if cfg.prior.source != "none":
        learner.set_prior(rows)
    if adam is not None:
        for name, optimizer in learner.optimizers.items():
            group = optimizer.param_groups[0]
            learner.optimizers[name] = torch.optim.Adam(
                group["params"], lr=group["lr"], weight_decay=group["weight_decay"], **adam
            )
    return learner, cfg


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agent", default="td3_prior")
    parser.add_argument("--batches", type=int, default=4)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument(
        "--tables", nargs="+", choices=("profile", "adam", "shapes"),
        default=["profile", "adam", "shapes"],
    )  # fmt: skip
    args = parser.parse_args()
    if "profile" in args.tables:
        write_results(default_results("learner", "profile"), profile_rows(args))
    if "adam" in args.tables:
        variants = {"default": {}, "foreach": {"foreach": True}, "fused": {"fused": True}}
        learners = {name: build(args.agent, adam) for name, adam in variants.items()}
        rates = interleaved_rates(learners, args.repeats)
        base = statistics.median(rates["default"])
        write_results(
            default_results("learner", "adam"),
            [
                {
                    "agent": args.agent,
                    "adam": name,
                    "updates_per_s_median": round(statistics.median(values), 2),
                    "updates_per_s_min": round(min(values), 2),
                    "updates_per_s_max": round(max(values), 2),
                    "vs_default": round(statistics.median(values) / base, 3),
                    "repeats": args.repeats,
                }
                for name, values in rates.items()
            ],
        )
    if "shapes" in args.tables:
        learners = {name: build(args.agent, None, over) for name, over in SHAPES.items()}
        rates = interleaved_rates(learners, args.repeats)
        base = statistics.median(rates["as configured"])
        rows = []
        for name, values in rates.items():
            batch = learners[name][1].replay.batch_size
            median = statistics.median(values)
            rows.append(
                {
                    "agent": args.agent,
                    "shape": name,
                    "batch_size": batch,
                    "ms_per_update": round(1e3 / median, 1),
                    "updates_per_s_median": round(median, 2),
                    "samples_per_s": round(median * batch),
                    "updates_vs_configured": round(median / base, 2),
                    "repeats": args.repeats,
                }
            )
        write_results(default_results("learner", "shapes"), rows)


def interleaved_rates(learners: dict, repeats: int) -> dict[str, list[float]]:
    """Updates/s of each learner's update batches, `repeats` rounds interleaved (so
    drifts of the machine hit every variant alike), after one warm-up batch each."""
    stop = StopRequest()
    rates: dict[str, list[float]] = {name: [] for name in learners}
    for learner, cfg in learners.values():
        learner.update(cfg, 0, stop)
    for _ in range(repeats):
        for name, (learner, cfg) in learners.items():
            start = time.perf_counter()
            _, steps = learner.update(cfg, 0, stop)
            rates[name].append(steps / (time.perf_counter() - start))
    return rates


def profile_rows(args) -> list[dict]:
    """Self CPU time per operator category of `--batches` update batches."""
    stop = StopRequest()
    learner, cfg = build(args.agent)
    learner.update(cfg, 0, stop)  # warm-up
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        for index in range(args.batches):
            learner.update(cfg, index * cfg.collector.updates_per_batch, stop)
    updates = args.batches * cfg.collector.updates_per_batch
    totals: dict[str, float] = defaultdict(float)
    for event in prof.key_averages():
        totals[category(event.key)] += event.self_cpu_time_total
    whole = sum(totals.values())
    rows = [
        {
            "agent": args.agent,
            "category": name,
            "ms_per_update": round(1e-3 * value / updates, 2),
            "share_pct": round(100 * value / whole, 1),
        }
        for name, value in sorted(totals.items(), key=lambda item: -item[1])
    ]
    return rows


if __name__ == "__main__":
    main()
