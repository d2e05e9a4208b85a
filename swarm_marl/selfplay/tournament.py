"""Round-robin tournaments: every commander against every adversary (learned and scripted).

Entrants are policy files, training run folders (their `policy.pt`) or self-play run
folders (every snapshot in `pool/commander` and `pool/adversary`); each policy file
says which side it plays. Scripted strategies join as adversaries. Each pairing is a
`payoff` job (one batched engine, environments 0..N-1 of the seed), so results are
deterministic on a CPU and a rerun into the same `--out` only plays missing pairings.

Output folder: `payoff.csv`, `payoff.png`, `ratings.json` (Bradley–Terry, as in the
self-play loop), `entrants.json` (name -> spec) and `jobs/*.json`.

Where the pairings run: `executor` runs one job at a time (default: here); `job_map` takes
every missing pairing at once (e.g. `swarm_marl.selfplay.ray_jobs.RayJobMap`). From the CLI,
`--set executor=ray` (and `--set ray.address=...`, `--set ray.payoff_cpus=...`) are taken
out of the scenario overrides and select the Ray executor (`split_execution_overrides`).
Entries are recorded as they complete; `payoff.csv` ends in the plan's order either way.
"""

from __future__ import annotations

import contextlib
import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from swarm_marl.adversaries import available_strategies
from swarm_marl.cluster import ray_runtime
from swarm_marl.config.loading import ConfigError, apply_overrides, validate_config
from swarm_marl.core.sides import SIDES
from swarm_marl.files import atomic_write_text
from swarm_marl.selfplay import jobs
from swarm_marl.selfplay.config import ExecutionConfig
from swarm_marl.selfplay.meta_game import ratings_from_table
from swarm_marl.selfplay.paths import anchor_name, entry_stem, is_anchor
from swarm_marl.selfplay.payoff import PayoffEntry, PayoffTable, in_plan_order
from swarm_marl.selfplay.plots import payoff_heatmap
from swarm_marl.selfplay.ray_jobs import RayJobMap
from swarm_marl.sides.policy_files import load_policy_file


@dataclass(frozen=True)
class Entrant:
    name: str
    side: str  # "commander" | "adversary"
    spec: str  # driver spec


def _policy_files(path: Path) -> list[tuple[Path, str]]:
    """(file, label) for every policy an argument names."""
    if path.is_dir() and (path / "pool").is_dir():
        return [
            (file, f"{path.name}/{role}/{file.stem}")
            for role in SIDES
            for file in sorted((path / "pool" / role).glob("*.pt"))
        ]
    if path.is_dir():
        return [(path / "policy.pt", path.name)]
    if path.is_file():
        return [(path, path.stem)]
    raise ConfigError(f"tournament: {path} is neither a policy file nor a run folder")


def gather_entrants(paths: Sequence[str | Path], scripted: Sequence[str]) -> list[Entrant]:
    """Entrants from paths (side read from each policy file) and scripted strategy names."""
    entrants: list[Entrant] = []
    seen: set[str] = set()
    for argument in paths:
        for file, label in _policy_files(Path(argument)):
            side = load_policy_file(file)["side"]
            name, suffix = label, 2
            while name in seen:
                name, suffix = f"{label}-{suffix}", suffix + 1
            seen.add(name)
            entrants.append(Entrant(name, side, f"policy:{file}"))
    known = available_strategies()
    for strategy in scripted:
        if strategy not in known:
            raise ConfigError(
                f"--scripted: unknown strategy {strategy!r}; available: {', '.join(known)}"
            )
        entrants.append(Entrant(anchor_name(strategy), "adversary", anchor_name(strategy)))
    return entrants


EXECUTION_KEYS = ("executor", "ray")


def split_execution_overrides(
    overrides: Sequence[str],
) -> tuple[list[str], ExecutionConfig]:
    """`executor=...` and `ray.*=...` overrides apart from the scenario overrides."""
    scenario, execution = [], []
    for text in overrides:
        key = text.partition("=")[0].strip()
        (execution if key.split(".")[0] in EXECUTION_KEYS else scenario).append(text)
    data = apply_overrides({}, execution, ExecutionConfig)
    return scenario, validate_config(ExecutionConfig, data, "tournament --set")


def run_tournament(
    entrants: Sequence[Entrant],
    out_dir: str | Path,
    *,
    scenario: str = "paper_s1",
    overrides: Sequence[str] = (),
    episodes: int = 32,
    seed: int = 12_345,
    executor: jobs.Executor | None = None,
    job_map: jobs.JobMap | None = None,
    on_entry: Callable[[PayoffEntry], None] | None = None,
    win_scale: float = 5.0,
) -> PayoffTable:
    """Play every commander against every adversary; write the payoff files to `out_dir`.

    `overrides` may hold `executor=ray` and `ray.*` settings (see the module docstring).
    """
    overrides, execution = split_execution_overrides(overrides)
    runtime = contextlib.nullcontext()
    if job_map is None and executor is None and execution.executor == "ray":
        runtime = ray_runtime(execution.ray, "executor=ray")
        job_map = RayJobMap(execution.ray)
    commanders = [e for e in entrants if e.side == "commander"]
    adversaries = [e for e in entrants if e.side == "adversary"]
    if not commanders or not adversaries:
        raise ConfigError(
            f"tournament: need at least one commander and one adversary, got "
            f"{len(commanders)} commander(s) and {len(adversaries)} adversary(ies) "
            "(add attackers with --scripted all)"
        )
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    table = PayoffTable.load(out) if (out / "payoff.csv").is_file() else PayoffTable(out)
    atomic_write_text(
        out / "entrants.json",
        json.dumps({e.name: {"side": e.side, "spec": e.spec} for e in entrants}, indent=2) + "\n",
    )
    specs = {e.name: e.spec for e in entrants}
    run = executor or jobs.run_job
    c_names, a_names = [e.name for e in commanders], [e.name for e in adversaries]
    missing = table.missing(c_names, a_names)
    planned = []
    for commander, adversary in missing:
        stem = entry_stem(commander, adversary)
        planned.append(
            jobs.payoff_job(
                f"payoff/{commander}|{adversary}",
                commander=commander,
                adversary=adversary,
                commander_spec=specs[commander],
                adversary_spec=specs[adversary],
                scenario=scenario,
                overrides=list(overrides),
                episodes=episodes,
                seed=seed,
                output=out / "jobs" / f"{stem}.json",
            )
        )
    completed = job_map(planned) if job_map else ((job, run(job)) for job in planned)
    with runtime:
        for _, output in completed:
            entry = jobs.read_entry(output)
            table.add(entry)  # as each completes: a rerun plays only what is missing
            if on_entry is not None:
                on_entry(entry)
    table = in_plan_order(table, missing)
    learned = [n for n in a_names if not is_anchor(n)]
    anchors = [n for n in a_names if is_anchor(n)]
    payoff_heatmap(table, c_names, learned, out / "payoff.png", adversary_anchors=anchors)
    ratings = ratings_from_table(table, c_names, a_names, win_scale=win_scale)
    atomic_write_text(out / "ratings.json", json.dumps(ratings, indent=2) + "\n")
    return table


__all__ = ["Entrant", "gather_entrants", "run_tournament", "split_execution_overrides"]
