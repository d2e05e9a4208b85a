"""Wall-clock learning curves of the main job under other update schedules.

Question: the main job (`quick` curriculum, `td3_prior`) spends most of its wall time in
gradient steps. With fewer steps per collected frame (48, 12, 6 or 3 per 256-frame
batch; the fewer, the more frames), a shorter warm start and 2-step returns, how much
training wall time does it take, and how does its commander compare with the heuristic
on `paper_s1`? (The answers made 12, then 6 with 128k frames, a 500-update warm start
and 2-step returns the defaults.) Later variants: no easy stage, the Q-filter, narrower
networks, a cloning weight decaying to 0, a FastTD3-style schedule.

    python experiments/learning_curves.py run [--variants utd12 utd24] [--seeds 3]
    python experiments/learning_curves.py collect
    python experiments/learning_curves.py time --variants utd12 utd6_128k_pre500_n2 [--seeds 1]
        [--output quiet]

`run` trains every variant with `swarm-marl train quick --agent td3_prior --seeds N`
(the variants side by side, `--parallel` at a time, one torch and one numba thread
each), then evaluates each variant's seeds next to the heuristic and random commanders
on 128 episodes of `paper_s1` (`swarm-marl eval ... --json`). `collect` reads the run
folders and writes `docs/results/learning_curves/`: `curves.csv` (every evaluation
point: frames, training seconds, return), `final.csv` (per variant: the IQM return over
seeds with its interval, the difference from the heuristic, training minutes) and
`curves.png` (return against training minutes). Training seconds are the run's own
`perf/train_seconds`: collection, updates, prior data and warm start (evaluations apart).
`time` trains a variant's seeds one at a time, alone on the machine with torch's default
threads (as `make train` runs), and writes `quiet.csv`: each run's training seconds, the
whole command's wall seconds and the load average when it started.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from result_files import ROOT, default_results, write_results


def _variant(updates: int, frames: int = 64_000, warm_start: int = 2_000, n_step: int = 1,
             bc_alpha: float = 0.5) -> list[str]:  # fmt: skip
    """Every setting the variants change, stated in full (td3_prior's defaults move)."""
    return [
        f"agent.collector.updates_per_batch={updates}",
        f"total_frames={frames}",
        f"agent.prior.pretrain_updates={warm_start}",
        f"agent.loss.n_step={n_step}",
        f"agent.prior.bc_alpha={bc_alpha}",
    ]


def _widths(features: int, hidden: str) -> list[str]:
    return [f"agent.network.features={features}", f"agent.network.hidden={hidden}"]


def _decay(updates: int) -> str:
    return f"agent.prior.bc_decay_updates={updates}"


Q_FILTER = "agent.prior.q_filter=true"
FAST = [
    "agent.collector.num_envs=256",
    "agent.collector.frames_per_batch=2048",
    "agent.replay.batch_size=1024",
    "agent.replay.size=200000",
]
S1_ONLY = ["curriculum.stages.0.promotion.frames=128000", "curriculum.eval_every_frames=8000"]
VARIANTS = {  # name -> overrides of td3_prior
    "utd48": _variant(48),  # the main job until 12 replaced it
    "utd24": _variant(24),
    "utd12": _variant(12),  # the main job until utd6_128k_pre500_n2 replaced it
    # twice the frames at half the steps per frame: as many updates, more data
    "utd6_128k": _variant(6, 128_000),
    "utd6_128k_pre500": _variant(6, 128_000, 500),
    "utd6_128k_pre500_n2": _variant(6, 128_000, 500, 2),  # the main job (td3_prior, quick)
    # four times the frames at a quarter of the steps per frame
    "utd3_256k_pre500": _variant(3, 256_000, 500),
    "utd3_256k_pre500_n2": _variant(3, 256_000, 500, 2),
    # the same with a weaker pull towards the heuristic (TD3+BC alpha 1 instead of 0.5)
    "utd3_256k_pre500_n2_a1": _variant(3, 256_000, 500, 2, 1.0),
    # paper_s1 from the first frame (curriculum s1_only: no easy stage, so the warm start
    # clones the S1 heuristic and the critics learn S1 from the start), alpha 0.5 and 1
    "s1only_utd6_128k_pre500_n2": [*_variant(6, 128_000, 500, 2), *S1_ONLY],
    "s1only_utd6_128k_pre500_n2_a1": [*_variant(6, 128_000, 500, 2, 1.0), *S1_ONLY],
    # the cloning term only where the critic rates the heuristic's action above the
    # actor's (the Q-filter), on quick and on S1 only
    "utd6_128k_pre500_n2_qf": [*_variant(6, 128_000, 500, 2), Q_FILTER],
    "s1only_utd6_128k_pre500_n2_qf": [*_variant(6, 128_000, 500, 2), *S1_ONLY, Q_FILTER],
    # narrower networks, more updates in about the same time (learner/shapes.csv: 1.46x
    # and 1.72x the updates/s of the configured widths)
    "w128_utd9_128k_pre500_n2": [*_variant(9, 128_000, 500, 2), *_widths(128, "[128,64]")],
    "w64_utd10_128k_pre500_n2": [*_variant(10, 128_000, 500, 2), *_widths(64, "[64,64]")],
    # the cloning term's weight falling to 0 over the first half of the 3,000 online
    # updates, or over all of them: the heuristic's pull early, the critic's alone later
    "utd6_128k_pre500_n2_decay1500": [*_variant(6, 128_000, 500, 2), _decay(1500)],
    "utd6_128k_pre500_n2_decay3000": [*_variant(6, 128_000, 500, 2), _decay(3000)],
    # FastTD3-style (Seo et al. 2025): many environments, large batches, few updates per
    # frame; with the cloning term, and without it (prior rows in replay only)
    "fast_e256_b1024_utd8_384k": [*_variant(8, 384_000, 500, 2), *FAST],
    "fast_e256_b1024_utd8_384k_a0": [*_variant(8, 384_000, 500, 2, 0.0), *FAST],
}
DEFAULT = "utd6_128k_pre500_n2"
"""The variant with td3_prior's own settings."""
CURRICULA = {name: "s1_only" for name in VARIANTS if name.startswith("s1only")}
"""The curriculum of each variant that does not train on `quick`."""
RUNS = ROOT / "runs" / "learning_curves"
EPISODES, SCENARIO = 128, "paper_s1"
CONDITIONS = "{parallel} runs at a time, one torch and one numba thread each"


def _env() -> dict[str, str]:
    threads = {"OMP_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    return {**os.environ, **threads}


def _set_flags(name: str) -> list[str]:
    """`--set KEY=VALUE` for each of a variant's overrides."""
    return [item for override in VARIANTS[name] for item in ("--set", override)]


def _curriculum(name: str) -> str:
    return CURRICULA.get(name, "quick")


def _described(name: str) -> str:
    """A variant's curriculum (where not `quick`) and overrides, for the tables."""
    prefix = [f"curriculum {CURRICULA[name]}:"] if name in CURRICULA else []
    return " ".join([*prefix, *VARIANTS[name]]) or "(none)"


def _cli(*arguments: str) -> list[str]:
    return [sys.executable, "-m", "swarm_marl.cli", *arguments]


def run_variant(name: str, seeds: int) -> None:
    folder = RUNS / name
    overrides = _set_flags(name)
    train = _cli("train", _curriculum(name), "--agent", "td3_prior", "--seeds", str(seeds))
    log = (RUNS / f"{name}.log").open("a")
    subprocess.run(
        [*train, "--run-dir", str(folder), *overrides],
        env=_env(),
        check=True,
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    members = [str(folder / f"seed{seed}") for seed in range(seeds)]
    options = ["--scenario", SCENARIO, "--episodes", str(EPISODES), "--json"]
    evaluation = subprocess.run(
        _cli("eval", *members, "heuristic", "random", *options),
        env=_env(),
        check=True,
        capture_output=True,
        text=True,
    )
    (folder / f"eval{EPISODES}.json").write_text(evaluation.stdout)


def time_variant(name: str, seeds: int) -> list[dict]:
    """Each seed alone, default threads: training seconds and the command's wall time."""
    rows = []
    overrides = _set_flags(name)
    for seed in range(seeds):
        folder = RUNS / "quiet" / name / f"seed{seed}"
        for _ in range(60):  # up to 5 minutes for the previous run's load to fade
            if os.getloadavg()[0] < 0.5:
                break
            time.sleep(5)
        load = os.getloadavg()[0]
        start = time.perf_counter()
        subprocess.run(
            _cli("train", _curriculum(name), "--agent", "td3_prior", "--run-dir", str(folder),
                 "--overwrite", "--set", f"seed={seed}", *overrides),
            check=True, stdout=subprocess.DEVNULL,
        )  # fmt: skip
        wall = time.perf_counter() - start
        seconds = _metrics(folder / "metrics.csv")["perf/train_seconds"][-1][1]
        rows.append(
            {
                "variant": name,
                "overrides": _described(name),
                "seed": seed,
                "train_seconds": round(seconds, 1),
                "train_minutes": round(seconds / 60, 2),
                "command_seconds": round(wall, 1),
                "load_average_at_start": round(load, 2),
            }
        )
        print(f"{name} seed {seed}: {seconds / 60:.2f} min of training, {wall:.0f} s in all")
    return rows


def _metrics(path: Path) -> dict[str, list[tuple[int, float]]]:
    series: dict[str, list[tuple[int, float]]] = {}
    with path.open(newline="") as handle:
        for row in csv.DictReader(handle):
            series.setdefault(row["key"], []).append((int(row["frames"]), float(row["value"])))
    return series


def _latest(points: list[tuple[int, float]], frames: int) -> float:
    """The last value logged at or before `frames` (series are in logging order)."""
    return max(((f, v) for f, v in points if f <= frames), default=(0, 0.0))[1]


def curve_rows(name: str) -> list[dict]:
    """Every evaluation point of every seed: frames, stage, training seconds, return."""
    rows = []
    for seed_dir in sorted((RUNS / name).glob("seed*")):
        series = _metrics(seed_dir / "metrics.csv")
        for frames, value in series.get("eval/return", []):
            rows.append(
                {
                    "variant": name,
                    "seed": seed_dir.name.removeprefix("seed"),
                    "frames": frames,
                    # promotions are logged at the frames of the evaluation that earned them
                    "stage": int(_latest(series.get("curriculum/stage", []), frames - 1)),
                    "train_seconds": round(_latest(series["perf/train_seconds"], frames), 1),
                    "eval_return": round(value, 3),
                }
            )
    return rows


def final_row(name: str, curves: list[dict], parallel: int) -> dict | None:
    path = RUNS / name / f"eval{EPISODES}.json"
    if not path.is_file():
        return None
    groups = json.loads(path.read_text())["aggregate"]["groups"]
    ours = next(entry for group, entry in groups.items() if group not in ("heuristic", "random"))
    last = {}
    for row in (row for row in curves if row["variant"] == name):
        last[row["seed"]] = max(last.get(row["seed"], 0.0), row["train_seconds"])
    minutes = [last[seed] / 60 for seed in sorted(last, key=int)]  # in seed order
    return {
        "variant": name,
        "overrides": _described(name),
        "scenario": SCENARIO,
        "episodes": EPISODES,
        "training_seeds": len(last),
        "return_iqm": round(ours["metrics"]["return"]["iqm"], 2),
        "return_iqm_ci95": [round(v, 2) for v in ours["metrics"]["return"]["ci"]],
        "minus_heuristic": round(ours["difference"]["value"], 2),
        "minus_heuristic_ci95": [round(v, 2) for v in ours["difference"]["ci"]],
        "heuristic_return_iqm": round(groups["heuristic"]["metrics"]["return"]["iqm"], 2),
        "train_minutes_per_seed": " / ".join(f"{m:.1f}" for m in minutes),
        "conditions": CONDITIONS.format(parallel=parallel),
    }


def plot(curves: list[dict], path: Path, heuristic: float | None = None):
    """One panel per variant (its seeds in colour, the default in grey behind them, the
    heuristic's return dashed): return on `paper_s1` against training minutes. Returns
    the figure."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(dict.fromkeys(row["variant"] for row in curves))
    columns = min(6, len(names))
    rows = -(-len(names) // columns)
    figure, axes = plt.subplots(
        rows, columns, figsize=(2.6 * columns, 2.2 * rows), sharex=True, squeeze=False
    )

    def seed_lines(name: str):
        stage = 0 if name in CURRICULA else 1  # s1_only has paper_s1 as its only stage
        for seed in dict.fromkeys(r["seed"] for r in curves if r["variant"] == name):
            points = [  # the paper_s1 stage only (the easy stage's returns are not comparable)
                r for r in curves if (r["variant"], r["seed"], r["stage"]) == (name, seed, stage)
            ]
            yield [r["train_seconds"] / 60 for r in points], [r["eval_return"] for r in points]

    for axis, name in zip(axes.flat, names, strict=False):
        if name != DEFAULT and DEFAULT in names:
            for x, y in seed_lines(DEFAULT):
                axis.plot(x, y, color="0.75", linewidth=1)
        for index, (x, y) in enumerate(seed_lines(name)):
            axis.plot(x, y, color=f"C{index}", marker=".", markersize=3, linewidth=1)
        if heuristic is not None:
            axis.axhline(heuristic, color="k", linestyle="--", linewidth=0.8)
        axis.set_title(name, fontsize=7)
        axis.tick_params(labelsize=7)
    for axis in list(axes.flat)[len(names) :]:
        axis.set_visible(False)
    figure.supxlabel("training wall time (minutes, 2 runs side by side, 1 thread each)")
    figure.supylabel("paper_s1 return (16 episodes)")
    figure.suptitle(
        f"quick curriculum, td3_prior variants: seeds in colour, {DEFAULT} in grey, "
        "heuristic dashed",
        fontsize=9,
    )
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    return figure
    print(f"figure: {path}")


def main() -> None:
    global RUNS  # `--runs`: every function reads the root from here
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("command", choices=["run", "collect", "time"])
    parser.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--parallel", type=int, default=2)
    parser.add_argument("--runs", type=Path, default=RUNS, help="the run folders' root")
    parser.add_argument("--output", default="quiet", help="`time`: the result file's name")
    args = parser.parse_args()
    RUNS = args.runs
    if args.command == "run":
        RUNS.mkdir(parents=True, exist_ok=True)
        with ThreadPoolExecutor(args.parallel) as pool:
            for future in [pool.submit(run_variant, v, args.seeds) for v in args.variants]:
                future.result()
        return
    if args.command == "time":  # alone, torch's default threads: the hardware columns say so
        rows = [row for name in args.variants for row in time_variant(name, args.seeds)]
        write_results(default_results("learning_curves", args.output), rows)
        return
    torch.set_num_threads(1)  # the hardware columns describe the runs (one thread each)
    curves = [row for name in VARIANTS if (RUNS / name).is_dir() for row in curve_rows(name)]
    finals = [row for name in VARIANTS if (row := final_row(name, curves, args.parallel))]
    write_results(default_results("learning_curves", "curves"), curves)
    write_results(default_results("learning_curves", "final"), finals)
    heuristic = finals[0]["heuristic_return_iqm"] if finals else None
    plot(curves, default_results("learning_curves", "curves").with_suffix(".png"), heuristic)


if __name__ == "__main__":
    main()
