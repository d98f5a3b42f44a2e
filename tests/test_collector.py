"""The cyclic collector around reading, validating, building and running a model: no collection
while a model is read, validated or built, the interpreter's settings restored after each phase
(also after an error), and a user's own setting (collector off) kept."""

from __future__ import annotations

import gc

import pytest

import simparc
from simparc.collector import RUN_THRESHOLD0, paused, quiet_run
from simparc.errors import ConfigError
from simparc.kernel.sim import Simulator

# 600 tasks on 30 CPUs and 150 messages: far more objects than one young generation holds
MODEL = (
    "\n".join(
        ["duration: 50 ms", "cpus:"]
        + [f"  - {{name: c{i}, scheduler: fixed_priority}}" for i in range(30)]
        + ["buses: [{name: net, kind: can, bandwidth: 1 Mbit/s, id_format: extended}]", "tasks:"]
        + [f"  - {{name: t{i}, cpu: c{i % 30}, period: {10 + i % 7} ms, wcet: 10 us}}" for i in range(600)]
        + ["messages:"]
        + [f"  - {{name: m{k}, from: t{2 * k}, to: t{2 * k + 1}, bus: net, size: 8 B}}" for k in range(150)]
    )
    + "\n"
)


@pytest.fixture
def collections():
    """The generations collected while the test runs (``gc.callbacks``)."""
    seen: list[int] = []

    def count(phase: str, info: dict) -> None:
        if phase == "start":
            seen.append(info["generation"])

    gc.callbacks.append(count)
    try:
        yield seen
    finally:
        gc.callbacks.remove(count)


def test_reading_validating_and_building_collect_once_each(collections):
    # paused, then one young collection when the collector is back (the phase's new objects):
    # reading, then validating, then building; unpaused, the same took 47 and 18 collections
    gc.collect()
    collections.clear()
    m = simparc.loads(MODEL, "big.yaml")
    assert collections in ([], [0], [0, 0])
    collections.clear()
    sim = Simulator(m)
    assert collections in ([], [0])
    assert gc.isenabled() and len(sim.tasks) == 600


def test_the_summary_and_the_analysis_collect_at_most_once(collections, monkeypatch):
    import contextlib

    import simparc.analysis.holistic as holistic
    import simparc.metrics as metrics
    from simparc.analysis import analyze

    m = simparc.loads(MODEL, "big.yaml")
    r = simparc.simulate(m)
    gc.collect()
    collections.clear()
    assert len(r.summary["tasks"]) == 600
    assert collections in ([], [0])
    collections.clear()
    assert len(analyze(m).bounds) > 600
    assert collections in ([], [0])
    # unpaused, the same collect more often (the check above can fail)
    monkeypatch.setattr(metrics, "paused", contextlib.nullcontext)
    monkeypatch.setattr(holistic, "paused", contextlib.nullcontext)
    r.__dict__.pop("summary")
    collections.clear()
    assert r.summary["tasks"]
    analyze(m)
    assert len(collections) > 4


def test_the_same_without_the_pause_collects_often(collections, monkeypatch):
    # the check above can fail: with the pause made a no-op, reading the model collects often
    import contextlib

    import simparc.config.loading as loading
    import simparc.yamlio as yamlio

    monkeypatch.setattr(yamlio, "paused", contextlib.nullcontext)
    monkeypatch.setattr(loading, "paused", contextlib.nullcontext)
    gc.collect()
    collections.clear()
    simparc.loads(MODEL, "big.yaml")
    assert len(collections) > 10


def test_settings_restored_after_errors_and_a_users_choice_kept():
    with pytest.raises(ConfigError):
        simparc.loads("duration: 1 s\ncpus: [{name: c, scheduler: nope}]\n")
    assert gc.isenabled()
    with pytest.raises(ConfigError):
        simparc.loads("duration: [1, 2\n")  # a YAML syntax error
    assert gc.isenabled()
    gc.disable()
    try:
        simparc.loads(MODEL)
        assert not gc.isenabled()  # the user turned it off: it stays off
    finally:
        gc.enable()


def test_paused_nests_and_quiet_run_restores_thresholds():
    old = gc.get_threshold()
    with paused():
        with paused():
            assert not gc.isenabled()
        assert not gc.isenabled()
    assert gc.isenabled()
    with pytest.raises(RuntimeError), quiet_run():
        assert gc.get_threshold()[0] >= RUN_THRESHOLD0
        raise RuntimeError
    assert gc.get_threshold() == old
    assert gc.get_freeze_count() == 0


def test_a_run_leaves_the_collector_as_it_was():
    old = gc.get_threshold()
    r = simparc.simulate(simparc.loads(MODEL))
    assert len(r.jobs["task"]) > 0
    assert gc.isenabled() and gc.get_threshold() == old and gc.get_freeze_count() == 0
