"""The plant in another process: ``RemotePlant`` on the simulator's side, ``PlantNode`` on the
plant node's (``simparc cosim plant FILE``).

The kernel calls its plant host (``sample``, ``apply``, the recording, the final ``advance``)
exactly as it calls the in-process ``PlantRT``; ``RemotePlant`` queues those calls as ops and
ships them in one step request whenever the kernel needs an answer (a sensor sample), when
``MAX_OPS`` are queued, at each row when no sensor ever samples, or at the run's end. The node
replays the ops in the same order on its own ``PlantRT``, so both sides split the integration
at the same instants and the results are bit-identical to a monolithic run. When
the node's plant fails (a non-finite state, an FMU's error) it answers with the results of the
ops before the failure and the failure itself: the simulator keeps those rows and stops the run
with the plant's own error (``NodePlantError``: its time, its kind), as a local run would.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

from simpy.events import Timeout

from ..config import Architecture, build_plant, model_loader
from ..errors import PeerError, RunError
from ..kernel.plantrt import PlantRT, build_plant_rt
from ..plant_contracts import PlantModel
from .link import BYE_S, Link

__all__ = ["MAX_OPS", "NodePlantError", "PlantNode", "RemotePlant", "plant_digest"]


class NodePlantError(RunError):
    """The plant node's plant failed at ``t_ns``: its own one-line error, and its ``kind``
    (``plant``, ``fmu``) as a local run would report it."""

    def __init__(self, t_ns: int, message: str, kind: str = "plant"):
        self.kind = kind
        super().__init__(t_ns, message)

    def __reduce__(self) -> tuple:
        return (type(self), (self.t_ns, self.message, self.kind))

    def describe(self) -> str:
        return f"plant node: {self.message}"


def _file_identity(path: str) -> str:
    """A file named by its base name and the SHA-256 of its bytes (the same on every machine
    that has the same file, wherever it is)."""
    try:
        data = Path(path).read_bytes()
    except OSError:
        data = b""
    return f"{Path(path).name}#{hashlib.sha256(data).hexdigest()}"


def plant_digest(model: Architecture) -> str:
    """A fingerprint of what a plant node must agree on: the plant section and the devices
    (``docs/cosim-protocol.md`` gives the algorithm). Files (a ``file.py:Name`` model, an FMU)
    count by name and content, not by where they are."""
    plant = model.plant.model_dump(mode="json") if model.plant is not None else None
    if plant is not None:
        target, sep, attr = str(plant.get("model", "")).rpartition(":")
        if sep and target.endswith(".py"):
            plant["model"] = f"{_file_identity(target)}:{attr}"
        if plant.get("fmu"):
            plant["fmu"] = _file_identity(plant["fmu"])
    doc = {"plant": plant, "devices": [d.model_dump(mode="json") for d in model.devices]}
    return hashlib.sha256(json.dumps(doc, sort_keys=True, default=str).encode()).hexdigest()[:16]


#: ops sent in one request at most: a run whose sensors sample seldom still hears from its
#: plant node as it goes (a failure or a lost node is found near when it happens)
MAX_OPS = 256


class RemotePlant:
    """The kernel's plant host (a ``PlantHost``), served by a plant node over ``link``."""

    def __init__(self, env: Any, model: Architecture, seed: int, end: int, link: Link, run_id: str):
        assert model.plant is not None
        self.env = env
        self.spec = model.plant
        self.model: PlantModel
        self.model, _ = build_plant(model.plant, model_loader(model))  # for the metrics and the plots only
        self.end = end
        self.link = link
        self.rows: list[dict[str, Any]] = []
        self.probes: list[Callable[[], dict[str, Any]]] = []
        self.listeners: list[Callable[[dict[str, Any]], None]] = []
        self.collided_at: int | None = None
        self.min_clearance = math.inf
        self.integration_steps = 0
        self.t = 0
        self._ops: list[list[Any]] = []
        self._probed: list[dict[str, Any]] = []  # the probes of the rows in flight, in order
        self.broken = False  # the node is gone or garbled: no more requests, no bye
        self.ended = False  # the node's plant failed (it said so): no more ops, but a bye
        #: no sensor will ever ask the node for an answer: each row is sent as it is recorded,
        #: so that the kernel never runs more than a record interval past a failure
        self._eager = not any(d.kind == "sensor" and d.sensor is not None for d in model.devices)
        self.closed = False
        link.request(
            {"op": "hello", "run": run_id, "seed": seed, "end": end, "digest": plant_digest(model)},
            waiting="is not there",
        )

    # ---------------------------------------------------------------- the kernel's calls

    def sample(self, device: str, t_ns: int) -> tuple[Any, int]:
        self._ops.append(["sample", t_ns, device])
        res = self._flush()
        try:
            value, latency = res[-1]
        except (TypeError, ValueError, IndexError):
            raise self._broke(f"the plant node's answer to sample {device!r} is not [value, latency]") from None
        if isinstance(latency, bool) or not isinstance(latency, int) or latency < 0:
            raise self._broke(f"the plant node's latency for sample {device!r} is {latency!r}, not a count of ns >= 0")
        return value, latency

    def apply(self, device: str, t_ns: int, value: Any) -> None:
        self._ops.append(["apply", t_ns, device, value])
        if len(self._ops) >= MAX_OPS:
            self._flush()

    def start_recording(self) -> None:
        Timeout(self.env, 0).callbacks.append(self._record)

    def _record(self, _ev: object) -> None:
        now = self.env.now
        probed: dict[str, Any] = {}
        for probe in self.probes:
            probed.update(probe())
        self._ops.append(["row", now])
        self._probed.append(probed)
        if self._eager or len(self._ops) >= MAX_OPS:
            self._flush()
        nxt = now + self.spec.record
        if nxt <= self.end:
            Timeout(self.env, self.spec.record).callbacks.append(self._record)

    def advance(self, t_ns: int) -> None:
        """The end of the run: the last ops, then bye (nothing if the node is gone)."""
        if self.broken or self.ended or self.closed:
            return
        self._ops.append(["advance", t_ns])
        self._flush()
        self.close()

    def close(self) -> None:
        """Say bye (best effort: the run is over either way), also after the node's plant failed
        or the node answered an error: it is there, and then free for the next run at once."""
        if self.closed or (self.broken and not self.link.answered_error):
            return
        self.closed = True
        try:
            self.link.request({"op": "bye"}, timeout=BYE_S)
        except PeerError:
            pass

    # ---------------------------------------------------------------- exchange

    def _broke(self, reason: str) -> PeerError:
        self.broken = True
        return PeerError(reason)

    def _flush(self) -> list[Any]:
        ops, self._ops = self._ops, []
        want = ops[-1][1]
        try:
            rep = self.link.request({"op": "step", "ops": ops})
        except PeerError:
            self.broken = True
            raise
        t = rep.get("t")
        if not isinstance(t, int):
            raise self._broke("the plant node's reply has no integer 't'")
        if t < self.t:
            raise self._broke(f"the plant node's time went backwards: t = {t} ns after {self.t} ns")
        failed = rep.get("failed")
        if failed is not None:  # its plant failed at ops[done]: the results of the ops before it
            done = rep.get("done")
            ok = isinstance(failed, dict) and _integer(failed.get("at")) and isinstance(failed.get("reason"), str)
            if not ok or not _integer(done) or not 0 <= done < len(ops) or failed.get("kind") not in ("plant", "fmu"):
                raise self._broke(f"the plant node's failure report is malformed: {json.dumps(failed, default=str)[:120]}")
            ops = ops[:done]
        elif t != want:
            raise self._broke(f"the plant node answered for t = {t} ns instead of {want} ns")
        self.t = t
        results = rep.get("results")
        expected = sum(1 for op in ops if op[0] in ("sample", "row"))
        if not isinstance(results, list) or len(results) != expected:
            raise self._broke(f"the plant node returned {len(results) if isinstance(results, list) else 'no'} results for {expected} ops")
        c = rep.get("collided_at")
        m = rep.get("min_clearance")
        steps = rep.get("steps", 0)
        if c is not None and not _integer(c):
            raise self._broke(f"the plant node's 'collided_at' is {c!r}, not a time in ns or null")
        if m is not None and not _number(m):
            raise self._broke(f"the plant node's 'min_clearance' is {m!r}, not a number or null")
        if not _integer(steps):
            raise self._broke(f"the plant node's 'steps' is {steps!r}, not an integer")
        self.collided_at = c
        self.min_clearance = float(m) if m is not None else math.inf
        self.integration_steps = steps
        samples = []
        for op, res in zip((op for op in ops if op[0] in ("sample", "row")), results):
            if op[0] == "row":
                if not isinstance(res, dict):
                    raise self._broke("the plant node's row is not an object")
                if res.get("t") != op[1] or not _integer(res.get("t")):
                    raise self._broke(f"the plant node's row for t = {op[1]} ns has t = {res.get('t')!r}")
                missing = next((n for n in self.model.STATE if n not in res), None)
                if missing is not None:
                    raise self._broke(f"the plant node's row at t = {op[1]} ns has no state {missing!r}")
                bad = next((k for k, v in res.items() if v is not None and not _number(v)), None)
                if bad is not None:
                    raise self._broke(f"the plant node's row at t = {op[1]} ns has {bad!r} = {res[bad]!r}, not a number")
                res.update(self._probed.pop(0))
                self.rows.append(res)
                for listener in self.listeners:
                    listener(res)
            else:
                samples.append(res)
        if failed is not None:
            self.ended = True
            raise NodePlantError(failed["at"], failed["reason"], failed["kind"])
        return samples


def _integer(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


class PlantNode:
    """A plant node's runs: each hello builds a fresh plant from the node's file."""

    def __init__(self, model: Architecture):
        if model.plant is None:
            raise ValueError(f"{model.name}: the file has no 'plant' section to serve")
        self.model = model
        self.digest = plant_digest(model)
        self.plant: PlantRT | None = None
        self.t = 0

    def start(self, hello: dict[str, Any]) -> dict[str, Any]:
        if hello.get("digest") != self.digest:
            raise PeerError("the simulator's plant or devices differ from this node's (same file and --set on both sides?)")
        seed, end = hello.get("seed"), hello.get("end")
        if not isinstance(seed, int) or not isinstance(end, int):
            raise PeerError("hello needs integer 'seed' and 'end'")
        self.plant = build_plant_rt(None, self.model, seed, end)
        self.t = 0
        return {"node": "plant", "state": list(self.plant.model.STATE), "inputs": list(self.plant.inputs_names)}

    def step(self, req: dict[str, Any]) -> dict[str, Any]:
        p = self.plant
        assert p is not None
        ops = req.get("ops")
        if not isinstance(ops, list) or not ops:
            raise PeerError("step without ops")
        results: list[Any] = []
        done = 0  # the ops replayed: where a failure stopped
        try:
            for op in ops:
                self._replay(p, op, results)
                done += 1
        except RunError as exc:  # the plant failed: the results of the ops before it, and the failure
            failed = {"reason": str(exc), "at": exc.t_ns, "kind": "fmu" if exc.kind == "fmu" else "plant"}
            return {**self._status(p, self.t, results), "done": done, "failed": failed}
        return self._status(p, p.t, results)

    @staticmethod
    def _status(p: PlantRT, t: int, results: list[Any]) -> dict[str, Any]:
        """A step's reply: the time reached, the results, the plant's run-wide figures."""
        return {
            "t": t,
            "results": results,
            "collided_at": p.collided_at,
            "min_clearance": p.min_clearance if math.isfinite(p.min_clearance) else None,
            "steps": p.integration_steps,
        }

    def _replay(self, p: PlantRT, op: list[Any], results: list[Any]) -> None:
        """One op on the node's plant; a sample's or a row's result appended to ``results``."""
        kind, t = op[0], op[1]
        if not isinstance(t, int):
            raise PeerError(f"op {kind!r}: time must be an integer count of ns")
        if t < self.t:
            raise PeerError(f"op {kind!r} at t = {t} ns after t = {self.t} ns: time went backwards")
        self.t = t
        if kind == "sample":
            if op[2] not in p.sensors:
                raise PeerError(f"no sensor device {op[2]!r} on this plant")
            results.append(list(p.sample(op[2], t)))
        elif kind == "apply":
            if op[2] not in p.actuators:
                raise PeerError(f"no actuator device {op[2]!r} on this plant")
            p.apply(op[2], t, op[3])
        elif kind == "row":
            results.append(p.row(t))
        elif kind == "advance":
            p.advance(t)
        else:
            raise PeerError(f"unknown plant op {kind!r}")
