"""What every experiment script records with its figures: where result files go, the
hardware and software that measured them, and the command that produced them.

A result file is a CSV table under `docs/results/<experiment>/`: one row per figure or
per match-up, and on every row the columns of `HARDWARE_COLUMNS` plus `command`,
`source` and `date`. `experiments/make_results_pages.py` turns these files into the
pages of `docs/results/`.
"""

from __future__ import annotations

import csv
import datetime
import os
import platform
import shlex
import sys
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import torch

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results"
HARDWARE_COLUMNS = ("cpu_model", "cores", "torch", "torch_threads", "python", "platform")
META_COLUMNS = (*HARDWARE_COLUMNS, "command", "source", "date")
MEASURED = "measured"


def cpu_model() -> str:
    """The CPU's model name (`/proc/cpuinfo` on Linux, else what `platform` knows)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def hardware() -> dict[str, str]:
    """The columns of `HARDWARE_COLUMNS` for this process."""
    return {
        "cpu_model": cpu_model(),
        "cores": str(os.cpu_count()),
        "torch": torch.__version__,
        "torch_threads": str(torch.get_num_threads()),
        "python": platform.python_version(),
        "platform": platform.platform(),
    }


def command_line() -> str:
    """The command that runs this script with its arguments, from the repository root."""
    script = Path(sys.argv[0]).resolve()
    if script.is_relative_to(ROOT):
        script = script.relative_to(ROOT)
    return shlex.join(["python", str(script), *sys.argv[1:]])


def flatten(row: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """One CSV row from a nested figure: `{"return": {"mean": m, "ci95": [lo, hi]}}` ->
    `return_mean`, `return_ci95_low`, `return_ci95_high`; other lists joined by " / "."""
    flat: dict[str, Any] = {}
    for key, value in row.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            flat.update(flatten(value, f"{name}_"))
        elif isinstance(value, list | tuple) and key.endswith("ci95") and len(value) == 2:
            flat[f"{name}_low"], flat[f"{name}_high"] = value
        elif isinstance(value, list | tuple):
            flat[name] = " / ".join(str(item) for item in value)
        else:
            flat[name] = value
    return flat


def write_results(path: Path, rows: Iterable[Mapping[str, Any]]) -> Path:
    """Write `rows` (flattened) as a CSV table with this run's hardware, command, source
    and date on every row; the columns are the rows' keys in first-seen order."""
    meta = {
        **hardware(),
        "command": command_line(),
        "source": MEASURED,
        "date": datetime.date.today().isoformat(),
    }
    table = [{**flatten(row), **meta} for row in rows]
    columns: dict[str, None] = {}
    for row in table:
        columns.update(dict.fromkeys(row))
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(columns), restval="")
        writer.writeheader()
        writer.writerows(table)
    print(f"results: {path}", flush=True)
    return path


def default_results(experiment: str, name: str | None = None) -> Path:
    """`docs/results/<experiment>/<name>.csv` (name: the experiment's)."""
    return RESULTS / experiment / f"{name or experiment}.csv"
