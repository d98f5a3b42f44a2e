"""Scale: validation, build and run of generated models, against the targets of a model of
20,000 tasks on 1,000 CPUs with 5,000 CAN messages (validate <= 3 s, build <= 3 s, the run's
cost per job within 20 % of a 10-task model's) and of an empirical distribution of 10^6 samples
(validate <= 1 s). Times are CPU seconds of this process (``time.process_time``), so another
load on the machine counts less; each figure is the best of ``--repeat`` runs.
"""

from __future__ import annotations

import argparse
import random
import sys
import tempfile
import time
from pathlib import Path

import simparc
from simparc.kernel.sim import Simulator


def generate(cpus: int, tasks: int, messages: int, duration_ms: int) -> str:
    """A model: ``tasks`` periodic tasks spread over ``cpus`` CPUs (10–16 ms, 10 µs each), and
    ``messages`` 8-byte CAN messages between pairs of them, triggering nothing."""
    out = [f"duration: {duration_ms} ms", "cpus:"]
    out += [f"  - {{name: c{i}, scheduler: fixed_priority}}" for i in range(cpus)]
    out += ["buses:", "  - {name: net, kind: can, bandwidth: 1 Mbit/s, id_format: extended}", "tasks:"]
    out += [f"  - {{name: t{i}, cpu: c{i % cpus}, period: {10 + (i // cpus) % 7} ms, wcet: 10 us}}" for i in range(tasks)]
    if messages:
        out.append("messages:")
        out += [f"  - {{name: m{k}, from: t{(2 * k) % tasks}, to: t{(2 * k + 1) % tasks}, bus: net, size: 8 B}}" for k in range(messages)]
    return "\n".join(out) + "\n"


def best(fn, repeat: int) -> tuple[float, object]:
    times, value = [], None
    for _ in range(repeat):
        t0 = time.process_time()
        value = fn()
        times.append(time.process_time() - t0)
    return min(times), value


def best_run(model: object, repeat: int) -> tuple[float, object]:
    """The best CPU time of ``repeat`` runs of ``model``, each on a fresh ``Simulator`` (its
    build not timed), and the last result."""
    times, result = [], None
    for _ in range(repeat):
        sim = Simulator(model)  # type: ignore[arg-type]
        t0 = time.process_time()
        result = sim.run()
        times.append(time.process_time() - t0)
    return min(times), result


def scale_row(
    folder: Path, name: str, cpus: int, tasks: int, messages: int, duration_ms: int, repeat: int
) -> tuple[float, float, float, int]:
    f = folder / f"{name}.yaml"
    f.write_text(generate(cpus, tasks, messages, duration_ms))
    t_load, m = best(lambda: simparc.load(f), repeat)
    t_build, _ = best(lambda: Simulator(m), repeat)
    t_run, r = best_run(m, repeat)
    return t_load, t_build, t_run, len(r.jobs["task"])  # type: ignore[attr-defined]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a tenth of the size (for CI)")
    ap.add_argument("--repeat", type=int, default=2)
    a = ap.parse_args()
    k = 10 if a.quick else 1
    print(f"python {sys.version.split()[0]} ({sys.executable}); CPU seconds, best of {a.repeat}")
    with tempfile.TemporaryDirectory() as d:
        folder = Path(d)
        # the same kinds of task (periodic, some sending a message, so on the general path) at
        # two sizes, each running about as many jobs
        small = scale_row(folder, "small", 1, 10, 3, 200_000 // k, a.repeat)
        # a tenth of the large model, its structure the same (many CPUs waking at one instant,
        # an overloaded bus): what the large one costs more per job is its size, not its kind
        mid = scale_row(folder, "mid", 100 // k, 2000 // k, 500 // k, 1000, a.repeat)
        big = scale_row(folder, "big", 1000 // k, 20_000 // k, 5000 // k, 100, a.repeat)
        print(f"{'model':<34} {'validate s':>10} {'build s':>8} {'run s':>7} {'jobs':>9} {'us/job':>7}")
        for label, (tl, tb, tr, jobs) in (
            ("10 tasks, 1 cpu, 3 msgs", small),
            (f"{2000 // k:,} tasks, {100 // k:,} cpus, {500 // k:,} msgs", mid),
            (f"{20_000 // k:,} tasks, {1000 // k:,} cpus, {5000 // k:,} msgs", big),
        ):
            print(f"{label:<34} {tl:>10.2f} {tb:>8.2f} {tr:>7.2f} {jobs:>9,} {1e6 * tr / max(jobs, 1):>7.2f}")
        ratio = (big[2] / big[3]) / (small[2] / small[3])
        print(f"cost per job, large / small: {ratio:.2f} (target <= 1.20)")
        print("targets at full size: validate <= 3 s, build <= 3 s")
        n = 1_000_000 // k
        rnd = random.Random(1)
        (folder / "times.csv").write_text("exec_us\n" + "\n".join(str(rnd.randint(100, 900)) for _ in range(n)) + "\n")
        head = "duration: 100 ms\ncpus: [{name: c, scheduler: fixed_priority}]\ntasks:\n"
        (folder / "file.yaml").write_text(
            head
            + "  - {name: t, cpu: c, period: 10 ms, wcet: 1 ms, execution_time: {distribution: empirical, samples: {file: times.csv, unit: us}}}\n"
        )
        inline = ", ".join(f"{rnd.randint(100, 900)} us" for _ in range(n))
        (folder / "inline.yaml").write_text(
            head + f"  - {{name: t, cpu: c, period: 10 ms, wcet: 1 ms, execution_time: {{distribution: empirical, samples: [{inline}]}}}}\n"
        )
        t_file, _ = best(lambda: simparc.load(folder / "file.yaml"), a.repeat)
        t_inline, _ = best(lambda: simparc.load(folder / "inline.yaml"), 1)
        print(f"{n:,} empirical samples: from a file {t_file:.2f} s, inline in the YAML {t_inline:.2f} s (target <= 1 s)")


if __name__ == "__main__":
    main()
