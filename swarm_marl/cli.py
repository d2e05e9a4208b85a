"""`swarm-marl` command line: play episodes, benchmark the engine, list what ships."""

from __future__ import annotations

import argparse
import json
import math
import os
import shlex
import shutil
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import NoReturn

import torch
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from swarm_marl.adversaries import available_strategies
from swarm_marl.baselines import COMMANDERS, PER_UNIT_CONTROLLERS
from swarm_marl.bench import (
    SCALE_FACTORS,
    benchmark_compile,
    benchmark_engine,
    benchmark_pettingzoo,
    benchmark_scale,
    benchmark_stats,
    benchmark_torchrl,
)
from swarm_marl.config import ConfigError
from swarm_marl.engine import SwarmEngagement
from swarm_marl.evaluation import play_episodes
from swarm_marl.files import FileWriteError
from swarm_marl.paths import available_names
from swarm_marl.train.checkpoint import CheckpointError
from swarm_marl.train.run_folder import RunFolderError

console = Console(width=max(120, Console().width))

SEED_LIMIT = 2**64  # seeds are integers in [0, 2**64)
VIDEO_SUFFIXES = (".gif", ".mp4")


class _ArgumentParser(argparse.ArgumentParser):
    """argparse with one-line errors (the usage text is one `--help` away)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return value


def seed_int(text: str) -> int:
    """argparse type: a seed, an integer in [0, 2**64)."""
    try:
        value = int(text)
    except ValueError:
        value = -1
    if not 0 <= value < SEED_LIMIT:
        raise argparse.ArgumentTypeError(f"expected an integer in [0, 2**64), got {text!r}")
    return value


def video_path(text: str) -> Path:
    """argparse type: a .gif or .mp4 file that can be written (checked before any work)."""
    path = Path(text).expanduser()
    suffix = path.suffix.lower()
    if suffix not in VIDEO_SUFFIXES:
        raise argparse.ArgumentTypeError(f"{text!r}: expected a file name ending in .gif or .mp4")
    if suffix == ".mp4" and shutil.which("ffmpeg") is None:
        raise argparse.ArgumentTypeError(
            f"{text!r}: writing .mp4 needs ffmpeg on PATH; write a .gif instead"
        )
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} is a folder; expected a file name")
    folder = path.parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent  # the folders below will be created
    if not folder.is_dir():
        raise argparse.ArgumentTypeError(f"cannot write {text!r}: {str(folder)!r} is not a folder")
    if not os.access(folder, os.W_OK | os.X_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise argparse.ArgumentTypeError(f"cannot write {text!r}: permission denied")
    return path


def resolve_commander(name: str, seed: int = 0):
    """(commander, per_unit): a baseline by name, or a trained policy from a checkpoint."""
    if name in COMMANDERS:
        return COMMANDERS[name](seed=seed), False
    if name in PER_UNIT_CONTROLLERS:
        return PER_UNIT_CONTROLLERS[name], True
    path = Path(name.removeprefix("checkpoint:"))
    if path.exists():
        from swarm_marl.train.policy import load_policy

        try:
            return load_policy(path)[0], False
        except (CheckpointError, ConfigError):
            raise
        except (KeyError, IndexError, TypeError, ValueError, AttributeError) as exc:
            # a file of the right format but with missing or malformed entries
            raise CheckpointError(
                f"{path}: not a usable policy or checkpoint ({type(exc).__name__}: {exc})"
            ) from None
    choices = ", ".join([*COMMANDERS, *PER_UNIT_CONTROLLERS])
    raise ConfigError(f"commander: {name!r} is neither one of {choices} nor a checkpoint path")


def _figures_table(title: str, rows: dict[str, dict[str, float]]) -> Table:
    """Summary figures per commander; `title` and row names are plain text (escaped)."""
    table = Table(title=escape(title))
    columns = ("elimination_rate", "leak_rate", "clear_rate", "steps_to_clear", "return", "lost")
    table.add_column("commander")
    for column in columns:
        table.add_column(column.replace("_", " "), justify="right")
    for name, summary in rows.items():
        cells = []
        for column in columns:
            value = summary[column]
            percent = column.endswith("rate")
            cells.append(
                "-" if math.isnan(value) else f"{value:.0%}" if percent else f"{value:.2f}"
            )
        table.add_row(escape(name), *cells)
    return table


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


def _engine(args: argparse.Namespace, num_envs: int) -> SwarmEngagement:
    """The engine a play / eval / render command asks for (scenario, seed, overrides)."""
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
    console.print(_figures_table(title, {args.commander: figures.summary()}))
    console.print(
        f"{args.episodes} episode(s) of {engine.num_commander_units} controlled vs "
        f"{engine.num_adversary_units} attackers, seed {args.seed}, "
        f"mean {figures.steps.mean():.1f} decision steps; wall time {elapsed:.2f} s"
    )
    if args.gif:
        from swarm_marl.envs.render import write_video

        path = write_video(frames, args.gif)
        console.print(f"episode 0 written to {escape(str(path))} ({len(frames)} frames)")
    return 0


def _learning_overrides(args: argparse.Namespace) -> list[str]:
    """`--side` / `--opponent` as run config overrides."""
    learning = [f"side={args.side}"] if args.side else []
    if args.opponent:
        learning.append(f"opponent={adversary_spec(args.opponent) or args.opponent}")
    return learning


def _train(args: argparse.Namespace) -> int:
    from swarm_marl.train import load_run_config, train
    from swarm_marl.train.config import load_saved_run_config
    from swarm_marl.train.run_folder import default_run_dir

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
    start = time.perf_counter()
    result = train(
        config, run_dir, resume=bool(args.resume), console=console, overwrite=args.overwrite
    )
    elapsed = time.perf_counter() - start
    if result.interrupted:
        console.print(f"resume with: swarm-marl train --resume {escape(str(run_dir))}")
        return result.exit_code or 130
    rows = {}
    stage = config.curriculum.stages[result.stage]
    learner = "TD3" if config.side == "commander" else "TD3 attacker"
    evaluations = {learner: result.last_eval, **result.baselines}
    for name in stage.scenarios:
        for who, figures in evaluations.items():
            rows[f"{name}: {who}"] = {
                key.split("/")[-1]: value
                for key, value in figures.items()
                if key.startswith(f"eval/{name}/")
            }
    title = f"final evaluation (stage {stage.name}, {config.curriculum.eval_episodes} episodes)"
    console.print(_figures_table(title, rows))
    console.print(
        f"{result.frames:,} frames, {result.updates:,} updates in {elapsed / 60:.1f} "
        f"min; reward curve: {run_dir / 'reward_curve.png'}"
    )
    return 0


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


def _seed_mode(folder: Path, total_frames: int) -> str:
    """What a multi-seed job does with one seed's folder: new, skip, resume or restart."""
    from swarm_marl.train.checkpoint import load_checkpoint
    from swarm_marl.train.run_folder import holds_a_run

    if not folder.is_dir() or not holds_a_run(folder):
        return "new"
    if not (folder / "checkpoint.pt").is_file():
        return "restart"  # stopped before its first checkpoint: nothing to resume
    finished = load_checkpoint(folder)["frames"] >= total_frames
    return "skip" if finished and (folder / "policy.pt").is_file() else "resume"


def _train_seeds(args: argparse.Namespace) -> int:
    """Train seeds seed..seed+N-1 one after another in `DIR/seed<k>`, then evaluate them all.

    Rerunning the same command continues the job: finished seeds are skipped, an
    interrupted one resumes from its checkpoint, the rest start (`--overwrite` starts
    every seed over instead).
    """
    from swarm_marl.files import atomic_write_text
    from swarm_marl.train import load_run_config, train
    from swarm_marl.train.run_folder import default_run_dir

    if args.resume:
        raise ConfigError(
            "train --seeds: --resume continues one run folder; to continue a multi-seed "
            "job, rerun the same command with --run-dir DIR (finished seeds are skipped)"
        )
    overrides = [*args.set, *_learning_overrides(args)]
    base = load_run_config(args.curriculum, args.agent, overrides)
    seeds = [base.seed + index for index in range(args.seeds)]
    root = (
        Path(args.run_dir)
        if args.run_dir
        else default_run_dir(
            base.curriculum.name, f"{base.agent.name}-{args.seeds}seeds", base.seed
        )
    )
    command = _seeds_command(args, root)
    console.print(
        f"multi-seed job: {escape(str(root))}  (seeds {seeds[0]}..{seeds[-1]}, "
        f"{base.total_frames:,} frames each); continue it with: {escape(command)}",
        soft_wrap=True,
    )
    folders = {}
    for seed in seeds:
        config = load_run_config(args.curriculum, args.agent, [*overrides, f"seed={seed}"])
        folder = folders[seed] = root / f"seed{seed}"
        mode = "restart" if args.overwrite else _seed_mode(folder, config.total_frames)
        if mode == "skip":
            console.print(
                f"seed {seed}: finished in {escape(str(folder))}, skipped", soft_wrap=True
            )
            continue
        console.print(f"seed {seed}: {mode} in {escape(str(folder))}", soft_wrap=True)
        result = train(
            config, folder, resume=mode == "resume", console=console, overwrite=mode == "restart"
        )
        if result.interrupted:
            console.print(
                f"seed {seed} stopped; continue the job with: {escape(command)}", soft_wrap=True
            )
            return result.exit_code or 130
    payload = _evaluate_seeds(base, folders)
    atomic_write_text(root / "evaluation.json", json.dumps(payload, indent=2) + "\n")
    from swarm_marl.train.metrics import plot_seed_curves

    levels = {
        name: group["metrics"]["return"]["iqm"]
        for name, group in payload.get("aggregate", {}).get("groups", {}).items()
        if name in ("heuristic", "random")
    }
    label = f"{base.agent.name}, {len(folders)} seeds"
    plot_seed_curves({label: list(folders.values())}, root / "reward_curves.png", levels)
    console.print(
        f"evaluation of all seeds: {escape(str(root / 'evaluation.json'))}; curves of all "
        f"seeds: {escape(str(root / 'reward_curves.png'))}",
        soft_wrap=True,
    )
    return 0


def _evaluate_seeds(base, folders: dict[int, Path]) -> dict:
    """Every seed's policy next to the heuristic and random commanders on the last
    stage's scenarios (its evaluation episodes and seed); prints the tables."""
    from swarm_marl.train.evaluation import (
        EVAL_SEED,
        aggregate_groups,
        baseline_episodes,
        evaluate_episodes,
        summarise,
    )
    from swarm_marl.train.policy import load_policy

    stage = base.curriculum.stages[-1]
    episodes = base.curriculum.eval_episodes
    learner = "TD3" if base.side == "commander" else "TD3 attacker"
    runs = {
        f"seed{seed}": evaluate_episodes(
            load_policy(folder, base.side)[0], stage, episodes, opponent=base.opponent
        )
        for seed, folder in folders.items()
    }
    groups = {learner: runs}
    if base.side == "commander":
        for name, figures in baseline_episodes(stage, episodes, opponent=base.opponent).items():
            groups[name] = {name: figures}
    aggregate = aggregate_groups(groups, side=base.side)
    rows = {
        f"{scenario}: {label}": summarise(figures, base.side)
        for group in groups.values()
        for label, per_scenario in group.items()
        for scenario, figures in per_scenario.items()
    }
    title = f"last stage {stage.name}: {episodes} episodes, seed {EVAL_SEED}"
    console.print(_figures_table(title, rows))
    _print_aggregate(aggregate)
    return {
        "stage": stage.name,
        "scenarios": list(stage.scenarios),
        "episodes": episodes,
        "seed": EVAL_SEED,
        "runs": {f"seed{seed}": str(folder) for seed, folder in folders.items()},
        "results": {name: _clean(summary) for name, summary in rows.items()},
        "aggregate": aggregate,
    }


RUNS_GROUP = "runs"  # the aggregate's name for the trained runs given to `eval`
BASELINE_NAMES = (*COMMANDERS, *PER_UNIT_CONTROLLERS)


@dataclass
class _Entry:
    """One thing `eval` plays: a trained run or a baseline commander."""

    label: str  # its key in the results (and row in the table)
    group: str  # RUNS_GROUP for trained runs, the baseline's name otherwise
    commander: object
    per_unit: bool = False


def _eval_entries(args: argparse.Namespace) -> list[_Entry]:
    """Resolve every RUN (and --baselines) before anything is played.

    A bare baseline name is the baseline even where a file or folder of that name
    exists; such a path is evaluated when written `./heuristic` or `checkpoint:heuristic`.
    """
    names = list(args.runs)
    if args.baselines:
        names += [name for name in COMMANDERS if name not in names]
    seen: set[str] = set()
    for name in names:
        if name in seen:
            raise ConfigError(f"RUN {name!r} is given twice")
        seen.add(name)
    trained = [name for name in names if name not in BASELINE_NAMES]
    entries = []
    for name in names:
        if name in BASELINE_NAMES:
            if Path(name).exists():
                note = f"note: {name} is the {name} baseline; write ./{name} for the path"
                Console(stderr=True).print(escape(note), soft_wrap=True)
            commander, per_unit = resolve_commander(name, args.seed)
            entries.append(_Entry(name, name, commander, per_unit))
        else:
            if not Path(name.removeprefix("checkpoint:")).exists():
                raise ConfigError(
                    f"RUN {name!r}: no such file or folder (expected a run folder, a policy "
                    f"or checkpoint file, or a baseline: {', '.join(BASELINE_NAMES)})"
                )
            label = "checkpoint" if len(trained) == 1 else name  # one run: today's key
            entries.append(_Entry(label, RUNS_GROUP, resolve_commander(name, args.seed)[0]))
    return entries


def _interval_text(estimate: dict, percent: bool) -> str:
    value = next(estimate[key] for key in ("iqm", "value", "mean") if key in estimate)
    (low, high) = estimate["ci"]
    if value is None or math.isnan(value):
        return "-"
    if percent:
        return f"{100 * value:.0f}% [{100 * low:.0f}-{100 * high:.0f}]"
    return f"{value:.2f} [{low:.2f}, {high:.2f}]"


def _aggregate_table(title: str, aggregate: dict) -> Table:
    """IQM [95% CI] per group and metric (steps to clear: the mean of cleared episodes;
    the JSON output has `lost` too)."""
    table = Table(title=escape(title))
    columns = ("elimination_rate", "leak_rate", "clear_rate", "steps_to_clear", "return")
    table.add_column("commander")
    table.add_column("runs", justify="right")
    for column in columns:
        table.add_column(column.replace("_", " "), justify="right", no_wrap=True)
    for name, group in aggregate["groups"].items():
        cells = [
            _interval_text(group["metrics"][column], column.endswith("rate")) for column in columns
        ]
        table.add_row(escape(name), str(group["runs"]), *cells)
    return table


def _comparison_table(aggregate: dict) -> Table | None:
    """Each group against the baseline: the return IQM's difference and P(return >
    baseline), with intervals; None without a baseline."""
    groups = {name: g for name, g in aggregate["groups"].items() if "difference" in g}
    if not groups:
        return None
    first = next(iter(groups.values()))["difference"]
    metric, over = first["metric"], escape(first["over"])
    table = Table(title=f"against {over} ({aggregate['method']['confidence']:.0%} intervals)")
    table.add_column("commander")
    table.add_column(f"{metric} - {over}", justify="right", no_wrap=True)
    table.add_column(f"P({metric} > {over})", justify="right", no_wrap=True)
    for name, group in groups.items():
        table.add_row(
            escape(name),
            _interval_text(group["difference"], False),
            _interval_text(group["probability_of_improvement"], False),
        )
    return table


def _print_aggregate(aggregate: dict) -> None:
    console.print(_aggregate_table(_aggregate_title(aggregate), aggregate))
    comparison = _comparison_table(aggregate)
    if comparison is not None:
        console.print(comparison)


def _aggregate_title(aggregate: dict) -> str:
    method = aggregate["method"]
    return (
        f"IQM [{method['confidence']:.0%} interval] over runs, {method['episodes']} episodes "
        f"each on {', '.join(method['scenarios'])} (stratified bootstrap)"
    )


def _clean(values: dict[str, float]) -> dict[str, float | None]:
    return {key: (None if math.isnan(value) else value) for key, value in values.items()}


def _eval(args: argparse.Namespace) -> int:
    from swarm_marl.train.evaluation import aggregate_groups

    entries = _eval_entries(args)
    figures = {}
    for entry in entries:  # each on a fresh engine with the same seed: the same episodes
        engine = _engine(args, args.episodes)
        figures[entry.label] = play_episodes(engine, entry.commander, per_unit=entry.per_unit)
    rows = {label: episode_figures.summary() for label, episode_figures in figures.items()}
    groups: dict[str, dict] = {}
    for entry in entries:
        groups.setdefault(entry.group, {})[entry.label] = {args.scenario: figures[entry.label]}
    aggregate = aggregate_groups(groups)
    several = len(groups.get(RUNS_GROUP, {})) > 1
    if args.json:
        payload = {
            "scenario": args.scenario,
            "episodes": args.episodes,
            "seed": args.seed,
            "results": {name: _clean(summary) for name, summary in rows.items()},
            "aggregate": aggregate,
        }
        sys.stdout.write(json.dumps(payload, indent=2) + "\n")
        return 0
    console.print(
        _figures_table(f"{args.scenario}: {args.episodes} episodes, seed {args.seed}", rows)
    )
    if several:
        _print_aggregate(aggregate)
    return 0


def _render(args: argparse.Namespace) -> int:
    from swarm_marl.envs.render import write_video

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


PHASES = {  # phase name -> column header
    "simulation": "sim",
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
    for backend in args.backends:
        for worst in [False, True] if args.worst_case else [False]:
            results = benchmark_engine(
                args.scenario,
                args.sizes,
                args.steps,
                worst_case=worst,
                overrides=args.set,
                backend=backend,
            )
            for result in results:
                total = sum(result.phases.values()) or 1.0
                shares = [f"{100 * result.phases.get(n, 0.0) / total:.0f}%" for n in PHASES]
                table.add_row(
                    result.case,
                    str(result.num_envs),
                    f"{result.env_steps_per_second:,.0f}",
                    f"{result.ms_per_step:.2f}",
                    f"{1e3 * result.controller_seconds / result.steps:.2f}",
                    *shares,
                )
    console.print(table)
    console.print(
        "phase shares: the numba backend runs the whole simulation in one kernel call (sim); "
        "the torch backend's phases are dynamics to books."
    )


def _bench_stats(args: argparse.Namespace) -> None:
    table = Table(title="swarm statistics on random 1-3 blob swarms of 100 units (best of runs)")
    columns = ("statistic", "B", "numba ms", "torch ms", "sklearn ms", "numba/sklearn")
    columns += ("torch/sklearn", "sklearn ms, default threads", "fits/s numba")
    for column in columns:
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
            f"{1e3 * row.numba_seconds:.3f}",
            f"{1e3 * row.torch_seconds:.2f}",
            f"{1e3 * row.sklearn_seconds:.1f}{note}",
            f"{row.speedup:.0f}x",
            f"{row.torch_speedup:.1f}x",
            f"{1e3 * row.sklearn_default_seconds:.1f}{note}",
            f"{row.num_envs / row.numba_seconds:,.0f}",
        )
    console.print(table)
    console.print(
        "sklearn columns: GaussianMixture / KMeans(n_init=1) looped over the batch, with one "
        "thread (the reference backend's setting, fastest at this size) and with scikit-learn's "
        "default threads; for large B the loop is timed on 64 swarms and scaled (xN)."
    )


def _bench_env(args: argparse.Namespace) -> None:
    rows = benchmark_pettingzoo(args.scenario, actions=args.actions)
    table = Table(title=f"PettingZoo step on {args.scenario} (B = 1, {args.actions} actions)")
    for column in ("backend", "ms/step", "steps/s", "x paper pipeline"):
        table.add_column(column, justify="left" if column == "backend" else "right")
    paper = next(row for row in rows if row.name == "paper pipeline")
    for row in rows:
        table.add_row(
            row.name,
            f"{1e3 * row.seconds / row.steps:.3f}",
            f"{row.env_steps_per_second:,.0f}",
            f"{paper.seconds / row.seconds:.1f}x",
        )
    console.print(table)
    console.print(
        "paper pipeline: the torch engine with scikit-learn fitting every mixture and k-means "
        "single-threaded (numpy + scikit-learn, as in the paper, which reports 25 ms)."
    )
    table = Table(
        title=f"native TorchRL env on {args.scenario}: full decision step, {args.actions} actions"
    )
    for column in ("backend", "torch threads", "B", "env-steps/s", "ms/step", "memory MiB"):
        table.add_column(column, justify="left" if column == "backend" else "right")
    for backend in args.backends:
        for row in benchmark_torchrl(
            args.scenario,
            args.env_sizes,
            actions=args.actions,
            backend=backend,
            threads=args.torch_threads,
        ):
            table.add_row(
                row.name,
                str(row.torch_threads),
                str(row.num_envs),
                f"{row.env_steps_per_second:,.0f}",
                f"{1e3 * row.seconds / row.steps:.2f}",
                f"{row.memory_mib:.0f}",
            )
    console.print(table)
    console.print(
        "memory: growth of the process's resident set while building and running. torch "
        "threads: torch's intra-op threads during the rows (default 1 beside the numba "
        "kernels, whose own threads use the cores; --torch-threads N to choose)."
    )


def _bench_compile(args: argparse.Namespace) -> None:
    times = benchmark_compile(args.scenario)
    console.print(
        f"numba kernels, fresh process to its first steps (B = 1 and 64): "
        f"{times['cold']:.1f} s compiling into an empty cache, {times['cached']:.1f} s "
        "with the cache it wrote (what every later process pays)"
    )


def _bench_scale(args: argparse.Namespace) -> None:
    table = Table(title="engine cost per swarm size: full decision step, random group actions")
    columns = ("scenario", "units", "backend", "B", "ms/step", "env-steps/s", "µs/unit-step")
    for column in (*columns, "memory MiB", "guard MiB"):
        table.add_column(column, justify="left" if column in ("scenario", "backend") else "right")
    rows = benchmark_scale(
        args.families or None, args.scales, args.scale_sizes, args.backends, args.steps
    )
    for row in rows:
        if row.refused:  # the memory guard's message names the limit
            table.add_row(row.scenario, "", row.backend, str(row.num_envs), "refused")
            continue
        table.add_row(
            row.scenario,
            f"{row.units:,}",
            row.backend,
            str(row.num_envs),
            f"{row.ms_per_step:.2f}",
            f"{row.env_steps_per_second:,.0f}",
            f"{row.us_per_unit_step:.3f}",
            f"{row.memory_mib:.0f}",
            f"{row.estimate_mib:.0f}",
        )
    console.print(table)
    console.print(
        "µs/unit-step: time per unit and environment step (flat when cost grows linearly "
        "with N); memory: peak resident set of the row's own process over its size before "
        "building the engine; guard: the engine's memory estimate; refused: over the guard's "
        "limit (SWARM_MARL_MEMORY_LIMIT_GB)."
    )


BENCH_TARGETS = {
    "compile": _bench_compile,
    "engine": _bench_engine,
    "stats": _bench_stats,
    "env": _bench_env,
    "scale": _bench_scale,
}
BENCH_ALL = ("compile", "engine", "stats", "env")
"""What `swarm-marl bench` runs with no target (`scale` takes minutes: ask for it)."""


def _bench(args: argparse.Namespace) -> int:
    console.print(
        f"torch {torch.__version__}, {torch.get_num_threads()} CPU threads; "
        "engine rows time engine.step_controls only (controllers apart)"
    )
    names = BENCH_ALL if args.target == "all" else (args.target,)
    targets = {name: BENCH_TARGETS[name] for name in names}
    for run in targets.values():
        run(args)
    return 0


def _list(args: argparse.Namespace) -> int:
    from swarm_marl.train.config import is_selfplay_config, training_curricula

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
    from swarm_marl.selfplay.config import load_saved_selfplay_config, load_selfplay_config
    from swarm_marl.selfplay.loop import run_selfplay
    from swarm_marl.train.run_folder import default_run_dir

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
    from swarm_marl.selfplay.tournament import gather_entrants, run_tournament

    if args.scripted is None:
        scripted: list[str] = []
    elif args.scripted == "all":
        scripted = list(available_strategies())
    else:
        scripted = [name.strip() for name in args.scripted.split(",") if name.strip()]
    entrants = gather_entrants(args.policies, scripted)
    out = Path(args.out)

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
        scenario=args.scenario,
        overrides=args.set,
        episodes=args.episodes,
        seed=args.seed,
        on_entry=report,
    )
    console.print(
        f"{len(table)} pairings in {time.perf_counter() - start:.1f} s; "
        f"{escape(str(out / 'payoff.csv'))}, {escape(str(out / 'payoff.png'))}"
    )
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = _ArgumentParser(prog="swarm-marl", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    play = sub.add_parser("play", help="play episodes with a reference commander, print a summary")
    play.add_argument("scenario", nargs="?", default="paper_s1", help="name or YAML path")
    play.add_argument(
        "--commander",
        default="heuristic",
        help="heuristic, random (group actions), pursuit, idle (per-unit reference "
        "controls), or a checkpoint file / run folder",
    )
    play.add_argument("--adversary", default=None, help="strategy name (default: the scenario's)")
    play.add_argument("--episodes", type=positive_int, default=1, help="episodes, run as one batch")
    play.add_argument("--seed", type=seed_int, default=0)
    play.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="scenario override, e.g. engagement.kill_probability=0.5",
    )
    play.add_argument(
        "--gif", type=video_path, default=None, metavar="FILE", help="write episode 0 (.gif/.mp4)"
    )
    play.set_defaults(func=_play)

    bench = sub.add_parser(
        "bench",
        help="benchmarks: kernel compile time, engine step, statistics, env views, "
        "engine cost per swarm size (scale, only on request)",
    )
    bench.add_argument("target", nargs="?", default="all", choices=["all", *BENCH_TARGETS])
    bench.add_argument("--scenario", default="paper_s1")
    bench.add_argument("--stats-sizes", type=positive_int, nargs="+", default=[1, 1024])
    bench.add_argument(
        "--env-sizes", type=positive_int, nargs="+", default=[1, 64, 256, 1024, 4096]
    )
    bench.add_argument(
        "--actions",
        choices=["random", "steady"],
        default="random",
        help="env rows: all-random actions, or a group count held per environment",
    )
    bench.add_argument("--sizes", type=positive_int, nargs="+", default=[1, 64, 1024])
    bench.add_argument("--steps", type=positive_int, default=None, help="measured steps per size")
    bench.add_argument(
        "--torch-threads",
        type=positive_int,
        default=None,
        help="torch intra-op threads during the TorchRL env rows (default: 1 for numba, "
        "all for torch)",
    )
    bench.add_argument(
        "--worst-case", action="store_true", help="also time swarms that overlap for the whole run"
    )
    bench.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    bench.add_argument(
        "--families",
        nargs="+",
        default=[],
        help="scale rows: base scenarios of envs/scale/ (default: all, e.g. paper_s1 paper_s2)",
    )
    bench.add_argument(
        "--scales",
        type=positive_int,
        nargs="+",
        default=list(SCALE_FACTORS),
        help="scale rows: size factors (1 = the base scenario, 10 and 100 = envs/scale/)",
    )
    bench.add_argument(
        "--scale-sizes", type=positive_int, nargs="+", default=[1, 64], help="scale rows: B"
    )
    bench.add_argument(
        "--backends",
        nargs="+",
        choices=["numba", "torch"],
        default=["numba", "torch"],
        help="engine and TorchRL rows for these backends (side by side in one run)",
    )
    bench.set_defaults(func=_bench)

    train = sub.add_parser("train", help="train the TD3 commander through a curriculum")
    train.add_argument("curriculum", nargs="?", default="quick", help="name or YAML path")
    train.add_argument("--agent", default="td3", help="agent preset name or YAML path")
    train.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="run config override, e.g. total_frames=20000",
    )
    train.add_argument("--run-dir", default=None, help="run folder (default: runs/<name>-...)")
    train.add_argument("--resume", default=None, metavar="DIR", help="continue a run folder")
    train.add_argument(
        "--side",
        choices=["commander", "adversary"],
        default=None,
        help="which side learns (default: commander)",
    )
    train.add_argument(
        "--opponent",
        default=None,
        metavar="SPEC",
        help="the other side: scripted:<name> (or a bare strategy name), policy:<file or run "
        "folder> (or the path), pool:<folder>; default: the scenario's scripted attackers",
    )
    train.add_argument(
        "--overwrite",
        action="store_true",
        help="start over in a --run-dir that already holds a run (deletes its files)",
    )
    train.add_argument(
        "--seeds",
        type=positive_int,
        default=None,
        metavar="N",
        help="train seeds seed..seed+N-1 one after another (in --run-dir DIR: DIR/seed<k>), "
        "then evaluate them all next to the baselines; rerun the same command to continue "
        "(finished seeds are skipped, a stopped one resumes; with --overwrite all start over)",
    )
    train.set_defaults(func=_train)

    evaluate = sub.add_parser(
        "eval",
        help="evaluate runs (deterministic policies) or baselines on the same episodes",
    )
    evaluate.add_argument(
        "runs",
        nargs="+",
        metavar="RUN",
        help="run folder, policy or checkpoint file, or a baseline (heuristic, random, "
        "pursuit, idle; a bare baseline name wins over a path of that name: write "
        "./heuristic for the path); several runs get IQM and bootstrap intervals",
    )
    evaluate.add_argument("--scenario", default="paper_s1")
    evaluate.add_argument("--episodes", type=positive_int, default=32)
    evaluate.add_argument("--adversary", default=None, help="strategy name (default: scenario's)")
    evaluate.add_argument("--seed", type=seed_int, default=12_345)
    evaluate.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    evaluate.add_argument("--baselines", action="store_true", help="also heuristic and random")
    evaluate.add_argument(
        "--json",
        action="store_true",
        help="print JSON instead of the tables: `results` per run, and `aggregate` (IQM, "
        "intervals and P(return > heuristic) per group)",
    )
    evaluate.set_defaults(func=_eval)

    render = sub.add_parser("render", help="write an episode of a checkpoint as GIF/MP4")
    render.add_argument("checkpoint", help="checkpoint file, run folder, or a baseline name")
    render.add_argument("--scenario", default="paper_s1")
    render.add_argument("--out", type=video_path, required=True, help="FILE.gif or FILE.mp4")
    render.add_argument("--adversary", default=None)
    render.add_argument("--seed", type=seed_int, default=0)
    render.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    render.set_defaults(func=_render)

    listing = sub.add_parser("list", help="list shipped scenarios, strategies, commanders")
    listing.set_defaults(func=_list)

    selfplay = sub.add_parser("selfplay", help="PSRO self-play: commander and attacker pools")
    selfplay.add_argument(
        "config", nargs="?", default=None, help="self-play config name or YAML path"
    )
    selfplay.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="self-play config override, e.g. generations=3",
    )
    selfplay.add_argument("--run-dir", default=None, help="run folder (default: runs/...)")
    selfplay.add_argument("--resume", default=None, metavar="DIR", help="continue a run folder")
    selfplay.set_defaults(func=_selfplay)

    tournament = sub.add_parser(
        "tournament", help="round-robin payoff table between commanders and attackers"
    )
    tournament.add_argument(
        "policies",
        nargs="*",
        metavar="RUN_OR_POLICY",
        help="policy files, training run folders or self-play run folders",
    )
    tournament.add_argument(
        "--scripted",
        default=None,
        metavar="all|NAME,...",
        help="scripted attackers to include (all, or a comma-separated list)",
    )
    tournament.add_argument("--episodes", type=positive_int, default=32)
    tournament.add_argument("--seed", type=seed_int, default=12_345)
    tournament.add_argument("--scenario", default="paper_s1")
    tournament.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    tournament.add_argument("--out", default="tournament", help="output folder")
    tournament.set_defaults(func=_tournament)
    return parser


def _report(kind: str, exc: BaseException) -> None:
    """`kind: message` on one line (one line per problem when there are several).

    Messages quote user text (keys, paths, names), so they are escaped for rich.
    """
    lines = str(exc).splitlines() or [type(exc).__name__]
    if len(lines) == 1:
        console.print(f"[red]{kind}:[/red] {escape(lines[0])}", soft_wrap=True)
        return
    console.print(f"[red]{kind}:[/red]", soft_wrap=True)
    for line in lines:
        console.print(f"  {escape(line)}", soft_wrap=True)


def main(argv: Sequence[str] | None = None) -> int:
    """Run a subcommand. User errors print one line and give exit code 2 (argparse
    errors exit with 2 too); a file that cannot be read or written gives 1."""
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except KeyboardInterrupt:
        console.print("interrupted")
        return 130
    except Exception as exc:
        for kind, label, code in REPORTED_ERRORS:
            if isinstance(exc, kind):
                _report(label, exc)
                return code
        raise


REPORTED_ERRORS = (  # (exception, label, exit code), first match wins
    (ConfigError, "configuration error", 2),
    (CheckpointError, "checkpoint error", 2),
    (RunFolderError, "run folder error", 2),
    (FileWriteError, "write error", 1),
    (OSError, "file error", 1),
)


if __name__ == "__main__":
    sys.exit(main())
