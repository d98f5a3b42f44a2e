"""The closed loop's fast paths compute exactly what their plain counterparts compute: the AUV's
fused RK4 step against the host's generic step on ``derivatives``, the sea bottom's indexed
queries against the vectorised formulas on every segment, the kernel's plant host with and
without the fused step, the cost-function combination written out against its sum() form; and
the closed-loop benchmark's ``--quick`` run prints its lines."""

from __future__ import annotations

import math
import random
import subprocess
import sys

import numpy as np
import pytest

import simparc
from plant.auv import TorpedoAUV3DOF
from plant.seabed import Seabed
from simparc.kernel.plantrt import build_plant_rt
from simparc.plant_contracts import PlantRK4Step
from tasks.taskfunction import TaskValue, cost_function_combination, hybrid

from .conftest import ROOT

SEABED = {"start": [0, 100], "segments": [{"line": 300}, {"break": 0.6}, {"line": 80}, {"arc": 100, "angle": -0.8}, {"line": 400}]}


def generic_rk4(f, t, y, dt, u0, um, u1):
    """The host's generic RK4 step (``PlantRT._integrate`` without ``rk4_step``)."""
    half, sixth = dt / 2, dt / 6
    k1 = f(t, y, u0)
    k2 = f(t + half, [a + half * b for a, b in zip(y, k1)], um)
    k3 = f(t + half, [a + half * b for a, b in zip(y, k2)], um)
    k4 = f(t + dt, [a + dt * b for a, b in zip(y, k3)], u1)
    return [a + sixth * (b + 2.0 * (c + d) + e) for a, b, c, d, e in zip(y, k1, k2, k3, k4)]


@pytest.mark.parametrize("current", [None, [0.3, -0.1], [-0.0, 0.0]])
def test_fused_rk4_step_is_the_generic_step(current):
    params = {"seabed": SEABED} if current is None else {"seabed": SEABED, "current": current}
    auv = TorpedoAUV3DOF.from_config(params, {})
    assert isinstance(auv, PlantRK4Step)
    rnd = random.Random(7)
    for i in range(3000):
        th = rnd.choice([rnd.uniform(-0.5, 0.5), rnd.uniform(-4.0, 4.0), 0.0, math.pi])
        y = [rnd.uniform(-100, 100), rnd.uniform(0, 100), th] + [rnd.choice([rnd.uniform(-4, 4), 0.0, -0.0]) for _ in range(3)]
        u0 = [rnd.uniform(-3000, 3000) for _ in range(3)]
        um, u1 = (u0, u0) if i % 2 else ([rnd.uniform(-3000, 3000) for _ in range(3)], [rnd.uniform(-3000, 3000) for _ in range(3)])
        dt = rnd.choice([0.01, 0.0055, 1e-6])
        # the same floats, signed zeros included
        assert repr(auv.rk4_step(0.0, y, dt, u0, um, u1)) == repr(generic_rk4(auv.derivatives, 0.0, y, dt, u0, um, u1))


def test_a_subclass_with_its_own_dynamics_loses_the_fused_step():
    class Heavier(TorpedoAUV3DOF):
        def derivatives(self, t, s, f):
            d = super().derivatives(t, s, f)
            d[4] += 0.1
            return d

    assert Heavier.from_config({"seabed": SEABED}, {}).rk4_step is None
    assert TorpedoAUV3DOF.from_config({"seabed": SEABED}, {}).rk4_step is not None


PROFILES = [
    Seabed.from_config(SEABED),
    Seabed.from_config({"random": {"seed": 2, "length": 1500}}),
    # a profile that folds back (overhangs): x is not monotone along it
    Seabed(np.array([[0, 100], [50, 100], [60, 40], [30, 30], [40, 90], [200, 95], [200, 20], [400, 100]], float)),
]


@pytest.mark.parametrize("sb", PROFILES)
def test_indexed_queries_are_the_vectorised_ones(sb):
    rnd = random.Random(11)
    (x0, x1), zs = sb.x_range, sb.points[:, 1]
    for _ in range(4000):
        px, pz = rnd.uniform(x0 - 50, x1 + 50), rnd.uniform(zs.min() - 60, zs.max() + 5)
        if rnd.random() < 0.1:  # near a vertex
            vx, vz = sb.points[rnd.randrange(len(sb.points))]
            px, pz = float(vx) + rnd.choice([1e-9, -3.0]), float(vz) - rnd.choice([1e-9, 3.0])
        ang = rnd.choice([rnd.uniform(-math.pi, math.pi), 0.0, math.pi / 2])
        dx, dz, max_range = math.sin(ang), math.cos(ang), rnd.choice([500.0, 50.0, 1e7])
        assert repr(sb.raycast(px, pz, dx, dz, max_range)) == repr(sb._raycast_arrays(px, pz, dx, dz, max_range))
        th, h = rnd.uniform(-1.5, 1.5), rnd.choice([3.0, 0.0, 30.0])
        p, q = (px - h * math.cos(th), pz + h * math.sin(th)), (px + h * math.cos(th), pz - h * math.sin(th))
        assert repr(sb.distance_to_segment(p, q)) == repr(sb._distance_arrays(p, q))
    # non-finite queries go to the vectorised formulas
    assert sb.raycast(math.nan, 50.0, 0.0, 1.0, 500.0) is None
    assert math.isnan(sb.distance_to_segment((math.nan, 1.0), (2.0, 3.0)))


OPEN_LOOP = """
duration: 20 s
seed: 3
cpus: [{name: c, scheduler: fixed_priority}]
devices:
  - {name: thrusters, kind: actuator, inputs: [axial, vert_fore, vert_aft], lag: 50 ms}
  - {name: nav, kind: sensor, sensor: nav, period: 30 ms}
tasks:
  - {name: push, cpu: c, period: 7 ms, wcet: 1 ms, code: "tests.plantcode:ConstantThrust", writes: [thrusters]}
  - {name: log, cpu: c, period: 30 ms, wcet: 1 us, reads: [nav], code: "tasks.examples:Counter"}
plant:
  model: plant.auv:TorpedoAUV3DOF
  initial: {altitude: 40 m, pitch: 5 deg, surge: 1 m/s}
  params: {seabed: {start: [0 m, 100 m], segments: [{line: 5000 m}]}, current: [0.2 m/s, 0.05 m/s]}
  sensors: {nav: {kind: state}}
"""


def test_the_host_gives_the_same_run_with_and_without_the_fused_step():
    m = simparc.loads(OPEN_LOOP, "open_loop.yaml")
    runs = []
    for fused in (True, False):
        p = build_plant_rt(None, m, 0, m.duration)
        if not fused:
            p._rk4_step = None
        act = p.actuators["thrusters"]
        states = []
        for k in range(1, 600):
            act.apply(k * 7_000_000, (500.0, 200.0 + k % 5, -150.0))
            p.sample("nav", k * 9_000_000)
            states.append(list(p.s))
        runs.append(states)
    assert repr(runs[0]) == repr(runs[1])


def cost_function_combination_sums(contour, obstacle, secondary, alpha):
    """``cost_function_combination`` as first written, with sum() over k."""
    ep1, dep1, l3 = obstacle
    err1, l1 = secondary
    g_s = (err1 * l1[0], err1 * l1[1])
    e1 = hybrid(l3, ep1, g_s, alpha)
    n2 = l3[0] ** 2 + l3[1] ** 2
    P = ((l3[0] * l3[0] / n2, l3[0] * l3[1] / n2), (l3[1] * l3[0] / n2, l3[1] * l3[1] / n2)) if n2 > 1e-18 else ((0.0, 0.0), (0.0, 0.0))
    IP = ((1 - P[0][0], -P[0][1]), (-P[1][0], 1 - P[1][1]))
    L11 = ((l1[0] * l1[0], l1[0] * l1[1]), (l1[1] * l1[0], l1[1] * l1[1]))
    A = tuple(tuple(dep1 * l3[i] * l3[j] + alpha * sum(IP[i][k] * L11[k][j] for k in range(2)) for j in range(2)) for i in range(2))
    J2 = contour.J
    e = tuple(sum(A[k][i] * e1[k] for k in range(2)) + sum(J2[k][i] * contour.e[k] for k in range(2)) for i in range(2))
    Jm = tuple(tuple(sum(A[k][i] * A[k][j] + J2[k][i] * J2[k][j] for k in range(2)) for j in range(2)) for i in range(2))
    dedt = tuple(sum(J2[k][i] * contour.dedt[k] for k in range(2)) for i in range(2))
    return TaskValue(e, Jm, dedt)


def test_cost_function_combination_is_its_sum_form():
    rnd = random.Random(13)

    def x():
        return rnd.choice([rnd.uniform(-30, 30), 0.0, -0.0, 1.0, -1.0])

    for _ in range(20000):
        contour = TaskValue((x(), x()), ((x(), x()), (x(), x())), (x(), x()))
        obstacle = (x(), x(), (x(), x()))
        secondary = (x(), (x(), x()))
        alpha = rnd.choice([0.5, 0.0, 2.0])
        assert repr(cost_function_combination(contour, obstacle, secondary, alpha)) == repr(
            cost_function_combination_sums(contour, obstacle, secondary, alpha)
        )


def test_the_closed_loop_benchmark_runs_quick():
    # what it prints, not how fast: no timing is asserted
    r = subprocess.run([sys.executable, "benchmarks/closed_loop_speed.py", "--quick"], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert lines[0].startswith("interpreter: ") and "60 s mission" in lines[1]
    assert lines[2].startswith("simparc.simulate") and "x real time" in lines[2] and "x real time" in lines[3]
    assert lines[4].startswith("ratio simparc / plain loop:") and "target <= 1.5" in lines[4]


@pytest.mark.parametrize("sb", PROFILES)
def test_below_is_the_point_in_polygon_test(sb):
    """``Seabed.below`` against matplotlib's point-in-polygon test of the rock: the profile
    closed by a box far under it."""
    from matplotlib.path import Path as Polygon

    (x0, x1), zs = sb.x_range, sb.points[:, 1]
    deep = float(zs.max()) + 1e4
    rock = Polygon(np.vstack([sb.points, [[sb.points[-1, 0], deep], [sb.points[0, 0], deep]]]))
    rnd = random.Random(5)
    checked = 0
    for _ in range(3000):
        x, z = rnd.uniform(x0 - 20, x1 + 20), rnd.uniform(zs.min() - 30, zs.max() + 30)
        if not x0 < x < x1 or sb.distance_to_segment((x, z), (x, z)) < 1e-6:
            continue  # beyond the ends, or on the profile: the two conventions may differ
        assert sb.below(x, z) == rock.contains_point((x, z)), (x, z)
        checked += 1
    assert checked > 1000


def test_clearance_stays_negative_under_the_bottom():
    """The hull's clearance is minus its depth in the rock, also once it is wholly under the
    bottom (it used to become positive again, the distance to the bottom from below)."""
    auv = TorpedoAUV3DOF.from_config({"seabed": {"start": [0, 100], "segments": [{"line": 1000}]}}, {})
    r, h = auv.p["radius"], auv.p["length"] / 2 - auv.p["radius"]
    state = auv.initial_state()

    def at(x: float, z: float, pitch: float = 0.0) -> float:
        s = list(state)
        s[0], s[1], s[2] = x, z, pitch
        return auv.clearance(s)

    assert at(500, 95) == pytest.approx(5 - r)
    assert at(500, 101) == pytest.approx(-1 - r)
    assert at(500, 170) == pytest.approx(-70 - r)
    # nose up through the bottom: the tail is 2 m deep
    th = math.asin(2 / h)
    assert at(500, 100, th) == pytest.approx(-2 - r)
