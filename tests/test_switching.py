"""The switching follower's pieces against the paper's geometry (section 7.2-7.3, eq. 22, 35,
40-47, 51) and hand-computed cases."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

import simparc
from simparc.config import warnings_for
from tasks.bottom_following import SwitchingBottomFollower
from tasks.taskfunction import DedtEstimator, JunctionPath, Line, SlopeTracker, dlam, lam

DEG = math.pi / 180


def test_edge_radius_with_a_vertical_s2_is_the_arc_around_the_edge():
    # eq. 41 with beta2 = 0: R = -y_d, and the arc starts right above the edge
    assert JunctionPath.radius_for(50.0, 0.0, -100 * DEG) == pytest.approx(-50.0)
    assert JunctionPath.start_distance(50.0, -50.0, -100 * DEG) == pytest.approx(0.0)
    # eq. 51: the arc of R starts where S3 sees the corner: (y_d + R) tan(da/2) = y_d tan(beta3)
    R = JunctionPath.radius_for(50.0, 60 * DEG, 45 * DEG)
    assert JunctionPath.start_distance(50.0, R, 45 * DEG) == pytest.approx(50.0 * math.tan(60 * DEG))


def test_junction_lasts_the_arc_and_runs_on_along_its_tangents():
    R, da, u0 = 50.0, 40 * DEG, 3.0
    j = JunctionPath(z_a=100.0, theta_a=0.0, radius=R, d_alpha=da, u0=u0)
    assert j.duration == pytest.approx(R * da / u0)  # T = |R| |da| / u0, the arc A-A'
    z_end, th_end, _, _thdot_end = j.reference(j.duration)
    assert th_end == pytest.approx(da)
    # the circle through A tangent to the heading: z = z_A - R (1 - cos theta) (z down)
    assert z_end == pytest.approx(100.0 - R * (1 - math.cos(da)))
    z_later, th_later, _zdot, thdot = j.reference(j.duration + 10.0)
    assert th_later == pytest.approx(da) and thdot == 0.0
    assert z_later == pytest.approx(z_end - 10.0 * u0 * math.sin(da))  # straight on at u0
    z_before, th_before, _, _ = j.reference(-5.0)
    assert th_before == 0.0 and z_before == pytest.approx(100.0)  # level before A


def test_quintic_switch_is_c1_at_both_ends_the_cubic_is_not():
    tau = 4.0
    for shape in ("cubic", "quintic"):
        assert lam(0.0, tau, shape) == 1.0 and lam(tau, tau, shape) == 0.0
        assert all(lam(u, tau, shape) > lam(u + 0.05, tau, shape) for u in np.arange(0.05, 3.9, 0.05))
        # dlam is the derivative of lam
        for u in (0.7, 2.0, 3.3):
            fd = (lam(u + 1e-6, tau, shape) - lam(u - 1e-6, tau, shape)) / 2e-6
            assert dlam(u, tau, shape) == pytest.approx(fd, rel=1e-5)
    assert dlam(tau - 1e-6, tau, "cubic") == pytest.approx(-3 / tau, rel=1e-4)  # eq. 22's kink at tau
    assert abs(dlam(tau - 1e-6, tau, "quintic")) < 1e-9


def test_dedt_estimator_recovers_the_bottoms_motion():
    # e = e0 + (J w + d) t with d = 0.4 /s unknown, J w = -0.1 /s known, noise sigma 0.5
    rng = np.random.default_rng(3)
    est = DedtEstimator(noise=0.5, accel=0.05)
    d = None
    for k in range(600):
        t = 0.1 * k
        e = 2.0 + (0.4 - 0.1) * t + rng.normal(0, 0.5)
        d = est.update(t, (e, -e), (-0.1, 0.1))
    assert d[0] == pytest.approx(0.4, abs=0.05) and d[1] == pytest.approx(-0.4, abs=0.05)


def _fly(profile: list[tuple[float, float]], x_end: float, beta: float = 60 * DEG, h: float = 50.0, sigma: float = 1.0, seed: int = 1):
    """A ray at beta from the vertical, carried level at h above the first line at 3 m/s, 10 Hz
    up to x_end over a polyline bottom; yields (t, origin, ray, range)."""
    rng = np.random.default_rng(seed)
    pts = np.array(profile, dtype=float)
    z0 = pts[0, 1] - h
    ray = (math.sin(beta), math.cos(beta))
    for k in range(int(x_end / 0.3)):
        o = (0.3 * k, z0)
        best = None
        for a, b in itertools.pairwise(pts):
            ab = b - a
            den = ray[0] * ab[1] - ray[1] * ab[0]
            if abs(den) < 1e-12:
                continue
            ap = a - np.array(o)
            s = (ap[0] * ab[1] - ap[1] * ab[0]) / den
            u = (ap[0] * ray[1] - ap[1] * ray[0]) / den
            if s > 0 and 0 <= u <= 1 and (best is None or s < best):
                best = s
        yield 0.1 * k, o, ray, None if best is None else best + rng.normal(0, sigma)


@pytest.mark.parametrize("d_alpha", [45.0, 75.0, -20.0])
def test_tracker_locates_a_break_ahead(d_alpha):
    # a flat bottom at depth 300 with a break at x = 300 m (z down: a rising wall is -z); the ray
    # is carried level 50 m up until the vehicle is 40 m short of the break
    a = d_alpha * DEG
    profile = [(0.0, 300.0), (300.0, 300.0), (300.0 + 400 * math.cos(a), 300.0 - 400 * math.sin(a))]
    tr = SlopeTracker(drift=3.0, threshold=20.0)
    found = [b for b in (tr.update(*step) for step in _fly(profile, 260.0)) if b is not None]
    assert found, "no break located"
    b = found[0]
    assert b.d_alpha is not None
    # the new line is fitted on 12 m of travel: with sigma = 1 m along the ray its elevation is
    # known to about 5 deg (one standard deviation)
    assert math.degrees(b.d_alpha) == pytest.approx(d_alpha, abs=10.0)
    assert math.hypot(b.x - 300.0, b.z - 300.0) < 8.0
    assert abs(b.before.alpha) < 3 * DEG


def test_tracker_reports_an_edge_it_cannot_see_beyond_with_its_bound():
    # a level ray 30 deg below the horizontal passes over a 45 deg edge: Δα is unknown, at least
    # the ray's -30 deg, and the break is where the impacts stopped
    a = -45 * DEG
    profile = [(0.0, 300.0), (300.0, 300.0), (300.0 + 400 * math.cos(a), 300.0 - 400 * math.sin(a))]
    tr = SlopeTracker(drift=3.0, threshold=20.0)
    found = [b for b in (tr.update(*step) for step in _fly(profile, 260.0)) if b is not None]
    assert found and found[0].d_alpha is None
    assert math.degrees(found[0].bound) == pytest.approx(-30.0, abs=1.0)
    assert abs(found[0].x - 300.0) < 5.0


def test_line_fit_is_oriented_forward():
    pts = [(float(x), 300.0 - 0.5 * x) for x in range(20)]
    line = Line.fit(pts, (math.sin(60 * DEG), math.cos(60 * DEG)))
    assert math.degrees(line.alpha) == pytest.approx(math.degrees(math.atan(0.5)))


def test_param_warnings_name_the_equation_values_and_bound():
    ok = SwitchingBottomFollower.param_warnings({"y_d": 50, "betas": [0, 0, 60], "tube": 10})
    assert ok == []
    w = SwitchingBottomFollower.param_warnings({"y_d": 50, "betas": [0, -30, 15], "tube": 10})
    assert any(s.startswith("eq. 40") and "-30" in s and "-22.5" in s for s in w)
    assert any(s.startswith("eq. 47") and "15" in s and "22.5" in s for s in w)
    # eq. 51 at beta3 = 60 deg over a 45 deg corner: R = 50 (tan 60 / tan 22.5 - 1) = 159 m leaves
    # the offset path by R (1 - cos 22.5) = 12.1 m > a 10 m tube (eq. 46)
    w = SwitchingBottomFollower.param_warnings({"y_d": 50, "betas": [0, 0, 60], "tube": 10, "corner_radius": "paper"})
    assert any(s.startswith("eq. 46") and "159" in s and "12.1" in s and "10" in s for s in w)


def test_validation_warns_through_the_architecture():
    m = simparc.load("architecture/paper/fig21_varying_switching.yaml", ["tasks.task_function.params.betas=[0, 0, 15]"])
    assert any("task 'task_function': eq. 47" in w for w in warnings_for(m))
    assert not any("eq." in w for w in warnings_for(simparc.load("architecture/paper/fig21_varying_switching.yaml")))


def _modes(segments: str, duration: str = "160 s") -> tuple[np.ndarray, np.ndarray, dict]:
    text = open("architecture/paper/fig21_varying_switching.yaml").read()
    start = text.index("      segments:")
    end = text.index("  sensors:")
    text = text[:start] + "      segments: " + segments + "\n" + text[end:]
    text = text.replace("duration: 280 s", f"duration: {duration}")
    r = simparc.simulate(simparc.loads(text))
    ts = r.timeseries
    return ts["t"] / 1e9, ts["task_function.mode"], r.summary["control"]


def test_small_break_starts_no_junction():
    _t, mode, c = _modes("[{line: 250 m}, {break: 8 deg}, {line: 400 m}]")
    assert not np.any(mode > 0)
    assert not c["collided"]


def test_corner_junction_lasts_as_long_as_its_arc():
    t, mode, c = _modes("[{line: 250 m}, {break: 45 deg}, {line: 400 m}]")
    on = t[mode == 1]
    assert on.size, "no corner junction"
    # eq. 51 at beta3 = 60 deg bounded by eq. 46 (half the 10 m tube): R = 5 / (1 - cos 22.5 deg);
    # the switches are centred on A and A', so mode 1 lasts T = R da / u0
    R = 5.0 / (1 - math.cos(22.5 * DEG))
    T = R * 45 * DEG / 3.0
    assert on[-1] - on[0] == pytest.approx(T, abs=3.0)
    assert not c["collided"] and c["tube_violation_time"] == 0.0
