"""Self-play you can compare: PSRO against a league at the same total frames, several seeds.

Question: on paper_s1, with the recipe of `curricula/selfplay.yaml`, which ends less
exploitable at the same total training frames (168,000): PSRO with alternating best
responses (`curricula/selfplay.yaml`) or an AlphaStar-style league
(`curricula/selfplay_league.yaml`)? Each run ends with fresh best responses of the same
budget (24,000 frames) against its final meta-strategy mixture; their gains, with the
exploitability bounds the payoff table gives per generation, are the answer.

    python experiments/selfplay_trust.py run --seeds 0 1 2 --parallel 2   # the runs
    python experiments/selfplay_trust.py collect                          # the tables

`--scale small` runs both configs at one sixth of their frames (`SCALES`), which fits
three seeds of both in about 80 minutes on 2 cores; the full scale takes about two hours
per run there.

`run` starts (or resumes) every run folder under `--runs` (`<method>-s<seed>`), each as
its own `swarm-marl selfplay` process with one torch and one numba thread, `--parallel`
at a time; a run that is complete is skipped. `collect` reads whatever runs exist and
writes `docs/results/selfplay/`:

* `nash_conv.csv`: per method, seed and generation, the lower bounds of each role and of
  NashConv with their 95% bootstrap intervals (`exploitability.csv` of the run);
* `meta_values.csv`: per method, seed and generation, the meta-game value with and
  without the scripted anchors, and the anchors' share of the adversary mixture;
* `final.csv`: per method, the last generation's NashConv lower bound and each role's,
  the mean over seeds with a 95% bootstrap interval over seeds (one row per method and
  figure), and the number of seeds behind it.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from result_files import RESULTS, ROOT, write_results

METHODS = {"psro": "curricula/selfplay.yaml", "league": "curricula/selfplay_league.yaml"}
OUT = RESULTS / "selfplay"
FIGURE_ORDER = ("nash_conv", "commander", "adversary")
"""Order of the final table's rows per method (then the meta values)."""
_SMALL_PRIOR = (
    "role_overrides.commander=[agent.prior.source=heuristic,agent.prior.frames=1024,"
    "agent.prior.bc_alpha=0.5,agent.prior.pretrain_updates=200,"
    "agent.collector.init_random_frames=0,agent.network.critic_layer_norm=true]"
)
SCALES = {
    "full": {"psro": [], "league": []},
    # One sixth of the frames (28,000 of training per run, 4,000-frame fresh best
    # responses) and a 1,024-frame heuristic prior: three seeds of both methods fit in
    # about 80 minutes on 2 cores.
    "small": {
        "psro": ["br_budget_frames=4000", "exploitability_frames=4000", _SMALL_PRIOR],
        "league": [
            "br_budget_frames=2000",
            "initial_commander_frames=4000",
            "exploitability_frames=4000",
            _SMALL_PRIOR,
        ],
    },
}
"""Config overrides per scale and method (the same total frames for both methods)."""


def run_folder(runs: Path, method: str, seed: int) -> Path:
    return runs / f"{method}-s{seed}"


def finished(folder: Path) -> bool:
    """A run is done when its last generation's exploitability summary is written."""
    config = folder / "config.yaml"
    report = folder / "exploitability.json"
    if not (config.is_file() and report.is_file()):
        return False
    import yaml  # only for this check

    generations = yaml.safe_load(config.read_text())["generations"]
    data = json.loads(report.read_text())
    return data["generation"] == generations - 1 and "fresh" in data.get("commander", {})


def command(runs: Path, method: str, seed: int, scale: str) -> list[str]:
    folder = run_folder(runs, method, seed)
    cli = [sys.executable, "-m", "swarm_marl.cli"]
    if (folder / "selfplay_state.json").is_file():
        return [*cli, "selfplay", "--resume", str(folder)]
    overrides = [arg for o in [f"seed={seed}", *SCALES[scale][method]] for arg in ("--set", o)]
    return [*cli, "selfplay", METHODS[method], "--run-dir", str(folder), *overrides]


def run(args: argparse.Namespace) -> int:
    runs = args.runs.resolve() / args.scale
    runs.mkdir(parents=True, exist_ok=True)
    queue = [
        (method, seed)
        for seed in args.seeds
        for method in args.methods
        if not finished(run_folder(runs, method, seed))
    ]
    env = {**os.environ, "OMP_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    active: list[tuple[subprocess.Popen, str, float]] = []
    failures = 0
    while queue or active:
        while queue and len(active) < args.parallel:
            method, seed = queue.pop(0)
            name = run_folder(runs, method, seed).name
            log = open(runs / f"{name}.log", "a")  # noqa: SIM115 (closed with the process)
            process = subprocess.Popen(
                command(runs, method, seed, args.scale), cwd=ROOT, env=env, stdout=log, stderr=log
            )
            active.append((process, name, time.time()))
            print(f"started {name} (pid {process.pid})", flush=True)
        time.sleep(5)
        for item in list(active):
            process, name, start = item
            if process.poll() is not None:
                active.remove(item)
                minutes = (time.time() - start) / 60
                print(f"{name}: exit {process.returncode} after {minutes:.1f} min", flush=True)
                failures += process.returncode != 0
    return 1 if failures else 0


# ---------------------------------------------------------------------------- collect
def read_csv(path: Path) -> list[dict[str, str]]:
    import csv  # only here

    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


def bootstrap_mean(values: list[float], reps: int = 2000, seed: int = 0) -> tuple[float, float]:
    """95% percentile interval of the mean over `values` (seeds), resampled."""
    data = np.asarray(values, dtype=np.float64)
    if data.size < 2:
        return float(data.mean()), float(data.mean())
    draws = data[np.random.default_rng(seed).integers(0, data.size, (reps, data.size))]
    low, high = np.quantile(draws.mean(axis=1), [0.025, 0.975])
    return float(low), float(high)


def training_frames(folder: Path) -> dict[int, int]:
    """Generation -> training frames of every snapshot up to it (budgets, both sides)."""
    per_generation: dict[int, int] = {}
    for info in (folder / "pool").glob("*/g*.json"):
        data = json.loads(info.read_text())
        if "budget_frames" in data:
            g = int(data["generation"])
            per_generation[g] = per_generation.get(g, 0) + int(data["budget_frames"])
    total, out = 0, {}
    for g in sorted(per_generation):
        total += per_generation[g]
        out[g] = total
    return out


def nash_conv_figure(bounds: list[dict], path: Path) -> None:
    """NashConv lower bound against training frames so far, per method: each seed thin,
    the mean over seeds thick, the last generation's 95% interval as an error bar."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg  # only when drawing
    from matplotlib.figure import Figure

    figure = Figure(figsize=(7.0, 3.8), layout="constrained")
    FigureCanvasAgg(figure)
    axes = figure.add_subplot()
    colours = {"psro": "tab:blue", "league": "tab:orange"}
    for method, colour in colours.items():
        rows = [r for r in bounds if r["method"] == method and r["role"] == "nash_conv"]
        seeds = sorted({r["seed"] for r in rows})
        curves = {}
        for seed in seeds:
            mine = [r for r in rows if r["seed"] == seed and r["training_frames_so_far"] != ""]
            x = [int(r["training_frames_so_far"]) / 1000 for r in mine]
            y = [float(r["gain"]) for r in mine]
            axes.plot(x, y, color=colour, alpha=0.35, linewidth=1)
            last = mine[-1] if mine else None
            if last is not None:
                low, high = float(last["gain_ci95_low"]), float(last["gain_ci95_high"])
                spread = [[max(y[-1] - low, 0.0)], [max(high - y[-1], 0.0)]]
                axes.errorbar(x[-1], y[-1], yerr=spread, color=colour, capsize=3)
            curves[seed] = dict(zip(x, y, strict=True))
        common = sorted(set.intersection(*(set(c) for c in curves.values()))) if curves else []
        if common:
            mean = [np.mean([curves[s][x] for s in curves]) for x in common]
            axes.plot(common, mean, color=colour, linewidth=2.2, marker="o", label=method)
    axes.set_xlabel("training frames so far (thousands, both sides)")
    axes.set_ylabel("NashConv lower bound (return)")
    axes.set_title("exploitability per generation: seeds thin, mean thick")
    axes.legend(frameon=False)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=120)
    print(f"figure: {path}")


def collect(args: argparse.Namespace) -> int:
    runs = args.runs.resolve() / args.scale
    bounds, values, finals = [], [], {}
    for method in METHODS:
        for folder in sorted(runs.glob(f"{method}-s*")):
            if not (folder / "exploitability.csv").is_file():
                continue
            seed = int(folder.name.rpartition("-s")[2])
            done = finished(folder)
            rows = read_csv(folder / "exploitability.csv")
            frames = training_frames(folder)
            for row in rows:
                if row["source"] == "bound" or row["source"] == "fresh":
                    bounds.append(
                        {
                            "method": method,
                            "scale": args.scale,
                            "seed": seed,
                            "generation": row["generation"],
                            "training_frames_so_far": frames.get(int(row["generation"]), ""),
                            "role": row["role"],
                            "source": row["source"],
                            "frames": row["frames"],
                            "gain": row["gain"],
                            "gain_ci95_low": row["gain_ci_low"],
                            "gain_ci95_high": row["gain_ci_high"],
                            "complete": done,
                        }
                    )
            for meta_file in sorted((folder / "meta").glob("g*.json")):
                meta = json.loads(meta_file.read_text())
                share = sum(meta["adversary_mixture"].get(a, 0.0) for a in meta["anchors"])
                values.append(
                    {
                        "method": method,
                        "scale": args.scale,
                        "seed": seed,
                        "generation": meta["generation"],
                        "value": meta["value"],
                        "value_without_anchors": meta.get("value_without_anchors"),
                        "anchor_share": share,
                    }
                )
            if done:
                last = max(int(r["generation"]) for r in rows)
                for row in rows:
                    if int(row["generation"]) == last and row["source"] in ("bound", "fresh"):
                        kind = "lower bound" if row["source"] == "bound" else "fresh gain"
                        name = f"{FIGURE_ORDER.index(row['role'])} {row['role']} {kind}"
                        finals.setdefault((method, name), []).append(float(row["gain"]))
                final_meta = values[-1]
                for key, name in (("value", "value"), ("value_without_anchors", "without")):
                    if final_meta[key] is not None:
                        figure = f"3 meta value{' without anchors' if name == 'without' else ''}"
                        finals.setdefault((method, figure), []).append(float(final_meta[key]))
    final_rows = []
    for (method, figure), gains in sorted(finals.items(), key=lambda item: item[0]):
        low, high = bootstrap_mean(gains)
        final_rows.append(
            {
                "method": method,
                "scale": args.scale,
                "figure": figure.partition(" ")[2],
                "seeds": len(gains),
                "mean_over_seeds": float(np.mean(gains)),
                "mean_over_seeds_ci95_low": low,
                "mean_over_seeds_ci95_high": high,
                "per_seed": " ".join(f"{g:.3g}" for g in gains),
            }
        )
    if bounds:
        nash_conv_figure(bounds, OUT / "nash_conv.png")
    import torch  # the runs' thread setting, recorded with the figures

    torch.set_num_threads(1)
    conditions = {"conditions": f"{args.parallel} runs at a time; 1 torch, 1 numba thread each"}
    for name, rows in (
        ("nash_conv.csv", bounds),
        ("meta_values.csv", values),
        ("final.csv", final_rows),
    ):
        if rows:
            write_results(OUT / name, [{**row, **conditions} for row in rows])
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="what", required=True)
    start = sub.add_parser("run", help="start or resume the runs")
    start.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    start.add_argument("--methods", nargs="+", choices=list(METHODS), default=list(METHODS))
    start.add_argument("--parallel", type=int, default=2)
    gather = sub.add_parser("collect", help="write docs/results/selfplay/ from the runs")
    gather.add_argument("--parallel", type=int, default=2, help="how the runs were made")
    for command_parser in (start, gather):
        command_parser.add_argument("--runs", type=Path, default=ROOT / "runs" / "selfplay_trust")
        command_parser.add_argument(
            "--scale", choices=list(SCALES), default="full", help="frames (see SCALES)"
        )
    args = parser.parse_args(argv)
    return run(args) if args.what == "run" else collect(args)


if __name__ == "__main__":
    raise SystemExit(main())
