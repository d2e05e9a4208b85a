"""Pieces shared by the single-environment views (PettingZoo and Gymnasium)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium
import numpy as np
import torch

from swarm_marl.core.rng import check_seed
from swarm_marl.engine import SwarmEngagement
from swarm_marl.engine.control import check_action
from swarm_marl.views.options import scenario_overrides

AGENT_OF = {"commander": "commander_0", "adversary": "adversary_0"}
"""The agent name of each side, in every multi-agent view (PettingZoo agents, TorchRL
`group_map`)."""

NUMPY_ACTION_DTYPES = (np.float16, np.float32, np.float64)
"""Accepted dtypes of a numpy action (lists become float64 when they hold floats)."""


def build_engine(
    scenario: str,
    adversary: str | None,
    max_cycles: int | None,
    overrides: Mapping[str, Any] | None,
    config_keys: Mapping[str, Any],
    num_envs: int = 1,
    device: str = "cpu",
    seed: int | None = None,
    commander: str = "external",
) -> SwarmEngagement:
    """The engine behind a view, from the views' shared keyword arguments.

    `adversary` and `commander` are driver specs (`swarm_marl.sides.policies`): `None` (the
    scenario's strategy, adversary only), `"scripted:<name>"`, `"policy:<path>"`,
    `"pool:<folder>"` or `"external"`.

    `seed=None` starts from OS entropy, so unseeded episodes differ between runs (as in
    Gymnasium); `reset(seed=...)` makes them reproducible.
    """
    return SwarmEngagement(
        scenario,
        num_envs=num_envs,
        device=device,
        seed=seed,
        overrides=scenario_overrides(max_cycles, overrides, config_keys),
        adversary=adversary,
        commander=commander,
    )


def optional_seed(seed: object) -> int | None:
    """`None`, or the seed as a Python int (`swarm_marl.core.rng.check_seed`)."""
    return None if seed is None else check_seed(seed)


def single_action(name: str, action: Any, size: int) -> torch.Tensor:
    """(1, size) float32 tensor from one agent's action: an array, list or tensor.

    The rule of every view: dtype float16, float32 or float64 (a TypeError otherwise,
    also for integer and boolean arrays), shape (size,), no NaN or inf (a ValueError
    saying which); finite values outside [-1, 1] are clipped (`control.check_action`).
    """
    if isinstance(action, torch.Tensor):
        tensor = action.detach().cpu()
    else:
        array = np.asarray(action)
        if array.dtype not in NUMPY_ACTION_DTYPES:
            raise TypeError(
                f"{name}: action dtype must be floating point (float16, float32 or float64), "
                f"got {array.dtype}"
            )
        if array.shape == (size,) and np.isfinite(array).all():
            # numpy does check_action's clip and cast here (a fifth of torch's op cost);
            # the result is a new array, so read-only actions are fine
            clipped = np.minimum(np.maximum(array, -1.0), 1.0)  # np.clip: same, slower
            return torch.from_numpy(clipped.astype(np.float32)[None])
        tensor = torch.tensor(array)  # a copy: read-only arrays are fine
    if tuple(tensor.shape) != (size,):
        raise ValueError(f"{name}: action must have shape ({size},), got {tuple(tensor.shape)}")
    return check_action(name, tensor[None], 1, size)


INFO_KEYS = ("eliminated", "leaked", "lost", "commander_alive", "adversary_alive", "groups", "step")


def episode_info(engine: SwarmEngagement, side: str = "commander", env: int = 0) -> dict[str, int]:
    """Numeric infos with fixed keys (`INFO_KEYS`): episode totals, alive counts, groups."""
    totals = engine.episode_totals
    decoded = engine.groups(side)
    host = _host  # numpy reads: a fraction of the cost of indexing tensors one by one
    return {
        "eliminated": int(host(totals["eliminated"])[env]),
        "leaked": int(host(totals["leaked"])[env]),
        "lost": int(host(totals["lost"])[env]),
        **{
            f"{name}_alive": int(np.count_nonzero(host(units.alive)[env]))
            for name, units in engine.sides.items()
        },
        "groups": int(host(decoded.group_count)[env]) if decoded is not None else 0,
        "step": int(host(engine.step_count)[env]),
    }


def _host(tensor: torch.Tensor) -> np.ndarray:
    """numpy array of a tensor's values (a view for a CPU tensor)."""
    try:
        return tensor.numpy()  # CPU without grad: asking first costs more than this
    except (TypeError, RuntimeError):  # another device / requires grad
        return tensor.detach().cpu().numpy()


class ViewRenderer:
    """`render()` / `close()` of a view: lazily builds the matplotlib frame renderer."""

    def __init__(self, render_mode: str | None, fps: float) -> None:
        self.render_mode = render_mode
        self.fps = fps
        self._frames = None

    def render(self, engine: SwarmEngagement) -> np.ndarray | None:
        if self.render_mode is None:
            gymnasium.logger.warn("render() called without render_mode; pass render_mode=...")
            return None
        if self._frames is None:
            from swarm_marl.views.render import FrameRenderer  # matplotlib loads only to render

            self._frames = FrameRenderer()
        if self.render_mode == "rgb_array":
            return self._frames.rgb_array(engine)
        self._frames.show(engine, fps=self.fps)
        return None

    def close(self) -> None:
        if self._frames is not None:
            self._frames.close()
            self._frames = None

    def __getstate__(self) -> dict:
        return {**self.__dict__, "_frames": None}  # figures do not pickle; redrawn on demand
