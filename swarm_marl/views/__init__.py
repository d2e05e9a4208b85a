"""Environment views over the one batched engine: PettingZoo, Gymnasium, TorchRL.

Fork safety: vectorising wrappers (SuperSuit's `concat_vec_envs_v1(num_cpus=...)`,
AgileRL's `AsyncPettingZooVecEnv`, `multiprocessing` with the "fork" start method) fork
workers from a parent that may already have run torch ops on its OpenMP thread pool.
The pool's threads do not survive `fork`, and the child's next parallel op (k-means,
EM) waits for them forever. So a forked child of any process that imported swarm_marl
runs torch single-threaded (`torch.set_num_threads(1)`), which is also what one
environment per worker process wants. "spawn" workers start fresh and are unaffected.
"""

import os

import torch


def _single_threaded_after_fork() -> None:
    torch.set_num_threads(1)


if hasattr(os, "register_at_fork"):  # absent on Windows, which has no fork
    os.register_at_fork(after_in_child=_single_threaded_after_fork)  # once: at first import
