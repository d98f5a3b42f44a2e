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
- ``SwitchingBottomFollower``: contour following that switches smoothly to a junction path over
  each slope break of the bottom mapped from all three rays (section 5.2 and 7.2-7.3, eq. 25,
  35, 41-47, 51-52; ``tasks.bottom_map``).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

from .bottom_map import BottomMap, MappedBreak
from .features import AltimeterFeature
from .taskfunction import (
    LAMBDA_SHAPES,
    ContourFollowing,
    DedtEstimator,
    JunctionPath,
    Line,
    ObstacleAvoidance,
    TaskValue,
    _solve,
    control_law,
    cost_function_combination,
    intersect,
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

    def _echoes(self, inputs: dict[str, Any]) -> list[float | None]:
        """The ranges of this job's echoes: None where the acquisition found none (it then
        publishes the last valid range, which is not an echo of the bottom where the ray is
        now): from the ``valid`` flags of the ranges message, or of a message of their own
        (``valid``)."""
        r = self._ranges(inputs)
        msg = inputs.get(self.ranges_key)
        valid = msg.get("valid") if isinstance(msg, dict) else inputs.get(self.valid_key)
        if isinstance(valid, (list, tuple)) and len(valid) == len(r):
            return [x if ok else None for x, ok in zip(r, valid)]
        return r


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
    """A junction path planned for a mapped break: its path, the time the vehicle passes A, the
    break's kind (+1 a corner, −1 an edge), where the break is (to recognise it from one map to
    the next), whether its Δα is still unknown (an edge's hidden far side), when the map last showed
    the break, for an edge the largest Δα (negative) the rays that passed over it allow, and
    whether the junction, its arc ended by the front ray, waits on its tangent for the map."""

    path: JunctionPath
    t_a: float
    kind: int
    bx: float
    bz: float
    open: bool
    seen: float
    before: Line | None = None
    after: Line | None = None
    bound: float = 0.0
    hold: bool = False

    @property
    def t_end(self) -> float:
        return self.t_a + self.path.duration


class SwitchingBottomFollower(_Base):
    """Contour following (rays 0, 1) that switches smoothly (eq. 25, 45) to a junction path
    (eq. 41-44, 51-52) over each slope break of the mapped bottom, and back.

    **The map.** Every ray's new echo (the contour rays S1, S2 and the front ray S3, index 2) is
    placed in the world frame from the navigation's pose when it was taken (the sound's round
    trip 2 δ / ``sound_speed`` and ``range_age``, the acquisition's delay, before the job) and
    goes into a ``BottomMap`` (``map_*`` parameters, ``max_slope``): the bottom's straight runs,
    the breaks between them (B, Δα and the lines before and after) and the edges whose far side
    the rays passed over. Echoes farther than ``map_range`` times S3's reference range are left
    out, and so are, after a ray found no echo, its next ``dropout_skip`` ranges (the
    acquisition's median runs over the last valid ranges: they can be ranges taken before the
    dropout, where the ray pointed elsewhere); a range equal to the last is no new answer. The
    ``valid`` flags say which ranges are this job's echoes (the acquisition otherwise repeats
    the last valid range).

    **Contour following** (eq. 38-39, 43) runs on the contour rays' ranges through a
    complementary filter (``_filter``, time constant ``range_filter``): the range to the
    straight run of the mapped bottom under the vehicle plus the low-passed difference between
    the measured range and it, or the measured range where they differ by more than
    ``filter_jump`` metres. Its ∂ê/∂t (eq. 35) is, with ``dedt: map``, the change of those
    ranges at u0 (the surge's share over the run's slope); ``estimate`` takes it from a
    ``DedtEstimator`` (Santos & Chaumette 1992), ``none`` leaves it at zero.

    **Junctions.** A break smaller than ``min_break`` (deg) is left to contour following; breaks
    of the same sign less than ``merge_gap`` metres apart (default y_d) count as one. Otherwise
    the junction is the arc tangent to the two offset lines of the break at the origin's height
    h = y_d + (the lower rays' mount depth), started at

    - an edge (Δα < 0): the A of R = h (tan β2 / tan(Δα/2) − 1) (eq. 41), so, for β2 = 0, right
      above the edge, where S2 sees it (eq. 40): the arc of radius h around it;
    - a corner (Δα > 0): the A of R = h (tan β3 / tan(Δα/2) − 1) (eq. 51), where S3 sees the
      corner (eq. 47); with ``corner_radius: bounded`` (the default) R is at most the radius
      whose arc stays within half the tube ``tube`` (Δy_d) of the offset path, eq. 46:
      R (1 − cos(Δα/2)) ≤ Δy_d / 2, and the arc starts at its own A, (h + R) tan(Δα/2) before
      the corner;

    never tighter than u0 / (``rate_margin`` q_max), so that q_d = u0 / R (eq. 41's q_d) leaves
    the pitch rate a margin. A junction found too late for its A (a break seen late, or one whose
    A lies before the end A' of the previous junction) starts half a switch ahead, or at that A',
    with the radius of the arc from there tangent to the second offset line
    (``JunctionPath.tangent_radius``). The vehicle flies the arc from A to A' for
    T = |R| |Δα| / u0 (eq. 44, gain ``k``), each switch centred on A and A' (u = t − t0 + τ/2,
    section 5.1) over ``tau`` seconds with λ of shape ``lam`` (``quintic``, C² everywhere, or the
    paper's ``cubic`` eq. 22); during a switch the contour task is that of the straight run the
    junction leaves or joins (eq. 43's e¹ before and after the break); consecutive junctions with
    less than a switch between them hand over directly. While a junction flies, its break as the
    map has it now sets its end: an edge's arc keeps its centre and radius and gets its T; a
    corner's arc is planned again from the reference's pose if the tangent arc from there differs
    (radius by 10 %, turn by ``replan_tol`` degrees). An edge whose far side is hidden starts its
    arc with Δα unknown (at most ``max_slope`` down): it ends when the map has the far side (the
    arc turns the rays down onto it) or when S3's range falls to its reference y_d / cos β3 (the
    vehicle is then parallel to the far side): the reference then runs on along the arc's
    tangent until the map has the far side under the vehicle, at most ``hold_max`` seconds and
    while the contour rays' mean range error stays within half the tube. A junction ends early when its break is no longer
    mapped ``forget_after`` seconds before A, or when its path no longer fits the bottom: a
    corner's arc flown away from it (the lower rays' ranges over twice y_d) or an edge's arc come
    closer than the tube. Junctions are planned from ``arm_after`` seconds on.

    ``log`` records the decisions: (t, event, details).
    """

    def __init__(
        self,
        betas: Sequence[float] = (0.0, 0.0, 60.0),
        mounts: Sequence[Sequence[float]] | None = None,
        tau: float = 2.0,
        k: float = 2.0,
        min_break: float = 15.0,
        tube: float | None = None,
        corner_radius: str = "bounded",
        rate_margin: float = 0.7,
        lam: str = "quintic",
        arm_after: float = 10.0,
        max_edge: float = 45.0,
        max_corner: float = 45.0,
        dedt: str = "map",
        dedt_noise: float = 2.0,
        dedt_accel: float = 0.5,
        range_filter: float = 2.0,
        filter_jump: float = 8.0,
        range_age: float = 0.3,
        sound_speed: float = 1500.0,
        dropout_skip: int = 2,
        valid: str = "valid",
        max_slope: float = 80.0,
        map_noise: float = 1.5,
        map_threshold: float = 150.0,
        map_points: int = 8,
        map_span: float = 15.0,
        map_density: float = 0.3,
        map_cap: int = 20,
        map_range: float = 2.0,
        merge_gap: float | None = None,
        replan_tol: float = 2.0,
        hold_max: float = 6.0,
        forget_after: float = 1.0,
        stale_after: float = 0.5,
        **kw: Any,
    ):
        super().__init__(**kw)
        if corner_radius not in ("bounded", "paper"):
            raise ValueError("corner_radius is 'bounded' (eq. 51 within the tube of eq. 46) or 'paper' (eq. 51)")
        if lam not in LAMBDA_SHAPES:
            raise ValueError(f"lam is one of {', '.join(LAMBDA_SHAPES)}")
        if dedt not in ("estimate", "map", "none"):
            raise ValueError("dedt is 'estimate' (Kalman, after Santos & Chaumette 1992), 'map' or 'none'")
        if not 0 < rate_margin <= 1:
            raise ValueError("rate_margin must be within (0, 1]")
        positive = {"tau": tau, "k": k, "filter_jump": filter_jump, "sound_speed": sound_speed, "map_noise": map_noise}
        positive |= {"map_threshold": map_threshold, "map_points": map_points, "map_span": map_span, "map_cap": map_cap}
        positive |= {"map_range": map_range, "replan_tol": replan_tol, "stale_after": stale_after}
        positive |= {"dedt_noise": dedt_noise, "dedt_accel": dedt_accel}
        for name, v in positive.items():
            if not v > 0:
                raise ValueError(f"{name} must be positive, not {v!r}")
        not_negative = {"min_break": min_break, "arm_after": arm_after, "range_filter": range_filter, "range_age": range_age}
        not_negative |= {"dropout_skip": dropout_skip, "map_density": map_density, "hold_max": hold_max, "forget_after": forget_after}
        if merge_gap is not None:
            not_negative["merge_gap"] = merge_gap
        for name, v in not_negative.items():
            if not v >= 0:
                raise ValueError(f"{name} must be zero or more, not {v!r}")
        if not 0 < max_slope < 90:
            raise ValueError(f"max_slope must be within (0, 90) deg, not {max_slope!r}: the bottom map takes the bottom for a graph z(x)")
        if len(betas) != 3:
            raise ValueError(f"betas: three angles in deg (S1 and S2 below, S3 ahead), not {len(betas)}")
        f = _features(betas, mounts)
        self.contour = ContourFollowing((f[0], f[1]), self.y_d, self.k2, self.u0)
        self.rays = f[:3]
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
        self.max_slope = float(max_slope) * DEG
        self.h = self.y_d + sum(m.mount[1] for m in self.below) / 2
        self.r_min = self.u0 / (float(rate_margin) * self.q_max)
        self.max_range = float(map_range) * self.front.reference(self.y_d)
        self.map = BottomMap(
            noise=float(map_noise),
            threshold=float(map_threshold),
            min_points=int(map_points),
            min_span=float(map_span),
            density=float(map_density),
            cap=int(map_cap),
            max_slope=float(max_slope),
        )
        self.dedt = DedtEstimator(self.k2 * float(dedt_noise), float(dedt_accel)) if dedt == "estimate" else None
        self.dedt_mode = dedt
        self.forget_after = float(forget_after)
        self.merge_gap = float(merge_gap) if merge_gap is not None else self.y_d
        self.valid_key = valid
        self.replan_tol = float(replan_tol)
        self.hold_max = float(hold_max)
        self.dropout_skip = int(dropout_skip)
        self.sound_speed = float(sound_speed)
        self._last: list[float | None] = [None, None, None]
        self.stale_after = float(stale_after)
        self._echo_t = [0.0, 0.0]  # when each contour ray last had a new echo
        self._since_drop = [10**9] * 3
        self.range_filter = float(range_filter)
        self.filter_jump = float(filter_jump)
        self._bias: list[float | None] = [None, None]
        self._t_filter: float | None = None
        self._line: Line | None = None
        self._front_close = 0
        self.planned: list[_Junction] = []
        self.active: _Junction | None = None
        self.done: list[_Junction] = []  # junctions started: their breaks are not planned again
        self.prev: _Junction | str | None = "none"  # the task switched away from ("none": no switch yet)
        self.t_switch = -math.inf
        self.range_age = float(range_age)
        self.poses: deque[tuple[float, float, float, float]] = deque()
        #: what the follower decided, for inspection: (t, event, details)
        self.log: list[tuple[float, str, str]] = []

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
            margin = float(params.get("rate_margin", 0.8))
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

    def _match(self, brk: MappedBreak, kind: int, js: Sequence[_Junction | None]) -> _Junction | None:
        """The junction of ``js`` planned for the same break: same kind, and B within 15 m or,
        for an edge whose far side was hidden, the same line before it (within 5 deg and 3 m:
        the far side, once mapped, can place B further on, where the lines cross)."""
        for j in js:
            if j is None or j.kind != kind:
                continue
            if math.hypot(j.bx - brk.x, j.bz - brk.z) < 15.0:
                return j
            b = j.before
            if j.open and b is not None and abs(_wrap(b.alpha - brk.before.alpha)) < 5 * DEG and abs(brk.before.height(j.bx, j.bz)) < 3.0:
                return j
        return None

    def _plan(self, t: float, brk: MappedBreak, x: float, z: float, after: _Junction | None) -> _Junction | None:
        """The junction over ``brk`` for a vehicle at (x, z) flying the contour, or from the end
        A' of the junction ``after`` if it ends later than the A of this one; None when there is
        none to fly."""
        line = brk.before
        h = self.h
        kind = 1 if brk.d_alpha is not None and brk.d_alpha > 0 else -1
        d_alpha = brk.d_alpha if brk.d_alpha is not None else min(brk.bound, -self.min_break)
        n, d = line.normal, line.direction
        s_b = line.along(brk.x, brk.z)
        s_v = line.along(x, z)
        if s_b - s_v > 3 * self.front.reference(self.y_d):
            return None  # not a break of the bottom ahead
        s_a = s_b - JunctionPath.start_distance(h, self._radius(d_alpha), d_alpha)
        if (kind < 0 and s_a - s_v < -self.u0 * self.tau) or (kind > 0 and s_b - s_v < 0):
            return None  # passed: contour following has it
        lead = self.u0 * self.tau / 2  # the switch is centred on A
        s_a = max(s_a, s_v + lead)
        xa, za, tha = line.x + s_a * d[0] + h * n[0], line.z + s_a * d[1] + h * n[1], line.alpha
        t_a = t + (s_a - s_v) / self.u0
        if after is not None and after.t_end > t_a:
            t_a = after.t_end
            xa, za, tha = after.path.pose(after.path.duration)
        if brk.after is None:
            # the far side is hidden: the arc of eq. 41 runs on until the map has it
            R = self._radius(d_alpha)
            turn = -self.max_slope - tha
        else:
            turn = _wrap(brk.after.alpha - tha)
            R = JunctionPath.tangent_radius(xa, za, tha, brk.after, h)
            if turn * kind <= 0:
                return None  # already turned past it
            if not math.isfinite(R) or R * turn <= 0 or abs(R) < self.r_min:
                R = math.copysign(self.r_min, turn)
        path = JunctionPath(za, tha, R, turn, self.u0, self.k, xa)
        return _Junction(path, t_a, kind, brk.x, brk.z, brk.after is None, t, brk.before, brk.after, brk.bound)

    def _update_started(self, j: _Junction, brk: MappedBreak, t: float) -> None:
        """A started junction's break seen again, with the line after it as the map has it now.

        An edge's arc keeps its centre and radius (eq. 41: the arc around the edge) and gets the
        T that turns it to the line after the edge. A corner's arc is planned again from where
        the reference is now if the arc from there tangent to the offset line after the corner
        (``JunctionPath.tangent_radius``) differs from the rest of the planned one (radius by
        more than 10 %, or turn by more than ``replan_tol`` degrees): the reference stays
        continuous in depth and pitch."""
        j.seen = t
        if brk.after is None:
            return
        p = j.path
        if j.kind < 0 and (j.open or j.hold) and j.before is not None and self._straddles(j, brk):
            return
        j.after = brk.after
        if j.kind < 0:
            turn = _wrap(brk.after.alpha - p.theta_a)
            if turn * j.kind <= 0:
                turn = math.copysign(1e-6, p.d_alpha)  # nothing left to turn: end it now
            if j.open:
                self.log.append((t, "far side", f"B=({brk.x:.1f}, {brk.z:.1f}) turn={math.degrees(turn):+.1f}"))
            j.open = False
            j.path = replace(p, d_alpha=turn)
            return
        t0 = max(t, j.t_a)
        xa, za, tha = p.pose(t0 - j.t_a)
        turn = _wrap(brk.after.alpha - tha)
        left = p.d_alpha - (tha - p.theta_a)
        if turn <= 0:
            if left > 1e-6:
                j.path = replace(p, d_alpha=tha - p.theta_a + 1e-6)  # nothing left to turn: end it now
            return
        R = JunctionPath.tangent_radius(xa, za, tha, brk.after, self.h)
        if not math.isfinite(R) or R <= 0 or R < self.r_min:
            R = self.r_min
        if abs(R - p.radius) <= 0.1 * p.radius and abs(turn - left) <= self.replan_tol * DEG:
            return
        self.log.append((t, "replan", f"B=({brk.x:.1f}, {brk.z:.1f}) R={R:.1f} turn={math.degrees(turn):+.1f}"))
        j.path = JunctionPath(za, tha, R, turn, self.u0, self.k, xa)
        j.t_a = t0

    def _straddles(self, j: _Junction, brk: MappedBreak) -> bool:
        """Whether the far side the map now gives an open edge's junction is a run straddling
        the edge (the top of the slope before it and the first metres after, too short yet to be
        cut in two): its Δα above the bound of the rays that passed over the edge, or its B more
        than 3 m before the edge's last mapped point E, up to which the rays met the line before.
        The arc then runs on until the map has the far side."""
        before = j.before
        assert before is not None and brk.after is not None
        if _wrap(brk.after.alpha - before.alpha) > j.bound + self.replan_tol * DEG:
            return True
        return before.along(brk.x, brk.z) < before.along(j.bx, j.bz) - 3.0

    def _merged(self, brks: Sequence[MappedBreak]) -> list[MappedBreak]:
        """The breaks, those of the same sign less than ``merge_gap`` metres apart taken as one
        (from the line before the first to the line after the last: a short straight run between
        two breaks does not change the junction, which is longer)."""
        out: list[MappedBreak] = []
        for b in brks:
            p = out[-1] if out else None
            if (
                p is not None
                and p.after is not None
                and b.after is not None
                and p.d_alpha is not None
                and b.d_alpha is not None
                and p.d_alpha * b.d_alpha > 0
                and math.hypot(b.x - p.x, b.z - p.z) < self.merge_gap
            ):
                c = intersect(p.before, b.after)
                if c is not None:
                    out[-1] = MappedBreak(c[0], c[1], p.before, b.after, _wrap(b.after.alpha - p.before.alpha))
                    continue
            out.append(b)
        return out

    def _replan(self, t: float, x: float, z: float) -> None:
        """The junctions ahead, from the map's breaks."""
        started = [j for j in [self.active, *self.done[-3:]] if j is not None]
        planned: list[_Junction] = []
        last = self.active
        for brk in self._merged(self.map.breaks()):
            if brk.d_alpha is not None and (abs(brk.d_alpha) < self.min_break or abs(brk.d_alpha) > 110 * DEG):
                continue
            kind = 1 if brk.d_alpha is not None and brk.d_alpha > 0 else -1
            old = self._match(brk, kind, started)
            if old is not None:
                if old is self.active:
                    self._update_started(old, brk, t)
                continue
            j = self._plan(t, brk, x, z, last)
            if j is None:
                continue
            planned.append(j)
            last = j
        self.planned = planned

    # ------------------------------------------------------------------ step

    def _task(self, src: _Junction | None, t: float, contour: TaskValue, z: float, theta: float) -> TaskValue:
        return contour if src is None else src.path.value(t - src.t_a, z, theta)

    def _switch(self, t: float, to: _Junction | None, why: str) -> None:
        self.prev, self.active = self.active, to
        self.t_switch = t
        if to is not None:
            self.done.append(to)
            p = to.path
            self.log.append(
                (
                    t,
                    why,
                    f"kind={to.kind:+d} B=({to.bx:.1f}, {to.bz:.1f}) R={p.radius:.1f} turn={math.degrees(p.d_alpha):+.1f} t_a={to.t_a:.1f} T={p.duration:.1f}{' open' if to.open else ''}",
                )
            )
        else:
            self.log.append((t, why, ""))

    def _pose_at(self, t: float) -> tuple[float, float, float]:
        """The navigation's (x, z, θ) at time t, interpolated in the poses kept."""
        ps = self.poses
        if t <= ps[0][0]:
            return ps[0][1], ps[0][2], ps[0][3]
        for a, b in zip(reversed(ps), list(reversed(ps))[1:]):
            if b[0] <= t <= a[0]:
                f = (t - b[0]) / (a[0] - b[0]) if a[0] > b[0] else 0.0
                return b[1] + f * (a[1] - b[1]), b[2] + f * (a[2] - b[2]), b[3] + f * (a[3] - b[3])
        return ps[-1][1], ps[-1][2], ps[-1][3]

    def _map_rays(self, t: float, x: float, z: float, th: float, r: Sequence[float | None]) -> None:
        """Every ray's new echo into the map, placed from the pose when it was taken: the sound's
        round trip 2 δ / ``sound_speed`` and ``range_age`` (the acquisition's delay) before."""
        self.poses.append((t, x, z, th))
        keep = 2 * self.max_range / self.sound_speed + self.range_age + 0.5
        while len(self.poses) > 2 and self.poses[1][0] <= t - keep:
            self.poses.popleft()
        self.map.clear_rays()
        for i, (f, rng) in enumerate(zip(self.rays, r)):
            # a range equal to the last one is no new answer (an answer still on its way back)
            if rng is not None and rng == self._last[i]:
                continue
            self._last[i] = rng
            px, pz, pth = self._pose_at(t - self.range_age - (2 * rng / self.sound_speed if rng is not None else 0.0))
            ct, st = math.cos(pth), math.sin(pth)
            mx, mz = f.mount
            origin = (px + mx * ct + mz * st, pz - mx * st + mz * ct)
            ray = (math.sin(f.beta + pth), math.cos(f.beta + pth))
            # the acquisition's median runs over the last valid ranges: the first ones after a
            # dropout can be ranges taken before it, where the ray pointed elsewhere
            self._since_drop[i] = 0 if rng is None else self._since_drop[i] + 1
            fresh = self._since_drop[i] > self.dropout_skip
            self.map.observe(origin, ray, rng if fresh else None)
            if rng is not None and fresh and rng <= self.max_range:
                self.map.add(origin[0] + rng * ray[0], origin[1] + rng * ray[1])
        self.map.forget(x)

    def _filter(self, t: float, x: float, z: float, th: float, r: Sequence[float | None]) -> tuple[list[float], bool]:
        """The contour rays' ranges through a complementary filter with the map: the range along
        the ray (at the current pose) to the straight run of the mapped bottom under the vehicle
        (``BottomMap.under``, extended: the breaks are the junctions'), plus the low-passed (time
        constant ``range_filter``) difference between the measured range and it (the map's bias).
        Where the map has no bottom along the ray, or the measured range departs from the
        map's by more than ``filter_jump`` metres, the measured range (and the bias starts again
        from the next agreeing range). Also returns whether both rays agreed with the map (the
        map then stands for the bottom under the vehicle)."""
        ct, st = math.cos(th), math.sin(th)
        dt = t - self._t_filter if self._t_filter is not None else 0.0
        self._t_filter = t
        a = dt / (dt + self.range_filter) if dt > 0 else 1.0
        out: list[float] = []
        agree = True
        seg = self.map.under(x, z)
        self._line = seg.line if seg is not None else None
        for i, (f, rng) in enumerate(zip(self.below, r)):
            assert rng is not None
            mx, mz = f.mount
            origin = (x + mx * ct + mz * st, z - mx * st + mz * ct)
            ray = (math.sin(f.beta + th), math.cos(f.beta + th))
            m = seg.line.ray_range(origin[0], origin[1], *ray) if seg is not None else None
            d = None if m is None else rng - m
            if d is None or abs(d) > self.filter_jump:
                self._bias[i] = None
                out.append(rng)
                agree = False
                continue
            c = self._bias[i]
            c = d if c is None else c + a * (d - c)
            self._bias[i] = c
            out.append(m + c)
        return out, agree

    def _stale(self, t: float, x: float, z: float, th: float, r: Sequence[float | None]) -> list[float | None]:
        """The contour rays' ranges, a ray without a new echo for ``stale_after`` seconds (the
        acquisition repeats its last range) replaced by its range to the mapped straight run
        under the vehicle or, without one, by the other ray's range (the bottom taken parallel
        to the vehicle: the pitch is held, the range regulated on the ray that sees)."""
        old = [t - self._echo_t[i] > self.stale_after for i in (0, 1)]
        if not any(old):
            return list(r)
        ct, st = math.cos(th), math.sin(th)
        seg = self.map.under(x, z)
        out = list(r)
        for i, f in enumerate(self.below):
            if not old[i]:
                continue
            m = None
            if seg is not None:
                mx, mz = f.mount
                m = seg.line.ray_range(x + mx * ct + mz * st, z - mx * st + mz * ct, math.sin(f.beta + th), math.cos(f.beta + th))
            out[i] = m if m is not None else (r[1 - i] if not old[1 - i] else r[i])
        return out

    def _contour_on(self, line: Line, x: float, z: float, th: float, fallback: TaskValue, eps: float = 0.1) -> TaskValue:
        """The contour task (eq. 43) on the ranges of the contour rays to ``line`` (a straight run
        of the mapped bottom, extended), with ∂e/∂t from the change of those ranges at u0;
        ``fallback`` where a ray does not meet the line."""
        ct, st = math.cos(th), math.sin(th)
        dx, dz = self.u0 * eps * ct, -self.u0 * eps * st
        rng, dedt = [], []
        for f in self.below:
            mx, mz = f.mount
            ox, oz = x + mx * ct + mz * st, z - mx * st + mz * ct
            ray = (math.sin(f.beta + th), math.cos(f.beta + th))
            a = line.ray_range(ox, oz, *ray)
            b = line.ray_range(ox + dx, oz + dz, *ray)
            if a is None or b is None:
                return fallback
            rng.append(a)
            dedt.append(self.k2 * (b - a) / eps)
        task = self.contour.value(rng)
        return TaskValue(task.e, task.J, (dedt[0], dedt[1]))

    def step(self, t: float, inputs: dict[str, Any]) -> dict[str, Any]:
        r = self._ranges(inputs)
        nav = inputs.get(self.nav_key)
        if len(r) < 3 or r[0] is None or r[1] is None or not isinstance(nav, dict):
            return self._hold()
        x, z, th = nav["x"], nav["z"], nav["theta"]
        echoes = self._echoes(inputs)[:3]
        for i in (0, 1):
            if echoes[i] is not None and echoes[i] != self._last[i]:
                self._echo_t[i] = t
        self._map_rays(t, x, z, th, echoes)
        f3 = echoes[2] if len(echoes) > 2 else None
        self._front_close = self._front_close + 1 if f3 is not None and f3 <= self.front.reference(self.y_d) else 0
        filtered = self.range_filter > 0
        below, agree = self._filter(t, x, z, th, self._stale(t, x, z, th, r[:2])) if filtered else (r[:2], False)
        contour = self.contour.value(below)
        if agree and self.dedt_mode == "map" and self._line is not None:
            # ∂e/∂t: the change of the ranges to the bottom's straight run at u0 (the surge's share)
            contour = TaskValue(contour.e, contour.J, self._contour_on(self._line, x, z, th, contour).dedt)
        elif self.dedt is not None:
            Jw = tuple(row[0] * nav["w"] + row[1] * nav["q"] for row in contour.J)
            contour = TaskValue(contour.e, contour.J, self.dedt.update(t, contour.e, Jw))
        if t >= self.arm_after:
            self._replan(t, x, z)
        half = self.tau / 2
        # switches: into the next planned junction (centred on its A), back at the end (on A')
        nxt = self.planned[0] if self.planned else None
        if nxt is not None and t >= nxt.t_a - half:
            self.planned.pop(0)
            self._switch(t, nxt, "junction")
        elif self.active is not None and t >= self.active.t_end - half and not self.active.open:
            if self.active.hold and not agree and t < self.active.t_end + self.hold_max and abs(sum(self.contour.error(r[:2]))) < self.tube:
                pass  # on the arc's tangent until the map has the bottom under the vehicle (while it fits)
            elif nxt is None or nxt.t_a - self.active.t_end >= self.tau:
                self._switch(t, None, "contour")  # else the next junction takes over from this one
        if self.active is not None and t < self.active.t_end - half:
            # the path no longer fits the bottom: a corner's arc flown away from it (the lower rays'
            # ranges over twice y_d) or an edge's arc come closer than the tube: back now
            err = sum(self.contour.error(r[:2])) / 2
            if (self.active.kind > 0 and err > self.y_d) or (self.active.kind < 0 and err < -self.tube):
                self._switch(t, None, "abort: off the bottom")
            elif self.active.open and self._front_close >= 3:
                # an edge's arc with the far side unmapped: the front ray meets the bottom at its
                # reference range y_d / cos(beta3) once the vehicle is parallel to the far side.
                # The arc ends here and the reference runs on along its tangent until the map
                # has the far side under the vehicle (the contour rays' ranges are then filtered
                # against it), at most ``hold_max`` seconds
                j = self.active
                p = j.path
                j.path = replace(p, d_alpha=p.pose(t - j.t_a)[2] - p.theta_a)
                j.open = False
                j.hold = True
                self.log.append((t, "far side by the front ray", ""))
            elif t - self.active.seen > self.forget_after and t < self.active.t_a:
                self._switch(t, None, "abort: break gone")
        u = t - self.t_switch
        if self.prev != "none" and u < self.tau:
            prev = self.prev if isinstance(self.prev, _Junction) else None
            # the contour task of a switch follows the smooth part of the bottom the junction
            # leaves or joins (eq. 43: e¹ before and after the edge), not the ranges of rays that
            # have already passed over the break
            side = None
            if filtered and prev is None and self.active is not None:
                side = self.active.before
            elif filtered and prev is not None and self.active is None:
                side = prev.after
            c = self._contour_on(side, x, z, th, contour) if side is not None else contour
            task = switching_combination(self._task(prev, t, c, z, th), self._task(self.active, t, c, z, th), u, self.tau, self.lam)
        else:
            task = self._task(self.active, t, contour, z, th)
        mode = 0 if self.active is None else (1 if self.active.kind > 0 else 2)
        return self._output(task, nav, mode=mode, t=t)


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi
