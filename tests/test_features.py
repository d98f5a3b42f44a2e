"""Features (s, s*, interaction row) and task functions that stack them."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from plant.auv import TorpedoAUV3DOF
from plant.seabed import Seabed
from tasks.features import AltimeterFeature, DepthFeature, Feature, stack
from tasks.taskfunction import ContourFollowing, ObstacleAvoidance, control_law

BOTTOM = 100.0  # depth of the flat sea bottom (m)
FLAT = Seabed.from_segments(-1000.0, BOTTOM, 0.0, [("line", 6000.0, None)])


def _auv(altitude: float, pitch: float) -> TorpedoAUV3DOF:
    return TorpedoAUV3DOF(FLAT, initial={"altitude": altitude, "pitch": pitch})


def _depth_of(model: TorpedoAUV3DOF, mount: tuple[float, float], state: list[float], theta0: float) -> float:
    """The depth of the body point ``mount``, measured with the plant's own ray model: a ray
    from the mount, vertical in the world at pitch ``theta0``, to the flat bottom (the ray tilts
    with the body by the perturbation only, a second-order change of its range)."""
    sensor = model.sensor({"kind": "altimeter", "mount": list(mount), "beam": -theta0, "max_range": 1000})
    return BOTTOM - sensor(0.0, state, None)[0]


def _moved(model: TorpedoAUV3DOF, state: list[float], velocity: tuple[float, float, float], h: float) -> list[float]:
    """The state after ``h`` s at the body velocity (u, w, q), by the plant's own kinematics."""
    s = list(state)
    s[3:6] = velocity
    rates = model.derivatives(0.0, s, [0.0, 0.0, 0.0])
    out = list(state)
    for i in range(3):  # x, z, theta
        out[i] += h * rates[i]
    return out


def test_the_features_are_features():
    assert isinstance(AltimeterFeature(0.2), Feature)
    assert isinstance(DepthFeature(50.0), Feature)

    class NoInteraction:
        def signal(self, m: float) -> float:
            return m

        def reference(self, y_d: float) -> float:
            return y_d

    assert not isinstance(NoInteraction(), Feature)


@pytest.mark.parametrize(("mount", "theta"), [((0.0, 0.0), 0.0), ((-1.5, 0.3), 0.2), ((2.0, -0.4), -0.3)])
def test_depth_interaction_against_finite_differences(mount, theta):
    model = _auv(30.0, theta)
    feat = DepthFeature(40.0, mount)
    s0 = model.initial_state()
    z0 = _depth_of(model, mount, s0, theta)
    h = 1e-6
    rates = [(_depth_of(model, mount, _moved(model, s0, v, h), theta) - z0) / h for v in ((1, 0, 0), (0, 1, 0), (0, 0, 1))]
    assert np.allclose(feat.interaction((z0, theta)), rates, atol=1e-4)
    assert feat.signal((z0, theta)) == z0 and feat.reference(12.0) == 40.0


def test_stacking_two_kinds_of_features_by_hand():
    # a vertical ray at the front (beta = 0): delta* = y_d, row (0, -1, m_x); a depth sensor
    # at (-1, 0.2), level vehicle: row (-sin 0, cos 0, -(m_x cos 0 + m_z sin 0)) = (0, 1, 1)
    ray = AltimeterFeature(0.0, (2.5, 0.5))
    depth = DepthFeature(50.0, (-1.0, 0.2))
    task = ContourFollowing([ray, depth], y_d=10.0, k2=2.0)
    v = task.value([12.0, (50.5, 0.0)])
    assert v.e == (2.0 * (12.0 - 10.0), 2.0 * (50.5 - 50.0))
    assert v.J == ((-2.0, 5.0), (2.0, 2.0)) and v.dedt == (0.0, 0.0)
    assert task.error([12.0, (50.5, 0.0)]) == (2.0, 0.5)

    # a slanted ray and a pitched vehicle, from the formulas of eq. 15 and the kinematics
    b, th, k2 = 0.3, 0.2, 1.5
    ray = AltimeterFeature(b, (2.5, 0.5))
    depth = DepthFeature(50.0, (-1.0, 0.2))
    task = ContourFollowing([ray, depth], y_d=10.0, k2=k2, u0=3.0, surge_feedforward=True)
    v = task.value([12.0, (49.0, th)])
    nx, nz = math.sin(b), math.cos(b)
    px, pz = 2.5 + 12.0 * nx, 0.5 + 12.0 * nz
    assert v.e == pytest.approx((k2 * (12.0 - 10.0 / math.cos(b)), k2 * (49.0 - 50.0)), rel=1e-15)
    expect_J = ((-k2 * nz, k2 * (px * nz - pz * nx)), (k2 * math.cos(th), -k2 * (-1.0 * math.cos(th) + 0.2 * math.sin(th))))
    assert np.allclose(v.J, expect_J, rtol=1e-15, atol=0)
    assert np.allclose(v.dedt, (k2 * -nx * 3.0, k2 * -math.sin(th) * 3.0), rtol=1e-15, atol=0)


def test_stacked_interaction_against_finite_differences():
    # a ray normal to the flat bottom (beta = -theta: the approximation of eq. 15 is exact) and
    # a depth sensor: the task's J (over w, q) and surge share (over u) are the finite
    # differences of e_p = k2 (s - s*) along the plant's kinematics and ray model
    theta, k2, u0 = 0.15, 0.7, 1.0
    model = _auv(25.0, theta)
    ray_mount, depth_mount = (2.5, 0.5), (-0.8, 0.3)
    ray = AltimeterFeature(-theta, ray_mount)
    altimeter = model.sensor({"kind": "altimeter", "mount": list(ray_mount), "beam": -theta, "max_range": 1000})
    task = ContourFollowing([ray, DepthFeature(60.0, depth_mount)], y_d=20.0, k2=k2, u0=u0, surge_feedforward=True)

    def measure(state: list[float]) -> list[Any]:
        return [altimeter(0.0, state, None)[0], (_depth_of(model, depth_mount, state, theta), state[2])]

    s0 = model.initial_state()
    v = task.value(measure(s0))
    e0 = np.array(task.error(measure(s0))) * k2
    assert np.allclose(v.e, e0, rtol=1e-15)
    h = 1e-6
    cols = [(np.array(task.error(measure(_moved(model, s0, vel, h)))) * k2 - e0) / h for vel in ((1, 0, 0), (0, 1, 0), (0, 0, 1))]
    J_fd = np.column_stack(cols[1:])  # rows: features; columns: w, q
    assert np.allclose(v.J, J_fd, atol=1e-4)
    assert np.allclose(v.dedt, cols[0] * u0, atol=1e-4)


def test_redundant_features_combine_by_least_squares():
    # p = 3 > 2: C = L (eq. 8-9 with W = I): e = L e_p, J = k2 L L^T
    feats = [AltimeterFeature(-0.2, (-2.5, 0.5)), AltimeterFeature(0.2, (2.5, 0.5)), DepthFeature(45.0, (0.0, 0.0))]
    meas: list[Any] = [11.0, 9.5, (44.0, 0.05)]
    k2, u0 = 1.3, 2.0
    v = ContourFollowing(feats, y_d=10.0, k2=k2, u0=u0, surge_feedforward=True).value(meas)
    errors, rows = stack(feats, meas, 10.0)
    R = np.array(rows)  # p x 3 over (u, w, q)
    e_p = k2 * np.array(errors)
    assert np.allclose(v.e, R[:, 1:].T @ e_p, rtol=1e-14)
    assert np.allclose(v.J, k2 * R[:, 1:].T @ R[:, 1:], rtol=1e-14)
    assert np.allclose(v.dedt, R[:, 1:].T @ (k2 * R[:, 0] * u0), rtol=1e-14)
    with pytest.raises(ValueError, match="two features"):
        ContourFollowing([feats[0]], y_d=10.0)


class PitchFeature:
    """A feature defined outside ``tasks/``: the pitch from an inclinometer, s = θ, s* = 0,
    L = (0, 0, 1) (θ̇ = q)."""

    def signal(self, theta: float) -> float:
        return theta

    def reference(self, y_d: float) -> float:
        return 0.0

    def interaction(self, theta: float) -> tuple[float, float, float]:
        return 0.0, 0.0, 1.0


@pytest.mark.parametrize("second", ["depth", "pitch"])
def test_a_new_feature_drives_the_unchanged_task_function(second):
    # closed loop on the vehicle's kinematics, hovering (u = 0: with surge, the approximated
    # ray row of eq. 15 misses the surge's effect on a ray that is not normal to the bottom and
    # leaves a steady error): a ray holds the altitude, the second feature (a pressure depth or
    # a user's pitch feature) the pitch; both converge to s*
    z_d = 60.0
    # the ray at (2.5, 0.5): level at depth z_d it sees y_d; mounted forward of O it also
    # senses the pitch (a ray at O and a depth sensor at O would both miss q: J singular)
    y_d = BOTTOM - z_d - 0.5
    ray = AltimeterFeature(0.0, (2.5, 0.5))
    other: Feature = DepthFeature(z_d) if second == "depth" else PitchFeature()
    assert isinstance(other, Feature)
    task = ContourFollowing([ray, other], y_d=y_d, k2=1.0)
    model = _auv(10.0, 0.15)
    altimeter = model.sensor({"kind": "altimeter", "mount": [2.5, 0.5], "beam": 0.0, "max_range": 1000})
    s = model.initial_state()
    dt = 0.01
    for _ in range(3000):  # 30 s at k_e = 0.5
        delta = altimeter(0.0, s, None)[0]
        m2 = (s[1], s[2]) if second == "depth" else s[2]
        w, q = control_law(task.value([delta, m2]), 0.5)
        s = _moved(model, s, (0.0, w, q), dt)
    assert abs(s[2]) < 1e-3
    assert altimeter(0.0, s, None)[0] == pytest.approx(y_d, abs=1e-2)
    assert s[1] == pytest.approx(z_d, abs=1e-2)


def test_obstacle_avoidance_reads_the_feature_signal():
    # e_p = -k1 (delta_m / delta - 1) inside delta_m, 0 beyond (eq. 16); row of the ray
    front = AltimeterFeature(math.radians(50), (3.0, 0.3))
    oa = ObstacleAvoidance(front, delta_m=20.0, k1=2.0)
    e, de, row = oa.value(10.0)
    assert e == -2.0 * (20.0 / 10.0 - 1.0) and de == 2.0 * 20.0 / 100.0
    assert row == front.interaction(10.0)[1:]
    assert oa.value(25.0)[:2] == (0.0, 0.0)
