"""Ray benchmark: collectors and self-play jobs side by side, in one run.

Usage:

    python experiments/ray_bench.py [--envs-per-worker 32] [--steps 8] [--batches 6]
        [--payoff-entries 6] [--episodes 16] [--br-frames 1024] [--json out.json]
        [--results docs/results/ray_bench/ray_bench.csv]

Measures, on `paper_s1` (100 vs 50 units) with the `td3_small` actor plus exploration:

1. frames/s of three collectors with the same number of environments per batch:
   `direct` (one `Collector`, all environments in this process, with the process's torch
   threads and with one), `process` (2 worker processes) and `ray` (`RayCollector`, 2 Ray
   actors; also 1 actor, for the per-worker cost), workers on one thread each, each batch
   followed by `update_policy_weights_()` as in training; the first batch (worker
   start-up) is timed apart;
2. payoff entries/s of the local executor and the Ray executor (`RayJobMap`, 2 workers,
   first with fresh workers, then warm) on the same jobs (a commander policy against
   scripted attackers), that their entries are equal, and the per-task overhead (jobs of
   almost no work);
3. what crosses the network: policy weights (small and paper network), one collector
   batch, a payoff job's input and result, a best-response job's input and returned
   run folder (with its replay file), per file.

It prints one table per part; `--json` also writes the figures to a file, and the result
table (`--results`, CSV: one figure per row) records them with the hardware and the
command.
"""

from __future__ import annotations

import argparse
import functools
import io
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import torch
from tensordict.nn import TensorDictSequential

sys.path.insert(0, str(Path(__file__).resolve().parent))
from result_files import default_results, hardware, write_results

from swarm_marl import cluster
from swarm_marl.adversaries import available_strategies
from swarm_marl.cluster import RayConfig
from swarm_marl.selfplay import jobs
from swarm_marl.selfplay.config import JobsRayConfig
from swarm_marl.selfplay.ray_jobs import RayJobMap, stage_job
from swarm_marl.sides import save_policy
from swarm_marl.train import builders, load_run_config
from swarm_marl.train.checkpoint import load_replay


def nbytes(tensordict) -> int:
    return sum(t.numel() * t.element_size() for t in tensordict.values(True, True))


def one_thread_worker_env(*args, **kwargs):
    """A process collector worker's env on one thread, as a Ray collector actor runs."""
    cluster.use_threads(1)
    return builders.make_env(*args, **kwargs)


def collector_fps(
    backend: str, workers: int, envs: int, steps: int, batches: int, threads: int | None = None
) -> dict:
    """frames/s of one collector backend, `workers` x `envs` environments per batch;
    `threads`: torch threads of this process for the row (None: as it is)."""
    before = torch.get_num_threads()
    if threads is not None:
        cluster.use_threads(threads)
    try:
        return _collector_fps(backend, workers, envs, steps, batches)
    finally:
        cluster.use_threads(before)


def _collector_fps(backend: str, workers: int, envs: int, steps: int, batches: int) -> dict:
    total_envs = workers * envs
    overrides = [
        f"collector.backend={backend}",
        f"collector.num_workers={workers}",
        f"collector.num_envs={envs if backend != 'direct' else total_envs}",
        f"collector.frames_per_batch={total_envs * steps}",
        "collector.init_random_frames=0",
    ]
    config = load_run_config("s1_only", "td3_small", overrides)
    agent, stage = config.agent, config.curriculum.stages[0]
    torch.manual_seed(0)
    env = builders.make_env(stage, agent.collector.num_envs, seed=0)
    actor = builders.make_actor(agent, builders.stage_scenario_config(stage))
    policy = TensorDictSequential(actor, builders.make_exploration(agent, env))
    start = time.perf_counter()
    collector = builders.make_collector(
        agent,
        env,
        policy,
        total_frames=(batches + 1) * total_envs * steps,
        make_env_fn=functools.partial(one_thread_worker_env, stage, envs, "cpu", 0),
        ray=RayConfig(),
    )
    iterator = iter(collector)
    batch = next(iterator)
    first = time.perf_counter() - start
    frames, push, tick = 0, 0.0, time.perf_counter()
    for batch in iterator:
        frames += batch.numel()
        t = time.perf_counter()
        collector.update_policy_weights_()
        push += time.perf_counter() - t
    elapsed = time.perf_counter() - tick
    collector.shutdown()
    return {
        "backend": backend,
        "workers": workers if backend != "direct" else 1,
        "envs_per_batch": total_envs,
        "frames": frames,
        "seconds": elapsed,
        "fps": frames / elapsed,
        "first_batch_s": first,
        "weight_push_ms": 1e3 * push / batches,
        "batch_bytes": nbytes(batch),
        "batch_frames": batch.numel(),
    }


def commander_policy(folder: Path, network: str = "td3_small") -> Path:
    config = load_run_config("s1_only", network, [])
    scenario = builders.stage_scenario_config(config.curriculum.stages[0])
    torch.manual_seed(0)
    actor = builders.make_actor(config.agent, scenario)
    return save_policy(
        folder / f"commander-{network}.pt",
        actor.module.state_dict(),
        config.agent.model_dump(),
        scenario.model_dump(),
    )


def payoff_jobs(
    policy: Path, folder: Path, count: int, episodes: int, overrides: list[str] = ()
) -> list[jobs.Job]:
    strategies = (list(available_strategies()) * count)[:count]
    return [
        jobs.payoff_job(
            f"payoff/c|{strategy}#{index}",
            commander="commander",
            adversary=f"scripted:{strategy}",
            commander_spec=f"policy:{policy}",
            adversary_spec=f"scripted:{strategy}",
            scenario="paper_s1",
            overrides=list(overrides),
            episodes=episodes,
            seed=12_345 + index,
            output=folder / f"{index:02d}-{strategy}.json",
        )
        for index, strategy in enumerate(strategies)
    ]


def time_payoffs(policy: Path, root: Path, count: int, episodes: int, overrides=()) -> dict:
    """Local, then Ray cold (fresh workers) and warm (the same workers again)."""
    out: dict = {"entries": count, "episodes": episodes}
    entries = {}
    threads = torch.get_num_threads()
    for label in ("local", "local_1_thread", "ray_cold", "ray_warm"):
        planned = payoff_jobs(policy, root / label, count, episodes, overrides)
        tick = time.perf_counter()
        if label.startswith("local"):
            cluster.use_threads(1 if label == "local_1_thread" else threads)
            results = [(job, jobs.run_job(job)) for job in planned]
            cluster.use_threads(threads)
        else:
            job_map = RayJobMap(JobsRayConfig())
            results = list(job_map(planned))
            out["sent_bytes_per_job"] = sum(job_map.transfers.sent.values()) / count
            out["received_bytes_per_job"] = sum(job_map.transfers.received.values()) / count
        seconds = time.perf_counter() - tick
        by_name = {job.name: jobs.read_entry(output) for job, output in results}
        entries[label] = [by_name[job.name] for job in planned]
        out[f"{label}_s"] = seconds
        out[f"{label}_entries_per_s"] = count / seconds
    out["equal"] = all(entries[label] == entries["local"] for label in entries)
    return out


def best_response_job(policy: Path, folder: Path, frames: int) -> jobs.Job:
    pool = folder / "pool"
    pool.mkdir(parents=True, exist_ok=True)
    (pool / "g000.pt").write_bytes(policy.read_bytes())
    overrides = [
        f"total_frames={frames}",
        f"eval_every_frames={frames}",
        "eval_episodes=2",
        f"checkpoint_every_frames={frames}",
        "side=adversary",
        f"opponent=pool:{pool}",
    ]
    config = load_run_config("s1_only", "td3_small", overrides)
    return jobs.best_response_job(
        "br/adversary",
        run_config=config.model_dump(),
        run_dir=folder / "br",
        pool_folder=pool,
        mixture={"g000.pt": 1.0},
        seed=0,
    )


def result_rows(report: dict, labels: list[str]) -> list[dict]:
    """The report as table rows: part, setting, measure, value and unit."""
    rows = []

    def add(part, setting, measure, value, unit):
        rows.append(
            {"part": part, "setting": setting, "measure": measure, "value": value, "unit": unit}
        )

    add("ray", "local instance", "start", report["ray_start_s"], "s")
    rounds = report["collectors"]
    for index, label in enumerate(labels):
        runs = [r[index] for r in rounds]
        setting = f"{label}, {runs[0]['workers']} worker(s), {runs[0]['envs_per_batch']} envs"
        fps = [run["fps"] for run in runs]
        add(
            "collector",
            setting,
            f"frames/s, median of {len(runs)} rounds",
            statistics.median(fps),
            "frames/s",
        )
        add("collector", setting, "frames/s, lowest round", min(fps), "frames/s")
        add("collector", setting, "frames/s, highest round", max(fps), "frames/s")
        add(
            "collector",
            setting,
            "first batch",
            statistics.median(run["first_batch_s"] for run in runs),
            "s",
        )
        add(
            "collector",
            setting,
            "weight push",
            statistics.median(run["weight_push_ms"] for run in runs),
            "ms",
        )
    for part in ("payoff", "task_overhead"):
        figures = report[part]
        setting = f"{figures['entries']} entries of {figures['episodes']} episodes"
        for label in ("local", "local_1_thread", "ray_cold", "ray_warm"):
            add(part, setting, f"{label} entries/s", figures[f"{label}_entries_per_s"], "entries/s")
        add(part, setting, "entries equal", figures["equal"], "")
        add(part, setting, "sent per job", figures["sent_bytes_per_job"], "bytes")
        add(part, setting, "received per job", figures["received_bytes_per_job"], "bytes")
    for network, size in report["weights_bytes"].items():
        add("transfer", f"policy weights, {network}", "file size", size, "bytes")
    best = report["best_response"]
    setting = f"best response, {best['frames']} frames on Ray"
    add("best_response", setting, "wall time", best["seconds"], "s")
    add("best_response", setting, "sent", best["sent_bytes"], "bytes")
    add("best_response", setting, "received", best["received_bytes"], "bytes")
    add("best_response", setting, "replay file, filled part", best["replay_filled_bytes"], "bytes")
    for name, size in best["files"].items():
        add("best_response", setting, f"returned file {name}", size, "bytes")
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs-per-worker", type=int, default=32)
    parser.add_argument("--steps", type=int, default=8, help="steps per env per batch")
    parser.add_argument("--batches", type=int, default=6, help="timed batches per collector")
    parser.add_argument("--rounds", type=int, default=3, help="alternating collector rounds")
    parser.add_argument("--payoff-entries", type=int, default=6)
    parser.add_argument("--episodes", type=int, default=16, help="episodes per payoff entry")
    parser.add_argument("--br-frames", type=int, default=1024)
    parser.add_argument(
        "--worker-niceness",
        type=int,
        default=0,
        help="Ray workers' niceness (Ray's own default is 15: on a busy machine its workers "
        "then yield to every other process, the driver and the process collector included)",
    )
    parser.add_argument("--json", default=None)
    parser.add_argument(
        "--results",
        type=Path,
        default=default_results("ray_bench"),
        help="result table (CSV; default: %(default)s)",
    )
    args = parser.parse_args()
    report: dict = {"cpus": os.cpu_count(), "torch_threads": torch.get_num_threads()}
    report["hardware"] = hardware()
    print(f"{os.cpu_count()} CPUs, torch {torch.__version__}, {torch.get_num_threads()} threads")

    tick = time.perf_counter()
    ray = cluster.require_ray("bench")
    ray.init(  # one local instance for every Ray row, as cluster.connect starts it
        num_cpus=os.cpu_count(),
        include_dashboard=False,
        log_to_driver=False,
        _system_config={"worker_niceness": args.worker_niceness},
    )
    report["ray_start_s"] = time.perf_counter() - tick
    report["worker_niceness"] = args.worker_niceness
    print(
        f"local Ray instance started in {report['ray_start_s']:.1f} s "
        f"(worker niceness {args.worker_niceness})"
    )

    threads = torch.get_num_threads()
    setups = (  # (label, backend, workers, threads of this process)
        (f"direct, {threads} threads", "direct", 2, threads),
        ("direct, 1 thread", "direct", 2, 1),
        ("process", "process", 2, None),
        ("ray", "ray", 1, None),
        ("ray", "ray", 2, None),
    )
    rounds = [  # alternating rounds: load drifts on a shared machine
        [
            collector_fps(b, w, args.envs_per_worker, args.steps, args.batches, t)
            for _, b, w, t in setups
        ]
        for _ in range(args.rounds)
    ]
    report["collectors"] = rounds
    print(
        f"\ncollector          workers  envs/batch  frames/s: median [min-max] of {args.rounds} "
        "rounds   first batch   weight push"
    )
    print("(process and Ray workers: one thread each)")
    for index, (label, *_) in enumerate(setups):
        runs = [r[index] for r in rounds]
        fps = sorted(run["fps"] for run in runs)
        median = statistics.median(fps)
        first = statistics.median(run["first_batch_s"] for run in runs)
        push = statistics.median(run["weight_push_ms"] for run in runs)
        print(
            f"{label:<18} {runs[0]['workers']:>7}  {runs[0]['envs_per_batch']:>10}  "
            f"{median:>8,.0f} [{fps[0]:,.0f}-{fps[-1]:,.0f}]{'':>20}{first:>6.1f} s  "
            f"{push:>8.1f} ms"
        )
    rows = rounds[-1]
    batch = rows[-1]
    print(
        f"one batch: {batch['batch_bytes'] / 2**20:.2f} MiB for {batch['batch_frames']} frames "
        f"({batch['batch_bytes'] / batch['batch_frames']:,.0f} bytes/frame)"
    )

    with tempfile.TemporaryDirectory() as folder:
        root = Path(folder)
        policy = commander_policy(root)
        paper = commander_policy(root, "td3")
        report["weights_bytes"] = {"td3_small": policy.stat().st_size, "td3": paper.stat().st_size}
        payoff = report["payoff"] = time_payoffs(policy, root, args.payoff_entries, args.episodes)
        print(
            f"\npayoff entries ({args.episodes} episodes of paper_s1 each, entries equal: "
            f"{payoff['equal']}):"
        )
        for label in ("local", "local_1_thread", "ray_cold", "ray_warm"):
            print(
                f"  {label:<15} {payoff[f'{label}_entries_per_s']:.2f} entries/s "
                f"({payoff[f'{label}_s']:.1f} s)"
            )
        print(
            f"  a payoff job sends {payoff['sent_bytes_per_job'] / 1024:.1f} KiB (first use of "
            f"the policy file in a batch; then 0) and returns "
            f"{payoff['received_bytes_per_job']:.0f} bytes"
        )
        tiny = ["commander.spawn.0.count=12", "adversary.spawn.0.count=6", "max_cycles=2"]
        overhead = report["task_overhead"] = time_payoffs(policy, root / "tiny", 8, 1, tiny)
        local_each = overhead["local_1_thread_s"] / 8
        per_task = overhead["ray_warm_s"] / 8 * 2 - local_each  # 2 at a time
        print(
            f"near-empty jobs (1 episode of 2 steps, x8): local (1 thread) {local_each * 1e3:.0f}"
            f" ms each, Ray warm {overhead['ray_warm_s'] / 8 * 1e3:.0f} ms each with 2 at a time "
            f"(about {per_task * 1e3:.0f} ms of task overhead per job and worker)"
        )

        br = best_response_job(policy, root / "brrun", args.br_frames)
        staged = stage_job(br)
        tick = time.perf_counter()
        br_map = RayJobMap(JobsRayConfig())
        ((_, output),) = list(br_map([br]))
        br_s = time.perf_counter() - tick
        files = {p.name: p.stat().st_size for p in sorted(Path(output).rglob("*")) if p.is_file()}
        report["best_response"] = {
            "frames": args.br_frames,
            "seconds": br_s,
            "sent_bytes": staged.input_bytes,
            "received_bytes": br_map.transfers.received["br/adversary"],
            "files": files,
        }
        print(
            f"\nbest response ({args.br_frames} frames) on Ray: {br_s:.1f} s; sent "
            f"{staged.input_bytes / 1024:.0f} KiB, received "
            f"{br_map.transfers.received['br/adversary'] / 2**20:.2f} MiB:"
        )
        for name, size in files.items():
            print(f"  {name:<32} {size / 1024:>9.1f} KiB")
        replay = next(Path(output).glob("replay-*.pt"))
        buffer = io.BytesIO()
        torch.save(load_replay(replay).clone().to_dict(), buffer)  # the filled part only
        report["best_response"]["replay_filled_bytes"] = buffer.tell()
        print(
            f"  (the replay file holds the whole preallocated buffer: its filled part alone is "
            f"{buffer.tell() / 2**20:.2f} MiB, {buffer.tell() / args.br_frames:,.0f} bytes/frame)"
        )
        print(
            f"policy weights: td3_small {policy.stat().st_size / 1024:.0f} KiB, "
            f"td3 (paper network) {paper.stat().st_size / 2**20:.2f} MiB"
        )
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=2) + "\n")
    write_results(args.results, result_rows(report, [label for label, *_ in setups]))


if __name__ == "__main__":
    main()
