"""A misbehaving plant node for the co-simulation tests: ``python cosim_fake_node.py MODE
ENDPOINT RUN_ID``. MODE: ``version`` (answers with another protocol version), ``malformed``
(answers bytes that are not JSON), ``backwards`` (correct for a few steps, then its time goes
backwards), ``silent`` (declares the key, never answers), ``fail0`` (an error reply to the first
step, at t = 0), ``badrow`` (a row whose state is a string), ``nostate`` (a row without the
state), ``badsteps`` (a step count that is not a number), ``badlatency`` (a sample latency that is
a string), ``err3`` (an error reply from the fourth step on). A MODE ending in ``-deaf`` never
answers a ``bye``."""

import json
import sys
import threading

import zenoh

mode, endpoint, run_id = sys.argv[1:4]
deaf = mode.endswith("-deaf")
mode = mode.removesuffix("-deaf")
conf = zenoh.Config()
conf.insert_json5("mode", '"peer"')
conf.insert_json5("scouting/multicast/enabled", "false")
conf.insert_json5("listen/endpoints", json.dumps([endpoint]))
session = zenoh.open(conf)
steps = [0]


def on_query(query):
    req = json.loads(query.payload.to_bytes())
    seq = req["seq"]
    if mode == "silent":
        return
    if mode == "malformed":
        query.reply(query.key_expr, b"{this is not json")
        return
    if mode == "version":
        query.reply(query.key_expr, json.dumps({"v": 99, "seq": seq}).encode())
        return
    if req["op"] == "bye" and deaf:
        return
    if req["op"] != "step":
        query.reply(query.key_expr, json.dumps({"v": 1, "seq": seq, "node": "plant"}).encode())
        return
    steps[0] += 1
    t = req["ops"][-1][1]
    if mode == "fail0" or (mode == "err3" and steps[0] > 3):
        why = "the plant failed to start" if mode == "fail0" else "boom"
        query.reply(query.key_expr, json.dumps({"v": 1, "seq": seq, "error": why}).encode())
        return
    x = "abc" if mode == "badrow" and steps[0] > 3 else 0.5
    row = {"t": 0, "u": 0.0} if mode == "nostate" and steps[0] > 3 else {"x": x, "u": 0.0}
    latency = "soon" if mode == "badlatency" and steps[0] > 3 else 0
    results = [[0.5, latency] if op[0] == "sample" else {**row, "t": op[1]} for op in req["ops"] if op[0] in ("sample", "row")]
    reply = {"v": 1, "seq": seq, "t": t, "results": results}
    if mode == "backwards" and steps[0] > 5:
        reply["t"] = 1  # time goes backwards
    if mode == "badsteps" and steps[0] > 3:
        reply["steps"] = "many"
    query.reply(query.key_expr, json.dumps(reply).encode())


session.declare_queryable(f"simparc/{run_id}/plant", on_query)
print("ready", flush=True)
threading.Event().wait(60)
