"""The low-level loop: feedback linearisation of the vehicle dynamics (the paper's eq. 36-37).

    Γ_a = ẇ_d − k_a (w − w_d)                       (37)
    Γ   = M Γ_a + C(ν) ν + D(ν) ν + g(η)            (36, Fossen's sign convention)

with the surge held at u0 (u_d = u0) and (w_d, q_d) from the task-function level; Γ = (X, Z, M)
is allocated to the axial and the two vertical thrusters. The controller's vehicle model is
``plant.auv.Hydrodynamics`` with its own (possibly mistuned) coefficients.
"""

from __future__ import annotations

from typing import Any

from plant.auv import Hydrodynamics, allocate

__all__ = ["FeedbackLinearization"]


class FeedbackLinearization:
    """``params: {u0: 3, k_a: 0.15, nav: nav, setpoint: setpoint, model: {...coefficients}}``."""

    def __init__(
        self,
        u0: float = 3.0,
        k_a: float = 0.15,
        nav: str = "nav",
        setpoint: str = "setpoint",
        model: dict[str, float] | None = None,
        feedforward: bool = True,
    ):
        self.u0 = float(u0)
        self.k_a = float(k_a)
        self.nav = nav
        self.setpoint = setpoint
        self.feedforward = feedforward
        self.model = Hydrodynamics(model)

    def step(self, t: float, inputs: dict[str, Any]) -> dict[str, Any]:
        nav = inputs.get(self.nav)
        if not isinstance(nav, dict):
            return {"thrusters": (0.0, 0.0, 0.0)}
        sp = inputs.get(self.setpoint)
        w_d, q_d, dw_d, dq_d = 0.0, 0.0, 0.0, 0.0
        if isinstance(sp, dict):
            w_d, q_d = sp.get("w_d", (0.0, 0.0))
            if self.feedforward:
                dw_d, dq_d = sp.get("wd_dot", (0.0, 0.0))
        u, w, q, th = nav["u"], nav["w"], nav["q"], nav["theta"]
        k = self.k_a
        a = (-k * (u - self.u0), dw_d - k * (w - w_d), dq_d - k * (q - q_d))
        m = self.model
        ma = m.mass_times(a)
        b = m.bias(th, u, w, q)
        tau = (ma[0] + b[0], ma[1] + b[1], ma[2] + b[2])
        f = allocate(tau, m.p["x_fore"], m.p["x_aft"])
        return {"thrusters": f, "tau": tau}
