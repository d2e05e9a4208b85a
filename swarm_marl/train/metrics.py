"""Training metrics: the run's `metrics.csv`, batch figures, and the reward-curve picture.

`metrics.csv` is long format, one row per value: `frames, key, value`, with namespaced
keys (`train/reward`, `eval/return`, `loss/qvalue`, `perf/fps`, `curriculum/stage`).
"""

from __future__ import annotations

import contextlib
import csv
import importlib.util
import io
import warnings
from pathlib import Path

import torch

from swarm_marl.config import ConfigError
from swarm_marl.files import FileWriteError, atomic_write, atomic_write_text, describe_os_error

HEADER = ["frames", "key", "value"]


def _parse_row(row: list[str]) -> tuple[int, str, float] | None:
    if len(row) != 3:
        return None
    try:
        return int(row[0]), row[1], float(row[2])
    except ValueError:
        return None


def _clean_rows(path: Path, keep_until_frames: int | None) -> str | None:
    """The file's text without torn or unreadable rows and rows past `keep_until_frames`.

    Returns None when nothing needs to change.
    """
    text = path.read_text(errors="replace")
    lines = text.splitlines(keepends=True)
    if not lines:
        return None
    kept, torn, unreadable, later = [lines[0]], 0, 0, 0
    if lines[0].strip() != ",".join(HEADER):
        raise ConfigError(f"{path}: not a metrics file (header {lines[0].strip()!r})")
    for index, line in enumerate(lines[1:], start=1):
        last = index == len(lines) - 1
        row = _parse_row(next(csv.reader([line]), []))
        if last and not line.endswith("\n"):
            torn += 1
        elif row is None:
            unreadable += 1
        elif keep_until_frames is not None and row[0] > keep_until_frames:
            later += 1
        else:
            kept.append(line)
    if torn or unreadable:
        warnings.warn(
            f"{path}: dropped {torn} torn last line(s) and {unreadable} unreadable row(s) "
            "(an interrupted write)",
            stacklevel=3,
        )
    if not (torn or unreadable or later):
        return None
    return "".join(kept)


class MetricsLog:
    """Append-only CSV of (frames, key, value), optionally mirrored to TensorBoard.

    `keep_until_frames` (on resume): rows logged after the checkpoint being resumed
    are cut, so nothing is logged twice; a torn last line is dropped with a warning.
    With `tensorboard_dir`, every value also goes to TorchRL's `TensorboardLogger`.
    """

    def __init__(
        self,
        path: Path,
        tensorboard_dir: Path | None = None,
        keep_until_frames: int | None = None,
    ) -> None:
        self.path = path
        self.tensorboard = _tensorboard_logger(tensorboard_dir) if tensorboard_dir else None
        if path.exists():
            cleaned = _clean_rows(path, keep_until_frames)
            if cleaned is not None:
                atomic_write_text(path, cleaned)
        else:
            atomic_write_text(path, ",".join(HEADER) + "\n")
        try:
            self.handle = open(path, "a", newline="")  # noqa: SIM115  (kept open for the run)
        except OSError as exc:
            raise FileWriteError(describe_os_error(path, exc), exc.errno) from None
        self.writer = csv.writer(self.handle)

    def log(self, frames: int, values: dict[str, float]) -> None:
        try:
            for key, value in values.items():
                self.writer.writerow([frames, key, f"{value:.6g}"])
            self.handle.flush()
        except OSError as exc:
            raise FileWriteError(describe_os_error(self.path, exc), exc.errno) from None
        if self.tensorboard is not None:
            for key, value in values.items():
                self.tensorboard.log_scalar(key, float(value), step=frames)

    def close(self) -> None:
        # a failed flush was reported by `log`; the next resume cleans the torn tail
        with contextlib.suppress(OSError):
            self.handle.close()
        if self.tensorboard is not None:
            self.tensorboard.experiment.close()


def _tensorboard_logger(log_dir: Path):
    """TorchRL's TensorboardLogger writing to `log_dir` (clear error if not installed)."""
    if importlib.util.find_spec("tensorboard") is None:
        raise ConfigError(
            "tensorboard: true needs the tensorboard package; "
            'install it with pip install "swarm-marl[tensorboard]"'
        )
    from torchrl.record.loggers import TensorboardLogger  # needs the optional tensorboard

    return TensorboardLogger(exp_name=log_dir.name, log_dir=str(log_dir.parent))


def read_metrics(path: Path) -> dict[str, list[tuple[int, float]]]:
    """metrics.csv as key -> [(frames, value), ...] (unreadable rows skipped)."""
    series: dict[str, list[tuple[int, float]]] = {}
    with open(path, newline="") as handle:
        for row in list(csv.reader(handle))[1:]:
            parsed = _parse_row(row)
            if parsed is not None:
                series.setdefault(parsed[1], []).append((parsed[0], parsed[2]))
    return series


def batch_metrics(batch, reward_key=("commander", "reward")) -> dict[str, float]:
    """Mean reward per frame (of the learning side) and figures of the episodes that
    ended in the batch."""
    done = batch["next", "done"].squeeze(-1)
    out = {"train/reward": float(batch["next", *reward_key].mean())}
    if bool(done.any()):
        info = batch["next", "info"]
        out["train/episodes"] = float(done.sum())
        out["train/eliminated"] = float(info["eliminated"][done].float().mean())
        out["train/leaked"] = float(info["leaked"][done].float().mean())
    return out


class EpisodeReturns:
    """Running return of every collector environment across batches of (B, T) frames."""

    def __init__(self, reward_key=("commander", "reward")) -> None:
        self.reward_key = tuple(reward_key)
        self.running: torch.Tensor | None = None

    def update(self, batch) -> dict[str, float]:
        batch = batch.reshape(-1, batch.shape[-1])  # (envs [x collectors], time)
        reward = batch["next", *self.reward_key].reshape(batch.shape)
        done = batch["next", "done"].reshape(batch.shape)
        if self.running is None or self.running.shape[0] != reward.shape[0]:
            self.running = torch.zeros(reward.shape[0])
        finished = []
        for t in range(reward.shape[1]):
            self.running += reward[:, t]
            finished += self.running[done[:, t]].tolist()
            self.running[done[:, t]] = 0.0
        return {"train/episode_return": sum(finished) / len(finished)} if finished else {}


def perf_metrics(timing: dict[str, float], frames: int, updates: int) -> dict[str, float]:
    """Throughput of the two loop phases so far, and the training wall time: collection,
    updates and the prior data with its warm start (evaluations and saves apart)."""
    prior = timing.get("prior", 0.0)
    return {
        "perf/fps": frames / max(timing["collect"], 1e-9),
        "perf/updates_per_s": updates / max(timing["update"], 1e-9),
        "perf/collect_seconds": timing["collect"],
        "perf/update_seconds": timing["update"],
        "perf/prior_seconds": prior,
        "perf/train_seconds": timing["collect"] + timing["update"] + prior,
    }


def eval_status(last_eval: dict[str, float]) -> str:
    """Short progress-bar text of the latest evaluation."""
    if not last_eval:
        return "eval: -"
    return (
        f"eval: elim {last_eval['eval/elimination_rate']:.0%} "
        f"leak {last_eval['eval/leak_rate']:.0%} ret {last_eval['eval/return']:.1f}"
    )


BASELINE_STYLES = {"heuristic": ("#2ca02c", "--"), "random": ("#7f7f7f", ":")}


def _new_axes():
    """A 7 x 4 inch figure with one axes, drawn off-screen (Agg)."""
    # matplotlib imports slowly and only plots need it
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure  # (slow, as above)

    figure = Figure(figsize=(7, 4), dpi=100)
    FigureCanvasAgg(figure)
    return figure, figure.add_subplot()


def _finish_and_save(figure, ax, ylabel: str, out: Path) -> Path:
    """Frames on x, `ylabel` on y, legend and grid; written atomically as PNG."""
    ax.set_xlabel("environment frames (decision steps)")
    ax.set_ylabel(ylabel)
    ax.legend(loc="lower right", fontsize=8)
    ax.grid(alpha=0.3)
    figure.tight_layout()
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png")
    return atomic_write(out, lambda temporary: temporary.write_bytes(buffer.getvalue()))


def plot_reward_curve(metrics_path: Path, out: Path) -> Path | None:
    """Evaluation return (and train episode return) against frames, stage changes marked."""
    series = read_metrics(metrics_path)
    if "eval/return" not in series:
        return None
    figure, ax = _new_axes()
    if "train/episode_return" in series:
        x, y = zip(*series["train/episode_return"], strict=True)
        ax.plot(x, y, color="#9ecae1", lw=1, label="train episodes (mean per batch)")
    x, y = zip(*series["eval/return"], strict=True)
    ax.plot(x, y, "o-", color="#08519c", lw=2, label="evaluation (deterministic)")
    stage_start = max((f for f, _ in series.get("curriculum/stage", [])), default=0)
    for name, (colour, style) in BASELINE_STYLES.items():
        if f"baseline/{name}/return" in series:  # measured on the final stage only
            level = series[f"baseline/{name}/return"][-1][1]
            ax.hlines(level, stage_start, x[-1], colors=colour, linestyles=style, lw=1.5,
                      label=f"{name} commander (final stage)")  # fmt: skip
    for frames, stage in series.get("curriculum/stage", []):
        if frames > 0:
            ax.axvline(frames, color="#d62728", ls="--", lw=1)
            ax.text(
                frames,
                ax.get_ylim()[1],
                f" stage {int(stage)}",
                color="#d62728",
                fontsize=8,
                va="top",
            )
    return _finish_and_save(figure, ax, "episode return", out)


def seed_curves(run_dirs: list[Path], key: str = "eval/return") -> tuple[list, list, list, list]:
    """Frames evaluated by every run (with a metrics file), and the mean, minimum and
    maximum of `key` there."""
    files = [Path(d) / "metrics.csv" for d in run_dirs]
    per_run = [dict(read_metrics(path).get(key, [])) for path in files if path.is_file()]
    frames = sorted(set.intersection(*(set(run) for run in per_run))) if per_run else []
    values = [[run[f] for run in per_run] for f in frames]
    mean = [sum(v) / len(v) for v in values]
    return frames, mean, [min(v) for v in values], [max(v) for v in values]


def plot_seed_curves(
    groups: dict[str, list[Path]],
    out: Path,
    levels: dict[str, float] | None = None,
    key: str = "eval/return",
    ylabel: str = "evaluation return",
) -> Path | None:
    """A metric (`key`, default the evaluation return) over frames for groups of runs
    (seeds): mean line, min-max band; `levels` adds horizontal reference lines (e.g. the
    heuristic and random commanders)."""
    figure, ax = _new_axes()
    drawn = False
    for label, runs in groups.items():
        frames, mean, low, high = seed_curves(runs, key)
        if not frames:
            continue
        style = "o-" if len(frames) <= 100 else "-"  # markers only where they can be seen
        (line,) = ax.plot(frames, mean, style, lw=2, ms=3, label=f"{label} (mean of {len(runs)})")
        ax.fill_between(frames, low, high, color=line.get_color(), alpha=0.2, lw=0)
        drawn = True
    if not drawn:
        return None
    for name, level in (levels or {}).items():
        colour, style = BASELINE_STYLES.get(name, ("#000000", "-."))
        ax.axhline(level, color=colour, ls=style, lw=1.5, label=f"{name} commander (final stage)")
    return _finish_and_save(figure, ax, f"{ylabel} (band: min-max over seeds)", out)


__all__ = [
    "EpisodeReturns",
    "MetricsLog",
    "batch_metrics",
    "eval_status",
    "perf_metrics",
    "plot_reward_curve",
    "plot_seed_curves",
    "read_metrics",
    "seed_curves",
]
