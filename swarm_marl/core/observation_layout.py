"""Where each number of a side's observation vector lies, and its bounds.

Pure functions of the scenario config, shared by the observers of both backends, the
networks (feature rescaling) and the policy files (size checks).
"""

from __future__ import annotations

import numpy as np

from swarm_marl.config import ScenarioConfig

GMM_FIELDS = ("mean_x", "mean_y", "cov_xx", "cov_xy", "cov_yx", "cov_yy")
"""One component's numbers in a swarm's mixture block (K of these in a row)."""
MIXTURE_FIELDS = GMM_FIELDS  # its 0.1 name, kept for 0.2.x
COMPONENT_MEAN, COMPONENT_COVARIANCE = slice(0, 2), slice(2, 6)  # within GMM_FIELDS
MOTION_FIELDS = ("vx", "vy", "omega")
"""One component's numbers in a motion block: v cos θ / v_max, v sin θ / v_max, ω / ω_max."""
GROUP_FIELDS = ("fraction", "mean_x", "mean_y", "heading_x", "heading_y", "speed", "omega")
"""One group slot's numbers in the groups block (`observation.groups`): its share of the
side's alive units, their mean position, mean heading vector, mean v / v_max and mean
ω / ω_max."""


def observation_layout(config: ScenarioConfig) -> dict[str, slice]:
    """Where each part of one side's observation vector lies, in vector order.

    `own_mixture`, `other_mixture`: K × `GMM_FIELDS` each; with the extended
    layout then `own_weights`, `other_weights` (K each), `own_alive`, `other_alive`
    (alive fractions), `time_left` (one each), `own_motion`, `other_motion`
    (K × `MOTION_FIELDS` each), and with `observation.groups` then `own_groups`
    (`action.max_groups` × `GROUP_FIELDS`). The slices tile the vector without gaps.
    """
    k = config.observation.n_components
    sizes = {"own_mixture": len(GMM_FIELDS) * k, "other_mixture": len(GMM_FIELDS) * k}
    if config.observation.layout == "extended":
        sizes.update(
            own_weights=k,
            other_weights=k,
            own_alive=1,
            other_alive=1,
            time_left=1,
            own_motion=len(MOTION_FIELDS) * k,
            other_motion=len(MOTION_FIELDS) * k,
        )
        if config.observation.groups:
            sizes["own_groups"] = len(GROUP_FIELDS) * config.action.max_groups
    layout, start = {}, 0
    for name, size in sizes.items():
        layout[name] = slice(start, start + size)
        start += size
    return layout


def observation_size(config: ScenarioConfig) -> int:
    """Length of one side's observation vector."""
    return max(part.stop for part in observation_layout(config).values())


def position_scale(config: ScenarioConfig) -> tuple[float, float]:
    """Divisors normalising x and y (the map width and height)."""
    return config.map.width, config.map.height


def covariance_floor(config: ScenarioConfig) -> float:
    """Covariance floor in normalised units, from `observation.min_std` metres."""
    return (config.observation.min_std / max(position_scale(config))) ** 2


def observation_bounds(config: ScenarioConfig) -> tuple[np.ndarray, np.ndarray]:
    """float32 (low, high) of one side's observation vector (a Gymnasium Box)."""
    width, height = position_scale(config)
    margin = config.map.out_of_bounds_margin
    bx, by = 0.5 + margin / width, 0.5 + margin / height  # alive units stay within these
    cov_high = max(bx, by) ** 2 + covariance_floor(config)
    bounds = {  # (low, high) of one element, or of one component's GMM_FIELDS
        "mixture": ([-bx, -by, 0.0, -cov_high, -cov_high, 0.0], [bx, by, *[cov_high] * 4]),
        "weights": ([0.0], [1.0]),
        "alive": ([0.0], [1.0]),
        "time_left": ([0.0], [1.0]),
        "motion": ([-1.0], [1.0]),
        "groups": (
            [
                0.0,
                -bx,
                -by,
                -1.0,
                -1.0,
                min(0.0, config.dynamics.v_min / config.dynamics.v_max),
                -1.0,
            ],
            [1.0, bx, by, 1.0, 1.0, 1.0, 1.0],
        ),
    }
    low, high = (np.empty(observation_size(config), np.float32) for _ in range(2))
    for part, where in observation_layout(config).items():
        part_low, part_high = bounds[part.removeprefix("own_").removeprefix("other_")]
        repeat = (where.stop - where.start) // len(part_low)
        low[where], high[where] = np.tile(part_low, repeat), np.tile(part_high, repeat)
    return low, high


__all__ = [
    "COMPONENT_COVARIANCE",
    "COMPONENT_MEAN",
    "GMM_FIELDS",
    "GROUP_FIELDS",
    "MIXTURE_FIELDS",
    "MOTION_FIELDS",
    "observation_bounds",
    "observation_layout",
    "observation_size",
    "position_scale",
]
