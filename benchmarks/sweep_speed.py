"""Sweep machinery: the speed-up of 2 workers over 1 on a 200-run study of the reference loop,
for local processes and for a Dask cluster on loopback, and the sweep's per-run overhead for runs
of about a second, measured against the same runs made in-process one after the other."""

from __future__ import annotations

import argparse
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from simparc.study import execute, load_study, run_study

ROOT = Path(__file__).resolve().parent.parent

STUDY_200 = """
architecture: {arch}
set:
  duration: 300 s
vary:
  tasks.controller.wcet: {{from: 5 ms, to: 95 ms, num: 10}}
seeds: 20
metrics: [control.growth]
"""

STUDY_LONG = """
architecture: {arch}
set:
  duration: 120 s
vary:
  buses.link.propagation: [1.0, 1.1, 1.2, 1.3, 1.4, 1.5]
metrics: [control.growth]
"""


def timed(study, executor_factory) -> float:
    with tempfile.TemporaryDirectory() as d:
        ex = executor_factory()
        t = time.perf_counter()
        run_study(study, Path(d), ex)
        wall = time.perf_counter() - t
        ex.shutdown()
    return wall


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--no-dask", action="store_true")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        f = Path(d) / "s200.yaml"
        f.write_text(STUDY_200.format(arch=ROOT / "architecture/timing/integrator_loop.yaml"))
        study = load_study(f)
        g = Path(d) / "slong.yaml"
        g.write_text(STUDY_LONG.format(arch=ROOT / "architecture/timing/integrator_delay_bus.yaml"))
        long_study = load_study(g)
    print(f"{len(study.runs)}-run study of the reference loop")
    one = timed(study, lambda: ProcessPoolExecutor(1))
    two = timed(study, lambda: ProcessPoolExecutor(2))
    print(f"local processes: 1 worker {one:.2f} s, 2 workers {two:.2f} s -> speed-up {one / two:.2f} (target >= 1.7)")
    if not args.no_dask:
        try:
            from distributed import Client, LocalCluster
        except ImportError:
            print("dask: not installed (pip install 'simparc[dask]')")
        else:
            walls = []
            for n in (1, 2):
                with (
                    LocalCluster(n_workers=n, threads_per_worker=1, host="127.0.0.1", dashboard_address=None) as cluster,
                    Client(cluster) as client,
                ):
                    walls.append(timed(study, client.get_executor))
            print(
                f"dask (loopback): 1 worker {walls[0]:.2f} s, 2 workers {walls[1]:.2f} s -> speed-up {walls[0] / walls[1]:.2f} (target >= 1.7)"
            )
    # per-run overhead for runs of about a second (after one warm-up run in this process)
    execute(str(long_study.architecture), long_study.runs[0].overrides, list(long_study.spec.metrics))
    t = time.perf_counter()
    for r in long_study.runs:
        execute(str(long_study.architecture), r.overrides, list(long_study.spec.metrics))
    direct = time.perf_counter() - t
    swept = timed(long_study, lambda: ProcessPoolExecutor(1))
    per = direct / len(long_study.runs)
    print(
        f"runs of {per:.2f} s: in-process {direct:.2f} s, through the sweep (1 worker) {swept:.2f} s -> overhead {100 * (swept - direct) / direct:.1f} % per run (target < 5 %)"
    )


if __name__ == "__main__":
    main()
