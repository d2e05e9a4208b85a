"""Pictures of an engagement: both swarms, GMM ellipses, groups, asset, counters.

Drawn with matplotlib's Agg canvas (no display needed). `render_frame(engine, env=0)`
returns an (H, W, 3) uint8 image like the paper's figures: controlled units coloured
by the group slot they were given this step, attackers in black, 2σ ellipses of each
swarm's Gaussian mixture (blue: controlled, red: attackers), the asset in green.
`write_video(frames, path)` saves a GIF (Pillow) or, when ffmpeg is on PATH, an MP4.
"""

from __future__ import annotations

import shutil
import subprocess
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg", force=False)  # headless by default; an interactive backend still works

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Ellipse

from swarm_marl.core.geometry import POSITION
from swarm_marl.files import atomic_write

GROUP_COLOURS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b",
                 "#e377c2", "#17becf", "#bcbd22", "#7f7f7f", "#d62728"]  # fmt: skip


class FrameRenderer:
    """Keeps one matplotlib figure and redraws only what changes between frames.

    The map, the asset, the axes and the legend are drawn once per scenario layout and
    kept as a background; each frame restores it and draws the ellipses, the units and
    the title on top (blitting), several times faster than a full redraw.
    """

    def __init__(self, size_px: int = 560, dpi: int = 80) -> None:
        inches = size_px / dpi
        self.figure = Figure(figsize=(inches, inches), dpi=dpi)
        self.canvas = FigureCanvasAgg(self.figure)
        self.axes = self.figure.add_axes((0.08, 0.06, 0.9, 0.86))
        self._window = None
        self._layout: tuple | None = None  # the scenario the background was drawn for
        self._background = None

    def _draw_background(self, cfg) -> None:
        layout = (cfg.map.half_extent, tuple(cfg.asset.position), cfg.asset.radius)
        if layout == self._layout:
            return
        ax = self.axes
        ax.clear()
        half_w, half_h = cfg.map.half_extent
        ax.set_xlim(-half_w, half_w)
        ax.set_ylim(-half_h, half_h)
        ax.set_aspect("equal")
        ax.tick_params(labelsize=7)
        ax.add_patch(Circle(cfg.asset.position, cfg.asset.radius, color="#2ca02c", alpha=0.35))
        empty = np.empty((0, 2))
        self._ours = ax.scatter(*empty.T, s=9, c=GROUP_COLOURS[0], label="controlled")
        self._theirs = ax.scatter(*empty.T, s=9, c="black", marker="x", label="attackers")
        ax.legend(loc="upper right", fontsize=7)  # part of the background
        self._title = ax.set_title(" \n ", fontsize=9)
        for artist in (self._ours, self._theirs, self._title):
            artist.set_animated(True)  # drawn per frame, not into the background
        self.canvas.draw()
        self._background = self.canvas.copy_from_bbox(self.figure.bbox)
        self._layout = layout

    def draw(self, engine, env: int = 0) -> None:
        """Draw environment `env` of `engine` onto the figure's canvas."""
        cfg = engine.config
        self._draw_background(cfg)
        commander = engine.sides["commander"].state[env].cpu().numpy()
        commander_alive = engine.sides["commander"].alive[env].cpu().numpy()
        adversary = engine.sides["adversary"].state[env].cpu().numpy()
        adversary_alive = engine.sides["adversary"].alive[env].cpu().numpy()
        decoded = engine.groups("commander")
        slots = (
            decoded.slots[env].cpu().numpy()
            if decoded is not None
            else np.zeros(len(commander), dtype=int)
        )
        colours = [GROUP_COLOURS[max(s, 0) % len(GROUP_COLOURS)] for s in slots[commander_alive]]
        self._ours.set_offsets(commander[commander_alive][:, POSITION])
        self._ours.set_color(colours)
        self._theirs.set_offsets(adversary[adversary_alive][:, POSITION])
        scale = np.array([cfg.map.width, cfg.map.height])
        ellipses = [
            ellipse
            for side, colour in (("commander", "#1f3fbf"), ("adversary", "#d62728"))
            if (fit := engine.latest_fit(side)) is not None
            for ellipse in _mixture_ellipses(fit, env, scale, colour)
        ]
        for ellipse in ellipses:  # drawn, not added: add_patch would autoscale
            ellipse.set_figure(self.figure)
            ellipse.set_transform(self.axes.transData)
            ellipse.set_clip_path(self.axes.patch)

        totals = {key: int(value[env]) for key, value in engine.episode_totals.items()}
        groups = int(decoded.group_count[env]) if decoded is not None else 0
        self._title.set_text(
            f"{cfg.name}  step {int(engine.step_count[env])}/{cfg.max_cycles}  groups {groups}\n"
            f"eliminated {totals['eliminated']}  leaked {totals['leaked']}  lost {totals['lost']}"
            f"  |  alive {int(commander_alive.sum())} vs {int(adversary_alive.sum())}"
        )
        self.canvas.restore_region(self._background)
        for artist in (*ellipses, self._ours, self._theirs, self._title):
            self.axes.draw_artist(artist)

    def rgb_array(self, engine, env: int = 0) -> np.ndarray:
        """(H, W, 3) uint8 picture of environment `env`."""
        self.draw(engine, env)
        return np.asarray(self.canvas.buffer_rgba())[..., :3].copy()

    def show(self, engine, env: int = 0, fps: float = 4.0) -> None:
        """Draw into a pyplot window when an interactive backend is available."""
        if matplotlib.get_backend().lower() == "agg":
            return  # headless: nothing to show (use rgb_array)
        if self._window is None:
            self._window = plt.figure(figsize=self.figure.get_size_inches())
        frame = self.rgb_array(engine, env)
        self._window.clf()
        self._window.figimage(frame)
        plt.pause(1.0 / fps)

    def close(self) -> None:
        if self._window is not None:
            plt.close(self._window)
            self._window = None


def _mixture_ellipses(fit, env: int, scale: np.ndarray, colour: str) -> list[Ellipse]:
    """The 2σ ellipse of every component of environment `env`'s mixture with weight."""
    weights = fit.weights[env].cpu().numpy()
    means = fit.means[env].cpu().numpy() * scale
    covariances = fit.covariances[env].cpu().numpy() * np.outer(scale, scale)
    ellipses = []
    for weight, mean, cov in zip(weights, means, covariances, strict=True):
        if weight <= 0:
            continue
        eigenvalues, eigenvectors = np.linalg.eigh(cov)
        eigenvalues = np.clip(eigenvalues, 0.0, None)
        angle = np.degrees(np.arctan2(eigenvectors[1, 1], eigenvectors[0, 1]))
        width, height = 2 * 2 * np.sqrt(eigenvalues[::-1])  # 2σ each side
        ellipses.append(
            Ellipse(
                mean,
                width,
                height,
                angle=angle,
                fill=False,
                color=colour,
                lw=1.2,
                alpha=0.4 + 0.6 * float(weight),
            )
        )
    return ellipses


def write_video(frames: Sequence[np.ndarray], path: str | Path, fps: float = 4.0) -> Path:
    """Save frames as a GIF, or an MP4 when the name ends in .mp4 and ffmpeg exists.

    Written atomically (`swarm_marl.files.atomic_write`): a reader never sees half a file.
    """
    path = Path(path)
    if not frames:
        raise ValueError("write_video: no frames to write")
    suffix = path.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise ValueError(f"write_video: unsupported file type {suffix!r}; use .gif or .mp4")
    ffmpeg = shutil.which("ffmpeg")
    if suffix == ".mp4" and ffmpeg is None:
        raise RuntimeError("writing .mp4 needs ffmpeg on PATH; write a .gif instead")

    def write(temporary: Path) -> None:
        if suffix == ".gif":
            from PIL import Image  # Pillow (a matplotlib dependency) only for GIFs

            images = [Image.fromarray(frame) for frame in frames]
            images[0].save(
                temporary,
                save_all=True,
                append_images=images[1:],
                duration=int(1000 / fps),
                loop=0,
                format="GIF",
            )
            return
        height, width, _ = frames[0].shape
        command = [ffmpeg, "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgb24",
                   "-s", f"{width}x{height}", "-r", str(fps), "-i", "-", "-pix_fmt", "yuv420p",
                   "-f", "mp4", str(temporary)]  # fmt: skip
        subprocess.run(command, input=np.stack(frames).tobytes(), check=True)

    return atomic_write(path, write)
