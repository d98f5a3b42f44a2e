"""signals.png for any plant: which signals, the ideal run, the missed deadlines."""

from __future__ import annotations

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
