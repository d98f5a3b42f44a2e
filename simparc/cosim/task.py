"""A task's code in another process: ``RemoteCode`` on the simulator's side (``code:
zenoh://<key>``), ``TaskNode`` on the node's (``simparc cosim task FILE TASK``).

The simulated CPU still accounts for every job; the node only computes the job's outputs (and,
for ``execution_time: {distribution: code}``, its execution time in seconds).
"""

from __future__ import annotations

from typing import Any

from ..config import Architecture, ExecCode, model_loader
from ..contracts import call_code, split_timed
from ..errors import PeerError
from ..kernel.sim import instantiate
from .link import BYE_S, Link

__all__ = ["RemoteCode", "TaskNode"]


class RemoteCode:
    """The code of task ``task``, called like local code: ``code(t_seconds, inputs)``."""

    def __init__(self, link: Link, run_id: str, task: str, timed: bool):
        self.link = link
        self.task = task
        self.timed = timed
        self.closed = False
        self.broken = False  # the node failed: no bye (it would only wait out another timeout)
        link.request({"op": "hello", "run": run_id, "task": task}, waiting="is not there")

    def __call__(self, t: float, inputs: dict[str, Any]) -> Any:
        t_ns = round(t * 1e9)
        try:
            rep = self.link.request({"op": "step", "t": t_ns, "inputs": inputs})
            rt = rep.get("t")
            if not isinstance(rt, int) or rt != t_ns:
                raise PeerError(f"{self.link.who} answered for t = {rt!r} ns instead of {t_ns} ns")
            if "outputs" not in rep:
                raise PeerError(f"{self.link.who}'s reply has no 'outputs'")
            if self.timed:
                seconds = rep.get("execution_time")
                if isinstance(seconds, bool) or not isinstance(seconds, (int, float)):
                    raise PeerError(f"{self.link.who} must return 'execution_time' (the task's execution time comes from its code)")
                return rep["outputs"], float(seconds)
            return rep["outputs"]
        except PeerError:
            self.broken = True
            raise

    def close(self) -> None:
        """Say bye (best effort), also after the node answered with an error (it is there)."""
        if not self.closed and (not self.broken or self.link.answered_error):
            self.closed = True
            try:
                self.link.request({"op": "bye"}, timeout=BYE_S)
            except PeerError:
                pass


class TaskNode:
    """Serves the code of task ``task`` of ``model``; each hello makes a fresh instance."""

    def __init__(self, model: Architecture, task: str):
        names = [t.name for t in model.tasks]
        if task not in names:
            raise ValueError(f"{model.name}: no task {task!r} (tasks: {', '.join(names)})")
        self.spec = model.task(task)
        self.loader = model_loader(model)
        if self.spec.code is None or self.spec.code.startswith("zenoh://"):
            raise ValueError(f"task {task!r} has no Python code to serve in {model.name}")
        self.timed = isinstance(self.spec.execution_time, ExecCode)
        self.code: Any = None
        self.t = -1

    def start(self, hello: dict[str, Any]) -> dict[str, Any]:
        if hello.get("task") not in (None, self.spec.name):
            raise PeerError(f"this node serves task {self.spec.name!r}, not {hello.get('task')!r}")
        self.code = instantiate(self.spec.code, self.spec.params, self.loader)  # type: ignore[arg-type]
        self.t = -1
        return {"node": "task", "task": self.spec.name}

    def step(self, req: dict[str, Any]) -> dict[str, Any]:
        t = req.get("t")
        if not isinstance(t, int):
            raise PeerError("step needs an integer 't' (ns)")
        if t < self.t:
            raise PeerError(f"step at t = {t} ns after t = {self.t} ns: time went backwards")
        self.t = t
        inputs = req.get("inputs")
        if not isinstance(inputs, dict):
            raise PeerError("step needs an 'inputs' object")
        out = call_code(self.code, t / 1e9, inputs)  # a ContractError: an error reply with "fault": "code"
        if self.timed:
            out, seconds = split_timed(out)
            return {"t": t, "outputs": out, "execution_time": seconds}
        return {"t": t, "outputs": out}
