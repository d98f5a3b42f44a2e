"""Sensor features and their interaction matrices, in the vertical plane.

A *feature* gives the sensory signal s, its reference s* and its interaction matrix: the row L
such that ṡ = L · (u, w, q) for the vehicle's velocity screw at its origin O (body frame: x
forward, z down; u surge, w heave, q pitch rate, nose up positive) — the paper's
ṡ = Lᵀ T_ST (eq. 3). Tasks (``tasks.taskfunction``) combine features; a new sensor type only needs
a new feature class.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["AltimeterFeature"]


@dataclass(frozen=True)
class AltimeterFeature:
    """An acoustic altimeter ray: signal δ, the range along the ray.

    ``beta`` is the ray's angle from the body vertical (positive forward), ``mount`` the sensor's
    position (x, z) in the body frame. The ray direction is n = (sin β, cos β).
    """

    beta: float
    mount: tuple[float, float] = (0.0, 0.5)

    @property
    def direction(self) -> tuple[float, float]:
        return math.sin(self.beta), math.cos(self.beta)

    def reference(self, y_d: float) -> float:
        """δ* = y_d / cos β (eq. 38): the range seen on a flat bottom at altitude y_d."""
        return y_d / math.cos(self.beta)

    def interaction(self, delta: float) -> tuple[float, float, float]:
        """The approximated interaction screw (eq. 14-15), as the row over (u, w, q).

        With the null-beam model and n_t ≈ −n (the bottom seen normal to the ray), L at O is
        u_j = n_t and H_j(O) = OP_j ∧ u_j, P_j = S_j + δ n the impact point, so
        δ̇ = ⟨n_t, V(O)⟩ + ⟨ω, OP_j ∧ n_t⟩ = −n_x u − n_z w + (P_x n_z − P_z n_x) q.
        """
        nx, nz = self.direction
        px = self.mount[0] + delta * nx
        pz = self.mount[1] + delta * nz
        return -nx, -nz, px * nz - pz * nx

    def interaction_exact(self, delta: float, normal: tuple[float, float]) -> tuple[float, float, float]:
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
