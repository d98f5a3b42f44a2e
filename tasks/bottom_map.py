"""A world-frame map of the sea bottom from the altimeters' impacts, cut into straight runs.

The switching follower (``tasks.bottom_following``) needs, ahead of the vehicle, where the slope
breaks B are and their Δα (sections 7.2-7.3: the junction's radius, eq. 41 / 51, and its
duration T = |R Δα| / u0). The paper detects a break by a jump test on a range and estimates Δα
'through geometrical reasoning' (the remark after eq. 46). Here every ray's impact — the two
contour rays S1, S2 below the vehicle and the front ray S3 ahead (Figs. 8, 10, 14) — is placed in
the world frame from the navigation, and the impacts are accumulated in bins of ``bin`` metres
of x (the bottom is a graph z(x): no slope reaches 90 deg); a bin holds at most ``cap`` impacts'
worth (a full bin forgets its oldest share), so that every part of the bottom weighs alike
however long the rays dwell on it.

The binned impacts are cut into straight runs by a two-line likelihood-ratio test (the GLR form
of the jump test): a run is split where two total-least-squares lines fit its impacts better than
one, the sum of squared distances falling by more than ``threshold`` times the impacts' noise
variance ``noise``², both parts holding ``min_points`` impacts (and ``density`` per metre) over
``min_span`` metres. A gap of more than ``gap`` metres without impacts separates runs: the rays
did not meet the bottom between them, either a corner's foot hidden from a front ray less steep
than the slope before it (the lines of the two runs then meet in the gap: a break like the
others) or the far side of an edge, which the rays passed over (``breaks``). A straight run is
taken for the bottom (``reliable``) if it is ``min_span`` long, holds as many impacts as a split
needs and is no steeper than ``max_slope``.

Pure Python: the sums of each bin are kept, so that a line's fit over any range of bins costs a
few operations (prefix sums).
"""

from __future__ import annotations

import itertools
import math
from bisect import bisect_left
from dataclasses import dataclass

from .taskfunction import Line, intersect

__all__ = ["BottomMap", "MappedBreak", "Segment"]


@dataclass(frozen=True)
class Segment:
    """A straight run of the mapped bottom: its total-least-squares line, the x of its first and
    last bins' impacts (``x0`` < ``x1``), its impact count, the rms distance of its impacts to the
    line, the run of contiguous bins (no gap) it belongs to, and its length (from its first bin's
    mean impact to its last's)."""

    line: Line
    x0: float
    x1: float
    n: int
    rms: float
    run: int
    span: float
    kinked: bool = False

    def z_at(self, x: float) -> float:
        """The line's depth at x."""
        d = self.line.direction
        return self.line.z + (x - self.line.x) * d[1] / d[0]


@dataclass(frozen=True)
class MappedBreak:
    """A slope break of the mapped bottom: the point B, the lines before and after it and
    Δα = α_after − α_before (positive: a corner). ``after`` and ``d_alpha`` are None for an edge
    whose far side no ray has met yet (the rays passed over it): B is then the last mapped point
    before it and ``bound`` the largest Δα the rays that passed over it allow (negative)."""

    x: float
    z: float
    before: Line
    after: Line | None
    d_alpha: float | None
    bound: float = 0.0


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def _scatter(n: float, sx: float, sz: float, sxx: float, sxz: float, szz: float) -> tuple[float, float, float]:
    """The centred scatter matrix (a, b, c) = (Σ(x-x̄)², Σ(x-x̄)(z-z̄), Σ(z-z̄)²)."""
    return sxx - sx * sx / n, sxz - sx * sz / n, szz - sz * sz / n


def _sse(n: float, sx: float, sz: float, sxx: float, sxz: float, szz: float) -> float:
    """The sum of squared distances to the total-least-squares line (the scatter's least
    eigenvalue)."""
    if n < 2:
        return 0.0
    a, b, c = _scatter(n, sx, sz, sxx, sxz, szz)
    return max(0.0, 0.5 * (a + c) - math.sqrt(0.25 * (a - c) ** 2 + b * b))


class BottomMap:
    """Impacts binned in x, cut into ``Segment``s (see the module's docstring).

    ``noise`` is the standard deviation (m) of an impact across the bottom (the ranges' noise),
    ``threshold`` the two-line test's threshold on (SSE₁ − SSE₂) / noise², ``graze`` how far
    (m) above a run's last impact a ray may pass and still show the bottom beyond it hidden
    (``breaks``), ``max_slope`` in degrees. Impacts are kept from ``keep`` metres behind the x
    given to ``forget`` on.
    """

    def __init__(
        self,
        bin: float = 1.0,
        noise: float = 1.5,
        threshold: float = 150.0,
        min_points: int = 8,
        min_span: float = 15.0,
        gap: float = 8.0,
        keep: float = 80.0,
        density: float = 0.3,
        graze: float = 10.0,
        cap: int = 20,
        max_slope: float = 80.0,
    ):
        self.cap = float(cap)
        self.max_slope = math.radians(max_slope)
        self.density = float(density)
        self.graze = float(graze)
        self.bin = float(bin)
        self.noise2 = float(noise) ** 2
        self.threshold = float(threshold)
        self.min_points = int(min_points)
        self.min_span = float(min_span)
        self.gap = float(gap)
        self.keep = float(keep)
        #: the origin of the coordinates the sums are kept in (the first impact: small numbers)
        self.origin: tuple[float, float] | None = None
        #: per bin index: [n, Σx, Σz, Σx², Σxz, Σz²] (x, z from ``origin``)
        self.bins: dict[int, list[float]] = {}
        self.keys: list[int] = []  # the bins' indices, sorted
        self._cache: list[Segment] | None = None
        #: the rays of the current step: (origin, unit direction, range or None)
        self._rays: list[tuple[tuple[float, float], tuple[float, float], float | None]] = []
        #: per bin of a run's last impact: (steps a ray has passed over it, the Δα bound)
        self._over: dict[int, tuple[int, float]] = {}

    # ------------------------------------------------------------------ data

    def add(self, x: float, z: float) -> None:
        """One impact at (x, z) (world frame, z down)."""
        if self.origin is None:
            self.origin = (x, z)
        ox, oz = self.origin
        u, v = x - ox, z - oz
        k = math.floor(x / self.bin)
        s = self.bins.get(k)
        if s is None:
            s = self.bins[k] = [0.0] * 6
            i = bisect_left(self.keys, k)
            self.keys.insert(i, k)
        if s[0] >= self.cap:
            # a full bin forgets its oldest share: every part of the bottom weighs alike in the
            # fits, however long the rays dwell on it (the vertex of an edge the vehicle turns
            # around, hit by both contour rays for the whole turn)
            f = (self.cap - 1.0) / s[0]
            for m in range(6):
                s[m] *= f
        s[0] += 1.0
        s[1] += u
        s[2] += v
        s[3] += u * u
        s[4] += u * v
        s[5] += v * v
        self._cache = None

    def forget(self, x: float) -> None:
        """Drop the bins more than ``keep`` metres behind x."""
        k = math.floor((x - self.keep) / self.bin)
        i = bisect_left(self.keys, k)
        if i:
            for key in self.keys[:i]:
                del self.bins[key]
            del self.keys[:i]
            self._cache = None

    def observe(self, origin: tuple[float, float], ray: tuple[float, float], rng: float | None) -> None:
        """One ray of the current step (``rng`` None: no echo), for the test of edges passed over
        (``breaks``); ``clear_rays`` starts the next step."""
        self._rays.append((origin, ray, rng))

    def clear_rays(self) -> None:
        """Forget the current step's rays."""
        self._rays = []

    # ------------------------------------------------------------------ queries

    def under(self, x: float, z: float) -> Segment | None:
        """The straight run of the mapped bottom nearest to (x, z) (None: none mapped)."""
        best, out = math.inf, None
        for s in self.reliable():
            ax, az, bx, bz = s.x0, s.z_at(s.x0), s.x1, s.z_at(s.x1)
            ex, ez = bx - ax, bz - az
            L2 = ex * ex + ez * ez
            u = 0.0 if L2 < 1e-12 else max(0.0, min(1.0, ((x - ax) * ex + (z - az) * ez) / L2))
            d = math.hypot(x - ax - u * ex, z - az - u * ez)
            if d < best:
                best, out = d, s
        return out

    # ------------------------------------------------------------------ breaks

    def breaks(self, tol: float = 15.0, confirm: int = 3) -> list[MappedBreak]:
        """The breaks between consecutive reliable segments, by increasing x; call it once a step
        (it counts the steps that show an edge).

        Within a run, the break is where the two lines cross, if that is within ``tol`` metres
        of the segments' ends (else the lines are too alike to place it: no break); so too
        between two runs whose lines cross in the gap between them, below the runs' ends (a
        break whose vertex no ray met). Otherwise the bottom beyond a run's last impact E is
        hidden: it is an edge once rays of ``confirm`` steps (not necessarily in a row, while
        the run's last impact stays within ``gap`` metres of E) passed over E (the ray's path
        less than ``graze`` metres above E and its echo, or its lack of one, beyond the gap that
        follows E), with Δα at most the ray's elevation minus the line's; else E is only as far
        as the rays have looked.
        """
        segs = self.reliable()
        out: list[MappedBreak] = []
        over: dict[int, tuple[int, float]] = {}
        for m, a in enumerate(segs):
            b = segs[m + 1] if m + 1 < len(segs) else None
            if b is not None:
                p = intersect(a.line, b.line)
                meet = p is not None and a.x1 - tol <= p[0] <= b.x0 + tol
                if b.run == a.run and b.x0 - a.x1 <= self.gap:
                    if meet:
                        out.append(MappedBreak(p[0], p[1], a.line, b.line, _wrap(b.line.alpha - a.line.alpha)))
                    continue
                if meet and p[1] >= min(a.z_at(a.x1), b.z_at(b.x0)) - tol:
                    # the lines of two runs meet in the gap between them, below the runs' ends: a
                    # break whose vertex the rays did not reach (a corner's foot, hidden from a
                    # front ray less steep than the slope before it)
                    out.append(MappedBreak(p[0], p[1], a.line, b.line, _wrap(b.line.alpha - a.line.alpha)))
                    continue
            ex, ez = a.x1, a.z_at(a.x1)
            bound = self._passed_over(ex, ez, a.line)
            key = math.floor(ex / self.bin)
            # the run's end creeps on as impacts come near it: the count follows it
            near = [k for k in self._over if abs(k - key) * self.bin <= self.gap]
            n, b0 = max((self._over[k] for k in near), default=(0, 0.0))
            if bound is not None:
                n, b0 = n + 1, min(b0, bound)
            if n:
                over[key] = (n, b0)
            if n >= confirm:
                out.append(MappedBreak(ex, ez, a.line, None, None, b0))
        self._over = over
        return out

    def _passed_over(self, ex: float, ez: float, line: Line) -> float | None:
        """The Δα bound from the rays of this step that passed over (ex, ez), or None."""
        bound = None
        for (ox, oz), (dx, dz), rng in self._rays:
            if dx <= 1e-6 or ox >= ex:
                continue
            # the ray's depth at ex must be above E (z down), and its echo beyond the gap
            z_ray = oz + (ex - ox) * dz / dx
            if not ez - self.graze < z_ray < ez:
                continue
            if rng is not None and ox + rng * dx <= ex + self.gap:
                continue
            b = _wrap(math.atan2(-dz, dx) - line.alpha)
            bound = b if bound is None else min(bound, b)
        return None if bound is None else min(bound, 0.0)

    # ------------------------------------------------------------------ segmentation

    def segments(self) -> list[Segment]:
        """The mapped bottom as straight runs, by increasing x."""
        if self._cache is not None:
            return self._cache
        keys = self.keys
        nb = len(keys)
        if not nb:
            self._cache = []
            return self._cache
        # prefix sums over the sorted bins, and each bin's mean x (for spans and gaps)
        pre = [[0.0] * 6]
        for k in keys:
            s = self.bins[k]
            p = pre[-1]
            pre.append([p[0] + s[0], p[1] + s[1], p[2] + s[2], p[3] + s[3], p[4] + s[4], p[5] + s[5]])
        self._pre = pre
        ox = self.origin[0] if self.origin else 0.0
        self._mx = [self.bins[k][1] / self.bins[k][0] + ox for k in keys]
        self._mz = [self.bins[k][2] / self.bins[k][0] for k in keys]  # from the origin's z
        runs = []
        start = 0
        for i in range(1, nb):
            if self._mx[i] - self._mx[i - 1] > self.gap:
                runs.append((start, i))
                start = i
        runs.append((start, nb))
        out: list[Segment] = []
        for r, (a, b) in enumerate(runs):
            cuts = [a, b]
            self._split(a, b, cuts)
            cuts.sort()
            cuts = self._refine(cuts)
            for i, j in itertools.pairwise(cuts):
                out.append(self._segment(i, j, r, self._kinked(i, j)))
        self._cache = out
        return out

    def reliable(self) -> list[Segment]:
        """The segments that stand for the bottom: ``min_span`` metres long at least, with as
        many impacts as a split needs, no steeper than ``max_slope`` (a few impacts spread
        along a ray are not a wall), and not straddling a break too young to be cut
        (``Segment.kinked``)."""
        return [
            s
            for s in self.segments()
            if s.span >= self.min_span
            and s.n >= max(self.min_points, self.density * s.span)
            and abs(s.line.alpha) <= self.max_slope
            and not s.kinked
        ]

    def _sums(self, i: int, j: int) -> tuple[float, float, float, float, float, float]:
        p, q = self._pre[i], self._pre[j]
        return q[0] - p[0], q[1] - p[1], q[2] - p[2], q[3] - p[3], q[4] - p[4], q[5] - p[5]

    def _span(self, i: int, j: int) -> float:
        return math.hypot(self._mx[j - 1] - self._mx[i], self._mz[j - 1] - self._mz[i])

    def _ok(self, i: int, j: int) -> bool:
        span = self._span(i, j)
        return span >= self.min_span and self._pre[j][0] - self._pre[i][0] >= max(self.min_points, self.density * span)

    def _best(self, i: int, j: int) -> tuple[float, int]:
        """The best cut k of bins [i, j) and its gain SSE(i, j) − SSE(i, k) − SSE(k, j)."""
        whole = _sse(*self._sums(i, j))
        best, at = -1.0, -1
        for k in range(i + 1, j):
            if not (self._ok(i, k) and self._ok(k, j)):
                continue
            g = whole - _sse(*self._sums(i, k)) - _sse(*self._sums(k, j))
            if g > best:
                best, at = g, k
        return best, at

    def _split(self, i: int, j: int, cuts: list[int]) -> None:
        """Binary segmentation of bins [i, j): cut where the two-line test passes, recursively."""
        if self._pre[j][0] - self._pre[i][0] < 2 * self.min_points:
            return
        gain, k = self._best(i, j)
        if k < 0 or gain < self.threshold * self.noise2:
            return
        cuts.append(k)
        self._split(i, k, cuts)
        self._split(k, j, cuts)

    def _refine(self, cuts: list[int]) -> list[int]:
        """Each inner cut moved to its best place between its neighbours (binary segmentation
        places a cut for the whole range, not for the two parts it ends up between)."""
        for m in range(1, len(cuts) - 1):
            i, j = cuts[m - 1], cuts[m + 1]
            _, k = self._best(i, j)
            if k > 0:
                cuts[m] = k
        return cuts

    def _kinked(self, i: int, j: int) -> bool:
        """Whether bins [i, j) fit two lines better than one by the split test's margin, with
        parts too short for a split (a third of ``min_span``): a run that straddles a break it
        cannot cut yet, such as the top of a slope and the first metres past an edge."""
        whole = _sse(*self._sums(i, j))
        if whole < self.threshold * self.noise2:
            return False
        short = self.min_span / 3
        for k in range(i + 1, j):
            if self._pre[k][0] - self._pre[i][0] < self.min_points or self._pre[j][0] - self._pre[k][0] < self.min_points:
                continue
            if self._span(i, k) < short or self._span(k, j) < short:
                continue
            if whole - _sse(*self._sums(i, k)) - _sse(*self._sums(k, j)) >= self.threshold * self.noise2:
                return True
        return False

    def _segment(self, i: int, j: int, run: int, kinked: bool = False) -> Segment:
        n, sx, sz, sxx, sxz, szz = self._sums(i, j)
        ox, oz = self.origin if self.origin else (0.0, 0.0)
        mx, mz = sx / n, sz / n
        if n >= 2:
            a, b, c = _scatter(n, sx, sz, sxx, sxz, szz)
            phi = 0.5 * math.atan2(2 * b, a - c)  # the direction of the largest spread
        else:
            phi = 0.0
        dx, dz = math.cos(phi), math.sin(phi)
        if dx < 0:  # oriented forward: the bottom is a graph z(x)
            dx, dz = -dx, -dz
        rms = math.sqrt(_sse(n, sx, sz, sxx, sxz, szz) / n) if n >= 2 else 0.0
        return Segment(
            Line(mx + ox, mz + oz, math.atan2(-dz, dx)), self._mx[i], self._mx[j - 1], int(n), rms, run, self._span(i, j), kinked
        )
