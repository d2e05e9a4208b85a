"""Scale family: one commander across swarm sizes, and what the engine costs per size.

Usage:

    python experiments/scale.py obs                  # observation size per size
    python experiments/scale.py cost [--sizes 1 64]  # ms per step, env-steps/s, memory
    python experiments/scale.py contacts             # contact search: dense vs sparse
    python experiments/scale.py transfer [--run RUN] # zero-shot: elimination, leaks, return
    ... [--families s1 s2] [--scales 1 10 100] [--json out.json] [--threads N]
        [--results docs/results/scale/PART.csv]

Sizes: `paper_s1` (100 vs 50), `envs/scale/paper_s1_x10.yaml` (1,000 vs 500),
`envs/scale/paper_s1_x100.yaml` (10,000 vs 5,000), and the same for `paper_s2` (50 vs 50,
500 vs 500, 5,000 vs 5,000); `--families flank` adds the suite's `flank` scenario at the
same three sizes (`envs/scale/flank_x10.yaml`, `flank_x100.yaml`).

* `obs`: the observation and action sizes of each scenario (they must not depend on N).
* `cost`: B environments (B = 1 and 64 by default) played from reset to the end of every
  episode under the random commander (`RandomCommander(seed=0)`), each configuration in
  a fresh subprocess so that its peak resident memory (`getrusage` high-water mark, MiB)
  is its own. Reports the mean wall-clock time of a full decision step (decode, scripted
  attackers, simulation, contacts, observation) over the episode, env-steps/s, the cost
  per unit (microseconds per unit and environment step) and the share of each engine
  phase. `--backends torch numba` measures both implementations of the step. A
  configuration the engine's memory guard refuses is reported as refused, with the
  guard's message (`--no-memory-guard` lifts it; its model is the torch backend's).
* `contacts`: one environment per size, played to its end under the random commander,
  with the torch contact search's stages timed apart: the dense mid-step distance pass
  over all (Na, Nc) pairs of each engaged environment
  (`swarm_marl.core.engagement.pairwise_sq_distances`), and the rest of the search
  (`find_contacts` minus that pass: bounding boxes, the candidate test and the sparse
  straight-line and exact substep stages). Reports pairs and contacts per engaged step,
  and how the dense stage's time grows with Na * Nc.
* `transfer`: the trained commander (`--run`, trained at 100 vs 50 on `paper_s1`), the
  heuristic and the random commander, unchanged, at every size (zero-shot), on the same
  episodes (seed 12345, the engine's default backend): elimination, leaks and return
  with bootstrap 95% intervals over episodes. Episodes per size: `--episodes 32 8 2`
  (x1, x10, x100); more at x100 need `--no-memory-guard`.

Timings are wall-clock, only comparable within one run; the result table (`--results`,
CSV, one per part) records the hardware, torch version and thread count with the command.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from result_files import ROOT, default_results, hardware, write_results

from swarm_marl.evaluation.intervals import mean_ci

SCENARIOS = {
    ("s1", 1): "paper_s1",
    ("s1", 10): str(ROOT / "envs" / "scale" / "paper_s1_x10.yaml"),
    ("s1", 100): str(ROOT / "envs" / "scale" / "paper_s1_x100.yaml"),
    ("s2", 1): "paper_s2",
    ("s2", 10): str(ROOT / "envs" / "scale" / "paper_s2_x10.yaml"),
    ("s2", 100): str(ROOT / "envs" / "scale" / "paper_s2_x100.yaml"),
    ("flank", 1): "flank",
    ("flank", 10): str(ROOT / "envs" / "scale" / "flank_x10.yaml"),
    ("flank", 100): str(ROOT / "envs" / "scale" / "flank_x100.yaml"),
}
FAMILIES = ("s1", "s2", "flank")
SEED = 12_345


def scenario_label(family: str, scale: int) -> str:
    base = family if family == "flank" else f"paper_{family}"
    return base + ("" if scale == 1 else f"_x{scale}")


def peak_rss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # Linux: KiB


# --------------------------------------------------------------------------- obs
def observation_sizes(families, scales) -> list[dict]:
    from swarm_marl import parallel_env
    from swarm_marl.engine import SwarmEngagement

    rows = []
    for family in families:
        for scale in scales:
            scenario = SCENARIOS[(family, scale)]
            engine = SwarmEngagement(scenario, num_envs=1, seed=SEED)
            observations = engine.observe()
            env = parallel_env(scenario=scenario)
            rows.append(
                {
                    "scenario": scenario_label(family, scale),
                    "units": [engine.num_commander_units, engine.num_adversary_units],
                    "observation_size": engine.observation_size,
                    "observed_shape": list(observations["commander"].shape),
                    "pettingzoo_observation_space": list(
                        env.observation_space("commander_0").shape
                    ),
                    "action_size": engine.action_size,
                }
            )
            print(json.dumps(rows[-1]), flush=True)
    return rows


# --------------------------------------------------------------------------- cost
def _cost_case(scenario: str, num_envs: int, backend: str | None) -> dict:
    """One configuration, in this process: whole episodes under the random commander."""
    from swarm_marl.config import ConfigError
    from swarm_marl.core.memory import estimate_step_bytes
    from swarm_marl.engine import SwarmEngagement
    from swarm_marl.sides import RandomCommander

    overrides = [f"backend={backend}"]
    start_rss = peak_rss_mib()
    try:
        engine = SwarmEngagement(scenario, num_envs=num_envs, seed=SEED, overrides=overrides)
    except ConfigError as exc:
        return {"refused": str(exc)}
    cfg = engine.config
    estimate = estimate_step_bytes(
        num_envs, engine.num_commander_units, engine.num_adversary_units, cfg.dynamics.substeps
    )
    commander = RandomCommander(seed=0)
    engine.step(commander(engine))  # warm-up step (first-call allocations, kernel compiles)
    engine.reset(seed=SEED)
    engine.timer.enabled = True
    engine.timer.reset()
    running = torch.ones(num_envs, dtype=torch.bool)
    step_seconds: list[float] = []
    while bool(running.any()):
        action = commander(engine)
        began = time.perf_counter()
        out = engine.step(action)
        step_seconds.append(time.perf_counter() - began)
        running &= ~(out.terminated | out.truncated)
    total = sum(step_seconds)
    steps = len(step_seconds)
    units = engine.num_commander_units + engine.num_adversary_units
    phases = dict(engine.timer.seconds)
    phases["decode, attackers and rest"] = total - sum(phases.values())
    return {
        "backend": _backend_name(engine),
        "steps": steps,
        "ms_per_step": 1e3 * total / steps,
        "max_ms_per_step": 1e3 * max(step_seconds),
        "env_steps_per_s": num_envs * steps / total,
        "us_per_unit_step": 1e6 * total / (steps * num_envs * units),
        "phase_share": {name: seconds / total for name, seconds in phases.items()},
        "peak_rss_mib": peak_rss_mib(),
        "rss_before_engine_mib": start_rss,
        "memory_guard_estimate_mib": estimate / 2**20,
        "eliminated_mean": engine.episode_totals["eliminated"].float().mean().item(),
        "threads": torch.get_num_threads(),
    }


def _backend_name(engine) -> str:
    """Which implementation ran the step (engines without a backend choice run torch)."""
    backend = getattr(engine, "backend", None)
    if backend is None:
        return "torch"
    return backend if isinstance(backend, str) else getattr(backend, "name", type(backend).__name__)


def _in_subprocess(part: str, payload: dict, threads: int | None, guard: bool = True) -> dict:
    """Run one case in a fresh interpreter, so its peak memory is its own."""
    command = [sys.executable, __file__, "_case", json.dumps({"part": part, **payload})]
    if threads:
        command += ["--threads", str(threads)]
    env = dict(os.environ)
    if not guard:
        env["SWARM_MARL_MEMORY_LIMIT_GB"] = "off"
    done = subprocess.run(command, capture_output=True, text=True, check=False, env=env)
    if done.returncode != 0:
        return {"failed": done.stderr[-2000:]}
    return json.loads(done.stdout.strip().splitlines()[-1])


def engine_cost(families, scales, sizes, backends, threads, guard) -> list[dict]:
    rows = []
    for family in families:
        for scale in scales:
            for num_envs in sizes:
                for backend in backends:
                    payload = {
                        "scenario": SCENARIOS[(family, scale)],
                        "num_envs": num_envs,
                        "backend": backend,
                    }
                    began = time.perf_counter()
                    result = _in_subprocess("cost", payload, threads, guard)
                    row = {"scenario": scenario_label(family, scale), "num_envs": num_envs}
                    row.update(requested_backend=backend, **result)
                    row["wall_s"] = time.perf_counter() - began
                    rows.append(row)
                    print(json.dumps(row), flush=True)
    return rows


# --------------------------------------------------------------------------- contacts
def _contacts_case(scenario: str) -> dict:
    """One environment to the end, the torch contact search's stages timed apart."""
    import swarm_marl.core.engagement as engagement
    from swarm_marl.engine import SwarmEngagement
    from swarm_marl.sides import RandomCommander

    record = {"dense_s": 0.0, "search_s": 0.0, "pairs": 0, "contacts": 0}
    record["engaged_steps"] = 0
    dense_pass, search = engagement.pairwise_sq_distances, engagement.find_contacts

    def timed_dense(*args, **kwargs):
        began = time.perf_counter()
        distances = dense_pass(*args, **kwargs)  # (E, Na, Nc): the engaged environments
        record["dense_s"] += time.perf_counter() - began
        record["pairs"] += distances.numel()
        record["engaged_steps"] += 1
        return distances

    def timed_search(*args, **kwargs):
        began = time.perf_counter()
        found = search(*args, **kwargs)
        record["search_s"] += time.perf_counter() - began
        record["contacts"] += found[0].numel()
        return found

    engagement.pairwise_sq_distances = timed_dense
    engagement.find_contacts = timed_search
    try:
        engine = SwarmEngagement(scenario, num_envs=1, seed=SEED, overrides=["backend=torch"])
    except Exception:  # a schema without the backend option: torch is then the only one
        engine = SwarmEngagement(scenario, num_envs=1, seed=SEED)
    commander = RandomCommander(seed=0)
    began = time.perf_counter()
    steps = 0
    while True:
        out = engine.step(commander(engine))
        steps += 1
        if bool((out.terminated | out.truncated).all()):
            break
    record["steps"] = steps
    record["episode_s"] = time.perf_counter() - began
    record["units"] = [engine.num_commander_units, engine.num_adversary_units]
    record["peak_rss_mib"] = peak_rss_mib()
    return record


def contact_search(families, scales, threads) -> list[dict]:
    rows = []
    for family in families:
        for scale in scales:
            result = _in_subprocess("contacts", {"scenario": SCENARIOS[(family, scale)]}, threads)
            row = {"scenario": scenario_label(family, scale), **result}
            engaged = max(row.get("engaged_steps", 0), 1)
            if "dense_s" in row:
                row["dense_ms_per_engaged_step"] = 1e3 * row["dense_s"] / engaged
                row["rest_ms_per_engaged_step"] = 1e3 * (row["search_s"] - row["dense_s"]) / engaged
                row["dense_ns_per_pair"] = 1e9 * row["dense_s"] / max(row["pairs"], 1)
                row["pairs_per_engaged_step"] = row["pairs"] / engaged
                row["contacts_per_engaged_step"] = row["contacts"] / engaged
                row["search_share_of_episode"] = row["search_s"] / row["episode_s"]
            rows.append(row)
            print(json.dumps(row), flush=True)
    return rows


# --------------------------------------------------------------------------- transfer
def _transfer_case(scenario: str, commander: str, episodes: int) -> dict:
    from swarm_marl.engine import SwarmEngagement
    from swarm_marl.evaluation import play_episodes
    from swarm_marl.sides import COMMANDERS

    if commander in COMMANDERS:
        agent = COMMANDERS[commander](seed=SEED)
    else:
        from swarm_marl.train import load_policy

        agent = load_policy(commander)[0]
    engine = SwarmEngagement(scenario, num_envs=episodes, seed=SEED)
    began = time.perf_counter()
    with torch.no_grad():
        figures = play_episodes(engine, agent)
    attackers = figures.num_attackers
    per_episode = {
        "elimination": (figures.eliminated / attackers).tolist(),
        "leaks": (figures.leaked / attackers).tolist(),
        "return": figures.returns.tolist(),
        "steps": figures.steps.tolist(),
    }
    return {"seconds": time.perf_counter() - began, "per_episode": per_episode}


def transfer(families, scales, run, episodes_per_scale, threads, guard) -> list[dict]:
    commanders = ["heuristic", "random"] + ([run] if run else [])
    rows = []
    for family in families:
        for scale, episodes in zip(scales, episodes_per_scale, strict=True):
            for commander in commanders:
                payload = {
                    "scenario": SCENARIOS[(family, scale)],
                    "commander": commander,
                    "episodes": episodes,
                }
                result = _in_subprocess("transfer", payload, threads, guard)
                label = "td3 (zero-shot)" if commander == run else commander
                row = {"scenario": scenario_label(family, scale), "commander": label}
                row["episodes"] = episodes
                if "per_episode" in result:
                    for metric in ("elimination", "leaks", "return"):
                        values = np.asarray(result["per_episode"][metric])
                        mean, low, high = mean_ci(values, reps=2_000, seed=0)
                        row[metric] = {"mean": mean, "ci95": [low, high]}
                    row["steps"] = float(np.mean(result["per_episode"]["steps"]))
                    row["seconds"] = result["seconds"]
                else:
                    row.update(result)
                rows.append(row)
                print(json.dumps(row), flush=True)
    return rows


# --------------------------------------------------------------------------- main
def _run_case(spec: str) -> None:
    payload = json.loads(spec)
    part = payload.pop("part")
    case = {"cost": _cost_case, "contacts": _contacts_case, "transfer": _transfer_case}[part]
    print(json.dumps(case(**payload)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("part", choices=["obs", "cost", "contacts", "transfer", "_case"])
    parser.add_argument("spec", nargs="?", help=argparse.SUPPRESS)
    parser.add_argument("--families", nargs="+", default=["s1", "s2"], choices=FAMILIES)
    parser.add_argument("--scales", nargs="+", type=int, default=[1, 10, 100])
    parser.add_argument("--sizes", nargs="+", type=int, default=[1, 64], help="batch sizes B")
    parser.add_argument(
        "--backends",
        nargs="+",
        default=["torch"],
        choices=["torch", "numba"],
        help="engine backends to measure (numba: when the engine has it)",
    )
    parser.add_argument(
        "--no-memory-guard",
        action="store_true",
        help="set SWARM_MARL_MEMORY_LIMIT_GB=off in the cases (the guard models the torch "
        "backend's dense contact stage, so it refuses numba engines that would fit)",
    )
    parser.add_argument("--run", help="trained commander (run folder or policy file)")
    parser.add_argument("--episodes", nargs="+", type=int, default=[32, 8, 2])
    parser.add_argument("--threads", type=int, help="torch CPU threads (default: torch's)")
    parser.add_argument("--json", type=Path, help="also write the rows to this file")
    parser.add_argument(
        "--results",
        type=Path,
        help="result table (CSV; default: docs/results/scale/PART.csv)",
    )
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    if args.part == "_case":
        _run_case(args.spec)
        return
    if args.part == "obs":
        rows = observation_sizes(args.families, args.scales)
    elif args.part == "cost":
        rows = engine_cost(
            args.families,
            args.scales,
            args.sizes,
            args.backends,
            args.threads,
            not args.no_memory_guard,
        )
    elif args.part == "contacts":
        rows = contact_search(args.families, args.scales, args.threads)
    else:
        episodes = args.episodes[: len(args.scales)]
        rows = transfer(
            args.families, args.scales, args.run, episodes, args.threads, not args.no_memory_guard
        )
    if args.json:
        meta = {"part": args.part, "cpu_count": os.cpu_count(), "torch": torch.__version__}
        meta["hardware"] = hardware()
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"meta": meta, "rows": rows}, indent=2) + "\n")
    write_results(args.results or default_results("scale", args.part), rows)


if __name__ == "__main__":
    main()
