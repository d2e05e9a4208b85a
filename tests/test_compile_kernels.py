"""`swarm-marl compile`: every kernel the engine runs is in numba's cache afterwards."""

from __future__ import annotations

from pathlib import Path

import pytest

import swarm_marl
from swarm_marl.bench.compile_kernels import cached_kernels
from swarm_marl.cli import main

ENGINE_KERNELS = (
    "step._step_batch",  # the fused step, serial
    "step._step_batch_parallel",
    "engagement._simulate_batch",  # the phases one by one
    "observe._observe_batch",
    "decode._decode_batch",
    "strategies._direct_batch",
    "strategies._spread_batch",
    "stats._kmeans_batch",
    "stats._fit_gmm_batch_parallel",
)


def test_compile_leaves_every_engine_kernel_cached(capsys, monkeypatch):
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    assert main(["compile"]) == 0
    out = capsys.readouterr().out
    assert "numba kernels:" in out and "cached" in out
    cache = Path(swarm_marl.__file__).parent / "kernels" / "__pycache__"
    missing = [name for name in ENGINE_KERNELS if not list(cache.glob(f"{name}-*.nbi"))]
    assert missing == []
    assert cached_kernels() >= len(ENGINE_KERNELS)


@pytest.mark.parametrize("count", [0, 3])
def test_cached_kernels_counts_numba_cache_dir(tmp_path, monkeypatch, count):
    for index in range(count):
        folder = tmp_path / f"pkg{index}"
        folder.mkdir()
        (folder / f"kernel-{index}.py311.1.nbc").write_bytes(b"")
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    assert cached_kernels() == count
