"""The learner of a TD3 run against its environment, quiet and beside another job
(`swarm-marl bench train`).

For each agent preset, `benchmark_train` runs `measure_learner` in a fresh process per
case: a thread policy (`swarm_marl.threads`: ours, idle threads sleep, or torch's
default) and a condition (`quiet`, or `contended`: one CPU-bound process of our own
spinning beside it for the whole measurement). A fresh process is needed because
OpenMP reads its wait policy once, at start. Each process builds the preset's
environment and learner, collects with the preset's collection settings (the
environment's frames/s, policy included), fills the replay buffer, then times
`Learner.update` (the training loop's own update path, losses read once per update
batch) for a fixed wall time.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from collections.abc import Iterator, Sequence
from dataclasses import asdict, dataclass

import torch
from tensordict.nn import TensorDictSequential
from torchrl.collectors import Collector

from swarm_marl.config import ConfigError
from swarm_marl.threads import OURS, TORCH_DEFAULT, policy_environment
from swarm_marl.train import builders
from swarm_marl.train.config import DEVICES_ALLOWED, device_problem, load_run_config
from swarm_marl.train.learner import Learner
from swarm_marl.train.prior import collect_prior
from swarm_marl.train.stopping import StopRequest
from swarm_marl.train.transitions import replay_rows

CONDITIONS = ("quiet", "contended")
POLICIES = (OURS, TORCH_DEFAULT)
CURRICULUM = "s1_only"
"""The curriculum whose (single, paper_s1) stage the environment is built from."""
SPINNER = "while True:\n    pass\n"
"""The competing CPU-bound process of the `contended` condition."""


@dataclass
class LearnerBenchRow:
    """One preset under one thread policy and condition."""

    agent: str
    policy: str
    condition: str
    updates: int
    seconds: float
    ms_per_update: float
    """Median over update batches of the time per gradient step."""
    batch_size: int
    env_frames_per_s: float
    """Collection with the preset's settings (policy and exploration included)."""
    num_envs: int
    frames_per_batch: int
    updates_per_batch: int
    torch_threads: int
    device: str

    @property
    def updates_per_s(self) -> float:
        return self.updates / self.seconds

    @property
    def samples_per_s(self) -> float:
        return self.updates_per_s * self.batch_size

    def figures(self) -> dict[str, float | int | str]:
        return {
            **asdict(self),
            "updates_per_s": self.updates_per_s,
            "samples_per_s": self.samples_per_s,
        }


def measure_learner(
    agent: str,
    seconds: float = 10.0,
    device: str = "cpu",
    policy: str = OURS,
    condition: str = "quiet",
    collect_batches: int = 4,
) -> LearnerBenchRow:
    """Time `agent`'s collection and updates in this process (its thread policy is the
    one this process started with; `policy` and `condition` only label the row)."""
    config = load_run_config(CURRICULUM, agent, [f"device={device}"])
    cfg, stage = config.agent, config.curriculum.stages[0]
    env = builders.make_env(stage, cfg.collector.num_envs, device, seed=0)
    learner = Learner.build(config, env)
    keys = builders.side_keys("commander")
    collector = Collector(
        env,
        TensorDictSequential(learner.actor, learner.exploration),
        frames_per_batch=cfg.collector.frames_per_batch,
        total_frames=cfg.collector.frames_per_batch * (collect_batches + 1),
        auto_register_policy_transforms=False,
    )
    frames, collect_seconds, tick = 0, 0.0, time.perf_counter()
    loss = cfg.loss
    for index, batch in enumerate(collector):
        if index:  # the first batch pays for the first kernel calls
            frames += batch.numel()
            collect_seconds += time.perf_counter() - tick
        learner.replay.extend(
            replay_rows(
                batch, keys["reward"], keys["done"], loss.reward_scale, loss.n_step, loss.gamma
            )
        )
        tick = time.perf_counter()  # the next batch's collection starts here
    collector.shutdown()
    if cfg.prior.source != "none":
        prior = collect_prior(
            env,
            2 * cfg.collector.frames_per_batch,  # the shapes matter here, not the contents
            cfg.collector.frames_per_batch,
            cfg.loss.reward_scale,
            source=cfg.prior.source,
            n_step=cfg.loss.n_step,
            gamma=cfg.loss.gamma,
            labelled=cfg.prior.label_online,
        )
        learner.set_prior(prior)
    stop = StopRequest()
    learner.update(cfg, 0, stop)  # warm-up: allocations, the first backward passes
    updates, per_update, start = 0, [], time.perf_counter()
    while time.perf_counter() - start < seconds:
        tick = time.perf_counter()
        _, steps = learner.update(cfg, updates, stop)
        per_update.append((time.perf_counter() - tick) / steps)
        updates += steps
    elapsed = time.perf_counter() - start
    return LearnerBenchRow(
        agent=agent,
        policy=policy,
        condition=condition,
        updates=updates,
        seconds=elapsed,
        ms_per_update=1e3 * sorted(per_update)[len(per_update) // 2],
        batch_size=cfg.replay.batch_size,
        env_frames_per_s=frames / collect_seconds if collect_seconds else 0.0,
        num_envs=cfg.collector.num_envs,
        frames_per_batch=cfg.collector.frames_per_batch,
        updates_per_batch=cfg.collector.updates_per_batch,
        torch_threads=torch.get_num_threads(),
        device=device,
    )


_CHILD = """
import json, sys
from swarm_marl.bench.train import measure_learner
row = measure_learner(*json.loads(sys.argv[1]))
print(json.dumps(row.figures()))
"""


def _measure_in_child(
    agent: str, seconds: float, device: str, policy: str, condition: str
) -> LearnerBenchRow:
    arguments = json.dumps([agent, seconds, device, policy, condition])
    spinner = None
    if condition == "contended":
        spinner = subprocess.Popen([sys.executable, "-c", SPINNER])
    try:
        done = subprocess.run(
            [sys.executable, "-c", _CHILD, arguments],
            env=policy_environment(policy),
            capture_output=True,
            text=True,
        )
    finally:
        if spinner is not None:
            spinner.kill()
            spinner.wait()
    if done.returncode:
        lines = (done.stderr or done.stdout).strip().splitlines() or ["no output"]
        raise RuntimeError(f"bench train: {agent} ({policy}, {condition}): {lines[-1]}")
    figures = json.loads(done.stdout.strip().splitlines()[-1])
    for derived in ("updates_per_s", "samples_per_s"):
        figures.pop(derived)
    return LearnerBenchRow(**figures)


def benchmark_train(
    agents: Sequence[str],
    seconds: float = 10.0,
    device: str = "cpu",
    policies: Sequence[str] = POLICIES,
    conditions: Sequence[str] = CONDITIONS,
) -> Iterator[LearnerBenchRow]:
    """Per agent preset, per thread policy, each condition in turn (side by side in one
    run), each in a fresh process; rows as they are measured."""
    for name in (*policies, *conditions):
        if name not in (*POLICIES, *CONDITIONS):
            raise ValueError(
                f"bench train: unknown {name!r}; policies {POLICIES}, conditions {CONDITIONS}"
            )
    try:
        problem = device_problem(device)
    except RuntimeError:  # not a device name torch knows
        problem = f"allowed: {DEVICES_ALLOWED}"
    if problem is not None:
        raise ConfigError(f"bench train: --device {device}: {problem}")
    for agent in agents:  # a bad preset is one line here, not a failed child process
        load_run_config(CURRICULUM, agent)
    for agent in agents:
        for policy in policies:
            for condition in conditions:
                yield _measure_in_child(agent, seconds, device, policy, condition)


def train_summary(rows: Sequence[LearnerBenchRow]) -> dict[str, dict]:
    """`--json`'s object: per agent, per condition (`quiet`, `contended`) the figures of
    our thread policy, and under `torch_default` the same for torch's own policy."""
    summary: dict[str, dict] = {}
    for row in rows:
        entry = summary.setdefault(row.agent, {})
        target = entry if row.policy == OURS else entry.setdefault("torch_default", {})
        target[row.condition] = row.figures()
    for entry in summary.values():
        for part in (entry, entry.get("torch_default", {})):
            if "quiet" in part and "contended" in part:
                part["contended_over_quiet"] = (
                    part["contended"]["updates_per_s"] / part["quiet"]["updates_per_s"]
                )
    return summary


__all__ = [
    "CONDITIONS",
    "POLICIES",
    "LearnerBenchRow",
    "benchmark_train",
    "measure_learner",
    "train_summary",
]
