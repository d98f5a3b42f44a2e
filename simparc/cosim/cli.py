"""``simparc cosim``: the co-simulation nodes (plant, task) and a telemetry watcher."""

from __future__ import annotations

import json
import signal
import sys
import threading
from collections.abc import Callable
from typing import Any

import click

from ..clikit import EXIT_PEER, cosim_options, fail, load_model, set_option

__all__ = ["cosim"]


@click.group()
def cosim() -> None:
    """Co-simulation nodes over Eclipse Zenoh (see docs/cosim-protocol.md)."""


def _serve(session: Any, key: str, node: Any, once: bool, what: str) -> None:
    from .link import serve

    stop = threading.Event()
    prev = signal.signal(signal.SIGTERM, lambda *_: stop.set())
    try:
        serve(session, key, node.handle)
        click.echo(f"{what} on {key}; Ctrl-C to stop", err=True)
        while not stop.is_set():
            if once and node.done.wait(0.1):
                break
            if not once:
                stop.wait(0.5)
    except KeyboardInterrupt:
        pass
    finally:
        signal.signal(signal.SIGTERM, prev)
        session.close()


def _session(listen: tuple[str, ...], connect: tuple[str, ...], zenoh_config: str | None, default: dict[str, str]) -> Any:
    """A zenoh session; without endpoints or a config, ``default`` (``{"listen": EP}`` or
    ``{"connect": EP}``). A session that cannot open is exit status 3."""
    from ..errors import ConfigError, PeerError
    from .link import open_session

    if not listen and not connect and not zenoh_config:
        listen = (default["listen"],) if "listen" in default else ()
        connect = (default["connect"],) if "connect" in default else ()
    try:
        return open_session(listen, connect, zenoh_config)
    except ConfigError as exc:
        fail(exc)
    except PeerError as exc:
        click.echo(f"error: {exc}", err=True)
        sys.exit(EXIT_PEER)


def _node(
    file: str,
    overrides: tuple[str, ...],
    run_id: str,
    make: Callable[[Any], Any],
    key: Callable[[str], str],
    endpoint: str,
    endpoints: tuple[tuple[str, ...], tuple[str, ...], str | None],
    once: bool,
    what: str,
) -> None:
    """Load FILE, build its node (``make(model)``), serve it on ``key(run_id)`` until stopped."""
    from .link import Node
    from .protocol import check_endpoints, check_run_id

    m = load_model(file, overrides)
    try:
        check_run_id(run_id)
        check_endpoints(endpoints[0], endpoints[1])
        node = make(m)
    except ValueError as exc:
        fail(exc)
    session = _session(*endpoints, {"listen": endpoint})
    _serve(session, key(run_id), Node(node.start, node.step), once, f"{what} of {m.name}")


@cosim.command()
@click.argument("file", type=click.Path(dir_okay=False))
@click.option("--once", is_flag=True, help="Serve one run, then exit.")
@cosim_options
@set_option
def plant(
    file: str,
    once: bool,
    connect: tuple[str, ...],
    listen: tuple[str, ...],
    run_id: str,
    zenoh_config: str | None,
    overrides: tuple[str, ...],
) -> None:
    """Serve the plant of FILE (dynamics, sensors, actuators); listens on tcp/127.0.0.1:7447 by default."""
    from .plant import PlantNode
    from .protocol import DEFAULT_PLANT_ENDPOINT, plant_key

    _node(file, overrides, run_id, PlantNode, plant_key, DEFAULT_PLANT_ENDPOINT, (listen, connect, zenoh_config), once, "plant")


@cosim.command()
@click.argument("file", type=click.Path(dir_okay=False))
@click.argument("task")
@click.option("--key", default=None, help="The key of 'code: zenoh://<key>' (default: the task's name).")
@click.option("--once", is_flag=True, help="Serve one run, then exit.")
@cosim_options
@set_option
def task(
    file: str,
    task: str,
    key: str | None,
    once: bool,
    connect: tuple[str, ...],
    listen: tuple[str, ...],
    run_id: str,
    zenoh_config: str | None,
    overrides: tuple[str, ...],
) -> None:
    """Serve the code of TASK in FILE as a remote task; listens on tcp/127.0.0.1:7448 by default."""
    from .protocol import DEFAULT_TASK_ENDPOINT, task_key
    from .task import TaskNode

    _node(
        file,
        overrides,
        run_id,
        lambda m: TaskNode(m, task),
        lambda rid: task_key(rid, key or task),
        DEFAULT_TASK_ENDPOINT,
        (listen, connect, zenoh_config),
        once,
        f"task {task}",
    )


@cosim.command()
@click.option("--topic", multiple=True, type=click.Choice(["status", "samples", "jobs", "metrics"]), help="Topics to show (default: all).")
@cosim_options
def watch(topic: tuple[str, ...], connect: tuple[str, ...], listen: tuple[str, ...], run_id: str, zenoh_config: str | None) -> None:
    """Print a running simulation's telemetry (one JSON line per publication); Ctrl-C to stop."""
    from .protocol import DEFAULT_WATCH_ENDPOINT, check_endpoints, check_run_id, telemetry_key

    try:
        check_run_id(run_id)
        check_endpoints(listen, connect)
    except ValueError as exc:
        fail(exc)
    session = _session(listen, connect, zenoh_config, {"connect": DEFAULT_WATCH_ENDPOINT})
    topics = topic or ("status", "samples", "jobs", "metrics")

    def show(sample: Any) -> None:
        name = str(sample.key_expr).rsplit("/", 1)[-1]
        if name in topics:
            click.echo(json.dumps({"topic": name, "data": json.loads(sample.payload.to_bytes())}))

    stop = threading.Event()
    try:
        session.declare_subscriber(telemetry_key(run_id, "*"), show)
        click.echo(f"watching simparc/{run_id}/telemetry/*; Ctrl-C to stop", err=True)
        stop.wait()
    except KeyboardInterrupt:
        pass
    finally:
        session.close()
