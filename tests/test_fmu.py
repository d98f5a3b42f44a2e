"""FMU plants (``simparc.fmu``) against FMUs simparc did not write: the Modelica Association's
Reference FMUs, built from the sources of ``tests/fmu_src`` once per session, checked against
the reference results shipped beside each model; a closed loop around ``StateSpace`` against the
same plant in Python; the DC servo example of ``architecture/fmu``; and the located errors and
run-time faults of bad FMUs and bad plant sections.

The reference results (``<Model>_out.csv``) are the Reference FMUs' own co-simulation: forward
Euler at the model's fixed step (``FIXED_SOLVER_STEP``, declared as ``fixedInternalStepSize``).
simparc co-simulating the same FMU must reproduce them to the digits the files carry. Model
exchange is integrated by simparc's RK4 instead, so it differs from them by the Euler
discretisation error the files carry; it is checked against the accurate solution of the model's
equations, and the files are checked to be that forward Euler.
"""

from __future__ import annotations

import importlib.util
import math
import shutil
import sys
import textwrap
import zipfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
import yaml

import simparc
from simparc.errors import ConfigError

from .conftest import ROOT, cli

SRC = ROOT / "tests" / "fmu_src"


def _script(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "scripts" / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


build_fmu = _script("build_fmu")

fmpy = pytest.importorskip("fmpy", reason="FMU plants need FMPy: pip install simparc[fmu]")

#: the FMUs the tests build: (model, FMI version)
BUILDS = [
    ("VanDerPol", 2),
    ("VanDerPol", 3),
    ("Dahlquist", 2),
    ("Dahlquist", 3),
    ("BouncingBall", 2),
    ("BouncingBall", 3),
    ("StateSpace", 3),
    ("Faulty", 3),
]


@pytest.fixture(scope="session")
def fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The Reference FMUs (``VanDerPol2`` ...), the test model ``Faulty3`` and the DC servo
    example (``dcservo``), compiled once per session into pytest's temporary folder."""
    if build_fmu.compiler() is None:
        pytest.skip("no C compiler (cc, gcc or clang) to build the test FMUs")
    out = tmp_path_factory.mktemp("fmus")

    def reference(item: tuple[str, int]) -> tuple[str, Path]:
        model, v = item
        sources = [SRC / model / "model.c", SRC / "src" / f"fmi{v}Functions.c", SRC / "src" / "cosimulation.c"]
        defines = {"FMI_VERSION": v, "DISABLE_PREFIX": 1}
        path = build_fmu.build_fmu(
            sources, SRC / model / f"FMI{v}.xml", out / f"{model}{v}.fmu", [SRC / "include", SRC / model], defines, ("-O1",)
        )
        return f"{model}{v}", path

    def servo() -> tuple[str, Path]:
        headers = Path(fmpy.__file__).parent / "c-code"
        ex = ROOT / "architecture" / "fmu" / "dcservo"
        return "dcservo", build_fmu.build_fmu(
            [ex / "dcservo.c"], ex / "modelDescription.xml", out / "dcservo.fmu", [headers], flags=("-O1",)
        )

    with ThreadPoolExecutor(2) as pool:
        jobs = [pool.submit(reference, b) for b in BUILDS] + [pool.submit(servo)]
        return dict(job.result() for job in jobs)


def reference_csv(model: str) -> dict[str, np.ndarray]:
    """``<Model>_out.csv`` as columns (FMPy's reader, as the FMI tools read these files)."""
    from fmpy.util import read_csv

    data = read_csv(str(SRC / model / f"{model}_out.csv"))
    return {n: np.asarray(data[n], dtype=float) for n in data.dtype.names}


def open_loop(fmu: Path, interface: str, duration: float, record: float, extra: str = "", step: str = "1 ms"):
    text = f"""
    duration: {duration} s
    cpus: [{{name: c, scheduler: fixed_priority}}]
    plant:
      fmu: {fmu}
      interface: {interface}
      record: {record} s
      integrator: {{step: {step}}}
    {extra}
    """
    return simparc.simulate(simparc.loads(textwrap.dedent(text), "open_loop.yaml"))


def config_error(text: str, name: str = "arch.yaml", overrides: tuple[str, ...] = ()) -> str:
    with pytest.raises(ConfigError) as exc:
        simparc.loads(textwrap.dedent(text), name, overrides)
    return str(exc.value)


# --------------------------------------------------------------------------- reference results


@pytest.mark.parametrize("model", ["VanDerPol", "Dahlquist", "BouncingBall"])
@pytest.mark.parametrize("version", [2, 3])
def test_cosimulation_reproduces_the_reference_results(fmus, model, version):
    ref = reference_csv(model)
    t = ref["time"]
    r = open_loop(fmus[f"{model}{version}"], "co-simulation", round(t[-1], 9), round(t[1] - t[0], 9))
    ts = r.timeseries
    assert len(ts["t"]) == len(t)
    np.testing.assert_allclose(ts["t"] / 1e9, t, rtol=0, atol=1e-12)
    for name in ref:
        if name != "time":
            # the files print 17 significant digits of the FMU's own fixed-step solution
            err = np.max(np.abs(ts[name] - ref[name]))
            assert err <= 1e-9 * max(1.0, np.max(np.abs(ref[name]))), (name, err)


def _vdp(mu: float):
    return lambda t, x: [x[1], mu * ((1.0 - x[0] * x[0]) * x[1]) - x[0]]


@pytest.mark.parametrize("version", [2, 3])
def test_model_exchange_integrates_vanderpol_accurately(fmus, version):
    from scipy.integrate import solve_ivp

    ref = reference_csv("VanDerPol")
    t, h = ref["time"], ref["time"][1] - ref["time"][0]
    f = _vdp(1.0)
    # the file is the FMU's forward Euler at its fixed step of 10 ms ...
    x = np.array([ref["x0"][0], ref["x1"][0]])
    for k in range(1, len(t)):
        x = x + h * np.array(f(0.0, x))
        assert abs(x[0] - ref["x0"][k]) <= 1e-9 and abs(x[1] - ref["x1"][k]) <= 1e-9
    # ... so an accurate integration differs from it by Euler's error, not by simparc's
    exact = solve_ivp(f, (0.0, t[-1]), [2.0, 0.0], method="DOP853", rtol=1e-12, atol=1e-12, t_eval=t)
    r = open_loop(fmus[f"VanDerPol{version}"], "model-exchange", 20, 0.01)
    for i, name in enumerate(("x0", "x1")):
        err = np.max(np.abs(r.timeseries[name] - exact.y[i]))
        assert err <= 1e-7, (name, err)  # RK4 with 1 ms steps
        euler = np.max(np.abs(ref[name] - exact.y[i]))
        assert np.max(np.abs(r.timeseries[name] - ref[name])) <= euler + 1e-7


@pytest.mark.parametrize("version", [2, 3])
def test_model_exchange_integrates_dahlquist_accurately(fmus, version):
    ref = reference_csv("Dahlquist")
    t = ref["time"]
    # the file is forward Euler with k = 1 at 100 ms: x_n = 0.9^n
    np.testing.assert_allclose(ref["x"], 0.9 ** np.arange(len(t)), rtol=1e-12)
    r = open_loop(fmus[f"Dahlquist{version}"], "model-exchange", 10, 0.1)
    np.testing.assert_allclose(r.timeseries["x"], np.exp(-t), rtol=0, atol=1e-9)
    assert np.max(np.abs(r.timeseries["x"] - ref["x"])) <= np.max(np.abs(np.exp(-t) - ref["x"])) + 1e-9


@pytest.mark.parametrize("version", [2, 3])
def test_an_fmu_with_events_is_refused_for_model_exchange(fmus, version):
    # BouncingBall bounces on a state event: simparc's integrators do not locate events, so
    # model exchange is refused; its co-simulation (own event handling) is checked above
    fmu = fmus[f"BouncingBall{version}"]
    msg = config_error(
        f"""
        duration: 1 s
        cpus: [{{name: c, scheduler: fixed_priority}}]
        plant:
          fmu: {fmu}
          interface: model-exchange
        """
    )
    assert "arch.yaml:6: plant.interface:" in msg and "event indicators" in msg and "co-simulation" in msg


# --------------------------------------------------------------------------- closed loops

A = [1.0, 0.5, 0.0, 0.0, -1.0, 1.0, 0.0, 0.0, 0.5]  # unstable open loop (eigenvalues 1, -1, 0.5)
EYE = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
ZERO = [0.0] * 9
LOOP = """
duration: 3 s
cpus: [{name: cpu, scheduler: fixed_priority}]
devices:
  - {name: ys, kind: sensor, sensor: y, period: 10 ms, latency: 1 ms}
  - {name: drive, kind: actuator, inputs: ["u[1]", "u[2]", "u[3]"], delay: 2 ms}
tasks:
  - {name: ctl, cpu: cpu, period: 10 ms, offset: 1 ms, wcet: 3 ms, reads: [ys], writes: [drive],
     execution_time: {distribution: uniform, min: 1 ms, max: 3 ms},
     code: "tests.fmu_code:VectorFeedback", params: {gain: 3.0, reference: [1.0, 0.0, -1.0], signal: ys, output: drive}}
"""


def _jobs_csv(result, path: Path) -> bytes:
    from simparc.output.files import write_jobs_csv

    write_jobs_csv(result, path)
    return path.read_bytes()


def test_statespace_loop_matches_the_same_plant_in_python(fmus, tmp_path):
    fmu = (
        LOOP
        + f"""
plant:
  fmu: {fmus["StateSpace3"]}
  interface: model-exchange
  parameters: {{A: {A}, B: {EYE}, C: {EYE}, D: {ZERO}}}
  sensors: {{y: {{kind: variable, variable: y}}}}
  integrator: {{step: 1 ms}}
  record: 10 ms
"""
    )
    python = (
        LOOP
        + f"""
plant:
  model: tests.fmu_code:StateSpace3
  params: {{A: {A}, B: {EYE}, C: {EYE}}}
  sensors: {{y: {{kind: state}}}}
  integrator: {{step: 1 ms}}
  record: 10 ms
"""
    )
    rf = simparc.simulate(simparc.loads(fmu, "fmu.yaml"))
    rp = simparc.simulate(simparc.loads(python, "python.yaml"))
    assert _jobs_csv(rf, tmp_path / "f.csv") == _jobs_csv(rp, tmp_path / "p.csv")
    for name in ("x[1]", "x[2]", "x[3]"):
        assert np.max(np.abs(rf.timeseries[name] - rp.timeseries[name])) <= 1e-6, name
    # the loop did something: the states reach the steady state of u = 3 (r - x)
    x_inf = np.linalg.solve(np.reshape(A, (3, 3)) - 3 * np.eye(3), -3 * np.array([1.0, 0.0, -1.0]))
    np.testing.assert_allclose([rf.timeseries[n][-1] for n in ("x[1]", "x[2]", "x[3]")], x_inf, atol=1e-2)
    assert {"y[1]", "u[1]", "u[3]"} <= set(rf.timeseries)


def _servo_text(example: Path, plant: dict) -> str:
    data = yaml.safe_load(example.read_text())
    data["plant"] = plant
    return yaml.safe_dump(data)


EXAMPLE = ROOT / "architecture" / "fmu" / "dcservo_loop.yaml"


@pytest.mark.parametrize("interface", ["co-simulation", "model-exchange"])
def test_dcservo_fmu_loop_matches_the_python_dcservo(fmus, tmp_path, interface):
    """The example loop with the FMU built from dcservo.c against plant.reference:DCServo.

    Co-simulation steps with the exact solution for a held input; the Python plant is RK4 with
    1 ms sub-steps. Within a segment both solve the same linear ODE with the same held input,
    so the difference is RK4's truncation: per step |e^(-a h) - (its 4th-order Taylor
    polynomial)| <= (a h)^5 / 120 relative to the transient, with a = b/J = 10 1/s, h = 1 ms;
    summed over the 2000 steps of the 2 s run with |omega| < 10 rad/s this bounds the speed
    error by 2000 * (a h)^5 / 120 * 10 = 1.7e-7 rad/s, the angle's by 2 s times that. The loop
    is stable, so the errors do not grow. Model exchange integrates the same derivatives as the
    Python plant with the same RK4: the states agree to rounding.
    """
    base = yaml.safe_load(EXAMPLE.read_text())["plant"]
    fmu = {**base, "fmu": str(fmus["dcservo"]), "interface": interface}
    py = {
        "model": "plant.reference:DCServo",
        "params": base["parameters"],
        "initial": {"theta": math.radians(60)},
        "sensors": {"angle": {"kind": "state", "signal": "theta"}},
        "integrator": base["integrator"],
        "record": base["record"],
    }
    rf = simparc.simulate(simparc.loads(_servo_text(EXAMPLE, fmu), "fmu.yaml"))
    rp = simparc.simulate(simparc.loads(_servo_text(EXAMPLE, py), "python.yaml"))
    assert _jobs_csv(rf, tmp_path / "f.csv") == _jobs_csv(rp, tmp_path / "p.csv")
    a, h, steps = 0.1 / 0.01, 1e-3, 2000
    bound_omega = steps * (a * h) ** 5 / 120 * 10.0
    d_theta = np.max(np.abs(rf.timeseries["theta"] - rp.timeseries["theta"]))
    d_omega = np.max(np.abs(rf.timeseries["omega"] - rp.timeseries["omega"]))
    if interface == "model-exchange":
        assert d_theta <= 1e-12 and d_omega <= 1e-12
    else:
        assert d_omega <= bound_omega and d_theta <= 2.0 * bound_omega
    # the loop regulates the angle from 60 deg to 0 with the overshoot of zeta ~ 0.5
    assert abs(rf.timeseries["theta"][0] - math.radians(60)) <= 1e-12
    assert abs(rf.timeseries["theta"][-1]) < 1e-3
    assert 0.1 < -np.min(rf.timeseries["theta"]) / math.radians(60) < 0.3


def test_the_example_runs_from_the_cli(fmus, tmp_path):
    out = tmp_path / "out"
    proc = cli("run", str(EXAMPLE), "-o", str(out), "--no-plots", "--set", f"plant.fmu={fmus['dcservo']}")
    assert proc.returncode == 0, proc.stderr
    header = (out / "timeseries.csv").read_text().splitlines()[0].split(",")
    assert header[:4] == ["t", "theta", "omega", "u"]


def test_build_script_builds_the_example(tmp_path):
    if build_fmu.compiler() is None:
        pytest.skip("no C compiler")
    assert build_fmu.main(["-o", str(tmp_path / "servo.fmu")]) == 0
    md = fmpy.read_model_description(str(tmp_path / "servo.fmu"))
    assert md.modelName == "dcservo" and {v.name for v in md.modelVariables} >= {"theta", "omega", "u", "inertia"}


# --------------------------------------------------------------------------- configuration


def _plant(fmu: Path, body: str, devices: str = "") -> str:
    return f"duration: 1 s\ncpus: [{{name: c, scheduler: fixed_priority}}]\n{devices}plant:\n  fmu: {fmu}\n" + textwrap.indent(
        textwrap.dedent(body), "  "
    )


def test_parameters_and_start_values_from_yaml_and_set(fmus):
    # Dahlquist's co-simulation is x_n = (1 - k h)^n x_0 with h = 0.1
    text = _plant(fmus["Dahlquist3"], "parameters: {k: 1}\ninitial: {x: 2}\nrecord: 100 ms\n")
    r = simparc.simulate(simparc.loads(text, "d.yaml", ("plant.parameters.k=2",)))
    np.testing.assert_allclose(r.timeseries["x"][:11], 2 * 0.8 ** np.arange(11), rtol=1e-12)


def test_sensors_and_actuators_on_what_the_fmu_cannot_give_say_why(fmus):
    """A sensor on the independent variable (FMI 3.0's ``time``) and an actuator on a plant
    with no inputs (Dahlquist): each a located error that says what there is."""
    sensor = "sensors:\n  clock: {kind: variable, variable: time}\nrecord: 100 ms\n"
    msg = config_error(_plant(fmus["Dahlquist3"], sensor, "devices: [{name: clock, kind: sensor, sensor: clock, period: 10 ms}]\n"))
    assert "'time' is the FMU's independent variable (its time)" in msg and msg.startswith("arch.yaml:"), msg
    msg = config_error(_plant(fmus["Dahlquist3"], "record: 100 ms\n", "devices: [{name: m, kind: actuator, inputs: [u]}]\n"))
    assert "the plant has no input 'u'; it has no inputs" in msg, msg


def test_units_are_converted_and_checked_against_the_model_description(fmus):
    # BouncingBall declares h in m (UnitDefinitions): 50 cm is 0.5 m
    r = simparc.simulate(simparc.loads(_plant(fmus["BouncingBall3"], "initial: {h: 50 cm}\nrecord: 10 ms\n"), "b.yaml"))
    assert r.timeseries["h"][0] == 0.5
    msg = config_error(_plant(fmus["BouncingBall3"], "initial: {h: 3 s}\n"))
    assert "plant.initial.h:" in msg and "'s' is not a unit of 'h', which the FMU declares in 'm'" in msg
    msg = config_error(_plant(fmus["Dahlquist3"], "parameters: {k: 2 m}\n"))
    assert "plant.parameters.k:" in msg and "declares no unit for 'k'" in msg
    # the servo's display unit deg, and an SI unit of another prefix for the same dimension
    servo = fmus["dcservo"]
    r = simparc.simulate(simparc.loads(_plant(servo, "initial: {theta: 90 deg, omega: '0 rad/s'}\nrecord: 10 ms\n"), "s.yaml"))
    assert abs(r.timeseries["theta"][0] - math.pi / 2) <= 1e-15
    msg = config_error(_plant(servo, "parameters: {inertia: 2 s}\n"))
    assert "plant.parameters.inertia:" in msg and "'kg.m2'" in msg


def test_a_sensor_reads_a_variable_in_a_unit(fmus):
    body = "initial: {theta: 0.5}\nsensors: {deg: {kind: variable, variable: theta, unit: deg}}\nrecord: 10 ms\n"
    devices = "devices: [{name: s, kind: sensor, sensor: deg, period: 10 ms}]\n"
    r = simparc.simulate(simparc.loads(_plant(fmus["dcservo"], body, devices), "s.yaml"))
    assert abs(r.timeseries["s"][0] - math.degrees(0.5)) <= 1e-12
    msg = config_error(_plant(fmus["dcservo"], "sensors: {a: {kind: variable, variable: theta, unit: m}}\n"))
    assert "plant.sensors.a.unit:" in msg


@pytest.mark.parametrize(
    ("body", "key", "message"),
    [
        ("parameters: {kk: 1}\n", "plant.parameters.kk", "the FMU has no variable 'kk' (did you mean 'k'?)"),
        ("parameters: {x: 1}\n", "plant.parameters.x", "'x' is not a parameter of the FMU (causality output"),
        ("initial: {k: 1}\n", "plant.initial.k", "'k' is a parameter of the FMU: set it under parameters"),
        ("initial: {der(x): 1}\n", "plant.initial.der(x)", "no start value one may set"),
        ("outputs: {kk: k}\n", "plant.outputs.kk", "'k' cannot be an output (causality parameter"),
        ("inputs: {u: x}\n", "plant.inputs.u", "'x' is not an input of the FMU (causality output"),
        ("interface: scheduled\n", "plant.interface", "'scheduled' is not allowed; expected 'co-simulation' or 'model-exchange'"),
    ],
)
def test_variables_are_checked_against_the_model_description(fmus, body, key, message):
    msg = config_error(_plant(fmus["Dahlquist3"], body))
    assert f": {key}: " in msg and message in msg, msg


def test_devices_bind_to_the_fmu_inputs_and_sensors(fmus):
    devices = "devices: [{name: m, kind: actuator, inputs: [v]}, {name: s, kind: sensor, sensor: nope, period: 10 ms}]\n"
    msg = config_error(_plant(fmus["Faulty3"], "sensors: {x: {kind: variable, variable: x}}\n", devices))
    assert "devices.m.inputs[0]: the plant has no input 'v'; its inputs are u" in msg
    assert "no plant sensor named 'nope'" in msg
    msg = config_error(_plant(fmus["Faulty3"], "sensors: {x: {kind: variable, variable: xx}}\n"))
    assert "plant.sensors.x.variable: the FMU has no variable 'xx'" in msg


def test_the_plant_kind_keys(fmus):
    base = "duration: 1 s\ncpus: [{name: c, scheduler: fixed_priority}]\nplant:\n"
    msg = config_error(base + "  model: plant.reference:Integrator\n  inputs: [u]\n")
    assert "plant.inputs: 'inputs' is a key of an FMU plant" in msg
    msg = config_error(base + f"  model: plant.reference:Integrator\n  fmu: {fmus['Dahlquist3']}\n")
    assert "plant.model: give either a model class (model) or an FMU (fmu), not both" in msg
    msg = config_error(base + f"  fmu: {fmus['Dahlquist3']}\n  params: {{k: 1}}\n")
    assert "plant.params: an FMU plant takes 'parameters'" in msg


def test_the_fmu_path_is_relative_to_the_architecture_file(fmus, tmp_path):
    (tmp_path / "models").mkdir()
    shutil.copy(fmus["Dahlquist2"], tmp_path / "models" / "d.fmu")
    arch = tmp_path / "arch.yaml"
    arch.write_text(_plant(Path("models/d.fmu"), "record: 100 ms\n"))
    m = simparc.load(arch)
    assert Path(m.plant.fmu) == tmp_path / "models" / "d.fmu"
    assert simparc.simulate(m).timeseries["x"][1] == 0.9


def test_array_parameters_and_structural_parameters(fmus):
    from simparc.config import build_plant

    body = "interface: model-exchange\nparameters: {A: [[0, 1, 0], [-1, 0, 0], [0, 0, 2]], D: " + str(ZERO) + "}\n"
    model, _ = build_plant(simparc.loads(_plant(fmus["StateSpace3"], body), "s.yaml").plant)
    try:
        assert model.STATE == ("x[1]", "x[2]", "x[3]") and model.INPUTS == ("u[1]", "u[2]", "u[3]")
        assert model.derivatives(0.0, [1.0, 2.0, 3.0], [0.5, 0.0, 0.0]) == [2.5, -1.0, 6.0]  # A x + B u, B = I
    finally:
        model.close()
    msg = config_error(_plant(fmus["StateSpace3"], "parameters: {A: [1, 2]}\n"))
    assert "plant.parameters.A: 'A' has 9 elements: expected a list of 9 values, got 2 values" in msg
    # structural parameters are set in configuration mode; this StateSpace (Reference FMUs
    # 1258711) refuses every one (its setUInt64 counts the value before checking nValues): the
    # FMU's own message reaches the user
    msg = config_error(_plant(fmus["StateSpace3"], "parameters: {n: 2}\n"))
    assert 'plant.fmu: StateSpace3.fmu: fmi3SetUInt64 returned Error ("Expected nValues >= 2 but was 1.")' in msg


# --------------------------------------------------------------------------- bad FMUs


def _zip_copy(src: Path, dst: Path, rename=lambda name: name, edit=lambda name, data: data) -> Path:
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            zout.writestr(rename(item.filename), edit(item.filename, zin.read(item.filename)))
    return dst


def test_a_missing_or_corrupt_fmu_is_a_located_error(fmus, tmp_path):
    msg = config_error(_plant(tmp_path / "none.fmu", "record: 1 s\n"))
    assert "arch.yaml:4: plant.fmu: no such file" in msg
    bad = tmp_path / "bad.fmu"
    bad.write_bytes(b"not a zip")
    assert "plant.fmu: bad.fmu is not an FMU (not a zip archive" in config_error(_plant(bad, "record: 1 s\n"))
    empty = tmp_path / "empty.fmu"
    with zipfile.ZipFile(empty, "w") as z:
        z.writestr("hello.txt", "hi")
    assert "empty.fmu is not an FMU (it has no modelDescription.xml)" in config_error(_plant(empty, "record: 1 s\n"))
    broken = _zip_copy(fmus["Dahlquist3"], tmp_path / "broken.fmu", edit=lambda n, d: d[:200] if n == "modelDescription.xml" else d)
    assert "broken.fmu: invalid modelDescription.xml" in config_error(_plant(broken, "record: 1 s\n"))


@pytest.mark.parametrize("keep", [1000, 0.7])
def test_a_truncated_binary_is_a_located_error_not_a_crash(fmus, tmp_path, keep):
    """Loading a cut shared library kills the process (SIGBUS) before any error handling: its
    ELF headers are checked against its size first. Run in a child process, so that a crash
    would show as a signal."""
    here = build_fmu.platform_folder("3.0")

    def cut(name: str, data: bytes) -> bytes:
        return data[: keep if isinstance(keep, int) else int(len(data) * keep)] if name.startswith(f"binaries/{here}/") else data

    short = _zip_copy(fmus["Dahlquist3"], tmp_path / "short.fmu", edit=cut)
    arch = tmp_path / "arch.yaml"
    arch.write_text(textwrap.dedent(_plant(short, "record: 1 s\n")))
    proc = cli("validate", str(arch))
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert "plant.fmu: short.fmu: loading the binary" in proc.stderr and "is truncated (" in proc.stderr


def test_extraction_folders_left_by_a_killed_process_are_removed(fmus):
    """A process killed while it had an FMU open leaves its extraction folder (no atexit): the
    next extraction removes those of processes that are gone, and only those."""
    import os
    import subprocess
    import tempfile

    from simparc.fmu.instance import extracted

    gone = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True, check=True)
    stale = Path(tempfile.mkdtemp(prefix=f"simparc-fmu-{gone.stdout.strip()}-"))
    (stale / "binaries").mkdir()
    alive = Path(tempfile.mkdtemp(prefix=f"simparc-fmu-{os.getppid()}-"))
    from simparc.fmu import instance

    saved = dict(instance._EXTRACTED)
    try:
        instance._EXTRACTED.clear()  # this process's first extraction: it looks for stale ones
        folder = Path(extracted(fmus["Dahlquist3"]))
        assert folder.name.startswith(f"simparc-fmu-{os.getpid()}-") and folder.is_dir()
        assert not stale.exists() and alive.exists()
    finally:
        instance._EXTRACTED.update(saved)  # removed at exit, with the new one
        shutil.rmtree(alive, ignore_errors=True)
        shutil.rmtree(stale, ignore_errors=True)


def test_a_missing_platform_binary_lists_the_platforms_the_fmu_has(fmus, tmp_path):
    here = build_fmu.platform_folder("3.0")
    other = _zip_copy(fmus["Dahlquist3"], tmp_path / "win.fmu", rename=lambda n: n.replace(f"binaries/{here}/", "binaries/x86_64-windows/"))
    msg = config_error(_plant(other, "record: 1 s\n"))
    assert "plant.fmu: win.fmu has no binary for this platform" in msg and "binaries for: x86_64-windows" in msg


def test_an_fmu_that_fails_to_instantiate_or_initialize_is_a_located_error(fmus, tmp_path):
    wrong = _zip_copy(
        fmus["Dahlquist3"],
        tmp_path / "token.fmu",
        edit=lambda n, d: (
            d.replace(b"{221063D2-EF4A-45FE-B954-B5BFEEA9A59B}", b"{00000000-0000-0000-0000-000000000000}")
            if n == "modelDescription.xml"
            else d
        ),
    )
    msg = config_error(_plant(wrong, "record: 1 s\n"))
    assert "plant.fmu: token.fmu: fmi3InstantiateCoSimulation returned NULL" in msg
    msg = config_error(_plant(fmus["Faulty3"], "parameters: {fail_init: 1}\n"))
    assert 'plant.fmu: Faulty3.fmu: fmi3ExitInitializationMode returned Error ("fail_init is set' in msg
    msg = config_error(_plant(fmus["dcservo"], "parameters: {inertia: 0}\n"))
    assert 'fmi2ExitInitializationMode returned Error ("inertia must be a positive number")' in msg


@pytest.mark.parametrize(
    ("interface", "parameters", "message"),
    [
        (
            "co-simulation",
            "{fail_at: 0.5}",
            'FMU Faulty3.fmu at t = 0.51 s: fmi3DoStep from t = 0.5 s returned Error ("the derivatives fail on purpose',
        ),
        ("model-exchange", "{fail_at: 0.5}", "FMU Faulty3.fmu at t = 0.5 s: fmi3GetContinuousStateDerivatives returned Error"),
        ("co-simulation", "{nan_at: 0.3}", "FMU Faulty3.fmu at t = 0.31 s: fmi3DoStep returned OK but x = nan"),
        ("model-exchange", "{nan_at: 0.3}", "FMU Faulty3.fmu at t = 0.3 s: fmi3GetContinuousStateDerivatives returned OK but der(x) = nan"),
    ],
)
def test_a_failing_fmu_stops_the_run_marked_incomplete(fmus, interface, parameters, message):
    text = _plant(fmus["Faulty3"], f"interface: {interface}\nparameters: {parameters}\nrecord: 10 ms\n")
    r = simparc.simulate(simparc.loads(text, "f.yaml"))
    inc = r.extra["incomplete"]
    assert inc["kind"] == "fmu" and message in inc["reason"], inc
    assert "\n" not in inc["reason"]
    assert r.timeseries["t"][-1] / 1e9 <= inc["at"]  # what was simulated before is kept


def test_a_failing_fmu_exits_3_with_one_line(fmus, tmp_path):
    arch = tmp_path / "f.yaml"
    arch.write_text(_plant(fmus["Faulty3"], "parameters: {fail_at: 0.5}\nrecord: 10 ms\n"))
    out = tmp_path / "out"
    proc = cli("run", str(arch), "-o", str(out), "--no-plots")
    assert proc.returncode == 3
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: FMU Faulty3.fmu at t = 0.51 s: fmi3DoStep"), proc.stderr
    summary = (out / "summary.json").read_text()
    assert '"kind": "fmu"' in summary and "fail on purpose" in summary
    # validation errors exit 2
    arch.write_text(_plant(fmus["Faulty3"], "parameters: {fail_init: 1}\n"))
    proc = cli("run", str(arch), "-o", str(tmp_path / "out2"), "--no-plots")
    assert proc.returncode == 2 and "plant.fmu:" in proc.stderr and not (tmp_path / "out2").exists()


def test_without_fmpy_one_line_says_how_to_install_it(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "fmpy", None)  # import fmpy raises ImportError
    fmu = tmp_path / "any.fmu"
    fmu.write_bytes(b"")
    msg = config_error(_plant(fmu, "record: 1 s\n"))
    assert msg == "arch.yaml:4: plant.fmu: FMU plants need FMPy, which is not installed: pip install simparc[fmu]"


def test_interface_default_and_renamed_inputs_and_outputs(fmus):
    from simparc.config import build_plant
    from simparc.fmu import CoSimulationPlant, ModelExchangePlant

    body = 'inputs: {first: "u[1]", third: "u[3]"}\noutputs: {out1: "y[1]"}\nrecord: 10 ms\n'
    devices = "devices: [{name: m, kind: actuator, inputs: [first, third]}]\n"
    m = simparc.loads(_plant(fmus["StateSpace3"], body, devices), "s.yaml")
    model, _ = build_plant(m.plant)
    try:
        assert isinstance(model, CoSimulationPlant)  # the FMU has both: co-simulation by default
        assert model.INPUTS == ("first", "third")
    finally:
        model.close()
    r = simparc.simulate(m)
    assert {"x[1]", "out1", "first", "third"} <= set(r.timeseries) and "y[2]" not in r.timeseries
    me = simparc.loads(_plant(fmus["StateSpace3"], body + "interface: model-exchange\n", devices), "s.yaml")
    model, _ = build_plant(me.plant)
    assert isinstance(model, ModelExchangePlant)
    model.close()


def test_cosimulation_through_an_actuator_lag_is_second_order_in_the_step(fmus):
    """The lagged input over a communication step is held at the step's midpoint: the error
    against the Python DCServo (the lag solved exactly, RK4 at 10 us) falls 100-fold for a
    step 10 times shorter. Holding the step's first value was first order (4e-3 rad at 1 ms)."""
    base = yaml.safe_load(EXAMPLE.read_text())["plant"]
    lag = ("devices.motor.lag=50 ms",)
    py = {
        "model": "plant.reference:DCServo",
        "params": base["parameters"],
        "initial": {"theta": math.radians(60)},
        "sensors": {"angle": {"kind": "state", "signal": "theta"}},
        "integrator": {"step": "10 us"},
        "record": base["record"],
    }
    ref = simparc.simulate(simparc.loads(_servo_text(EXAMPLE, py), "python.yaml", lag)).timeseries["theta"]
    err = {}
    for step in ("1 ms", "100 us"):
        fmu = {**base, "fmu": str(fmus["dcservo"]), "interface": "co-simulation", "integrator": {"step": step}}
        theta = simparc.simulate(simparc.loads(_servo_text(EXAMPLE, fmu), "fmu.yaml", lag)).timeseries["theta"]
        err[step] = float(np.max(np.abs(theta - ref)))
    assert err["1 ms"] < 5e-5 and err["1 ms"] / err["100 us"] > 50, err


def test_one_fmu_input_driven_by_two_plant_inputs_is_a_located_error(fmus):
    """Else the second, never commanded, overwrote the first at every step: the FMU got 0
    while the recorded input said 1."""
    body = 'inputs: {first: "u[1]", again: "u[1]"}\nrecord: 10 ms\n'
    msg = config_error(_plant(fmus["StateSpace3"], body, "devices: [{name: m, kind: actuator, inputs: [first]}]\n"))
    assert msg.endswith("plant.inputs.again: 'u[1]' is driven by the input 'first' already: one FMU input takes one plant input")
    assert msg.startswith("arch.yaml:")


def test_a_rebuilt_fmu_changes_the_code_digest(fmus, tmp_path):
    from simparc.digest import Digester

    fmu = tmp_path / "model.fmu"
    shutil.copy(fmus["Dahlquist3"], fmu)
    m = simparc.loads(_plant(fmu, "record: 100 ms\n"), "d.yaml")
    before = Digester().code(m)
    assert Digester().code(m) == before
    shutil.copy(fmus["VanDerPol3"], fmu)
    assert Digester().code(m) != before
