"""The learner quiet and beside another job, both thread policies: `swarm-marl bench train`.

Question: with one competing CPU-bound process on the cores, how much of its quiet
update rate does each preset's learner keep under swarm_marl's thread policy (idle
OpenMP threads sleep) and under torch's default (they spin)?

    python experiments/learner_bench.py [--agents td3_prior td3] [--seconds 10]

Runs the CLI's `bench train --json` (every case in a fresh process, side by side in one
run) and writes `docs/results/learner/bench_train.csv`, one row per preset, policy and
condition. Run it with nothing else on the machine.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

from result_files import default_results, write_results

CONDITIONS = "quiet machine otherwise; contended: one CPU-bound process beside the learner"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agents", nargs="+", default=["td3_prior", "td3"])
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--out", default=str(default_results("learner", "bench_train")))
    args = parser.parse_args()
    command = [sys.executable, "-m", "swarm_marl.cli", "bench", "train", "--json"]
    command += ["--agents", *args.agents, "--seconds", str(args.seconds), "--device", args.device]
    summary = json.loads(subprocess.run(command, check=True, capture_output=True, text=True).stdout)
    rows = []
    for agent, entry in summary.items():
        for policy, part in (("passive", entry), ("torch", entry.get("torch_default", {}))):
            for condition in ("quiet", "contended"):
                if condition not in part:
                    continue
                figures = part[condition]
                quiet = part.get("quiet", figures)["updates_per_s"]
                rows.append(
                    {
                        "agent": agent,
                        "thread_policy": policy,
                        "condition": condition,
                        "updates_per_s": round(figures["updates_per_s"], 2),
                        "samples_per_s": round(figures["samples_per_s"]),
                        "ms_per_update": round(figures["ms_per_update"], 1),
                        "of_quiet": round(figures["updates_per_s"] / quiet, 2),
                        "env_frames_per_s": round(figures["env_frames_per_s"]),
                        "batch_size": figures["batch_size"],
                        "device": figures["device"],
                        "conditions": CONDITIONS,
                    }
                )
    write_results(Path(args.out), rows)


if __name__ == "__main__":
    main()
