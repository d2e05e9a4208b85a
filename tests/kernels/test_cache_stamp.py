"""numba's cache is dropped when any kernel source changes (it keys on one file only)."""

from swarm_marl.kernels import SOURCES_STAMP, _drop_stale_cache


def _cache_files(folder):
    cache = folder / "__pycache__"
    cache.mkdir(exist_ok=True)
    for name in ("observe._fit-1.py311.nbi", "observe._fit-1.py311.1.nbc"):
        (cache / name).write_bytes(b"compiled")
    return cache


def test_cache_survives_unchanged_sources_and_goes_when_one_changes(tmp_path):
    (tmp_path / "observe.py").write_text("x = 1\n")
    (tmp_path / "stats.py").write_text("y = 2\n")
    cache = _cache_files(tmp_path)
    assert _drop_stale_cache(tmp_path)  # no stamp yet: compiled from unknown sources
    assert not list(cache.glob("*.nb?")) and (cache / SOURCES_STAMP).is_file()
    _cache_files(tmp_path)
    assert not _drop_stale_cache(tmp_path)  # same sources: kept
    assert len(list(cache.glob("*.nb?"))) == 2
    (tmp_path / "stats.py").write_text("y = 3\n")  # a file the cached kernel calls into
    assert _drop_stale_cache(tmp_path)
    assert not list(cache.glob("*.nb?"))
    assert not _drop_stale_cache(tmp_path)


def test_a_folder_without_cache_gets_a_stamp(tmp_path):
    (tmp_path / "rng.py").write_text("z = 0\n")
    assert not _drop_stale_cache(tmp_path)
    assert (tmp_path / "__pycache__" / SOURCES_STAMP).is_file()
