"""The `swarm-marl` commands and their flags (argparse), and the argument types that check
values before any work starts."""

from __future__ import annotations

import argparse
import os
import shutil
from pathlib import Path
from typing import NoReturn

from swarm_marl.bench import SCALE_FACTORS
from swarm_marl.bench.tables import BENCH_TARGETS
from swarm_marl.bench.train import CONDITIONS, POLICIES

DESCRIPTION = "`swarm-marl` command line: play episodes, benchmark the engine, list what ships."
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


def positive_float(text: str) -> float:
    """argparse type: a finite number > 0."""
    try:
        value = float(text)
    except ValueError:
        value = 0.0
    if not 0 < value < float("inf"):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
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


def _overrides(parser: argparse.ArgumentParser, help: str | None = None) -> None:
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help=help)


def build_parser() -> argparse.ArgumentParser:
    parser = _ArgumentParser(prog="swarm-marl", description=DESCRIPTION)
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
    bench.add_argument(
        "--steps",
        type=positive_int,
        default=None,
        help="measured steps per size (engine, scale and env rows; default: each target's own)",
    )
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
    bench.add_argument(
        "--agents",
        nargs="+",
        default=["td3_prior", "td3"],
        help="train rows: agent presets (names or YAML paths; `swarm-marl list` names them)",
    )
    bench.add_argument(
        "--seconds", type=positive_float, default=10.0, help="train rows: timed updates per case"
    )
    bench.add_argument(
        "--device",
        default="cpu",
        help="train and TorchRL env rows: cpu, cuda, cuda:<index> (on a GPU: torch backend)",
    )
    bench.add_argument(
        "--policies",
        nargs="+",
        choices=list(POLICIES),
        default=list(POLICIES),
        help="train rows: thread policies (passive: swarm_marl's; torch: torch's default)",
    )
    bench.add_argument(
        "--conditions", nargs="+", choices=list(CONDITIONS), default=list(CONDITIONS)
    )
    bench.add_argument(
        "--json",
        action="store_true",
        help="train: print one JSON object (per agent: quiet and contended figures) instead "
        "of tables",
    )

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
        help="the other side: scripted:<name> (or a bare strategy name; with --side "
        "adversary the reference commanders heuristic and random), policy:<file or run "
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

    render = sub.add_parser("render", help="write an episode of a checkpoint as GIF/MP4")
    render.add_argument("checkpoint", help="checkpoint file, run folder, or a baseline name")
    render.add_argument("--scenario", default="paper_s1")
    render.add_argument("--out", type=video_path, required=True, help="FILE.gif or FILE.mp4")
    render.add_argument("--adversary", default=None)
    render.add_argument("--seed", type=seed_int, default=0)
    _overrides(render)

    sub.add_parser("list", help="list shipped scenarios, strategies, commanders")
    sub.add_parser(
        "compile",
        help="compile the numba kernels into their on-disk cache ahead of use (e.g. in an "
        "image build; any process compiles what it finds uncached)",
    )

    selfplay = sub.add_parser("selfplay", help="PSRO self-play: commander and attacker pools")
    selfplay.add_argument(
        "config", nargs="?", default=None, help="self-play config name or YAML path"
    )
    _overrides(selfplay, "self-play config override, e.g. generations=3")
    selfplay.add_argument("--run-dir", default=None, help="run folder (default: runs/...)")
    selfplay.add_argument("--resume", default=None, metavar="DIR", help="continue a run folder")

    tournament = sub.add_parser(
        "tournament",
        help="round-robin payoff table between commanders and attackers",
        description=(
            "Play every commander against every adversary. A self-play run folder among "
            "the entrants supplies its scenario, scenario_overrides, payoff_episodes and "
            "eval_seed (its config.yaml), so the pairings repeat its payoff.csv; flags "
            "override them. Prints the settings used, a Bradley–Terry rating table and "
            "the files written."
        ),
        epilog=(
            "files written into --out: payoff.csv (one row per pairing), payoff.png "
            "(heatmap), ratings.json (Bradley–Terry ratings, Elo scale, with 95% Laplace "
            "intervals), entrants.json (name -> side and spec), settings.json (the "
            "settings played; a rerun with others is refused), jobs/ (one JSON per "
            "pairing). A rerun into the same --out plays only missing pairings."
        ),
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
    tournament.add_argument(
        "--episodes",
        type=positive_int,
        default=None,
        help="episodes per pairing (default: the self-play runs' payoff_episodes, else 32)",
    )
    tournament.add_argument(
        "--seed",
        type=seed_int,
        default=None,
        help="evaluation seed (default: the self-play runs' eval_seed, else 12345)",
    )
    tournament.add_argument(
        "--scenario",
        default=None,
        help="scenario name or YAML path; replaces the runs' scenario and their "
        "scenario_overrides (default: the self-play runs' scenario, else paper_s1)",
    )
    _overrides(
        tournament,
        "scenario override, applied after the runs' scenario_overrides (the same key: "
        "this wins); executor=ray and ray.*=... choose where the pairings run",
    )
    tournament.add_argument(
        "--out", default="tournament", help="output folder (default: tournament)"
    )
    return parser
