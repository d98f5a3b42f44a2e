"""The lockstep protocol's constants, key expressions and payloads (docs/cosim-protocol.md).

Payloads are UTF-8 JSON objects. Virtual time is an integer count of nanoseconds; floats are
written with enough digits to round-trip exactly (Python's ``repr``), NaN and infinities as the
JSON5 tokens ``NaN``, ``Infinity`` and ``-Infinity``.
"""

from __future__ import annotations

import json
import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from ..errors import PeerError

__all__ = [
    "DEFAULT_PLANT_ENDPOINT",
    "DEFAULT_TASK_ENDPOINT",
    "DEFAULT_WATCH_ENDPOINT",
    "PROTOCOL_VERSION",
    "CosimOptions",
    "check_endpoint",
    "check_endpoints",
    "check_run_id",
    "decode",
    "encode",
    "plant_key",
    "task_key",
    "telemetry_key",
]

#: bumped on any incompatible change of a payload; checked by every hello
PROTOCOL_VERSION = 1
DEFAULT_PLANT_ENDPOINT = "tcp/127.0.0.1:7447"
DEFAULT_TASK_ENDPOINT = "tcp/127.0.0.1:7448"
#: where the simulator listens for telemetry watchers unless told otherwise
DEFAULT_WATCH_ENDPOINT = "tcp/127.0.0.1:7446"
_RUN_ID = re.compile(r"^[A-Za-z0-9_\-]+$")


@dataclass(frozen=True)
class CosimOptions:
    """How the simulator reaches its peers.

    ``connect``/``listen``: zenoh endpoints (the defaults: connect to a plant node on
    ``tcp/127.0.0.1:7447`` and task nodes on ``tcp/127.0.0.1:7448``); ``run_id``: the name that
    keeps concurrent co-simulations apart; ``timeout``: seconds an exchange may take, retries
    included, before the peer is declared gone; ``local_plant``: keep the plant in-process
    (only the ``zenoh://`` tasks are remote); ``config``: a zenoh configuration file used as the
    base; ``telemetry``: publish samples, job events and metrics.
    """

    connect: tuple[str, ...] = ()
    listen: tuple[str, ...] = ()
    run_id: str = "default"
    timeout: float = 10.0
    local_plant: bool = False
    config: str | None = None
    telemetry: bool = True

    def __post_init__(self) -> None:
        check_run_id(self.run_id)
        check_endpoints(self.listen, self.connect)
        if not self.timeout > 0:
            raise ValueError(f"the co-simulation timeout must be positive, got {self.timeout!r} s")


_ENDPOINT = re.compile(r"^([a-z][a-z0-9-]*)/([^?#]+)(?:[?#].*)?$")
_HOST_PORT = re.compile(r"^(?:\[[^\]]*\]|[^:/\[\]]+):(\d+)$")
#: the protocols whose address is HOST:PORT
_IP = ("tcp", "udp", "tls", "quic", "ws")


def check_endpoint(endpoint: str, flag: str = "--connect") -> str:
    """A zenoh endpoint ``PROTOCOL/ADDRESS`` (``tcp/127.0.0.1:7447``, then zenoh's own ``?...``
    or ``#...`` options); on an IP protocol the address is HOST:PORT with a port in 1-65535 (0
    too on ``--listen``: any free port). ``ValueError`` else."""
    m = _ENDPOINT.match(endpoint)
    if m is None:
        raise ValueError(f"{flag} {endpoint!r}: a zenoh endpoint is PROTOCOL/ADDRESS, such as tcp/127.0.0.1:7447")
    if m.group(1) in _IP:
        hp = _HOST_PORT.match(m.group(2))
        if hp is None:
            raise ValueError(f"{flag} {endpoint!r}: a {m.group(1)} endpoint is {m.group(1)}/HOST:PORT, such as {m.group(1)}/127.0.0.1:7447")
        low = 0 if flag == "--listen" else 1
        if not low <= int(hp.group(1)) <= 65535:
            raise ValueError(f"{flag} {endpoint!r}: the port must be in {low}-65535")
    return endpoint


def check_endpoints(listen: Sequence[str], connect: Sequence[str]) -> None:
    """``check_endpoint`` on every ``--listen`` and ``--connect`` endpoint."""
    for e in listen:
        check_endpoint(e, "--listen")
    for e in connect:
        check_endpoint(e, "--connect")


def check_run_id(run_id: str) -> str:
    """A run id is one key-expression chunk: letters, digits, '_' and '-'."""
    if not _RUN_ID.match(run_id):
        raise ValueError(f"run id {run_id!r}: use letters, digits, '_' and '-' only")
    return run_id


def plant_key(run_id: str) -> str:
    """The plant node's queryable."""
    return f"simparc/{run_id}/plant"


def task_key(run_id: str, key: str) -> str:
    """A remote task's queryable (``key`` from ``code: zenoh://<key>``)."""
    return f"simparc/{run_id}/task/{key}"


def telemetry_key(run_id: str, topic: str) -> str:
    """Live telemetry: ``samples``, ``jobs``, ``metrics``, ``status``."""
    return f"simparc/{run_id}/telemetry/{topic}"


def _default(obj: Any) -> Any:
    tolist = getattr(obj, "tolist", None)  # numpy scalars and arrays
    if tolist is not None:
        return tolist()
    raise TypeError(f"{type(obj).__name__} is not JSON")


def encode(doc: dict[str, Any]) -> bytes:
    """A payload: compact JSON, floats exact."""
    return json.dumps(doc, separators=(",", ":"), default=_default).encode()


def decode(data: bytes, who: str) -> dict[str, Any]:
    """Parse a payload from ``who``; a ``PeerError`` if it is not a JSON object of this
    protocol's version."""
    try:
        doc = json.loads(data)
    except (ValueError, UnicodeDecodeError) as exc:
        raise PeerError(f"{who} sent a malformed payload ({exc.__class__.__name__}: {str(exc)[:80]})") from None
    if not isinstance(doc, dict):
        raise PeerError(f"{who} sent a malformed payload (not a JSON object)")
    v = doc.get("v")
    if v != PROTOCOL_VERSION:
        raise PeerError(f"{who} speaks protocol version {v!r}, this simulator version {PROTOCOL_VERSION}")
    return doc
