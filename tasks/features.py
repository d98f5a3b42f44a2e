"""Sensor features and their interaction matrices, in the vertical plane (ViSP-style).

A *feature* is one sensory signal and what the task function needs of it:

- its signal s, computed from the sensor's measurement (``signal``);
- its reference s* (``reference``), the value s takes when the task is achieved;
- its interaction row L (``interaction``): ṡ = L · (u, w, q) for the vehicle's velocity screw at
  its origin O (body frame: x forward, z down; u surge, w heave, q pitch rate, nose up
  positive) — one row of the paper's ṡ = Lᵀ T_ST (eq. 2-3), from the sensor-environment model
  (eq. 12-15 for a ray).

Task functions (``tasks.taskfunction``) *stack* features (``stack``): e_p = s − s* and Lᵀ the
stacked rows (eq. 2, 17), whatever sensor each feature comes from. A new sensor type only needs
a new class with these three methods (the ``Feature`` Protocol): ``AltimeterFeature`` is the
paper's acoustic ray, ``DepthFeature`` a pressure-depth sensor.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

__all__ = ["AltimeterFeature", "DepthFeature", "Feature", "Row", "stack"]

#: an interaction row over the body velocities (u, w, q)
Row = tuple[float, float, float]


@runtime_checkable
class Feature(Protocol):
    """A sensor feature: signal s, reference s*, interaction row L (ṡ = L · (u, w, q), eq. 3).

    ``measurement`` is whatever the feature's sensor gives (a range for a ray, a depth and the
    pitch for a pressure sensor); the task function hands each feature its own.
    """

    def signal(self, measurement: Any) -> float:
        """s, the feature's signal for ``measurement``."""
        ...

    def reference(self, y_d: float) -> float:
        """s*, the signal's desired value, given the task's desired altitude ``y_d`` (the
        mission's one set point; a feature with a set point of its own ignores it)."""
        ...

    def interaction(self, measurement: Any) -> Row:
        """L, the row over (u, w, q) at the vehicle's origin O, at ``measurement``."""
        ...


def stack(features: Sequence[Feature], measurements: Sequence[Any], y_d: float) -> tuple[list[float], list[Row]]:
    """The stacked feature errors s − s* and interaction rows (Lᵀ of eq. 2, one row per
    feature), each feature evaluated at its own measurement (in order)."""
    errors = [f.signal(m) - f.reference(y_d) for f, m in zip(features, measurements)]
    rows = [f.interaction(m) for f, m in zip(features, measurements)]
    return errors, rows


@dataclass(frozen=True)
class AltimeterFeature:
    """An acoustic altimeter ray: signal δ, the range along the ray.

    ``beta`` is the ray's angle from the body vertical (positive forward), ``mount`` the sensor's
    position (x, z) in the body frame. The ray direction is n = (sin β, cos β).
    """

    beta: float
    mount: tuple[float, float] = (0.0, 0.5)

    def __post_init__(self) -> None:
        # sin β and cos β, computed once (a task evaluates its features at every job)
        object.__setattr__(self, "_n", (math.sin(self.beta), math.cos(self.beta)))

    @property
    def direction(self) -> tuple[float, float]:
        """n = (sin β, cos β), the ray's unit direction in the body frame."""
        return self._n  # type: ignore[attr-defined, no-any-return]

    def signal(self, delta: float) -> float:
        """s = δ: the measured range is the signal (eq. 14, f(δ) = δ)."""
        return delta

    def reference(self, y_d: float) -> float:
        """δ* = y_d / cos β (eq. 38): the range seen on a flat bottom at altitude y_d."""
        return y_d / self._n[1]  # type: ignore[attr-defined]

    def interaction(self, delta: float) -> Row:
        """The approximated interaction screw (eq. 14-15), as the row over (u, w, q).

        With the null-beam model and n_t ≈ −n (the bottom seen normal to the ray), L at O is
        u_j = n_t and H_j(O) = OP_j ∧ u_j, P_j = S_j + δ n the impact point, so
        δ̇ = ⟨n_t, V(O)⟩ + ⟨ω, OP_j ∧ n_t⟩ = −n_x u − n_z w + (P_x n_z − P_z n_x) q.
        """
        nx, nz = self._n  # type: ignore[attr-defined]
        mx, mz = self.mount
        px = mx + delta * nx
        pz = mz + delta * nz
        return -nx, -nz, px * nz - pz * nx

    def interaction_exact(self, delta: float, normal: tuple[float, float]) -> Row:
        """The null-beam interaction screw with the bottom's true normal (eq. 12-13), normal
        n_t given in the body frame and pointing from the bottom towards the vehicle.

        δ̇ = −(⟨n_t, V(P)⟩) / ⟨n_t, n⟩ for the impact point P moving with the body.
        """
        nx, nz = self.direction
        tx, tz = normal
        dot = tx * nx + tz * nz
        px = self.mount[0] + delta * nx
        pz = self.mount[1] + delta * nz
        # V(P) = V(O) + ω ∧ OP ; in the plane ω = (0, q, 0): (ω ∧ OP) = (q pz, -q px)
        return -tx / dot, -tz / dot, -(tx * pz - tz * px) / dot


@dataclass(frozen=True)
class DepthFeature:
    """A pressure-depth sensor: signal s = the depth of the sensor, reference s* = ``z_d``.

    The measurement is the pair (depth, θ): the sensor's depth (m, positive down) and the
    vehicle's pitch (rad, from the attitude or navigation sensor), which the row needs.
    ``mount`` is the sensor's position (x, z) in the body frame. With the vehicle's kinematics
    (``plant/auv.py``) the sensor's depth is z_S = z − m_x sin θ + m_z cos θ, and
    ż = −u sin θ + w cos θ, θ̇ = q, so

        ż_S = −sin θ · u + cos θ · w − (m_x cos θ + m_z sin θ) · q,

    the row L = (−sin θ, cos θ, −(m_x cos θ + m_z sin θ)) over (u, w, q) (eq. 3). It does not
    depend on the sea bottom: stacked with altimeter rays it holds a depth while the rays hold
    the pitch (or the altitude), a task the rays alone cannot express.
    """

    z_d: float
    mount: tuple[float, float] = (0.0, 0.0)

    def signal(self, measurement: tuple[float, float]) -> float:
        """s = the measured depth of the sensor."""
        return measurement[0]

    def reference(self, y_d: float) -> float:
        """s* = ``z_d``, the desired depth of the sensor (independent of the altitude y_d)."""
        return self.z_d

    def interaction(self, measurement: tuple[float, float]) -> Row:
        """L = (−sin θ, cos θ, −(m_x cos θ + m_z sin θ)) at the measured pitch θ."""
        theta = measurement[1]
        c, s = math.cos(theta), math.sin(theta)
        return -s, c, -(self.mount[0] * c + self.mount[1] * s)
