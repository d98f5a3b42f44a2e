"""A zenoh session for co-simulation, the master's lockstep request, a node's serving loop."""

from __future__ import annotations

import json
import re
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

from ..contracts import ContractError
from ..errors import ConfigError, Issue, PeerError
from .protocol import PROTOCOL_VERSION, decode, encode

__all__ = ["Link", "Node", "open_session", "serve"]


def _zenoh() -> Any:
    try:
        import zenoh
    except ImportError:  # pragma: no cover - depends on the installation
        raise PeerError("co-simulation needs eclipse-zenoh: pip install 'simparc[cosim]'") from None
    return zenoh


def open_session(listen: Sequence[str] = (), connect: Sequence[str] = (), config: str | None = None) -> Any:
    """A zenoh peer session: on ``listen`` endpoints, connecting to ``connect`` ones, multicast
    scouting off (peers are found by their endpoints; a router is one more endpoint)."""
    zenoh = _zenoh()
    conf = _config_file(zenoh, config) if config else None
    try:
        conf = conf if conf is not None else zenoh.Config()
        if not config:
            conf.insert_json5("mode", '"peer"')
            conf.insert_json5("scouting/multicast/enabled", "false")
        if listen:
            conf.insert_json5("listen/endpoints", json.dumps(list(listen)))
        if connect:
            conf.insert_json5("connect/endpoints", json.dumps(list(connect)))
        return zenoh.open(conf)
    except Exception as exc:  # zenoh raises its own ZError for bad endpoints or busy ports
        where = ", ".join([*(f"listen {e}" for e in listen), *(f"connect {e}" for e in connect)]) or "defaults"
        raise PeerError(f"cannot open a zenoh session ({where}): {exc}") from None


#: the longest peer error message kept whole (the rest is cut, with a note)
MAX_ERROR = 500
#: a node refuses another simulator's hello while its run had a request this recently (s)
ACTIVE_S = 30.0
#: the longest wait for the answer to a bye (s): a peer told bye after an error is there
BYE_S = 1.0


def shorten(text: str, limit: int = MAX_ERROR) -> str:
    """``text`` on one line, cut at ``limit`` characters with a note of how much was left out."""
    flat = " ".join(text.split())
    if len(flat) <= limit:
        return flat
    return f"{flat[:limit]}... ({len(flat) - limit:,} more characters)"


def _config_file(zenoh: Any, path: str) -> Any:
    """A zenoh configuration file, read; a bad one is a ``ConfigError`` naming its line."""
    try:
        return zenoh.Config.from_file(path)
    except Exception as exc:  # zenoh's ZError, with a multi-line parser report
        text = str(exc)
        m = re.search(r"-->\s*(\d+):(\d+)", text) or re.search(r"Location \{ line: (\d+), column: (\d+) \}", text)
        notes = [ln.strip()[1:].strip() for ln in text.splitlines() if ln.strip().startswith("=")]
        why = notes[0] if notes else (text.splitlines() or [""])[0]
        # a value of the wrong kind is reported by serde as Message { msg: "...", location: ... }
        serde = re.search(r'msg: "((?:[^"\\]|\\.)*)"', why)
        if serde:
            why = serde.group(1)
        why = re.sub(r"\s+at\s+\S+\.rs:\d+\.?$", "", why).strip() or type(exc).__name__
        raise ConfigError(
            [Issue(path, int(m.group(1)) if m else None, "", f"not a valid zenoh configuration: {shorten(why, 200)}")]
        ) from None


class Link:
    """The master's side: sequenced requests to one peer's queryable, retried until ``timeout``.

    A retried request carries the same sequence number, so a node that already answered it
    sends the same reply again instead of stepping twice.
    """

    def __init__(self, session: Any, key: str, who: str, timeout: float, master: str | None = None):
        self.session = session
        self.key = key
        self.who = who
        self.timeout = timeout
        #: the simulator's id, sent with every request (a node tells two simulators apart)
        self.master = master
        self.seq = 0
        self.exchanges = 0
        #: the peer's answer to the last request was a well-formed error: it is there and sane,
        #: so it can be told bye (a silent or garbled peer is not)
        self.answered_error = False

    def request(self, doc: dict[str, Any], waiting: str = "stopped answering", timeout: float | None = None) -> dict[str, Any]:
        """Send ``doc`` (its ``seq`` is set here) and return the peer's reply, checked; within
        the link's timeout, or ``timeout`` seconds if shorter."""
        doc["seq"] = self.seq
        doc["v"] = PROTOCOL_VERSION
        if self.master is not None:
            doc["master"] = self.master
        try:
            payload = encode(doc)
        except (TypeError, ValueError) as exc:
            raise PeerError(f"cannot send to {self.who}: {exc}") from None
        deadline = time.monotonic() + (self.timeout if timeout is None else min(timeout, self.timeout))
        self.answered_error = False
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise PeerError(f"{self.who} {waiting}: no reply on {self.key} within {self.timeout:g} s")
            replies = list(self.session.get(self.key, payload=payload, timeout=remaining))
            if not replies:
                time.sleep(min(0.02, max(0.0, deadline - time.monotonic())))
                continue
            answers = [r for r in replies if r.ok is not None]
            if len(answers) > 1:
                # only answers count: an error reply (zenoh's own timeout, made on this side, with
                # no replier) is no node
                repliers = {str(getattr(r, "replier_id", None) or i) for i, r in enumerate(answers)}
                if len(repliers) > 1:
                    raise PeerError(f"{len(repliers)} nodes answer on {self.key}: give each co-simulation its own --run-id")
                # one node's reply delivered twice (it resumed after a stop): the same answer
            rep = answers[0] if answers else replies[0]
            if rep.ok is None:
                why = rep.err.payload.to_bytes().decode(errors="replace")[:200]
                if why.lower().startswith("timeout"):
                    continue  # zenoh's own timeout: the deadline decides
                raise PeerError(f"{self.who} failed: {why}")
            out = decode(rep.ok.payload.to_bytes(), self.who)
            if "error" in out:
                self.answered_error = True
                why = shorten(str(out["error"]))
                if out.get("fault") == "code":  # the peer is fine; the user's code on it failed
                    raise ContractError(f"{why} (on {self.who})")
                raise PeerError(f"{self.who}: {why}")
            if out.get("seq") != self.seq:
                raise PeerError(f"{self.who} answered request {out.get('seq')!r} instead of {self.seq}")
            self.seq += 1
            self.exchanges += 1
            return out


def serve(session: Any, key: str, handle: Callable[[bytes], bytes]) -> Any:
    """Answer queries on ``key`` with ``handle(payload) -> reply payload``, one at a time;
    returns the queryable (undeclared when the session closes)."""
    lock = threading.Lock()

    def on_query(query: Any) -> None:
        data = query.payload.to_bytes() if query.payload is not None else b""
        with lock:
            reply = handle(data)
        query.reply(query.key_expr, reply)

    return session.declare_queryable(key, on_query)


class Node:
    """A node's side of the protocol: hello, sequence numbers, the last reply kept for a retry.

    ``start(hello) -> dict`` opens a run (the reply's fields), ``step(request) -> dict`` answers
    one step; either raises ``PeerError`` (or ``ValueError``) to reply an error. ``done`` is set
    when a run says bye.
    """

    def __init__(self, start: Callable[[dict[str, Any]], dict[str, Any]], step: Callable[[dict[str, Any]], dict[str, Any]]):
        self.start = start
        self.step = step
        self.running = False
        self.expect = 0
        self.last: tuple[int, bytes] | None = None
        self.done = threading.Event()
        self.runs = 0
        #: the simulator of the current run (its ``master`` id) and when it was last heard
        self.master: str | None = None
        self.heard = 0.0

    def handle(self, data: bytes) -> bytes:
        seq: Any = None
        try:
            doc = decode(data, "the simulator")
            seq = doc.get("seq")
            op = doc.get("op")
            if not isinstance(seq, int):
                raise PeerError("request without an integer 'seq'")
            master = doc.get("master")
            now = time.monotonic()
            if op == "hello":
                idle = now - self.heard
                if self.running and master is not None and self.master not in (None, master) and idle < ACTIVE_S:
                    raise PeerError(
                        f"another simulator is running on this node (run id {doc.get('run')!r}, its last request {idle:.1f} s ago, "
                        f"no bye yet): give each simulator its own --run-id; if that simulator is gone, the node takes a new "
                        f"run {ACTIVE_S:g} s after its last request"
                    )
                body = self.start(doc)
                self.master = master
                self.running = True
                self.runs += 1
                self.done.clear()
                self.expect = 1
            else:
                if not self.running:
                    raise PeerError(f"'{op}' before 'hello'")
                if master is not None and self.master is not None and master != self.master:
                    raise PeerError(
                        "another simulator has started a run on this node with the same run id: give each simulator its own --run-id"
                    )
                if self.last is not None and seq == self.last[0]:
                    return self.last[1]  # a retried request: the same answer, no second step
                if seq != self.expect:
                    raise PeerError(f"request {seq} out of order (expected {self.expect}): is another simulator using the same run id?")
                if op == "step":
                    body = self.step(doc)
                elif op == "bye":
                    body = {}
                    self.running = False
                    self.done.set()
                else:
                    raise PeerError(f"unknown op {op!r}")
                self.expect += 1
            out = encode({"v": PROTOCOL_VERSION, "seq": seq, **body})
            self.heard = now
        except Exception as exc:  # a bad request, or the node's plant or code failing on it: an error reply, never silence
            fault = {"fault": "code"} if isinstance(exc, ContractError) else {}
            return encode({"v": PROTOCOL_VERSION, "seq": seq, "error": str(exc) or type(exc).__name__, **fault})
        self.last = (seq, out)
        return out
