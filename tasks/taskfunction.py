"""Task functions for sensor-based bottom following (the paper's sections 2-7), vertical plane.

The vehicle's surge is held at u0 by the low level; the task constrains heave and pitch, so the
controlled velocity is w = (w, q) and every task here yields a 2-vector e, its Jacobian J
(2x2, ∂e/∂r for the (w, q) motion) and ∂e/∂t (the part of ė not caused by (w, q)). The control
law (eq. 34-35) turns any of them into the desired velocity::

    w_d = Ĵ⁻¹ (−k_e e − ∂ê/∂t)

Pure Python on 2-vectors and 2x2 matrices: these run once per job on the simulated CPU.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from .features import Feature, Row, stack

__all__ = [
    "ContourFollowing",
    "CusumDetector",
    "JunctionPath",
    "ObstacleAvoidance",
    "TaskValue",
    "control_law",
    "cost_function_combination",
    "hybrid",
    "lam",
    "switching_combination",
]

Vec = tuple[float, float]
Mat = tuple[tuple[float, float], tuple[float, float]]


@dataclass(frozen=True)
class TaskValue:
    """A task's value e, Jacobian J over (w, q), and explicit time derivative ∂e/∂t."""

    e: Vec
    J: Mat
    dedt: Vec = (0.0, 0.0)


def _wq(row: Row) -> Vec:
    """The (w, q) part of an interaction row over (u, w, q)."""
    return row[1], row[2]


def _combine(cols: Sequence[Vec], v: Sequence[float]) -> Vec:
    """L v for the 2 x p matrix L of columns ``cols``."""
    return sum(c[0] * x for c, x in zip(cols, v)), sum(c[1] * x for c, x in zip(cols, v))


def _solve(J: Mat, b: Vec) -> Vec:
    (a, c), (d, f) = J
    det = a * f - c * d
    if abs(det) < 1e-12:
        raise ZeroDivisionError("singular task Jacobian")
    return ((f * b[0] - c * b[1]) / det, (-d * b[0] + a * b[1]) / det)


def control_law(task: TaskValue, k_e: float) -> Vec:
    """w_d = Ĵ⁻¹ (−k_e e − ∂ê/∂t) (eq. 35), the e-dynamics ė = −k_e e of eq. 34."""
    return _solve(task.J, (-k_e * task.e[0] - task.dedt[0], -k_e * task.e[1] - task.dedt[1]))


# ---------------------------------------------------------------------------- primary tasks


@dataclass(frozen=True)
class ContourFollowing:
    """Contour following on stacked features (eq. 17, 38-39): e_p = k2 (s − s*), one row per
    feature, each feature's signal, reference and interaction row its own (``Feature``).

    With two altimeter rays this is the paper's task: e_p = k2 (δ − y_d / cos β) and, as
    n = m = p = 2, the combination matrix and W are the identity (section 7.1), so e = e_p and
    J = k2 Lᵀ (the (w, q) columns of the stacked rows). Any two features do the same (a ray and
    a ``DepthFeature``, say). With p > 2 features, the combination matrix is C = W L with
    W = I₂ (eq. 8-9): e = L e_p and J = k2 L Lᵀ (L held constant, as the paper assumes), the
    least-squares combination of redundant sensors.

    ``surge_feedforward``: ∂e_p/∂t = k2 L_u u0, the share of the held surge u0 in ė_p.
    """

    features: Sequence[Feature]
    y_d: float
    k2: float = 1.0
    u0: float = 0.0
    surge_feedforward: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "features", tuple(self.features))
        if len(self.features) < 2:
            raise ValueError(f"contour following needs at least two features to constrain (w, q); got {len(self.features)}")

    def value(self, measurements: Sequence[Any]) -> TaskValue:
        """e, J and ∂e/∂t for the features' measurements (in the order of ``features``)."""
        errors, rows = stack(self.features, measurements, self.y_d)
        e = tuple(self.k2 * x for x in errors)
        J = tuple(tuple(self.k2 * x for x in _wq(r)) for r in rows)
        dedt = tuple(self.k2 * r[0] * self.u0 for r in rows) if self.surge_feedforward else (0.0,) * len(rows)
        if len(rows) == 2:
            return TaskValue(e, J, dedt)  # type: ignore[arg-type]
        # C = L (2 x p, the stacked (w, q) rows as columns): e = L e_p, J = L (k2 Lᵀ), ∂e/∂t = L ∂e_p/∂t
        cols = [_wq(r) for r in rows]
        Jm = tuple(tuple(sum(c[i] * j[k] for c, j in zip(cols, J)) for k in range(2)) for i in range(2))
        return TaskValue(_combine(cols, e), Jm, _combine(cols, dedt))  # type: ignore[arg-type]

    def error(self, measurements: Sequence[Any]) -> tuple[float, ...]:
        """s − s* per feature (for the secondary cost h_s and the junction's abort test)."""
        return tuple(stack(self.features, measurements, self.y_d)[0])


@dataclass(frozen=True)
class ObstacleAvoidance:
    """Obstacle avoidance on one front distance feature (eq. 16, 48): with δ its signal,
    e_p = −k1 (δ_m / δ − 1) for δ ≤ δ_m, 0 beyond. Returns (e_p, ∂e_p/∂δ, the feature's
    interaction row over (w, q))."""

    feature: Feature
    delta_m: float
    k1: float = 1.0

    def value(self, measurement: Any) -> tuple[float, float, Vec]:
        """(e_p, ∂e_p/∂δ, row over (w, q)) at the feature's ``measurement``."""
        delta = self.feature.signal(measurement)
        row = _wq(self.feature.interaction(measurement))
        if delta > self.delta_m:
            return 0.0, 0.0, row
        # the repulsion is bounded at 20 δ_m / δ_m: a noisy echo near zero must not blow up e
        d = max(delta, 0.05 * self.delta_m)
        return -self.k1 * (self.delta_m / d - 1.0), self.k1 * self.delta_m / (d * d), row


def hybrid(W_row: Vec, primary: float, gradient: Vec, alpha: float) -> Vec:
    """The hybrid task e = W⁺ W L e_p + α (I − W⁺ W) g_s (eq. 5, 26) for a 1-row W = L1ᵀ:
    the primary task along L1, the secondary cost's gradient in the rest of the space."""
    n2 = W_row[0] ** 2 + W_row[1] ** 2
    if n2 < 1e-18:
        return alpha * gradient[0], alpha * gradient[1]
    # W⁺ W = l lᵀ / |l|², projection on the row
    proj_g = (W_row[0] * gradient[0] + W_row[1] * gradient[1]) / n2
    g_perp = (gradient[0] - proj_g * W_row[0], gradient[1] - proj_g * W_row[1])
    return W_row[0] * primary + alpha * g_perp[0], W_row[1] * primary + alpha * g_perp[1]


def cost_function_combination(
    contour: TaskValue, obstacle: tuple[float, float, Vec], secondary: tuple[float, Vec], alpha: float
) -> TaskValue:
    """Obstacle avoidance and contour following merged through the cost
    J = ½ (e¹ᵀ e¹ + e²ᵀ e²) (eq. 18); e = ∂J/∂r = J¹ᵀ e¹ + J²ᵀ e² (eq. 19), with the hybrid
    obstacle task e¹ of section 7.3 (W1 = L1ᵀ, secondary cost h_s = ½ (δ1 − δ1*)², eq. 26) and
    e² the contour-following task. The Jacobian is the Gauss-Newton part of the Hessian
    (eq. 20 without the Ψ terms), positive definite along the ideal trajectory.
    """
    ep1, dep1, l3 = obstacle
    err1, l1 = secondary
    g_s = (err1 * l1[0], err1 * l1[1])
    e1 = hybrid(l3, ep1, g_s, alpha)
    # Jacobian of e¹: dep1 · l3 l3ᵀ along l3 (W⁺W L1 ∂e_p/∂r) + α (I − P) l1 l1ᵀ
    n2 = l3[0] ** 2 + l3[1] ** 2
    P = ((l3[0] * l3[0] / n2, l3[0] * l3[1] / n2), (l3[1] * l3[0] / n2, l3[1] * l3[1] / n2)) if n2 > 1e-18 else ((0.0, 0.0), (0.0, 0.0))
    IP = ((1 - P[0][0], -P[0][1]), (-P[1][0], 1 - P[1][1]))
    L11 = ((l1[0] * l1[0], l1[0] * l1[1]), (l1[1] * l1[0], l1[1] * l1[1]))
    A = tuple(tuple(dep1 * l3[i] * l3[j] + alpha * sum(IP[i][k] * L11[k][j] for k in range(2)) for j in range(2)) for i in range(2))
    J2 = contour.J
    # e = A ᵀ e¹ + J2ᵀ e² ; Jacobian ≈ Aᵀ A + J2ᵀ J2
    e = tuple(sum(A[k][i] * e1[k] for k in range(2)) + sum(J2[k][i] * contour.e[k] for k in range(2)) for i in range(2))
    Jm = tuple(tuple(sum(A[k][i] * A[k][j] + J2[k][i] * J2[k][j] for k in range(2)) for j in range(2)) for i in range(2))
    dedt = tuple(sum(J2[k][i] * contour.dedt[k] for k in range(2)) for i in range(2))
    return TaskValue(e, Jm, dedt)  # type: ignore[arg-type]


# ---------------------------------------------------------------------------- switching


def lam(u: float, tau: float) -> float:
    """λ(u) = 1 − u³/τ³ on [0, τ] (eq. 22): 1 before the switch, 0 after it."""
    if u <= 0:
        return 1.0
    if u >= tau:
        return 0.0
    return 1.0 - (u / tau) ** 3


def dlam(u: float, tau: float) -> float:
    """dλ/du."""
    if u <= 0 or u >= tau:
        return 0.0
    return -3.0 * u * u / tau**3


def switching_combination(a: TaskValue, b: TaskValue, u: float, tau: float) -> TaskValue:
    """e = λ(u) e¹ + (1 − λ(u)) e² (eq. 21, 25, 45) with J = λ J¹ + (1 − λ) J² (eq. 27) and the
    switch's own contribution λ̇ (e¹ − e²) to ∂e/∂t."""
    L = lam(u, tau)
    dL = dlam(u, tau)
    e = tuple(L * x + (1 - L) * y for x, y in zip(a.e, b.e))
    J = tuple(tuple(L * a.J[i][j] + (1 - L) * b.J[i][j] for j in range(2)) for i in range(2))
    dedt = tuple(L * x + (1 - L) * y + dL * (ea - eb) for x, y, ea, eb in zip(a.dedt, b.dedt, a.e, b.e))
    return TaskValue(e, J, dedt)  # type: ignore[arg-type]


@dataclass(frozen=True)
class JunctionPath:
    """The circular junction path over an edge or a corner (eq. 41-44, 51-52).

    Radius R = y_d (tan β / tan(Δα/2) − 1) (eq. 41: R < 0 for an edge, Δα < 0; eq. 51: R > 0
    for a corner), followed at u0 from the detection point A for T = |R| |Δα| / u0. The task
    e² = k (z − z*(t), θ − θ*(t)) (eq. 44) with θ*(t) = θ_A + u0 t / R and the depth of the
    circle through A tangent to the heading θ_A:
    z*(t) = z_A − R (cos θ_A − cos θ*(t)) (the paper's z_A − R (1 − cos θ*) for θ_A = 0).
    """

    z_a: float
    theta_a: float
    radius: float
    d_alpha: float
    u0: float
    k: float = 1.0

    @staticmethod
    def radius_for(y_d: float, beta: float, d_alpha: float) -> float:
        """R of eq. 41 / 51."""
        return y_d * (math.tan(beta) / math.tan(d_alpha / 2) - 1.0)

    @property
    def duration(self) -> float:
        return abs(self.radius * self.d_alpha) / self.u0

    def value(self, t: float, z: float, theta: float) -> TaskValue:
        tt = min(max(t, 0.0), self.duration)
        th_star = self.theta_a + self.u0 * tt / self.radius
        z_star = self.z_a - self.radius * (math.cos(self.theta_a) - math.cos(th_star))
        moving = 0.0 <= t <= self.duration
        zdot_star = -self.u0 * math.sin(th_star) if moving else 0.0
        thdot_star = self.u0 / self.radius if moving else 0.0
        e = (self.k * (z - z_star), self.k * (theta - th_star))
        # ż = −u sin θ + w cos θ, θ̇ = q: J over (w, q) and the surge's share in ∂e/∂t
        J = ((self.k * math.cos(theta), 0.0), (0.0, self.k))
        dedt = (self.k * (-self.u0 * math.sin(theta) - zdot_star), -self.k * thdot_star)
        return TaskValue(e, J, dedt)


class CusumDetector:
    """Two-sided Cumulative-Sum jump detector (remark after eq. 46) on a residual r_k:
    g⁺ = max(0, g⁺ + r − ν), g⁻ = max(0, g⁻ − r − ν), alarm when either exceeds h. The sample
    at which the alarming sum last left zero estimates the change time."""

    def __init__(self, drift: float, threshold: float):
        self.drift = drift
        self.threshold = threshold
        self.reset()

    def update(self, r: float) -> tuple[int, int]:
        """(+1 upward jump, −1 downward jump or 0; samples since the estimated change)."""
        self.n += 1
        self.g_pos = max(0.0, self.g_pos + r - self.drift)
        self.g_neg = max(0.0, self.g_neg - r - self.drift)
        if self.g_pos == 0.0:
            self.zero_pos = self.n
        if self.g_neg == 0.0:
            self.zero_neg = self.n
        if self.g_pos > self.threshold:
            back = self.n - self.zero_pos
            self.reset()
            return 1, back
        if self.g_neg > self.threshold:
            back = self.n - self.zero_neg
            self.reset()
            return -1, back
        return 0, 0

    def reset(self) -> None:
        self.g_pos = self.g_neg = 0.0
        self.n = self.zero_pos = self.zero_neg = 0
