"""Task code and a Python plant for the FMU tests (``tests/test_fmu.py``)."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any


class VectorFeedback:
    """u = gain (reference - y) for a vector y read from the input ``signal``."""

    def __init__(self, gain: float, reference: Sequence[float], signal: str = "y", output: str = "u"):
        self.gain = gain
        self.reference = [float(r) for r in reference]
        self.signal = signal
        self.output = output

    def step(self, t: float, inputs: dict[str, Any]) -> dict[str, Any]:
        y = inputs.get(self.signal)
        if y is None:
            return {}
        return {self.output: [self.gain * (r - v) for r, v in zip(self.reference, y)]}


class StateSpace3:
    """x' = A x + B u, y = C x with three states, inputs and outputs: the Reference FMU
    ``StateSpace`` (with D = 0) written in Python, its sums in the same order as its C code."""

    STATE = ("x[1]", "x[2]", "x[3]")
    INPUTS = ("u[1]", "u[2]", "u[3]")

    def __init__(self, A: list[list[float]], B: list[list[float]], C: list[list[float]]):
        self.A, self.B, self.C = A, B, C

    @classmethod
    def from_config(cls, params: Mapping[str, Any], initial: Mapping[str, Any], quantity: Any) -> StateSpace3:
        def matrix(key: str) -> list[list[float]]:
            flat = [float(v) for v in params[key]]
            return [flat[3 * i : 3 * i + 3] for i in range(3)]

        return cls(matrix("A"), matrix("B"), matrix("C"))

    def initial_state(self) -> list[float]:
        return [0.0, 0.0, 0.0]

    def derivatives(self, t: float, s: list[float], u: list[float]) -> list[float]:
        out = []
        for i in range(3):
            d = 0.0
            for j in range(3):
                d += self.A[i][j] * s[j]
            for j in range(3):
                d += self.B[i][j] * u[j]
            out.append(d)
        return out

    def sensor(self, spec: Mapping[str, Any], quantity: Any) -> Callable[[float, list[float], Any], tuple[Any, float]]:
        C = self.C

        def read(t: float, s: list[float], rng: Any) -> tuple[Any, float]:
            y = []
            for i in range(3):
                v = 0.0
                for j in range(3):
                    v += C[i][j] * s[j]
                y.append(v)
            return y, 0.0

        return read
