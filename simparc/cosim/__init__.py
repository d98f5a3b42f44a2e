"""Co-simulation over Eclipse Zenoh: the plant or a task's code in another process, in
virtual-time lockstep with the kernel (the protocol: ``docs/cosim-protocol.md``).

- ``protocol``: version, key expressions, payload encoding and checks (no zenoh import).
- ``link``: a zenoh session, the master's request with retries, a node's serving loop.
- ``plant``: ``RemotePlant`` (the kernel's plant host, remote) and ``PlantNode`` (serves one).
- ``task``: ``RemoteCode`` (a task's code, remote) and ``TaskNode`` (serves one).
- ``telemetry``: live samples, job events and metrics published while a run goes on.
- ``run``: ``simulate_cosim``, the kernel with remote peers.

Needs the ``cosim`` extra (``pip install 'simparc[cosim]'``).
"""

from __future__ import annotations

from .protocol import PROTOCOL_VERSION, CosimOptions

__all__ = ["PROTOCOL_VERSION", "CosimOptions"]
