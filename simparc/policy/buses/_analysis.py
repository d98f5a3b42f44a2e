"""Helpers shared by the bus kinds' analyses (``BusKind.analyse``)."""

from __future__ import annotations

from collections.abc import Callable
from fractions import Fraction
from typing import Any

from ..schedulers._analysis import overload

__all__ = ["add_delay", "fifo_analysis", "priority_analysis", "streams", "utilisation"]


def utilisation(load: list[tuple[int, int]]) -> Fraction:
    """Σ cost / period of (cost, period) pairs."""
    return sum((Fraction(c, t) for c, t in load), Fraction(0))


def streams(h: Any, msgs: list[Any], jitter: Callable[[Any, Any], int] | None = None) -> dict[str, Any] | str:
    """Each message as an interferer (all its frames), or why one has no activation model."""
    from ...analysis.rta import Interferer

    res = {}
    for y in msgs:
        a = h.act[("message", y.name)]
        if isinstance(a, str):
            return f"message {y.name!r} on the same port is not analysable: {a}"
        res[y.name] = Interferer(sum(h.frames[y.name]), a.t, jitter(y, a) if jitter else a.j)
    return res


def add_delay(r: Any, delay: int) -> Any:
    """A response ``r`` (or None) later by ``delay``."""
    from ...analysis.rta import Response

    return None if r is None else Response(r.actual + delay, r.nominal + delay, r.jobs)


def priority_analysis(h: Any, bus: Any, on: list[Any]) -> dict[tuple[str, str], Any]:
    """CAN and priority-arbitrated shared buses: non-preemptive fixed priority per frame (Davis,
    Burns, Bril & Lukkien 2007); a message of several frames may be overtaken between its frames
    (deferred preemption, the last frame non-preemptive); a lower-priority frame blocks for at
    most its length minus 1 ns."""
    from ...analysis.rta import Item, fp_np_response

    out: dict[tuple[str, str], Any] = {}
    st = streams(h, on)
    for x in on:
        key = ("message", x.name)
        a = h.act[key]
        if isinstance(a, str):
            out[key] = a
            continue
        if isinstance(st, str):
            out[key] = st
            continue
        hp = [st[y.name] for y in on if y is not x and h.msg_prio[y.name] <= h.msg_prio[x.name]]
        lp = [max(h.frames[y.name]) for y in on if y is not x and h.msg_prio[y.name] > h.msg_prio[x.name]]
        fr = h.frames[x.name]
        item = Item(sum(fr), a.t, a.j)
        r = fp_np_response(item, hp, [], max(lp) - 1 if lp else 0, h.horizon, last=fr[-1])
        out[key] = add_delay(r, bus.propagation) or overload(h.horizon, [(i.c, i.t) for i in hp] + [(item.c, item.t)])
    return out


def fifo_analysis(h: Any, bus: Any, on: list[Any]) -> dict[tuple[str, str], Any]:
    """A FIFO-arbitrated shared bus: one FIFO server for every frame (``rta.fifo_response``)."""
    from ...analysis.rta import Item, fifo_response

    out: dict[tuple[str, str], Any] = {}
    st = streams(h, on)
    for x in on:
        key = ("message", x.name)
        a = h.act[key]
        if isinstance(a, str) or isinstance(st, str):
            out[key] = a if isinstance(a, str) else st
            continue
        others = [st[y.name] for y in on if y is not x]
        item = Item(sum(h.frames[x.name]), a.t, a.j)
        r = fifo_response(item, others, h.horizon)
        out[key] = add_delay(r, bus.propagation) or overload(h.horizon, [(i.c, i.t) for i in others] + [(item.c, item.t)])
    return out
