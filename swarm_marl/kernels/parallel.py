"""When kernels run environments in parallel, and one body compiled both ways.

A batch driver is written once, with `prange` over environments (or blocks of them),
and compiled twice from that source: serially (`prange` then runs as `range`) for small
batches, where starting numba's threads costs more than it saves, and with
`parallel=True` from `PARALLEL_FROM` environments on.
"""

from __future__ import annotations

import types
from collections.abc import Callable
from typing import Any

import numba
from numba import njit

PARALLEL_FROM = 8
"""Batch size from which every kernel spreads environments over numba's threads."""


def runs_parallel(num_envs: int) -> bool:
    """Whether a batch of `num_envs` environments runs on the parallel driver."""
    return num_envs >= PARALLEL_FROM


def parallel_chunks(num_envs: int) -> int:
    """Blocks of environments a parallel driver hands out: a few per thread (balance),
    each with its scratch arrays allocated once."""
    return max(1, min(num_envs, 4 * numba.get_num_threads()))


class BatchDriver:
    """A driver body compiled serial and parallel; call it with `parallel=`."""

    def __init__(self, body: Callable[..., Any], **options: Any) -> None:
        self.serial = njit(**options)(body)
        # numba's cache names entries by the function's qualified name, not its flags:
        # the parallel build gets a copy of the function under a name of its own.
        twin = types.FunctionType(
            body.__code__, body.__globals__, f"{body.__name__}_parallel", body.__defaults__
        )
        twin.__qualname__ = f"{body.__qualname__}_parallel"
        twin.__module__ = body.__module__
        twin.__doc__ = body.__doc__
        self.parallel = njit(parallel=True, **options)(twin)
        self.__doc__ = body.__doc__

    def __call__(self, *args: Any, parallel: bool) -> Any:
        return (self.parallel if parallel else self.serial)(*args)


def batch_driver(**options: Any) -> Callable[[Callable[..., Any]], BatchDriver]:
    """Decorator: `@batch_driver(cache=True)` on a body looping `prange` over the batch."""
    return lambda body: BatchDriver(body, **options)


__all__ = ["PARALLEL_FROM", "BatchDriver", "batch_driver", "parallel_chunks", "runs_parallel"]
