"""The continuous plant on the kernel's clock, integrated lazily between I/O instants.

The plant state is integrated lazily: only when a sensor samples, an actuator changes an input,
or a timeseries row is due, from the last such instant to the current one, with every input held
(zero-order hold), so that each segment is a smooth ODE. Two integrators: fixed-step RK4 with
sub-steps no longer than ``integrator.step`` (the default, fast) and scipy's adaptive RK45
(``solve_ivp``, the accurate reference). Actuator lags are first-order filters of the
commands, solved exactly inside each segment. The collision event (the model's ``clearance`` crossing zero) is located inside the
segment by bisection.

A plant model (``simparc.plant_contracts.PlantModel``; see ``plant/auv.py``) provides ``STATE``, ``INPUTS``, ``initial_state()``,
``derivatives(t, state, inputs)`` and optionally ``clearance(state)`` and ``outputs(state)``.

The kernel reaches the plant through a *plant host*: ``sample(device, t)``, ``apply(device, t,
value)``, ``start_recording()`` and, at the end, ``advance(end)`` (``simparc.plant_contracts.PlantHost``).
``PlantRT`` is the in-process host; ``simparc.cosim.plant.RemotePlant`` is a host whose plant runs in another process and
performs the very same calls there, in the same order.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable, Sequence
from functools import partial
from typing import Any

from simpy.events import Timeout

from ..config import Architecture, PlantSpec
from ..errors import PlantError
from ..plant_contracts import PlantHost, PlantModel

__all__ = ["CLOSING_SPEED", "DeviceActuator", "DeviceSensor", "PlantActuator", "PlantRT", "PlantSensor", "build_plant_rt"]

#: an upper bound on how fast the plant's clearance can shrink (m/s), for collision checks
CLOSING_SPEED = 20.0


class _Malformed(Exception):
    """The model's derivatives or steps gave a state of the wrong shape (a ``PlantError``)."""


def _wrong_length(k: Sequence[Any], n: int) -> str:
    return f"derivatives() returned {len(k)} value(s) for {n} state variable(s)"


def _malformed_state(names: Sequence[str], y: Sequence[Any]) -> str:
    """Why the state ``y`` the model's integration gave is not one number per state variable."""
    if len(y) != len(names):
        return f"the integration gave {len(y)} value(s) for {len(names)} state variable(s) ({', '.join(names)})"
    for name, v in zip(names, y):
        if not isinstance(v, numbers.Real):
            return f"the state {name} became a {type(v).__name__} ({repr(v)[:60]}), not a number: derivatives() must return one number per state variable"
    return "the state is not a list of numbers"  # pragma: no cover - the sum of numbers is one


class PlantRT:
    """The plant's state on the virtual clock: the in-process ``PlantHost``."""

    def __init__(self, env: Any, spec: PlantSpec, model: PlantModel, end: int, allow_nonfinite: bool = False):
        self.env = env
        #: let NaN/inf through (else a non-finite state is a ``PlantError`` at the instant it appears)
        self.allow_nonfinite = allow_nonfinite
        self.failed = False  # a PlantError was raised: the state stays as it was before
        self.spec = spec
        self.model = model
        self.f = model.derivatives
        #: the model's fused RK4 step (``PlantRK4Step``), used instead of four ``derivatives`` calls
        self._rk4_step: Callable[..., list[float]] | None = getattr(model, "rk4_step", None)
        #: the model's fused steps over a segment (``rk4_steps``), used with its ``rk4_step``
        self._rk4_steps: Callable[..., list[float]] | None = getattr(model, "rk4_steps", None)
        self._stepper: Callable[..., list[float]] | None = getattr(model, "step", None)
        self.h = spec.integrator.step / 1e9
        self.method = spec.integrator.method
        #: ``_rk4_steps`` when ``advance`` may call it directly (rk4, no solver of the model's own)
        self._fused_steps = self._rk4_steps if self.method == "rk4" and self._stepper is None else None
        self.n = len(model.STATE)
        self.inputs_names = tuple(model.INPUTS)
        self.s = list(model.initial_state())
        self.t = 0
        self.cmd = [0.0] * len(self.inputs_names)
        self.act = [0.0] * len(self.inputs_names)
        self.tau = [0.0] * len(self.inputs_names)  # lag time constants (s); 0: none
        self._has_lag = False
        #: the one lag time constant of every input (s), when they all share one; else 0.0
        self._one_tau = 0.0
        self.end = end
        self.clearance: Callable[[list[float]], float] | None = getattr(model, "clearance", None)
        self.min_clearance = math.inf
        self.collided_at: int | None = None
        self._next_check = 0.0
        self.rows: list[dict[str, Any]] = []
        self._keys: set[str] = set()  # the columns of the rows so far (kept with ``on_wider``)
        #: ``on_wider(now, rows, columns)`` when the rows so far have more columns than before:
        #: a row wider than them all, or, looked at every 1,024 rows, keys that come and go (the
        #: run's memory check: ``budget.width_check``)
        self.on_wider: Callable[[int, int, int], None] | None = None
        self.probes: list[Callable[[], dict[str, Any]]] = []
        self.listeners: list[Callable[[dict[str, Any]], None]] = []
        self.integration_steps = 0
        #: device name -> (sensor function, its random stream) / actuator
        self.sensors: dict[str, tuple[Callable[..., tuple[Any, float]], Any]] = {}
        self.actuators: dict[str, PlantActuator] = {}

    # ------------------------------------------------------------------ integration

    def _inputs_at(self, act0: Sequence[float], t0: float, t: float) -> list[float]:
        """The inputs applied at time t of a segment started at t0 with inputs act0: the
        commands, through their first-order lags (solved exactly: a + (u0 − a) e^(−Δt/T))."""
        if not self._has_lag:
            return self.cmd
        T = self._one_tau
        if T:  # one exponential for all the inputs (the same value as one per input)
            g = math.exp(-(t - t0) / T)
            return [c + (a - c) * g for c, a in zip(self.cmd, act0)]
        return [c + (a - c) * math.exp(-(t - t0) / T) if T else c for c, a, T in zip(self.cmd, act0, self.tau)]

    def _decay(self, half: float) -> list[float]:
        """e^(-half/T) per input (0.0 for an input without lag): a lag's decay over a half step."""
        T = self._one_tau
        if T:
            return [math.exp(-half / T)] * len(self.tau)
        return [math.exp(-half / T) if T else 0.0 for T in self.tau]

    def _integrate(self, y: list[float], t0: float, t1: float, act0: Sequence[float]) -> list[float]:
        if t1 <= t0:
            return y
        # a model with its own solver (a co-simulation FMU, ``simparc.fmu``) steps itself over
        # the segment, given the inputs as a function of time (``plant_contracts.PlantStepper``)
        stepper = self._stepper
        if stepper is not None:
            self.integration_steps += 1
            return stepper(t0, t1, y, lambda t: self._inputs_at(act0, t0, t))
        f = self.f
        if self.method == "solve_ivp":
            from scipy.integrate import solve_ivp

            sol = solve_ivp(
                lambda t, yy: f(t, list(yy), self._inputs_at(act0, t0, t)),
                (t0, t1),
                y,
                method="RK45",
                rtol=self.spec.integrator.rtol,
                atol=self.spec.integrator.atol,
            )
            self.integration_steps += sol.nfev
            return list(sol.y[:, -1])
        steps = max(1, math.ceil((t1 - t0) / self.h - 1e-9))
        dt = (t1 - t0) / steps
        half = dt / 2
        sixth = dt / 6
        lag = self._has_lag
        cmd = self.cmd
        u0 = um = u1 = cmd
        decay = None
        if lag:
            # exact first-order lags: a + (u - a) e^(-Δt/T), with the decay per half step
            decay = self._decay(half)
            u1 = list(act0)
        fused = self._rk4_step
        if fused is not None and self._rk4_steps is not None:
            # the model's fused loop: the same operations as the loop below
            self.integration_steps += steps
            return self._rk4_steps(y, dt, steps, cmd, act0, decay)
        t = t0
        n = len(y)
        for _ in range(steps):
            if lag:
                u0 = u1
                um = [c + (a - c) * g for c, a, g in zip(cmd, u0, decay)]
                u1 = [c + (a - c) * g for c, a, g in zip(cmd, um, decay)]
            if fused is not None:
                y = fused(t, y, dt, u0, um, u1)
            else:
                # each stage's length checked before zip() could drop a value or a state variable
                # silently (what is not a number is found in the state at the end: ``advance``)
                k1 = f(t, y, u0)
                if len(k1) != n:
                    raise _Malformed(_wrong_length(k1, n))
                k2 = f(t + half, [a + half * b for a, b in zip(y, k1)], um)
                if len(k2) != n:
                    raise _Malformed(_wrong_length(k2, n))
                k3 = f(t + half, [a + half * b for a, b in zip(y, k2)], um)
                if len(k3) != n:
                    raise _Malformed(_wrong_length(k3, n))
                k4 = f(t + dt, [a + dt * b for a, b in zip(y, k3)], u1)
                if len(k4) != n:
                    raise _Malformed(_wrong_length(k4, n))
                y = [a + sixth * (b + 2.0 * (c + d) + e) for a, b, c, d, e in zip(y, k1, k2, k3, k4)]
            t += dt
        self.integration_steps += steps
        return y

    def advance(self, t_ns: int) -> None:
        """Integrate the plant up to ``t_ns`` with the commands held. A state that becomes NaN
        or infinite, or a model that raises, is a ``PlantError`` at ``t_ns``; the plant then
        stays where it was (``failed``)."""
        if t_ns <= self.t or self.failed:
            return
        t0, t1 = self.t / 1e9, t_ns / 1e9
        y0 = self.s
        act0 = self.act  # replaced below, never changed in place before
        try:
            fused = self._fused_steps
            tau = self._one_tau
            if fused is not None and self._rk4_step is not None and t1 > t0:
                # what ``_integrate`` and ``_inputs_at`` do, inline: the model's fused steps and,
                # when every input has the one lag ``tau``, one exponential per decay
                span = t1 - t0
                steps = math.ceil(span / self.h - 1e-9)
                if steps < 1:
                    steps = 1
                dt = span / steps
                self.integration_steps += steps
                cmd = self.cmd
                if not self._has_lag:
                    y1 = fused(y0, dt, steps, cmd, act0, None)
                    act1 = list(cmd)
                elif tau:
                    y1 = fused(y0, dt, steps, cmd, act0, [math.exp(-(dt / 2) / tau)] * len(cmd))
                    g = math.exp(-(t1 - t0) / tau)
                    act1 = [c + (a - c) * g for c, a in zip(cmd, act0)]
                else:
                    y1 = fused(y0, dt, steps, cmd, act0, self._decay(dt / 2))
                    act1 = self._inputs_at(act0, t0, t1)
            else:
                y1 = self._integrate(y0, t0, t1, act0)
                act1 = self._inputs_at(act0, t0, t1) if self._has_lag else list(self.cmd)
            total = sum(y1)
            if len(y1) != len(y0) or (type(total) is not float and not isinstance(total, numbers.Real)):
                raise self._fail(t_ns, _malformed_state(self.model.STATE, y1))
            if total - total != 0 and not self.allow_nonfinite:  # NaN or inf somewhere
                bad = next(i for i, v in enumerate(y1) if not math.isfinite(v))
                raise self._fail(
                    t_ns,
                    f"the state {self.model.STATE[bad]} became {y1[bad]!r} (set allow_nonfinite: true to let non-finite values through)",
                )
            if t1 >= self._next_check and self.clearance is not None and self.collided_at is None:
                c = self.clearance(y1)
                self.min_clearance = min(self.min_clearance, c)
                # the clearance cannot shrink faster than CLOSING_SPEED: no check is needed before
                # it could reach zero; within the last metre every segment is checked, so that a
                # crossing is always located inside the segment just integrated
                self._next_check = t1 + max(0.0, (c - 1.0) / CLOSING_SPEED)
                if c <= 0:
                    self.collided_at = self._locate_collision(y0, t0, t1, act0)
        except PlantError:
            raise
        except _Malformed as exc:
            raise self._fail(t_ns, str(exc)) from None
        except Exception as exc:  # the model's code: anything
            raise self._fail(t_ns, f"the model raised {type(exc).__name__}: {exc}") from None
        self.s = y1
        self.act = act1
        self.t = t_ns

    def _fail(self, t_ns: int, message: str) -> PlantError:
        self.failed = True
        return PlantError(t_ns, message)

    def _locate_collision(self, y0: list[float], t0: float, t1: float, act0: Sequence[float]) -> int:
        lo, hi = t0, t1
        for _ in range(40):
            mid = (lo + hi) / 2
            if self.clearance(self._integrate(y0, t0, mid, act0)) <= 0:  # type: ignore[misc]
                hi = mid
            else:
                lo = mid
            if hi - lo < 1e-7:
                break
        return round(hi * 1e9)

    # ------------------------------------------------------------------ inputs

    def command(self, t_ns: int, indices: Sequence[int], values: Sequence[float], limit: float | None) -> None:
        """Set commanded inputs from ``t_ns`` on (the plant is first brought up to date)."""
        self.advance(t_ns)
        for i, v in zip(indices, values):
            v = float(v)
            if limit is not None and v == v:  # NaN (allowed by allow_nonfinite) is not clamped
                v = max(-limit, min(limit, v))
            self.cmd[i] = v
            if not self.tau[i]:
                self.act[i] = v

    # ------------------------------------------------------------------ devices

    def sample(self, device: str, t_ns: int) -> tuple[Any, int]:
        """Device ``device`` measures the plant at ``t_ns``: (value, answer latency in ns)."""
        fn, rng = self.sensors[device]
        return self._measure(device, fn, rng, t_ns)

    def _measure(self, device: str, fn: Callable[..., tuple[Any, float]], rng: Any, t_ns: int) -> tuple[Any, int]:
        """``sample``, given the device's sensor function and random stream."""
        self.advance(t_ns)
        try:
            value, latency = fn(t_ns / 1e9, self.s, rng)
            ok = 0.0 <= latency < 1e9  # seconds: a negative, NaN or absurd answer time is the model's fault
        except Exception as exc:  # the model's sensor code: anything
            raise self._fail(t_ns, f"sensor {device!r} raised {type(exc).__name__}: {exc}") from None
        if not ok:
            raise self._fail(
                t_ns, f"sensor {device!r} answered with a latency of {latency!r} s (it must be a time from 0 s up to, not including, 1e9 s)"
            )
        return value, round(latency * 1e9)

    def apply(self, device: str, t_ns: int, value: Any) -> None:
        """Actuator ``device`` takes the command ``value`` at ``t_ns``."""
        self.actuators[device].apply(t_ns, value)

    # ------------------------------------------------------------------ recording

    def start_recording(self) -> None:
        Timeout(self.env, 0).callbacks.append(self._record)

    def _record(self, _ev: object) -> None:
        now = self.env.now
        self.record_row(now)
        nxt = now + self.spec.record
        if nxt <= self.end:
            Timeout(self.env, self.spec.record).callbacks.append(self._record)

    def row(self, now: int) -> dict[str, Any]:
        """Bring the plant to ``now``; its state, outputs and applied inputs."""
        self.advance(now)
        row: dict[str, Any] = {"t": now}
        row.update(zip(self.model.STATE, self.s))
        outputs = getattr(self.model, "outputs", None)
        if outputs is not None:
            row.update(outputs(self.s))
        row.update(zip(self.inputs_names, self.act))
        return row

    def record_row(self, now: int) -> None:
        """Append a timeseries row: the plant's ``row(now)`` and the probes' signals."""
        row = self.row(now)
        for probe in self.probes:
            row.update(probe())
        rows = self.rows
        rows.append(row)
        if self.on_wider is not None:
            keys = self._keys
            n = len(keys)
            if len(row) > n:  # new signals (a row is never wider than the union of all)
                keys.update(row)
            elif not len(rows) & 1023:
                keys.update(*rows[-1024:])
            if len(keys) > n:
                self.on_wider(now, len(rows), len(keys))
        for listener in self.listeners:
            listener(row)


class DeviceSensor:
    """A kernel ``SensorModel`` for a device that measures the plant through its host."""

    __slots__ = ("host", "name")

    def __init__(self, host: PlantHost, name: str):
        self.host = host
        self.name = name

    def sample(self, t_ns: int) -> tuple[Any, int]:
        return self.host.sample(self.name, t_ns)


class PlantSensor:
    """A kernel ``SensorModel`` for a device that measures an in-process ``PlantRT``: what
    ``DeviceSensor`` does through ``PlantRT.sample``, its sensor function found once."""

    __slots__ = ("sample",)

    def __init__(self, plant: PlantRT, name: str):
        fn, rng = plant.sensors[name]
        #: ``sample(t_ns) -> (value, latency_ns)``
        self.sample = partial(plant._measure, name, fn, rng)


class DeviceActuator:
    """A kernel ``ActuatorModel`` for a device that drives plant inputs through its host."""

    __slots__ = ("host", "name")

    def __init__(self, host: PlantHost, name: str):
        self.host = host
        self.name = name

    def apply(self, t_ns: int, value: Any) -> None:
        if value is not None:
            self.host.apply(self.name, t_ns, value)


class PlantActuator:
    """Plant inputs driven by one actuator device (saturation, lag)."""

    def __init__(self, plant: PlantRT, inputs: Sequence[str], limit: float | None, lag_s: float):
        self.plant = plant
        self.indices = [plant.inputs_names.index(n) for n in inputs]
        self.names = tuple(inputs)
        self.limit = limit
        for i in self.indices:
            plant.tau[i] = lag_s
        plant._has_lag = any(plant.tau)
        taus = set(plant.tau)
        plant._one_tau = taus.pop() if len(taus) == 1 else 0.0

    def apply(self, t_ns: int, value: Any) -> None:
        if value is None:
            return
        if isinstance(value, dict):
            pairs = [(i, value[n]) for i, n in zip(self.indices, self.names) if n in value]
            idx = [i for i, _ in pairs]
            vals = [v for _, v in pairs]
        else:
            vals = [value] if isinstance(value, (int, float)) else list(value)
            idx = self.indices[: len(vals)]
        self.plant.command(t_ns, idx, vals, self.limit)


def build_plant_rt(env: Any, model: Architecture, seed: int, end: int) -> PlantRT:
    """The plant of ``model`` with its sensor and actuator devices, on ``env``'s clock (``env``
    may be None when nothing records on its own, as in a co-simulation plant node)."""
    from ..config import build_plant, model_loader
    from .streams import stream

    assert model.plant is not None
    plant_model, fns = build_plant(model.plant, model_loader(model))
    p = PlantRT(env, model.plant, plant_model, end, model.allow_nonfinite)
    for d in model.devices:
        if d.sensor is not None:
            p.sensors[d.name] = (fns[d.sensor], stream(seed, "sensor", d.name))
        if d.inputs:
            p.actuators[d.name] = PlantActuator(p, d.inputs, d.saturation, d.lag / 1e9)
    return p
