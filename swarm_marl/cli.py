"""`swarm-marl` command line: play episodes, benchmark the engine, list what ships."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence

import torch
from rich.console import Console
from rich.table import Table

from swarm_marl.adversaries import available_strategies
from swarm_marl.baselines import COMMANDERS, PER_UNIT_CONTROLLERS
from swarm_marl.bench import (
    benchmark_engine,
    benchmark_pettingzoo,
    benchmark_stats,
    benchmark_torchrl,
)
from swarm_marl.config import ConfigError
from swarm_marl.engine import SwarmEngagement
from swarm_marl.paths import available_names

console = Console(width=max(120, Console().width))


def make_commander(name: str, seed: int):
    """(engine) -> outcome: one decision step driven by the named commander."""
    if name in COMMANDERS:
        commander = COMMANDERS[name](seed=seed)
        return lambda engine: engine.step(commander(engine))
    controller = PER_UNIT_CONTROLLERS[name]
    return lambda engine: engine.step_controls(controller(engine))


def run_episodes(
    engine: SwarmEngagement, commander: str, seed: int = 0, frames: list | None = None
) -> dict[str, torch.Tensor]:
    """Play one episode in every environment; per-environment (B,) episode figures.

    With `frames`, a picture of environment 0 is appended after every step it plays.
    """
    step = make_commander(commander, seed)
    renderer = None
    if frames is not None:
        from swarm_marl.envs.render import FrameRenderer

        renderer = FrameRenderer()
        engine.observe()
        frames.append(renderer.rgb_array(engine))
    running = torch.ones(engine.num_envs, dtype=torch.bool)
    figures = {
        "decision steps": torch.zeros(engine.num_envs),
        "return": torch.zeros(engine.num_envs),
        "eliminated": torch.zeros(engine.num_envs),
        "leaked": torch.zeros(engine.num_envs),
        "controlled lost": torch.zeros(engine.num_envs),
    }
    while running.any():
        out = step(engine)
        if renderer is not None and running[0]:
            frames.append(renderer.rgb_array(engine))
        figures["return"] += torch.where(running, out.reward, 0.0)
        ended = running & (out.terminated | out.truncated)
        totals = engine.episode_totals
        for name, key in (
            ("eliminated", "eliminated"),
            ("leaked", "leaked"),
            ("controlled lost", "lost"),
        ):
            figures[name] = torch.where(ended, totals[key].float(), figures[name])
        figures["decision steps"] = torch.where(
            ended, engine.step_count.float(), figures["decision steps"]
        )
        running &= ~ended
    return figures


def _play(args: argparse.Namespace) -> int:
    engine = SwarmEngagement(
        args.scenario,
        num_envs=args.episodes,
        seed=args.seed,
        overrides=args.set,
        adversary_strategy=args.adversary,
    )
    frames: list | None = [] if args.gif else None
    start = time.perf_counter()
    figures = run_episodes(engine, args.commander, args.seed, frames)
    elapsed = time.perf_counter() - start
    attackers = engine.strategy.name if engine.strategy else "external"
    table = Table(title=f"{engine.config.name}: {args.commander} commander vs {attackers}")
    for column in ("figure", "mean", "min", "max"):
        table.add_column(column, justify="left" if column == "figure" else "right")
    for name, values in figures.items():
        table.add_row(name, f"{values.mean():.2f}", f"{values.min():.2f}", f"{values.max():.2f}")
    console.print(table)
    cleared = (figures["eliminated"] == engine.num_adversary_units).float().mean().item()
    console.print(
        f"{args.episodes} episode(s) of {engine.num_commander_units} controlled vs "
        f"{engine.num_adversary_units} attackers, seed {args.seed}: every attacker "
        f"eliminated in {cleared:.0%} of episodes; wall time {elapsed:.2f} s"
    )
    if args.gif:
        from swarm_marl.envs.render import write_video

        path = write_video(frames, args.gif)
        console.print(f"episode 0 written to {path} ({len(frames)} frames)")
    return 0


PHASES = {  # phase name -> column header
    "dynamics": "dynamics",
    "contact search": "contacts",
    "contact resolution": "resolve",
    "leak search": "leaks",
    "bookkeeping": "books",
}


def _bench_engine(args: argparse.Namespace) -> None:
    table = Table(title="engine decision step: per-unit controls, 10 substeps")
    for column in ("case", "B", "env-steps/s", "ms/step", "ctrl ms", *PHASES.values()):
        table.add_column(column, justify="left" if column == "case" else "right")
    for worst in [False, True] if args.worst_case else [False]:
        results = benchmark_engine(
            args.scenario, args.sizes, args.steps, worst_case=worst, overrides=args.set
        )
        for result in results:
            total = sum(result.phases.values()) or 1.0
            shares = [f"{100 * result.phases.get(name, 0.0) / total:.0f}%" for name in PHASES]
            table.add_row(
                result.case,
                str(result.num_envs),
                f"{result.env_steps_per_second:,.0f}",
                f"{result.ms_per_step:.2f}",
                f"{1e3 * result.controller_seconds / result.steps:.2f}",
                *shares,
            )
    console.print(table)


def _bench_stats(args: argparse.Namespace) -> None:
    table = Table(title="swarm statistics on random 1-3 blob swarms of 100 units (best of runs)")
    for column in ("statistic", "B", "torch ms", "sklearn ms", "speed-up", "fits/s torch"):
        table.add_column(column, justify="left" if column == "statistic" else "right")
    for row in benchmark_stats(args.stats_sizes):
        note = (
            ""
            if row.sklearn_measured == row.num_envs
            else f" (x{row.num_envs // row.sklearn_measured})"
        )
        table.add_row(
            row.name,
            str(row.num_envs),
            f"{1e3 * row.torch_seconds:.2f}",
            f"{1e3 * row.sklearn_seconds:.1f}{note}",
            f"{row.speedup:.1f}x",
            f"{row.num_envs / row.torch_seconds:,.0f}",
        )
    console.print(table)
    console.print(
        "sklearn column: GaussianMixture / KMeans(n_init=1) looped over the batch; for large B "
        "the loop is timed on 64 swarms and scaled (xN)."
    )


def _bench_env(args: argparse.Namespace) -> None:
    rows = benchmark_pettingzoo(args.scenario)
    table = Table(title=f"PettingZoo step on {args.scenario} (B = 1, random actions)")
    for column in ("stats backend", "ms/step", "steps/s"):
        table.add_column(column, justify="left" if column == "stats backend" else "right")
    for row in rows:
        table.add_row(
            row.name.split()[-1],
            f"{1e3 * row.seconds / row.steps:.2f}",
            f"{row.env_steps_per_second:,.0f}",
        )
    console.print(table)
    ratio = rows[1].seconds / rows[0].seconds
    console.print(f"torch backend is {ratio:.1f}x faster than the scikit-learn backend")
    table = Table(
        title=f"native TorchRL env on {args.scenario}: full decision step, random actions"
    )
    for column in ("B", "env-steps/s", "ms/step", "memory MiB"):
        table.add_column(column, justify="right")
    for row in benchmark_torchrl(args.scenario, args.env_sizes):
        table.add_row(
            str(row.num_envs),
            f"{row.env_steps_per_second:,.0f}",
            f"{1e3 * row.seconds / row.steps:.1f}",
            f"{row.memory_mib:.0f}",
        )
    console.print(table)
    console.print("memory: growth of the process's resident set while building and running.")


BENCH_TARGETS = {"engine": _bench_engine, "stats": _bench_stats, "env": _bench_env}


def _bench(args: argparse.Namespace) -> int:
    console.print(
        f"torch {torch.__version__}, {torch.get_num_threads()} CPU threads; "
        "engine rows time engine.step_controls only (controllers apart)"
    )
    targets = BENCH_TARGETS if args.target == "all" else {args.target: BENCH_TARGETS[args.target]}
    for run in targets.values():
        run(args)
    return 0


def _list(args: argparse.Namespace) -> int:
    console.print("scenarios:  " + ", ".join(available_names("envs")))
    console.print("strategies: " + ", ".join(available_strategies()))
    console.print("commanders: " + ", ".join([*COMMANDERS, *PER_UNIT_CONTROLLERS]))
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="swarm-marl", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    play = sub.add_parser("play", help="play episodes with a reference commander, print a summary")
    play.add_argument("scenario", nargs="?", default="paper_s1", help="name or YAML path")
    play.add_argument(
        "--commander",
        choices=[*COMMANDERS, *PER_UNIT_CONTROLLERS],
        default="heuristic",
        help="heuristic / random: group actions; pursuit / idle: per-unit reference controls",
    )
    play.add_argument("--adversary", default=None, help="strategy name (default: the scenario's)")
    play.add_argument("--episodes", type=int, default=1, help="episodes, run as one batch")
    play.add_argument("--seed", type=int, default=0)
    play.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="scenario override, e.g. engagement.kill_probability=0.5",
    )
    play.add_argument("--gif", default=None, metavar="FILE", help="write episode 0 (.gif/.mp4)")
    play.set_defaults(func=_play)

    bench = sub.add_parser("bench", help="benchmarks: engine step, swarm statistics")
    bench.add_argument("target", nargs="?", default="all", choices=["all", *BENCH_TARGETS])
    bench.add_argument("--scenario", default="paper_s1")
    bench.add_argument("--stats-sizes", type=int, nargs="+", default=[1, 1024])
    bench.add_argument("--env-sizes", type=int, nargs="+", default=[1, 64, 256, 1024, 4096])
    bench.add_argument("--sizes", type=int, nargs="+", default=[1, 64, 1024])
    bench.add_argument("--steps", type=int, default=None, help="measured steps per size")
    bench.add_argument(
        "--worst-case", action="store_true", help="also time swarms that overlap for the whole run"
    )
    bench.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    bench.set_defaults(func=_bench)

    listing = sub.add_parser("list", help="list shipped scenarios, strategies, commanders")
    listing.set_defaults(func=_list)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except ConfigError as exc:
        console.print(f"[red]configuration error:[/red]\n{exc}")
        return 2
    except KeyboardInterrupt:
        console.print("interrupted")
        return 130


if __name__ == "__main__":
    sys.exit(main())
