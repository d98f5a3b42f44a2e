"""``switched``: full-duplex links through one store-and-forward switch."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from ..base import BusKind
from ._analysis import streams

__all__ = ["Switched"]


class Switched(BusKind):
    """The sender CPU's uplink (port i), then after ``propagation + switch_delay`` the receiver
    CPU's output port (port n + j), each FIFO; messages split into ``frame_payload`` frames."""

    name = "switched"
    summary = "store-and-forward switch: sender uplink, then receiver port, FIFO (switch_delay)"
    keys = ("frame_payload", "switch_delay")

    @classmethod
    def ports(cls, bus: Any, cpus: Sequence[str], layout: Any) -> list[tuple[str, bool]]:
        """An uplink per cpu, then an output port per cpu."""
        return [(f"{c}->switch", True) for c in cpus] + [(f"switch->{c}", True) for c in cpus]

    @classmethod
    def layout(cls, bus: Any, cpus: Sequence[str]) -> int:
        """The number of cpus."""
        return len(cpus)

    @classmethod
    def first_port(cls, bus: Any, layout: Any, src: int, dst: int) -> int:
        """The sender's uplink."""
        return src

    @classmethod
    def next_hop(cls, bus: Any, layout: Any, hop: int, src: int, dst: int) -> tuple[int, int] | None:
        """From the uplink to the receiver's output port."""
        return (layout + dst, bus.propagation + bus.switch_delay) if hop == 0 else None

    @classmethod
    def method(cls, bus: Any) -> str:
        """Two FIFO hops."""
        return "switched, 2 FIFO hops (safe)"

    @classmethod
    def analyse(cls, h: Any, bus: Any, on: list[Any]) -> dict[tuple[str, str], Any]:
        """Store and forward: the sender's uplink (FIFO), then propagation and the switch delay,
        then the receiver's output port (FIFO), then propagation. The output port sees each
        message with the jitter it leaves the uplink with (R'_1 − Σ frames). Latency bound
        R = R_1 + prop + switch_delay + R_2 + prop (each hop from its actual arrival)."""
        from ...analysis.rta import Item, Response, fifo_response

        out: dict[tuple[str, str], Any] = {}
        src = {x.name: h.task_by[x.from_].cpu for x in on}
        dst = {x.name: h.task_by[x.to].cpu for x in on}
        hop1: dict[str, Any] = {}
        for x in on:
            a = h.act[("message", x.name)]
            if isinstance(a, str):
                hop1[x.name] = a
                continue
            port = [y for y in on if src[y.name] == src[x.name]]
            st = streams(h, port)
            if isinstance(st, str):
                hop1[x.name] = st
                continue
            item = Item(sum(h.frames[x.name]), a.t, a.j)
            others = [st[y.name] for y in port if y is not x]
            r = fifo_response(item, others, h.horizon)
            hop1[x.name] = r if r is not None else f"overload on the uplink of cpu {src[x.name]!r}"
        for x in on:
            key = ("message", x.name)
            r1 = hop1[x.name]
            if isinstance(r1, str):
                out[key] = r1
                continue
            port = [y for y in on if dst[y.name] == dst[x.name]]
            bad = next((y for y in port if isinstance(hop1[y.name], str)), None)
            if bad is not None:
                out[key] = f"message {bad.name!r} sharing the output port to {dst[x.name]!r} is not analysable: {hop1[bad.name]}"
                continue
            a = h.act[key]

            def j2(y: Any, _a: Any) -> int:
                return hop1[y.name].nominal - sum(h.frames[y.name])

            st = streams(h, port, j2)
            item = Item(sum(h.frames[x.name]), a.t, j2(x, a))
            others = [st[y.name] for y in port if y is not x]  # type: ignore[index]
            r2 = fifo_response(item, others, h.horizon)
            if r2 is None:
                out[key] = f"overload on the output port to cpu {dst[x.name]!r}"
                continue
            fixed = 2 * bus.propagation + bus.switch_delay
            out[key] = Response(r1.actual + fixed + r2.actual, r1.nominal + fixed + r2.actual, r1.jobs)
        return out
