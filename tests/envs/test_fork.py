"""Environments work in workers forked after the parent used torch's thread pool."""

import multiprocessing
import os

import numpy as np
import pytest
import torch

from swarm_marl import make_torchrl_env, swarm_engagement_v0

WORKER_TIMEOUT_S = 120  # a deadlocked worker fails the test instead of hanging it


def step_in_worker(queue) -> None:
    env = swarm_engagement_v0.parallel_env(scenario="paper_s1")
    env.reset(seed=0)
    for _ in range(3):
        observations, *_ = env.step({"commander_0": np.zeros(21, np.float32)})
    queue.put((torch.get_num_threads(), observations["commander_0"]))


@pytest.mark.skipif(not hasattr(os, "fork"), reason="no fork on this platform")
def test_forked_worker_steps_after_a_threaded_parent_step():
    threads = torch.get_num_threads()
    torch.set_num_threads(max(2, threads))  # an OpenMP pool with workers, even on one core
    try:
        parent = make_torchrl_env("paper_s1", num_envs=64, seed=0)  # large enough to thread
        parent.rand_step(parent.reset())
        context = multiprocessing.get_context("fork")
        queue = context.Queue()
        worker = context.Process(target=step_in_worker, args=(queue,))
        worker.start()
        worker.join(WORKER_TIMEOUT_S)
        hung = worker.is_alive()
        if hung:
            worker.kill()
            worker.join()
        assert not hung, "the forked worker deadlocked"
        assert worker.exitcode == 0
        worker_threads, observation = queue.get(timeout=10)
        assert worker_threads == 1
        assert observation.shape == (63,) and np.isfinite(observation).all()
        assert torch.get_num_threads() == max(2, threads)  # the parent keeps its threads
    finally:
        torch.set_num_threads(threads)
