"""The payoff table as data on disk: one long-format CSV row per (commander, adversary).

``payoff.csv`` columns (returns from the commander's side)::

    commander, adversary, episodes, mean_return, std_return, ci_low, ci_high,
    elimination_rate, leak_rate

- ``std_return`` is the sample standard deviation of episode returns (``ddof=1``, 0 for
  one episode), as ``torch.std`` gives by default.
- ``ci_low``, ``ci_high``: the 95% percentile bootstrap interval of the mean return, the
  episodes resampled with replacement (`evaluation.intervals.mean_ci`, fixed seed, so
  the same episodes give the same interval). An entry pooled from two evaluations
  (:meth:`PayoffEntry.pooled`) and a table written before these columns existed get
  the normal-approximation interval ``mean ± 1.96 std / sqrt(episodes)`` instead.
- ``elimination_rate`` and ``leak_rate`` are means over episodes of the per-episode
  fraction of attackers eliminated / leaked (as ``evaluation.EpisodeFigures.summary``).

Writes are atomic (unique temporary file in the same folder, fsync, ``os.replace``), so
a reader sees the old or the new table, never a mixture. One process writes a given
file; parallel evaluation jobs each write their own table and a coordinator combines
them with :meth:`PayoffTable.merge`.

Duplicates *(choice)*: adding a pair that is already present is refused by default,
because with fixed evaluation seeds a second evaluation usually repeats the same
episodes and pooling them would overstate the episode count. Pass
``on_duplicate="merge"`` when the episodes are disjoint (fresh seeds): counts, means and
standard deviations then combine exactly (:meth:`PayoffEntry.pooled`), or
``on_duplicate="replace"`` to overwrite.
"""

from __future__ import annotations

import csv
import io
import math
import warnings
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Literal

import numpy as np

from swarm_marl.core.sides import SIDES
from swarm_marl.evaluation.intervals import mean_ci
from swarm_marl.files import atomic_write_bytes

FILENAME = "payoff.csv"
MATRIX_FIELDS = (
    "episodes",
    "mean_return",
    "std_return",
    "ci_low",
    "ci_high",
    "elimination_rate",
    "leak_rate",
)
_NORMAL_95 = 1.959963984540054  # two-sided 95% quantile of the standard normal

OnDuplicate = Literal["error", "merge", "replace"]
Pair = tuple[str, str]  # (commander, adversary)


class PayoffTableError(RuntimeError):
    """A payoff table that cannot be read or an update that cannot be applied."""


REMEDY_ROW = "fix or delete that line (a missing row is filled in again on the next run)"
"""What to do about an unreadable row: a self-play run reads a missing row back from its
job file under `jobs/payoff/` (or plays it again), a tournament plays it again."""
REMEDY_FILE = "fix the header or delete the file (its rows are filled in again on the next run)"


@dataclass(frozen=True)
class PayoffEntry:
    """Evaluation figures of one commander against one adversary."""

    commander: str
    adversary: str
    episodes: int
    mean_return: float
    std_return: float
    ci_low: float
    ci_high: float
    elimination_rate: float
    leak_rate: float

    def __post_init__(self) -> None:
        for name in SIDES:
            value = getattr(self, name)
            if (
                not isinstance(value, str)
                or not value
                or value != value.strip()
                or any(char in value for char in "\r\n\x00")
            ):
                raise ValueError(
                    f"{name} must be a non-empty one-line name without edge spaces, got {value!r}"
                )
        if int(self.episodes) != self.episodes or self.episodes < 1:
            raise ValueError(f"episodes must be a positive integer, got {self.episodes!r}")
        object.__setattr__(self, "episodes", int(self.episodes))
        for name in ("mean_return", "std_return", "ci_low", "ci_high"):
            value = float(getattr(self, name))
            if not math.isfinite(value):
                raise ValueError(f"{name} must be finite, got {value!r}")
            object.__setattr__(self, name, value)
        for name in ("elimination_rate", "leak_rate"):
            value = float(getattr(self, name))
            if not math.isfinite(value):
                raise ValueError(f"{name} must be finite, got {value!r}")
            object.__setattr__(self, name, value)
        if self.std_return < 0.0:
            raise ValueError(f"std_return must be non-negative, got {self.std_return!r}")
        if self.ci_low > self.ci_high:
            raise ValueError(
                f"ci_low must not exceed ci_high, got [{self.ci_low!r}, {self.ci_high!r}]"
            )
        for name in ("elimination_rate", "leak_rate"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must lie in [0, 1], got {getattr(self, name)!r}")

    @property
    def pair(self) -> Pair:
        return (self.commander, self.adversary)

    @classmethod
    def from_episodes(
        cls,
        commander: str,
        adversary: str,
        returns: Sequence[float] | np.ndarray,
        elimination_rates: Sequence[float] | np.ndarray,
        leak_rates: Sequence[float] | np.ndarray,
    ) -> PayoffEntry:
        """Summarise per-episode figures ``(episodes,)`` into one entry."""
        values = np.asarray(returns, dtype=np.float64).reshape(-1)
        eliminated = np.asarray(elimination_rates, dtype=np.float64).reshape(-1)
        leaked = np.asarray(leak_rates, dtype=np.float64).reshape(-1)
        if not values.size or values.shape != eliminated.shape or values.shape != leaked.shape:
            raise ValueError(
                f"need one return, elimination rate and leak rate per episode, got "
                f"{values.size}, {eliminated.size}, {leaked.size}"
            )
        mean, low, high = mean_ci(values)
        return cls(
            commander=commander,
            adversary=adversary,
            episodes=values.size,
            mean_return=mean,
            std_return=float(values.std(ddof=1)) if values.size > 1 else 0.0,
            ci_low=low,
            ci_high=high,
            elimination_rate=float(eliminated.mean()),
            leak_rate=float(leaked.mean()),
        )

    @classmethod
    def with_normal_interval(
        cls,
        commander: str,
        adversary: str,
        episodes: int,
        mean_return: float,
        std_return: float,
        elimination_rate: float,
        leak_rate: float,
    ) -> PayoffEntry:
        """An entry from summary figures only: ``mean ± 1.96 std / sqrt(episodes)``."""
        half = _NORMAL_95 * float(std_return) / math.sqrt(max(int(episodes), 1))
        return cls(
            commander,
            adversary,
            episodes,
            mean_return,
            std_return,
            float(mean_return) - half,
            float(mean_return) + half,
            elimination_rate,
            leak_rate,
        )

    @classmethod
    def from_dict(cls, data: dict[str, object]) -> PayoffEntry:
        """An entry from its JSON fields (extra keys ignored; without an interval, the
        normal approximation, as in a job file written before intervals existed)."""
        known = {name: data[name] for name in COLUMNS if name in data}
        if "ci_low" not in known or "ci_high" not in known:
            legacy = {k: v for k, v in known.items() if k not in ("ci_low", "ci_high")}
            return cls.with_normal_interval(**legacy)  # type: ignore[arg-type]
        return cls(**known)  # type: ignore[arg-type]

    def pooled(self, other: PayoffEntry) -> PayoffEntry:
        """This entry and ``other`` (same pair, disjoint episodes) as one evaluation."""
        if other.pair != self.pair:
            raise ValueError(f"cannot pool different pairs {self.pair} and {other.pair}")
        n1, n2 = self.episodes, other.episodes
        total = n1 + n2
        mean = (n1 * self.mean_return + n2 * other.mean_return) / total
        # Sum of squared deviations about the pooled mean, from each part's own.
        squares = (
            (n1 - 1) * self.std_return**2
            + (n2 - 1) * other.std_return**2
            + n1 * (self.mean_return - mean) ** 2
            + n2 * (other.mean_return - mean) ** 2
        )
        return PayoffEntry.with_normal_interval(
            commander=self.commander,
            adversary=self.adversary,
            episodes=total,
            mean_return=mean,
            std_return=math.sqrt(max(squares, 0.0) / (total - 1)),
            elimination_rate=(n1 * self.elimination_rate + n2 * other.elimination_rate) / total,
            leak_rate=(n1 * self.leak_rate + n2 * other.leak_rate) / total,
        )

    def to_row(self) -> list[str]:
        # repr round-trips floats exactly.
        return [
            self.commander,
            self.adversary,
            str(self.episodes),
            *(repr(getattr(self, name)) for name in COLUMNS[3:]),
        ]

    @classmethod
    def from_row(cls, row: Sequence[str], columns: Sequence[str] | None = None) -> PayoffEntry:
        """An entry from one CSV row under `columns` (default: :data:`COLUMNS`; the
        header without the interval, :data:`LEGACY_COLUMNS`, is read too)."""
        columns = tuple(columns or COLUMNS)
        if len(row) != len(columns):
            raise ValueError(f"expected {len(columns)} fields, got {len(row)}")
        values = dict(zip(columns, row, strict=True))
        if not values["episodes"].isdigit():
            raise ValueError(f"episodes must be a positive integer, got {values['episodes']!r}")
        data: dict[str, object] = {
            name: (text if name in SIDES else int(text) if name == "episodes" else float(text))
            for name, text in values.items()
        }
        return cls.from_dict(data)


COLUMNS = tuple(field.name for field in fields(PayoffEntry))  # the CSV header, in order
LEGACY_COLUMNS = tuple(name for name in COLUMNS if name not in ("ci_low", "ci_high"))
"""The header of tables written before the interval columns (still read)."""


def _to_csv(entries: Iterable[PayoffEntry]) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(COLUMNS)
    writer.writerows(entry.to_row() for entry in entries)
    return buffer.getvalue()


def _resolve(path: str | Path) -> Path:
    path = Path(path)
    return path / FILENAME if path.suffix != ".csv" else path


class PayoffTable:
    """Payoff entries keyed by (commander, adversary), backed by one CSV file.

    ``PayoffTable(path)`` starts empty; :meth:`load` reads an existing file. ``path`` is
    the CSV file or a folder (then ``folder / "payoff.csv"``). Every :meth:`add` rewrites
    the file atomically.
    """

    def __init__(self, path: str | Path, entries: Iterable[PayoffEntry] = ()) -> None:
        self.path = _resolve(path)
        self._entries: dict[Pair, PayoffEntry] = self._combined({}, entries, "error")

    # ---- reading -----------------------------------------------------------------------

    @classmethod
    def load(cls, path: str | Path) -> PayoffTable:
        """Read ``path``; a missing file gives an empty table, a torn last line is dropped.

        The writer ends every line with a newline, so a last line without one is a
        partial write (power loss during an append or a copy): it is dropped with a
        warning. Any other unreadable line raises :class:`PayoffTableError`.
        """
        table = cls(path)
        if not table.path.exists():
            return table
        text = table.path.read_bytes().decode("utf-8", errors="replace")
        lines = text.splitlines(keepends=True)
        if not lines:
            return table
        header = tuple(next(csv.reader([lines[0]]), []))
        if header not in (COLUMNS, LEGACY_COLUMNS):
            raise PayoffTableError(
                f"{table.path}, line 1: header {list(header)} is not the payoff header "
                f"{list(COLUMNS)}; {REMEDY_FILE}"
            )
        last = len(lines)
        for number, line in enumerate(lines[1:], start=2):
            torn_reason = None
            if number == last and not line.endswith(("\n", "\r")):
                torn_reason = "no line end"
            elif not line.strip():
                continue
            else:
                try:
                    entry = PayoffEntry.from_row(next(csv.reader([line])), header)
                except (ValueError, csv.Error) as exc:
                    if number != last:
                        raise PayoffTableError(
                            f"{table.path}, line {number}: {exc}; {REMEDY_ROW}"
                        ) from None
                    torn_reason = str(exc)
            if torn_reason is not None:
                warnings.warn(
                    f"{table.path}: dropping torn last line {number} {line!r} "
                    f"({torn_reason}: a partial write)",
                    RuntimeWarning,
                    stacklevel=2,
                )
                break
            if entry.pair in table._entries:
                raise PayoffTableError(
                    f"{table.path}, line {number}: pair {entry.pair} appears twice (tables "
                    f"combine with PayoffTable.merge, not by concatenating files); {REMEDY_ROW}"
                )
            table._entries[entry.pair] = entry
        return table

    def __len__(self) -> int:
        return len(self._entries)

    def __contains__(self, pair: object) -> bool:
        return pair in self._entries

    def __iter__(self) -> Iterator[PayoffEntry]:
        return iter(self._entries.values())

    def get(self, commander: str, adversary: str) -> PayoffEntry | None:
        """The entry for one pair, or None if it has not been evaluated."""
        return self._entries.get((commander, adversary))

    @property
    def commanders(self) -> list[str]:
        """Commander names in first-added order."""
        return list(dict.fromkeys(commander for commander, _ in self._entries))

    @property
    def adversaries(self) -> list[str]:
        """Adversary names in first-added order."""
        return list(dict.fromkeys(adversary for _, adversary in self._entries))

    def missing(self, commanders: Sequence[str], adversaries: Sequence[str]) -> list[Pair]:
        """Pairs of ``commanders x adversaries`` with no entry, row-major order."""
        return [
            (commander, adversary)
            for commander in commanders
            for adversary in adversaries
            if (commander, adversary) not in self._entries
        ]

    def matrix(
        self,
        commanders: Sequence[str],
        adversaries: Sequence[str],
        field: str = "mean_return",
    ) -> np.ndarray:
        """``(len(commanders), len(adversaries))`` array of ``field``, NaN where missing."""
        if field not in MATRIX_FIELDS:
            raise ValueError(f"unknown payoff field {field!r}; allowed: {list(MATRIX_FIELDS)}")
        values = np.full((len(commanders), len(adversaries)), np.nan)
        for row, commander in enumerate(commanders):
            for col, adversary in enumerate(adversaries):
                entry = self._entries.get((commander, adversary))
                if entry is not None:
                    values[row, col] = getattr(entry, field)
        return values

    # ---- writing -----------------------------------------------------------------------

    @staticmethod
    def _combined(
        entries: dict[Pair, PayoffEntry], new: Iterable[PayoffEntry], on_duplicate: OnDuplicate
    ) -> dict[Pair, PayoffEntry]:
        """A copy of ``entries`` with ``new`` applied; raises before anything changes."""
        if on_duplicate not in ("error", "merge", "replace"):
            raise ValueError(
                f"unknown on_duplicate {on_duplicate!r}; allowed: ['error', 'merge', 'replace']"
            )
        combined = dict(entries)
        for entry in new:
            current = combined.get(entry.pair)
            if current is None or on_duplicate == "replace":
                combined[entry.pair] = entry
            elif on_duplicate == "merge":
                combined[entry.pair] = current.pooled(entry)
            else:
                raise PayoffTableError(
                    f"pair {entry.pair} is already in the table ({current.episodes} episodes); "
                    "pass on_duplicate='merge' for disjoint episodes or 'replace' to overwrite"
                )
        return combined

    def _commit(self, entries: dict[Pair, PayoffEntry]) -> None:
        # Write first: memory changes only once the file holds the same table.
        atomic_write_bytes(self.path, _to_csv(entries.values()).encode("utf-8"))
        self._entries = entries

    def add(self, entry: PayoffEntry, on_duplicate: OnDuplicate = "error") -> PayoffEntry:
        """Add or update one pair and rewrite the file atomically; returns the stored entry."""
        self._commit(self._combined(self._entries, [entry], on_duplicate))
        return self._entries[entry.pair]

    def merge(
        self, other: Iterable[PayoffEntry], on_duplicate: OnDuplicate = "error"
    ) -> PayoffTable:
        """Take every entry of ``other`` (e.g. one evaluation job's table) and save."""
        self._commit(self._combined(self._entries, other, on_duplicate))
        return self

    def to_csv(self) -> str:
        """The table as CSV text, header first, rows in insertion order."""
        return _to_csv(self._entries.values())

    def save(self) -> Path:
        """Write the whole table to :attr:`path` atomically."""
        return atomic_write_bytes(self.path, self.to_csv().encode("utf-8"))

    def to_records(self) -> list[dict[str, object]]:
        """Entries as plain dicts (column name -> value)."""
        return [asdict(entry) for entry in self._entries.values()]


def in_plan_order(table: PayoffTable, planned: Sequence[Pair]) -> PayoffTable:
    """`table` with the `planned` pairs last, in plan order, saved: the file does not depend
    on the order in which a distributed executor completed them."""
    planned_set = set(planned)
    entries = [entry for entry in table if entry.pair not in planned_set]
    entries += [table.get(*pair) for pair in planned if pair in table]
    ordered = PayoffTable(table.path, entries)
    if ordered.to_csv() != table.to_csv():
        ordered.save()
    return ordered
