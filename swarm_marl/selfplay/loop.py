"""The PSRO self-play loop: one generation is one iteration of three steps.

As in OpenSpiel's psro_v2 (`abstract_meta_trainer.iteration`), `SelfPlayRun.iteration`
runs, for each generation:

1. `update_agents`: train a TD3 best response for each role the schedule picks
   (`solvers.TRAINING_TARGETS[schedule]`) against the other role's meta-strategy (a
   commander also meets the scripted anchors, with `anchor_weight`), and snapshot it into
   its pool;
2. `update_empirical_gamestate`: fill only the new rows and columns of the payoff table;
3. `update_meta_strategies`: solve the meta-game over both strategy sets (the scripted
   anchors are adversary strategies like the snapshots) with
   `solvers.META_SOLVERS[meta_solver]`, giving the next generation's training mixtures,
   and redraw the plots;
4. `update_exploitability`: lower bounds on each role's exploitability for every
   generation so far, with bootstrap intervals (`selfplay.exploitability`), and on the
   generations `exploitability_every` names, fresh best responses of
   `exploitability_frames` frames against this generation's mixtures.

Generation 0: a commander trained against the scripted anchors (or loaded from a file);
the scripted strategies stay in the adversary strategy set as fixed anchors. With
`schedule: both` the two best responses of a generation train at once, each against the
previous generation's mixture (as in OpenSpiel's psro_v2), so generation 1's commander
meets generation 0's adversary mixture: the anchors, weighted by the meta-solver.

Where each part lives: the jobs a step plans in `selfplay.plan`, pool snapshots in
`selfplay.pool`, the meta-game (solution, ratings, training mixtures) in
`selfplay.meta_game`, the exploitability check in `selfplay.exploitability`, the run's
record in `selfplay.state`, its lock in `selfplay.lock`, names and places in
`selfplay.paths`, figures in `selfplay.plots`; the jobs themselves in `selfplay.jobs`.

Run folder::

    config.yaml             the resolved SelfPlayConfig
    versions.json           torch, torchrl, swarm_marl, numpy, python versions
    selfplay_state.json     completed jobs and steps (atomic, after each one)
    payoff.csv, payoff.png  the payoff table (commander returns) and its heatmap
    nash.png, ratings.png   meta-strategy mixtures and Bradley–Terry ratings per generation
    training.png            the opponent mixture each generation's best responses met
    meta/gNNN.json          per generation: strategy sets, payoff with 95% intervals,
                            mixtures, game value with and without the anchors, the next
                            generation's training mixtures, ratings
    pool/<role>/gNNN.pt     frozen snapshots (copies of the best response's policy.pt)
    pool/<role>/gNNN.json   snapshot metadata: parent, generation, frames, training
                            opponent mixture, seed, sha256
    pool/<role>/mixture.json  the weights the last best response against this pool used
    runs/gNNN-<role>/       best-response training runs (resumable)
    jobs/payoff/*.json      one payoff job's output each
    exploitability.csv/png  lower bounds per generation and role, NashConv, intervals
    exploitability.json     the last generation's bounds
    exploitability/gNNN-<role>/  fresh best responses' runs (against generation NNN's
                            meta-game; with exploitability_frames > 0)

Resume: every completed job (best response, payoff entry) and step (snapshot, meta-game)
is recorded in `selfplay_state.json` before the next starts; `--resume DIR` replays the
plan and skips what is recorded, and an interrupted best response resumes its own run
folder. The plan is a pure function of the config and the recorded outputs.
"""

from __future__ import annotations

import contextlib
import json
import signal
import threading
import time
from collections.abc import Iterator, Sequence
from pathlib import Path

from rich.console import Console
from rich.markup import escape

from swarm_marl.cluster import ray_runtime
from swarm_marl.files import atomic_write_text
from swarm_marl.selfplay import jobs
from swarm_marl.selfplay.config import SelfPlayConfig
from swarm_marl.selfplay.exploitability import (
    CSV_FILE,
    REPORT_FILE,
    EpisodeBank,
    Row,
    evaluation_jobs,
    fresh_best_responses,
    fresh_generation,
    fresh_name,
    generation_rows,
    read_rows,
    report,
    write_rows,
)
from swarm_marl.selfplay.lock import RunLock
from swarm_marl.selfplay.meta_game import Meta, pool_names, solve_meta_game
from swarm_marl.selfplay.paths import (
    EXPLOITABILITY_JOBS,
    ROLES,
    RunPaths,
    anchor_name,
    generation_tag,
    other_role,
    policy_name,
)
from swarm_marl.selfplay.payoff import PayoffTable, in_plan_order
from swarm_marl.selfplay.plan import best_response_job, best_response_run_config, payoff_job
from swarm_marl.selfplay.plots import exploitability_plot, run_plots
from swarm_marl.selfplay.pool import load_initial_commander, snapshot_best_response
from swarm_marl.selfplay.ray_jobs import RayJobMap
from swarm_marl.selfplay.state import (
    STATE_FILE,
    RunState,
    RunStateError,
    check_resume,
    write_header,
)
from swarm_marl.train.config import RunConfig, free_exit_warning


class SelfPlayRun:
    """One self-play run folder; `run()` continues it until every generation is done."""

    def __init__(
        self,
        config: SelfPlayConfig,
        run_dir: str | Path,
        *,
        resume: bool = False,
        console: Console | None = None,
        executor: jobs.Executor | None = None,
        job_map: jobs.JobMap | None = None,
    ) -> None:
        self.config = config
        self.paths = RunPaths(Path(run_dir).resolve())
        self.run_dir = self.paths.root
        self.console = console or Console(quiet=True)
        self._executor = executor
        self._job_map = job_map
        self.anchors = [anchor_name(s) for s in config.anchor_strategies]
        check_resume(run_dir, resume=resume)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self._lock = RunLock(self.run_dir)
        self.state = RunState(self.run_dir, resume=resume)
        self.table = (
            PayoffTable.load(self.run_dir)
            if (self.run_dir / "payoff.csv").is_file()
            else PayoffTable(self.run_dir)
        )
        self.executed: list[str] = []  # job names this process ran (not skipped)

    def close(self) -> None:
        self._lock.close()

    # ------------------------------------------------------------------ the run
    def run(self) -> int:
        """Play every generation (then the exploitability check); returns an exit code."""
        config = self.config
        write_header(self.run_dir, config)
        if not self.state.path.is_file():  # from now on the folder is resumable
            self.state.save()
        self._warn_free_exits()
        try:
            with _sigterm_raises():  # a training job installs its own handler meanwhile
                for generation in range(config.generations):
                    self.iteration(generation)
        except jobs.JobInterrupted as stop:
            self._interrupted(stop.job.name)
            return stop.exit_code
        except KeyboardInterrupt:
            self._interrupted("the current job")
            return 130
        except Terminated:
            self._interrupted("the current job")
            return 128 + signal.SIGTERM
        self._log(config.generations - 1, f"done; run folder {escape(str(self.run_dir))}")
        return 0

    def _warn_free_exits(self) -> None:
        """One line when the run trains attackers for whom leaving the map is free."""
        config = self.config
        if not any("adversary" in config.roles(g) for g in range(config.generations)):
            return
        run_config = best_response_run_config(config, self.paths, "adversary", config.seed, 1)
        message = free_exit_warning(RunConfig.model_validate(run_config))
        if message:
            self.console.print(f"[yellow]{escape(message)}[/yellow]")

    def iteration(self, generation: int) -> None:
        """One PSRO iteration: best responses, the payoff table, the meta-game, then the
        exploitability bounds."""
        self.update_agents(generation)
        self.update_empirical_gamestate(generation)
        self.update_meta_strategies(generation)
        self.update_exploitability(generation)

    # ------------------------------------------------------------------ 1. best responses
    def update_agents(self, generation: int) -> None:
        """Train this generation's best responses (independent jobs) against the previous
        generation's meta-strategies, and snapshot each into its role's pool."""
        config = self.config
        if generation == 0 and config.initial_commander != "train":
            self._load_initial_commander()
        previous = self.meta(generation - 1) if generation > 0 else None
        planned = {
            (role, agent): best_response_job(
                config, self.paths, self.anchors, role, generation, previous, agent
            )
            for role, agent in config.agents(generation)
        }
        for (role, agent), job in planned.items():
            if not self.state.done(job.name):
                mixture = ", ".join(f"{k} {v:.2f}" for k, v in job.inputs["mixture"].items())
                value = previous["value"] if previous is not None else None
                what = f"league {agent.replace('_', ' ')}" if agent else "best response"
                self._log(
                    generation,
                    f"training {role} {what}, "
                    f"{job.inputs['run_config']['curriculum']['total_frames']:,} frames, "
                    f"against {escape(mixture)} (game value so far: "
                    f"{'undefined' if value is None else f'{value:.3g}'})",
                )
        self._run_and_record(list(planned.values()))
        for (role, agent), job in planned.items():
            self._snapshot(role, generation, job, agent)

    def _snapshot(self, role: str, generation: int, job: jobs.Job, agent: str = "") -> None:
        suffix = f"-{agent.replace('_', '-')}" if agent else ""
        step = f"{generation_tag(generation)}/snapshot-{role}{suffix}"
        if self.state.done(step):
            return
        budget = self.config.br_budget_frames
        if generation == 0 and self.config.initial_commander_frames is not None:
            budget = self.config.initial_commander_frames
        info = snapshot_best_response(self.paths, role, generation, job, budget, agent)
        self.state.record(step, {"sha256": info["sha256"]})
        name = policy_name(role, generation, agent)
        self._log(generation, f"snapshot {name} ({info['frames']:,} frames)")

    def _load_initial_commander(self) -> None:
        step = "g000/snapshot-commander"
        if self.state.done(step):
            return
        info = load_initial_commander(self.paths, self.config.initial_commander)
        self.state.record(step, {"sha256": info["sha256"]})
        source = Path(self.config.initial_commander)
        self._log(0, f"loaded initial commander from {escape(str(source))}")

    # ------------------------------------------------------------------ 2. payoff table
    def update_empirical_gamestate(self, generation: int) -> None:
        """Play the payoff entries the pools are missing against each other and the anchors
        (independent jobs); the table is saved in plan order."""
        names = pool_names(self.config, generation)
        missing = self.table.missing(names["commander"], [*names["adversary"], *self.anchors])
        planned = [payoff_job(self.config, self.paths, *pair) for pair in missing]
        start = time.perf_counter()
        for job, output, _ in self._run_all(planned):
            entry = jobs.read_entry(output)
            self.table.add(entry, on_duplicate="replace")  # table first, then the state
            self.state.record(job.name, job.to_dict())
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

    # ------------------------------------------------------------------ 3. meta-game
    def update_meta_strategies(self, generation: int) -> None:
        """Solve the restricted game (once: `meta/gNNN.json`, recorded) and redraw the plots."""
        config = self.config
        step = f"{generation_tag(generation)}/meta"
        if not self.state.done(step):
            meta = solve_meta_game(config, self.table, generation, self.anchors)
            path = self.paths.meta_path(generation)
            path.parent.mkdir(parents=True, exist_ok=True)
            atomic_write_text(path, json.dumps(meta, indent=2) + "\n")
            self.state.record(step, {"value": meta["value"]})
        meta = self.meta(generation)
        value = "undefined" if meta["value"] is None else f"{meta['value']:.3g}"
        without = meta.get("value_without_anchors")
        learned = [n for n in meta["adversaries"] if n not in self.anchors]
        anchor_share = sum(meta["adversary_mixture"].get(a, 0.0) for a in self.anchors)
        self._log(
            generation,
            f"meta-game ({config.meta_solver}) value {value}"
            + ("" if without is None else f" ({without:.3g} without the anchors)")
            + f"; anchors hold {anchor_share:.0%} of the adversary mixture; strategies: "
            f"{len(meta['commanders'])} commanders, {len(learned)} adversaries + "
            f"{len(self.anchors)} anchors",
        )
        history = [self.meta(g) for g in range(generation + 1)]
        run_plots(self.run_dir, self.table, history)

    def meta(self, generation: int) -> Meta:
        """The recorded `meta/gNNN.json` of `generation`."""
        path = self.paths.meta_path(generation)
        try:
            return json.loads(path.read_text())
        except (ValueError, OSError) as exc:  # a damaged or missing file: one line
            step = f"{generation_tag(generation)}/meta"
            raise RunStateError(
                f"{path}: not a meta-game record ({str(exc).splitlines()[0]}); delete it and "
                f"the `{step}` entry of {STATE_FILE} to solve it again from payoff.csv"
            ) from None

    # ------------------------------------------------------------------ 4. exploitability
    def update_exploitability(self, generation: int) -> None:
        """Fresh best responses where `generation` has them, then the bounds of every
        generation so far: `exploitability.csv`, `.png`, `.json`."""
        config = self.config
        meta = self.meta(generation)
        planned = {}
        if fresh_generation(config, generation) and meta["value"] is not None:
            planned = fresh_best_responses(config, self.paths, meta, generation)
            for role, (job, _) in planned.items():
                if not self.state.done(job.name):
                    init = "warm-started" if job.inputs["init_from"] else "from scratch"
                    self._log(
                        generation,
                        f"fresh {role} best response ({init}), "
                        f"{config.exploitability_frames:,} frames, against this "
                        "generation's mixture",
                    )
            self._run_and_record([job for job, _ in planned.values()])
            evaluations = evaluation_jobs(config, self.paths, planned)
            self._run_and_record([pjob for pairs in evaluations.values() for pjob, _ in pairs])
        rows = self.exploitability_rows(generation)
        if not rows:
            return
        write_rows(self.run_dir, rows)
        exploitability_plot(read_rows(self.run_dir / CSV_FILE), self.run_dir / "exploitability.png")
        summary = report(config, rows, planned)
        atomic_write_text(self.run_dir / REPORT_FILE, json.dumps(summary, indent=2) + "\n")
        for row in rows:
            if row.generation == generation and row.source not in ("bound",):
                self._log(
                    generation,
                    f"{row.role} answer {escape(row.best_response)} ({row.source}) gains "
                    f"{row.gain:.3g} [{row.gain_ci_low:.3g}, {row.gain_ci_high:.3g}]",
                )
        bound = {r.role: r for r in rows if r.generation == generation and r.source == "bound"}
        if "nash_conv" in bound:
            total = bound["nash_conv"]
            self._log(
                generation,
                f"exploitability lower bounds: commander {bound['commander'].gain:.3g}, "
                f"adversary {bound['adversary'].gain:.3g}; NashConv >= {total.gain:.3g} "
                f"[{total.gain_ci_low:.3g}, {total.gain_ci_high:.3g}] (95% bootstrap)",
            )

    def exploitability_rows(self, generation: int) -> list[Row]:
        """`exploitability.csv` rows of generations 0..`generation` from the payoff table
        and the fresh best responses' entries on disk."""
        bank = EpisodeBank.from_table(self.table, self.paths)
        rows: list[Row] = []
        for g in range(generation + 1):
            meta = self.meta(g)
            fresh: dict[str, str] = {}
            for role in ROLES:
                name = fresh_name(role, g)
                for opponent, weight in meta[f"{other_role(role)}_mixture"].items():
                    pair = (name, opponent) if role == "commander" else (opponent, name)
                    path = self.paths.entry_path(*pair, EXPLOITABILITY_JOBS)
                    if weight > 0.0 and path.is_file():
                        entry = jobs.read_entry(path)
                        bank.add(
                            pair,
                            jobs.read_returns(path),
                            entry.mean_return,
                            entry.std_return,
                            entry.episodes,
                        )
                        fresh[role] = name
            rows += generation_rows(self.config, meta, self.table, bank, fresh)
        return rows

    # ------------------------------------------------------------------ running jobs
    def _sequential(self, pending: Sequence[jobs.Job]) -> Iterator[tuple[jobs.Job, Path]]:
        # `jobs.run_job` is looked up per job, so a wrapped executor (tests) takes effect
        executor = self._executor or (lambda job: jobs.run_job(job, self.console))
        for job in pending:
            yield job, Path(executor(job))

    def _run_all(self, planned: Sequence[jobs.Job]) -> Iterator[tuple[jobs.Job, Path, bool]]:
        """`(job, output, ran)` for every planned job; recorded ones are not run again,
        but for a payoff job whose output file is gone (deleted with its row of
        `payoff.csv`) or damaged: that one runs again.

        The pending jobs are independent: they go to the job map together, which yields
        each as it completes (the local default runs them one by one, lazily, so the
        caller records each before the next starts).
        """
        pending = []
        for job in planned:
            lost = job.kind == "payoff" and not _readable_entry(job.output)
            if self.state.recorded(job) and not lost:
                yield job, Path(job.output), False
            else:
                pending.append(job)
        if pending:
            for job, output in (self._job_map or self._sequential)(pending):
                self.executed.append(job.name)
                yield job, Path(output), True

    def _run_and_record(self, planned: Sequence[jobs.Job]) -> None:
        """Run the independent `planned` jobs not yet recorded; record each as it completes."""
        for job, _, ran in self._run_all(planned):
            if ran:
                self.state.record(job.name, job.to_dict())

    def _log(self, generation: int | str, text: str) -> None:
        total = self.config.generations
        where = f"gen {generation}/{total - 1}" if isinstance(generation, int) else generation
        self.console.print(f"[bold cyan]\\[{where}][/bold cyan] {text}")

    def _interrupted(self, what: str) -> None:
        self.console.print(
            f"interrupted during {escape(what)}; completed jobs are saved. Resume with: "
            f"swarm-marl selfplay --resume {escape(str(self.run_dir))}"
        )


class Terminated(Exception):  # noqa: N818  (a stop request, not a failure)
    """SIGTERM outside a training job (a payoff entry, a meta-game): the run stops there."""


@contextlib.contextmanager
def _sigterm_raises() -> Iterator[None]:
    """SIGTERM raises `Terminated` (in the main thread; elsewhere nothing changes), so a
    stop between or during payoff jobs prints how to resume, as Ctrl-C does. Every job
    and step is recorded when it completes, so nothing completed is lost."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def terminate(signum, frame):
        raise Terminated

    previous = signal.signal(signal.SIGTERM, terminate)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _readable_entry(path: str | Path) -> bool:
    """Whether a payoff job's output file holds an entry (a damaged one is played again)."""
    try:
        jobs.read_entry(path)
    except (OSError, ValueError, TypeError, KeyError):  # JSONDecodeError is a ValueError
        return False
    return True


def run_selfplay(
    config: SelfPlayConfig,
    run_dir: str | Path,
    *,
    resume: bool = False,
    console: Console | None = None,
    executor: jobs.Executor | None = None,
    job_map: jobs.JobMap | None = None,
) -> int:
    """Run (or resume) a self-play experiment in `run_dir`; returns an exit code.

    `executor` runs one job (default: `jobs.run_job` here); `job_map` takes a batch of
    independent jobs and yields `(job, output)` as each completes, in any order; without
    either, `config.executor` decides: `local` runs the batch one job at a time through
    `executor`, `ray` submits it as Ray tasks (`swarm_marl.selfplay.ray_jobs.RayJobMap`, on
    the cluster of `config.ray.address` or a local Ray instance that stops at the end).
    """
    runtime = contextlib.nullcontext()
    if job_map is None and executor is None and config.executor == "ray":
        runtime = ray_runtime(config.ray, "executor: ray")
        job_map = RayJobMap(config.ray)
    with runtime:  # a missing Ray or cluster is an error before the folder is touched
        run = SelfPlayRun(
            config, run_dir, resume=resume, console=console, executor=executor, job_map=job_map
        )
        try:
            return run.run()
        finally:
            run.close()


__all__ = ["STATE_FILE", "SelfPlayRun", "run_selfplay"]
