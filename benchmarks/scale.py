"""Scale: validation, build and run of generated models, against the targets of a model of
20,000 tasks on 1,000 CPUs with 5,000 CAN messages (validate <= 3 s, build <= 3 s, the run's
cost per job within 20 % of a 10-task model's) and of an empirical distribution of 10^6 samples
(validate <= 1 s). Times are CPU seconds of this process (``time.process_time``), so another
load on the machine counts less; each figure is the best of ``--repeat`` runs. The runs of the
three models are taken in rounds (one run of each, back to back), and the cost ratio is also
computed within each round, so that a slow spell of the machine weighs on both sides of it:
the median, lowest and highest are printed beside the ratio of the best runs.
"""

from __future__ import annotations

import argparse
import random
import statistics
import sys
import tempfile
import time
from pathlib import Path

import simparc
from simparc.kernel.sim import Simulator


def generate(cpus: int, tasks: int, messages: int, duration_ms: int, buses: int = 1) -> str:
    """A model: ``tasks`` periodic tasks spread over ``cpus`` CPUs (10–16 ms, 10 µs each), and
    ``messages`` 8-byte CAN messages between pairs of them, triggering nothing, dealt in turn to
    ``buses`` CAN buses of 1 Mbit/s (one frame takes 160 µs: a bus carries about 80 of these
    messages; more queue without end)."""
    out = [f"duration: {duration_ms} ms", "cpus:"]
    out += [f"  - {{name: c{i}, scheduler: fixed_priority}}" for i in range(cpus)]
    out.append("buses:")
    out += [f"  - {{name: net{b}, kind: can, bandwidth: 1 Mbit/s, id_format: extended}}" for b in range(buses)]
    out.append("tasks:")
    out += [f"  - {{name: t{i}, cpu: c{i % cpus}, period: {10 + (i // cpus) % 7} ms, wcet: 10 us}}" for i in range(tasks)]
    if messages:
        out.append("messages:")
        out += [
            f"  - {{name: m{k}, from: t{(2 * k) % tasks}, to: t{(2 * k + 1) % tasks}, bus: net{k % buses}, size: 8 B}}"
            for k in range(messages)
        ]
    return "\n".join(out) + "\n"


def best(fn, repeat: int) -> tuple[float, object]:
    times, value = [], None
    for _ in range(repeat):
        t0 = time.process_time()
        value = fn()
        times.append(time.process_time() - t0)
    return min(times), value


def run_time(model: object) -> tuple[float, int]:
    """The CPU time of one run of ``model`` on a fresh ``Simulator`` (its build not timed) and
    the number of jobs it ran."""
    sim = Simulator(model)  # type: ignore[arg-type]
    t0 = time.process_time()
    result = sim.run()
    return time.process_time() - t0, len(result.jobs["task"])  # type: ignore[attr-defined]


def build_row(folder: Path, name: str, repeat: int, *spec: int) -> tuple[float, float, object]:
    """The best validate and build CPU times of a generated model (``generate(*spec)``), and the model."""
    f = folder / f"{name}.yaml"
    f.write_text(generate(*spec))
    t_load, m = best(lambda: simparc.load(f), repeat)
    t_build, _ = best(lambda: Simulator(m), repeat)
    return t_load, t_build, m


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a tenth of the size (for CI)")
    ap.add_argument("--repeat", type=int, default=3, help="runs of each model; rounds of the three runs (default 3)")
    a = ap.parse_args()
    k = 10 if a.quick else 1
    print(f"python {sys.version.split()[0]} ({sys.executable}); CPU seconds, best of {a.repeat}")
    with tempfile.TemporaryDirectory() as d:
        folder = Path(d)
        # the same kinds of task (periodic, some sending a message, so on the general path) at
        # two sizes, each running about as many jobs
        sizes = {
            "small": ("10 tasks, 1 cpu, 3 msgs", 1, 10, 3, 200_000 // k),
            # a tenth of the large model, its structure the same (many CPUs waking at one
            # instant, an overloaded bus): what the large one costs more per job is its size
            "mid": (f"{2000 // k:,} tasks, {100 // k:,} cpus, {500 // k:,} msgs", 100 // k, 2000 // k, 500 // k, 1000),
            "big": (f"{20_000 // k:,} tasks, {1000 // k:,} cpus, {5000 // k:,} msgs", 1000 // k, 20_000 // k, 5000 // k, 100),
            # the same, its messages dealt to 200 buses (25 each, none overloaded): every
            # message is carried and delivered, as in the small model, instead of queuing
            "spread": (f"  the same, msgs on {200 // k} buses", 1000 // k, 20_000 // k, 5000 // k, 100, 200 // k),
        }
        built = {key: build_row(folder, key, a.repeat, *spec[1:]) for key, spec in sizes.items()}
        runs: dict[str, list[float]] = {key: [] for key in sizes}  # us per job, by round
        jobs: dict[str, int] = {}
        for _ in range(a.repeat):
            for key in sizes:
                t, jobs[key] = run_time(built[key][2])
                runs[key].append(1e6 * t / max(jobs[key], 1))
        print(f"{'model':<34} {'validate s':>10} {'build s':>8} {'run s':>7} {'jobs':>9} {'us/job':>7}")
        for key, spec in sizes.items():
            tl, tb, _ = built[key]
            us = min(runs[key])
            print(f"{spec[0]:<34} {tl:>10.2f} {tb:>8.2f} {us * jobs[key] / 1e6:>7.2f} {jobs[key]:>9,} {us:>7.2f}")
        for key, what in (("big", "large / small"), ("spread", "large, messages delivered / small")):
            ratio = min(runs[key]) / min(runs["small"])
            rounds = [b / s for b, s in zip(runs[key], runs["small"])]
            print(f"cost per job, {what}: {ratio:.2f} (target <= 1.20)")
            print(
                f"  per round: median {statistics.median(rounds):.2f} (lowest {min(rounds):.2f}, highest {max(rounds):.2f}, {len(rounds)} rounds)"
            )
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
