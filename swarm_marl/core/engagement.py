"""Contacts, eliminations and leaks over one decision step, from precomputed trajectories.

A *contact* is a pair (adversary unit, controlled unit), both alive, whose closest
approach during a substep is within the impact distance. Within a substep both units
are taken to move on straight chords between substep positions (at 300 m/s and
|ω| ≤ π/5 the arc deviates from its chord by < 0.3 m), so the closest approach has a
closed form and fast units cannot tunnel through each other.

Cost is kept proportional to the number of pairs that really pass close, not all
B·Na·Nc pairs. Each unit's step is compared with straight, uniform motion from its
start to its end point; the dynamics bound its largest deviation δ from that line
(`Trajectory.deviation`, from its acceleration and turn rate). Then
environments whose swarms' bounding boxes (grown by δ) are farther apart than the
impact distance are skipped; in the others a dense, one-matmul pass keeps the alive
pairs whose mid-step distance is within reach of each other; of those, a pair is
examined substep by substep only if its straight-line closest approach is within
`impact + δ_a + δ_c`. Every bound is conservative, so no contact is missed.

Resolution runs substep by substep, in time order, over the few contacts found:
1. kills: each contact eliminates the adversary unit with `kill_probability`; with
   `expend_interceptors`, each controlled unit takes at most its nearest successful
   contact and is consumed; an adversary with no remaining successful contact lives on;
2. lethality: each contact destroys the controlled unit with `adversary_lethality`
   (simultaneous with 1);
3. leaks: alive adversary units whose path passes within the asset radius are removed.
Random draws are addressed by (environment, unit pair, substep), so they do not
depend on which other pairs happened to be examined.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import accumulate

import torch

from swarm_marl.config import AssetConfig, EngagementConfig
from swarm_marl.core.dynamics import Trajectory
from swarm_marl.core.rng import BatchRandom
from swarm_marl.profiling import DISABLED, PhaseTimer

KILL_STREAM, LETHALITY_STREAM = 0, 1
_PARKING = 1e6  # metres: where dead units are put for the dense distance pass
RANDOM_STREAMS = 2  # counter steps consumed per decision step


@dataclass
class EngagementOutcome:
    """What happened during one decision step; counts are (B,) int64."""

    adversary_alive: torch.Tensor  # (B, Na) bool, after the step
    commander_alive: torch.Tensor  # (B, Nc) bool, after the step
    eliminated: torch.Tensor  # adversary units eliminated by controlled units
    superiority_kills: torch.Tensor  # of those, made with >= 2 controlled units in contact
    leaked: torch.Tensor  # adversary units that reached the asset
    commander_destroyed: torch.Tensor  # controlled units destroyed by adversary contact
    commander_expended: torch.Tensor  # controlled units consumed by their own kill


def segment_closest_sq(x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """Squared minimum norm over each chord of a relative path.

    x, y: (..., K+1) relative positions at substep boundaries. Returns (..., K): for
    substep k, min over t in [0, 1] of |p_k + t (p_{k+1} - p_k)|².
    """
    x0, y0 = x[..., :-1], y[..., :-1]
    dx, dy = x[..., 1:] - x0, y[..., 1:] - y0
    length_sq = dx * dx + dy * dy
    along = x0 * dx + y0 * dy
    t = (-along / length_sq.clamp_min(1e-12)).clamp_(0.0, 1.0)
    cx, cy = torch.addcmul(x0, t, dx), torch.addcmul(y0, t, dy)
    return cx * cx + cy * cy


def path_bounds(path: Trajectory) -> tuple[torch.Tensor, torch.Tensor]:
    """(B, N, 2) centre and (B, N) radius of a disc holding each unit's whole step.

    A path of length L from p0 to pK never leaves the disc of radius L/2 around the
    midpoint of p0 and pK; L is at most the fastest speed times the step length.
    """
    centre = torch.stack(
        [path.x[..., 0] + path.x[..., -1], path.y[..., 0] + path.y[..., -1]], dim=-1
    ).mul_(0.5)
    steps = path.x.shape[-1] - 1
    return centre, path.max_speed * (0.5 * steps * path.dt)


def pairwise_sq_distances(
    a: torch.Tensor, c: torch.Tensor, c_weights: torch.Tensor | None = None
) -> torch.Tensor:
    """(E, Na, Nc) squared distances between (E, Na, 2) and (E, Nc, 2), one batched matmul.

    Points are centred per environment on the (weighted) mean of `c` first, so that
    |a|² + |c|² - 2a·c loses little precision for the points near that centre.
    """
    if c_weights is None:
        centre = c.mean(dim=1, keepdim=True)
    else:
        w = c_weights.to(c.dtype)[..., None]
        centre = (c * w).sum(1, keepdim=True) / w.sum(1, keepdim=True).clamp_min(1.0)
    a, c = a - centre, c - centre
    norms = (a * a).sum(-1)[:, :, None] + (c * c).sum(-1)[:, None, :]
    return torch.baddbmm(norms, a, c.transpose(1, 2), alpha=-2.0)


def _linear_pass_sq(start: torch.Tensor, move: torch.Tensor) -> torch.Tensor:
    """min over t in [0, 1] of |start + t·move|², for rows of (P, 2) tensors."""
    move_sq = (move * move).sum(-1)
    t = (-(start * move).sum(-1) / move_sq.clamp_min(1e-9)).clamp_(0.0, 1.0)
    closest = torch.addcmul(start, t[:, None], move)
    return (closest * closest).sum(-1)


def _midpoint_candidates(
    adversary_path: Trajectory,
    commander_path: Trajectory,
    adversary_alive: torch.Tensor,
    commander_alive: torch.Tensor,
    envs: torch.Tensor | slice,
    impact_distance: float,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Dense stage: alive pairs in `envs` whose mid-step distance is within reach.

    reach = impact + how far the fastest unit of each side can stray from its mid-step
    position (its speed × half the step). Returns (index into envs, adversary, commander).
    """
    substeps = adversary_path.x.shape[-1] - 1
    middle = substeps // 2
    half_step = (substeps - middle) * adversary_path.dt

    def mid_and_fastest(path: Trajectory, alive: torch.Tensor, parking: float) -> tuple:
        # Dead units are parked a thousand kilometres away (opposite corners per side),
        # so no alive-mask pass over the (E, Na, Nc) matrix is needed.
        alive = alive[envs]
        mid = torch.stack([path.x[envs, :, middle], path.y[envs, :, middle]], dim=-1)
        mid = torch.where(alive[..., None], mid, parking)
        fastest = torch.where(alive, path.max_speed[envs], 0.0).amax(dim=1)
        return mid, fastest

    mid_a, fastest_a = mid_and_fastest(adversary_path, adversary_alive, _PARKING)
    mid_c, fastest_c = mid_and_fastest(commander_path, commander_alive, -_PARKING)
    # +1 m keeps the bound conservative against float32 rounding in the matmul form.
    reach = (fastest_a + fastest_c) * half_step + (impact_distance + 1.0)  # (E,)
    dist_sq = pairwise_sq_distances(mid_a, mid_c, commander_alive[envs])
    return torch.nonzero(dist_sq <= (reach * reach)[:, None, None], as_tuple=True)


def _start_and_move(path: Trajectory) -> torch.Tensor:
    """(B·N, 4) per unit: start position and displacement over the step."""
    start_x, start_y = path.x[..., 0], path.y[..., 0]
    move_x, move_y = path.x[..., -1] - start_x, path.y[..., -1] - start_y
    return torch.stack([start_x, start_y, move_x, move_y], dim=-1).view(-1, 4)


def find_contacts(
    adversary_path: Trajectory,
    commander_path: Trajectory,
    adversary_alive: torch.Tensor,
    commander_alive: torch.Tensor,
    impact_distance: float,
) -> tuple[torch.Tensor, ...]:
    """All contacts of the step between units alive at its start.

    Returns 1-D tensors (env, adversary, commander, substep, distance²), one per contact.
    """
    lo_a, hi_a = _bounding_box(*path_bounds(adversary_path), adversary_alive)
    lo_c, hi_c = _bounding_box(*path_bounds(commander_path), commander_alive)
    gap = torch.maximum(lo_a - hi_c, lo_c - hi_a).clamp_min(0.0).norm(dim=-1)  # (B,)
    envs = torch.nonzero(gap <= impact_distance).squeeze(-1)
    empty = gap.new_zeros(0, dtype=torch.int64)
    if envs.numel() == 0:
        return empty, empty, empty, empty, gap.new_zeros(0)
    every_env = envs.numel() == gap.numel()
    selected: torch.Tensor | slice = slice(None) if every_env else envs  # skip gathers if all
    local_env, adv, com = _midpoint_candidates(
        adversary_path,
        commander_path,
        adversary_alive,
        commander_alive,
        selected,
        impact_distance,
    )
    if local_env.numel() == 0:
        return empty, empty, empty, empty, gap.new_zeros(0)
    env = local_env if every_env else envs[local_env]

    # Sparse stage: straight-line closest approach within impact + both deviations.
    num_adv, num_com = adversary_alive.shape[1], commander_alive.shape[1]
    a_row, c_row = env * num_adv + adv, env * num_com + com
    relative = _start_and_move(adversary_path)[a_row] - _start_and_move(commander_path)[c_row]
    dev_a = adversary_path.deviation.reshape(-1)[a_row]
    dev_c = commander_path.deviation.reshape(-1)[c_row]
    limit = (dev_a + dev_c).add_(impact_distance + 0.01)
    close = _linear_pass_sq(relative[:, :2], relative[:, 2:]) <= limit.square_()
    a_row, c_row, env, adv, com = (t[close] for t in (a_row, c_row, env, adv, com))

    # Exact stage: closest approach on each substep chord.
    steps = adversary_path.x.shape[-1]
    rel_x = adversary_path.x.view(-1, steps)[a_row] - commander_path.x.view(-1, steps)[c_row]
    rel_y = adversary_path.y.view(-1, steps)[a_row] - commander_path.y.view(-1, steps)[c_row]
    closest_sq = segment_closest_sq(rel_x, rel_y)  # (P, K)
    pair, substep = torch.nonzero(closest_sq <= impact_distance**2, as_tuple=True)
    return env[pair], adv[pair], com[pair], substep, closest_sq[pair, substep]


def _bounding_box(
    centre: torch.Tensor, radius: torch.Tensor, alive: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-environment (B, 2) corners of a box holding the alive units' (B, N) discs."""
    big = torch.finfo(centre.dtype).max
    mask = alive[..., None]
    lo = torch.where(mask, centre - radius[..., None], big).amin(dim=1)
    hi = torch.where(mask, centre + radius[..., None], -big).amax(dim=1)
    return lo, hi


def first_leak_substep(adversary_path: Trajectory, asset: AssetConfig) -> torch.Tensor:
    """(B, Na) index of the first substep whose chord passes within the asset; K if none."""
    substeps = adversary_path.x.shape[-1] - 1
    first = torch.full(
        adversary_path.max_speed.shape, substeps, dtype=torch.int64, device=adversary_path.x.device
    )
    centre, radius = path_bounds(adversary_path)
    asset_xy = centre.new_tensor(asset.position)
    reachable = (centre - asset_xy).norm(dim=-1) <= radius + asset.radius
    env, unit = torch.nonzero(reachable, as_tuple=True)
    if env.numel() == 0:
        return first
    x = adversary_path.x[env, unit] - asset_xy[0]
    y = adversary_path.y[env, unit] - asset_xy[1]
    inside = segment_closest_sq(x, y) <= asset.radius**2  # (P, K)
    index = torch.arange(substeps, device=inside.device).expand_as(inside)
    first[env, unit] = torch.where(inside, index, substeps).amin(dim=-1)
    return first


def _per_unit_any(flat_index: torch.Tensor, size: int) -> torch.Tensor:
    """Boolean (size,) with True at the given flat indices."""
    hit = torch.zeros(size, dtype=torch.bool, device=flat_index.device)
    hit[flat_index] = True
    return hit


def _nearest_per_key(key: torch.Tensor, dist_sq: torch.Tensor, size: int) -> torch.Tensor:
    """Mask selecting, for each key, its single nearest entry (ties: first in order)."""
    best = torch.full((size,), torch.inf, device=dist_sq.device, dtype=dist_sq.dtype)
    best.scatter_reduce_(0, key, dist_sq, reduce="amin")
    candidate = dist_sq == best[key]
    order = torch.arange(len(key), device=key.device)
    first = torch.full((size,), len(key), device=key.device, dtype=torch.int64)
    first.scatter_reduce_(0, key[candidate], order[candidate], reduce="amin")
    return candidate & (first[key] == order)


def resolve_engagement(
    adversary_path: Trajectory,
    commander_path: Trajectory,
    adversary_alive: torch.Tensor,
    commander_alive: torch.Tensor,
    engagement: EngagementConfig,
    asset: AssetConfig,
    rng: BatchRandom,
    timer: PhaseTimer = DISABLED,
) -> EngagementOutcome:
    """Apply contacts and leaks substep by substep; see the module docstring."""
    with timer.phase("contact search"):
        contacts = find_contacts(
            adversary_path,
            commander_path,
            adversary_alive,
            commander_alive,
            engagement.impact_distance,
        )
    with timer.phase("leak search"):
        leak_at = first_leak_substep(adversary_path, asset)  # (B, Na)
    with timer.phase("contact resolution"):
        substeps = adversary_path.x.shape[-1] - 1
        return _apply_events(
            contacts, leak_at, substeps, adversary_alive, commander_alive, engagement, rng
        )


def _roll(
    rng: BatchRandom, env: torch.Tensor, pair_id: torch.Tensor, stream: int, chance: float
) -> torch.Tensor:
    """One Bernoulli(chance) per contact; certain outcomes skip the draw (same result)."""
    if chance >= 1.0 or chance <= 0.0 or env.numel() == 0:
        return torch.full(env.shape, chance >= 1.0, dtype=torch.bool, device=env.device)
    return rng.uniform_at(env, pair_id, stream) < chance


def _apply_events(
    contacts: tuple[torch.Tensor, ...],
    leak_at: torch.Tensor,
    substeps: int,
    adversary_alive: torch.Tensor,
    commander_alive: torch.Tensor,
    engagement: EngagementConfig,
    rng: BatchRandom,
) -> EngagementOutcome:
    """Walk the substeps in time order: kills and lethality first, then leaks.

    `leak_at` (B, Na) is each adversary unit's first leaking substep (`substeps` = never).
    """
    env, adv, com, sub, dist_sq = contacts
    num_envs, num_adv = adversary_alive.shape
    num_com = commander_alive.shape[1]
    pair_id = (adv * num_com + com) * substeps + sub
    kill_roll = _roll(rng, env, pair_id, KILL_STREAM, engagement.kill_probability)
    lethal_roll = _roll(rng, env, pair_id, LETHALITY_STREAM, engagement.adversary_lethality)
    rng.advance(RANDOM_STREAMS)

    adv_alive = adversary_alive.flatten().clone()
    com_alive = commander_alive.flatten().clone()
    adv_key, com_key = env * num_adv + adv, env * num_com + com
    eliminated = torch.zeros_like(adv_alive)
    superior = torch.zeros_like(adv_alive)
    destroyed = torch.zeros_like(com_alive)
    expended = torch.zeros_like(com_alive)
    leaked = torch.zeros_like(adv_alive)
    flat_leak_at = leak_at.flatten()

    # Contacts sorted by substep, so each substep's contacts are one slice (no masks).
    order = torch.argsort(sub, stable=True)
    adv_key, com_key, dist_sq = adv_key[order], com_key[order], dist_sq[order]
    kill_roll, lethal_roll = kill_roll[order], lethal_roll[order]
    per_substep = torch.bincount(sub, minlength=substeps).tolist()
    ends = list(accumulate(per_substep))
    leak_substeps = set(flat_leak_at[flat_leak_at < substeps].unique().tolist())
    for step in range(substeps):
        if per_substep[step]:
            now = slice(ends[step] - per_substep[step], ends[step])
            a_key, c_key, d_sq = adv_key[now], com_key[now], dist_sq[now]
            active = adv_alive[a_key] & com_alive[c_key]
            success = active & kill_roll[now]
            if engagement.expend_interceptors:
                success &= _nearest_per_key(
                    c_key.where(success, num_envs * num_com), d_sq, num_envs * num_com + 1
                )
                expended |= _per_unit_any(c_key[success], num_envs * num_com)
            killed = _per_unit_any(a_key[success], num_envs * num_adv)
            contacts_per_adv = torch.zeros(num_envs * num_adv, device=env.device, dtype=torch.int64)
            contacts_per_adv.index_add_(0, a_key, active.long())
            lethal = _per_unit_any(c_key[active & lethal_roll[now]], num_envs * num_com)
            eliminated |= killed
            superior |= killed & (contacts_per_adv >= 2)
            destroyed |= lethal & ~expended
            adv_alive &= ~killed
            com_alive &= ~(lethal | expended)
        if step in leak_substeps:
            leaking = adv_alive & (flat_leak_at == step)
            leaked |= leaking
            adv_alive &= ~leaking

    def count(flags: torch.Tensor, size: int) -> torch.Tensor:
        return flags.view(num_envs, size).sum(dim=1)

    return EngagementOutcome(
        adversary_alive=adv_alive.view(num_envs, num_adv),
        commander_alive=com_alive.view(num_envs, num_com),
        eliminated=count(eliminated, num_adv),
        superiority_kills=count(superior, num_adv),
        leaked=count(leaked, num_adv),
        commander_destroyed=count(destroyed, num_com),
        commander_expended=count(expended, num_com),
    )
