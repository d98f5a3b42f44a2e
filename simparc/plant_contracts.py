"""The contracts of the continuous plant: what a plant *model* provides and what a plant *host*
offers the kernel.

A plant model is the user's class named ``module:Name`` in the YAML ``plant.model`` (the shipped
ones are ``plant.auv:TorpedoAUV3DOF`` and the models of ``plant/reference.py``). It is written
against these Protocols structurally: ``plant/`` imports nothing from ``simparc`` (the quantity
reader is handed to it), the Protocols describe it from the simparc side. ``PlantModel`` holds
the members every model has; the optional ones are the small Protocols below it, each looked up
with ``getattr`` by the code that uses it (``config.build_plant``, ``kernel.plantrt.PlantRT``,
``result.control_metrics``, ``output.plots``).

A plant host is what the kernel (``kernel/sim.py``, ``result.py``, ``ideal.py``) calls: the
in-process ``kernel.plantrt.PlantRT`` and the co-simulation ``cosim.plant.RemotePlant``.

This module imports nothing but ``typing`` and ``collections.abc``, so any module may import it.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any, Protocol, runtime_checkable

__all__ = [
    "PlantClearance",
    "PlantControlMetrics",
    "PlantFigures",
    "PlantHost",
    "PlantMetricSettings",
    "PlantModel",
    "PlantOutputs",
    "PlantRK4Step",
    "PlantSensors",
    "PlantStepper",
    "Quantity",
    "SensorFunction",
]

#: the quantity reader handed to a model: ``quantity(value, dimension) -> SI float`` (dimension
#: ``length``, ``speed``, ``angle``, ``duration``, ... or ``number``); it raises ``ValueError``
Quantity = Callable[[Any, str], float]

#: a plant sensor: ``f(t, state, rng) -> (value, answer latency in s)``, ``t`` in seconds,
#: ``rng`` the device's own ``numpy.random.Generator``; a value of ``None`` is "no reading"
SensorFunction = Callable[[float, list[float], Any], tuple[Any, float]]


@runtime_checkable
class PlantModel(Protocol):
    """A plant model: an ODE ``ṡ = derivatives(t, s, u)`` over named states and inputs.

    Required members (``config.check_plant`` refuses a class without one of them):

    - ``STATE``: the state names, in the order of the state vector (recorded as columns).
    - ``INPUTS``: the input names, in the order of the input vector (what actuators drive).
    - ``from_config(params, initial, quantity)`` (a classmethod): the model from the YAML
      ``plant.params`` and ``plant.initial`` mappings, quantities read with ``quantity``. A bad
      parameter is ``ValueError((path...), message)``, the path relative to ``params`` (or
      starting with ``"initial"``), which becomes a located error of the file.
    - ``initial_state()``: the state at t = 0, one float per ``STATE`` name.
    - ``derivatives(t, s, u)``: ds/dt at ``t`` s for the state ``s`` and the inputs ``u`` held
      (lists of floats); called by the integrator many times per segment, keep it pure.

    Optional members, each its own Protocol so that ``isinstance`` can tell:
    ``sensor`` (``PlantSensors``: needed as soon as a device names a plant sensor),
    ``clearance`` (``PlantClearance``: collision detection), ``outputs`` (``PlantOutputs``:
    recorded signals beside the state), ``check_metrics`` (``PlantMetricSettings``: the
    ``plant.metrics`` settings checked), ``control_metrics`` (``PlantControlMetrics``: the
    run's control metrics), ``figures`` (``PlantFigures``: the plots), ``rk4_step``
    (``PlantRK4Step``: a fused integration step) and ``step`` (``PlantStepper``: a model with
    its own solver).
    """

    STATE: Sequence[str]
    INPUTS: Sequence[str]

    @classmethod
    def from_config(cls, params: Mapping[str, Any], initial: Mapping[str, Any], quantity: Quantity) -> PlantModel:
        """The model from the YAML ``params`` and ``initial`` mappings."""
        ...

    def initial_state(self) -> list[float]:
        """The state at t = 0, in the order of ``STATE``."""
        ...

    def derivatives(self, t: float, s: list[float], u: list[float]) -> list[float]:
        """ds/dt at time ``t`` (s) for the state ``s`` and the inputs ``u`` (held)."""
        ...


@runtime_checkable
class PlantSensors(Protocol):
    """Optional: the plant's sensors, one function per YAML ``plant.sensors.<name>`` mapping."""

    def sensor(self, spec: Mapping[str, Any], quantity: Quantity) -> SensorFunction:
        """The sensor function for ``spec`` (``ValueError((path...), message)`` on a bad key,
        the path relative to the sensor's mapping)."""
        ...


@runtime_checkable
class PlantClearance(Protocol):
    """Optional: a collision event. ``clearance(s)`` is a distance that is negative inside an
    obstacle; the host checks it no more often than a closing-speed bound allows and bisects the
    instant it crosses zero (``collided_at``, ``min_clearance``)."""

    def clearance(self, s: list[float]) -> float:
        """The signed distance to the nearest obstacle for the state ``s`` (m)."""
        ...


@runtime_checkable
class PlantOutputs(Protocol):
    """Optional: signals computed from the state, recorded beside it in every row."""

    def outputs(self, s: list[float]) -> dict[str, float]:
        """Named signals of the state ``s``."""
        ...


@runtime_checkable
class PlantRK4Step(Protocol):
    """Optional: one classical RK4 step of ``derivatives``, fused (no per-stage lists, no
    per-call lookups), which the host's ``rk4`` integrator calls instead of its own step. It
    must perform the host's operations, k1 = f(t, s, u0), k2 = f(t + dt/2, s + dt/2 k1, um),
    k3 = f(t + dt/2, s + dt/2 k2, um), k4 = f(t + dt, s + dt k3, u1),
    s + dt/6 (k1 + 2 (k2 + k3) + k4), so that results do not depend on which is used; the
    ``solve_ivp`` integrator always calls ``derivatives``. A model may set it to ``None``."""

    def rk4_step(self, t: float, s: list[float], dt: float, u0: list[float], um: list[float], u1: list[float]) -> list[float]:
        """The state at ``t + dt`` from ``s`` at ``t``, the inputs ``u0`` at t, ``um`` at
        t + dt/2 and ``u1`` at t + dt."""
        ...


@runtime_checkable
class PlantStepper(Protocol):
    """Optional: a model with its own solver (a co-simulation FMU, ``simparc.fmu``). The host
    calls ``step`` for every segment between I/O instants instead of integrating
    ``derivatives`` (``plant.integrator`` then only bounds its sub-steps while inputs vary)."""

    def step(self, t0: float, t1: float, s: list[float], inputs: Callable[[float], Sequence[float]]) -> list[float]:
        """The state at ``t1`` (s) from ``s`` at ``t0``, with ``inputs(t)`` the inputs applied
        at time ``t`` (held commands, through the actuators' lags)."""
        ...


@runtime_checkable
class PlantMetricSettings(Protocol):
    """Optional: the settings of the model's control metrics (the YAML ``plant.metrics``),
    checked when the file is validated."""

    @classmethod
    def check_metrics(cls, spec: Mapping[str, Any], quantity: Quantity) -> dict[str, float]:
        """The metric settings, checked (``ValueError((path...), message)``)."""
        ...


@runtime_checkable
class PlantControlMetrics(Protocol):
    """Optional: the model's control metrics of a run (``summary.json``'s ``control``)."""

    def control_metrics(self, ts: Mapping[str, Any], spec: Mapping[str, Any], quantity: Quantity, dt: float) -> dict[str, Any]:
        """Metrics of a recorded run: ``ts`` the timeseries columns (numpy arrays, ``t`` in ns),
        ``spec`` the ``plant.metrics`` settings, ``dt`` the record period (s)."""
        ...


@runtime_checkable
class PlantFigures(Protocol):
    """Optional: the model's own figures of a run, by file name."""

    def figures(
        self,
        ts: Mapping[str, Any],
        control: Mapping[str, Any],
        ideal: Mapping[str, Any] | None,
        rays: Mapping[str, Any],
        title: str,
    ) -> dict[str, Any]:
        """Matplotlib figures by file name; ``ideal`` the ideal run's timeseries (or None),
        ``rays`` the geometry its sensor functions carry (``geometry`` attribute) by name."""
        ...


@runtime_checkable
class PlantHost(Protocol):
    """The plant as the kernel reaches it: in process (``PlantRT``) or on a plant node
    (``RemotePlant``), through the very same calls in the same order.

    - ``sample(device, t_ns)``: the plant sensor behind ``device`` sampled at ``t_ns``:
      ``(value, latency_ns)`` (``DeviceSensor`` adapts it to the kernel's ``SensorModel``).
    - ``apply(device, t_ns, value)``: the actuator ``device`` takes the command ``value`` (a
      checked list or dict of floats, see ``contracts.actuator_value``) at ``t_ns``.
    - ``start_recording()``: start the periodic rows (every ``plant.record``) on the run's clock.
    - ``advance(end)``: the end of the run: integrate up to ``end`` (ns) and finish.

    What the kernel reads or extends besides: ``probes`` (callables whose dicts are merged
    into every row: sensor readings and task signals), ``listeners`` (called with each row as
    it is recorded: telemetry), ``rows`` (the recorded rows: ``t`` in ns, the state, the model's
    outputs, the applied inputs, the probes' signals), ``model`` (the ``PlantModel``, for the
    metrics and the figures), ``collided_at`` (ns, or None), ``min_clearance`` (m; inf without
    a clearance) and ``integration_steps``.
    """

    rows: list[dict[str, Any]]
    probes: list[Callable[[], dict[str, Any]]]
    listeners: list[Callable[[dict[str, Any]], None]]
    model: PlantModel
    collided_at: int | None
    min_clearance: float
    integration_steps: int

    def sample(self, device: str, t_ns: int) -> tuple[Any, int]:
        """The sensor ``device`` sampled at ``t_ns``: its value and answer latency (ns)."""
        ...

    def apply(self, device: str, t_ns: int, value: Any) -> None:
        """The actuator ``device`` takes the command ``value`` at ``t_ns``."""
        ...

    def start_recording(self) -> None:
        """Record a row now and every record period until the end."""
        ...

    def advance(self, t_ns: int) -> None:
        """Bring the plant to ``t_ns`` (the final call of a run: ``advance(end)``)."""
        ...
