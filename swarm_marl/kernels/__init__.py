"""numba CPU kernels of the decision step (the engine's `numba` backend).

`dynamics` and `engagement` simulate, `stats` fits mixtures and k-means, `observe` and
`decode` assemble observations and per-unit controls, `strategies` steers the built-in
attackers, `rng` is the counter-based random streams; `backend` wires them into the
engine. Kernels compile on first call and are cached on disk (`cache=True`).

Threading: parallel kernels run on numba's `workqueue` layer unless
`NUMBA_THREADING_LAYER` says otherwise. It is fork-safe (TorchRL's multi-process
collectors fork after the parent has run kernels; GNU OpenMP, numba's usual pick, then
aborts the child), but not safe for parallel kernels launched from several threads of
one process at once.
"""

from __future__ import annotations

import os

import numba

if "NUMBA_THREADING_LAYER" not in os.environ:
    numba.config.THREADING_LAYER = "workqueue"
