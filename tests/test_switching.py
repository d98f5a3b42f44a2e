"""The switching follower's pieces against the paper's geometry (section 7.2-7.3, eq. 22, 35,
40-47, 51) and hand-computed cases: the junction path and its tangent arc, the switch, the
∂e/∂t estimate, the bottom map (straight runs, breaks, edges passed over) on synthetic rays, the
eq. 40/46/47 warnings, and runs of Fig. 21's file."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

import simparc
from simparc.config import warnings_for
from tasks.bottom_following import SwitchingBottomFollower
from tasks.bottom_map import BottomMap
from tasks.taskfunction import ContourFollowing, DedtEstimator, JunctionPath, Line, dlam, lam, switching_combination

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


def test_junction_pose_follows_its_reference_and_tangent_radius_is_eq_51():
    # pose(t): on the arc x* = x_A + R (sin θ* − sin θ_A); its depth and pitch are reference()'s
    j = JunctionPath(z_a=250.0, theta_a=0.1, radius=40.0, d_alpha=0.6, u0=3.0, x_a=100.0)
    for t in (0.0, 3.0, j.duration, j.duration + 4.0):
        _, z, th = j.pose(t)
        z_ref, th_ref, _, _ = j.reference(t)
        assert z == pytest.approx(z_ref) and th == pytest.approx(th_ref)
    # a step along the path moves the pose by u0 dt in the heading's direction (z down)
    x0, z0, th0 = j.pose(5.0)
    x1, z1, _ = j.pose(5.001)
    assert (x1 - x0) / 0.001 == pytest.approx(3.0 * math.cos(th0), rel=1e-3)
    assert (z1 - z0) / 0.001 == pytest.approx(-3.0 * math.sin(th0), rel=1e-3)
    # from the A of eq. 51 on the first offset line, the arc tangent to the second offset line
    # has the radius of eq. 51: a flat bottom at z = 300, a 45 deg corner at x = 400
    h, da = 50.0, 45 * DEG
    R = JunctionPath.radius_for(h, 60 * DEG, da)
    xa = 400.0 - JunctionPath.start_distance(h, R, da)
    after = Line(400.0, 300.0, da)
    assert JunctionPath.tangent_radius(xa, 300.0 - h, 0.0, after, h) == pytest.approx(R)
    # the arc of that radius ends at height h above the second line, parallel to it
    arc = JunctionPath(300.0 - h, 0.0, R, da, 3.0, x_a=xa)
    x_end, z_end, th_end = arc.pose(arc.duration)
    assert after.height(x_end, z_end) == pytest.approx(h) and th_end == pytest.approx(da)
    # started later, the arc that still ends on the offset line is tighter
    assert 0 < JunctionPath.tangent_radius(xa + 20.0, 300.0 - h, 0.0, after, h) < R


def test_switch_between_contour_and_junction_is_never_singular():
    # the contour task's e = δ − δ* grows when the vehicle is too high, and so does the junction's
    # depth error z* − z: the blended Jacobian λ J¹ + (1 − λ) J² keeps the sign of its
    # determinant over the whole switch (with z − z* it changes sign: eq. 35 blows up there)
    from tasks.features import AltimeterFeature

    contour = ContourFollowing((AltimeterFeature(0.0, (-2.5, 0.5)), AltimeterFeature(0.0, (2.5, 0.5))), 50.0)
    c = contour.value((50.0, 50.0))
    for theta in np.radians([-60.0, -20.0, 0.0, 30.0, 60.0]):
        j = JunctionPath(300.0, 0.0, -50.0, -1.0, 3.0, k=2.0).value(1.0, 250.0, float(theta))
        dets = []
        for u in np.linspace(0.0, 2.0, 41):
            (a, b), (d, e) = switching_combination(c, j, float(u), 2.0, "quintic").J
            dets.append(a * e - b * d)
        assert all(x < 0 for x in dets), theta


def _rays(profile: list[tuple[float, float]], x_end: float, h: float = 50.0, sigma: float = 1.3, seed: int = 1, pitch: float = 0.0):
    """The three rays of Fig. 21's file (S1, S2 at 0 deg from (-2.5, 0.5), (2.5, 0.5); S3 at 60 deg
    from (3, 0.3)) carried level at h above the first point, pitched ``pitch`` (rad, nose up),
    0.3 m a step (3 m/s at 10 Hz) up to x_end over a polyline bottom; yields
    [(origin, ray, range or None)] per step."""
    rng = np.random.default_rng(seed)
    pts = np.array(profile, dtype=float)
    z = pts[0, 1] - h
    ct, st = math.cos(pitch), math.sin(pitch)
    mounts = (((-2.5, 0.5), 0.0), ((2.5, 0.5), 0.0), ((3.0, 0.3), 60 * DEG))
    for k in range(int(x_end / 0.3)):
        x = 0.3 * k
        out = []
        for (mx, mz), beta in mounts:
            o = (x + mx * ct + mz * st, z - mx * st + mz * ct)
            ray = (math.sin(beta + pitch), math.cos(beta + pitch))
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
            out.append((o, ray, None if best is None else best + rng.normal(0, sigma)))
        yield out


def _mapped(profile, x_end, **kw):
    m = BottomMap()
    found = []
    for step in _rays(profile, x_end, **kw):
        m.clear_rays()
        for o, ray, r in step:
            m.observe(o, ray, r)
            if r is not None and r <= 200.0:
                m.add(o[0] + r * ray[0], o[1] + r * ray[1])
        found = m.breaks()
    return m, found


def _profile(d_alpha_deg: float, x_b: float = 300.0, length: float = 400.0) -> list[tuple[float, float]]:
    a = d_alpha_deg * DEG
    return [(-50.0, 300.0), (x_b, 300.0), (x_b + length * math.cos(a), 300.0 - length * math.sin(a))]


@pytest.mark.parametrize("d_alpha", [45.0, 75.0, -20.0])
def test_map_locates_a_break_ahead(d_alpha):
    # a flat bottom at depth 300 with a break at x = 300 m (z down: a rising wall is -z), the
    # rays carried level 50 m up until the vehicle is 40 m short of it: S3 maps the break ahead
    m, found = _mapped(_profile(d_alpha), 260.0)
    brk = [b for b in found if b.d_alpha is not None and abs(b.d_alpha) > 10 * DEG]
    assert len(brk) == 1, found
    b = brk[0]
    assert math.degrees(b.d_alpha) == pytest.approx(d_alpha, abs=3.0)
    assert math.hypot(b.x - 300.0, b.z - 300.0) < 3.0
    assert abs(math.degrees(b.before.alpha)) < 1.0
    # the straight run under the vehicle is the flat, well within a degree
    under = m.under(258.0, 250.0)
    assert under is not None and abs(math.degrees(under.line.alpha)) < 1.0


def test_map_reports_an_edge_its_rays_pass_over_with_its_bound():
    # S3, 30 deg below the horizontal, passes over a 45 deg edge: its far side is hidden, Δα is
    # at least the ray's -30 deg, and the edge is where the mapped bottom ends
    _, found = _mapped(_profile(-45.0), 260.0)
    hidden = [b for b in found if b.d_alpha is None]
    assert len(hidden) == 1 and not [b for b in found if b.d_alpha is not None and abs(b.d_alpha) > 10 * DEG]
    assert math.degrees(hidden[0].bound) == pytest.approx(-30.0, abs=1.0)
    assert abs(hidden[0].x - 300.0) < 3.0


def test_map_places_a_corner_whose_foot_no_ray_met():
    # a 30 deg descent into a 75 deg corner under a vehicle pitched 10 deg up: S3 (20 deg below
    # the horizontal) cannot meet the steeper descent and meets the wall beyond the corner's
    # foot; S1 and S2 map the descent below the vehicle. The two runs meet in the gap between
    # them, at the corner
    a1, a2 = -30 * DEG, 45 * DEG
    b = (40.0 + 150 * math.cos(a1), 300.0 - 150 * math.sin(a1))
    profile = [(-50.0, 300.0), (40.0, 300.0), b, (b[0] + 300 * math.cos(a2), b[1] - 300 * math.sin(a2))]
    m, found = _mapped(profile, 100.0, pitch=10 * DEG)
    runs = {s.run for s in m.reliable()}
    assert len(runs) >= 2  # the descent and the wall, a gap between them
    corners = [x for x in found if x.d_alpha is not None and x.d_alpha > 50 * DEG]
    assert len(corners) == 1, found
    assert math.degrees(corners[0].d_alpha) == pytest.approx(75.0, abs=5.0)
    assert math.hypot(corners[0].x - b[0], corners[0].z - b[1]) < 6.0


def test_map_run_straddling_a_young_edge_is_not_taken_for_the_bottom():
    # the top 20 m of a 50 deg climb and the first 8 m past a -100 deg edge (50 deg down): too
    # short a far side for a split (15 m), so one segment spans both; its line (between the two
    # slopes) is no bottom, so it is not reliable. The same impacts on one straight 28 m run are.
    rng = np.random.default_rng(3)
    up, down = 50 * DEG, -50 * DEG
    edge = (20 * math.cos(up), 300.0 - 20 * math.sin(up))
    kinked, straight = BottomMap(min_span=15.0), BottomMap(min_span=15.0)
    for s_ in np.arange(0.0, 28.0, 0.05):
        n = rng.normal(0, 0.5)
        if s_ < 20:
            x, z = s_ * math.cos(up), 300.0 - s_ * math.sin(up)
        else:
            x, z = edge[0] + (s_ - 20) * math.cos(down), edge[1] - (s_ - 20) * math.sin(down)
        kinked.add(float(x), float(z + n))
        straight.add(float(s_ * math.cos(up)), float(300.0 - s_ * math.sin(up) + n))
    (seg,) = kinked.segments()
    assert seg.kinked and seg.span >= 15.0
    assert kinked.reliable() == []
    (line,) = straight.reliable()
    assert not line.kinked
    assert math.degrees(line.line.alpha) == pytest.approx(50.0, abs=1.0)


def test_map_bins_weigh_alike_and_a_cluster_is_no_wall():
    m = BottomMap()
    rng = np.random.default_rng(2)
    for x in np.arange(0.0, 60.0, 0.3):
        m.add(float(x), 300.0 + rng.normal(0, 1.0))
    # a thousand impacts dwelling on the last bin (rays turning around an edge there), 1.5 m off
    # the line, count as the bin's cap, not as a thousand: the line hardly turns towards them
    for _ in range(1000):
        m.add(59.5, 301.5 + rng.normal(0, 1.0))
    assert m.bins[59][0] == pytest.approx(m.cap)
    (seg,) = m.reliable()
    assert abs(math.degrees(seg.line.alpha)) < 0.5
    # a few impacts spread down a ray (a vertical streak) are not a wall
    m2 = BottomMap()
    for z in np.linspace(250.0, 300.0, 12):
        m2.add(10.0 + 0.01 * float(z), float(z))
    assert m2.reliable() == []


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


def test_fig21_edge_seen_while_climbing_and_the_corner_behind_it():
    # Fig. 21's -100 deg edge at x = 185 m comes at the top of a 45 deg climb, where S3 looks
    # over it and S1, S2 meet it only at A: the map has it as an edge whose far side is hidden,
    # and its arc (mode 2) flies over the top; the 80 deg corner at x = 220 m, 35 m behind it,
    # gets its own junction (mode 1) at once
    text = open("architecture/paper/fig21_varying_switching.yaml").read().replace("duration: 280 s", "duration: 100 s")
    r = simparc.simulate(simparc.loads(text))
    ts = r.timeseries
    x, mode = ts["x"], ts["task_function.mode"]
    over_edge = (x > 170.0) & (x < 200.0)
    assert np.all(mode[over_edge] == 2)
    assert np.any(mode[(x > 220.0) & (x < 245.0)] == 1)
    c = r.summary["control"]
    assert not c["collided"] and c["tube_violation_time"] == 0.0


@pytest.mark.parametrize(
    ("params", "message"),
    [
        ({"tau": 0}, "tau must be positive, not 0"),
        ({"k": -2}, "k must be positive, not -2"),
        ({"map_span": 0}, "map_span must be positive, not 0"),
        ({"hold_max": -1}, "hold_max must be zero or more, not -1"),
        ({"merge_gap": -5}, "merge_gap must be zero or more, not -5"),
        ({"max_slope": 100}, "max_slope must be within (0, 90) deg, not 100"),
        ({"betas": [0, 0]}, "betas: three angles in deg (S1 and S2 below, S3 ahead), not 2"),
    ],
)
def test_switching_follower_refuses_out_of_range_params_by_name(params, message):
    with pytest.raises(ValueError) as e:
        SwitchingBottomFollower(y_d=50.0, u0=3.0, **params)
    assert message in str(e.value)
