"""Closed-loop speed: the 600 s VORTEX mission (low level at 50 Hz, altimeters at 10 Hz) against
real time, and against a plain fixed-step Python loop of the same plant and controllers without
the kernel (same RK4 step, same task code at the same rates), measured in the same run."""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

import simparc
from simparc.config import build_plant
from simparc.kernel.sim import instantiate


def plain_loop(m: simparc.config.Architecture) -> float:
    """The mission as a hand-written loop: sensors, acquisition, task function, low level, RK4."""
    plant, sensors = build_plant(m.plant)
    tasks = {t.name: t for t in m.tasks}
    acq = instantiate(tasks["acquisition"].code, tasks["acquisition"].params)
    tf = instantiate(tasks["task_function"].code, tasks["task_function"].params)
    ll = instantiate(tasks["low_level"].code, tasks["low_level"].params)
    dev_sensor = {d.name: d.sensor for d in m.devices if d.sensor}
    altimeters = [(name, sensors[dev_sensor[name]]) for name in tasks["acquisition"].params["sensors"]]
    nav = sensors["nav"]
    thr = next(d for d in m.devices if d.name == "thrusters")
    lag = thr.lag / 1e9  # the thrusters' first-order lag, integrated with the plant as here
    rng = np.random.default_rng(1)
    s = plant.initial_state() + [0.0, 0.0, 0.0]  # plant state, then the lagged thrusts
    f = [0.0, 0.0, 0.0]

    def d(t: float, y: list[float], cmd: list[float]) -> list[float]:
        dy = plant.derivatives(t, y[:6], y[6:])
        dy.extend([(c - a) / lag if lag else 0.0 for c, a in zip(cmd, y[6:])])
        return dy

    h = 0.01
    dur = m.duration / 1e9
    t0 = time.perf_counter()
    setpoint = None
    for k in range(round(dur / h)):
        t = k * h
        if k % 10 == 0:  # 10 Hz: altimeters, acquisition, task function
            ranges = acq(t, {name: fn(t, s[:6], rng)[0] for name, fn in altimeters})
            setpoint = tf(t, {"ranges": ranges, "nav": nav(t, s[:6], rng)[0]})
        if k % 2 == 0:  # 50 Hz low level
            f = list(ll(t, {"nav": nav(t, s[:6], rng)[0], "setpoint": setpoint})["thrusters"])
        k1 = d(t, s, f)
        k2 = d(t, [a + h / 2 * b for a, b in zip(s, k1)], f)
        k3 = d(t, [a + h / 2 * b for a, b in zip(s, k2)], f)
        k4 = d(t, [a + h * b for a, b in zip(s, k3)], f)
        s = [a + h / 6 * (b + 2 * c + 2 * dd + e) for a, b, c, dd, e in zip(s, k1, k2, k3, k4)]
        if k % 10 == 0:
            plant.clearance(s[:6])  # the loop records the altitude like the simulator does
    assert all(math.isfinite(x) for x in s)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--file", default="architecture/auv_vortex.yaml")
    args = ap.parse_args()
    m = simparc.load(args.file)
    t = time.perf_counter()
    r = simparc.simulate(m)
    sim_wall = time.perf_counter() - t
    loop_wall = plain_loop(m)
    dur = m.duration / 1e9
    jobs = sum(v["jobs"] for v in r.summary["tasks"].values())
    print(f"{args.file}: {dur:g} s mission, {jobs:,} jobs, {len(r.timeseries['t']):,} timeseries rows")
    print(f"simparc (kernel + plant):   {sim_wall:.2f} s wall  -> {dur / sim_wall:.1f}x faster than real time (target >= 50x)")
    print(f"plain fixed-step loop:      {loop_wall:.2f} s wall  -> {dur / loop_wall:.1f}x faster than real time")
    print(f"ratio simparc / plain loop: {sim_wall / loop_wall:.2f} (target <= 2)")


if __name__ == "__main__":
    main()
