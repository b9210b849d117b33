"""An independent Cryptomatte decode in NumPy: its own MurmurHash3_32 (x86, seed 0) of each UTF-8 name, the
id as the specification derives it (bit 23 flipped where the exponent would be 0 or 255), and the matte as the
summed coverage of the pairs whose id has those bits - written from the specification, not from clfx."""
from __future__ import annotations

import numpy as np


def murmurhash3_32(data: bytes, seed: int = 0) -> int:
    """MurmurHash3's x86 32-bit variant (Austin Appleby's public-domain algorithm)."""
    c1, c2, mask = 0xCC9E2D51, 0x1B873593, 0xFFFFFFFF
    h = seed & mask
    n = len(data) // 4
    for i in range(n):
        k = int.from_bytes(data[4 * i:4 * i + 4], "little")
        k = (k * c1) & mask
        k = ((k << 15) | (k >> 17)) & mask
        k = (k * c2) & mask
        h ^= k
        h = ((h << 13) | (h >> 19)) & mask
        h = (h * 5 + 0xE6546B64) & mask
    tail = data[4 * n:]
    k = 0
    for j, b in enumerate(tail):
        k |= b << (8 * j)
    if tail:
        k = (k * c1) & mask
        k = ((k << 15) | (k >> 17)) & mask
        k = (k * c2) & mask
        h ^= k
    h ^= len(data)
    h ^= h >> 16
    h = (h * 0x85EBCA6B) & mask
    h ^= h >> 13
    h = (h * 0xC2B2AE35) & mask
    h ^= h >> 16
    return h


def name_id(name: str) -> int:
    """The id bits of a name: its hash, with bit 23 flipped when the float's exponent would be 0 or 255."""
    h = murmurhash3_32(name.encode("utf-8"))
    exponent = (h >> 23) & 0xFF
    return h ^ (1 << 23) if exponent in (0, 255) else h


def matte(ranks: np.ndarray, names: list[str]) -> np.ndarray:
    """The matte of ``names`` from (ranks, H, W, 4) float32 (id, coverage, id, coverage), in float64, clamped to
    [0, 1]."""
    wanted = np.array([name_id(n) for n in names], dtype=np.uint32)
    bits = np.ascontiguousarray(ranks, dtype=np.float32).view(np.uint32)
    out = np.zeros(ranks.shape[1:3], dtype=np.float64)
    for pair in (0, 2):
        hit = np.isin(bits[..., pair], wanted)
        out += np.where(hit, ranks[..., pair + 1].astype(np.float64), 0.0).sum(axis=0)
    return np.clip(out, 0.0, 1.0)
