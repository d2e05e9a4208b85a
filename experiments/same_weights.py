"""Does a thread-policy or synchronisation change leave training's results unchanged?

Question: the thread policy (idle OpenMP threads sleep, `OMP_WAIT_POLICY=PASSIVE`) and
the learner's device and sync changes (losses summed on the device, read once per batch)
are meant to change timing only. Trained from the same seed with the same settings, do
the code before them, right after them and the current code give the same weights?

    python experiments/same_weights.py [--commits A B ...] [--frames 12288]

Each commit is checked out in turn into one worktree (`runs/same_weights/tree`) and
trains the main job's agent (`quick`, `td3_prior`) with every setting that has moved
since stated in full, one torch and one numba thread, from seed 0, across the easy stage
into `paper_s1` (run folders kept beside the worktree). The script compares each run's
final policy weights and evaluation returns with the first commit's and writes
`docs/results/learner/same_weights.csv`: per commit, the largest absolute weight
difference, whether every tensor is bit-identical and the evaluation returns (16
episodes at each evaluation point).
"""

from __future__ import annotations

import argparse
import csv
import os
import subprocess
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from result_files import RESULTS, ROOT, write_results

BEFORE_THREADS = "a15a838^"
"""The last commit before the thread policy (a15a838) and the device/sync change (f00cb34)."""
AFTER_SYNC = "f00cb34"
SETTINGS = [
    "seed=0",
    "agent.collector.updates_per_batch=6",
    "agent.prior.pretrain_updates=200",
    "agent.prior.frames=4096",
    "agent.prior.bc_alpha=0.5",
    "agent.loss.n_step=1",
]
"""Every setting of td3_prior and quick that changed between the commits, stated."""
THREADS = {"OMP_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def _git(*arguments: str, cwd: Path = ROOT) -> str:
    done = subprocess.run(["git", *arguments], cwd=cwd, check=True, capture_output=True)
    return done.stdout.decode().strip()


def train_at(commit: str, frames: int, folder: Path) -> Path:
    """Train at `commit` (a full hash) in `folder`'s worktree, checked out at each commit
    in turn (numba's cache of unchanged kernels carries over); the run folder, kept
    where a finished training left it (`trained`; a stopped run trains again)."""
    tree, run = folder / "tree", folder / f"run-{commit[:12]}-{frames}"
    if (run / "trained").is_file():
        return run
    if not tree.is_dir():
        _git("worktree", "add", "--detach", "--force", str(tree), commit)
    _git("checkout", "--quiet", "--detach", commit, cwd=tree)
    settings = [*SETTINGS, f"total_frames={frames}"]
    flags = [item for setting in settings for item in ("--set", setting)]
    command = [sys.executable, "-m", "swarm_marl.cli", "train", "quick", "--agent", "td3_prior"]
    subprocess.run(
        [*command, "--run-dir", str(run), "--overwrite", *flags],
        cwd=tree,  # `python -m` imports swarm_marl from the working directory first
        env={**os.environ, **THREADS, "PYTHONPATH": str(tree)},
        check=True,
        stdout=subprocess.DEVNULL,
    )
    (run / "trained").touch()
    return run


def _weights(run: Path) -> dict[str, torch.Tensor]:
    """The trained actor's tensors (the policy file's `actor` entry)."""
    return torch.load(run / "policy.pt", map_location="cpu", weights_only=True)["actor"]


def _eval_returns(run: Path) -> list[float]:
    with (run / "metrics.csv").open(newline="") as handle:
        rows = [row for row in csv.DictReader(handle) if row["key"] == "eval/return"]
    return [round(float(row["value"]), 6) for row in rows]


def compare(runs: dict[tuple[str, str], Path]) -> list[dict]:
    """Each run (by commit as named and as resolved) against the first: the largest weight
    difference and the eval returns."""
    first = next(iter(runs.values()))
    reference = _weights(first)
    rows = []
    for (commit, resolved), run in runs.items():
        weights = _weights(run)
        if weights.keys() != reference.keys():
            raise SystemExit(f"{commit}: the policy's tensors differ in names from the first")
        largest = max(
            (weights[k].double() - reference[k].double()).abs().max().item() for k in reference
        )
        identical = all(torch.equal(weights[k], reference[k]) for k in reference)
        rows.append(
            {
                "commit": commit,
                "resolved": resolved[:7],
                "settings": " ".join(SETTINGS),
                "frames": int(_final_frames(run)),
                "max_abs_weight_difference": largest,
                "bit_identical": identical,
                "eval_returns": " ".join(f"{v:.3f}" for v in _eval_returns(run)),
            }
        )
    return rows


def _final_frames(run: Path) -> float:
    with (run / "metrics.csv").open(newline="") as handle:
        return max(float(row["frames"]) for row in csv.DictReader(handle))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--commits", nargs="+", default=[BEFORE_THREADS, AFTER_SYNC, "HEAD"])
    parser.add_argument("--frames", type=int, default=12_288)
    parser.add_argument("--results", type=Path, default=RESULTS / "learner")
    parser.add_argument("--runs", type=Path, default=ROOT / "runs" / "same_weights")
    args = parser.parse_args()
    runs = {}
    for commit in args.commits:  # resolved first: HEAD may move while they train
        resolved = _git("rev-parse", commit)
        print(f"training at {commit} ({resolved[:7]}) ...", flush=True)
        runs[commit, resolved] = train_at(resolved, args.frames, args.runs)
    rows = compare(runs)
    for row in rows:
        print(
            f"{row['commit']} ({row['resolved']}): largest weight difference "
            f"{row['max_abs_weight_difference']:.3g}, bit-identical {row['bit_identical']}, "
            f"eval returns {row['eval_returns']}"
        )
    torch.set_num_threads(1)  # the hardware columns name the runs' thread count
    write_results(args.results / "same_weights.csv", rows)


if __name__ == "__main__":
    main()
