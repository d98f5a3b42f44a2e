"""Execution times and release jitters are drawn in batches that start small: a short run of many
tasks holds a few values per task, and the values are those of one long draw from the task's
stream, scaled by the CPU's speed exactly as ``exectime.scale`` scales one value."""

from __future__ import annotations

import math
import textwrap
from fractions import Fraction

import numpy as np

import simparc
from simparc.config import ExecUniform
from simparc.kernel.exectime import ExecSampler, scale
from simparc.kernel.streams import stream


def test_batched_draws_are_one_long_draw_scaled_exactly():
    for speed in (1.0, 1.5, 0.7, 1.1, 3.0):
        rng = stream(3, "exec", "t")
        model = ExecUniform(distribution="uniform", min="1000 ns", max="987654 ns")
        assert (model.min, model.max) == (1_000, 987_654)
        s = ExecSampler(model, 987_654, speed, rng)
        got = [s.draw() for _ in range(1000)]
        raw = stream(3, "exec", "t").integers(1_000, 987_655, size=1000).tolist()
        assert got == [scale(v, speed) for v in raw]
        assert got == [max(1, math.ceil(Fraction(v) / Fraction(repr(speed)))) for v in raw]
        assert len(s._buf) <= 256  # never more than a batch held


def test_release_jitter_draws_are_one_long_draw(tmp_path):
    f = tmp_path / "j.yaml"
    f.write_text(
        textwrap.dedent(
            """\
            duration: 3 s
            seed: 7
            cpus: [{name: c, scheduler: fixed_priority}]
            tasks: [{name: t, cpu: c, period: 10 ms, jitter: 2 ms, wcet: 100 us}]
            """
        )
    )
    r = simparc.simulate(simparc.load(f))
    draws = stream(7, "jitter", "t").integers(0, 2_000_001, size=300).tolist()
    assert r.jobs["release"].tolist() == [k * 10_000_000 + d for k, d in enumerate(draws)]


def test_a_short_run_of_many_random_tasks_holds_few_draws(tmp_path):
    tasks = "\n".join(
        f"  - {{name: t{i}, cpu: c{i % 10}, period: 10 ms, wcet: 50 us, execution_time: {{distribution: uniform, min: 1 us, max: 50 us}}}}"
        for i in range(200)
    )
    cpus = "\n".join(f"  - {{name: c{i}, scheduler: fixed_priority, speed: 1.5}}" for i in range(10))
    f = tmp_path / "m.yaml"
    f.write_text(f"duration: 1 ms\ncpus:\n{cpus}\ntasks:\n{tasks}\n")
    from simparc.kernel.sim import Simulator

    sim = Simulator(simparc.load(f))
    sim.run()
    held = [len(t.sampler._buf) for t in sim.tasks]
    assert max(held) <= 8 and np.mean(held) > 0
