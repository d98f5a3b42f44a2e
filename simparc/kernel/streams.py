"""Seeded random streams: one per stochastic source, derived from the run seed by the source's
name, so adding a source never changes another source's draws."""

from __future__ import annotations

import zlib

import numpy as np

__all__ = ["stream"]


def stream(seed: int, kind: str, name: str) -> np.random.Generator:
    """The generator of source ``kind:name`` for run ``seed`` (stable across runs and versions)."""
    key = zlib.crc32(f"{kind}:{name}".encode())
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(entropy=seed, spawn_key=(key,))))
