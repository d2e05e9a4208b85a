"""Payoff table on disk: round trip, missing pairs, pooling, torn lines, atomic writes."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from swarm_marl import files as files_module
from swarm_marl.files import FileWriteError
from swarm_marl.selfplay.payoff import COLUMNS, PayoffEntry, PayoffTable, PayoffTableError


def entry(commander: str, adversary: str, mean: float = 1.0, episodes: int = 8) -> PayoffEntry:
    return PayoffEntry.with_normal_interval(commander, adversary, episodes, mean, 0.5, 0.75, 0.125)


def test_columns_are_the_documented_header() -> None:
    assert COLUMNS == (
        "commander",
        "adversary",
        "episodes",
        "mean_return",
        "std_return",
        "ci_low",
        "ci_high",
        "elimination_rate",
        "leak_rate",
    )


def test_an_entry_from_episodes_carries_the_bootstrap_interval_of_its_mean() -> None:
    returns = np.array([0.0, 1.0, 4.0, -2.0, 3.5, 0.25, 7.0, -1.0])
    made = PayoffEntry.from_episodes("c", "a", returns, np.full(8, 0.5), np.zeros(8))
    # independently: 2,000 percentile-bootstrap means of the resampled episodes
    rng = np.random.default_rng(0)
    draws = returns[rng.integers(0, 8, size=(2_000, 1, 1, 8))].mean(axis=-1).reshape(-1)
    low, high = np.quantile(draws, [0.025, 0.975])
    assert made.ci_low == pytest.approx(low, abs=1e-12)
    assert made.ci_high == pytest.approx(high, abs=1e-12)
    assert made.ci_low < made.mean_return < made.ci_high
    assert made.std_return == pytest.approx(returns.std(ddof=1))


def test_a_table_without_the_interval_columns_still_loads(tmp_path: Path) -> None:
    (tmp_path / "payoff.csv").write_text(
        "commander,adversary,episodes,mean_return,std_return,elimination_rate,leak_rate\n"
        "c,a,16,2.0,4.0,0.5,0.25\n"
    )
    loaded = PayoffTable.load(tmp_path).get("c", "a")
    assert loaded is not None and loaded.episodes == 16
    # the normal approximation: mean ± 1.96 · 4 / sqrt(16)
    assert loaded.ci_low == pytest.approx(2.0 - 1.959963984540054)
    assert loaded.ci_high == pytest.approx(2.0 + 1.959963984540054)


def test_round_trip_is_exact(tmp_path: Path) -> None:
    table = PayoffTable(tmp_path)
    assert table.path == tmp_path / "payoff.csv"
    stored = [
        entry("commander_g000", "adversary_g000", mean=0.1 + 0.2),
        entry("commander_g000", "scripted:direct", mean=-1e-17),
        entry("commander, with comma", 'adversary "quoted"', mean=12345.678901234567),
    ]
    for item in stored:
        table.add(item)
    loaded = PayoffTable.load(tmp_path / "payoff.csv")
    assert list(loaded) == stored
    assert loaded.commanders == ["commander_g000", "commander, with comma"]
    header = (tmp_path / "payoff.csv").read_text().splitlines()[0]
    assert header == ",".join(COLUMNS)
    assert len(PayoffTable.load(tmp_path / "absent.csv")) == 0


def test_missing_pairs_and_matrix(tmp_path: Path) -> None:
    table = PayoffTable(tmp_path)
    table.add(entry("c0", "a0", mean=1.0))
    table.add(entry("c1", "a1", mean=-2.0))
    table.add(entry("c1", "a0", mean=3.0))
    commanders, adversaries = ["c0", "c1", "c2"], ["a0", "a1"]
    assert table.missing(commanders, adversaries) == [("c0", "a1"), ("c2", "a0"), ("c2", "a1")]
    assert table.missing(["c1"], ["a0", "a1"]) == []
    values = table.matrix(commanders, adversaries)
    expected = np.array([[1.0, np.nan], [3.0, -2.0], [np.nan, np.nan]])
    np.testing.assert_array_equal(values, expected)
    np.testing.assert_array_equal(table.matrix(["c1"], ["a1", "a0"], "episodes"), [[8, 8]])
    assert ("c1", "a0") in table and table.get("c0", "a1") is None
    with pytest.raises(ValueError, match="allowed"):
        table.matrix(commanders, adversaries, "wins")


def test_duplicates_refused_merged_exactly_or_replaced(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    returns = rng.normal(2.0, 3.0, size=37)
    eliminated, leaked = rng.uniform(size=37), rng.uniform(size=37)
    first = PayoffEntry.from_episodes("c", "a", returns[:12], eliminated[:12], leaked[:12])
    second = PayoffEntry.from_episodes("c", "a", returns[12:], eliminated[12:], leaked[12:])
    whole = PayoffEntry.from_episodes("c", "a", returns, eliminated, leaked)

    table = PayoffTable(tmp_path)
    table.add(first)
    with pytest.raises(PayoffTableError, match="on_duplicate='merge'"):
        table.add(second)
    assert table.get("c", "a") == first  # a refused update changes nothing
    pooled = table.add(second, on_duplicate="merge")
    assert pooled.episodes == 37
    for name in ("mean_return", "std_return", "elimination_rate", "leak_rate"):
        assert getattr(pooled, name) == pytest.approx(getattr(whole, name), rel=1e-12)
    assert pooled.std_return == pytest.approx(np.std(returns, ddof=1), rel=1e-12)
    assert PayoffTable.load(tmp_path).get("c", "a") == pooled
    replaced = table.add(first, on_duplicate="replace")
    assert replaced == first


def test_merge_tables_from_parallel_jobs(tmp_path: Path) -> None:
    job_a = PayoffTable(tmp_path / "job_a", [entry("c0", "a0"), entry("c0", "a1")])
    job_a.save()
    job_b = PayoffTable(tmp_path / "job_b", [entry("c1", "a0")])
    job_b.save()
    combined = PayoffTable(tmp_path / "main")
    for job in ("job_a", "job_b"):
        combined.merge(PayoffTable.load(tmp_path / job))
    assert combined.missing(["c0", "c1"], ["a0", "a1"]) == [("c1", "a1")]
    assert len(PayoffTable.load(tmp_path / "main")) == 3
    with pytest.raises(PayoffTableError, match="already"):
        combined.merge(PayoffTable.load(tmp_path / "job_b"))
    assert len(PayoffTable.load(tmp_path / "main")) == 3  # nothing half-applied


@pytest.mark.parametrize(
    "torn",
    ["c2,a0,8,1.5,0.2", "c2,a0,8,1.5,0.2,0.5,0.25", "c2,a0,8,1.5,0.2,0.5\n", "\x00\x00\x00\n"],
    ids=["short-no-newline", "complete-fields-no-newline", "short-with-newline", "nul-bytes"],
)
def test_torn_last_line_is_dropped_with_a_warning(tmp_path: Path, torn: str) -> None:
    table = PayoffTable(tmp_path, [entry("c0", "a0"), entry("c1", "a0")])
    table.save()
    with open(table.path, "a", encoding="utf-8") as handle:
        handle.write(torn)
    with pytest.warns(RuntimeWarning, match="torn last line"):
        loaded = PayoffTable.load(tmp_path)
    assert [item.pair for item in loaded] == [("c0", "a0"), ("c1", "a0")]


def test_clean_file_loads_without_warnings_and_bad_middle_line_raises(tmp_path: Path) -> None:
    table = PayoffTable(tmp_path, [entry("c0", "a0"), entry("c1", "a0")])
    table.save()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert len(PayoffTable.load(tmp_path)) == 2
    lines = table.path.read_text().splitlines(keepends=True)
    lines.insert(2, "c9,a9,not-a-number,1,1,1,1\n")
    table.path.write_text("".join(lines))
    with pytest.raises(PayoffTableError, match="line 3"):
        PayoffTable.load(tmp_path)
    table.path.write_text("commander,adversary\n")
    with pytest.raises(PayoffTableError, match="header"):
        PayoffTable.load(tmp_path)


def test_atomic_write_leaves_no_temporary_files(tmp_path: Path) -> None:
    table = PayoffTable(tmp_path)
    for index in range(5):
        table.add(entry(f"c{index}", "a0"))
    assert sorted(path.name for path in tmp_path.iterdir()) == ["payoff.csv"]


def test_failed_write_keeps_old_file_and_memory(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    table = PayoffTable(tmp_path)
    table.add(entry("c0", "a0"))
    before = table.path.read_bytes()

    def failing_replace(source: str, destination: str) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(files_module.os, "replace", failing_replace)
    with pytest.raises(FileWriteError, match="disk is full"):
        table.add(entry("c1", "a0"))
    assert table.path.read_bytes() == before
    assert ("c1", "a0") not in table
    assert sorted(path.name for path in tmp_path.iterdir()) == ["payoff.csv"]


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"episodes": 0}, "episodes"),
        ({"std_return": -1.0}, "std_return"),
        ({"leak_rate": 1.5}, "leak_rate"),
        ({"mean_return": float("nan")}, "mean_return"),
        ({"commander": "two\nlines"}, "commander"),
        ({"ci_low": 1.0, "ci_high": -1.0}, "ci_low must not exceed ci_high"),
        ({"ci_high": float("inf")}, "ci_high"),
    ],
    ids=[
        "no-episodes",
        "negative-std",
        "rate-above-one",
        "nan-return",
        "newline-name",
        "crossed-interval",
        "infinite-interval",
    ],
)
def test_invalid_entries_are_rejected(fields: dict[str, object], message: str) -> None:
    values: dict[str, object] = {
        "commander": "c",
        "adversary": "a",
        "episodes": 4,
        "mean_return": 0.0,
        "std_return": 0.0,
        "ci_low": 0.0,
        "ci_high": 0.0,
        "elimination_rate": 0.5,
        "leak_rate": 0.5,
        **fields,
    }
    with pytest.raises(ValueError, match=message):
        PayoffEntry(**values)  # type: ignore[arg-type]
