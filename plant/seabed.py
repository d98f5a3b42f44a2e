"""Sea-bottom profiles in the vertical plane, as data.

World frame: x forward (m), z down (m, depth). A profile is built from a start point and a list
of segments, each continuing from the end of the previous one:

- ``{line: L}`` a straight run of length L at the current slope, or ``{line: L, slope: a}``
  at elevation angle a (positive: the bottom rises ahead);
- ``{arc: R, angle: phi}`` a circular arc of radius R turning the slope by phi (positive:
  counterclockwise, the bottom bends upwards) — a smooth curve;
- ``{break: d_alpha}`` an instantaneous slope change (r_min = 0): an *edge* when d_alpha < 0
  (the bottom falls away), a *corner* when d_alpha > 0 (a wall ahead), up to ±100 deg.

Profiles are stored as a fine polyline (arcs at most 1 deg per chord). ``random_profile`` draws
a seeded profile of lines, arcs, edges and corners
(``{random: {seed, length, max_break, min_break, max_slope}}``).
"""

from __future__ import annotations

import math
from bisect import bisect_left, bisect_right
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

__all__ = ["MAX_LENGTH", "Seabed", "random_segments"]

#: the longest line, arc radius or random profile accepted, metres (1000 km)
MAX_LENGTH = 1e6

Quantity = Callable[[Any, str], float]


def _plain(value: Any, dimension: str) -> float:
    """Fallback quantity reader: plain numbers only (SI), angles in radians; a number written
    as a string (YAML 1.1 reads ``1e-3`` as one) is read too."""
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            raise ValueError(f"expected a number ({dimension}), not {value!r}") from None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"expected a number ({dimension})")
    return float(value)


class Seabed:
    """A polyline bottom profile with ray casting and vertical distance queries.

    The queries run once per sensor sample and per recorded row, on a few segments each: the
    segments are kept as float tuples sorted by their smallest x, with the running maximum of
    their largest x, so that two bisections give the segments overlapping an x-interval, and
    each query computes in plain floats exactly what the vectorised formulas
    (``_raycast_arrays``, ``_seg_seg_distance``, used for non-finite queries) compute on every
    segment. The points are read at construction."""

    def __init__(self, points: np.ndarray, kinds: list[str] | None = None):
        pts = np.asarray(points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 2:
            raise ValueError(("segments",), "a profile needs at least one segment")
        self.points = pts
        self.a = pts[:-1]
        self.b = pts[1:]
        self.ab = self.b - self.a
        self.xmin = np.minimum(self.a[:, 0], self.b[:, 0])
        self.xmax = np.maximum(self.a[:, 0], self.b[:, 0])
        #: per polyline segment: "line" or "arc" (what the profile's segment was)
        self.kinds = list(kinds) if kinds is not None else ["line"] * len(self.a)
        # the index: (xmin, xmax, zmin, zmax, ax, az, bx, bz, abx, abz) by increasing xmin
        segs = []
        for (ax, az), (bx, bz), (abx, abz) in zip(self.a.tolist(), self.b.tolist(), self.ab.tolist()):
            segs.append((min(ax, bx), max(ax, bx), min(az, bz), max(az, bz), ax, az, bx, bz, abx, abz))
        segs.sort(key=lambda s: s[0])
        self._segs = segs
        self._xmins = [s[0] for s in segs]
        run = -math.inf
        self._xmax_run = []  # max of xmax over segs[: i + 1]: non-decreasing
        for s in segs:
            run = max(run, s[1])
            self._xmax_run.append(run)

    def _window(self, lo: float, hi: float) -> tuple[int, int]:
        """Indices [i, j) of ``_segs`` holding every segment that overlaps [lo, hi] in x (and
        maybe others, to skip by their xmax when the profile folds back)."""
        return bisect_left(self._xmax_run, lo), bisect_right(self._xmins, hi)

    # ------------------------------------------------------------------ construction

    @classmethod
    def from_config(cls, spec: Mapping[str, Any], quantity: Quantity = _plain) -> Seabed:
        """Build from the YAML mapping ``{start: [x, z], slope: a, segments: [...]}`` or
        ``{random: {...}}``; errors are ``ValueError((path...), message)``."""
        spec = dict(spec)
        allowed = {"start", "slope", "segments", "random"}
        for key in spec:
            if key not in allowed:
                raise ValueError((key,), f"unknown key {key!r}; expected one of {', '.join(sorted(allowed))}")
        start = spec.get("start", [0.0, 50.0])
        if not isinstance(start, (list, tuple)) or len(start) != 2:
            raise ValueError(("start",), "expected [x, depth]")
        x0 = _q(quantity, start[0], "length", ("start", 0))
        z0 = _q(quantity, start[1], "length", ("start", 1))
        for k, v in enumerate((x0, z0)):
            if abs(v) > MAX_LENGTH:
                raise ValueError(("start", k), f"must be within ±{MAX_LENGTH:g} m")
        slope = _q(quantity, spec.get("slope", 0.0), "angle", ("slope",))
        if "random" in spec:
            if "segments" in spec:
                raise ValueError(("random",), "give either segments or random, not both")
            r = spec["random"]
            if not isinstance(r, Mapping):
                raise ValueError(("random",), "expected a mapping {seed, length, max_break}")
            seed = r.get("seed", 0)
            if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**63:
                raise ValueError(("random", "seed"), "expected a non-negative integer")
            length = _q(quantity, r.get("length", 2000.0), "length", ("random", "length"))
            if not 0 < length <= MAX_LENGTH:
                raise ValueError(("random", "length"), f"must be positive and at most {MAX_LENGTH:g} m")
            max_break = _q(quantity, r.get("max_break", math.radians(45)), "angle", ("random", "max_break"))
            if not 0 <= max_break <= math.radians(100) + 1e-9:
                raise ValueError(("random", "max_break"), "must be within 0 to 100 deg")
            min_break = _q(quantity, r.get("min_break", -max_break), "angle", ("random", "min_break"))
            if not -math.radians(100) - 1e-9 <= min_break <= 0:
                raise ValueError(("random", "min_break"), "must be within -100 to 0 deg")
            max_slope = _q(quantity, r.get("max_slope", math.radians(60)), "angle", ("random", "max_slope"))
            if not 0 <= max_slope <= math.radians(90) + 1e-9:
                raise ValueError(("random", "max_slope"), "must be within 0 to 90 deg")
            segs = random_segments(seed, length, max_break, min_break, max_slope)
            return cls.from_segments(x0, z0, slope, segs)
        segs_in = spec.get("segments")
        if not isinstance(segs_in, Sequence) or isinstance(segs_in, str) or not segs_in:
            raise ValueError(("segments",), "expected a non-empty list of {line|arc|break: ...}")
        segs: list[tuple[str, float, float | None]] = []
        for i, seg in enumerate(segs_in):
            if not isinstance(seg, Mapping):
                raise ValueError(("segments", i), "expected {line: L}, {arc: R, angle: phi} or {break: d_alpha}")
            kinds = [k for k in ("line", "arc", "break") if k in seg]
            if len(kinds) != 1:
                raise ValueError(("segments", i), "each segment is exactly one of line, arc, break")
            kind = kinds[0]
            extra = set(seg) - {kind, "slope", "angle"}
            if extra:
                raise ValueError(("segments", i, sorted(extra)[0]), f"unknown key {sorted(extra)[0]!r}")
            if kind == "line":
                length = _q(quantity, seg["line"], "length", ("segments", i, "line"))
                if not 0 < length <= MAX_LENGTH:
                    raise ValueError(("segments", i, "line"), f"must be positive and at most {MAX_LENGTH:g} m")
                sl = _q(quantity, seg["slope"], "angle", ("segments", i, "slope")) if "slope" in seg else None
                segs.append(("line", length, sl))
            elif kind == "arc":
                radius = _q(quantity, seg["arc"], "length", ("segments", i, "arc"))
                if not 0 < radius <= MAX_LENGTH:
                    raise ValueError(("segments", i, "arc"), f"must be positive and at most {MAX_LENGTH:g} m")
                if "angle" not in seg:
                    raise ValueError(("segments", i), "an arc needs an angle")
                phi = _q(quantity, seg["angle"], "angle", ("segments", i, "angle"))
                if abs(phi) > math.pi + 1e-12:
                    raise ValueError(("segments", i, "angle"), "an arc turns the slope by at most ±180 deg")
                segs.append(("arc", radius, phi))
            else:
                d = _q(quantity, seg["break"], "angle", ("segments", i, "break"))
                if abs(d) > math.radians(100) + 1e-9:
                    raise ValueError(("segments", i, "break"), "slope breaks are limited to ±100 deg")
                segs.append(("break", d, None))
        return cls.from_segments(x0, z0, slope, segs)

    @classmethod
    def from_segments(cls, x0: float, z0: float, slope: float, segs: Sequence[tuple[str, float, float | None]]) -> Seabed:
        """Build from (kind, value, extra) tuples (see the module docstring)."""
        pts = [(x0, z0)]
        kinds: list[str] = []
        x, z, a = x0, z0, slope
        for kind, v, extra in segs:
            if kind == "line":
                if extra is not None:
                    a = extra
                x += v * math.cos(a)
                z -= v * math.sin(a)
                pts.append((x, z))
                kinds.append("line")
            elif kind == "arc":
                phi = float(extra or 0.0)
                n = max(1, math.ceil(abs(math.degrees(phi))))
                dphi = phi / n
                for _ in range(n):
                    # chord of an arc step: length 2 R sin(dphi/2) along the mean direction
                    chord = 2 * v * math.sin(abs(dphi) / 2)
                    mid = a + dphi / 2
                    x += chord * math.cos(mid)
                    z -= chord * math.sin(mid)
                    a += dphi
                    pts.append((x, z))
                    kinds.append("arc")
            else:
                a += v
        return cls(np.asarray(pts), kinds)

    def straight_at(self, x: float, margin: float = 0.0) -> bool:
        """Whether x lies over a straight run of the profile, at least ``margin`` (m) from its
        ends (an arc or a slope break)."""
        for (ax, _), (bx, _), kind in zip(self.a, self.b, self.kinds):
            lo, hi = min(ax, bx), max(ax, bx)
            if lo <= x <= hi:
                return kind == "line" and x - lo >= margin and hi - x >= margin
        return False

    # ------------------------------------------------------------------ queries

    def raycast(self, px: float, pz: float, dx: float, dz: float, max_range: float) -> float | None:
        """Distance along the unit direction (dx, dz) from (px, pz) to the first bottom point
        hit within ``max_range``; ``None`` when nothing is hit."""
        ex = px + dx * max_range
        lo, hi = (px, ex) if px <= ex else (ex, px)
        check = lo + hi + pz + dz + max_range
        if check - check != 0:  # NaN or inf: the vectorised formulas say what that gives
            return self._raycast_arrays(px, pz, dx, dz, max_range)
        i, j = self._window(lo, hi)
        best = None
        # p + t d = a + s ab  ->  t = cross(a - p, ab) / cross(d, ab), s = cross(a - p, d) / cross(d, ab)
        for _, xmax, _, _, ax, az, _, _, abx, abz in self._segs[i:j]:
            if xmax < lo:
                continue
            den = dx * abz - dz * abx
            if not abs(den) > 1e-12:
                continue
            apx = ax - px
            apz = az - pz
            s = (apx * dz - apz * dx) / den
            if s >= -1e-12 and s <= 1 + 1e-12:
                t = (apx * abz - apz * abx) / den
                if t >= 0 and t <= max_range and (best is None or t < best):
                    best = t
        return None if best is None else float(best)

    def _raycast_arrays(self, px: float, pz: float, dx: float, dz: float, max_range: float) -> float | None:
        """``raycast`` on the numpy arrays, every overlapping segment at once."""
        ex = px + dx * max_range
        lo, hi = (px, ex) if px <= ex else (ex, px)
        cand = np.nonzero((self.xmax >= lo) & (self.xmin <= hi))[0]
        if cand.size == 0:
            return None
        a = self.a[cand]
        ab = self.ab[cand]
        den = dx * ab[:, 1] - dz * ab[:, 0]
        apx = a[:, 0] - px
        apz = a[:, 1] - pz
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (apx * ab[:, 1] - apz * ab[:, 0]) / den
            s = (apx * dz - apz * dx) / den
        ok = (np.abs(den) > 1e-12) & (s >= -1e-12) & (s <= 1 + 1e-12) & (t >= 0) & (t <= max_range)
        if not ok.any():
            return None
        return float(t[ok].min())

    def depth_below(self, x: float, z: float) -> float | None:
        """Vertical distance from (x, z) down to the first bottom point (None if none below)."""
        return self.raycast(x, z, 0.0, 1.0, 1e7)

    def distance_to_segment(self, p: tuple[float, float], q: tuple[float, float]) -> float:
        """Smallest distance between the segment p-q (a hull axis) and the profile, negative
        when the segment crosses the profile.

        The segments under the hull (overlapping it in x) first, which a crossing must be; then,
        within the best distance d so far (in x, then by bounding boxes), the others: a segment
        whose box is farther than d cannot be nearer."""
        px, pz = p
        qx, qz = q
        check = px + pz + qx + qz
        if check - check != 0:  # NaN or inf
            return self._distance_arrays(p, q)
        lo, hi = (px, qx) if px <= qx else (qx, px)
        zlo, zhi = (pz, qz) if pz <= qz else (qz, pz)
        segs = self._segs
        best = math.inf
        i, j = self._window(lo, hi)
        for k in range(i, j):
            seg = segs[k]
            if seg[1] >= lo:
                d = _seg_seg(px, pz, qx, qz, seg)
                if d < best:
                    best = d
                    if d < 0:
                        return -1.0
        # rounding slack on the bound (the distances are computed to ~1e-16 of the coordinates)
        slack = 1e-6 + 1e-12 * (abs(px) + abs(pz) + abs(qx) + abs(qz))
        reach = best + slack
        i2, j2 = self._window(lo - reach, hi + reach)
        for k in range(i2, j2):
            seg = segs[k]
            xmin, xmax, zmin, zmax = seg[0], seg[1], seg[2], seg[3]
            if i <= k < j and xmax >= lo:
                continue  # done above
            gx = lo - xmax if xmax < lo else xmin - hi if xmin > hi else 0.0
            gz = zlo - zmax if zmax < zlo else zmin - zhi if zmin > zhi else 0.0
            reach = best + slack
            if gx * gx + gz * gz > reach * reach:
                continue
            d = _seg_seg(px, pz, qx, qz, seg)
            if d < best:
                best = d
        return float(best)

    def below(self, x: float, z: float) -> bool:
        """Whether (x, z) lies under the profile, in the rock: a ray from it straight up crosses
        the profile an odd number of times (each segment taken over [its xmin, its xmax) in x,
        so a vertex or a vertical wall is crossed once or not at all)."""
        n = 0
        i, j = self._window(x, x)
        for xmin, xmax, _, zmax, ax, az, _, _, abx, abz in self._segs[i:j]:
            if xmin <= x < xmax and (zmax < z or az + (x - ax) / abx * abz < z):
                n += 1
        return n % 2 == 1

    def signed_distance(self, p: tuple[float, float], q: tuple[float, float]) -> float:
        """``distance_to_segment`` with a sign: positive in the water; when the segment p-q
        crosses the profile or lies under it, minus how deep it reaches into the rock (the
        deepest of its ends and middle; 0 for a segment that crosses with both ends out)."""
        d = self.distance_to_segment(p, q)
        mid = ((p[0] + q[0]) / 2, (p[1] + q[1]) / 2)
        if d >= 0 and not self.below(*mid):
            return d
        return -max(self.distance_to_segment(x, x) if self.below(*x) else 0.0 for x in (p, mid, q))

    def _distance_arrays(self, p: tuple[float, float], q: tuple[float, float]) -> float:
        """``distance_to_segment`` on the numpy arrays, every segment at once."""
        d = _seg_seg_distance(np.array([p[0], p[1]]), np.array([q[0], q[1]]), self.a, self.b)
        return float(d.min())

    @property
    def x_range(self) -> tuple[float, float]:
        return float(self.points[:, 0].min()), float(self.points[:, 0].max())


def _point_seg(px: float, pz: float, s0x: float, s0z: float, s1x: float, s1z: float) -> float:
    """Distance from the point p to the segment s0-s1 (``_seg_seg_distance``'s point_seg, on floats)."""
    dx = s1x - s0x
    dz = s1z - s0z
    L2 = dx * dx + dz * dz
    if L2 < 1e-18:
        L2 = 1e-18
    t = ((px - s0x) * dx + (pz - s0z) * dz) / L2
    if t < 0.0:
        t = 0.0
    elif t > 1.0:
        t = 1.0
    ex = px - (s0x + t * dx)
    ez = pz - (s0z + t * dz)
    return math.sqrt(ex * ex + ez * ez)


def _seg_seg(px: float, pz: float, qx: float, qz: float, seg: tuple[float, ...]) -> float:
    """Distance from the segment p-q to one indexed profile segment, -1 when they cross
    (``_seg_seg_distance`` for one segment, the same operations on floats)."""
    ax, az, bx, bz = seg[4], seg[5], seg[6], seg[7]
    rx = qx - px
    rz = qz - pz
    sx = bx - ax
    sz = bz - az
    den = rx * sz - rz * sx
    if abs(den) > 1e-12:
        apx = ax - px
        apz = az - pz
        t = (apx * sz - apz * sx) / den
        if 0 <= t <= 1:
            u = (apx * rz - apz * rx) / den
            if 0 <= u <= 1:
                return -1.0
    return min(
        _point_seg(px, pz, ax, az, bx, bz),
        _point_seg(qx, qz, ax, az, bx, bz),
        _point_seg(ax, az, px, pz, qx, qz),
        _point_seg(bx, bz, px, pz, qx, qz),
    )


def _seg_seg_distance(p: np.ndarray, q: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from segment p-q to each segment a_i-b_i (0 where they intersect, as negative)."""

    def point_seg(pt: np.ndarray, s0: np.ndarray, s1: np.ndarray) -> np.ndarray:
        d = s1 - s0
        L2 = np.maximum((d * d).sum(axis=-1), 1e-18)
        t = np.clip(((pt - s0) * d).sum(axis=-1) / L2, 0.0, 1.0)
        c = s0 + t[..., None] * d
        return np.sqrt(((pt - c) ** 2).sum(axis=-1))

    dist = np.minimum.reduce(
        [
            point_seg(p[None, :], a, b),
            point_seg(q[None, :], a, b),
            point_seg(a, p[None, :], q[None, :]),
            point_seg(b, p[None, :], q[None, :]),
        ]
    )
    # proper intersection test
    r = q - p
    s = b - a
    den = r[0] * s[:, 1] - r[1] * s[:, 0]
    ap = a - p
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (ap[:, 0] * s[:, 1] - ap[:, 1] * s[:, 0]) / den
        u = (ap[:, 0] * r[1] - ap[:, 1] * r[0]) / den
    cross = (np.abs(den) > 1e-12) & (t >= 0) & (t <= 1) & (u >= 0) & (u <= 1)
    return np.where(cross, -1.0, dist)


def random_segments(
    seed: int, length: float, max_break: float, min_break: float | None = None, max_slope: float = math.radians(60)
) -> list[tuple[str, float, float | None]]:
    """A seeded random profile: lines, arcs and slope breaks, total horizontal extent ~length.

    Breaks are drawn in [min_break, max_break] (min_break defaults to -max_break: edges as deep
    as corners) and clipped so that every slope stays within ±max_slope (arcs within ±45 deg
    too)."""
    lo = -max_break if min_break is None else min_break
    arc_lim = min(math.radians(45), max_slope)
    rng = np.random.default_rng(seed)
    out: list[tuple[str, float, float | None]] = [("line", 150.0, 0.0)]
    total = 150.0
    slope = 0.0
    while total < length:
        kind = rng.choice(["line", "arc", "break"], p=[0.4, 0.3, 0.3])
        if kind == "line":
            L = float(rng.uniform(60, 200))
            out.append(("line", L, None))
            total += L * abs(math.cos(slope))
        elif kind == "arc":
            R = float(rng.uniform(80, 300))
            phi = float(rng.uniform(-0.5, 0.5))
            phi = max(-arc_lim - slope, min(arc_lim - slope, phi))
            out.append(("arc", R, phi))
            slope += phi
            total += R * abs(phi)
        else:
            d = float(rng.uniform(lo, max_break))
            new = max(-max_slope, min(max_slope, slope + d))
            out.append(("break", new - slope, None))
            slope = new
            L = float(rng.uniform(60, 150))
            out.append(("line", L, None))
            total += L * abs(math.cos(slope))
    return out


def _q(quantity: Quantity, value: Any, dimension: str, path: tuple[Any, ...]) -> float:
    try:
        v = float(quantity(value, dimension))
    except ValueError as exc:
        msg = exc.args[-1] if exc.args else str(exc)
        raise ValueError(path, str(msg)) from None
    if not math.isfinite(v):
        raise ValueError(path, "must be finite")
    return v
