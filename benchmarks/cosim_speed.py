"""Co-simulation speed on loopback: lockstep exchanges per second against a bare zenoh query
round trip measured in the same run, and the VORTEX mission co-simulated (plant on a plant node
in another process) against the same mission monolithic: wall-time ratio and the overhead per
exchange."""

from __future__ import annotations

import argparse
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import simparc
from simparc.cosim.link import Link, open_session
from simparc.cosim.protocol import CosimOptions

ROOT = Path(__file__).resolve().parent.parent

ECHO = textwrap.dedent(
    """
    import json, sys, threading, zenoh
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("listen/endpoints", json.dumps([sys.argv[1]]))
    s = zenoh.open(conf)
    s.declare_queryable("bench/echo", lambda q: q.reply(q.key_expr, q.payload.to_bytes()))
    threading.Event().wait()
    """
)


def free_endpoint() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def bare_round_trips(n: int) -> float:
    """Seconds per zenoh query round trip to an echo queryable in another process."""
    ep = free_endpoint()
    proc = subprocess.Popen([sys.executable, "-c", ECHO, ep])
    session = open_session(connect=[ep])
    try:
        payload = b"x" * 200
        while not list(session.get("bench/echo", payload=payload, timeout=1.0)):
            time.sleep(0.05)
        t0 = time.perf_counter()
        for _ in range(n):
            for r in session.get("bench/echo", payload=payload, timeout=5.0):
                r.ok.payload.to_bytes()
        return (time.perf_counter() - t0) / n
    finally:
        session.close()
        proc.kill()


def lockstep_exchanges(n: int, file: str) -> float:
    """Seconds per lockstep step (one sensor sample) against a plant node."""
    from simparc.cosim.plant import plant_digest
    from simparc.cosim.protocol import plant_key

    ep = free_endpoint()
    m = simparc.load(ROOT / file)
    proc = subprocess.Popen([sys.executable, "-m", "simparc.cli", "cosim", "plant", file, "--listen", ep, "--run-id", "bench"], cwd=ROOT)
    session = open_session(connect=[ep])
    try:
        link = Link(session, plant_key("bench"), "plant node", 20.0)
        link.request({"op": "hello", "run": "bench", "seed": m.seed, "end": m.duration, "digest": plant_digest(m)})
        sensor = next(d.name for d in m.devices if d.sensor)
        t0 = time.perf_counter()
        for i in range(n):
            link.request({"op": "step", "ops": [["sample", (i + 1) * 1000, sensor]]})
        dt = (time.perf_counter() - t0) / n
        link.request({"op": "bye"})
        return dt
    finally:
        session.close()
        proc.kill()


def mission(file: str, duration: str) -> tuple[float, float, int]:
    """(monolithic wall s, co-simulated wall s, exchanges) for ``file`` cut to ``duration``."""
    m = simparc.load(ROOT / file, [f"duration={duration}"])
    t0 = time.perf_counter()
    simparc.simulate(m)
    mono = time.perf_counter() - t0
    ep = free_endpoint()
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "simparc.cli",
            "cosim",
            "plant",
            file,
            "--listen",
            ep,
            "--run-id",
            "benchm",
            "--set",
            f"duration={duration}",
        ],
        cwd=ROOT,
    )
    try:
        opts = CosimOptions(connect=(ep,), listen=(free_endpoint(),), run_id="benchm", timeout=30.0)
        simparc.simulate(simparc.load(ROOT / file, ["duration=1s"]), cosim=opts)  # the node is up and warm
        t0 = time.perf_counter()
        r = simparc.simulate(m, cosim=opts)
        co = time.perf_counter() - t0
    finally:
        proc.kill()
    return mono, co, sum(r.extra["cosim"]["exchanges"].values())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("-n", type=int, default=5000, help="round trips per measurement")
    ap.add_argument("--duration", default="600s", help="the mission's length")
    args = ap.parse_args()
    bare = bare_round_trips(args.n)
    step = lockstep_exchanges(args.n, "architecture/timing/integrator_loop.yaml")
    print(f"bare zenoh query round trip (loopback, 200 B): {bare * 1e6:7.0f} us  ({1 / bare:,.0f} /s)")
    print(
        f"lockstep exchange (one sensor sample):         {step * 1e6:7.0f} us  ({1 / step:,.0f} /s), {step / bare:.2f}x the bare round trip"
    )
    mono, co, n = mission("architecture/auv_vortex.yaml", args.duration)
    print(f"auv_vortex.yaml, {args.duration}: monolithic {mono:.2f} s, plant co-simulated {co:.2f} s, ratio {co / mono:.2f}")
    print(f"  {n:,} exchanges; overhead {(co - mono) / n * 1e3:.3f} ms per exchange (target <= 1 ms)")


if __name__ == "__main__":
    main()
