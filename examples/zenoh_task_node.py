"""A remote task node for simparc's co-simulation protocol, written against zenoh alone.

It serves a proportional controller, u = -gain * y (the controller of
``architecture/timing/integrator_loop.yaml``), as the code of a task declared in YAML as
``code: zenoh://<key>``. Copy it as the start of a node in any language: everything it does is
in docs/cosim-protocol.md.

    python examples/zenoh_task_node.py --key controller --gain 15 --signal sensor --output drive
    simparc run architecture/timing/integrator_loop.yaml --cosim zenoh --local-plant \\
        --set tasks.controller.code=zenoh://controller

Only ``eclipse-zenoh`` (1.x) and the standard library are needed.
"""

import argparse
import json
import threading

import zenoh

PROTOCOL_VERSION = 1


class Controller:
    """The task's code: one call per job, with the job's inputs."""

    def __init__(self, gain: float, signal: str, output: str):
        self.gain = gain
        self.signal = signal
        self.output = output

    def step(self, t_ns: int, inputs: dict) -> dict:
        y = inputs.get(self.signal)
        return {self.output: None if y is None else -self.gain * float(y)}


class Node:
    """The protocol: hello (version check, fresh code), steps in sequence, bye; the last reply
    is kept so that a retried request is answered again without stepping twice."""

    def __init__(self, make_code):
        self.make_code = make_code
        self.code = None
        self.expect = 0
        self.last = None  # (seq, reply bytes)
        self.lock = threading.Lock()
        self.bye = threading.Event()

    def answer(self, request: bytes) -> bytes:
        seq = None
        try:
            req = json.loads(request)
            seq = req.get("seq")
            if req.get("v") != PROTOCOL_VERSION:
                raise ValueError(f"the simulator speaks protocol version {req.get('v')!r}, this node {PROTOCOL_VERSION}")
            op = req.get("op")
            if op == "hello":
                self.code = self.make_code()
                self.expect = 1
                body = {"node": "task"}
            elif self.last is not None and seq == self.last[0]:
                return self.last[1]
            elif seq != self.expect:
                raise ValueError(f"request {seq} out of order (expected {self.expect})")
            elif op == "step":
                body = {"t": req["t"], "outputs": self.code.step(req["t"], req["inputs"])}
                self.expect += 1
            elif op == "bye":
                body = {}
                self.expect += 1
                self.bye.set()
            else:
                raise ValueError(f"unknown op {op!r}")
            reply = json.dumps({"v": PROTOCOL_VERSION, "seq": seq, **body}).encode()
        except Exception as exc:  # every failure goes back to the simulator as an error reply
            return json.dumps({"v": PROTOCOL_VERSION, "seq": seq, "error": str(exc)}).encode()
        self.last = (seq, reply)
        return reply

    def on_query(self, query) -> None:
        with self.lock:
            reply = self.answer(query.payload.to_bytes() if query.payload is not None else b"")
        query.reply(query.key_expr, reply)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--key", default="controller", help="the <key> of code: zenoh://<key>")
    ap.add_argument("--run-id", default="default")
    ap.add_argument("--listen", default="tcp/127.0.0.1:7448")
    ap.add_argument("--gain", type=float, default=15.0)
    ap.add_argument("--signal", default="sensor")
    ap.add_argument("--output", default="drive")
    ap.add_argument("--once", action="store_true", help="exit after one run")
    args = ap.parse_args()

    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("listen/endpoints", json.dumps([args.listen]))
    session = zenoh.open(conf)
    node = Node(lambda: Controller(args.gain, args.signal, args.output))
    key = f"simparc/{args.run_id}/task/{args.key}"
    session.declare_queryable(key, node.on_query)
    print(f"serving {key} on {args.listen}", flush=True)
    try:
        while not (args.once and node.bye.wait(0.1)):
            if not args.once:
                node.bye.wait(0.5)
    except KeyboardInterrupt:
        pass
    finally:
        session.close()


if __name__ == "__main__":
    main()
