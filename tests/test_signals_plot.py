"""signals.png for any plant: which signals, the ideal run, the missed deadlines."""

from __future__ import annotations

import re

import pytest
from click.testing import CliRunner

import simparc
from simparc.cli import main
from simparc.output.signals import signal_names

LOOP = """
duration: 2 s
cpus: [{name: ecu, scheduler: fixed_priority}]
devices:
  - {name: drive, kind: actuator, inputs: [u]}
  - {name: enc, kind: sensor, sensor: pos, period: 10 ms}
tasks:
  - {name: ctl, cpu: ecu, priority: 1, period: 10 ms, wcet: 1 ms, reads: [enc], code: "tests.plantcode:ConstantThrust", params: {thrust: [0.5], key: drive}, writes: [drive]}
  - {name: hog, cpu: ecu, period: 500 ms, wcet: 30 ms, deadline: 20 ms, priority: 0}
plant:
  model: plant.reference:DCServo
  sensors:
    pos: {kind: state, signal: theta}
  record: 10 ms
"""


def test_the_default_signals_are_the_states_then_the_inputs():
    r = simparc.simulate(simparc.loads(LOOP, "servo.yaml"))
    assert signal_names(r) == ["theta", "omega", "u"]
    r = simparc.simulate(simparc.loads(LOOP.replace("record: 10 ms", "record: 10 ms\n  plot: [u, enc, theta]"), "servo.yaml"))
    assert signal_names(r) == ["u", "enc", "theta"]


def test_signals_png_is_written_for_a_plant_run_with_misses(tmp_path):
    f = tmp_path / "servo.yaml"
    f.write_text(LOOP)
    res = CliRunner().invoke(main, ["run", str(f), "-o", str(tmp_path / "o"), "--ideal"])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "o" / "signals.png").stat().st_size > 10_000
    summary = simparc.simulate(simparc.load(f)).summary
    assert summary["tasks"]["hog"]["deadline_misses"] == 4  # the ticks the figure marks


def test_a_timing_only_run_has_no_signals_png(tmp_path):
    res = CliRunner().invoke(main, ["run", "architecture/timing/minimal.yaml", "-o", str(tmp_path / "o")])
    assert res.exit_code == 0, res.output
    assert not (tmp_path / "o" / "signals.png").exists()


def test_an_unknown_plotted_signal_is_a_located_error():
    with pytest.raises(simparc.ConfigError) as e:
        simparc.loads(LOOP.replace("record: 10 ms", "record: 10 ms\n  plot: [thetaa]"), "servo.yaml")
    (issue,) = e.value.issues
    assert issue.path == "plant.plot[0]" and "did you mean 'theta'" in issue.message and issue.line == 15


def test_a_plant_with_its_own_figures_gets_signals_png_only_when_asked():
    m = simparc.load("architecture/auv_vortex.yaml", ["duration=5s"])
    assert signal_names(simparc.simulate(m)) == []  # mission.png is its figure
    m = simparc.load("architecture/auv_vortex.yaml", ["duration=5s", "plant.plot=[z, theta]"])
    assert signal_names(simparc.simulate(m)) == ["z", "theta"]


CLASH_CODE = """
class Ctl:
    def step(self, t, inputs):
        return {"drive": [0.0], "e": [1.0, 2.0], "e[0]": 99.0}
"""

CLASH = """
duration: 1 s
cpus: [{name: cpu, scheduler: fixed_priority}]
devices: [{name: drive, kind: actuator, inputs: [u]}]
tasks: [{name: ctl, cpu: cpu, period: 100 ms, wcet: 20 ms, writes: [drive], code: "./clash.py:Ctl"}]
plant: {model: plant.reference:Integrator, initial: {x: 1.0}}
"""


def test_two_signals_recorded_as_one_column_stop_the_run(tmp_path):
    """``e[0]`` returned beside a list ``e``: one column would hold two signals (the list's
    element was lost); the run and the ideal loop stop at the first recorded row."""
    from simparc.errors import RunError
    from simparc.ideal import simulate_ideal

    (tmp_path / "clash.py").write_text(CLASH_CODE)
    (tmp_path / "loop.yaml").write_text(CLASH)
    m = simparc.load(tmp_path / "loop.yaml")
    r = simparc.simulate(m)
    msg = "task 'ctl': element 0 of its output 'e' and its output 'e[0]' would both be recorded as the column 'ctl.e[0]': rename one"
    assert r.summary["incomplete"]["reason"].endswith(msg), r.summary["incomplete"]
    with pytest.raises(RunError, match=re.escape(msg)):
        simulate_ideal(m)


CLASH_LATER = """
class Ctl:
    def step(self, t, inputs):
        return {"drive": [0.0], "e": [1.0, 2.0]} if t < 0.5 else {"drive": [0.0], "e[1]": 3.0}
"""


def test_two_signals_of_two_jobs_recorded_as_one_column_stop_the_ideal_loop_too(tmp_path):
    """The list ``e`` of the first jobs, ``e[1]`` of the later ones: one column each job, two
    signals over the run (the ideal loop kept one set of names per call and merged them)."""
    from simparc.errors import RunError
    from simparc.ideal import simulate_ideal

    (tmp_path / "clash.py").write_text(CLASH_LATER)
    (tmp_path / "loop.yaml").write_text(CLASH)
    m = simparc.load(tmp_path / "loop.yaml")
    msg = "task 'ctl': element 1 of its output 'e' and its output 'e[1]' would both be recorded as the column 'ctl.e[1]'"
    assert msg in simparc.simulate(m).summary["incomplete"]["reason"]
    with pytest.raises(RunError, match=re.escape(msg)):
        simulate_ideal(m)
