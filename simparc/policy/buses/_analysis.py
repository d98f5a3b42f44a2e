"""Helpers shared by the bus kinds' analyses (``BusKind.analyse``)."""

from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Callable
from itertools import accumulate
from typing import Any

from ..schedulers._analysis import above_one, overload, overload_text, shown, utilisation

__all__ = ["add_delay", "fifo_analysis", "priority_analysis", "streams", "utilisation"]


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
    if isinstance(st, str):
        return {("message", x.name): h.act[("message", x.name)] if isinstance(h.act[("message", x.name)], str) else st for x in on}
    # the messages by priority (ties in the model's order): a message's higher-or-equal ones are
    # a prefix, its lower ones the rest; their utilisations summed once, as prefixes
    prio = {y.name: h.msg_prio[y.name] for y in on}
    order = sorted(on, key=lambda y: prio[y.name])
    keys = [prio[y.name] for y in order]
    u_prefix = list(accumulate((st[y.name].c / st[y.name].t for y in order), initial=0.0))
    longest = [max(h.frames[y.name]) for y in order]
    lp_max = list(accumulate(reversed(longest), max))[::-1] + [0]  # lp_max[k]: the longest frame from k on
    for x in on:
        key = ("message", x.name)
        a = h.act[key]
        if isinstance(a, str):
            out[key] = a
            continue
        k = bisect_right(keys, prio[x.name])  # order[:k]: x and the messages at its priority or above
        fr = h.frames[x.name]
        item = Item(sum(fr), a.t, a.j)
        level_load = order[:k]  # x and those at its priority or above

        def load(level_load: list[Any] = level_load) -> list[tuple[int, int]]:
            return [(st[y.name].c, st[y.name].t) for y in level_load]  # x's stream is the item

        if above_one(u_prefix[k], load):  # the busy window cannot close: no iteration needed
            out[key] = overload_text(shown(u_prefix[k], load), True, h.horizon)
            continue
        hp = [st[y.name] for y in level_load if y is not x]
        blocking = lp_max[k] - 1 if k < len(order) else 0
        r = fp_np_response(item, hp, [], blocking, h.horizon, last=fr[-1])
        out[key] = add_delay(r, bus.propagation) or overload(h.horizon, load())
    return out


def fifo_analysis(h: Any, bus: Any, on: list[Any]) -> dict[tuple[str, str], Any]:
    """A FIFO-arbitrated shared bus: one FIFO server for every frame (``rta.fifo_response``)."""
    from ...analysis.rta import Item, fifo_response

    out: dict[tuple[str, str], Any] = {}
    st = streams(h, on)
    everyone = [] if isinstance(st, str) else [(i.c, i.t) for i in st.values()]
    u_all = math.fsum(c / t for c, t in everyone)
    # one FIFO for all: above 1, no message's busy window can close
    overloaded = overload_text(shown(u_all, lambda: everyone), True, h.horizon) if everyone and above_one(u_all, lambda: everyone) else None
    for x in on:
        key = ("message", x.name)
        a = h.act[key]
        if isinstance(a, str) or isinstance(st, str):
            out[key] = a if isinstance(a, str) else st
            continue
        item = Item(sum(h.frames[x.name]), a.t, a.j)
        if overloaded is not None:
            out[key] = overloaded
            continue
        others = [st[y.name] for y in on if y is not x]
        r = fifo_response(item, others, h.horizon)
        out[key] = add_delay(r, bus.propagation) or overload(h.horizon, [(i.c, i.t) for i in others] + [(item.c, item.t)])
    return out
