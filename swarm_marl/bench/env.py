"""The environment views: the PettingZoo step (`benchmark_pettingzoo`, against the paper's
pipeline) and the native TorchRL env (`benchmark_torchrl`); `BenchActions`."""

from __future__ import annotations

import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass

import torch

from swarm_marl.bench.memory import rss_mib
from swarm_marl.swarm_engagement_v0 import parallel_env


@dataclass
class EnvBenchRow:
    name: str
    num_envs: int
    steps: int
    seconds: float
    memory_mib: float = 0.0
    torch_threads: int = 0
    """torch's intra-op threads while measuring (0: not set by the benchmark)."""

    @property
    def env_steps_per_second(self) -> float:
        return self.steps * self.num_envs / self.seconds


ACTION_MODES = ("random", "steady")


class BenchActions:
    """Benchmark actions for B environments: `random` draws all 21 numbers every step;
    `steady` keeps each environment's group count (a[0]) for the whole run and draws
    the rest, as a trained policy that holds its grouping does (k-means then starts
    from the previous step's groups)."""

    def __init__(self, mode: str, num_envs: int, size: int, seed: int = 0) -> None:
        if mode not in ACTION_MODES:
            raise ValueError(f"actions: unknown {mode!r}; available: {', '.join(ACTION_MODES)}")
        self.mode = mode
        self.gen = torch.Generator().manual_seed(seed)
        self.shape = (num_envs, size)
        self.group_entry = torch.rand(num_envs, generator=self.gen) * 2 - 1

    def __call__(self) -> torch.Tensor:
        action = torch.rand(*self.shape, generator=self.gen) * 2 - 1
        if self.mode == "steady":
            action[:, 0] = self.group_entry
        return action


def benchmark_pettingzoo(
    scenario: str = "paper_s1", steps: int = 200, actions: str = "random", warmup: int = 25
) -> list[EnvBenchRow]:
    """The PettingZoo step with each backend, and with the paper's pipeline.

    `paper pipeline` is the torch engine with scikit-learn fitting every mixture and
    k-means (numpy + scikit-learn, single-threaded), as the paper's implementation does.
    """
    rows = []
    for label, options in PETTINGZOO_CASES.items():
        env = parallel_env(scenario=scenario, overrides=options)
        draw = BenchActions(actions, 1, env.action_space("commander_0").shape[0])
        env.reset(seed=0)
        seconds = 0.0
        # warm-up steps, about an episode: kernels load from the cache, first calls
        # of every code path (resets included) are not timed
        for index in range(steps + warmup):
            if not env.agents:
                env.reset()
            action = draw()[0].numpy()
            start = time.perf_counter()
            env.step({agent: action for agent in env.agents})
            if index >= warmup:
                seconds += time.perf_counter() - start
        rows.append(EnvBenchRow(label, 1, steps, seconds))
    return rows


PETTINGZOO_CASES = {
    "numba": {"backend": "numba"},
    "torch": {"backend": "torch"},
    "paper pipeline": {"backend": "torch", "stats_backend": "sklearn"},
}


def default_torch_threads(backend: str) -> int:
    """torch's intra-op threads for the env rows of `backend`: one beside the numba
    kernels (on a 2-core machine a second torch thread spins while the kernels' threads
    run: 23.4k against 20.7k env-steps/s at B = 1024, measured), all for torch."""
    return 1 if backend == "numba" else torch.get_num_threads()


@contextmanager
def torch_threads(count: int) -> Iterator[None]:
    """Run the body with torch's intra-op thread count at `count`, then restore it."""
    before = torch.get_num_threads()
    torch.set_num_threads(count)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def benchmark_torchrl(
    scenario: str = "paper_s1",
    sizes: Sequence[int] = (1, 64, 256, 1024, 4096),
    steps: int = 0,
    actions: str = "random",
    backend: str = "numba",
    threads: int | None = None,
    device: str = "cpu",
) -> list[EnvBenchRow]:
    """Native TorchRL env: env-steps/s of `step_and_maybe_reset` (see `BenchActions`),
    with torch on `threads` intra-op threads (default: `default_torch_threads`), on
    `device` (a GPU: the torch backend; each timed step waits for the device)."""
    threads = default_torch_threads(backend) if threads is None else threads
    with torch_threads(threads):
        return _torchrl_rows(scenario, sizes, steps, actions, backend, threads, device)


def _synchronize(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def _torchrl_rows(
    scenario, sizes, steps, actions, backend, threads, device="cpu"
) -> list[EnvBenchRow]:
    from swarm_marl.views.torchrl_env import make_torchrl_env  # torchrl imports slowly

    rows = []
    for num_envs in sizes:
        count = steps or (100 if num_envs <= 64 else 30 if num_envs <= 1024 else 10)
        before = rss_mib()
        env = make_torchrl_env(scenario, num_envs=num_envs, device=device, seed=0, backend=backend)
        td = env.reset()
        draw = BenchActions(actions, num_envs, env.engine.action_size)
        seconds = 0.0
        for index in range(count + 2):  # two warm-up steps
            td["commander", "action"] = draw()[:, None].to(env.device)
            _synchronize(env.device)
            start = time.perf_counter()
            _, td = env.step_and_maybe_reset(td)
            _synchronize(env.device)
            if index >= 2:
                seconds += time.perf_counter() - start
        memory = max(rss_mib() - before, 0.0)
        name = backend if env.device.type == "cpu" else f"{backend}, {env.device}"
        rows.append(EnvBenchRow(name, num_envs, count, seconds, memory, threads))
        del env, td
    return rows
