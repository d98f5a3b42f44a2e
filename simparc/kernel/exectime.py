"""Execution-time models: what one job of a task costs on its CPU.

Draws are made in batches from the task's own stream (fast, and independent of other sources).
Every value is scaled by the CPU's speed with ``scale`` so that the kernel and the analysis agree.
"""

from __future__ import annotations

import numpy as np

from ..config import ExecCode, ExecEmpirical, ExecNormal, ExecUniform, ExecutionTime
from ..units import written_ratio

__all__ = ["ExecSampler", "scale", "truncated_normal"]

#: draws are made in batches that start small and double up to this many (a short run of
#: 20,000 tasks draws a few values per task, not 4,096; a long one holds at most this many per
#: task); the values handed out are the same whatever the batches (each draw takes the
#: generator's next words)
_BATCH = 256
_FIRST_BATCH = 8


def scale(ns: int, speed: float) -> int:
    """``ns`` of work on a CPU of relative ``speed``: ceil(ns / speed), at least 1 ns (exact:
    the speed as the decimal it was written as, ``units.written_ratio``: 3 ms at 0.3 is 10 ms)."""
    if speed == 1.0:
        return ns
    num, den = written_ratio(speed).as_integer_ratio()
    return _scaled(ns, num, den)


def _scaled(ns: int, num: int, den: int) -> int:
    """max(1, ceil(ns * den / num)): ``ns`` on a CPU of speed num / den, in integers."""
    return max(1, -(-ns * den // num))


def truncated_normal(rng: np.random.Generator, mean: float, std: float, lo: int, hi: int, size: int) -> np.ndarray:
    """``size`` integers (ns): a normal(mean, std) rounded to the nanosecond, conditioned on
    landing in [lo, hi]. Sampled by inverting the CDF in log space (one uniform per value, no
    rejection loop), so an interval far in a tail costs the same as any other."""
    from scipy.special import log_ndtr, ndtri_exp

    if std <= 0:
        return np.full(size, min(max(round(mean), lo), hi), dtype=np.int64)
    # the rounded value lies in [lo, hi] iff the continuous one lies in [lo - 1/2, hi + 1/2]
    a = (lo - 0.5 - mean) / std
    b = (hi + 0.5 - mean) / std
    flip = a > 0  # an upper tail is sampled as the mirrored lower tail, where log Φ is accurate
    if flip:
        a, b = -b, -a
    la, lb = log_ndtr(a), log_ndtr(b)
    u = rng.random(size)
    # Φ(z) = u Φ(b) + (1 - u) Φ(a), in logs: log Φ(b) + log(u + (1 - u) e^(log Φ(a) - log Φ(b)))
    z = ndtri_exp(lb + np.log(u + (1.0 - u) * np.exp(la - lb)))
    z = np.clip(z, a, b)
    if flip:
        z = -z
    return np.clip(np.rint(mean + std * z), lo, hi).astype(np.int64)


class ExecSampler:
    """Draws execution times (ns, already scaled by the CPU speed) for one task."""

    def __init__(self, model: ExecutionTime | None, wcet: int, speed: float, rng: np.random.Generator | None):
        self.model = model
        self.wcet = wcet
        self.speed = speed
        self.rng = rng
        self.fixed = scale(wcet, speed) if model is None or model.distribution == "fixed" else None
        self.from_code = isinstance(model, ExecCode)
        #: code-reported execution times above the wcet (capped), and the largest of them (s)
        self.overruns = 0
        self.worst_overrun = 0.0
        self._buf: list[int] = []
        self._i = 0
        self._next = _FIRST_BATCH  # the size of the next batch
        #: the speed as the exact ratio num / den of its decimal (for ``_scaled``)
        self._num, self._den = written_ratio(speed).as_integer_ratio()

    @property
    def bounds(self) -> tuple[int, int]:
        """(best, worst) scaled execution time: what the analysis uses."""
        m = self.model
        worst = scale(self.wcet, self.speed)
        if isinstance(m, ExecUniform):
            return scale(m.min, self.speed), scale(m.max, self.speed)
        if isinstance(m, ExecNormal):
            return scale(m.min, self.speed), scale(m.max if m.max is not None else self.wcet, self.speed)
        if isinstance(m, ExecEmpirical):
            return scale(min(m.samples), self.speed), scale(max(m.samples), self.speed)
        if isinstance(m, ExecCode):
            return 1, worst
        return worst, worst

    def draw(self) -> int:
        """The next job's execution time (ns)."""
        if self.fixed is not None:
            return self.fixed
        if self._i >= len(self._buf):
            self._refill()
        v = self._buf[self._i]
        self._i += 1
        return v

    def from_seconds(self, seconds: float) -> int:
        """An execution time reported by the task's code (finite, >= 0), capped to [1 ns, wcet];
        the times above the wcet are counted (``overruns``)."""
        if seconds * 1e9 > self.wcet:
            self.overruns += 1
            self.worst_overrun = max(self.worst_overrun, seconds)
        ns = min(max(1, round(min(seconds, self.wcet / 1e9) * 1e9)), self.wcet)
        return scale(ns, self.speed)

    def _refill(self) -> None:
        m, rng = self.model, self.rng
        assert rng is not None
        size = self._next
        self._next = min(2 * size, _BATCH)
        if isinstance(m, ExecUniform):
            raw = rng.integers(m.min, m.max + 1, size=size)
        elif isinstance(m, ExecNormal):
            hi = m.max if m.max is not None else self.wcet
            raw = truncated_normal(rng, m.mean, m.std, m.min, hi, size)
        elif isinstance(m, ExecEmpirical):
            raw = rng.choice(np.asarray(m.samples, dtype=np.int64), size=size)
        else:  # pragma: no cover - fixed and code never refill
            raise AssertionError(m)
        values = raw.tolist()
        if self.speed != 1.0:
            num, den = self._num, self._den
            values = [_scaled(v, num, den) for v in values]
        self._buf = values
        self._i = 0
