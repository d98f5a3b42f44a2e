"""CLI speed: ``simparc run`` (simulation, outputs, terminal tables) against ``simparc.simulate()``
alone, in the same process and the same run.

Two cases:

- the three-task fixed-priority set on one CPU (7/1, 12/3, 20/5 ms), 600 s by default:
  ``simparc run --no-plots`` (summary.json, jobs.csv, messages.csv, trace.json) in jobs per second
  against ``simulate()`` in jobs per second; target ratio >= 0.85;
- the VORTEX mission (``architecture/auv_vortex.yaml``), 600 s by default, with plots: its
  real-time factor (target >= 150x) and its ratio to ``simulate()`` alone (target >= 0.85).

The CLI runs in this process through click's ``CliRunner``, after a warm-up run (so imports are
done). Its start-up is subtracted: the same command on the same file with ``--set duration=1ms``
(no plots), which loads the model, checks and replaces the output folder and prints the tables,
but simulates and writes next to nothing. Every figure is the best of ``--repeat`` rounds, the
measurements of a round taken one after the other; in wall time, and in CPU time of this process
(``time.process_time``: less disturbed by other processes on a shared machine). The ratio is also
computed within each round (its three measurements taken back to back, so that a slow spell of
the machine weighs on both sides of it): their median, lowest and highest are printed.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from click.testing import CliRunner

import simparc
from simparc.cli import main as cli

ROOT = Path(__file__).resolve().parent.parent
VORTEX = ROOT / "architecture" / "auv_vortex.yaml"

THREE_TASKS = """\
name: three_tasks
duration: 600 s
cpus:
  - {name: cpu0, scheduler: fixed_priority}
tasks:
  - {name: t1, cpu: cpu0, period: 7 ms, wcet: 1 ms, priority: 1}
  - {name: t2, cpu: cpu0, period: 12 ms, wcet: 3 ms, priority: 2}
  - {name: t3, cpu: cpu0, period: 20 ms, wcet: 5 ms, priority: 3}
"""


def _cli(runner: CliRunner, args: list[str]) -> tuple[float, float]:
    """Wall and CPU seconds of one ``simparc`` command run in this process (it must succeed)."""
    t, c = time.perf_counter(), time.process_time()
    res = runner.invoke(cli, args, catch_exceptions=False)
    took = time.perf_counter() - t, time.process_time() - c
    if res.exit_code != 0:
        sys.exit(f"simparc {' '.join(args)} failed ({res.exit_code}):\n{res.output}")
    return took


def _simulate(model: object) -> tuple[float, float]:
    """Wall and CPU seconds of ``simulate(model)``."""
    t, c = time.perf_counter(), time.process_time()
    simparc.simulate(model)
    return time.perf_counter() - t, time.process_time() - c


def measure(file: Path, duration: str, plots: bool, repeat: int, out: Path) -> dict[str, float]:
    """Best-of-``repeat`` wall seconds of ``simulate()``, of the CLI run and of its start-up,
    and the same in CPU seconds (``cpu_...``: less disturbed by other processes)."""
    runner = CliRunner()
    sets = ["--set", f"duration={duration}"]
    run = ["run", str(file), "-o", str(out / "run"), *sets] + ([] if plots else ["--no-plots"])
    startup = ["run", str(file), "-o", str(out / "startup"), "--set", "duration=1ms", "--no-plots"]
    model = simparc.load(file, [f"duration={duration}"])
    _cli(runner, startup)  # warm-up: imports, caches
    best = {k: float("inf") for k in ("simulate", "cli", "startup", "cpu_simulate", "cpu_cli", "cpu_startup")}
    ratios = []
    for _ in range(repeat):
        walls = {}
        for key, (wall, cpu) in (("simulate", _simulate(model)), ("cli", _cli(runner, run)), ("startup", _cli(runner, startup))):
            best[key] = min(best[key], wall)
            best["cpu_" + key] = min(best["cpu_" + key], cpu)
            walls[key] = wall
        ratios.append(walls["simulate"] / (walls["cli"] - walls["startup"]))
    best["jobs"] = len(simparc.simulate(model).jobs["task"])
    best["ratios"] = ratios  # type: ignore[assignment]
    return best


def _rounds(ratios: list[float]) -> str:
    return f"per round: median {statistics.median(ratios):.2f} (lowest {min(ratios):.2f}, highest {max(ratios):.2f}, {len(ratios)} rounds)"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", default="600s", help="simulated time of both cases (default 600s)")
    ap.add_argument("--repeat", type=int, default=5, help="rounds; the best of each figure is kept (default 5)")
    ap.add_argument("--quick", action="store_true", help="60 s runs, 3 rounds (for CI)")
    ap.add_argument("--case", choices=["both", "three", "vortex"], default="both", help="which case to run (default both)")
    args = ap.parse_args()
    duration, repeat = ("60s", 3) if args.quick else (args.duration, args.repeat)
    print(f"python {platform.python_version()} ({sys.executable}), numpy {np.__version__}, simparc {simparc.__file__}")
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        three = tmp / "three_tasks.yaml"
        three.write_text(THREE_TASKS)
        if args.case != "vortex":
            three_tasks(three, duration, repeat, tmp)
        if args.case != "three":
            vortex(duration, repeat, tmp)


def three_tasks(three: Path, duration: str, repeat: int, tmp: Path) -> None:
    """The three-task set: ``simparc run --no-plots`` in jobs/s against ``simulate()``."""
    a = measure(three, duration, plots=False, repeat=repeat, out=tmp / "a")
    cli_s = a["cli"] - a["startup"]
    sim_rate, cli_rate = a["jobs"] / a["simulate"], a["jobs"] / cli_s
    print(f"three-task set, {duration}, {a['jobs']:,.0f} jobs")
    print(f"  simulate()                 {a['simulate']:7.3f} s  {sim_rate:>11,.0f} jobs/s")
    print(f"  simparc run --no-plots     {cli_s:7.3f} s  {cli_rate:>11,.0f} jobs/s  (start-up {a['startup']:.3f} s subtracted)")
    print(f"  ratio                      {cli_rate / sim_rate:7.2f}   (target >= 0.85); outputs and tables {cli_s - a['simulate']:.3f} s")
    print(f"  ratio {_rounds(a['ratios'])}")
    cpu = a["cpu_cli"] - a["cpu_startup"]
    print(f"  in CPU time                {a['cpu_simulate']:7.3f} s against {cpu:.3f} s: ratio {a['cpu_simulate'] / cpu:.2f}")


def vortex(duration: str, repeat: int, tmp: Path) -> None:
    """The VORTEX mission with plots: real-time factor, and the ratio to ``simulate()``."""
    v = measure(VORTEX, duration, plots=True, repeat=repeat, out=tmp / "v")
    cli_s = v["cli"] - v["startup"]
    sim_s = simparc.load(VORTEX, [f"duration={duration}"]).duration / 1e9
    print(f"VORTEX mission, {duration}, with plots")
    print(f"  simulate()                 {v['simulate']:7.3f} s  {sim_s / v['simulate']:8.1f}x real time")
    print(
        f"  simparc run                {cli_s:7.3f} s  {sim_s / cli_s:8.1f}x real time  (start-up {v['startup']:.3f} s subtracted; target >= 150x)"
    )
    print(
        f"  ratio                      {v['simulate'] / cli_s:7.2f}   (target >= 0.85); outputs, plots and tables {cli_s - v['simulate']:.3f} s"
    )
    print(f"  ratio {_rounds(v['ratios'])}")
    cpu = v["cpu_cli"] - v["cpu_startup"]
    print(f"  in CPU time                {v['cpu_simulate']:7.3f} s against {cpu:.3f} s: ratio {v['cpu_simulate'] / cpu:.2f}")


if __name__ == "__main__":
    main()
