"""The task-function level of bottom following (the paper's sections 3-7), as task code.

Each class is a task's code: ``step(t, inputs)`` reads the altimeter ranges published by the
acquisition task (message ``ranges``) and the navigation state (device ``nav``), evaluates its
task function and returns the desired heave and pitch velocities by the control law (eq. 35)::

    {"e": e, "w_d": (w_d, q_d), "wd_dot": ẇ_d, "mode": ...}

ẇ_d, the low level's feed-forward (eq. 37), is −k_e (w + Ĵ⁻¹ ∂ê/∂t): the derivative of eq. 35
with Ĵ held constant and ė = Ĵ w + ∂e/∂t.

- ``ContourFollower``: two rays, contour following only (section 7.1-7.2, eq. 38-39).
- ``CostFunctionBottomFollower``: two contour rays and a front ray, merged through the cost
  function (section 4 and 7.3, eq. 18-19, 26, 48-49).
- ``SwitchingBottomFollower``: contour following that switches smoothly to a junction path when
  the front ray detects a slope break (section 5.2 and 7.2-7.3, eq. 25, 41-46, 51-52, CUSUM).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from .features import AltimeterFeature
from .taskfunction import (
    ContourFollowing,
    CusumDetector,
    JunctionPath,
    ObstacleAvoidance,
    TaskValue,
    _solve,
    control_law,
    cost_function_combination,
    switching_combination,
)

__all__ = ["ContourFollower", "CostFunctionBottomFollower", "SwitchingBottomFollower"]

DEG = math.pi / 180


#: default sensor positions (body frame, m): rear and front of the hull bottom, then the nose
DEFAULT_MOUNTS = ((-2.5, 0.5), (2.5, 0.5), (3.0, 0.3))


def _features(betas_deg: Sequence[float], mounts: Sequence[Sequence[float]] | None) -> list[AltimeterFeature]:
    mounts = mounts or DEFAULT_MOUNTS[: len(betas_deg)]
    return [AltimeterFeature(b * DEG, (float(m[0]), float(m[1]))) for b, m in zip(betas_deg, mounts)]


class _Base:
    def __init__(
        self,
        y_d: float,
        k_e: float = 0.3,
        k2: float = 1.0,
        u0: float = 3.0,
        ranges: str = "ranges",
        nav: str = "nav",
        w_max: float = 2.0,
        q_max: float = 10.0,
        feedforward: str = "difference",
        ff_filter: float = 0.3,
        setpoint: str = "setpoint",
    ):
        self.setpoint_key = setpoint
        self.ff_filter = float(ff_filter)
        self._ff = (0.0, 0.0)
        if feedforward not in ("difference", "model", "none"):
            raise ValueError("feedforward is 'difference' (of successive w_d), 'model' (-k_e (w + J^-1 de/dt)) or 'none'")
        self.feedforward = feedforward
        self._t_prev: float | None = None
        self.w_max = float(w_max)
        self.q_max = float(q_max) * DEG
        self.y_d = float(y_d)
        self.k_e = float(k_e)
        self.k2 = float(k2)
        self.u0 = float(u0)
        self.ranges_key = ranges
        self.nav_key = nav
        self.w_d: tuple[float, float] = (0.0, 0.0)

    def _output(self, task: TaskValue, nav: Any, mode: int = 0, t: float | None = None) -> dict[str, Any]:
        w, q = control_law(task, self.k_e)
        # the desired velocities are bounded (|w_d| <= w_max, |q_d| <= q_max): a range jump over
        # an edge must not ask the low level for tens of m/s
        w_d = (max(-self.w_max, min(self.w_max, w)), max(-self.q_max, min(self.q_max, q)))
        wd_dot = (0.0, 0.0)
        if self.feedforward == "difference" and t is not None and self._t_prev is not None and t > self._t_prev:
            dt = t - self._t_prev
            raw = ((w_d[0] - self.w_d[0]) / dt, (w_d[1] - self.w_d[1]) / dt)
            # first-order low-pass (time constant ff_filter): a noisy range must not become a
            # noisy acceleration demand
            a = dt / (dt + self.ff_filter) if self.ff_filter > 0 else 1.0
            wd_dot = (self._ff[0] + a * (raw[0] - self._ff[0]), self._ff[1] + a * (raw[1] - self._ff[1]))
            self._ff = wd_dot
        elif self.feedforward == "model" and isinstance(nav, dict):
            corr = _solve(task.J, task.dedt)
            wd_dot = (
                -self.k_e * (nav["w"] + corr[0]) if w_d[0] == w else 0.0,
                -self.k_e * (nav["q"] + corr[1]) if w_d[1] == q else 0.0,
            )
        self.w_d = w_d
        self._t_prev = t
        return self._record({"e": task.e, "w_d": w_d, "wd_dot": wd_dot, "mode": mode})

    def _hold(self) -> dict[str, Any]:
        return self._record({"e": (0.0, 0.0), "w_d": self.w_d, "wd_dot": (0.0, 0.0), "mode": -1})

    def _record(self, out: dict[str, Any]) -> dict[str, Any]:
        """The signals, and the same record as the ``setpoint`` message's payload."""
        return {**out, self.setpoint_key: dict(out)}

    def _ranges(self, inputs: dict[str, Any]) -> list[float | None]:
        msg = inputs.get(self.ranges_key)
        if isinstance(msg, dict):
            return list(msg.get("ranges", []))
        return list(msg or [])


class ContourFollower(_Base):
    """Contour following with two rays (``betas`` in degrees, ``use``: which ranges)."""

    def __init__(
        self,
        betas: Sequence[float] = (-10.0, 10.0),
        use: Sequence[int] = (0, 1),
        mounts: Sequence[Sequence[float]] | None = None,
        surge_feedforward: bool = False,
        **kw: Any,
    ):
        super().__init__(**kw)
        f = _features(betas, mounts)
        self.use = tuple(use)
        self.task = ContourFollowing((f[0], f[1]), self.y_d, self.k2, self.u0, surge_feedforward)

    def step(self, t: float, inputs: dict[str, Any]) -> dict[str, Any]:
        r = self._ranges(inputs)
        d = [r[i] if i < len(r) else None for i in self.use]
        if any(x is None for x in d):
            return self._hold()
        return self._output(self.task.value(d), inputs.get(self.nav_key), t=t)


class CostFunctionBottomFollower(_Base):
    """Rear/below rays for contour following and a front ray for obstacle avoidance, merged
    by the cost function (eq. 18-19); ``betas`` = (β1, β2, β3) degrees."""

    def __init__(
        self,
        betas: Sequence[float] = (-20.0, 10.0, 50.0),
        mounts: Sequence[Sequence[float]] | None = None,
        k1: float = 1.0,
        alpha: float = 0.5,
        delta_m: float | None = None,
        **kw: Any,
    ):
        super().__init__(**kw)
        f = _features(betas, mounts)
        self.contour = ContourFollowing((f[0], f[1]), self.y_d, self.k2, self.u0)
        dm = float(delta_m) if delta_m is not None else f[2].reference(self.y_d)
        self.obstacle = ObstacleAvoidance(f[2], dm, float(k1))
        self.alpha = float(alpha)
        self.front = f[2]
        self.rear = f[0]

    def step(self, t: float, inputs: dict[str, Any]) -> dict[str, Any]:
        r = self._ranges(inputs)
        if len(r) < 3 or r[0] is None or r[1] is None:
            return self._hold()
        front = r[2] if r[2] is not None else self.obstacle.delta_m * 10  # no echo: nothing ahead
        contour = self.contour.value(r[:2])
        obstacle = self.obstacle.value(front)
        l1 = self.rear.interaction(r[0])
        secondary = (r[0] - self.rear.reference(self.y_d), (l1[1], l1[2]))
        task = cost_function_combination(contour, obstacle, secondary, self.alpha)
        return self._output(task, inputs.get(self.nav_key), mode=1 if obstacle[0] else 0, t=t)


class SwitchingBottomFollower(_Base):
    """Contour following (rays 0, 1) with a front ray (index 2) watched by a CUSUM detector;
    on a detected slope break, a smooth switch (time constant ``tau`` s) to the junction path
    of radius R (eq. 41/51), and back once it is done (eq. 25, 45)."""

    def __init__(
        self,
        betas: Sequence[float] = (0.0, 0.0, 60.0),
        mounts: Sequence[Sequence[float]] | None = None,
        tau: float = 4.0,
        k: float = 0.3,
        drift: float = 1.0,
        threshold: float = 12.0,
        min_break: float = 10.0,
        front_max: float = 1000.0,
        arm_after: float = 20.0,
        abort: float = 0.5,
        **kw: Any,
    ):
        super().__init__(**kw)
        f = _features(betas, mounts)
        self.contour = ContourFollowing((f[0], f[1]), self.y_d, self.k2, self.u0)
        self.front = f[2]
        self.below = f[:2]
        self.tau = float(tau)
        self.k = float(k)
        self.min_break = float(min_break) * DEG
        self.detector = CusumDetector(float(drift), float(threshold))
        self.junction: JunctionPath | None = None
        self.t0 = 0.0
        self.front_max = float(front_max)
        self.arm_after = float(arm_after)  # no detection before the contour task has converged
        self.abort = float(abort)  # back to contour following if a ray's error exceeds abort * y_d

    def _predicted_front(self, r: Sequence[float]) -> float | None:
        """Front range if the bottom ran parallel to the body at the distance the lower rays
        see (their mean, projected on the body vertical): robust to noise on each ray."""
        h = sum(f.mount[1] + d * f.direction[1] for f, d in zip(self.below, r[:2])) / 2
        nz = self.front.direction[1]
        return (h - self.front.mount[1]) / nz if nz > 1e-6 else None

    def step(self, t: float, inputs: dict[str, Any]) -> dict[str, Any]:
        r = self._ranges(inputs)
        nav = inputs.get(self.nav_key)
        if len(r) < 3 or r[0] is None or r[1] is None or not isinstance(nav, dict):
            return self._hold()
        contour = self.contour.value(r[:2])
        if self.junction is None:
            pred = self._predicted_front(r)
            meas = r[2] if r[2] is not None else self.front_max
            if pred is not None and t >= self.arm_after:
                alarm, _ = self.detector.update(meas - pred)
                if alarm:
                    # the slope break, seen from the bottom point under the vehicle (the lower
                    # rays' mean footprint, on the body vertical) towards the front impact:
                    # the angle of that line to the body axis (positive: the bottom rises)
                    h = pred * self.front.direction[1] + self.front.mount[1]
                    nx, nz = self.front.direction
                    qx = self.front.mount[0] + meas * nx
                    qz = self.front.mount[1] + meas * nz
                    d_alpha = math.atan2(h - qz, qx) if qx > 0 else 0.0
                    if abs(d_alpha) >= self.min_break and abs(math.tan(d_alpha / 2)) > 1e-6:
                        d_alpha = max(-100 * DEG, min(100 * DEG, d_alpha))
                        R = JunctionPath.radius_for(self.y_d, self.front.beta, d_alpha)
                        self.junction = JunctionPath(nav["z"], nav["theta"], R, d_alpha, self.u0, self.k)
                        self.t0 = t
            return self._output(contour, nav, mode=0, t=t)
        j = self.junction
        u = t - self.t0
        if u <= j.duration and max(abs(x) for x in self.contour.error(r[:2])) > self.abort * self.y_d:
            self.t0 = t - j.duration  # the path no longer fits the bottom: switch back now
            u = j.duration
        path = j.value(u, nav["z"], nav["theta"])
        if u <= j.duration:
            task = switching_combination(contour, path, u, self.tau)  # into the junction
            mode = 1
        else:
            task = switching_combination(path, contour, u - j.duration, self.tau)  # back
            mode = 2
            if u - j.duration >= self.tau:
                self.junction = None
                self.detector.reset()
        return self._output(task, nav, mode=mode, t=t)
