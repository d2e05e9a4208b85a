"""The PSRO-style self-play loop, top to bottom (see `SelfPlayRun.run`).

Generation 0: a commander trained against the scripted anchors (or loaded from a file);
the scripted strategies stay in the adversary pool as fixed anchors. Each later
generation trains a TD3 best response for each role of the schedule against a mixture
of the other role's pool chosen by the meta-solver (a commander also meets the anchors,
with `anchor_weight`), snapshots it into the pool, fills only the new rows and columns
of the payoff matrix and solves the meta-game again.

Run folder::

    config.yaml             the resolved SelfPlayConfig
    versions.json           torch, torchrl, swarm_marl, numpy, python versions
    selfplay_state.json     completed jobs and steps (atomic, after each one)
    payoff.csv, payoff.png  the payoff table (commander returns) and its heatmap
    nash.png, ratings.png   meta-strategy mixtures and Bradley–Terry ratings per generation
    meta/gNNN.json          per generation: pools, restricted payoff, mixtures, game value,
                            the next generation's training mixtures, ratings
    pool/<role>/gNNN.pt     frozen snapshots (copies of the best response's policy.pt)
    pool/<role>/gNNN.json   snapshot metadata: parent, generation, frames, training
                            opponent mixture, seed, sha256
    pool/<role>/mixture.json  the weights the last best response against this pool used
    runs/gNNN-<role>/       best-response training runs (resumable)
    jobs/payoff/*.json      one payoff job's output each
    exploitability.json     (with exploitability_frames > 0) fresh best responses' gains
    exploitability/gNNN-<role>/  their training runs (against generation NNN's meta-game)

Payoff names: `commander/gNNN`, `adversary/gNNN`, `scripted:<strategy>`. The meta-game is
the restricted game between the *learned* pools (anchors are mixed in afterwards, as in
`solvers.mixture_with_anchors`); generation 0 has no learned adversary, so its value is
undefined and only `value_vs_anchors` (the commander mixture against uniform anchors) is
reported.

Ratings *(choice)*: one Bradley–Terry fit (`ratings.fit_bipartite`) over every payoff
entry, anchors included, where the commander's win rate in an entry is the logistic of
its mean return, `solvers.win_probabilities(mean_return, win_scale, reference=win_reference)`,
counted over the entry's episodes. Returns are what the payoff table keeps, so ratings
need no extra per-episode outcome data.

Resume: every completed job (best response, payoff entry) and step (snapshot, meta-game)
is recorded in `selfplay_state.json` before the next starts; `--resume DIR` replays the
plan and skips what is recorded, and an interrupted best response resumes its own run
folder. The plan is a pure function of the config and the recorded outputs.
"""

from __future__ import annotations

import contextlib
import json
import os
import platform
import shutil
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from rich.console import Console
from rich.markup import escape

from swarm_marl.config.loading import ConfigError, validate_config
from swarm_marl.files import atomic_write_text
from swarm_marl.selfplay import jobs
from swarm_marl.selfplay.config import SelfPlayConfig
from swarm_marl.selfplay.payoff import PayoffTable
from swarm_marl.selfplay.plots import nash_plot, payoff_heatmap, ratings_plot
from swarm_marl.selfplay.ratings import fit_bipartite
from swarm_marl.selfplay.solvers import mixture_with_anchors, solve, win_probabilities

try:  # POSIX advisory lock: one process per self-play run folder
    import fcntl
except ImportError:  # pragma: no cover
    fcntl = None  # type: ignore[assignment]

STATE_FILE = "selfplay_state.json"
STATE_FORMAT = "swarm_marl.selfplay_state.v1"
ROLES = ("commander", "adversary")
Executor = Callable[[jobs.Job], Path]
JobMap = Callable[[Sequence[jobs.Job]], Iterable[tuple[jobs.Job, Path]]]


def other_role(role: str) -> str:
    return "adversary" if role == "commander" else "commander"


def policy_name(role: str, generation: int) -> str:
    return f"{role}/g{generation:03d}"


def anchor_name(strategy: str) -> str:
    return f"scripted:{strategy}"


def package_versions() -> dict[str, str]:
    versions = {"python": platform.python_version()}
    for package in ("torch", "torchrl", "tensordict", "numpy", "swarm_marl"):
        try:
            versions[package] = metadata.version(package.replace("_", "-"))
        except metadata.PackageNotFoundError:
            versions[package] = "unknown"
    return versions


def in_plan_order(table: PayoffTable, planned: Sequence[tuple[str, str]]) -> PayoffTable:
    """`table` with the `planned` pairs last, in plan order, saved: the file does not depend
    on the order in which a distributed executor completed them."""
    planned_set = set(planned)
    entries = [entry for entry in table if entry.pair not in planned_set]
    entries += [table.get(*pair) for pair in planned if pair in table]
    ordered = PayoffTable(table.path, entries)
    if ordered.to_csv() != table.to_csv():
        ordered.save()
    return ordered


def ratings_from_table(
    table: PayoffTable,
    commanders: list[str],
    adversaries: list[str],
    *,
    win_scale: float,
    win_reference: float = 0.0,
) -> dict[str, dict[str, float]]:
    """Bradley–Terry ratings of both sides from commander win rates (see module docstring)."""
    returns = table.matrix(commanders, adversaries, "mean_return")
    counts = np.nan_to_num(table.matrix(commanders, adversaries, "episodes"), nan=0.0)
    rates = np.where(
        counts > 0,
        win_probabilities(np.nan_to_num(returns), win_scale, reference=win_reference),
        np.nan,
    )
    commander_ratings, adversary_ratings = fit_bipartite(rates, counts)
    return {
        "commander": dict(zip(commanders, commander_ratings.tolist(), strict=True)),
        "adversary": dict(zip(adversaries, adversary_ratings.tolist(), strict=True)),
    }


class SelfPlayRun:
    """One self-play run folder; `run()` continues it until every generation is done."""

    def __init__(
        self,
        config: SelfPlayConfig,
        run_dir: str | Path,
        *,
        resume: bool = False,
        console: Console | None = None,
        executor: Executor | None = None,
        job_map: JobMap | None = None,
    ) -> None:
        self.config = config
        self._job_map = job_map
        self.run_dir = Path(run_dir).resolve()
        self.console = console or Console(quiet=True)
        self._executor = executor
        self.anchors = [anchor_name(s) for s in config.anchor_strategies]
        self.state_path = self.run_dir / STATE_FILE
        if resume and not self.state_path.is_file():
            raise ConfigError(f"cannot resume {run_dir}: it holds no {STATE_FILE}")
        if not resume and self.state_path.is_file():
            raise ConfigError(
                f"{run_dir} already holds a self-play run; continue it with "
                f"`swarm-marl selfplay --resume {run_dir}`"
            )
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self._lock = self._take_lock()
        self.state: dict[str, Any] = (
            json.loads(self.state_path.read_text())
            if resume
            else {"format": STATE_FORMAT, "completed": {}}
        )
        if self.state.get("format") != STATE_FORMAT:
            raise ConfigError(f"{self.state_path}: not a self-play state file")
        self.table = (
            PayoffTable.load(self.run_dir)
            if (self.run_dir / "payoff.csv").is_file()
            else PayoffTable(self.run_dir)
        )
        self.executed: list[str] = []  # job names this process ran (not skipped)

    # ------------------------------------------------------------------ bookkeeping
    def _take_lock(self):
        handle = open(self.run_dir / ".lock", "a+")  # noqa: SIM115  (held for the run)
        if fcntl is not None:
            try:
                fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                handle.close()
                raise ConfigError(f"{self.run_dir} is in use by another self-play run") from None
        return handle

    def close(self) -> None:
        self._lock.close()

    def _key(self, data: Any) -> str:
        """A job's identity, independent of where the run folder lies."""
        return json.dumps(data, sort_keys=True).replace(str(self.run_dir), "<run>")

    def done(self, name: str) -> bool:
        return name in self.state["completed"]

    def _record(self, name: str, record: Any) -> None:
        self.state["completed"][name] = json.loads(self._key(record))
        atomic_write_text(self.state_path, json.dumps(self.state, indent=1) + "\n")

    def _recorded(self, job: jobs.Job) -> bool:
        """Whether `job` is complete (and recorded exactly as planned now)."""
        recorded = self.state["completed"].get(job.name)
        if recorded is not None and recorded != json.loads(self._key(job.to_dict())):
            raise ConfigError(
                f"{self.state_path}: completed job {job.name} differs from the one this "
                "config plans; resume with the run's own config.yaml"
            )
        return recorded is not None

    def _sequential(self, pending: Sequence[jobs.Job]) -> Iterator[tuple[jobs.Job, Path]]:
        executor = self._executor or (lambda job: jobs.run_job(job, self.console))
        for job in pending:
            yield job, Path(executor(job))

    def _run_all(self, planned: Sequence[jobs.Job]) -> Iterator[tuple[jobs.Job, Path, bool]]:
        """`(job, output, ran)` for every planned job; recorded ones are not run again.

        The pending jobs are independent: they go to the job map together, which yields
        each as it completes (the local default runs them one by one, lazily, so the
        caller records each before the next starts).
        """
        pending = []
        for job in planned:
            if self._recorded(job):
                yield job, Path(job.output), False
            else:
                pending.append(job)
        if pending:
            for job, output in (self._job_map or self._sequential)(pending):
                self.executed.append(job.name)
                yield job, Path(output), True

    def _log(self, generation: int | str, text: str) -> None:
        total = self.config.generations
        where = f"gen {generation}/{total - 1}" if isinstance(generation, int) else generation
        self.console.print(f"[bold cyan]\\[{where}][/bold cyan] {text}")

    # ------------------------------------------------------------------ paths
    def pool_dir(self, role: str) -> Path:
        return self.run_dir / "pool" / role

    def snapshot_path(self, role: str, generation: int) -> Path:
        return self.pool_dir(role) / f"g{generation:03d}.pt"

    def br_run_dir(self, role: str, generation: int) -> Path:
        return self.run_dir / "runs" / f"g{generation:03d}-{role}"

    def meta_path(self, generation: int) -> Path:
        return self.run_dir / "meta" / f"g{generation:03d}.json"

    def pools(self, generation: int) -> dict[str, list[int]]:
        """Generations that put a policy into each role's pool, up to `generation`."""
        pools: dict[str, list[int]] = {"commander": [], "adversary": []}
        for g in range(generation + 1):
            roles = self.config.roles(g)
            if g == 0:
                roles = ["commander"]  # trained or loaded
            for role in roles:
                pools[role].append(g)
        return pools

    def names(self, generation: int) -> dict[str, list[str]]:
        return {
            role: [policy_name(role, g) for g in gens]
            for role, gens in self.pools(generation).items()
        }

    def spec(self, name: str) -> str:
        """The driver spec of a payoff name."""
        if name.startswith("scripted:"):
            return name
        role, _, generation = name.partition("/")
        return f"policy:{self.pool_dir(role) / f'{generation}.pt'}"

    # ------------------------------------------------------------------ the run
    def run(self) -> int:
        """Play every generation (then the exploitability check); returns an exit code."""
        config = self.config
        atomic_write_text(
            self.run_dir / "config.yaml", yaml.safe_dump(config.model_dump(), sort_keys=False)
        )
        atomic_write_text(
            self.run_dir / "versions.json", json.dumps(package_versions(), indent=2) + "\n"
        )
        if not self.state_path.is_file():  # from now on the folder is resumable
            atomic_write_text(self.state_path, json.dumps(self.state, indent=1) + "\n")
        try:
            for generation in range(config.generations):
                self._generation(generation)
            if config.exploitability_frames > 0:
                self._exploitability(config.generations - 1)
        except jobs.JobInterrupted as stop:
            self._interrupted(stop.job.name)
            return stop.exit_code
        except KeyboardInterrupt:
            self._interrupted("the current job")
            return 130
        self._log(config.generations - 1, f"done; run folder {escape(str(self.run_dir))}")
        return 0

    def _interrupted(self, what: str) -> None:
        self.console.print(
            f"interrupted during {escape(what)}; completed jobs are saved. Resume with: "
            f"swarm-marl selfplay --resume {escape(str(self.run_dir))}"
        )

    def _generation(self, generation: int) -> None:
        config = self.config
        if generation == 0 and config.initial_commander != "train":
            self._load_initial_commander()
        previous = self._meta(generation - 1) if generation > 0 else None
        planned = {}
        for role in config.roles(generation):
            job = planned[role] = self._best_response_job(role, generation, previous)
            mixture = ", ".join(f"{k} {v:.2f}" for k, v in job.inputs["mixture"].items())
            if not self.done(job.name):
                value = previous["value"] if previous is not None else None
                self._log(
                    generation,
                    f"training {role} best response, "
                    f"{job.inputs['run_config']['curriculum']['total_frames']:,} frames, "
                    f"against {escape(mixture)} (game value so far: "
                    f"{'undefined' if value is None else f'{value:.3g}'})",
                )
        for job, _, ran in self._run_all(list(planned.values())):  # independent jobs
            if ran:
                self._record(job.name, job.to_dict())
        for role, job in planned.items():
            self._snapshot(role, generation, job)
        self._fill_payoff(generation)
        self._solve(generation)

    def _meta(self, generation: int) -> dict[str, Any]:
        return json.loads(self.meta_path(generation).read_text())

    # ------------------------------------------------------------------ best responses
    def _run_config(self, role: str, seed: int, total_frames: int) -> dict[str, Any]:
        from swarm_marl.train import load_run_config
        from swarm_marl.train.config import RunConfig

        config = self.config
        opponent = f"pool:{self.pool_dir(other_role(role))}"
        overrides = [
            *config.training_overrides,
            *config.role_overrides.get(role, []),
            f"total_frames={total_frames}",
            f"seed={seed}",
            f"side={role}",
            f"opponent={opponent}",
        ]
        data = load_run_config(config.curriculum, config.agent, overrides).model_dump()
        if config.scenario_overrides:
            for stage in data["curriculum"]["stages"]:
                for scenario in stage["scenarios"]:
                    own = stage["overrides"].get(scenario, [])
                    stage["overrides"][scenario] = [*config.scenario_overrides, *own]
        return validate_config(RunConfig, data, f"{role} best response").model_dump()

    def training_mixture(self, role: str, meta: dict[str, Any] | None) -> dict[str, float]:
        """Pool-folder weights (`gNNN.pt` or `scripted:<name>`) a `role` best response meets."""
        opponents = other_role(role)
        learned = meta[f"{opponents}_mixture"] if meta is not None else {}
        names = list(learned)
        weights = np.array([learned[n] for n in names], dtype=np.float64)
        anchors = self.anchors if opponents == "adversary" else []
        mixed = mixture_with_anchors(weights, self.config.anchor_weight, len(anchors))
        members = [f"{n.partition('/')[2]}.pt" for n in names] + anchors
        return {m: float(w) for m, w in zip(members, mixed, strict=True) if w > 0.0}

    def _best_response_job(
        self, role: str, generation: int, previous: dict[str, Any] | None
    ) -> jobs.Job:
        config = self.config
        seed = config.seed + 1000 * generation + ROLES.index(role)
        frames = config.br_budget_frames
        init_from = None
        parent = None
        if config.br_init == "latest":
            earlier = [g for g in self.pools(generation - 1)[role] if g < generation]
            trained = [g for g in earlier if self.br_run_dir(role, g).is_dir()]
            if trained:
                from swarm_marl.train.checkpoint import load_checkpoint

                parent_dir = self.br_run_dir(role, trained[-1])
                init_from = str(parent_dir)
                parent = policy_name(role, trained[-1])
                frames += int(load_checkpoint(parent_dir / "checkpoint.pt")["frames"])
        return jobs.best_response_job(
            f"g{generation:03d}/br-{role}",
            run_config=self._run_config(role, seed, frames),
            run_dir=self.br_run_dir(role, generation),
            pool_folder=self.pool_dir(other_role(role)),
            mixture=self.training_mixture(role, previous),
            init_from=init_from,
            parent=parent,
            seed=seed,
        )

    def _snapshot(self, role: str, generation: int, job: jobs.Job) -> None:
        """Copy the best response's policy into the pool, with its metadata beside it."""
        from swarm_marl.snapshots import load_policy_file
        from swarm_marl.train.checkpoint import load_checkpoint

        step = f"g{generation:03d}/snapshot-{role}"
        if self.done(step):
            return
        run_dir = Path(job.output)
        target = self.snapshot_path(role, generation)
        target.parent.mkdir(parents=True, exist_ok=True)
        tmp = target.with_suffix(".pt.partial")
        shutil.copyfile(run_dir / "policy.pt", tmp)
        os.replace(tmp, target)
        payload = load_policy_file(target)  # verifies the hash
        frames = int(load_checkpoint(run_dir / "checkpoint.pt")["frames"])
        info = {
            "name": policy_name(role, generation),
            "role": role,
            "generation": generation,
            "parent": job.inputs.get("parent"),
            "frames": frames,
            "budget_frames": self.config.br_budget_frames,
            "opponent_mixture": job.inputs["mixture"],
            "seed": job.inputs.get("seed"),
            "sha256": payload["sha256"],
            "source": str(run_dir / "policy.pt"),
        }
        atomic_write_text(target.with_suffix(".json"), json.dumps(info, indent=2) + "\n")
        self._record(step, {"sha256": payload["sha256"]})
        self._log(generation, f"snapshot {policy_name(role, generation)} ({frames:,} frames)")

    def _load_initial_commander(self) -> None:
        from swarm_marl.snapshots import POLICY_FORMAT, load_policy_file, read_safe, save_policy

        step = "g000/snapshot-commander"
        if self.done(step):
            return
        source = Path(self.config.initial_commander)
        file = source / "policy.pt" if source.is_dir() else source
        payload = load_policy_file(file)
        if payload["side"] != "commander":
            raise ConfigError(f"initial_commander: {source} is a {payload['side']} policy")
        target = self.snapshot_path("commander", 0)
        target.parent.mkdir(parents=True, exist_ok=True)
        if read_safe(file, (POLICY_FORMAT,)).get("format") == POLICY_FORMAT:
            shutil.copyfile(file, target)
        else:  # pragma: no cover - checkpoints are converted by load_policy_file
            save_policy(target, payload["actor"], payload["agent"], payload["scenario"])
        info = {
            "name": policy_name("commander", 0),
            "role": "commander",
            "generation": 0,
            "parent": None,
            "frames": (payload.get("metadata") or {}).get("frames"),
            "opponent_mixture": None,
            "seed": None,
            "sha256": payload["sha256"],
            "source": str(file.resolve()),
        }
        atomic_write_text(target.with_suffix(".json"), json.dumps(info, indent=2) + "\n")
        self._record(step, {"sha256": payload["sha256"]})
        self._log(0, f"loaded initial commander from {escape(str(source))}")

    # ------------------------------------------------------------------ payoff and meta-game
    def payoff_job(
        self, commander: str, adversary: str, folder: str = "jobs/payoff", specs=None
    ) -> jobs.Job:
        config = self.config
        specs = specs or self.spec
        stem = f"{commander}__{adversary}".replace("/", "_").replace(":", "_")
        return jobs.payoff_job(
            f"payoff/{commander}|{adversary}",
            commander=commander,
            adversary=adversary,
            commander_spec=specs(commander),
            adversary_spec=specs(adversary),
            scenario=config.scenario,
            overrides=config.scenario_overrides,
            episodes=config.payoff_episodes,
            seed=config.eval_seed,
            output=self.run_dir / folder / f"{stem}.json",
        )

    def _fill_payoff(self, generation: int) -> None:
        names = self.names(generation)
        missing = self.table.missing(names["commander"], [*names["adversary"], *self.anchors])
        planned = [self.payoff_job(commander, adversary) for commander, adversary in missing]
        start = time.perf_counter()
        for job, output, _ in self._run_all(planned):  # independent jobs
            entry = jobs.read_entry(output)
            self.table.add(entry, on_duplicate="replace")  # table first, then the state
            self._record(job.name, job.to_dict())
            self._log(
                generation,
                f"payoff {escape(entry.commander)} vs {escape(entry.adversary)}: return "
                f"{entry.mean_return:.3g} (eliminated {entry.elimination_rate:.0%}, "
                f"leaked {entry.leak_rate:.0%}, {entry.episodes} episodes)",
            )
        self.table = in_plan_order(self.table, missing)
        if planned:
            elapsed = time.perf_counter() - start
            self._log(
                generation,
                f"payoff: {len(planned)} entries in {elapsed:.1f} s "
                f"({len(planned) / max(elapsed, 1e-9):.2f} entries/s, "
                f"{self.config.payoff_episodes} episodes each, batched)",
            )

    def _solve(self, generation: int) -> None:
        step = f"g{generation:03d}/meta"
        config = self.config
        names = self.names(generation)
        commanders, adversaries = names["commander"], names["adversary"]
        if not self.done(step):
            vs_anchors = self.table.matrix(commanders, self.anchors)
            if adversaries:
                payoff = self.table.matrix(commanders, adversaries)
                solution = solve(
                    config.meta_solver,
                    payoff,
                    pfsp_weighting=config.pfsp_weighting,
                    win_scale=config.win_scale,
                    win_reference=config.win_reference,
                )
                p, q, value = solution.commander, solution.adversary, float(solution.value)
            else:  # generation 0: no learned adversary yet
                payoff = np.zeros((len(commanders), 0))
                p, q, value = np.full(len(commanders), 1.0 / len(commanders)), np.zeros(0), None
            meta = {
                "generation": generation,
                "meta_solver": config.meta_solver,
                "commanders": commanders,
                "adversaries": adversaries,
                "anchors": self.anchors,
                "payoff": payoff.tolist(),
                "payoff_vs_anchors": vs_anchors.tolist(),
                "commander_mixture": dict(zip(commanders, p.tolist(), strict=True)),
                "adversary_mixture": dict(zip(adversaries, q.tolist(), strict=True)),
                "value": value,
                "value_vs_anchors": float(p @ vs_anchors.mean(axis=1)) if self.anchors else None,
                "ratings": ratings_from_table(
                    self.table,
                    commanders,
                    [*adversaries, *self.anchors],
                    win_scale=config.win_scale,
                    win_reference=config.win_reference,
                ),
            }
            meta["next_training_mixtures"] = {
                role: self.training_mixture(role, meta) for role in ROLES
            }
            self.meta_path(generation).parent.mkdir(parents=True, exist_ok=True)
            atomic_write_text(self.meta_path(generation), json.dumps(meta, indent=2) + "\n")
            self._record(step, {"value": value})
        meta = self._meta(generation)
        value = "undefined" if meta["value"] is None else f"{meta['value']:.3g}"
        self._log(
            generation,
            f"meta-game ({config.meta_solver}) value {value}; vs anchors "
            f"{meta['value_vs_anchors']:.3g}; pools {len(commanders)} commanders, "
            f"{len(adversaries)} adversaries + {len(self.anchors)} anchors",
        )
        self._plots(generation)

    def _plots(self, generation: int) -> None:
        names = self.names(generation)
        payoff_heatmap(
            self.table,
            names["commander"],
            names["adversary"],
            self.run_dir / "payoff.png",
            adversary_anchors=self.anchors,
        )
        history = [self._meta(g) for g in range(generation + 1)]
        nash_plot(
            [{r: m[f"{r}_mixture"] for r in ROLES} for m in history], self.run_dir / "nash.png"
        )
        ratings_plot([m["ratings"] for m in history], self.run_dir / "ratings.png")

    # ------------------------------------------------------------------ exploitability
    def _exploitability(self, generation: int) -> None:
        """Fresh best responses (fixed budget) against the final meta-strategies.

        The gain of a best response over the meta-game value is a lower bound on that
        role's exploitability *for this budget*: a longer or better training could only
        find more.
        """
        config = self.config
        meta = self._meta(generation)
        if meta["value"] is None:
            self._log("exploitability", "skipped: no learned adversary in the pools")
            return
        report: dict[str, Any] = {
            "frames": config.exploitability_frames,
            "meta_value": meta["value"],
            "generation": generation,
        }
        planned: dict[str, tuple[jobs.Job, dict[str, float]]] = {}
        for index, role in enumerate(ROLES):
            opponents = other_role(role)
            mixture = {n: w for n, w in meta[f"{opponents}_mixture"].items() if w > 0.0}
            members = {f"{n.partition('/')[2]}.pt": w for n, w in mixture.items()}
            seed = config.seed + 1000 * config.generations + 500 + index
            tag = f"g{generation:03d}-{role}"  # a longer run gets its own check
            planned[role] = (
                jobs.best_response_job(
                    f"exploit/br-{tag}",
                    run_config=self._run_config(role, seed, config.exploitability_frames),
                    run_dir=self.run_dir / "exploitability" / tag,
                    pool_folder=self.pool_dir(opponents),
                    mixture=members,
                    seed=seed,
                ),
                mixture,
            )
            if not self.done(planned[role][0].name):
                self._log(
                    "exploitability",
                    f"fresh {role} best response, {config.exploitability_frames:,} frames, "
                    "against the final meta-strategy",
                )
        for job, _, ran in self._run_all([job for job, _ in planned.values()]):
            if ran:  # independent jobs (one per role)
                self._record(job.name, job.to_dict())
        evaluations: dict[str, list[tuple[jobs.Job, float]]] = {}
        for role, (job, mixture) in planned.items():
            br_name = f"exploit/{Path(job.output).name}"
            policy = str(Path(job.output) / "policy.pt")

            def specs(name: str, br_name=br_name, policy=policy) -> str:
                return f"policy:{policy}" if name == br_name else self.spec(name)

            evaluations[role] = []
            for opponent, weight in mixture.items():
                pair = (br_name, opponent) if role == "commander" else (opponent, br_name)
                pjob = self.payoff_job(*pair, folder="jobs/exploitability", specs=specs)
                evaluations[role].append((pjob, weight))
        batch = [pjob for pairs in evaluations.values() for pjob, _ in pairs]
        for pjob, _, ran in self._run_all(batch):  # independent jobs
            if ran:
                self._record(pjob.name, pjob.to_dict())
        for role, pairs in evaluations.items():
            value = sum(weight * jobs.read_entry(pjob.output).mean_return for pjob, weight in pairs)
            gain = value - meta["value"] if role == "commander" else meta["value"] - value
            report[role] = {
                "best_response_value": value,
                "opponent_mixture": planned[role][1],
                "gain": gain,  # negative: the fresh best response found nothing better
                "exploitability_lower_bound": max(0.0, gain),  # exploitability is >= 0
            }
            self._log(
                "exploitability",
                f"{role} best response gains {gain:.3g} over the meta value (lower bound for "
                f"{config.exploitability_frames:,} frames)",
            )
        report["nash_conv_lower_bound"] = (
            report["commander"]["exploitability_lower_bound"]
            + report["adversary"]["exploitability_lower_bound"]
        )
        atomic_write_text(self.run_dir / "exploitability.json", json.dumps(report, indent=2) + "\n")


def run_selfplay(
    config: SelfPlayConfig,
    run_dir: str | Path,
    *,
    resume: bool = False,
    console: Console | None = None,
    executor: Executor | None = None,
    job_map: JobMap | None = None,
) -> int:
    """Run (or resume) a self-play experiment in `run_dir`; returns an exit code.

    `executor` runs one job (default: `jobs.run_job` here); `job_map` takes a batch of
    independent jobs and yields `(job, output)` as each completes, in any order; without
    either, `config.executor` decides: `local` runs the batch one job at a time through
    `executor`, `ray` submits it as Ray tasks (`swarm_marl.distributed.RayJobMap`, on the
    cluster of `config.ray.address` or a local Ray instance that stops at the end).
    """
    runtime = contextlib.nullcontext()
    if job_map is None and executor is None and config.executor == "ray":
        from swarm_marl import distributed

        runtime = distributed.ray_runtime(config.ray, "executor: ray")
        job_map = distributed.RayJobMap(config.ray)
    with runtime:  # a missing Ray or cluster is an error before the folder is touched
        run = SelfPlayRun(
            config, run_dir, resume=resume, console=console, executor=executor, job_map=job_map
        )
        try:
            return run.run()
        finally:
            run.close()


__all__ = [
    "STATE_FILE",
    "SelfPlayRun",
    "in_plan_order",
    "other_role",
    "package_versions",
    "policy_name",
    "ratings_from_table",
    "run_selfplay",
]
