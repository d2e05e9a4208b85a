"""Round-robin tournaments: every commander against every adversary (learned and scripted).

Entrants are policy files, training run folders (their `policy.pt`) or self-play run
folders (every snapshot in `pool/commander` and `pool/adversary`); each policy file
says which side it plays. Scripted strategies join as adversaries. Each pairing is a
`payoff` job (one batched engine, environments 0..N-1 of the seed), so results are
deterministic on a CPU and a rerun into the same `--out` only plays missing pairings.

Settings (`resolve_settings`): a self-play run folder among the entrants supplies its
evaluation settings, so a tournament of a run plays its pairings as the run's
`payoff.csv` did: `scenario` with `scenario_overrides`, `payoff_episodes` and
`eval_seed` from its `config.yaml`. Explicit values win: `--episodes`, `--seed`;
`--scenario` replaces the run's scenario *and* its `scenario_overrides` (they were
written for that scenario); `--set` overrides apply after the run's (the same key:
`--set` wins). Several runs must agree on every setting not given explicitly (else one
error naming the settings and the runs). Without a self-play run: `paper_s1`, 32
episodes, seed 12345. `settings.json` records what the pairings were played with; a
rerun into the same folder with other settings is refused, so a table never mixes them.

Output folder (`OUTPUT_FILES`): `payoff.csv`, `payoff.png`, `ratings.json`
(Bradley–Terry, as in the self-play loop, with 95% Laplace intervals, see
`tournament_ratings`), `entrants.json` (name -> spec), `settings.json` and `jobs/*.json`.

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
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from swarm_marl.adversaries import available_strategies
from swarm_marl.cluster import ray_runtime
from swarm_marl.config.loading import ConfigError, apply_overrides, read_yaml, validate_config
from swarm_marl.core.sides import SIDES
from swarm_marl.evaluation.tables import TextTable, text_table
from swarm_marl.files import atomic_write_text
from swarm_marl.selfplay import jobs
from swarm_marl.selfplay.config import ExecutionConfig, SelfPlayConfig
from swarm_marl.selfplay.paths import anchor_name, entry_stem, is_anchor
from swarm_marl.selfplay.payoff import PayoffEntry, PayoffTable, in_plan_order
from swarm_marl.selfplay.plots import payoff_heatmap
from swarm_marl.selfplay.ratings import bipartite_posterior
from swarm_marl.selfplay.ray_jobs import RayJobMap
from swarm_marl.selfplay.solvers import win_probabilities
from swarm_marl.sides.policy_files import load_policy_file

DEFAULT_SCENARIO = "paper_s1"
DEFAULT_EPISODES = 32
DEFAULT_SEED = 12_345
SETTINGS_FILE = "settings.json"
OUTPUT_FILES: dict[str, str] = {
    "payoff.csv": "one row per pairing, returns from the commander's side",
    "payoff.png": "heatmap of the mean returns",
    "ratings.json": "Bradley–Terry ratings (Elo scale) with 95% intervals",
    "entrants.json": "entrant name -> side and driver spec",
    SETTINGS_FILE: "scenario, overrides, episodes and seed of the pairings",
    "jobs/": "one payoff job output (JSON) per pairing",
}
"""Everything a tournament writes into its output folder, and what each holds."""
INTERVAL_LEVEL = 0.95
INTERVAL_METHOD = (
    "Laplace: rating ± 1.96 standard errors, from the inverse negative Hessian of the "
    "Bradley–Terry log-posterior at its maximum (each episode a game at the entry's win "
    "probability); ratings and intervals are relative to the mean over all entrants"
)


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


@dataclass(frozen=True)
class RunSettings:
    """How a self-play run evaluated its payoff entries (from its `config.yaml`)."""

    scenario: str
    scenario_overrides: tuple[str, ...]
    payoff_episodes: int
    eval_seed: int
    win_scale: float = 5.0
    win_reference: float = 0.0


RUN_FIELDS = (
    "scenario",
    "scenario_overrides",
    "payoff_episodes",
    "eval_seed",
    "win_scale",
    "win_reference",
)
"""What a tournament takes from a self-play run: how its entries were played, and the
return scale of its ratings."""


def selfplay_run_settings(path: str | Path) -> RunSettings | None:
    """The evaluation settings of a self-play run folder (None for anything else).

    Only those fields of `config.yaml` are read and checked, so a run whose other
    settings no longer validate here (a moved `initial_commander`) still supplies them.
    """
    folder = Path(path)
    config_file = folder / "config.yaml"
    if not ((folder / "pool").is_dir() and config_file.is_file()):
        return None
    data = read_yaml(config_file)
    if data.get("kind") != "selfplay":
        return None
    config = validate_config(
        SelfPlayConfig, {key: data[key] for key in RUN_FIELDS if key in data}, str(config_file)
    )
    return RunSettings(
        config.scenario,
        tuple(config.scenario_overrides),
        config.payoff_episodes,
        config.eval_seed,
        config.win_scale,
        config.win_reference,
    )


@dataclass(frozen=True)
class TournamentSettings:
    """What the pairings are played with, and where each setting came from."""

    scenario: str
    overrides: tuple[str, ...]
    """Scenario overrides (the run's, then `--set`'s)."""
    episodes: int
    seed: int
    sources: dict[str, str] = field(default_factory=dict)
    """Setting -> its origin (`run <folder>`, `--seed`, `default`, ...)."""
    execution: tuple[str, ...] = ()
    """`executor=...` / `ray.*=...` overrides (where the pairings run, not what they are)."""
    win_scale: float = 5.0
    """Ratings: the commander-return gap that makes odds e:1 (the run's, else 5)."""
    win_reference: float = 0.0
    """Ratings: the commander return counted as an even match (the run's, else 0)."""

    def record(self) -> dict[str, Any]:
        """`settings.json`: the values that decide a pairing's result."""
        return {
            "scenario": self.scenario,
            "overrides": list(self.overrides),
            "episodes": self.episodes,
            "seed": self.seed,
        }

    def describe(self) -> str:
        """One line: every setting with its origin in brackets."""
        overrides = " ".join(self.overrides) if self.overrides else "none"
        source = self.sources.get
        return (
            f"settings: scenario {self.scenario} [{source('scenario', '?')}], "
            f"overrides {overrides} [{source('overrides', '?')}], "
            f"{self.episodes} episodes [{source('episodes', '?')}], "
            f"seed {self.seed} [{source('seed', '?')}]"
        )


def _runs_label(labels: Sequence[str]) -> str:
    return ("run " if len(labels) == 1 else "runs ") + ", ".join(labels)


def resolve_settings(
    paths: Sequence[str | Path],
    *,
    scenario: str | None = None,
    overrides: Sequence[str] = (),
    episodes: int | None = None,
    seed: int | None = None,
) -> TournamentSettings:
    """The settings of a tournament of `paths`: explicit values, else the self-play runs'
    (which must agree), else the defaults. See the module docstring for the rules."""
    runs = {str(p): s for p in paths if (s := selfplay_run_settings(p)) is not None}
    extra, execution = _partition(overrides)
    label = _runs_label(list(runs))
    conflicts: list[str] = []
    sources: dict[str, str] = {}

    def pick(name: str, run_field: str, given: Any, flag: str, default: Any) -> Any:
        """`given` if set, else the runs' common value (a conflict noted), else `default`."""
        if given is not None:
            sources[name] = flag
            return given
        if not runs:
            sources[name] = "default"
            return default
        sources[name] = label
        values = {run: getattr(settings, run_field) for run, settings in runs.items()}
        if len(set(values.values())) > 1:
            shown = ", ".join(
                f"{run}: {' '.join(v) or 'none' if isinstance(v, tuple) else v}"
                for run, v in values.items()
            )
            conflicts.append(f"{run_field} ({shown}; give {flag})")
        return next(iter(values.values()))

    chosen_scenario = pick("scenario", "scenario", scenario, "--scenario", DEFAULT_SCENARIO)
    # The run's overrides were written for its scenario: `--scenario` replaces both.
    given = () if scenario is not None else None
    base = pick("overrides", "scenario_overrides", given, "--scenario and --set", ())
    if scenario is not None and not extra:
        sources["overrides"] = "--scenario: the run's are for its scenario" if runs else "default"
    elif extra:
        sources["overrides"] = f"{sources['overrides']} + --set" if base else "--set"
    chosen_episodes = pick("episodes", "payoff_episodes", episodes, "--episodes", DEFAULT_EPISODES)
    chosen_seed = pick("seed", "eval_seed", seed, "--seed", DEFAULT_SEED)
    # The ratings' return scale: the runs' (which must agree), else the loop's default.
    win_scale = pick("win_scale", "win_scale", None, "no flag: one run at a time", 5.0)
    win_reference = pick("win_reference", "win_reference", None, "no flag: one run at a time", 0.0)
    for name in ("win_scale", "win_reference"):  # not a pairing setting
        sources.pop(name)
    if conflicts:
        raise ConfigError("tournament: the self-play runs differ in " + "; ".join(conflicts))
    return TournamentSettings(
        chosen_scenario,
        (*base, *extra),
        int(chosen_episodes),
        int(chosen_seed),
        sources,
        tuple(execution),
        float(win_scale),
        float(win_reference),
    )


EXECUTION_KEYS = ("executor", "ray")


def _partition(overrides: Sequence[str]) -> tuple[list[str], list[str]]:
    """(scenario overrides, `executor` / `ray.*` overrides), unparsed."""
    scenario, execution = [], []
    for text in overrides:
        key = text.partition("=")[0].strip()
        (execution if key.split(".")[0] in EXECUTION_KEYS else scenario).append(text)
    return scenario, execution


def split_execution_overrides(
    overrides: Sequence[str],
) -> tuple[list[str], ExecutionConfig]:
    """`executor=...` and `ray.*=...` overrides apart from the scenario overrides."""
    scenario, execution = _partition(overrides)
    data = apply_overrides({}, execution, ExecutionConfig)
    return scenario, validate_config(ExecutionConfig, data, "tournament --set")


def _check_settings(out: Path, record: dict[str, Any]) -> None:
    """Refuse to add pairings to a folder played with other settings."""
    path = out / SETTINGS_FILE
    if path.is_file():
        recorded = json.loads(path.read_text())
        changed = [
            f"{key} {recorded.get(key)!r} there, {value!r} now"
            for key, value in record.items()
            if recorded.get(key) != value
        ]
        if changed:
            raise ConfigError(
                f"tournament: {out} holds pairings played with other settings "
                f"({'; '.join(changed)}; see {path}): give another --out or remove it"
            )
    elif (out / "payoff.csv").is_file():
        raise ConfigError(
            f"tournament: {out / 'payoff.csv'} has no {SETTINGS_FILE} beside it (not written "
            "by this tournament version), so its pairings may use other settings: give "
            "another --out or remove it"
        )


def run_tournament(
    entrants: Sequence[Entrant],
    out_dir: str | Path,
    *,
    scenario: str = DEFAULT_SCENARIO,
    overrides: Sequence[str] = (),
    episodes: int = DEFAULT_EPISODES,
    seed: int = DEFAULT_SEED,
    executor: jobs.Executor | None = None,
    job_map: jobs.JobMap | None = None,
    on_entry: Callable[[PayoffEntry], None] | None = None,
    win_scale: float = 5.0,
    win_reference: float = 0.0,
) -> PayoffTable:
    """Play every commander against every adversary; write `OUTPUT_FILES` to `out_dir`.

    The settings are taken as given (`resolve_settings` finds a run's). `overrides` may
    hold `executor=ray` and `ray.*` settings (see the module docstring). A folder that
    holds pairings of other settings is refused (`ConfigError`) before anything is played.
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
    record = {"scenario": scenario, "overrides": list(overrides), "episodes": int(episodes)}
    record["seed"] = int(seed)
    _check_settings(out, record)
    out.mkdir(parents=True, exist_ok=True)
    table = PayoffTable.load(out) if (out / "payoff.csv").is_file() else PayoffTable(out)
    atomic_write_text(out / SETTINGS_FILE, json.dumps(record, indent=2) + "\n")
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
    ratings = tournament_ratings(
        table, c_names, a_names, win_scale=win_scale, win_reference=win_reference
    )
    atomic_write_text(out / "ratings.json", json.dumps(ratings, indent=2) + "\n")
    return table


def tournament_ratings(
    table: PayoffTable,
    commanders: list[str],
    adversaries: list[str],
    *,
    win_scale: float,
    win_reference: float = 0.0,
    level: float = INTERVAL_LEVEL,
) -> dict[str, Any]:
    """`ratings.json`: Bradley–Terry ratings of both sides, fitted as
    `meta_game.ratings_from_table` fits them (the same numbers under `commander` and
    `adversary`), with standard errors and intervals (`ratings.bipartite_posterior`)."""
    returns = table.matrix(commanders, adversaries, "mean_return")
    counts = np.nan_to_num(table.matrix(commanders, adversaries, "episodes"), nan=0.0)
    rates = np.where(
        counts > 0,
        win_probabilities(np.nan_to_num(returns), win_scale, reference=win_reference),
        np.nan,
    )
    posterior = bipartite_posterior(rates, counts)
    intervals = posterior.intervals(level)
    sides = {"commander": commanders, "adversary": adversaries}
    offsets = {"commander": 0, "adversary": len(commanders)}

    def per_side(values: Callable[[int], Any]) -> dict[str, dict[str, Any]]:
        return {
            side: {name: values(offsets[side] + k) for k, name in enumerate(names)}
            for side, names in sides.items()
        }

    return {
        **per_side(lambda i: float(posterior.ratings[i])),
        "standard_error": per_side(lambda i: float(posterior.standard_errors[i])),
        "interval": per_side(lambda i: [float(intervals[i, 0]), float(intervals[i, 1])]),
        "level": level,
        "method": INTERVAL_METHOD,
        "win_scale": win_scale,
        "win_reference": win_reference,
    }


def ratings_table(ratings: dict[str, Any], table: PayoffTable) -> TextTable:
    """`ratings.json` as a text table, best first: rating, interval, side and the mean
    commander return over the entrant's pairings (for an adversary: lower is stronger)."""
    level = ratings.get("level", INTERVAL_LEVEL)
    text = text_table(
        f"Bradley–Terry ratings (Elo scale, mean 0 over the entrants; {level:.0%} intervals)",
        ["#", "entrant", "side", "Elo", f"{level:.0%} interval", "± s.e.", "commander return"],
        left=("entrant", "side"),
    )
    rows = [
        (rating, name, side) for side in SIDES for name, rating in ratings.get(side, {}).items()
    ]
    rows.sort(key=lambda row: -row[0])
    for rank, (rating, name, side) in enumerate(rows, start=1):
        low, high = ratings["interval"][side][name]
        entries = [e for e in table if getattr(e, side) == name]
        mean = np.mean([e.mean_return for e in entries]) if entries else float("nan")
        text.add_row(
            str(rank),
            name,
            side,
            f"{rating:.0f}",
            f"[{low:.0f}, {high:.0f}]",
            f"{ratings['standard_error'][side][name]:.0f}",
            f"{mean:.3g}",
        )
    return text


def output_files(out_dir: str | Path) -> list[tuple[str, str]]:
    """(path, what it holds) of every file a tournament writes into `out_dir`."""
    out = Path(out_dir)
    return [
        (str(out / name) + ("/" if name.endswith("/") else ""), meaning)
        for name, meaning in OUTPUT_FILES.items()
    ]


__all__ = [
    "DEFAULT_EPISODES",
    "DEFAULT_SCENARIO",
    "DEFAULT_SEED",
    "OUTPUT_FILES",
    "Entrant",
    "RunSettings",
    "TournamentSettings",
    "gather_entrants",
    "output_files",
    "ratings_table",
    "resolve_settings",
    "run_tournament",
    "selfplay_run_settings",
    "split_execution_overrides",
    "tournament_ratings",
]
