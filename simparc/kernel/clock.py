"""The kernel's only door into SimPy 4's internals (pinned ``simpy>=4.1,<5``).

Every other kernel module uses SimPy's public API (``env.now``, ``Timeout``, ``ev.value``) and,
where the hot path needs more, what this module hands out: the ``Wake`` event, ``event_queue``
(to look at the earliest queued time), ``make_push`` (to queue a triggered event directly),
``run_ahead`` / ``run_fused`` (to advance the clock without a queue round trip) and
``schedule_late``, and the ``WakeCalendar`` of the CPUs' wake-ups. Only this module knows the
names of the internals (``Environment._queue``, ``_now``, ``_eid``, ``Event._ok``/``_value``)
and the layout of a queue entry, ``(time, priority, eid, event)``; a SimPy upgrade that changes
them is fixed here.

The hot path binds what it needs once (``event_queue``, ``make_push`` in a component's
constructor) instead of calling through a wrapper per event.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from heapq import heappop, heappush
from typing import Any, Protocol

from simpy.core import Environment
from simpy.events import NORMAL, Event

__all__ = [
    "LATE",
    "Wake",
    "WakeCalendar",
    "Waker",
    "event_queue",
    "make_push",
    "new_wake",
    "run_ahead",
    "run_fused",
    "schedule_late",
]

#: SimPy priority after NORMAL: dispatch decisions come last at an instant
LATE = 2


class Wake(Event):
    """A bare triggered event for the kernel's own timers; ``token`` is its owner's tag.

    Created without ``__init__`` (``new_wake``) and queued with a push (``make_push``); once
    processed (its ``callbacks`` are then None) its owner may queue it again.
    """

    _ok = True
    token: int
    owner: Any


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
    queued so far for ``t``: what ``env.schedule`` does, at an absolute time. An event may be
    queued again from one of its own callbacks (a bus port's frame end starts the next frame):
    ``Environment.step`` takes the callbacks off the event before it calls them."""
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


class Waker(Protocol):
    """What the ``WakeCalendar`` calls: an owner of wake-ups (a CPU)."""

    #: the tag of its one valid wake-up (an entry with another token is stale)
    token: int
    #: ``wake`` processes its own later wake-ups too and returns the time it reached
    #: (``run_fused``), else it returns the time of one to run at once or -1 (``run_ahead``)
    fused: bool

    def wake(self, now: int) -> int: ...


#: at most this many wake-ups are queued in SimPy's queue as their own events
_ALONE = 4


class WakeCalendar:
    """The CPUs' wake-ups, kept out of SimPy's queue: entries ``(eid, owner, token)`` in one
    bucket per pending time (a heap of the times), whose ``eid`` is drawn from SimPy's own event
    counter, so each entry has the place among SimPy's events that a queued NORMAL event pushed
    at that moment would have. A bucket is in eid order by construction (every push draws a
    larger eid), so many CPUs waking at one instant cost an append and a pop each, not a heap
    operation among all of them.

    SimPy's queue holds one bare event at the key ``(time, NORMAL, eid)`` of the earliest entry;
    when it fires, the entries are processed in one loop while each precedes every queued event
    (the same order as one ``env.step()`` each), and a new event stands for the next earliest.
    An entry whose owner has re-armed since (another token) is dropped when reached, as a stale
    queued event is ignored when it fires. While the loop runs, "something else happens now"
    means SimPy's queue or a bucket has an entry at now (``times[0] == now``). While no bucket
    exists and fewer than ``_ALONE`` wake-ups are queued as their own events, a wake-up is
    queued in SimPy's queue as its own event instead (a few CPUs: no bucket, no standing event).
    """

    __slots__ = ("_alone", "_eid", "_firing", "_queue", "_spare", "buckets", "env", "standing", "times")

    def __init__(self, env: Environment):
        self.env = env
        self._queue = env._queue
        self._eid = env._eid
        #: the pending times (a heap; each has a non-empty bucket)
        self.times: list[int] = []
        #: the pending wake-ups by time: (eid, owner, token), in eid order
        self.buckets: dict[int, deque[tuple[int, Waker, int]]] = {}
        #: eids of the entries that have an event standing for them in SimPy's queue
        self.standing: set[int] = set()
        self._spare: Wake | None = None  # a processed event, reused
        self._alone = 0  # wake-ups queued as their own events, not processed yet
        self._firing = False  # in the loop: it stands for the earliest entry when it ends

    def _event(self) -> Wake:
        ev = self._spare
        if ev is None:
            return Event.__new__(Wake)
        self._spare = None
        return ev

    def push(self, t: int, owner: Waker, token: int) -> None:
        """A wake-up of ``owner`` at ``t`` (absolute), tagged ``token``."""
        times = self.times
        if not times and self._alone < _ALONE:  # one of a few: its own event in SimPy's queue
            self._alone += 1
            ev = self._spare
            if ev is None:
                ev = Event.__new__(Wake)
            else:
                self._spare = None
            ev.callbacks = [self._direct]
            ev.owner = owner
            ev.token = token
            heappush(self._queue, (t, NORMAL, next(self._eid), ev))
            return
        eid = next(self._eid)
        bucket = self.buckets.get(t)
        if bucket is not None:
            bucket.append((eid, owner, token))  # after the bucket's first: nothing to stand for
            return
        self.buckets[t] = deque(((eid, owner, token),))
        heappush(times, t)
        if times[0] == t and not self._firing:
            self._stand(t, eid)

    def _direct(self, ev: Wake) -> None:
        self._spare = ev
        self._alone -= 1
        owner = ev.owner
        if ev.token != owner.token:
            return  # stale: re-armed since
        env = self.env
        if owner.fused:
            env._now = owner.wake(env._now)
        else:
            t = owner.wake(env._now)
            while t >= 0:
                env._now = t
                t = owner.wake(t)

    def due(self, now: int) -> bool:
        """Some wake-up (maybe stale) is pending at ``now`` (none is ever earlier)."""
        times = self.times
        return bool(times) and times[0] <= now

    def _stand(self, t: int, eid: int) -> None:
        """Put an event for the entry ``eid`` (at ``t``) in SimPy's queue, at that entry's key."""
        if eid in self.standing:
            return
        self.standing.add(eid)
        ev = self._event()
        ev.callbacks = [self._fire]
        ev.token = eid
        heappush(self._queue, (t, NORMAL, eid, ev))

    def _fire(self, ev: Wake) -> None:
        self._spare = ev
        self.standing.discard(ev.token)
        self._firing = True  # wake-ups pushed meanwhile need no event of their own
        try:
            self._loop()
        finally:
            self._firing = False
            times = self.times
            if times:
                t = times[0]
                self._stand(t, self.buckets[t][0][0])

    def _loop(self) -> None:
        """Process the entries while each precedes every event in SimPy's queue."""
        times = self.times
        buckets = self.buckets
        queue = self._queue
        env = self.env
        standing = self.standing
        while times:
            t = times[0]
            bucket = buckets[t]
            eid, owner, token = bucket[0]
            if queue:
                q = queue[0]
                qt = q[0]
                if t > qt or (t == qt and (q[1] < NORMAL or (q[1] == NORMAL and q[2] < eid))):
                    return  # a SimPy event comes first
                if q[2] == eid:  # the event standing for this entry: it is processed now
                    heappop(queue)
                    standing.discard(eid)
            bucket.popleft()
            if not bucket:
                heappop(times)
                del buckets[t]
            if token != owner.token:
                continue  # stale: re-armed since
            env._now = t
            if owner.fused:
                env._now = owner.wake(t)
            else:
                t = owner.wake(t)
                while t >= 0:
                    env._now = t
                    t = owner.wake(t)
