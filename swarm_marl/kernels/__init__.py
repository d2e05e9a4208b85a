"""numba CPU kernels of the decision step (the engine's `numba` backend).

`dynamics` and `engagement` simulate, `stats` fits mixtures and k-means, `observe` and
`decode` assemble observations and per-unit controls, `strategies` steers the built-in
attackers, `rng` is the counter-based random streams; `backend` wires them into the
engine. Kernels compile on first call and are cached on disk (`cache=True`). numba keys
a cached kernel on its own file only, so a kernel that calls into a changed file would
load stale machine code: `_drop_stale_cache` deletes the cache beside these files when
any of them changed (a hash of all their sources).

Threading: parallel kernels run on numba's `workqueue` layer unless
`NUMBA_THREADING_LAYER` says otherwise. It is fork-safe (TorchRL's multi-process
collectors fork after the parent has run kernels; GNU OpenMP, numba's usual pick, then
aborts the child), but not safe for parallel kernels launched from several threads of
one process at once.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
from pathlib import Path

import numba

if "NUMBA_THREADING_LAYER" not in os.environ:
    numba.config.THREADING_LAYER = "workqueue"

SOURCES_STAMP = "swarm_marl_kernel_sources.sha256"


def _drop_stale_cache(folder: Path = Path(__file__).parent) -> bool:
    """Delete numba's cache files in `folder/__pycache__` if the kernels' sources differ
    from the ones they were compiled from; True when something was deleted. Only the
    default cache location is handled (not `NUMBA_CACHE_DIR`)."""
    digest = hashlib.sha256()
    for source in sorted(folder.glob("*.py")):
        digest.update(source.name.encode() + b"\0" + source.read_bytes())
    cache = folder / "__pycache__"
    stamp = cache / SOURCES_STAMP
    try:
        if stamp.read_text() == digest.hexdigest():
            return False
    except OSError:
        pass
    stale = [*cache.glob("*.nbi"), *cache.glob("*.nbc")]
    for file in stale:  # another process may get there first, or the install is read-only
        with contextlib.suppress(OSError):
            file.unlink()
    try:
        cache.mkdir(exist_ok=True)
        temporary = stamp.with_suffix(f".{os.getpid()}.tmp")
        temporary.write_text(digest.hexdigest())
        temporary.replace(stamp)
    except OSError:
        pass
    return bool(stale)


if "NUMBA_CACHE_DIR" not in os.environ:
    _drop_stale_cache()
