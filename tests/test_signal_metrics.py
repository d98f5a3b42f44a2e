"""Control metrics by signal: python-control's step_info definitions, checked against
python-control itself and against the closed-form second-order response; the YAML front door."""

from __future__ import annotations

import math

import numpy as np
import pytest

import simparc
from simparc.signal_metrics import error_integrals, step_info

control = pytest.importorskip("control")


def second_order(zeta: float, wn: float, t: np.ndarray) -> np.ndarray:
    """The unit-step response of wn² / (s² + 2 ζ wn s + wn²), underdamped."""
    wd = wn * math.sqrt(1 - zeta**2)
    phi = math.acos(zeta)
    return 1 - np.exp(-zeta * wn * t) * np.sin(wd * t + phi) / math.sqrt(1 - zeta**2)


@pytest.mark.parametrize("zeta, wn, final", [(0.2, 3.0, 1.0), (0.5, 1.0, 2.5), (0.7, 10.0, -1.0)])
def test_step_info_is_python_controls(zeta, wn, final):
    t = np.linspace(0.0, 12.0 / (zeta * wn), 20_001)
    y = final * second_order(zeta, wn, t)
    ours = step_info(t, y, final)
    ref = control.step_info(y, t, final_output=final)
    assert ours["rise_time"] == pytest.approx(ref["RiseTime"], abs=1e-12)
    assert ours["settling_time"] == pytest.approx(ref["SettlingTime"], abs=1e-12)
    assert ours["overshoot"] == pytest.approx(ref["Overshoot"], abs=1e-9)
    assert ours["undershoot"] == pytest.approx(ref["Undershoot"], abs=1e-9)
    assert ours["peak"] == pytest.approx(ref["Peak"], abs=1e-12)
    assert ours["peak_time"] == pytest.approx(ref["PeakTime"], abs=1e-12)


def test_step_info_against_the_closed_form_second_order():
    zeta, wn = 0.3, 2.0
    dt = 1e-4
    t = np.arange(0.0, 20.0, dt)
    info = step_info(t, second_order(zeta, wn, t), 1.0)
    wd = wn * math.sqrt(1 - zeta**2)
    assert info["overshoot"] == pytest.approx(100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2)), rel=1e-6)
    assert info["peak_time"] == pytest.approx(math.pi / wd, abs=dt)
    # the 2 % settling instant: the last time |y - 1| = 0.02, found on a fine grid by bisection
    f = lambda x: abs(second_order(zeta, wn, np.array([x]))[0] - 1) - 0.02
    grid = np.arange(0.0, 20.0, 1e-3)
    last = grid[np.nonzero([f(x) >= 0 for x in grid])[0][-1]]
    lo, hi = last, last + 1e-3
    for _ in range(60):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if f(mid) >= 0 else (lo, mid)
    assert info["settling_time"] == pytest.approx(lo, abs=2 * dt)


def test_error_integrals_of_a_known_error():
    t = np.linspace(0.0, 2.0, 2001)
    e = np.exp(-t)
    m = error_integrals(t, e)
    assert m["iae"] == pytest.approx(1 - math.exp(-2), rel=1e-6)
    assert m["ise"] == pytest.approx((1 - math.exp(-4)) / 2, rel=1e-6)
    assert m["itae"] == pytest.approx(1 - 3 * math.exp(-2), rel=1e-6)  # ∫ t e^-t dt on [0, 2]


FIRST_ORDER = """
duration: 5 s
cpus: [{name: ecu, scheduler: fixed_priority}]
devices:
  - {name: drive, kind: actuator, inputs: [u]}
tasks:
  - {name: ctl, cpu: ecu, period: 1 s, wcet: 1 ms, code: "tests.plantcode:ConstantThrust", params: {thrust: [2.0], key: drive}, writes: [drive]}
plant:
  model: plant.reference:FirstOrderLag
  params: {time_constant: 0.5 s}
  record: 1 ms
  metrics:
    - {signal: x, kind: step, reference: 2.0, start: 1 ms}
    - {signal: x, kind: tracking, reference: 2.0, name: track}
"""


def test_a_first_order_lag_in_the_loop_has_its_textbook_figures():
    r = simparc.simulate(simparc.loads(FIRST_ORDER, "lag.yaml"))
    y = r.control["x"]
    # y = 2 (1 - exp(-(t - 1 ms) / tau)) from the command at 1 ms: rise 10-90 % = tau ln 9,
    # 2 % settling = tau ln 50, no overshoot; samples are 1 ms apart
    assert y["rise_time"] == pytest.approx(0.5 * math.log(9), abs=1.5e-3)
    assert y["settling_time"] == pytest.approx(0.5 * math.log(50), abs=1.5e-3)
    assert y["overshoot"] == 0.0 and y["undershoot"] == 0.0
    assert y["iae"] == pytest.approx(2 * 0.5 * (1 - math.exp(-(5 - 0.001) / 0.5)), rel=1e-3)
    assert r.control["track"]["max"] == pytest.approx(2.0, rel=1e-9)
    assert r.summary["control"]["x"]["rise_time"] == y["rise_time"]


@pytest.mark.parametrize("name, what", [("t", "the time"), ("x", "a state of the plant"), ("u", "an applied input of the plant")])
def test_a_sensor_named_like_a_timeseries_column_is_refused(name, what):
    """Its readings would overwrite the column (the time, a state, an input) in timeseries.csv
    and in every metric computed from it."""
    text = INTEGRATOR_SENSOR.replace("SENSOR", name)
    with pytest.raises(simparc.ConfigError) as e:
        simparc.loads(text, "loop.yaml")
    (issue,) = e.value.issues
    assert issue.path == f"devices.{name}.name" and issue.line == 5 and f"column {name!r}, which is {what}" in issue.message
    simparc.loads(INTEGRATOR_SENSOR.replace("SENSOR", "xs"), "loop.yaml")


INTEGRATOR_SENSOR = """
duration: 1 s
cpus: [{name: cpu, scheduler: fixed_priority}]
devices:
  - {name: SENSOR, kind: sensor, sensor: x, period: 100 ms}
  - {name: drive, kind: actuator, inputs: [u]}
tasks:
  - {name: c, cpu: cpu, period: 100 ms, wcet: 20 ms, reads: [SENSOR], writes: [drive],
     code: "tasks.examples:Proportional", params: {gain: 1.0, signal: SENSOR, output: drive}}
plant:
  model: plant.reference:Integrator
  initial: {x: 1.0}
  sensors: {x: {kind: state, signal: x}}
"""


@pytest.mark.parametrize(
    "edit, where, message",
    [
        (("{signal: x, kind: step", "{signal: xx, kind: step"), "plant.metrics[0].signal", "did you mean 'x'"),
        (("kind: step, reference: 2.0", "kind: step, reference: u"), "plant.metrics[0]", "a step goes to a number"),
        (("start: 1 ms}", "start: 1 ms, rise: [0.9, 0.1]}"), "plant.metrics[0]", "lower limit must be below"),
        (("name: track}", "name: x}"), "plant.metrics.x.name", "two metrics are named 'x'"),
    ],
)
def test_bad_signal_metrics_are_located_errors(edit, where, message):
    with pytest.raises(simparc.ConfigError) as e:
        simparc.loads(FIRST_ORDER.replace(*edit), "lag.yaml")
    assert any(i.path.startswith(where) and message in i.message for i in e.value.issues), e.value.issues


def test_a_reference_from_a_task_signal_counts_from_the_first_row_that_has_it():
    text = FIRST_ORDER.replace(
        "name: track}",
        'name: track}\n    - {signal: x, kind: tracking, reference: "ctl.drive[0]", name: by_task}'
        "\n    - {signal: x, kind: tracking, reference: 2.0, start: 2 ms, name: from_2ms}",
    )
    r = simparc.simulate(simparc.loads(text, "lag.yaml"))
    assert np.isnan(r.timeseries["ctl.drive[0]"][0])  # no value before the first job
    assert r.control["by_task"] == pytest.approx(r.control["from_2ms"], rel=1e-12)


@pytest.mark.parametrize(
    "edit, message",
    [
        (("reference: 2.0, start: 1 ms", "reference: true, start: 1 ms"), "not a boolean"),
        (("kind: step, reference: 2.0, ", "kind: step, "), "a step needs the value it goes to"),
        (("start: 1 ms}", "start: 5 s}"), "not before the end of the run"),
        (
            ("reference: 2.0, name: track", "reference: clt.setpoint, name: track"),
            "names a signal of task 'clt', and there is none (did you mean 'ctl'?)",
        ),
    ],
)
def test_more_bad_signal_metrics(edit, message):
    with pytest.raises(simparc.ConfigError) as e:
        simparc.loads(FIRST_ORDER.replace(*edit), "lag.yaml")
    assert any(message in i.message for i in e.value.issues), e.value.issues


def test_settings_for_a_plant_whose_metrics_take_none_are_a_located_error():
    text = FIRST_ORDER.replace("  metrics:\n", "  metrics:\n    y_d: 1\n    signals:\n").replace("    - {signal", "      - {signal")
    with pytest.raises(simparc.ConfigError) as e:
        simparc.loads(text, "lag.yaml")
    (issue,) = e.value.issues
    assert issue.path == "plant.metrics.y_d" and "take no settings (y_d)" in issue.message


def test_a_record_too_coarse_for_the_metrics_is_warned():
    from simparc.config import warnings_for

    m = simparc.loads(FIRST_ORDER.replace("record: 1 ms", "record: 1 s"), "lag.yaml")
    assert any("6 timeseries row(s) over the run" in w and "finer plant.record" in w for w in warnings_for(m))
    assert not any("plant.metrics" in w for w in warnings_for(simparc.loads(FIRST_ORDER, "lag.yaml")))


def test_a_metric_named_after_a_task_signal_is_reachable_by_its_dotted_name():
    """Without a ``name`` the metric of ``ctl.drive[0]`` is the summary's
    ``control["ctl.drive[0]"]``: studies, margin and the terminal table reach it as
    ``control.ctl.drive[0].max`` (the key's own dots included); it showed as '-' and studies
    refused it, offering the very name they refused."""
    from simparc.docpath import value_at
    from simparc.report import _control_rows
    from simparc.study import metric_problems, metric_value

    text = FIRST_ORDER.replace("name: track}", 'name: track}\n    - {signal: "ctl.drive[0]", kind: tracking}')
    s = simparc.simulate(simparc.loads(text, "lag.yaml")).summary
    assert "ctl.drive[0]" in s["control"]
    assert metric_value(s, "control.ctl.drive[0].max") == pytest.approx(2.0)
    assert metric_problems(s, ["control.ctl.drive[0].max", "control.track.max"]) == {}
    rows = dict(_control_rows(s["control"]))
    assert "ctl.drive[0].max" in rows and value_at(s["control"], "ctl.drive[0].max") == pytest.approx(2.0)


def test_the_control_table_says_nothing_of_collisions_for_a_plant_without_a_clearance():
    """The summary keeps ``collided`` (false) and null clearances for every plant; the terminal
    table shows them only for a plant that has a clearance (or did collide)."""
    from simparc.report import _control_rows

    none = {"collided": False, "collision_time": None, "min_clearance": None, "growth": 0.5}
    assert [k for k, _ in _control_rows(none)] == ["growth"]
    auv = {"collided": False, "collision_time": None, "min_clearance": 3.2, "min_altitude": 3.0}
    assert {"collided", "min_clearance"} <= {k for k, _ in _control_rows(auv)}
    hit = {**none, "collided": True, "collision_time": 1.5}
    assert "collided" in {k for k, _ in _control_rows(hit)}
