"""Small plants with known theory, for checking timing effects against analysis:

- ``Integrator``: ẋ = g u (the delay-margin benchmark: u = −K x(t − τ) is stable iff K τ < π/2).
- ``FirstOrderLag``: T ẋ = −x + g u.
- ``DCServo``: J ω̇ = −b ω + K i, θ̇ = ω (a motor with its load, current-driven).

Each has one input ``u`` and a ``state`` sensor (value: the state as a dict, or one named
component with ``signal``), optional Gaussian noise.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from .seabed import _plain, _q

__all__ = ["DCServo", "FirstOrderLag", "Integrator"]

Quantity = Callable[[Any, str], float]


class _Linear:
    STATE: tuple[str, ...] = ()
    INPUTS = ("u",)
    PARAMS: dict[str, tuple[str | None, float]] = {}
    #: the quantity kind of a state's initial value, when it has one (``60 deg``); else a number
    STATE_KINDS: dict[str, str] = {}
    #: parameters that must be > 0 (a physical inertia, a time constant) or >= 0 (a friction)
    POSITIVE: frozenset[str] = frozenset()
    NON_NEGATIVE: frozenset[str] = frozenset()

    def __init__(self, params: Mapping[str, float], initial: Mapping[str, float]):
        self.p = {k: v for k, (_, v) in self.PARAMS.items()}
        self.p.update(params)
        self.x0 = [float(initial.get(n, 0.0)) for n in self.STATE]

    @classmethod
    def from_config(cls, params: Mapping[str, Any], initial: Mapping[str, Any], quantity: Quantity = _plain) -> _Linear:
        p = {}
        for k, v in params.items():
            if k not in cls.PARAMS:
                raise ValueError((k,), f"unknown parameter {k!r}; known: {', '.join(cls.PARAMS)}")
            dim = cls.PARAMS[k][0]
            p[k] = _q(quantity, v, dim, (k,)) if dim else _q(_plain, v, "number", (k,))
            if k in cls.POSITIVE and not p[k] > 0:
                raise ValueError((k,), "must be positive")
            if k in cls.NON_NEGATIVE and not p[k] >= 0:
                raise ValueError((k,), "must not be negative")
        init = {}
        for k, v in initial.items():
            if k not in cls.STATE:
                raise ValueError(("initial", k), f"unknown state {k!r}; known: {', '.join(cls.STATE)}")
            dim = cls.STATE_KINDS.get(k)
            init[k] = _q(quantity, v, dim, ("initial", k)) if dim else _q(_plain, v, "number", ("initial", k))
        return cls(p, init)

    def initial_state(self) -> list[float]:
        return list(self.x0)

    def sensor(self, spec: Mapping[str, Any], quantity: Quantity = _plain) -> Callable[..., tuple[Any, float]]:
        spec = dict(spec)
        if spec.pop("kind", None) != "state":
            raise ValueError(("kind",), "this plant has one sensor kind: 'state'")
        signal = spec.pop("signal", None)
        sigma = float(spec.pop("noise", 0.0))
        if spec:
            raise ValueError((next(iter(spec)),), f"unknown key {next(iter(spec))!r}; a state sensor has signal, noise")
        if signal is not None and signal not in self.STATE:
            raise ValueError(("signal",), f"unknown signal {signal!r}; known: {', '.join(self.STATE)}")
        names = self.STATE

        def read(t: float, s: list[float], rng: np.random.Generator) -> tuple[Any, float]:
            vals = [v + (rng.normal(0.0, sigma) if sigma else 0.0) for v in s]
            if signal is not None:
                return vals[names.index(signal)], 0.0
            return dict(zip(names, vals)), 0.0

        return read

    def control_metrics(self, ts: Mapping[str, np.ndarray], spec: Mapping[str, Any], quantity: Quantity, dt: float) -> dict[str, Any]:
        """Stability of the loop from the first state's envelope: ``growth`` is the peak of
        |x| over the last quarter of the run divided by its peak over the second quarter, or
        by 1e-9 of the first quarter's if that is more (> 1: the loop diverges; the first
        quarter is not the reference: its peak is the initial condition, which decays even in a
        loop that then grows; 0 when x stays at 0, inf when it leaves 0 or is not finite),
        ``final`` the last |x|."""
        if spec:
            raise ValueError((next(iter(spec)),), "this plant's metrics take no settings")
        x = np.abs(ts[self.STATE[0]])
        n = max(1, len(x) // 4)
        second = x[n : 2 * n] if len(x) >= 2 * n else x[:n]
        first = float(np.max(x[:n])) if len(x) else 0.0
        # below 1e-9 of the initial peak the loop has converged: a state at the floating-point
        # floor (2e-323 in both quarters) is not a ratio of 1
        early = max(float(np.max(second)) if len(second) else 0.0, 1e-9 * first)
        late = float(np.max(x[-n:])) if len(x) else 0.0
        if not (math.isfinite(early) and math.isfinite(late)):
            growth = math.inf  # the state went to inf (or NaN after it)
        else:
            growth = late / early if early > 0 else (math.inf if late > 0 else 0.0)
        return {"growth": growth, "final": float(x[-1]) if len(x) else None, "peak_late": late}


class Integrator(_Linear):
    """ẋ = g u."""

    STATE = ("x",)
    PARAMS = {"gain": (None, 1.0)}

    def derivatives(self, t: float, s: list[float], u: list[float]) -> list[float]:
        return [self.p["gain"] * u[0]]


class FirstOrderLag(_Linear):
    """T ẋ = −x + g u."""

    STATE = ("x",)
    PARAMS = {"gain": (None, 1.0), "time_constant": ("duration", 1.0)}
    POSITIVE = frozenset({"time_constant"})

    def derivatives(self, t: float, s: list[float], u: list[float]) -> list[float]:
        return [(-s[0] + self.p["gain"] * u[0]) / self.p["time_constant"]]


class DCServo(_Linear):
    """J ω̇ = −b ω + K u, θ̇ = ω."""

    STATE = ("theta", "omega")
    STATE_KINDS = {"theta": "angle"}  # 60 deg, or a number of radians
    PARAMS = {"inertia": (None, 0.01), "friction": (None, 0.1), "torque_constant": (None, 0.05)}
    POSITIVE = frozenset({"inertia"})
    NON_NEGATIVE = frozenset({"friction"})

    def derivatives(self, t: float, s: list[float], u: list[float]) -> list[float]:
        p = self.p
        return [s[1], (-p["friction"] * s[1] + p["torque_constant"] * u[0]) / p["inertia"]]
