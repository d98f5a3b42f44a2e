"""The kernel with remote peers: ``simulate_cosim(model, options)``."""

from __future__ import annotations

import uuid
from collections.abc import Callable
from typing import Any

from ..config import REMOTE_CODE, Architecture, ExecCode
from ..kernel.sim import Simulator
from .link import Link, open_session
from .plant import RemotePlant
from .protocol import DEFAULT_PLANT_ENDPOINT, DEFAULT_TASK_ENDPOINT, DEFAULT_WATCH_ENDPOINT, CosimOptions, plant_key, task_key
from .task import RemoteCode
from .telemetry import Telemetry

__all__ = ["check_cosim", "remote_tasks", "simulate_cosim"]


def remote_tasks(model: Architecture) -> dict[str, str]:
    """Task name -> key of every task whose code is ``zenoh://<key>``."""
    return {t.name: t.code[len(REMOTE_CODE) :] for t in model.tasks if t.code is not None and t.code.startswith(REMOTE_CODE)}


def check_cosim(model: Architecture, options: CosimOptions) -> None:
    """``ValueError`` when nothing of ``model`` would run remotely under ``options``."""
    if not remote_tasks(model) and (model.plant is None or options.local_plant):
        kept = " kept remote" if model.plant is not None else ""
        raise ValueError(f"{model.name}: nothing to co-simulate: no plant{kept} and no 'zenoh://' task code")


def simulate_cosim(
    model: Architecture,
    options: CosimOptions,
    seed: int | None = None,
    progress: Callable[[float], None] | None = None,
    record: str = "all",
) -> Any:
    """Run ``model`` with its plant on a plant node (unless ``options.local_plant``) and its
    ``zenoh://`` tasks on task nodes. Raises ``PeerError`` when a peer is missing at the start;
    a peer lost later ends the run early, the result marked incomplete (``summary["incomplete"]``).
    The zenoh session is always closed."""
    check_cosim(model, options)
    remote = remote_tasks(model)
    plant_remote = model.plant is not None and not options.local_plant
    connect = options.connect
    if not connect and not options.config:
        connect = ((DEFAULT_PLANT_ENDPOINT,) if plant_remote else ()) + ((DEFAULT_TASK_ENDPOINT,) if remote else ())
    listen = options.listen
    if not listen and not options.config and options.telemetry:
        listen = (DEFAULT_WATCH_ENDPOINT,)
    session = open_session(listen, connect, options.config)
    master = uuid.uuid4().hex[:16]  # this simulator's id on the nodes (no effect on results)
    links: list[Link] = []
    codes: dict[str, RemoteCode] = {}
    holder: dict[str, RemotePlant] = {}
    seed_ = model.seed if seed is None else seed
    try:
        for name, key in remote.items():
            link = Link(session, task_key(options.run_id, key), f"task node {key!r}", options.timeout, master)
            links.append(link)
            codes[name] = RemoteCode(link, options.run_id, name, isinstance(model.task(name).execution_time, ExecCode))

        factory = None
        if plant_remote:
            plant_link = Link(session, plant_key(options.run_id), "plant node", options.timeout, master)
            links.append(plant_link)

            def factory(env: Any, m: Architecture, s: int, end: int) -> RemotePlant:
                holder["plant"] = RemotePlant(env, m, s, end, plant_link, options.run_id)
                return holder["plant"]

        sim = Simulator(model, seed=seed_, plant=factory, codes=codes, record=record)
        tel = Telemetry(session, options.run_id, sim, links) if options.telemetry else None
        if tel is not None:
            tel.status("running")
            if sim.plant is not None:
                sim.plant.listeners.append(tel.sample)

        def step(frac: float) -> None:
            if tel is not None:
                tel.progress(frac)
            if progress is not None:
                progress(frac)

        result = sim.run(progress=step if (tel is not None or progress is not None) else None)
        result.extra["cosim"] = {
            "run_id": options.run_id,
            "exchanges": {link.who: link.exchanges for link in links},
        }
        if tel is not None:
            if sim.incomplete is None:
                tel.status("finished")
            else:
                tel.status("incomplete", reason=sim.incomplete[0], at=sim.incomplete[1])
        return result
    finally:
        for code in codes.values():
            code.close()
        if "plant" in holder:
            holder["plant"].close()
        session.close()
