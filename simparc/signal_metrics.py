"""Control metrics of any recorded signal: step-response figures and error integrals.

The step figures follow python-control's ``step_info`` (``control.timeresp.step_info``,
python-control 0.10) applied to the deviation ``y(t) − y(t0)`` from the step instant ``t0``,
with the final value ``r − y(t0)`` (``r`` the reference, the value the loop is asked to reach,
rather than python-control's last sample), times counted from ``t0``:

- rise time: from the first sample at or beyond 10 % of the final value to the first at or
  beyond 90 % (``rise`` limits);
- settling time: the first sample after the last one outside ±2 % of the final value
  (``settling``), ``None`` if the last sample is still outside;
- overshoot: ``100 (max(sgn·y) − |final|) / |final|`` %, 0 when never beyond; undershoot:
  ``−100 min(sgn·y) / final`` % when the response goes the wrong way first, else 0;
- peak, peak time: the largest ``|y − y(t0)|`` (the change, whichever way the step goes) and its
  first instant;
- steady-state error: ``r − y`` at the last sample.

Rows where the signal or the reference has no value (NaN: a task's signal before its first job)
are left out. The integrals use the error ``e = r − y`` on the recorded samples from ``t0``
(trapezoids):
IAE = ∫|e| dt, ISE = ∫e² dt, ITAE = ∫(t − t0)|e| dt. A tracking metric (``kind: tracking``,
the reference a number or another recorded signal) gives the integrals; both give the rms and
the largest |e|. Without samples after ``t0`` (or with a zero step) the step figures are ``None``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

__all__ = ["error_integrals", "signal_metrics", "step_info"]


def _trapezoid(y: np.ndarray, t: np.ndarray) -> float:
    if y.size < 2:
        return 0.0
    return float(np.sum((y[1:] + y[:-1]) * np.diff(t)) / 2.0)


def step_info(
    t: np.ndarray, y: np.ndarray, final: float, settling: float = 0.02, rise: Sequence[float] = (0.1, 0.9)
) -> dict[str, float | None]:
    """python-control's step figures of ``y`` (a deviation from its value at ``t[0]``, times
    from ``t[0]``) towards ``final`` (see the module); ``None`` where they do not exist."""
    out: dict[str, float | None] = dict.fromkeys(("rise_time", "settling_time", "overshoot", "undershoot", "peak", "peak_time"))
    if y.size == 0 or final == 0 or not np.isfinite(final):
        return out
    t = t - t[0]
    sgn = np.sign(final)
    lo = np.nonzero(sgn * (y - rise[0] * final) >= 0)[0]
    hi = np.nonzero(sgn * (y - rise[1] * final) >= 0)[0]
    if lo.size and hi.size:
        out["rise_time"] = float(t[hi[0]] - t[lo[0]])
    outside = np.nonzero(np.abs(y / final - 1) >= settling)[0]
    settled = 0 if outside.size == 0 else int(outside[-1]) + 1
    out["settling_time"] = float(t[settled]) if settled < t.size else None
    dy = float(np.abs((sgn * y).max())) - abs(final)
    out["overshoot"] = float(abs(100.0 * dy / final)) if dy > 0 else 0.0
    y_us = float(y[int((sgn * y).argmin())])
    out["undershoot"] = float(-100.0 * y_us / final) if sgn * y_us < 0 else 0.0
    k = int(np.abs(y).argmax())
    out["peak"] = float(abs(y[k]))
    out["peak_time"] = float(t[k])
    return out


def error_integrals(t: np.ndarray, e: np.ndarray) -> dict[str, float | None]:
    """IAE, ISE and ITAE of the error ``e`` over ``t`` (from ``t[0]``), its rms and max |e|."""
    if e.size == 0:
        return dict.fromkeys(("iae", "ise", "itae", "rms", "max"))
    a = np.abs(e)
    return {
        "iae": _trapezoid(a, t),
        "ise": _trapezoid(e * e, t),
        "itae": _trapezoid((t - t[0]) * a, t),
        "rms": float(np.sqrt(np.mean(e * e))),
        "max": float(a.max()),
    }


def signal_metrics(ts: Mapping[str, np.ndarray], specs: Sequence[Any]) -> tuple[dict[str, Any], list[str]]:
    """The metrics of each ``SignalMetric`` in ``specs`` over the timeseries ``ts`` (``t`` in ns,
    signals in SI units), by the metric's name; and the warnings (a signal not recorded)."""
    out: dict[str, Any] = {}
    warnings: list[str] = []
    t_all = np.asarray(ts["t"], dtype=np.int64)
    for spec in specs:
        name = spec.name or spec.signal
        missing = [s for s in (spec.signal, spec.reference) if isinstance(s, str) and s not in ts]
        if missing:
            warnings.append(f"plant.metrics {name!r}: no signal {missing[0]!r} was recorded (its metrics are null)")
            out[name] = None
            continue
        y = np.asarray(ts[spec.signal], dtype=float)
        r = np.asarray(ts[spec.reference], dtype=float) if isinstance(spec.reference, str) else np.full(y.shape, float(spec.reference))
        # from the step instant, the rows where both have a value (a task's signal has none
        # before its first job)
        keep = (t_all >= spec.start) & np.isfinite(y) & np.isfinite(r)
        if not keep.any():
            warnings.append(f"plant.metrics {name!r}: no row from t = {spec.start / 1e9:g} s on has a value of {spec.signal!r}")
        t, y, r = t_all[keep] / 1e9, y[keep], r[keep]
        e = r - y
        m: dict[str, Any] = {}
        if spec.kind == "step" and y.size:
            m.update(step_info(t, y - y[0], float(r[0] - y[0]), spec.settling, spec.rise))
            m["steady_state_error"] = float(e[-1])
        elif spec.kind == "step":
            m.update(step_info(t, y, 0.0))
            m["steady_state_error"] = None
        m.update(error_integrals(t, e))
        out[name] = m
    return out, warnings
