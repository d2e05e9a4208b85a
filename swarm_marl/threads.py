"""How swarm_marl's processes use the CPU's threads: OpenMP threads that sleep while idle.

torch runs its CPU kernels on OpenMP threads (libgomp), which by default spin for a
while after each parallel region, waiting for the next. On a quiet machine that saves
a wake-up; with another CPU-bound process on the cores the spinning threads take its
turns and it takes theirs, and a TD3 update on two threads runs several times slower
(`swarm-marl bench train` shows the two policies side by side, quiet and contended).
Threads that sleep at once (`OMP_WAIT_POLICY=PASSIVE`) cost a little on a quiet
machine and keep most of the speed beside another job.

libgomp reads the variable once, when torch loads it, so `apply_wait_policy` runs when
`swarm_marl` is imported, before anything imports torch; child processes (collector
workers, Ray actors, self-play jobs) inherit it. It does not touch a policy the user
set, and `SWARM_MARL_THREADS=torch` leaves torch's defaults alone. The thread counts
stay torch's (one per core); the wait policy changes no result, only timing.
"""

from __future__ import annotations

import os
import sys

WAIT_POLICY = "OMP_WAIT_POLICY"
"""The OpenMP variable this module sets."""
SWITCH = "SWARM_MARL_THREADS"
"""`torch`: leave torch's thread defaults as they are (what `bench train` compares with)."""
OURS, TORCH_DEFAULT = "passive", "torch"
"""The two policies: threads that sleep while idle (the default), or torch's own."""


def apply_wait_policy() -> str:
    """Make idle OpenMP threads sleep in this process and its children, where nothing
    decided otherwise; returns the policy in force (`passive`, `torch`, or `OMP_WAIT_POLICY=<value>`
    set by the user, or `torch` when torch was imported first and it is too late)."""
    if os.environ.get(SWITCH, "").lower() == TORCH_DEFAULT:
        return TORCH_DEFAULT
    user = os.environ.get(WAIT_POLICY)
    if user is not None:
        return OURS if user.upper() == "PASSIVE" else f"{WAIT_POLICY}={user}"
    if "torch" in sys.modules:  # libgomp has read its settings already
        return TORCH_DEFAULT
    os.environ[WAIT_POLICY] = "PASSIVE"
    return OURS


POLICY = apply_wait_policy()
"""The wait policy of this process (set once, at import)."""


def policy_environment(policy: str) -> dict[str, str]:
    """The environment of a child process that runs under `policy` (`passive` or `torch`)."""
    if policy not in (OURS, TORCH_DEFAULT):
        raise ValueError(f"thread policy must be {OURS!r} or {TORCH_DEFAULT!r}, got {policy!r}")
    env = {key: value for key, value in os.environ.items() if key not in (WAIT_POLICY, SWITCH)}
    if policy == OURS:
        env[WAIT_POLICY] = "PASSIVE"
    else:
        env[SWITCH] = TORCH_DEFAULT
    return env


__all__ = ["OURS", "POLICY", "SWITCH", "TORCH_DEFAULT", "WAIT_POLICY", "policy_environment"]
