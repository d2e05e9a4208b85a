"""Per-environment random streams for a batch of B environments, fully vectorised.

`torch.Generator` is one stream per object, so B independent streams would need a
Python loop over environments on every draw. Instead each environment owns a 32-bit
key and a draw counter; a draw hashes `(key, counter, element index)` with an
integer mixer. Consequences:

* environment b's numbers depend only on its own seed and its own draw history, never
  on the batch size or on the other environments (batch entries are independent);
* a partial reset re-keys just the chosen environments;
* results are identical on every device (integer arithmetic).

Seeds (one rule for the engine and every environment view, `check_seed`): an integral
value - a Python int, a numpy integer, or a 0-d integer array or tensor - in
[0, 2**64). Booleans, floats and anything else are a TypeError, values outside the
range a ValueError; nothing wraps around. Config seeds that further seeds are derived
from by adding offsets lie in [0, 2**63) (`RUN_SEED_LIMIT`), so that those stay valid.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Sequence

import numpy as np
import torch

MASK32 = 0xFFFFFFFF
GOLDEN = 0x9E3779B9
SEED_LIMIT = 2**64
"""Seeds lie in [0, SEED_LIMIT): every bit of a 64-bit seed reaches the stream keys.
`torch.manual_seed` takes the same range (a larger value: `ValueError: Overflow when
unpacking long long`)."""
RUN_SEED_LIMIT = 2**63
"""A config seed that others are derived from lies in [0, RUN_SEED_LIMIT): a training
run's `seed` (it seeds torch and its environments with `seed + frames` and
`seed + 1_000_003 + stage`, plus `7919 * scenario index` in a mixed stage) and, through
it, a self-play run's best responses. The headroom of 2**63 keeps every derived seed
below SEED_LIMIT; nothing wraps around."""

Seed = int | np.integer | np.ndarray | torch.Tensor
"""What `check_seed` accepts (arrays and tensors: 0-d, integer dtype)."""


def check_seed(seed: object, name: str = "seed") -> int:
    """`seed` as a Python int in [0, 2**64), or a TypeError / ValueError naming `name`."""
    is_bool = isinstance(seed, (bool, np.bool_)) or (
        isinstance(seed, (np.ndarray, torch.Tensor)) and seed.dtype in (np.bool_, torch.bool)
    )
    is_multi = isinstance(seed, (np.ndarray, torch.Tensor)) and seed.ndim != 0
    try:
        if is_bool or is_multi:
            raise TypeError
        value = operator.index(seed)  # int, numpy integers, 0-d integer arrays and tensors
    except TypeError:
        raise TypeError(
            f"{name} must be an integer (int, numpy integer or 0-d integer tensor) in "
            f"[0, 2**64) or None, got {seed!r} ({type(seed).__name__})"
        ) from None
    if not 0 <= value < SEED_LIMIT:
        raise ValueError(f"{name} must lie in [0, 2**64), got {value}")
    return value


def check_seeds(seed: object, name: str = "seed") -> int | list[int]:
    """One seed (`check_seed`), or a list/tuple/1-d array or tensor of seeds, as Python ints."""
    if isinstance(seed, (list, tuple)) or (
        isinstance(seed, (np.ndarray, torch.Tensor)) and seed.ndim == 1
    ):
        return [check_seed(s, f"{name}[{i}]") for i, s in enumerate(seed)]
    return check_seed(seed, name)


def mix32(x: torch.Tensor) -> torch.Tensor:
    """Bijective 32-bit integer hash (`lowbias32`), on int64 tensors holding uint32 values."""
    x = x & MASK32
    x = x ^ (x >> 16)
    x = (x * 0x7FEB352D) & MASK32  # products wrap mod 2**64; the low 32 bits stay exact
    x = x ^ (x >> 15)
    x = (x * 0x846CA68B) & MASK32
    return x ^ (x >> 16)


def mix32_int(x: int) -> int:
    """`mix32` on a Python int (same values), for cheap seeding without tensor ops."""
    x &= MASK32
    x ^= x >> 16
    x = (x * 0x7FEB352D) & MASK32
    x ^= x >> 15
    x = (x * 0x846CA68B) & MASK32
    return x ^ (x >> 16)


def derive_keys(seed: int | Sequence[int], stream_ids: torch.Tensor, salt: int = 0) -> torch.Tensor:
    """int64 32-bit keys of streams `stream_ids` from a seed in [0, 2**64) (`check_seed`).

    `seed` is one seed for every stream, or one seed per stream.
    """
    checked = check_seeds(seed)
    seeds = [checked] if isinstance(checked, int) else checked
    halves = [[s & MASK32 for s in seeds], [(s >> 32) & MASK32 for s in seeds]]
    low, high = torch.tensor(halves, dtype=torch.int64, device=stream_ids.device)
    base = mix32(low ^ mix32(high))
    stream = mix32(stream_ids.to(torch.int64) * GOLDEN + 1)
    return mix32(mix32(base ^ stream) ^ mix32_int(salt))


def _hash(keys: torch.Tensor, counters: torch.Tensor, elements: torch.Tensor) -> torch.Tensor:
    """uint32 hash of (key, counter, element), broadcasting over the three."""
    stream = mix32(keys ^ (counters * GOLDEN + 0x632BE5AB))
    return mix32(stream ^ (elements * 0x85EBCA6B))


def _to_unit_interval(bits: torch.Tensor) -> torch.Tensor:
    """Map uint32 values to float32 in the open interval (0, 1) using their top 24 bits."""
    return ((bits >> 8).to(torch.float32) + 0.5) * (1.0 / (1 << 24))


class BatchRandom:
    """B independent, seedable random streams; every draw returns a leading B axis."""

    def __init__(
        self, num_envs: int, device: torch.device | str = "cpu", salt: int = 0, seed: int = 0
    ) -> None:
        """`salt` separates the streams of different consumers seeded with the same seed."""
        self.num_envs = num_envs
        self.salt = salt
        self.device = torch.device(device)
        self.keys = torch.zeros(num_envs, dtype=torch.int64, device=self.device)
        self.counters = torch.zeros(num_envs, dtype=torch.int64, device=self.device)
        self._elements: dict[int, torch.Tensor] = {}  # element indices per draw size
        self.seed(seed)

    def seed(self, seed: Seed | Sequence[Seed], env_ids: torch.Tensor | None = None) -> None:
        """Re-key `env_ids` (all by default): from one seed, or one seed per environment.

        Seeds follow `check_seed` (integers in [0, 2**64)).
        """
        ids = self._ids(env_ids)
        checked = check_seeds(seed)
        if isinstance(checked, int):
            keys = derive_keys(checked, ids, self.salt)
        else:
            seeds = checked
            if len(seeds) != len(ids):
                raise ValueError(f"seed: got {len(seeds)} seeds for {len(ids)} environments")
            keys = derive_keys(seeds, torch.zeros_like(ids), self.salt)
        self.keys[ids] = keys
        self.counters[ids] = 0

    def get_state(self) -> dict[str, torch.Tensor]:
        return {"keys": self.keys.clone(), "counters": self.counters.clone()}

    def set_state(self, state: dict[str, torch.Tensor]) -> None:
        self.keys.copy_(state["keys"])
        self.counters.copy_(state["counters"])

    def _ids(self, env_ids: torch.Tensor | None) -> torch.Tensor:
        if env_ids is None:
            return torch.arange(self.num_envs, device=self.device)
        return env_ids.to(self.device)

    def bits(self, shape: Sequence[int], env_ids: torch.Tensor | None = None) -> torch.Tensor:
        """Raw uint32 values (as int64) of shape `(len(env_ids), *shape)`; advances counters."""
        numel = math.prod(shape)
        element = self._elements.get(numel)
        if element is None:
            element = torch.arange(numel, device=self.device, dtype=torch.int64)
            self._elements[numel] = element
        if env_ids is None:  # the common case: no gathers
            values = _hash(self.keys[:, None], self.counters[:, None], element[None, :])
            self.counters += 1
            return values.reshape(self.num_envs, *shape)
        ids = env_ids.to(self.device)
        values = _hash(self.keys[ids, None], self.counters[ids, None], element[None, :])
        self.counters[ids] += 1
        return values.reshape(len(ids), *shape)

    def uniform_at(
        self, env_idx: torch.Tensor, element_idx: torch.Tensor, stream: int = 0
    ) -> torch.Tensor:
        """Uniform (0, 1) float32 addressed by environment and element index (no advance).

        For sparse draws (one per contact): the value depends on the environment's key,
        its counter plus `stream`, and the element index, not on how many are drawn.
        Call `advance` afterwards by the number of streams used.
        """
        bits = _hash(self.keys[env_idx], self.counters[env_idx] + stream, element_idx)
        return _to_unit_interval(bits)

    def advance(self, draws: int = 1) -> None:
        """Move every environment's counter on by `draws` (after `uniform_at` draws)."""
        self.counters += draws

    def uniform(self, shape: Sequence[int], env_ids: torch.Tensor | None = None) -> torch.Tensor:
        """Uniform float32 in the open interval (0, 1)."""
        return _to_unit_interval(self.bits(shape, env_ids))

    def subset(self, env_ids: torch.Tensor) -> RandomSubset:
        """A view drawing from just the streams of `env_ids` (for a sub-batch)."""
        return RandomSubset(self, env_ids)

    def normal(self, shape: Sequence[int], env_ids: torch.Tensor | None = None) -> torch.Tensor:
        """Standard normal float32: Box-Muller, both outputs of each pair of uniforms used."""
        numel = math.prod(shape)
        half = (numel + 1) // 2
        u = self.uniform((2, half), env_ids)
        radius = torch.sqrt(-2.0 * torch.log(u[:, 0]))
        angle = 2.0 * torch.pi * u[:, 1]
        pairs = torch.cat([radius * torch.cos(angle), radius * torch.sin(angle)], dim=1)
        return pairs[:, :numel].reshape(len(u), *shape)


class RandomSubset:
    """Some environments' streams of a BatchRandom, with the same draw methods."""

    def __init__(self, rng: BatchRandom, env_ids: torch.Tensor) -> None:
        self.rng, self.env_ids = rng, env_ids
        self.num_envs = len(env_ids)

    def uniform(self, shape: Sequence[int]) -> torch.Tensor:
        return self.rng.uniform(shape, self.env_ids)

    def bits(self, shape: Sequence[int]) -> torch.Tensor:
        return self.rng.bits(shape, self.env_ids)

    def normal(self, shape: Sequence[int]) -> torch.Tensor:
        return self.rng.normal(shape, self.env_ids)

    def subset(self, env_ids: torch.Tensor) -> RandomSubset:
        return RandomSubset(self.rng, self.env_ids[env_ids])
