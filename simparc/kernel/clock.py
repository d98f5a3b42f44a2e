"""The kernel's only door into SimPy 4's internals (pinned ``simpy>=4.1,<5``).

Every other kernel module uses SimPy's public API (``env.now``, ``Timeout``, ``ev.value``) and,
where the hot path needs more, what this module hands out: the ``Wake`` event, ``event_queue``
(to look at the earliest queued time), ``make_push`` (to queue a triggered event directly),
``run_ahead`` / ``run_fused`` (to advance the clock without a queue round trip) and
``schedule_late``. Only this module knows the names of the internals (``Environment._queue``,
``_now``, ``_eid``, ``Event._ok``/``_value``) and the layout of a queue entry, ``(time,
priority, eid, event)``; a SimPy upgrade that changes them is fixed here.

The hot path binds what it needs once (``event_queue``, ``make_push`` in a component's
constructor) instead of calling through a wrapper per event.
"""

from __future__ import annotations

from collections.abc import Callable
from heapq import heappush
from typing import Any

from simpy.core import Environment
from simpy.events import NORMAL, Event

__all__ = ["LATE", "Wake", "event_queue", "make_push", "new_wake", "run_ahead", "run_fused", "schedule_late"]

#: SimPy priority after NORMAL: dispatch decisions come last at an instant
LATE = 2


class Wake(Event):
    """A bare triggered event for the kernel's own timers; ``token`` is its owner's tag.

    Created without ``__init__`` (``new_wake``) and queued with a push (``make_push``); once
    processed (its ``callbacks`` are then None) its owner may queue it again.
    """

    _ok = True
    token: int


def new_wake() -> Wake:
    """A fresh ``Wake`` (set its ``callbacks`` and ``token`` before pushing it)."""
    return Event.__new__(Wake)


def event_queue(env: Environment) -> list[tuple[Any, ...]]:
    """SimPy's event heap of ``env`` (the same list for the whole run): ``queue[0][0]`` is the
    time of the earliest queued event; an empty list means nothing is queued."""
    return env._queue


def make_push(env: Environment) -> Callable[[int, Event], None]:
    """``push(t, ev)``: queue the triggered event ``ev`` (a ``Wake``, or a processed event being
    reused with new ``callbacks``) at absolute time ``t``, NORMAL priority, after every event
    queued so far for ``t``: what ``env.schedule`` does, at an absolute time."""
    queue = env._queue
    eid = env._eid

    def push(t: int, ev: Event) -> None:
        heappush(queue, (t, NORMAL, next(eid), ev))

    return push


def run_ahead(env: Environment, wake: Callable[[int], int]) -> None:
    """Call ``wake(now)``; while it returns a time ``t >= 0``, advance the clock to ``t`` and call
    it again. ``wake`` returns a time only if it is earlier than every queued event: nothing
    else can happen before it, so this is exactly the next ``env.step()`` without the queue."""
    t = wake(env._now)
    while t >= 0:
        env._now = t
        t = wake(t)


def run_fused(env: Environment, loop: Callable[[int], int]) -> None:
    """Call ``loop(now)``: it processes its owner's wake-ups itself, each earlier than every
    queued event (what ``run_ahead`` does, in one call instead of one per wake-up), and
    returns the time of the last one; the clock is left there, as after as many ``env.step()``."""
    env._now = loop(env._now)


def schedule_late(env: Environment, callback: Callable[[Event], None]) -> None:
    """Call ``callback`` at the current instant after every NORMAL event of it (priority LATE)."""
    ev = Event(env)
    ev._ok = True
    ev._value = None
    ev.callbacks.append(callback)
    env.schedule(ev, LATE, 0)  # type: ignore[arg-type]
