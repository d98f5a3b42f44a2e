"""Closed-loop speed: the 600 s VORTEX mission (low level at 50 Hz, three altimeters at 10 Hz
each, every answer running the acquisition and the task function) against real time, and against
a plain fixed-step Python loop of the same plant and controllers without the kernel, measured in
the same run.

The plain loop is what one would write by hand: the same plant code (its fused RK4 step when the
model has one, else RK4 on ``derivatives``), the thrusters' first-order lag solved exactly as the
simulator solves it, the same task code at the same rates and offsets, the same step (the file's
``integrator.step``), the altitude computed at every record instant; commands take effect at the
next step (no splitting at I/O instants, no answer latencies, no CPU). Both are timed warm: a 1 s
mission is simulated first, so that the modules a run imports on first use (scipy's special
functions for a normal execution time) are not counted, as the plain loop's set-up is not.
``--quick`` runs a 60 s mission (for CI) and prints the same lines. A last, instrumented run
says where simparc's time goes (plant steps, sensors, task code, the kernel) and what the ratio
would be with a kernel that cost nothing."""

from __future__ import annotations

import argparse
import math
import platform
import time
from collections.abc import Callable
from functools import partial
from typing import Any

import numpy as np

import simparc
from simparc.config import build_plant
from simparc.kernel.device import SensorRT
from simparc.kernel.sim import Simulator, instantiate

TARGET_RATIO = 1.5


def plain_loop(m: simparc.config.Architecture) -> float:
    """The mission as a hand-written loop (sensors, acquisition, task function, low level, RK4);
    its wall time in seconds, set-up excluded."""
    assert m.plant is not None
    plant, sensors = build_plant(m.plant)
    tasks = {t.name: t for t in m.tasks}
    devices = {d.name: d for d in m.devices}
    acq = instantiate(tasks["acquisition"].code, tasks["acquisition"].params)
    tf = instantiate(tasks["task_function"].code, tasks["task_function"].params)
    ll = instantiate(tasks["low_level"].code, tasks["low_level"].params)
    h_ns = m.plant.integrator.step
    h = h_ns / 1e9

    def every(period_ns: int, offset_ns: int = 0) -> tuple[int, int]:
        return round(period_ns / h_ns), round(offset_ns / h_ns)

    # (name, sensor function, period and offset in steps) of each altimeter the acquisition reads
    altimeters = []
    for name in tasks["acquisition"].params["sensors"]:
        d = devices[name]
        altimeters.append((name, sensors[d.sensor], *every(d.period, d.offset)))
    nav = sensors[devices["nav"].sensor]
    ll_period, _ = every(tasks["low_level"].period)
    record, _ = every(m.plant.record)
    lag = devices["thrusters"].lag / 1e9
    # the lag over a step, as PlantRT integrates it: a + (u - a) e^(-Δt/T) per half step
    g = math.exp(-h / 2 / lag) if lag else 0.0
    step = getattr(plant, "rk4_step", None)
    if step is None:
        f = plant.derivatives

        def step(t: float, y: list[float], dt: float, u0: list[float], um: list[float], u1: list[float]) -> list[float]:
            k1 = f(t, y, u0)
            k2 = f(t + dt / 2, [a + dt / 2 * b for a, b in zip(y, k1)], um)
            k3 = f(t + dt / 2, [a + dt / 2 * b for a, b in zip(y, k2)], um)
            k4 = f(t + dt, [a + dt * b for a, b in zip(y, k3)], u1)
            return [a + dt / 6 * (b + 2.0 * (c + d) + e) for a, b, c, d, e in zip(y, k1, k2, k3, k4)]

    rng = np.random.default_rng(1)
    s = plant.initial_state()
    cmd = [0.0] * len(plant.INPUTS)
    act = list(cmd)
    latest: dict[str, float | None] = {name: None for name, *_ in altimeters}
    setpoint = None
    t0 = time.perf_counter()
    for k in range(round(m.duration / h_ns)):
        t = k * h
        answered = False
        for name, fn, period, offset in altimeters:
            if k % period == offset:
                latest[name] = fn(t, s, rng)[0]
                answered = True
        if answered:  # each answer: acquisition, then the task function on the new ranges
            ranges = acq(t, latest)
            setpoint = tf(t, {"ranges": ranges, "nav": nav(t, s, rng)[0]})
        if k % ll_period == 0:
            cmd = list(ll(t, {"nav": nav(t, s, rng)[0], "setpoint": setpoint})["thrusters"])
        if lag:
            um = [c + (a - c) * g for c, a in zip(cmd, act)]
            u1 = [c + (a - c) * g for c, a in zip(cmd, um)]
            s = step(t, s, h, act, um, u1)
            act = u1
        else:
            s = step(t, s, h, cmd, cmd, cmd)
        if k % record == 0:
            plant.clearance(s)  # the altitude of a timeseries row
    assert all(math.isfinite(x) for x in s)
    return time.perf_counter() - t0


def _timed(fn: Callable[..., Any], spent: dict[str, float], key: str) -> Callable[..., Any]:
    """``fn``, adding its wall time to ``spent[key]``."""
    clock = time.perf_counter

    def timed(*args: Any) -> Any:
        t = clock()
        try:
            return fn(*args)
        finally:
            spent[key] += clock() - t

    return timed


def breakdown(m: simparc.config.Architecture) -> tuple[dict[str, float], int]:
    """Where a run's time goes: the plant's integration steps, its sensors and clearance, the
    task code, and the rest (the kernel), in seconds of one instrumented run (the timers add a
    little to each part); and the run's RK4 steps."""
    spent = {"total": 0.0, "plant steps": 0.0, "sensors and clearance": 0.0, "task code": 0.0}
    sim = Simulator(m)
    plant = sim.plant
    assert plant is not None
    if plant._fused_steps is not None:
        plant._fused_steps = _timed(plant._fused_steps, spent, "plant steps")
    else:
        plant._integrate = _timed(plant._integrate, spent, "plant steps")  # type: ignore[method-assign]
    if plant.clearance is not None:
        plant.clearance = _timed(plant.clearance, spent, "sensors and clearance")
    for d in sim.devices:
        if isinstance(d, SensorRT) and d.name in plant.sensors:
            fn, rng = plant.sensors[d.name]
            d._sample = partial(plant._measure, d.name, _timed(fn, spent, "sensors and clearance"), rng)
    for t in sim.tasks:
        if t.code is not None:
            t.code = _timed(t.code, spent, "task code")
            t.prepare()
    t0 = time.perf_counter()
    sim.run()
    spent["total"] = time.perf_counter() - t0
    spent["kernel (the rest)"] = spent["total"] - sum(v for k, v in spent.items() if k != "total")
    return spent, plant.integration_steps


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--file", default="architecture/auv_vortex.yaml")
    ap.add_argument("--quick", action="store_true", help="a 60 s mission (for CI), the same lines printed")
    ap.add_argument("--repeat", type=int, default=1, help="best of N runs of each (default 1)")
    args = ap.parse_args()
    m = simparc.load(args.file, ["duration=60 s"] if args.quick else [])
    simparc.simulate(simparc.load(args.file, ["duration=1 s"]))  # warm: first-use imports done
    sim_wall = loop_wall = math.inf
    for _ in range(max(1, args.repeat)):
        t = time.perf_counter()
        r = simparc.simulate(m)
        sim_wall = min(sim_wall, time.perf_counter() - t)
        loop_wall = min(loop_wall, plain_loop(m))
    dur = m.duration / 1e9
    jobs = sum(v["jobs"] for v in r.summary["tasks"].values())
    ratio = sim_wall / loop_wall
    verdict = "met" if ratio <= TARGET_RATIO else f"not met, {ratio / TARGET_RATIO:.2f}x the target"
    print(f"interpreter: {platform.python_implementation()} {platform.python_version()}")
    print(f"{args.file}: {dur:g} s mission, {jobs:,} jobs, {len(r.timeseries['t']):,} timeseries rows")
    print(f"simparc.simulate (kernel + plant): {sim_wall:.2f} s wall -> {dur / sim_wall:.1f}x real time")
    print(f"plain fixed-step loop:             {loop_wall:.2f} s wall -> {dur / loop_wall:.1f}x real time")
    print(f"ratio simparc / plain loop:        {ratio:.2f} (target <= {TARGET_RATIO:g}: {verdict})")
    spent, steps = breakdown(m)
    loop_steps = round(m.duration / m.plant.integrator.step)  # type: ignore[union-attr]
    print(f"where simparc's time goes (one instrumented run, {spent['total']:.2f} s):")
    for key in ("plant steps", "sensors and clearance", "task code", "kernel (the rest)"):
        print(f"  {key + ':':<24} {spent[key]:5.2f} s  {100 * spent[key] / spent['total']:4.0f} %")
    # the plain loop spends about what simparc spends on the plant and tasks, with fewer steps
    floor = (spent["total"] - spent["kernel (the rest)"]) / spent["total"] * sim_wall / loop_wall
    print(
        f"RK4 steps: simparc {steps:,} (each I/O instant ends a segment), the plain loop {loop_steps:,}; "
        f"with a kernel that cost nothing the ratio would be about {floor:.2f}"
    )


if __name__ == "__main__":
    main()
