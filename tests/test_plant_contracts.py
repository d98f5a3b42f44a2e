"""The plant Protocols: the shipped models and hosts conform, incomplete ones do not, and a host
written against ``PlantHost`` alone is enough for the kernel."""

from __future__ import annotations

from typing import Any

import numpy as np
import simpy

from plant.auv import TorpedoAUV3DOF
from plant.reference import DCServo, FirstOrderLag, Integrator
from plant.seabed import Seabed
from simparc.config import plant_quantity
from simparc.cosim.plant import RemotePlant
from simparc.kernel.plantrt import PlantRT, build_plant_rt
from simparc.kernel.sim import Simulator
from simparc.plant_contracts import (
    PlantClearance,
    PlantControlMetrics,
    PlantFigures,
    PlantHost,
    PlantMetricSettings,
    PlantModel,
    PlantOutputs,
    PlantSensors,
)

from .conftest import model

INTEGRATOR = """
duration: 3 s
seed: 5
cpus: [{name: c, scheduler: fixed_priority}]
devices:
  - {name: drive, kind: actuator, inputs: [u], lag: 200 ms}
  - {name: probe, kind: sensor, sensor: x, period: 100 ms}
tasks:
  - {name: push, cpu: c, period: 1 s, wcet: 1 ms, code: "tests.plantcode:ConstantThrust", params: {thrust: [2.0], key: drive}, writes: [drive]}
  - {name: log, cpu: c, period: 100 ms, wcet: 1 us, reads: [probe], code: "tasks.examples:Counter"}
plant:
  model: plant.reference:Integrator
  params: {gain: 0.5}
  sensors:
    x: {kind: state, noise: 0.01}
  record: 250 ms
"""

FLAT = Seabed.from_segments(0.0, 100.0, 0.0, [("line", 5000.0, None)])


def test_shipped_plant_models_are_plant_models():
    auv = TorpedoAUV3DOF.from_config({"seabed": {"segments": [{"line": 1000}]}, "current": [0.1, 0.0]}, {}, plant_quantity)
    assert isinstance(auv, PlantModel)
    # the AUV has every optional member
    for proto in (PlantSensors, PlantClearance, PlantOutputs, PlantMetricSettings, PlantControlMetrics, PlantFigures):
        assert isinstance(auv, proto), proto.__name__
    for cls in (Integrator, FirstOrderLag, DCServo):
        m = cls.from_config({}, {}, plant_quantity)
        assert isinstance(m, PlantModel) and isinstance(m, PlantSensors) and isinstance(m, PlantControlMetrics)
        # no obstacle, no settings for the metrics, no figures of their own
        assert not isinstance(m, PlantClearance) and not isinstance(m, PlantMetricSettings) and not isinstance(m, PlantFigures)


def test_incomplete_classes_are_not_plants():
    class NoDerivatives:
        STATE = ("x",)
        INPUTS = ("u",)

        @classmethod
        def from_config(cls, params: Any, initial: Any, quantity: Any) -> NoDerivatives:
            return cls()

        def initial_state(self) -> list[float]:
            return [0.0]

    class NoInputs:
        STATE = ("x",)

        @classmethod
        def from_config(cls, params: Any, initial: Any, quantity: Any) -> NoInputs:
            return cls()

        def initial_state(self) -> list[float]:
            return [0.0]

        def derivatives(self, t: float, s: list[float], u: list[float]) -> list[float]:
            return [0.0]

    assert not isinstance(NoDerivatives(), PlantModel)
    assert not isinstance(NoInputs(), PlantModel)

    class NoAdvance:
        rows: list = []
        probes: list = []
        listeners: list = []
        model = None
        collided_at = None
        min_clearance = float("inf")
        integration_steps = 0

        def sample(self, device: str, t_ns: int) -> tuple[Any, int]:
            return None, 0

        def apply(self, device: str, t_ns: int, value: Any) -> None:
            pass

        def start_recording(self) -> None:
            pass

    assert not isinstance(NoAdvance(), PlantHost)
    assert not isinstance(FLAT, PlantHost) and not isinstance(FLAT, PlantModel)


class _SilentLink:
    """A link that answers every request with an empty reply (enough to build the host)."""

    def request(self, req: dict[str, Any], waiting: str = "") -> dict[str, Any]:
        return {}


def test_plant_hosts_are_plant_hosts():
    m = model(INTEGRATOR)
    env = simpy.Environment()
    host = build_plant_rt(env, m, 5, m.duration)
    assert isinstance(host, PlantRT) and isinstance(host, PlantHost)
    assert isinstance(host.model, PlantModel)
    remote = RemotePlant(env, m, 5, m.duration, _SilentLink(), "run")  # type: ignore[arg-type]
    assert isinstance(remote, PlantHost)
    assert isinstance(remote.model, PlantModel)


class ContractOnlyHost:
    """A plant host that offers the kernel exactly the ``PlantHost`` members and nothing else
    (``__slots__``: no other attribute can be read or set), forwarding to a ``PlantRT``, and
    counting the calls."""

    __slots__ = ("_inner", "calls", "collided_at", "integration_steps", "listeners", "min_clearance", "model", "probes", "rows")

    def __init__(self, inner: PlantRT):
        self._inner = inner
        self.calls: dict[str, int] = {"sample": 0, "apply": 0, "start_recording": 0, "advance": 0}
        self.model = inner.model
        self.rows = inner.rows
        self.probes = inner.probes
        self.listeners = inner.listeners
        self.collided_at = None
        self.min_clearance = float("inf")
        self.integration_steps = 0

    def _sync(self) -> None:
        self.collided_at = self._inner.collided_at
        self.min_clearance = self._inner.min_clearance
        self.integration_steps = self._inner.integration_steps

    def sample(self, device: str, t_ns: int) -> tuple[Any, int]:
        self.calls["sample"] += 1
        out = self._inner.sample(device, t_ns)
        self._sync()
        return out

    def apply(self, device: str, t_ns: int, value: Any) -> None:
        self.calls["apply"] += 1
        self._inner.apply(device, t_ns, value)

    def start_recording(self) -> None:
        self.calls["start_recording"] += 1
        self._inner.start_recording()

    def advance(self, t_ns: int) -> None:
        self.calls["advance"] += 1
        self._inner.advance(t_ns)
        self._sync()


def test_a_host_with_only_the_protocol_members_runs_like_the_default():
    m = model(INTEGRATOR)
    made: list[ContractOnlyHost] = []

    def factory(env: Any, arch: Any, seed: int, end: int) -> ContractOnlyHost:
        made.append(ContractOnlyHost(build_plant_rt(env, arch, seed, end)))
        return made[0]

    custom = Simulator(m, plant=factory).run()
    default = Simulator(m).run()
    host = made[0]
    assert isinstance(host, PlantHost)
    # 3 s, sources stop before the end: a sample every 100 ms from t = 0 (30), a command per
    # second (3), recording started once
    assert host.calls["sample"] == 30 and host.calls["apply"] == 3 and host.calls["start_recording"] == 1
    assert host.calls["advance"] >= 1
    assert custom.timeseries is not None and default.timeseries is not None
    assert custom.timeseries.keys() == default.timeseries.keys()
    for k in default.timeseries:
        assert np.array_equal(custom.timeseries[k], default.timeseries[k], equal_nan=True), k
    assert custom.control == default.control
    # 0.5 * 2 * (t - 1 ms) through a 200 ms lag: x is positive and below the unlagged ramp
    assert 0 < custom.timeseries["x"][-1] < 0.5 * 2.0 * (3.0 - 1e-3)


def test_the_plant_package_imports_nothing_from_simparc():
    # plant models are written against the Protocols structurally; the quantity reader is injected
    import ast
    from pathlib import Path

    import plant

    for f in Path(plant.__file__).parent.glob("*.py"):
        for node in ast.walk(ast.parse(f.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                assert not any(a.name.split(".")[0] == "simparc" for a in node.names), f
            elif isinstance(node, ast.ImportFrom):
                assert node.level > 0 or (node.module or "").split(".")[0] != "simparc", f
