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
    "LAMBDA_SHAPES",
    "ContourFollowing",
    "CusumDetector",
    "DedtEstimator",
    "JunctionPath",
    "Line",
    "ObstacleAvoidance",
    "TaskValue",
    "control_law",
    "cost_function_combination",
    "hybrid",
    "intersect",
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
        k2 = self.k2
        e = tuple([k2 * x for x in errors])
        J = tuple([(k2 * r[1], k2 * r[2]) for r in rows])
        dedt = tuple([k2 * r[0] * self.u0 for r in rows]) if self.surge_feedforward else (0.0,) * len(rows)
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
    a0, a1 = l3
    b0, b1 = l1
    n2 = a0**2 + a1**2
    if n2 > 1e-18:
        P00, P01, P10, P11 = a0 * a0 / n2, a0 * a1 / n2, a1 * a0 / n2, a1 * a1 / n2
    else:
        P00 = P01 = P10 = P11 = 0.0
    I00, I01, I10, I11 = 1 - P00, -P01, -P10, 1 - P11
    L00, L01, L10, L11 = b0 * b0, b0 * b1, b1 * b0, b1 * b1
    # A = dep1 l3 l3ᵀ + α (I − P) L11; each sum over k written out as Python's sum() adds,
    # from 0.0: (0.0 + x0) + x1, so that the floats are the same as with sum()
    A00 = dep1 * a0 * a0 + alpha * (0.0 + I00 * L00 + I01 * L10)
    A01 = dep1 * a0 * a1 + alpha * (0.0 + I00 * L01 + I01 * L11)
    A10 = dep1 * a1 * a0 + alpha * (0.0 + I10 * L00 + I11 * L10)
    A11 = dep1 * a1 * a1 + alpha * (0.0 + I10 * L01 + I11 * L11)
    (J00, J01), (J10, J11) = contour.J
    c0, c1 = contour.e
    d0, d1 = contour.dedt
    f0, f1 = e1
    # e = A ᵀ e¹ + J2ᵀ e² ; Jacobian ≈ Aᵀ A + J2ᵀ J2
    e = (
        (0.0 + A00 * f0 + A10 * f1) + (0.0 + J00 * c0 + J10 * c1),
        (0.0 + A01 * f0 + A11 * f1) + (0.0 + J01 * c0 + J11 * c1),
    )
    Jm = (
        (0.0 + (A00 * A00 + J00 * J00) + (A10 * A10 + J10 * J10), 0.0 + (A00 * A01 + J00 * J01) + (A10 * A11 + J10 * J11)),
        (0.0 + (A01 * A00 + J01 * J00) + (A11 * A10 + J11 * J10), 0.0 + (A01 * A01 + J01 * J01) + (A11 * A11 + J11 * J11)),
    )
    dedt = (0.0 + J00 * d0 + J10 * d1, 0.0 + J01 * d0 + J11 * d1)
    return TaskValue(e, Jm, dedt)  # type: ignore[arg-type]


# ---------------------------------------------------------------------------- switching


#: the shapes of the switching function λ: ``cubic`` is the paper's example (eq. 22), whose slope
#: jumps from −3/τ to 0 at u = τ; ``quintic`` is 1 − (10 s³ − 15 s⁴ + 6 s⁵), s = u/τ, the C²
#: function on the whole time axis that section 5.1 asks for (λ', λ'' are 0 at both ends)
LAMBDA_SHAPES = ("cubic", "quintic")


def lam(u: float, tau: float, shape: str = "cubic") -> float:
    """λ(u), decreasing from λ(0) = 1 to λ(τ) = 0 (section 5.1): 1 − u³/τ³ for ``cubic``
    (eq. 22), 1 − (10 s³ − 15 s⁴ + 6 s⁵), s = u/τ, for ``quintic``."""
    if u <= 0:
        return 1.0
    if u >= tau:
        return 0.0
    s = u / tau
    if shape == "quintic":
        return 1.0 - s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)
    return 1.0 - s**3


def dlam(u: float, tau: float, shape: str = "cubic") -> float:
    """dλ/du for the shape of ``lam``."""
    if u <= 0 or u >= tau:
        return 0.0
    s = u / tau
    if shape == "quintic":
        return -30.0 * s * s * (1.0 - s) ** 2 / tau
    return -3.0 * s * s / tau


def switching_combination(a: TaskValue, b: TaskValue, u: float, tau: float, shape: str = "cubic") -> TaskValue:
    """e = λ(u) e¹ + (1 − λ(u)) e² (eq. 21, 25, 45) with J = λ J¹ + (1 − λ) J² (eq. 27) and the
    switch's own contribution λ̇ (e¹ − e²) to ∂e/∂t."""
    L = lam(u, tau, shape)
    dL = dlam(u, tau, shape)
    e = tuple(L * x + (1 - L) * y for x, y in zip(a.e, b.e))
    J = tuple(tuple(L * a.J[i][j] + (1 - L) * b.J[i][j] for j in range(2)) for i in range(2))
    dedt = tuple(L * x + (1 - L) * y + dL * (ea - eb) for x, y, ea, eb in zip(a.dedt, b.dedt, a.e, b.e))
    return TaskValue(e, J, dedt)  # type: ignore[arg-type]


@dataclass(frozen=True)
class JunctionPath:
    """The circular junction path over an edge or a corner (eq. 41-44, 51-52).

    Radius R = y_d (tan β / tan(Δα/2) − 1) (eq. 41: R < 0 for an edge, Δα < 0; eq. 51: R > 0
    for a corner), followed at u0 from the point A for T = |R| |Δα| / u0 (the arc A-A' of
    Figs. 10 and 14). The task e² = k (z*(t) − z, θ − θ*(t)) (eq. 44, its depth error taken as
    the vehicle's height above the reference in our z-down frame: see ``value``) with
    θ*(t) = θ_A + u0 t / R and the depth of the circle through A tangent to the heading θ_A:
    z*(t) = z_A − R (cos θ_A − cos θ*(t)) (the paper's z_A − R (1 − cos θ*) for θ_A = 0).
    Before A (t < 0) and after A' (t > T) the reference runs on along the arc's tangents, so that
    a switch centred on A or A' (u = t − t0 + τ/2, section 5.1) blends into a path that keeps
    moving with the vehicle. ``x_a``, the abscissa of A, places the path in the world for
    planning (``pose``); the task itself constrains only z and θ (the surge is held at u0).
    """

    z_a: float
    theta_a: float
    radius: float
    d_alpha: float
    u0: float
    k: float = 1.0
    x_a: float = 0.0

    @staticmethod
    def radius_for(y_d: float, beta: float, d_alpha: float) -> float:
        """R of eq. 41 / 51: the arc tangent to both y_d offset lines of the break that starts
        where the break is seen under the angle β (from the vertical at altitude y_d)."""
        return y_d * (math.tan(beta) / math.tan(d_alpha / 2) - 1.0)

    @staticmethod
    def start_distance(y_d: float, radius: float, d_alpha: float) -> float:
        """How far before the break (along the first offset line) the arc of ``radius`` starts:
        (y_d + R) tan(Δα/2), i.e. y_d tan β for the R of eq. 41 / 51 (negative: after it)."""
        return (y_d + radius) * math.tan(d_alpha / 2)

    @staticmethod
    def tangent_radius(x_a: float, z_a: float, theta_a: float, after: Line, h: float) -> float:
        """The radius of the arc that starts at (x_a, z_a) with the heading θ_A and ends tangent
        to the line at height h above ``after`` (its heading then ``after.alpha``). The arc's
        centre is C = A + R ν(θ_A), ν(θ) = (−sin θ, −cos θ) the normal towards the inside of a
        nose-up turn, and its end C − R ν(α') is at height h above ``after``, whose normal is
        ν(α'): height(A) + R (cos(θ_A − α') − 1) = h. For A on the first offset line at
        (h + R) tan(Δα/2) before the break this is the R of eq. 41 / 51 again."""
        c = math.cos(theta_a - after.alpha) - 1.0
        if abs(c) < 1e-12:
            return math.inf
        return (h - after.height(x_a, z_a)) / c

    @property
    def duration(self) -> float:
        """T = |R| |Δα| / u0, the time from A to A'."""
        return abs(self.radius * self.d_alpha) / self.u0

    def pose(self, t: float) -> tuple[float, float, float]:
        """(x*, z*, θ*) at time t from A: on the arc, x* = x_A + R (sin θ* − sin θ_A), and on its
        tangents before A and after A'."""
        T = self.duration
        tt = min(max(t, 0.0), T)
        th = self.theta_a + self.u0 * tt / self.radius
        x = self.x_a + self.radius * (math.sin(th) - math.sin(self.theta_a))
        z = self.z_a - self.radius * (math.cos(self.theta_a) - math.cos(th))
        rest = self.u0 * (t - tt)
        return x + rest * math.cos(th), z - rest * math.sin(th), th

    def reference(self, t: float) -> tuple[float, float, float, float]:
        """(z*, θ*, ż*, θ̇*) at time t from A (tangent lines before A and after A')."""
        T = self.duration
        tt = min(max(t, 0.0), T)
        th_star = self.theta_a + self.u0 * tt / self.radius
        z_star = self.z_a - self.radius * (math.cos(self.theta_a) - math.cos(th_star))
        zdot_star = -self.u0 * math.sin(th_star)
        # on the tangent lines: straight at the end heading, at u0
        z_star += zdot_star * (t - tt)
        thdot_star = self.u0 / self.radius if 0.0 <= t <= T else 0.0
        return z_star, th_star, zdot_star, thdot_star

    def value(self, t: float, z: float, theta: float) -> TaskValue:
        """e², its Jacobian over (w, q) and ∂e²/∂t at time t from A, vehicle depth z (down),
        pitch θ.

        The depth error is taken as z* − z, the height of the vehicle above its reference: the
        sign of the contour task's δ − δ* (the vehicle too high), so that both tasks of the
        switch (eq. 45) have Jacobians of the same orientation (e¹ ≈ A e² with A of positive
        determinant and eigenvalues of positive real part). With z − z* instead, the blended
        Jacobian λ J¹ + (1 − λ) J² changes the sign of its determinant during every switch: it
        is singular for some λ, and the control law (eq. 35) asks for unbounded velocities there.
        """
        z_star, th_star, zdot_star, thdot_star = self.reference(t)
        e = (self.k * (z_star - z), self.k * (theta - th_star))
        # ż = −u sin θ + w cos θ, θ̇ = q: J over (w, q) and the surge's share in ∂e/∂t
        J = ((-self.k * math.cos(theta), 0.0), (0.0, self.k))
        dedt = (self.k * (zdot_star + self.u0 * math.sin(theta)), -self.k * thdot_star)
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


# ---------------------------------------------------------------------------- estimation


class DedtEstimator:
    """The estimate ∂ê/∂t of eq. 35, after Santos & Chaumette (1992): the part of the measured
    ė that the vehicle's own motion does not explain, ∂e/∂t = ė − Ĵ w, tracked by a Kalman
    filter per component of e on the state (e, ∂e/∂t), a constant-velocity model driven by the
    known input Ĵ w (w = the measured heave and pitch rates)::

        e(k+1) = e(k) + Δt (Ĵ w(k) + d(k)),   d(k+1) = d(k) + ν(k),   y(k) = e(k) + ε(k)

    For a contour-following task, d is the bottom's motion in the sensor frame: the range change
    the held surge causes over a slope or a curve. ``noise`` is the standard deviation of ε (the
    task's noise: k2 times the range noise), ``accel`` the intensity of ν (how fast ∂e/∂t may
    change, units of e per s² per √Hz). A measurement further than ``gate`` standard deviations of
    the innovation from its prediction (a range that jumps at an edge) restarts the filter on it,
    with ∂e/∂t = 0.
    """

    def __init__(self, noise: float = 2.0, accel: float = 0.5, gate: float = 5.0):
        self.noise = float(noise)
        self.accel = float(accel)
        self.gate = float(gate)
        self.reset()

    def reset(self) -> None:
        """Forget the state: the next update starts again from its measurement."""
        self.t: float | None = None
        self.x: list[list[float]] = []  # per component: [e, d]
        self.P: list[list[float]] = []  # per component: [p_ee, p_ed, p_dd]

    def update(self, t: float, e: Sequence[float], Jw: Sequence[float]) -> Vec:
        """Take the task's value ``e`` at time ``t`` and ``Jw`` = Ĵ w, its rate due to the vehicle's
        measured motion; return the estimate of ∂e/∂t."""
        r = self.noise**2
        if self.t is None or len(self.x) != len(e) or t <= self.t:
            if self.t is None or len(self.x) != len(e):
                self.x = [[float(v), 0.0] for v in e]
                self.P = [[r, 0.0, 1.0] for _ in e]
                self.t = t
            return tuple(x[1] for x in self.x)  # type: ignore[return-value]
        dt = t - self.t
        self.t = t
        q = self.accel**2
        for i, y in enumerate(e):
            x, P = self.x[i], self.P[i]
            # predict
            e_p = x[0] + dt * (Jw[i] + x[1])
            d_p = x[1]
            pee = P[0] + 2 * dt * P[1] + dt * dt * P[2] + q * dt**3 / 3
            ped = P[1] + dt * P[2] + q * dt * dt / 2
            pdd = P[2] + q * dt
            innov = y - e_p
            s = pee + r
            if innov * innov > self.gate**2 * s:
                self.x[i] = [float(y), 0.0]
                self.P[i] = [r, 0.0, 1.0]
                continue
            ke, kd = pee / s, ped / s
            self.x[i] = [e_p + ke * innov, d_p + kd * innov]
            self.P[i] = [(1 - ke) * pee, (1 - ke) * ped, pdd - kd * ped]
        return tuple(x[1] for x in self.x)  # type: ignore[return-value]


@dataclass
class Line:
    """A straight run of the bottom in the world frame (x forward, z down): a point and the
    elevation angle α (positive: the bottom rises ahead), direction (cos α, −sin α)."""

    x: float
    z: float
    alpha: float

    @property
    def direction(self) -> Vec:
        return math.cos(self.alpha), -math.sin(self.alpha)

    @property
    def normal(self) -> Vec:
        """The unit normal towards the water, (−sin α, −cos α)."""
        return -math.sin(self.alpha), -math.cos(self.alpha)

    def along(self, x: float, z: float) -> float:
        """The coordinate of (x, z) along the line from its point."""
        d = self.direction
        return (x - self.x) * d[0] + (z - self.z) * d[1]

    def height(self, x: float, z: float) -> float:
        """The signed distance of (x, z) above the line (towards the water)."""
        n = self.normal
        return (x - self.x) * n[0] + (z - self.z) * n[1]

    def ray_range(self, px: float, pz: float, dx: float, dz: float) -> float | None:
        """The range along the unit ray (dx, dz) from (px, pz) to the line; None if the ray runs
        away from it."""
        n = self.normal
        den = dx * n[0] + dz * n[1]
        if den >= -1e-9:
            return None
        return self.height(px, pz) / -den


def intersect(a: Line, b: Line) -> tuple[float, float] | None:
    """The point where two lines cross (None if parallel)."""
    da, db = a.direction, b.direction
    den = da[0] * db[1] - da[1] * db[0]
    if abs(den) < 1e-9:
        return None
    s = ((b.x - a.x) * db[1] - (b.z - a.z) * db[0]) / den
    return a.x + s * da[0], a.z + s * da[1]
