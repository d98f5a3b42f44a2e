"""Column tables (dicts of numpy arrays) read in bounded slices, for the writers."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

__all__ = ["chunks"]


def chunks(columns: dict[str, np.ndarray], names: tuple[str, ...], size: int = 65536) -> Iterator[tuple[list[int], ...]]:
    """The named columns as Python lists, ``size`` rows at a time (bounded memory)."""
    n = len(columns[names[0]])
    for a in range(0, n, size):
        yield tuple(columns[c][a : a + size].tolist() for c in names)
