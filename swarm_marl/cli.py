"""`swarm-marl` command line: play episodes, benchmark the engine, list what ships."""

from __future__ import annotations

import argparse
import json
import os
import shlex
import shutil
import sys
import time
from collections.abc import Sequence
from dataclasses import fields
from pathlib import Path
from typing import NoReturn

from rich.console import Console
from rich.markup import escape
from rich.table import Table

from swarm_marl.adversaries import available_strategies
from swarm_marl.bench import SCALE_FACTORS, BenchOptions, bench_report
from swarm_marl.bench.tables import BENCH_TARGETS, Block
from swarm_marl.config import ConfigError
from swarm_marl.engine import SwarmEngagement
from swarm_marl.evaluation import compare_commanders, play_episodes
from swarm_marl.evaluation.tables import (
    TextTable,
    aggregate_tables,
    figures_table,
    scenario_figures,
)
from swarm_marl.files import FileWriteError
from swarm_marl.paths import available_names
from swarm_marl.selfplay.config import load_saved_selfplay_config, load_selfplay_config
from swarm_marl.selfplay.loop import run_selfplay
from swarm_marl.selfplay.tournament import gather_entrants, run_tournament
from swarm_marl.sides.baselines import COMMANDERS, PER_UNIT_CONTROLLERS
from swarm_marl.train import load_run_config, train
from swarm_marl.train.checkpoint import CheckpointError
from swarm_marl.train.config import (
    is_selfplay_config,
    load_saved_run_config,
    training_curricula,
)
from swarm_marl.train.evaluation import learner_name, resolve_commander, resolve_entries
from swarm_marl.train.multiseed import plan_seeds, train_seeds
from swarm_marl.train.run_folder import RunFolderError, default_run_dir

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
    if args.opponent:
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
    names = {field.name for field in fields(BenchOptions)} - {"overrides"}
    options = BenchOptions(overrides=args.set, **{name: getattr(args, name) for name in names})
    for block in bench_report([args.target], options):
        _show(block)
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


def _overrides(parser: argparse.ArgumentParser, help: str | None = None) -> None:
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help=help)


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
    _overrides(play, "scenario override, e.g. engagement.kill_probability=0.5")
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
    _overrides(bench)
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
    _overrides(train, "run config override, e.g. total_frames=20000")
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
    _overrides(evaluate)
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
    _overrides(render)
    render.set_defaults(func=_render)

    listing = sub.add_parser("list", help="list shipped scenarios, strategies, commanders")
    listing.set_defaults(func=_list)

    selfplay = sub.add_parser("selfplay", help="PSRO self-play: commander and attacker pools")
    selfplay.add_argument(
        "config", nargs="?", default=None, help="self-play config name or YAML path"
    )
    _overrides(selfplay, "self-play config override, e.g. generations=3")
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
    _overrides(tournament)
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
