"""A fully actuated torpedo AUV (7 m x 1 m) in the vertical plane, Fossen form.

State η = (x, z, θ) in the world frame (x forward, z down, θ pitch, nose up positive) and
ν = (u, w, q) in the body frame. Dynamics (Fossen 1994; the paper's eq. 32)::

    M ν̇ + C(ν) ν + D(ν) ν + g(η) = τ,       τ = B f,  f = (axial, vert_fore, vert_aft)

with rigid-body plus added mass M, Coriolis and centripetal terms C (with the Munk moment), a
quadratic-plus-linear damping D and the restoring moment g of a neutrally buoyant hull with its
centre of gravity z_g below the centre of buoyancy. Default coefficients: the published REMUS 100
set (Prestero 2001) scaled to a 7 m hull (factor 5.25, L/D 6.97):
m = 4411 kg, I_y = 13 760 kg m², z_g = 0.10 m, −X_u̇ = 135 kg, −Z_ẇ = 5137 kg, −M_q̇ = 19 460 kg m².

Thrusters: one axial, two vertical at x_fore and x_aft: X = f_axial, Z = f_fore + f_aft,
M = −(x_fore f_fore + x_aft f_aft). A constant water current (world frame) enters through the
relative velocity (the paper's Γ_p).

Sensors: ``altimeter`` (an acoustic ray from a mount point at angle β to the body vertical,
positive forward: first hit on the sea bottom, Gaussian noise, max range, dropout when nothing
is hit; the answer takes the sound's round trip 2·range/c) and ``state`` (navigation: u, w, q,
θ, z, x, exact or with noise).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from .seabed import Seabed, _plain, _q

__all__ = ["Hydrodynamics", "TorpedoAUV3DOF", "allocate", "check_params", "thrust_to_tau"]

Quantity = Callable[[Any, str], float]

#: parameter name -> (dimension, default)
PARAMS: dict[str, tuple[str | None, float]] = {
    "m11": (None, 4546.0),  # m - X_udot
    "m13": (None, 441.0),  # m z_g
    "m22": (None, 9548.0),  # m - Z_wdot
    "m33": (None, 33223.0),  # I_y - M_qdot
    "d_u0": (None, 227.0),  # surge damping 227 e^(-3|u|) + 80 |u|
    "d_u_exp": (None, 3.0),
    "d_uu": (None, 80.0),
    "d_w": (None, 477.0),  # heave damping 477 + 3611 |w| + 788 |u|
    "d_ww": (None, 3611.0),
    "d_wu": (None, 788.0),
    "d_q": (None, 19180.0),  # pitch damping 19180 + 46000 |q|
    "d_qq": (None, 46000.0),
    "restoring": (None, 4327.0),  # W z_g (N m)
    "length": ("length", 7.0),
    "radius": ("length", 0.5),
    "x_fore": ("length", 2.5),
    "x_aft": ("length", -2.5),
}

INITIAL: dict[str, tuple[str, float]] = {
    "x": ("length", 0.0),
    "altitude": ("length", 50.0),  # hull bottom above the sea bottom, below the start point
    "pitch": ("angle", 0.0),
    "surge": ("speed", 0.0),
    "heave": ("speed", 0.0),
    "pitch_rate": ("angle", 0.0),  # rad/s
}


#: coefficients that must be > 0 (masses, inertia, the hull) and >= 0 (damping)
POSITIVE = ("m11", "m22", "m33", "length", "radius")
NON_NEGATIVE = ("d_u0", "d_u_exp", "d_uu", "d_w", "d_ww", "d_wu", "d_q", "d_qq")


def check_params(overrides: Mapping[str, float]) -> None:
    """``ValueError((key,), message)`` unless the coefficients (the defaults with ``overrides``)
    describe a vehicle: finite, positive masses and hull, non-negative damping, a positive
    definite mass matrix, a hull longer than its diameter, distinct thruster positions."""
    p = {k: v for k, (_, v) in PARAMS.items()}
    p.update(overrides)
    for k in overrides:
        if not math.isfinite(p[k]):
            raise ValueError((k,), f"must be finite, got {p[k]!r}")
    for k in POSITIVE:
        if p[k] <= 0:
            raise ValueError((k,), f"must be positive, got {p[k]:g}")
    for k in NON_NEGATIVE:
        if p[k] < 0:
            raise ValueError((k,), f"a damping coefficient must not be negative, got {p[k]:g}")
    if p["m11"] * p["m33"] - p["m13"] ** 2 <= 0:
        raise ValueError(("m13" if "m13" in overrides else "m11",), "the mass matrix must be positive definite (m11 m33 > m13²)")
    if p["length"] <= 2 * p["radius"]:
        raise ValueError(
            ("length" if "length" in overrides else "radius",), "the hull must be longer than its diameter (length > 2 radius)"
        )
    if p["x_fore"] == p["x_aft"]:
        raise ValueError(("x_fore" if "x_fore" in overrides else "x_aft",), "the two vertical thrusters must be at different positions")


def thrust_to_tau(f: tuple[float, float, float], x_fore: float, x_aft: float) -> tuple[float, float, float]:
    """Generalised forces (X, Z, M) of the thrusts (axial, vert_fore, vert_aft)."""
    return f[0], f[1] + f[2], -(x_fore * f[1] + x_aft * f[2])


def allocate(tau: tuple[float, float, float], x_fore: float, x_aft: float) -> tuple[float, float, float]:
    """Thrusts (axial, vert_fore, vert_aft) that produce (X, Z, M): the inverse of ``thrust_to_tau``."""
    X, Z, M = tau
    # f_f + f_a = Z ; x_f f_f + x_a f_a = -M
    f_fore = (-M - x_aft * Z) / (x_fore - x_aft)
    return X, f_fore, Z - f_fore


class Hydrodynamics:
    """The vehicle's rigid-body and hydrodynamic model, without environment: the plant's and
    also a model-based controller's (feedback linearisation) view of the vehicle.

    The coefficients ``p`` are read once, at construction: the methods use constants derived
    from them (the inverse mass matrix, the bias coefficients)."""

    def __init__(self, params: Mapping[str, float] | None = None):
        p = {k: v for k, (_, v) in PARAMS.items()}
        p.update(params or {})
        self.p = p
        m11, m13, m33 = p["m11"], p["m13"], p["m33"]
        det = m11 * m33 - m13 * m13
        # inverse of M = [[m11, 0, m13], [0, m22, 0], [m13, 0, m33]]
        self._mi = (m33 / det, -m13 / det, 1.0 / p["m22"], m11 / det)
        self._mass = (m11, m13, p["m22"], m33)
        #: the constants of ``bias``, in the order it unpacks them
        self._bias_k = (
            m11,
            m13,
            p["m22"],
            -p["m22"],
            p["d_u0"],
            -p["d_u_exp"],
            p["d_uu"],
            p["d_w"],
            p["d_ww"],
            p["d_wu"],
            p["d_q"],
            p["d_qq"],
            p["restoring"],
        )

    def mass_times(self, a: tuple[float, float, float]) -> tuple[float, float, float]:
        """M a (the paper's eq. 32 and 36)."""
        m11, m13, m22, m33 = self._mass
        return m11 * a[0] + m13 * a[2], m22 * a[1], m13 * a[0] + m33 * a[2]

    def mass_solve(self, r: tuple[float, float, float]) -> tuple[float, float, float]:
        """M⁻¹ r."""
        a, b, c, d = self._mi
        return a * r[0] + b * r[2], c * r[1], b * r[0] + d * r[2]

    def bias(self, theta: float, ur: float, wr: float, q: float) -> tuple[float, float, float]:
        """C(ν) ν + D(ν) ν + g(η) at relative velocity (ur, wr, q) and pitch θ (eq. 32, 36)."""
        m11, m13, m22, nm22, du0, ndexp, duu, dw, dww, dwu, dq, dqq, rest = self._bias_k
        mq = m11 * ur + m13 * q
        c1 = m22 * wr * q
        c2 = -mq * q
        c3 = nm22 * wr * ur + mq * wr
        au, aw, aq = abs(ur), abs(wr), abs(q)
        d1 = (du0 * math.exp(ndexp * au) + duu * au) * ur
        d2 = (dw + dww * aw + dwu * au) * wr
        d3 = (dq + dqq * aq) * q
        return c1 + d1, c2 + d2, c3 + d3 + rest * math.sin(theta)


class TorpedoAUV3DOF(Hydrodynamics):
    """The plant: ``derivatives`` for the integrator, sensors, collision event, metrics."""

    STATE = ("x", "z", "theta", "u", "w", "q")
    INPUTS = ("axial", "vert_fore", "vert_aft")

    def __init__(
        self,
        seabed: Seabed,
        params: Mapping[str, float] | None = None,
        initial: Mapping[str, float] | None = None,
        current: tuple[float, float] = (0.0, 0.0),
    ):
        super().__init__(params)
        p = self.p
        self.seabed = seabed
        self.current = current
        init = {k: v for k, (_, v) in INITIAL.items()}
        init.update(initial or {})
        x0 = init["x"]
        below = seabed.depth_below(x0, -1e6)
        if below is None:
            raise ValueError(("initial", "x"), f"no sea bottom under x = {x0:g} m")
        z_bottom = -1e6 + below
        z0 = z_bottom - init["altitude"] - p["radius"]
        self._initial = [x0, z0, init["pitch"], init["surge"], init["heave"], init["pitch_rate"]]
        self._thrusters = (p["x_fore"], p["x_aft"])
        self._make_dynamics()
        own = type(self).derivatives is TorpedoAUV3DOF.derivatives
        if not own and type(self).rk4_step is TorpedoAUV3DOF.rk4_step:
            # a subclass with dynamics of its own: the fused step would integrate these ones
            self.rk4_step = None  # type: ignore[assignment]
        if not own or type(self).rk4_step is not TorpedoAUV3DOF.rk4_step or type(self).rk4_steps is not TorpedoAUV3DOF.rk4_steps:
            # the segment integrator is this class's step: not a subclass's dynamics or step
            self.rk4_steps = None  # type: ignore[assignment]

    # ------------------------------------------------------------------ configuration

    @classmethod
    def from_config(cls, params: Mapping[str, Any], initial: Mapping[str, Any], quantity: Quantity = _plain) -> TorpedoAUV3DOF:
        """Build from the YAML ``plant.params`` (coefficients, ``seabed``, ``current``) and
        ``plant.initial``; errors are ``ValueError((path...), message)``."""
        params = dict(params)
        if "seabed" not in params:
            raise ValueError(("seabed",), "the AUV needs a sea bottom ('seabed')")
        try:
            seabed = Seabed.from_config(params.pop("seabed"), quantity)
        except ValueError as exc:
            path, msg = exc.args if len(exc.args) == 2 else ((), str(exc))
            raise ValueError(("seabed", *path), msg) from None
        current = (0.0, 0.0)
        if "current" in params:
            c = params.pop("current")
            if not isinstance(c, (list, tuple)) or len(c) != 2:
                raise ValueError(("current",), "expected [u_x, u_z] (world frame)")
            current = (_q(quantity, c[0], "speed", ("current", 0)), _q(quantity, c[1], "speed", ("current", 1)))
        p = {}
        for k, v in params.items():
            if k not in PARAMS:
                raise ValueError((k,), f"unknown parameter {k!r}; known: {', '.join(PARAMS)}, seabed, current")
            dim = PARAMS[k][0]
            p[k] = _q(quantity, v, dim, (k,)) if dim else _q(_plain, v, "number", (k,))
        check_params(p)
        if not all(math.isfinite(v) for v in current):
            raise ValueError(("current",), "must be finite")
        init = {}
        for k, v in initial.items():
            if k not in INITIAL:
                raise ValueError(("initial", k), f"unknown initial value {k!r}; known: {', '.join(INITIAL)}")
            init[k] = _q(quantity, v, INITIAL[k][0], ("initial", k))
        if init.get("altitude", 1.0) < 0:
            raise ValueError(("initial", "altitude"), "must not be negative")
        return cls(seabed, p, init, current)

    def sensor(
        self, spec: Mapping[str, Any], quantity: Quantity = _plain
    ) -> Callable[[float, list[float], np.random.Generator], tuple[Any, float]]:
        """A sensor function ``f(t, state, rng) -> (value, answer latency in s)`` for the YAML
        ``plant.sensors.<name>`` mapping."""
        spec = dict(spec)
        kind = spec.pop("kind", None)
        if kind == "altimeter":
            allowed = {"mount", "beam", "noise", "max_range", "sound_speed", "dropout"}
            for k in spec:
                if k not in allowed:
                    raise ValueError((k,), f"unknown key {k!r}; an altimeter has {', '.join(sorted(allowed))}")
            mount = spec.get("mount", [0.0, self.p["radius"]])
            if not isinstance(mount, (list, tuple)) or len(mount) != 2:
                raise ValueError(("mount",), "expected [x, z] in the body frame")
            mx = _q(quantity, mount[0], "length", ("mount", 0))
            mz = _q(quantity, mount[1], "length", ("mount", 1))
            beta = _q(quantity, spec.get("beam", 0.0), "angle", ("beam",))
            if abs(beta) >= math.pi / 2:
                raise ValueError(("beam",), "the beam angle must stay within ±90 deg of the body vertical")
            sigma = _q(quantity, spec.get("noise", 0.0), "length", ("noise",))
            max_range = _q(quantity, spec.get("max_range", 1000.0), "length", ("max_range",))
            c = _q(quantity, spec.get("sound_speed", 1500.0), "speed", ("sound_speed",))
            dropout = float(spec.get("dropout", 0.0))
            if sigma < 0 or max_range <= 0 or c <= 0 or not 0 <= dropout < 1:
                key = "noise" if sigma < 0 else "max_range" if max_range <= 0 else "sound_speed" if c <= 0 else "dropout"
                raise ValueError((key,), "out of range")
            seabed = self.seabed
            sb, cb = math.sin(beta), math.cos(beta)

            def altimeter(t: float, s: list[float], rng: np.random.Generator) -> tuple[Any, float]:
                x, z, th = s[0], s[1], s[2]
                ct, st = math.cos(th), math.sin(th)
                px = x + mx * ct + mz * st
                pz = z - mx * st + mz * ct
                dx = sb * ct + cb * st
                dz = -sb * st + cb * ct
                r = seabed.raycast(px, pz, dx, dz, max_range)
                if r is None or (dropout and rng.random() < dropout):
                    return None, 2 * max_range / c
                value = r + (rng.normal(0.0, sigma) if sigma else 0.0)
                return max(0.0, value), 2 * r / c

            altimeter.geometry = {"mount": (mx, mz), "beam": beta, "max_range": max_range}  # type: ignore[attr-defined]
            return altimeter
        if kind == "state":
            for k in spec:
                if k != "noise":
                    raise ValueError((k,), f"unknown key {k!r}; a state sensor has 'noise'")
            sigma = float(spec.get("noise", 0.0))

            def nav(t: float, s: list[float], rng: np.random.Generator) -> tuple[Any, float]:
                names = ("x", "z", "theta", "u", "w", "q")
                if sigma:
                    return {n: v + rng.normal(0, sigma) for n, v in zip(names, s)}, 0.0
                return dict(zip(names, s)), 0.0

            return nav
        raise ValueError(("kind",), f"unknown sensor kind {kind!r}; this plant has 'altimeter' and 'state'")

    # ------------------------------------------------------------------ dynamics

    def initial_state(self) -> list[float]:
        return list(self._initial)

    def derivatives(self, t: float, s: list[float], f: list[float]) -> list[float]:
        """ds/dt for thrusts f = (axial, vert_fore, vert_aft) held constant: the kinematics
        η̇ = J(η) ν and ν̇ = M⁻¹ (τ − C(ν) ν − D(ν) ν − g(η)) of eq. 32, τ = B f."""
        x_fore, x_aft = self._thrusters
        dx, dz, du, dw, dq = self._accel(s[2], s[3], s[4], s[5], f[0], f[1] + f[2], -(x_fore * f[1] + x_aft * f[2]))
        return [dx, dz, s[5], du, dw, dq]

    def rk4_step(self, t: float, s: list[float], dt: float, f0: list[float], fm: list[float], f1: list[float]) -> list[float]:
        """One classical Runge-Kutta 4 step of ``derivatives`` from ``t`` to ``t + dt``, the
        thrusts f0 at t, fm at t + dt/2 and f1 at t + dt, fused: the same floating-point
        operations as the four ``derivatives`` calls and the combination
        s + dt/6 (k1 + 2 (k2 + k3) + k4), on floats in local variables (the position x, z,
        which no derivative depends on, is combined only at the end)."""
        return self._rk4(s, dt, f0, fm, f1)

    def rk4_steps(
        self, s: list[float], dt: float, steps: int, cmd: list[float], act0: list[float], decay: list[float] | None
    ) -> list[float]:
        """``steps`` successive ``rk4_step`` calls of length ``dt`` from ``s``, the thrusts
        ``cmd`` held (``decay`` None), or lagged (the host's first-order lags: from ``act0``,
        each half step a + (c − a) g with g the per-input ``decay``, as the host computes its
        u_m and u_1), fused: the same floating-point operations as the host's loop over
        ``rk4_step``, without its per-step lists and calls."""
        return self._rk4_steps(s, dt, steps, cmd, act0, decay)

    def _make_dynamics(self) -> None:
        """Bind ``_accel`` (η̇ and ν̇ of eq. 32 from θ, ν and τ), ``_rk4`` (the fused step) and
        ``_rk4_steps`` (fused steps) as closures over the model's constants."""
        a_, b_, c_, d_ = self._mi
        m11, m13, m22, nm22, du0, ndexp, duu, dw_, dww, dwu, dq_, dqq, rest = self._bias_k
        cx, cz = self.current
        x_fore, x_aft = self._thrusters
        # without a current the relative velocity is ν itself: u - (0 cos θ - 0 sin θ) is u
        # exactly (the subtracted zero is +0) whenever cos θ >= 0; else the general formula
        still = cx == 0.0 and cz == 0.0 and math.copysign(1.0, cx) > 0 and math.copysign(1.0, cz) > 0
        cos, sin, exp = math.cos, math.sin, math.exp

        def accel(th: float, u: float, w: float, q: float, X: float, Z: float, M: float) -> tuple[float, float, float, float, float]:
            # (ẋ, ż, u̇, ẇ, q̇) for generalised forces τ = (X, Z, M); θ̇ = q
            ct = cos(th)
            st = sin(th)
            if still and ct >= 0.0:
                ur = u
                wr = w
            else:
                # relative velocity: the body-frame current subtracted (the paper's Γ_p)
                ur = u - (cx * ct - cz * st)
                wr = w - (cx * st + cz * ct)
            # C(ν) ν + D(ν) ν + g(η), as in Hydrodynamics.bias
            mq = m11 * ur + m13 * q
            au = abs(ur)
            r0 = X - (m22 * wr * q + (du0 * exp(ndexp * au) + duu * au) * ur)
            r1 = Z - (-mq * q + (dw_ + dww * abs(wr) + dwu * au) * wr)
            r2 = M - (nm22 * wr * ur + mq * wr + (dq_ + dqq * abs(q)) * q + rest * st)
            # M⁻¹ (τ − bias)
            return u * ct + w * st, -u * st + w * ct, a_ * r0 + b_ * r2, c_ * r1, b_ * r0 + d_ * r2

        def step(
            x: float,
            z: float,
            th: float,
            u: float,
            w: float,
            q: float,
            dt: float,
            X0: float,
            Z0: float,
            M0: float,
            Xm: float,
            Zm: float,
            Mm: float,
            X1: float,
            Z1: float,
            M1: float,
        ) -> tuple[float, float, float, float, float, float]:
            # one RK4 step of the state under the forces at its start, middle and end
            half = dt / 2
            ax, az, au, aw, aq = accel(th, u, w, q, X0, Z0, M0)
            th2 = th + half * q
            u2 = u + half * au
            w2 = w + half * aw
            q2 = q + half * aq
            bx, bz, bu, bw, bq = accel(th2, u2, w2, q2, Xm, Zm, Mm)
            th3 = th + half * q2
            u3 = u + half * bu
            w3 = w + half * bw
            q3 = q + half * bq
            cx_, cz_, cu, cw, cq = accel(th3, u3, w3, q3, Xm, Zm, Mm)
            th4 = th + dt * q3
            u4 = u + dt * cu
            w4 = w + dt * cw
            q4 = q + dt * cq
            dx, dz, du, dw, dq = accel(th4, u4, w4, q4, X1, Z1, M1)
            sixth = dt / 6
            return (
                x + sixth * (ax + 2.0 * (bx + cx_) + dx),
                z + sixth * (az + 2.0 * (bz + cz_) + dz),
                th + sixth * (q + 2.0 * (q2 + q3) + q4),
                u + sixth * (au + 2.0 * (bu + cu) + du),
                w + sixth * (aw + 2.0 * (bw + cw) + dw),
                q + sixth * (aq + 2.0 * (bq + cq) + dq),
            )

        def rk4(s: list[float], dt: float, f0: list[float], fm: list[float], f1: list[float]) -> list[float]:
            X0 = f0[0]
            Z0 = f0[1] + f0[2]
            M0 = -(x_fore * f0[1] + x_aft * f0[2])
            if fm is f0 and f1 is f0:
                Xm, Zm, Mm, X1, Z1, M1 = X0, Z0, M0, X0, Z0, M0
            else:
                Xm = fm[0]
                Zm = fm[1] + fm[2]
                Mm = -(x_fore * fm[1] + x_aft * fm[2])
                X1 = f1[0]
                Z1 = f1[1] + f1[2]
                M1 = -(x_fore * f1[1] + x_aft * f1[2])
            return list(step(*s, dt, X0, Z0, M0, Xm, Zm, Mm, X1, Z1, M1))

        def rk4_steps(s: list[float], dt: float, steps: int, cmd: list[float], act0: list[float], decay: list[float] | None) -> list[float]:
            # ``step`` once per step, the thrusts as floats (u0, um, u1 as the host's lists would
            # hold them: um = c + (u0 - c) g, u1 = c + (um - c) g)
            x, z, th, u, w, q = s
            c0, c1, c2 = cmd
            lag = decay is not None
            if lag:
                g0, g1, g2 = decay  # type: ignore[misc]
                e0, e1, e2 = act0
            else:
                X0 = Xm = X1 = c0
                Z0 = Zm = Z1 = c1 + c2
                M0 = Mm = M1 = -(x_fore * c1 + x_aft * c2)
            for _ in range(steps):
                if lag:
                    m0 = c0 + (e0 - c0) * g0
                    m1 = c1 + (e1 - c1) * g1
                    m2 = c2 + (e2 - c2) * g2
                    X0 = e0
                    Z0 = e1 + e2
                    M0 = -(x_fore * e1 + x_aft * e2)
                    e0 = c0 + (m0 - c0) * g0
                    e1 = c1 + (m1 - c1) * g1
                    e2 = c2 + (m2 - c2) * g2
                    Xm = m0
                    Zm = m1 + m2
                    Mm = -(x_fore * m1 + x_aft * m2)
                    X1 = e0
                    Z1 = e1 + e2
                    M1 = -(x_fore * e1 + x_aft * e2)
                x, z, th, u, w, q = step(x, z, th, u, w, q, dt, X0, Z0, M0, Xm, Zm, Mm, X1, Z1, M1)
            return [x, z, th, u, w, q]

        self._accel = accel
        self._rk4 = rk4
        self._rk4_steps = rk4_steps

    # ------------------------------------------------------------------ environment queries

    def clearance(self, s: list[float]) -> float:
        """Smallest distance from the hull (a capsule) to the sea bottom; negative in a
        collision: minus how deep the hull reaches into the rock (``Seabed.signed_distance``),
        also once it is wholly under the bottom."""
        x, z, th = s[0], s[1], s[2]
        h = self.p["length"] / 2 - self.p["radius"]
        ct, st = math.cos(th), math.sin(th)
        p = (x - h * ct, z + h * st)
        q = (x + h * ct, z - h * st)
        return self.seabed.signed_distance(p, q) - self.p["radius"]

    def outputs(self, s: list[float]) -> dict[str, float]:
        """Signals recorded beside the state: ``altitude`` is the hull's clearance (the distance
        from the hull to the nearest point of the sea bottom: on a slope, the distance across
        it, which is what the y_d ± Δy_d tube measures)."""
        return {"altitude": self.clearance(s)}

    def figures(
        self,
        ts: Mapping[str, np.ndarray],
        control: Mapping[str, Any],
        ideal: Mapping[str, np.ndarray] | None,
        rays: Mapping[str, Any],
        title: str,
    ) -> dict[str, Any]:
        """Figures of a run, by file name (``mission.png``)."""
        from .auv_figures import mission_figure

        return {"mission.png": mission_figure(self, ts, control, ideal, rays, title)}

    # ------------------------------------------------------------------ control metrics

    METRICS = {"y_d": "length", "tube": "length", "settle": "duration"}

    @classmethod
    def check_metrics(cls, spec: Mapping[str, Any], quantity: Quantity = _plain) -> dict[str, float]:
        """The metric settings ``{y_d, tube (Δy_d), settle}`` as SI floats."""
        out = {}
        for k, v in spec.items():
            if k not in cls.METRICS:
                raise ValueError((k,), f"unknown metric setting {k!r}; known: {', '.join(cls.METRICS)}")
            out[k] = _q(quantity, v, cls.METRICS[k], (k,))
        if "y_d" not in out:
            raise ValueError(("y_d",), "the desired altitude y_d is required for the control metrics")
        return out

    def control_metrics(self, ts: Mapping[str, np.ndarray], spec: Mapping[str, Any], quantity: Quantity, dt: float) -> dict[str, Any]:
        """Bottom-following performance over a recorded run (altitudes of the hull bottom):
        altitude error (all and after ``settle``), time outside y_d ± tube, total variation of
        the pitch rate (chattering), effort ∫ Σ|thrust| dt, minimum altitude."""
        if not spec:
            spec = {"y_d": 0.0, "tube": 1e9}  # no target given: only the target-free metrics mean something
        m = self.check_metrics(spec, quantity)
        y_d = m["y_d"]
        tube = m.get("tube", 0.1 * y_d)
        t = ts["t"] / 1e9
        alt = ts["altitude"]
        err = alt - y_d
        ok = np.isfinite(err)

        def rms_max(mask: np.ndarray) -> dict[str, float | None]:
            e = err[mask & ok]
            return {"rms": float(np.sqrt(np.mean(e * e))), "max": float(np.max(np.abs(e)))} if e.size else {"rms": None, "max": None}

        settled = t >= m.get("settle", 0.0)
        effort = sum(np.abs(ts[n]) for n in self.INPUTS if n in ts)
        return {
            "y_d": y_d,
            "tube": tube,
            "min_altitude": float(np.nanmin(alt)) if alt.size else None,
            "altitude_error": rms_max(np.ones_like(ok)),
            "altitude_error_settled": rms_max(settled),
            "tube_violation_time": float(np.sum(np.abs(err[settled & ok]) > tube) * dt),
            "pitch_rate_variation": float(np.sum(np.abs(np.diff(ts["q"])))) if "q" in ts else None,
            "effort": float(np.sum(effort) * dt) if not np.isscalar(effort) else 0.0,
            "distance": float(ts["x"][-1] - ts["x"][0]) if "x" in ts and ts["x"].size else None,
        }
