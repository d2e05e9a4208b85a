"""The counter-based random streams of `swarm_marl.core.rng`, as numba functions.

Same hash, same addressing: a draw is `hash(key, counter, element)`, so environment b
gets the same raw bits and the same uniforms from these kernels as from `BatchRandom`
(integer arithmetic and an exact int → float conversion). Normals go through float32
`log`, `sqrt`, `cos` and `sin`, whose last bit may differ between libm and torch.

Keys and counters arrive as int64 (the `BatchRandom.keys` / `.counters` numpy views);
every function here is pure: callers advance counters themselves.
"""

from __future__ import annotations

import numpy as np
from numba import njit

_MASK = np.uint64(0xFFFFFFFF)
_GOLDEN = np.uint64(0x9E3779B9)
_STREAM_OFFSET = np.uint64(0x632BE5AB)
_ELEMENT_MULT = np.uint64(0x85EBCA6B)
_M1 = np.uint64(0x7FEB352D)
_M2 = np.uint64(0x846CA68B)
_S8, _S15, _S16 = np.uint64(8), np.uint64(15), np.uint64(16)
_INV_2_24 = np.float32(1.0 / (1 << 24))
_HALF = np.float32(0.5)
_TWO_PI = np.float32(2.0 * np.pi)  # as torch rounds the Python scalar to float32
_MINUS_TWO = np.float32(-2.0)


@njit(cache=True, inline="always")
def mix32(x: np.uint64) -> np.uint64:
    """`swarm_marl.core.rng.mix32` (lowbias32) on a uint64 holding a uint32 value."""
    x = x & _MASK
    x = x ^ (x >> _S16)
    x = (x * _M1) & _MASK
    x = x ^ (x >> _S15)
    x = (x * _M2) & _MASK
    return x ^ (x >> _S16)


@njit(cache=True, inline="always")
def draw_bits(key: np.int64, counter: np.int64, element: np.int64) -> np.uint64:
    """The uint32 value (as uint64) of draw `element` at `counter` of stream `key`."""
    stream = mix32(np.uint64(key) ^ (np.uint64(counter) * _GOLDEN + _STREAM_OFFSET))
    return mix32(stream ^ (np.uint64(element) * _ELEMENT_MULT))


@njit(cache=True, inline="always")
def unit_float(bits: np.uint64) -> np.float32:
    """float32 in (0, 1) from the top 24 of 32 bits (exact, as in `BatchRandom`)."""
    return (np.float32(bits >> _S8) + _HALF) * _INV_2_24


@njit(cache=True, inline="always")
def uniform_at(key: np.int64, counter: np.int64, element: np.int64) -> np.float32:
    """`BatchRandom.uniform_at` for one draw (also element `element` of `uniform`)."""
    return unit_float(draw_bits(key, counter, element))


@njit(cache=True)
def normal_fill(key: np.int64, counter: np.int64, out: np.ndarray) -> None:
    """Fill the 1-D float32 `out` as `BatchRandom.normal((len(out),))` would for this stream.

    Box-Muller on `uniform((2, half))`: output j < half is r_j cos a_j, output half + j
    is r_j sin a_j, with r_j from element j and a_j from element half + j.
    """
    numel = out.shape[0]
    half = (numel + 1) // 2
    for j in range(half):
        u0 = uniform_at(key, counter, j)
        u1 = uniform_at(key, counter, half + j)
        radius = np.sqrt(_MINUS_TWO * np.log(u0))
        angle = _TWO_PI * u1
        out[j] = radius * np.cos(angle)
        if half + j < numel:
            out[half + j] = radius * np.sin(angle)
