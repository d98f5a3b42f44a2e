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
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

from .features import AltimeterFeature
from .taskfunction import (
    LAMBDA_SHAPES,
    ContourFollowing,
    DedtEstimator,
    JunctionPath,
    ObstacleAvoidance,
    SlopeBreak,
    SlopeTracker,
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


@dataclass
class _Junction:
    """A junction path planned for a located break: its path, the time the vehicle passes A,
    and the break (an edge's Δα may be completed later)."""

    path: JunctionPath
    t_a: float
    brk: SlopeBreak

    @property
    def t_end(self) -> float:
        return self.t_a + self.path.duration


class SwitchingBottomFollower(_Base):
    """Contour following (rays 0, 1) that switches smoothly (eq. 25, 45) to a junction path
    (eq. 41-44, 51-52) over each slope break the front ray (index 2) locates, and back.

    The front ray's impacts, placed in the world frame from the navigation, are watched by a
    ``SlopeTracker`` (CUSUM, ``drift`` / ``threshold`` in metres of range): it gives the break
    point B and Δα from the lines of the bottom before and after it. A break smaller than
    ``min_break`` (deg) is left to contour following. Otherwise the junction is the arc tangent
    to the two offset lines of the break at the origin's height h = y_d + (the lower rays'
    mount depth), of radius

    - an edge (Δα < 0): R = h (tan β2 / tan(Δα/2) − 1) (eq. 41), so −h for β2 = 0: the arc of
      radius h around the edge, from the point A above it;
    - a corner (Δα > 0): R = h (tan β3 / tan(Δα/2) − 1) (eq. 51), the arc that starts where the
      front ray saw the corner; with ``corner_radius: bounded`` (the default) R is at most the
      radius whose arc stays within half the tube ``tube`` (Δy_d) of the offset path, eq. 46:
      R (1 − cos(Δα/2)) ≤ Δy_d / 2, and the arc starts later, at its own A, (h + R) tan(Δα/2)
      before the corner;

    never tighter than u0 / (``rate_margin`` q_max). The vehicle flies the arc from A to A' for
    T = |R| |Δα| / u0 (eq. 44 with the A of the located break, not the vehicle's state there),
    each switch centred on A and A' (u = t − t0 + τ/2, section 5.1) over ``tau`` seconds with λ
    of shape ``lam`` (``quintic``, C² everywhere, or the paper's ``cubic`` eq. 22). An edge whose
    far side the front ray does not see yet starts its arc with Δα at the least value the ray's
    elevation allows and gets its T when the ray finds the bottom again.

    ``dedt: estimate`` (the default) feeds the contour task's ∂ê/∂t from a ``DedtEstimator``
    (eq. 35, Santos & Chaumette 1992); ``none`` leaves it at zero.
    """

    def __init__(
        self,
        betas: Sequence[float] = (0.0, 0.0, 60.0),
        mounts: Sequence[Sequence[float]] | None = None,
        tau: float = 4.0,
        k: float = 0.3,
        drift: float = 3.0,
        threshold: float = 20.0,
        min_break: float = 15.0,
        tube: float | None = None,
        corner_radius: str = "bounded",
        rate_margin: float = 0.6,
        lam: str = "quintic",
        arm_after: float = 10.0,
        max_edge: float = 45.0,
        max_corner: float = 45.0,
        dedt: str = "estimate",
        dedt_noise: float = 2.0,
        dedt_accel: float = 0.5,
        range_age: float = 0.3,
        max_slope: float = 70.0,
        **kw: Any,
    ):
        super().__init__(**kw)
        if corner_radius not in ("bounded", "paper"):
            raise ValueError("corner_radius is 'bounded' (eq. 51 within the tube of eq. 46) or 'paper' (eq. 51)")
        if lam not in LAMBDA_SHAPES:
            raise ValueError(f"lam is one of {', '.join(LAMBDA_SHAPES)}")
        if dedt not in ("estimate", "none"):
            raise ValueError("dedt is 'estimate' (Kalman, after Santos & Chaumette 1992) or 'none'")
        if not 0 < rate_margin <= 1:
            raise ValueError("rate_margin must be within (0, 1]")
        f = _features(betas, mounts)
        self.contour = ContourFollowing((f[0], f[1]), self.y_d, self.k2, self.u0)
        self.front = f[2]
        self.below = f[:2]
        self.tau = float(tau)
        self.k = float(k)
        self.min_break = float(min_break) * DEG
        self.tube = float(tube) if tube is not None else 0.2 * self.y_d
        self.corner_radius = corner_radius
        self.lam = lam
        self.arm_after = float(arm_after)
        self.max_edge = float(max_edge) * DEG
        self.max_corner = float(max_corner) * DEG
        self.h = self.y_d + sum(m.mount[1] for m in self.below) / 2
        self.r_min = self.u0 / (float(rate_margin) * self.q_max)
        self.tracker = SlopeTracker(float(drift), float(threshold), max_slope=float(max_slope))
        self.dedt = DedtEstimator(self.k2 * float(dedt_noise), float(dedt_accel)) if dedt == "estimate" else None
        self.planned: list[_Junction] = []
        self.active: _Junction | None = None
        self.prev: _Junction | str | None = "none"  # the task switched away from ("none": no switch yet)
        self.t_switch = -math.inf
        self.range_age = float(range_age)
        self.poses: deque[tuple[float, float, float, float]] = deque()

    # ------------------------------------------------------------------ checks

    @staticmethod
    def param_warnings(params: dict[str, Any]) -> list[str]:
        """The paper's constraints on the sensors and the junction that ``params`` break, for the
        breaks the follower is meant for (``max_edge``, ``max_corner``, deg, default ±45 deg, the
        operational range of sections 7.2-7.3): eq. 40 (β2 ≥ Δα/2, the edge seen by S2 before the
        junction), eq. 47 (β3 ≥ Δα/2, the corner seen by S3 before it) and eq. 46 (the junction
        inside the tube)."""
        out: list[str] = []
        try:
            betas = [float(b) for b in params.get("betas", (0.0, 0.0, 60.0))]
            y_d = float(params["y_d"])
            edge = float(params.get("max_edge", 45.0))
            corner = float(params.get("max_corner", 45.0))
            tube = float(params.get("tube", 0.2 * y_d))
            mode = params.get("corner_radius", "bounded")
            u0 = float(params.get("u0", 3.0))
            q_max = float(params.get("q_max", 10.0)) * DEG
            margin = float(params.get("rate_margin", 0.6))
        except (KeyError, TypeError, ValueError, IndexError):
            return out  # the constructor reports malformed params
        if len(betas) < 3:
            return out
        b2, b3 = betas[1], betas[2]
        if b2 < -edge / 2:
            out.append(
                f"eq. 40: beta2 = {b2:g} deg < Delta_alpha / 2 = {-edge / 2:g} deg for an edge of -{edge:g} deg: S2 sees the edge only after the junction should have started"
            )
        if b3 < corner / 2:
            out.append(
                f"eq. 47: beta3 = {b3:g} deg < Delta_alpha / 2 = {corner / 2:g} deg for a corner of {corner:g} deg: S3 sees the corner only after the junction should have started (eq. 51 gives R <= 0)"
            )
        elif corner > 0 and mode == "paper":
            R = JunctionPath.radius_for(y_d, b3 * DEG, corner * DEG)
            dev = R * (1 - math.cos(corner * DEG / 2))
            if dev >= tube:
                out.append(
                    f"eq. 46: the corner junction of eq. 51 (R = {R:.0f} m for beta3 = {b3:g} deg, a corner of {corner:g} deg) leaves the offset path by R (1 - cos(Delta_alpha/2)) = {dev:.1f} m >= the tube {tube:g} m"
                )
        if corner > 0 and q_max > 0 and margin > 0:
            r_min = u0 / (margin * q_max)
            dev = r_min * (1 - math.cos(corner * DEG / 2))
            if dev >= tube:
                out.append(
                    f"eq. 46: the tightest junction the pitch rate allows (R = {r_min:.0f} m at {margin:g} q_max) leaves the offset path of a corner of {corner:g} deg by {dev:.1f} m >= the tube {tube:g} m"
                )
        if edge > 0 and abs(math.tan(edge * DEG / 2)) > 1e-9:
            R = JunctionPath.radius_for(y_d, b2 * DEG, -edge * DEG)
            dev = abs(R) * (1 - math.cos(edge * DEG / 2))
            if dev >= tube:
                out.append(
                    f"eq. 46: the edge junction of eq. 41 (R = {R:.0f} m for beta2 = {b2:g} deg, an edge of -{edge:g} deg) gives |R| (1 - cos(Delta_alpha/2)) = {dev:.1f} m >= the tube {tube:g} m"
                )
        return out

    # ------------------------------------------------------------------ planning

    def _radius(self, d_alpha: float) -> float:
        """R for a break Δα, by eq. 41 (edges, β2) or eq. 51 (corners, β3, bounded by eq. 46)."""
        h = self.h
        if d_alpha < 0:
            R = JunctionPath.radius_for(h, self.below[1].beta, d_alpha)
            return -max(abs(R), self.r_min) if R < 0 else -self.r_min
        R = JunctionPath.radius_for(h, self.front.beta, d_alpha)
        if R <= 0:
            R = self.r_min  # eq. 47 fails: the corner was seen late; turn as tight as allowed
        if self.corner_radius == "bounded":
            R = min(R, 0.5 * self.tube / max(1e-9, 1 - math.cos(d_alpha / 2)))
        return max(R, self.r_min)

    def _plan(self, t: float, brk: SlopeBreak, x: float, z: float) -> _Junction | None:
        """The junction over ``brk`` for a vehicle at (x, z), or None when there is none to fly."""
        d_alpha = brk.d_alpha if brk.d_alpha is not None else brk.bound
        if abs(d_alpha) < self.min_break or abs(d_alpha) > 110 * DEG:
            return None
        line = brk.before
        h = self.h
        n, d = line.normal, line.direction
        s_b = line.along(brk.x, brk.z)  # the break along the line before it
        s_v = line.along(x, z)
        if s_b - s_v > 3 * self.front.reference(self.y_d) or s_b - s_v < -h:
            return None  # not a break of the bottom ahead
        R = self._radius(d_alpha)
        s_a = s_b - JunctionPath.start_distance(h, R, d_alpha)
        lead = self.u0 * self.tau / 2  # the switch is centred on A
        if s_a - s_v < lead:
            # too late for that arc: the arc that starts half a switch ahead
            s_a = s_v + lead
            tan_half = math.tan(d_alpha / 2)
            R = (s_b - s_a) / tan_half - h
            R = max(R, self.r_min) if d_alpha > 0 else -max(abs(R), self.r_min) if R < 0 else -self.r_min
        az = line.z + s_a * d[1] + h * n[1]
        path = JunctionPath(az, line.alpha, R, d_alpha, self.u0, self.k)
        t_a = t + (s_a - s_v) / self.u0
        return _Junction(path, t_a, brk)

    def _update_pending(self, brk: SlopeBreak) -> None:
        """An edge's far side is seen: its junction gets the Δα (and so the T) it has."""
        for j in [*self.planned, self.active]:
            if j is not None and j.brk is brk and brk.d_alpha is not None:
                if abs(brk.d_alpha) < self.min_break or brk.d_alpha > 0:
                    if j in self.planned:
                        self.planned.remove(j)
                    else:
                        j.path = replace(j.path, d_alpha=math.copysign(1e-6, j.path.d_alpha))  # end it now
                    continue
                j.path = replace(j.path, d_alpha=brk.d_alpha)

    # ------------------------------------------------------------------ step

    def _task(self, src: _Junction | None, t: float, contour: TaskValue, z: float, theta: float) -> TaskValue:
        return contour if src is None else src.path.value(t - src.t_a, z, theta)

    def step(self, t: float, inputs: dict[str, Any]) -> dict[str, Any]:
        r = self._ranges(inputs)
        nav = inputs.get(self.nav_key)
        if len(r) < 3 or r[0] is None or r[1] is None or not isinstance(nav, dict):
            return self._hold()
        x, z, th = nav["x"], nav["z"], nav["theta"]
        contour = self.contour.value(r[:2])
        if self.dedt is not None:
            Jw = tuple(row[0] * nav["w"] + row[1] * nav["q"] for row in contour.J)
            contour = TaskValue(contour.e, contour.J, self.dedt.update(t, contour.e, Jw))
        # the front ray in the world frame, from the pose when its echo was taken
        self.poses.append((t, x, z, th))
        while len(self.poses) > 2 and self.poses[1][0] <= t - self.range_age:
            self.poses.popleft()
        _, px, pz, pth = self.poses[0]
        ct, st = math.cos(pth), math.sin(pth)
        mx, mz = self.front.mount
        origin = (px + mx * ct + mz * st, pz - mx * st + mz * ct)
        ray = (math.sin(self.front.beta + pth), math.cos(self.front.beta + pth))
        brk = self.tracker.update(t, origin, ray, r[2])
        if brk is not None and t >= self.arm_after:
            if any(j.brk is brk for j in [*self.planned, self.active] if j is not None):
                self._update_pending(brk)
            else:
                j = self._plan(t, brk, x, z)
                if j is not None:
                    self.planned.append(j)
                    self.planned.sort(key=lambda jj: jj.t_a)
        half = self.tau / 2
        # switches: into the next planned junction (centred on its A), back at the end (on A')
        if self.planned and t >= self.planned[0].t_a - half:
            self.prev, self.active = self.active, self.planned.pop(0)
            self.t_switch = t
        elif self.active is not None and t >= self.active.t_end - half:
            self.prev, self.active = self.active, None
            self.t_switch = t
        if self.active is not None and t < self.active.t_end - half:
            # the path no longer fits the bottom: a corner's arc flown away from it (the lower rays'
            # ranges over twice y_d) or an edge's arc come closer than the tube: back now
            err = sum(self.contour.error(r[:2])) / 2
            if (self.active.path.d_alpha > 0 and err > self.y_d) or (self.active.path.d_alpha < 0 and err < -self.tube):
                self.prev, self.active = self.active, None
                self.t_switch = t
        e_act = self._task(self.active, t, contour, z, th)
        u = t - self.t_switch
        if self.prev != "none" and u < self.tau:
            prev = self.prev if isinstance(self.prev, _Junction) else None
            task = switching_combination(self._task(prev, t, contour, z, th), e_act, u, self.tau, self.lam)
        else:
            task = e_act
        mode = 0 if self.active is None else (1 if self.active.path.d_alpha > 0 else 2)
        return self._output(task, nav, mode=mode, t=t)
