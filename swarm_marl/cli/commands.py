"""What each `swarm-marl` command does: one library call, and its result drawn with rich.

`COMMANDS` maps a command name to its function (`args -> exit code`); the logic lives in
the library (`swarm_marl.evaluation`, `swarm_marl.train`, `swarm_marl.selfplay`,
`swarm_marl.bench`), the tables come from `swarm_marl.evaluation.tables` and
`swarm_marl.bench.tables` as text.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
import time
from collections.abc import Callable
from dataclasses import fields
from pathlib import Path

from rich.console import Console
from rich.markup import escape
from rich.table import Table

from swarm_marl.adversaries import available_strategies
from swarm_marl.bench import BenchOptions, bench_report
from swarm_marl.bench.compile_kernels import compile_kernels
from swarm_marl.bench.tables import Block
from swarm_marl.bench.train import benchmark_train, train_summary
from swarm_marl.config import ConfigError
from swarm_marl.engine import SwarmEngagement
from swarm_marl.evaluation import compare_commanders, play_episodes
from swarm_marl.evaluation.tables import (
    TextTable,
    aggregate_tables,
    figures_table,
    scenario_figures,
)
from swarm_marl.paths import available_names
from swarm_marl.selfplay.config import load_saved_selfplay_config, load_selfplay_config
from swarm_marl.selfplay.loop import run_selfplay
from swarm_marl.selfplay.tournament import (
    gather_entrants,
    output_files,
    ratings_table,
    resolve_settings,
    run_tournament,
)
from swarm_marl.sides.baselines import COMMANDERS, PER_UNIT_CONTROLLERS
from swarm_marl.sides.specs import SCRIPTED_COMMANDERS
from swarm_marl.train import load_run_config, train
from swarm_marl.train.config import (
    free_exit_warning,
    is_selfplay_config,
    load_saved_run_config,
    training_curricula,
)
from swarm_marl.train.multiseed import plan_seeds, train_seeds
from swarm_marl.train.run_evaluation import learner_name, resolve_commander, resolve_entries
from swarm_marl.train.run_folder import default_run_dir

console = Console(width=max(120, Console().width))


def adversary_spec(text: str | None) -> str | None:
    """`--adversary` as a driver spec: a strategy name, a spec, or a policy path."""
    if text is None or text.partition(":")[0] in ("scripted", "policy", "pool"):
        return text
    if text == "external":
        strategies = ", ".join(available_strategies())
        raise ConfigError(
            "adversary: 'external' needs a program that supplies the adversary's actions "
            f"(the Python API); the CLI plays scripted strategies ({strategies}), "
            "policy:<file or run folder> or pool:<folder>"
        )
    if text in available_strategies():
        return f"scripted:{text}"
    if Path(text).exists():
        return f"policy:{text}"
    raise ConfigError(
        f"adversary: unknown strategy {text!r}; available: {', '.join(available_strategies())}"
        " (or policy:<file or run folder>, pool:<folder>)"
    )


def _learning_overrides(args: argparse.Namespace) -> list[str]:
    """`--side` / `--opponent` as run config overrides."""
    learning = [f"side={args.side}"] if args.side else []
    if args.opponent and args.side == "adversary" and args.opponent in SCRIPTED_COMMANDERS:
        learning.append(f"opponent=scripted:{args.opponent}")
    elif args.opponent:
        learning.append(f"opponent={adversary_spec(args.opponent) or args.opponent}")
    return learning


def _seeds_command(args: argparse.Namespace, root: Path) -> str:
    """The command that continues a multi-seed job in `root` (the same command)."""
    argv = ["swarm-marl", "train", args.curriculum, "--agent", args.agent]
    for override in args.set:
        argv += ["--set", override]
    if args.side:
        argv += ["--side", args.side]
    if args.opponent:
        argv += ["--opponent", args.opponent]
    return shlex.join([*argv, "--seeds", str(args.seeds), "--run-dir", str(root)])


def _table(text: TextTable) -> Table:
    """A rich table of plain text (title, headers and cells escaped)."""
    table = Table(title=escape(text.title))
    for column in text.columns:
        table.add_column(escape(column.header), justify=column.justify, no_wrap=column.no_wrap)
    for row in text.rows:
        table.add_row(*map(escape, row))
    return table


def _show(*blocks: Block) -> None:
    for block in blocks:
        console.print(_table(block) if isinstance(block, TextTable) else block)


def _note(text: str) -> None:
    Console(stderr=True).print(escape(text), soft_wrap=True)


def _engine(args: argparse.Namespace, num_envs: int) -> SwarmEngagement:
    """The engine a play / render command asks for (scenario, seed, overrides)."""
    return SwarmEngagement(
        args.scenario,
        num_envs=num_envs,
        seed=args.seed,
        overrides=args.set,
        adversary=adversary_spec(args.adversary),
    )


def _play(args: argparse.Namespace) -> int:
    commander, per_unit = resolve_commander(args.commander, args.seed)
    engine = _engine(args, args.episodes)
    frames: list | None = [] if args.gif else None
    start = time.perf_counter()
    figures = play_episodes(engine, commander, per_unit=per_unit, frames=frames)
    elapsed = time.perf_counter() - start
    attackers = str(engine.specs["adversary"])
    title = f"{engine.config.name}: {args.commander} commander vs {attackers}"
    _show(figures_table(title, {args.commander: figures.summary()}))
    console.print(
        f"{args.episodes} episode(s) of {engine.num_commander_units} controlled vs "
        f"{engine.num_adversary_units} attackers, seed {args.seed}, "
        f"mean {figures.steps.mean():.1f} decision steps; wall time {elapsed:.2f} s"
    )
    if args.gif:
        from swarm_marl.views.render import write_video  # matplotlib (~1 s): only for --gif

        path = write_video(frames, args.gif)
        console.print(f"episode 0 written to {escape(str(path))} ({len(frames)} frames)")
    return 0


def _train(args: argparse.Namespace) -> int:
    if args.seeds is not None:
        return _train_seeds(args)
    learning = _learning_overrides(args)
    if args.resume:
        run_dir = Path(args.resume)
        config = load_saved_run_config(run_dir, [*args.set, *learning])
    else:
        config = load_run_config(args.curriculum, args.agent, [*args.set, *learning])
        run_dir = (
            Path(args.run_dir)
            if args.run_dir
            else default_run_dir(config.curriculum.name, config.agent.name, config.seed)
        )
    console.print(
        f"run folder: {escape(str(run_dir))}  ({config.total_frames:,} frames, "
        f"{len(config.curriculum.stages)} stages, agent {escape(config.agent.name)})"
    )
    free_exits = free_exit_warning(config)
    if free_exits:
        console.print(f"[yellow]{escape(free_exits)}[/yellow]")
    start = time.perf_counter()
    result = train(
        config, run_dir, resume=bool(args.resume), console=console, overwrite=args.overwrite
    )
    elapsed = time.perf_counter() - start
    if result.interrupted:
        console.print(f"resume with: swarm-marl train --resume {escape(str(run_dir))}")
        return result.exit_code or 130
    stage = config.curriculum.stages[result.stage]
    evaluations = {learner_name(config.side): result.last_eval, **result.baselines}
    title = f"final evaluation (stage {stage.name}, {config.curriculum.eval_episodes} episodes)"
    _show(figures_table(title, scenario_figures(evaluations, stage.scenarios)))
    console.print(
        f"{result.frames:,} frames, {result.updates:,} updates in {elapsed / 60:.1f} "
        f"min; reward curve: {run_dir / 'reward_curve.png'}"
    )
    return 0


def _train_seeds(args: argparse.Namespace) -> int:
    """`train --seeds N`: `swarm_marl.train.multiseed.train_seeds`, its progress and tables."""
    if args.resume:
        raise ConfigError(
            "train --seeds: --resume continues one run folder; to continue a multi-seed "
            "job, rerun the same command with --run-dir DIR (finished seeds are skipped)"
        )
    overrides = [*args.set, *_learning_overrides(args)]
    job = plan_seeds(args.curriculum, args.agent, overrides, args.seeds, args.run_dir)
    command = escape(_seeds_command(args, job.root))
    console.print(
        f"multi-seed job: {escape(str(job.root))}  (seeds {job.seeds[0]}..{job.seeds[-1]}, "
        f"{job.base.total_frames:,} frames each); continue it with: {command}",
        soft_wrap=True,
    )

    def announce(seed: int, folder: Path, mode: str) -> None:
        what = "finished in {}, skipped" if mode == "skip" else f"{mode} in {{}}"
        console.print(f"seed {seed}: " + what.format(escape(str(folder))), soft_wrap=True)

    result = train_seeds(job, overwrite=args.overwrite, console=console, on_seed=announce)
    if result.stopped_seed is not None:
        console.print(
            f"seed {result.stopped_seed} stopped; continue the job with: {command}",
            soft_wrap=True,
        )
        return result.exit_code
    evaluation = result.evaluation
    title = f"last stage {evaluation.stage}: {evaluation.episodes} episodes, seed {evaluation.seed}"
    _show(figures_table(title, evaluation.results), *aggregate_tables(evaluation.aggregate))
    console.print(
        f"evaluation of all seeds: {escape(str(result.files['evaluation']))}; curves of all "
        f"seeds: {escape(str(result.files['curves']))}",
        soft_wrap=True,
    )
    return 0


def _eval(args: argparse.Namespace) -> int:
    entries = resolve_entries(args.runs, baselines=args.baselines, seed=args.seed, on_note=_note)
    comparison = compare_commanders(
        entries,
        args.scenario,
        episodes=args.episodes,
        seed=args.seed,
        overrides=args.set,
        adversary=adversary_spec(args.adversary),
    )
    if args.json:
        sys.stdout.write(json.dumps(comparison.payload(), indent=2) + "\n")
        return 0
    title = f"{args.scenario}: {args.episodes} episodes, seed {args.seed}"
    _show(figures_table(title, comparison.results))
    if comparison.several_runs:
        _show(*aggregate_tables(comparison.aggregate))
    return 0


def _render(args: argparse.Namespace) -> int:
    from swarm_marl.views.render import write_video  # matplotlib (~1 s): only when rendering

    commander, per_unit = resolve_commander(args.checkpoint, args.seed)
    engine = _engine(args, 1)
    frames: list = []
    summary = play_episodes(engine, commander, per_unit=per_unit, frames=frames).summary()
    path = write_video(frames, args.out)
    console.print(
        f"{escape(str(path))}: {len(frames)} frames; eliminated {summary['elimination_rate']:.0%}, "
        f"leaked {summary['leak_rate']:.0%}, return {summary['return']:.1f}"
    )
    return 0


def _bench(args: argparse.Namespace) -> int:
    if args.json:
        return _bench_train_json(args)
    names = {field.name for field in fields(BenchOptions)} - {"overrides"}
    options = BenchOptions(overrides=args.set, **{name: getattr(args, name) for name in names})
    for block in bench_report([args.target], options):
        _show(block)
    return 0


def _bench_train_json(args: argparse.Namespace) -> int:
    """`bench train --json`: rows measured one by one (progress on stderr), one JSON object."""
    if args.target != "train":
        raise ConfigError(f"bench --json: only with the train target, got {args.target!r}")
    rows = []
    for row in benchmark_train(
        args.agents, args.seconds, args.device, args.policies, args.conditions
    ):
        _note(f"{row.agent} {row.policy} {row.condition}: {row.updates_per_s:.1f} updates/s")
        rows.append(row)
    sys.stdout.write(json.dumps(train_summary(rows), indent=2) + "\n")
    return 0


def _list(args: argparse.Namespace) -> int:
    lines = {
        "scenarios:  ": available_names("envs"),
        "strategies: ": available_strategies(),
        "commanders: ": [*COMMANDERS, *PER_UNIT_CONTROLLERS],
        "agents:     ": available_names("agents"),
        "curricula:  ": training_curricula(),
        "self-play:  ": [n for n in available_names("curricula") if is_selfplay_config(n)],
    }
    for label, names in lines.items():
        console.print(label + escape(", ".join(names)))
    return 0


def _selfplay(args: argparse.Namespace) -> int:
    if args.resume:
        if args.config is not None or args.run_dir is not None:
            raise ConfigError("selfplay --resume DIR takes no CONFIG or --run-dir (DIR has both)")
        run_dir = Path(args.resume)
        config = load_saved_selfplay_config(run_dir, args.set)
    else:
        if args.config is None:
            raise ConfigError("selfplay: give a CONFIG (e.g. selfplay_smoke) or --resume DIR")
        config = load_selfplay_config(args.config, args.set)
        run_dir = (
            Path(args.run_dir)
            if args.run_dir
            else default_run_dir(config.name, "selfplay", config.seed)
        )
    console.print(
        f"self-play run folder: {escape(str(run_dir))}  ({config.generations} generations, "
        f"schedule {config.schedule}, meta-solver {config.meta_solver}, "
        f"{config.br_budget_frames:,} frames per best response)"
    )
    start = time.perf_counter()
    code = run_selfplay(config, run_dir, resume=bool(args.resume), console=console)
    console.print(f"wall time {(time.perf_counter() - start) / 60:.1f} min")
    return code


def _tournament(args: argparse.Namespace) -> int:
    if args.scripted is None:
        scripted: list[str] = []
    elif args.scripted == "all":
        scripted = list(available_strategies())
    else:
        scripted = [name.strip() for name in args.scripted.split(",") if name.strip()]
    settings = resolve_settings(
        args.policies,
        scenario=args.scenario,
        overrides=args.set,
        episodes=args.episodes,
        seed=args.seed,
    )
    entrants = gather_entrants(args.policies, scripted)
    out = Path(args.out)
    console.print(escape(settings.describe()), soft_wrap=True)

    def report(entry) -> None:
        console.print(
            f"{escape(entry.commander)} vs {escape(entry.adversary)}: return "
            f"{entry.mean_return:.3g} (eliminated {entry.elimination_rate:.0%}, "
            f"leaked {entry.leak_rate:.0%})"
        )

    start = time.perf_counter()
    table = run_tournament(
        entrants,
        out,
        scenario=settings.scenario,
        overrides=[*settings.overrides, *settings.execution],
        episodes=settings.episodes,
        seed=settings.seed,
        on_entry=report,
        win_scale=settings.win_scale,
        win_reference=settings.win_reference,
    )
    ratings = json.loads((out / "ratings.json").read_text())
    console.print(_table(ratings_table(ratings, table)))
    console.print(f"{len(table)} pairings in {time.perf_counter() - start:.1f} s; files written:")
    files = output_files(out)
    width = max(len(path) for path, _ in files)
    for path, meaning in files:
        console.print(f"  {escape(path.ljust(width))}  {escape(meaning)}", soft_wrap=True)
    return 0


def _compile(args: argparse.Namespace) -> int:
    report = compile_kernels()
    new = report.cached_after - report.cached_before
    console.print(
        f"numba kernels: {new} compiled, {report.cached_before} already cached, "
        f"in {report.seconds:.1f} s"
    )
    return 0


COMMANDS: dict[str, Callable[[argparse.Namespace], int]] = {
    "play": _play,
    "bench": _bench,
    "train": _train,
    "eval": _eval,
    "render": _render,
    "list": _list,
    "selfplay": _selfplay,
    "tournament": _tournament,
    "compile": _compile,
}
"""Command name (`args.command`) -> the function that runs it and returns the exit code."""
