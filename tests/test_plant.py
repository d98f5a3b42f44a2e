"""The plant, its coupling to the kernel, the ray model and the interaction matrices."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import simparc
from plant.auv import TorpedoAUV3DOF, allocate, thrust_to_tau
from plant.seabed import Seabed
from simparc.errors import ConfigError
from tasks.features import AltimeterFeature
from tasks.taskfunction import CusumDetector, JunctionPath, lam

from .conftest import ROOT, cli, simulate

FLAT = Seabed.from_segments(0.0, 100.0, 0.0, [("line", 5000.0, None)])

OPEN_LOOP = """
duration: DUR
seed: 4
cpus: [{name: c, scheduler: fixed_priority}]
devices:
  - {name: thrusters, kind: actuator, inputs: [axial, vert_fore, vert_aft]}
  - {name: nav, kind: sensor, sensor: nav, period: 50 ms}
tasks:
  - {name: push, cpu: c, period: 10 s, wcet: 1 us, code: "tests.plantcode:ConstantThrust", writes: [thrusters]}
  - {name: log, cpu: c, period: 50 ms, wcet: 1 us, reads: [nav], code: "tasks.examples:Counter"}
plant:
  model: plant.auv:TorpedoAUV3DOF
  initial: {altitude: 40 m, pitch: 5 deg, surge: 1 m/s}
  params: {seabed: {start: [0 m, 100 m], segments: [{line: 5000 m}]}}
  sensors: {nav: {kind: state}}
  integrator: INTEGRATOR
  record: 1 s
"""


def _open_loop(integrator: str, dur: str = "60 s"):
    return simulate(OPEN_LOOP.replace("DUR", dur).replace("INTEGRATOR", integrator))


def test_plant_against_an_independent_integration():
    # the kernel's lazy, segment-wise RK4 against one scipy integration of the same ODE
    r = _open_loop("{method: rk4, step: 10 ms}")
    model = TorpedoAUV3DOF.from_config(
        {"seabed": {"start": [0, 100], "segments": [{"line": 5000}]}}, {"altitude": 40, "pitch": math.radians(5), "surge": 1}
    )
    f = (600.0, 300.0, -100.0)
    # the thrust is written when the first job completes, at t = wcet = 1 us
    s1 = solve_ivp(lambda t, s: model.derivatives(t, list(s), [0.0, 0.0, 0.0]), (0, 1e-6), model.initial_state(), rtol=1e-12, atol=1e-12).y[
        :, -1
    ]
    sol = solve_ivp(lambda t, s: model.derivatives(t, list(s), list(f)), (1e-6, 60), s1, rtol=1e-10, atol=1e-10, dense_output=True)
    ts = r.timeseries
    t = ts["t"] / 1e9
    ref = sol.sol(t)
    for i, name in enumerate(model.STATE):
        assert np.max(np.abs(ts[name][1:] - ref[i][1:])) < 1e-5, name  # the documented RK4 tolerance


def test_rk4_and_solve_ivp_agree():
    a = _open_loop("{method: rk4, step: 10 ms}").timeseries
    b = _open_loop("{method: solve_ivp, rtol: 1e-10, atol: 1e-10}").timeseries
    for name in ("x", "z", "theta", "u", "w", "q"):
        assert np.max(np.abs(a[name] - b[name])) < 1e-5, name


def test_neutral_buoyancy_at_rest_stays_at_rest():
    model = TorpedoAUV3DOF(FLAT, initial={"altitude": 30.0})
    s = model.initial_state()
    assert model.derivatives(0.0, s, [0.0, 0.0, 0.0]) == [0.0] * 6


def test_restoring_moment_and_damping_dissipate_energy():
    model = TorpedoAUV3DOF(FLAT, initial={"altitude": 30.0, "pitch": 0.4, "heave": 0.5})
    sol = solve_ivp(lambda t, s: model.derivatives(t, list(s), [0, 0, 0]), (0, 120), model.initial_state(), max_step=0.1)
    p = model.p
    M = np.array([[p["m11"], 0, p["m13"]], [0, p["m22"], 0], [p["m13"], 0, p["m33"]]])
    nu = sol.y[3:6]
    energy = 0.5 * np.einsum("it,ij,jt->t", nu, M, nu) + p["restoring"] * (1 - np.cos(sol.y[2]))
    assert np.all(np.diff(energy) <= 1e-6)
    assert abs(sol.y[2][-1]) < 0.05 and energy[-1] < 0.05 * energy[0]


def test_thruster_allocation_inverts():
    tau = (700.0, -1200.0, 3500.0)
    assert np.allclose(thrust_to_tau(allocate(tau, 2.5, -2.5), 2.5, -2.5), tau)


@pytest.mark.parametrize("beta, theta", [(0.0, 0.0), (10.0, 0.0), (-10.0, 20.0), (50.0, -5.0)])
def test_ray_on_a_flat_bottom_matches_hand_geometry(beta, theta):
    model = TorpedoAUV3DOF(FLAT, initial={"altitude": 20.0, "pitch": math.radians(theta)})
    sensor = model.sensor({"kind": "altimeter", "mount": [2.0, 0.5], "beam": math.radians(beta), "max_range": 1000})
    s = model.initial_state()
    r, latency = sensor(0.0, s, np.random.default_rng(0))
    th = math.radians(theta)
    mount_depth = s[1] - 2.0 * math.sin(th) + 0.5 * math.cos(th)
    assert r == pytest.approx((100.0 - mount_depth) / math.cos(math.radians(beta) + th), rel=1e-12)
    assert latency == pytest.approx(2 * r / 1500.0)


def test_ray_on_an_arc_and_dropouts():
    # a concave arc: the bottom bends up; a vertical ray from the circle's centre hits it at R
    sb = Seabed.from_segments(0.0, 100.0, 0.0, [("line", 100.0, None), ("arc", 50.0, math.pi / 2)])
    # centre of the arc: 50 m above its start (x = 100, depth 50); a ray at 45 deg forward-down
    d = sb.raycast(100.0, 50.0, math.sin(math.pi / 4), math.cos(math.pi / 4), 200.0)
    assert d == pytest.approx(50.0, abs=0.02)  # chords of 1 deg: within R (1 - cos 0.5 deg)
    assert sb.raycast(100.0, 50.0, 0.0, -1.0, 200.0) is None  # looking up: nothing


def test_interaction_matrix_against_finite_differences():
    # exact null-beam model (eq. 13) = finite differences of the ray model, any beam and pitch;
    # the approximation (eq. 15) equals them for a ray normal to the bottom
    h = 1e-6
    for beta, theta in ((0.0, 0.0), (0.3, 0.1), (-0.2, 0.25)):
        model = TorpedoAUV3DOF(FLAT, initial={"altitude": 30.0, "pitch": theta})
        feat = AltimeterFeature(beta, (2.5, 0.5))
        sensor = model.sensor({"kind": "altimeter", "mount": list(feat.mount), "beam": beta, "max_range": 1000})
        s0 = model.initial_state()
        d0 = sensor(0, s0, None)[0]
        rates = []
        for u, w, q in ((1, 0, 0), (0, 1, 0), (0, 0, 1)):
            th = s0[2]
            s1 = list(s0)
            s1[0] += h * (u * math.cos(th) + w * math.sin(th))
            s1[1] += h * (-u * math.sin(th) + w * math.cos(th))
            s1[2] += h * q
            rates.append((sensor(0, s1, None)[0] - d0) / h)
        # the bottom's normal towards the vehicle, in the body frame
        normal = (math.sin(theta), -math.cos(theta))
        assert np.allclose(feat.interaction_exact(d0, normal), rates, atol=1e-4)
        if beta == 0.0 and theta == 0.0:
            assert np.allclose(feat.interaction(d0), rates, atol=1e-4)


def test_switching_function_and_cusum():
    assert lam(0, 4) == 1 and lam(4, 4) == 0 and lam(-1, 4) == 1 and lam(9, 4) == 0
    assert all(lam(a, 4) > lam(a + 0.1, 4) for a in np.arange(0.05, 3.8, 0.1))
    det = CusumDetector(drift=0.5, threshold=5.0)
    assert all(det.update(r)[0] == 0 for r in np.zeros(50))
    hits = [det.update(2.0) for _ in range(10)]
    alarm = next(i for i, (a, _) in enumerate(hits) if a)
    assert hits[alarm][0] == 1 and alarm == 3  # 4 samples of 1.5 above the drift exceed 5


def test_junction_radius_and_path():
    # eq. 41: an edge (negative break) gives a negative radius; the path turns by d_alpha
    R = JunctionPath.radius_for(10.0, math.radians(10), math.radians(-45))
    assert R < 0
    j = JunctionPath(z_a=50.0, theta_a=0.0, radius=R, d_alpha=math.radians(-45), u0=3.0)
    end = j.value(j.duration, 0.0, 0.0)
    # at the end, θ* = Δα and the error in θ is θ − θ* = +45 deg for a level vehicle
    assert end.e[1] == pytest.approx(math.radians(45))


def test_same_seed_same_timeseries_noise_seeded(tmp_path):
    f = tmp_path / "a.yaml"
    text = open("architecture/paper/fig20_varying_costfn.yaml").read().replace("duration: 280 s", "duration: 20 s")
    f.write_text(text)
    outs = []
    for name, seed in (("a", "1"), ("b", "1"), ("c", "2")):
        p = cli("run", str(f), "-o", str(tmp_path / name), "--seed", seed, "--no-plots")
        assert p.returncode == 0, p.stderr
        outs.append((tmp_path / name / "timeseries.csv").read_bytes())
    assert outs[0] == outs[1] and outs[0] != outs[2]


BAD = [
    ("unknown plant parameter", "params: {seabed", "params: {mass: 3, seabed", "plant.params.mass", "unknown parameter 'mass'"),
    ("bad seabed unit", "[{line: 5000 m}]", "[{line: 5000 kg}]", "plant.params.seabed.segments[0].line", "unit 'kg' is not a length unit"),
    (
        "bad seabed segment",
        "[{line: 5000 m}]",
        "[{line: 5000 m}, {ramp: 3 m}]",
        "plant.params.seabed.segments[1]",
        "exactly one of line, arc, break",
    ),
    ("bad sensor kind", "nav: {kind: state}", "nav: {kind: sonar}", "plant.sensors.nav.kind", "unknown sensor kind 'sonar'"),
    ("bad initial", "altitude: 40 m", "altitude: 40 s", "plant.initial.altitude", "unit 's' is not a length unit"),
    ("dangling plant sensor", "sensor: nav, period", "sensor: dvl, period", "devices.nav.sensor", "no plant sensor named 'dvl'"),
    (
        "bad actuator input",
        "inputs: [axial, vert_fore, vert_aft]",
        "inputs: [axial, rudder]",
        "devices.thrusters.inputs[1]",
        "the plant has no input 'rudder'",
    ),
    ("bad integrator", "INTEGRATOR", "{method: euler}", "plant.integrator.method", "'euler' is not allowed"),
    (
        "seabed arc turning too far",
        "[{line: 5000 m}]",
        "[{line: 5000 m}, {arc: 100 m, angle: -4.5e7 deg}]",
        "plant.params.seabed.segments[1].angle",
        "at most ±180 deg",
    ),
    ("negative seabed arc", "[{line: 5000 m}]", "[{arc: -5 m, angle: 10 deg}]", "plant.params.seabed.segments[0].arc", "must be positive"),
    ("endless seabed line", "[{line: 5000 m}]", "[{line: 1e9 m}]", "plant.params.seabed.segments[0].line", "at most 1e+06 m"),
    (
        "endless random seabed",
        "{start: [0 m, 100 m], segments: [{line: 5000 m}]}",
        "{start: [0 m, 100 m], random: {seed: 1, length: 1e12 m}}",
        "plant.params.seabed.random.length",
        "at most 1e+06 m",
    ),
]


@pytest.mark.parametrize("what, old, new, path, message", BAD, ids=[b[0] for b in BAD])
def test_bad_plant_input_is_located(tmp_path, what, old, new, path, message):
    text = OPEN_LOOP.replace("DUR", "1 s")
    text = text.replace("INTEGRATOR", "{method: rk4}") if old != "INTEGRATOR" else text
    assert old in text, what
    f = tmp_path / "p.yaml"
    f.write_text(text.replace(old, new, 1))
    p = cli("validate", str(f))
    assert p.returncode == 2 and "Traceback" not in p.stderr, p.stderr
    line = p.stderr.splitlines()[0]
    assert f"{f}:" in line and f": {path}: " in line and message in line, line


def test_reference_integrator_is_integrated_exactly():
    r = simulate(
        """
duration: 10 s
cpus: [{name: c, scheduler: fixed_priority}]
devices:
  - {name: drive, kind: actuator, inputs: [u]}
tasks:
  - {name: push, cpu: c, period: 20 s, wcet: 1 ms, code: "tests.plantcode:ConstantThrust", params: {thrust: [2.0], key: drive}, writes: [drive]}
plant:
  model: plant.reference:Integrator
  params: {gain: 0.5}
  record: 1 s
"""
    )
    ts = r.timeseries
    # x = g u (t - 1 ms) from the first job's completion on
    assert np.allclose(ts["x"][1:], 0.5 * 2.0 * (ts["t"][1:] / 1e9 - 1e-3), atol=1e-12)


def test_ideal_run_matches_a_fast_computer(tmp_path):
    import simparc
    from simparc.ideal import simulate_ideal

    m = simparc.load("architecture/paper/fig09_smooth.yaml", ["duration=60s"])
    run = simparc.simulate(m).control
    ideal = simulate_ideal(m).control
    assert not run["collided"] and not ideal["collided"]
    assert abs(run["altitude_error"]["rms"] - ideal["altitude_error"]["rms"]) < 0.02 * ideal["altitude_error"]["rms"]


def test_random_profiles_are_seeded_and_bounded():
    a = Seabed.from_config({"random": {"seed": 3, "length": 1500, "max_break": 1.2}})
    b = Seabed.from_config({"random": {"seed": 3, "length": 1500, "max_break": 1.2}})
    c = Seabed.from_config({"random": {"seed": 4, "length": 1500, "max_break": 1.2}})
    assert np.array_equal(a.points, b.points) and not np.array_equal(a.points, c.points)
    assert a.x_range[1] - a.x_range[0] > 1000
    slopes = np.degrees(np.arctan2(-np.diff(a.points[:, 1]), np.diff(a.points[:, 0])))
    assert np.all(np.abs(slopes) <= 60.0 + 1e-6)


@pytest.mark.parametrize(
    "params, path, message",
    [
        ("{inertia: -0.01}", "plant.params.inertia", "must be positive"),
        ("{inertia: 0}", "plant.params.inertia", "must be positive"),
        ("{friction: -1}", "plant.params.friction", "must not be negative"),
        ("{inertia: abc}", "plant.params.inertia", "expected a number"),
    ],
)
def test_reference_plant_parameters_are_physical(params, path, message):
    text = (
        "duration: 1 s\ncpus: [{name: c, scheduler: fixed_priority}]\n"
        "devices: [{name: m, kind: actuator, inputs: [u]}]\n"
        "tasks: [{name: t, cpu: c, period: 10 ms, wcet: 1 ms, writes: [m]}]\n"
        f"plant: {{model: 'plant.reference:DCServo', params: {params}}}\n"
    )
    with pytest.raises(ConfigError) as exc:
        simparc.loads(text, "servo.yaml")
    assert f": {path}: " in str(exc.value) and message in str(exc.value)


def test_a_number_written_as_a_string_is_a_number():
    # YAML 1.1 reads 1e-3 (no dot) as a string
    text = (
        "duration: 1 s\ncpus: [{name: c, scheduler: fixed_priority}]\n"
        "devices: [{name: m, kind: actuator, inputs: [u]}]\n"
        "tasks: [{name: t, cpu: c, period: 10 ms, wcet: 1 ms, writes: [m]}]\n"
        "plant: {model: 'plant.reference:DCServo', params: {inertia: 1e-3}}\n"
    )
    m = simparc.loads(text, "servo.yaml")
    assert m.plant.params["inertia"] == "1e-3"
    from simparc.config import build_plant

    model, _ = build_plant(m.plant)
    assert model.p["inertia"] == 0.001


def test_the_servo_angle_takes_an_angle_unit_as_its_fmu_twin_does():
    """``initial: {theta: 60 deg}`` is pi/3 rad (a plain number is radians); a unit of another
    kind is a located error. The other states stay plain numbers."""
    import math

    from simparc.config import build_plant

    text = (
        "duration: 1 s\ncpus: [{name: c, scheduler: fixed_priority}]\n"
        "devices: [{name: m, kind: actuator, inputs: [u]}]\n"
        "tasks: [{name: t, cpu: c, period: 10 ms, wcet: 1 ms, writes: [m]}]\n"
        "plant: {model: 'plant.reference:DCServo', initial: {theta: THETA, omega: 2}}\n"
    )
    model, _ = build_plant(simparc.loads(text.replace("THETA", "60 deg"), "servo.yaml").plant)
    assert model.initial_state() == [math.radians(60), 2.0]
    model, _ = build_plant(simparc.loads(text.replace("THETA", "0.5"), "servo.yaml").plant)
    assert model.initial_state() == [0.5, 2.0]
    with pytest.raises(ConfigError, match=r"servo.yaml:5: plant.initial.theta: unit 's' is not an angle unit"):
        simparc.loads(text.replace("THETA", "3 s"), "servo.yaml")


def test_a_sensor_reading_that_is_a_dict_or_a_list_is_recorded_as_columns():
    """A DCServo state sensor without ``signal`` reads the whole state as a dict: recorded as
    ``angle.theta`` and ``angle.omega`` (it was left out, without a word); the ideal loop
    records the same columns. Each holds the last reading, the state at its sampling instant."""
    import numpy as np

    text = (
        "duration: 100 ms\ncpus: [{name: c, scheduler: fixed_priority}]\n"
        "devices: [{name: m, kind: actuator, inputs: [u]}, {name: angle, kind: sensor, sensor: s, period: 10 ms}]\n"
        "tasks: [{name: t, cpu: c, period: 10 ms, wcet: 1 ms, writes: [m], reads: [angle],"
        " code: 'tests.plantcode:ConstantThrust', params: {thrust: [1.0], key: m}}]\n"
        "plant: {model: 'plant.reference:DCServo', initial: {theta: 0.5}, sensors: {s: {kind: state}}, record: 5 ms}\n"
    )
    m = simparc.loads(text, "servo.yaml")
    ts = simparc.simulate(m).timeseries
    assert {"angle.theta", "angle.omega"} <= set(ts)
    at = (ts["t"] % 10_000_000 == 0) & (ts["t"] < 100_000_000)  # sampling instants (none at the end)
    np.testing.assert_array_equal(ts["angle.theta"][at], ts["theta"][at])
    np.testing.assert_array_equal(ts["angle.omega"][at], ts["omega"][at])
    from simparc.ideal import simulate_ideal

    ideal = simulate_ideal(m)
    assert {"angle.theta", "angle.omega"} <= set(ideal.timeseries)


def test_readings_become_columns_as_task_signals_do():
    import math

    from simparc.kernel.sim import Readings, SignalError

    r, out = Readings(), {}
    r.flatten("p", [1.0, 2], out)
    r.flatten("q", None, out)
    r.flatten("r", {"a": 1.5, "b": [2.0, 3.0], "c": "text"}, out)
    r.flatten("s", "text", out)
    r.flatten("x", 4, out)
    assert math.isnan(out.pop("q"))
    assert out == {"p[0]": 1.0, "p[1]": 2.0, "r.a": 1.5, "r.b[0]": 2.0, "r.b[1]": 3.0, "x": 4.0}
    with pytest.raises(SignalError, match=r"^sensor 'big' answered a value that cannot be recorded: .*too large for a float"):
        r.flatten("big", 10**400, {})


def test_a_latency_or_delay_as_long_as_the_run_is_warned():
    """``latency=130`` is 130 s (plain numbers are SI): over a 30 s run nothing ever arrives."""
    from simparc.config import warnings_for

    path = ROOT / "architecture" / "timing" / "integrator_loop.yaml"
    (w,) = [x for x in warnings_for(simparc.load(path, ["devices.sensor.latency=130"])) if "device" in x]
    assert w == "device 'sensor': latency 130 s is not shorter than the run (30 s): no reading arrives"
    (w,) = [x for x in warnings_for(simparc.load(path, ["devices.drive.delay=30 s"])) if "device" in x]
    assert w.endswith("delay 30 s is not shorter than the run (30 s): no command takes effect")
    assert not [x for x in warnings_for(simparc.load(path, ["devices.sensor.latency=29 s"])) if "device" in x]
