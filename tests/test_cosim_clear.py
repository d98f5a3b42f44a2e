"""Co-simulation messages a user can act on: two simulators on one run id, a huge peer error, a
bad zenoh configuration file."""

from __future__ import annotations

import json
from types import SimpleNamespace

import pytest
from click.testing import CliRunner

from simparc.cli import main
from simparc.cosim import link as link_mod
from simparc.cosim.link import MAX_ERROR, Link, Node
from simparc.cosim.protocol import PROTOCOL_VERSION, encode
from simparc.errors import PeerError


def ask(node: Node, **doc) -> dict:
    return json.loads(node.handle(encode({"v": PROTOCOL_VERSION, **doc})))


def counting_node() -> Node:
    return Node(lambda hello: {"node": "test"}, lambda req: {"n": req["seq"]})


def test_a_second_simulator_on_the_same_run_id_is_refused_with_the_reason():
    node = counting_node()
    assert "error" not in ask(node, op="hello", seq=0, run="r", master="A")
    assert ask(node, op="step", seq=1, master="A")["n"] == 1
    rep = ask(node, op="hello", seq=0, run="r", master="B")
    assert "another simulator is running on this node" in rep["error"] and "--run-id" in rep["error"]
    assert ask(node, op="step", seq=2, master="A")["n"] == 2  # the first run goes on untouched


def test_a_takeover_after_the_first_simulator_went_quiet_is_named_to_the_first(monkeypatch):
    node = counting_node()
    ask(node, op="hello", seq=0, run="r", master="A")
    ask(node, op="step", seq=1, master="A")
    node.heard -= link_mod.ACTIVE_S + 1  # A has been silent for longer than a run may be
    assert "error" not in ask(node, op="hello", seq=0, run="r", master="B")
    rep = ask(node, op="step", seq=2, master="A")
    assert "another simulator has started a run on this node with the same run id" in rep["error"]
    assert ask(node, op="step", seq=1, master="B")["n"] == 1


def test_a_node_without_master_ids_keeps_the_old_rule_with_a_hint():
    node = counting_node()
    ask(node, op="hello", seq=0, run="r")
    rep = ask(node, op="step", seq=5)
    assert "out of order (expected 1)" in rep["error"] and "same run id" in rep["error"]


class _Session:
    """A zenoh session stand-in whose peer replies ``payload``."""

    def __init__(self, payload: bytes):
        self.payload = payload

    def get(self, key, payload, timeout):
        return [SimpleNamespace(ok=SimpleNamespace(payload=SimpleNamespace(to_bytes=lambda: self.payload)), err=None)]


def test_a_huge_peer_error_is_cut_to_one_short_line():
    huge = "boom " * 400_000  # 2 MB
    link = Link(_Session(encode({"v": PROTOCOL_VERSION, "seq": 0, "error": huge})), "k", "plant node", 1.0)
    with pytest.raises(PeerError) as e:
        link.request({"op": "step"})
    msg = str(e.value)
    assert len(msg) < MAX_ERROR + 100 and "\n" not in msg and "more characters)" in msg and msg.startswith("plant node: boom boom")


def _answer(doc: dict, replier: str | None) -> SimpleNamespace:
    data = encode({"v": PROTOCOL_VERSION, **doc})
    return SimpleNamespace(ok=SimpleNamespace(payload=SimpleNamespace(to_bytes=lambda: data)), err=None, replier_id=replier)


def _timeout() -> SimpleNamespace:
    # zenoh's own timeout, made on the querying side: an error reply with no replier
    return SimpleNamespace(ok=None, err=SimpleNamespace(payload=SimpleNamespace(to_bytes=lambda: b"Timeout")), replier_id=None)


class _Replies:
    """A zenoh session stand-in whose queries get ``replies`` every time."""

    def __init__(self, *replies: SimpleNamespace):
        self.replies = list(replies)

    def get(self, key, payload, timeout):
        return list(self.replies)


def test_a_peer_that_stopped_answering_is_reported_so_not_as_two_nodes():
    # a stopped node: each query ends in error replies of zenoh's own timeout, none from a node
    link = Link(_Replies(_timeout(), _timeout()), "simparc/r/plant", "plant node", 0.2)
    with pytest.raises(PeerError) as e:
        link.request({"op": "step"})
    assert "plant node stopped answering" in str(e.value) and "nodes answer" not in str(e.value)


def test_two_nodes_answering_one_run_id_are_named_and_a_timeout_beside_an_answer_is_ignored():
    two = Link(_Replies(_answer({"seq": 0}, "a1"), _answer({"seq": 0}, "b2")), "simparc/r/plant", "plant node", 1.0)
    with pytest.raises(PeerError, match="2 nodes answer on simparc/r/plant: give each co-simulation its own --run-id"):
        two.request({"op": "step"})
    one = Link(_Replies(_timeout(), _answer({"seq": 0, "n": 7}, "a1")), "simparc/r/plant", "plant node", 1.0)
    assert one.request({"op": "step"})["n"] == 7


@pytest.mark.parametrize(
    ("text", "says"),
    [
        ("{\n  mode: ,,\n}\n", "not a valid zenoh configuration"),  # not JSON5
        ('{\n  mode: "banana"\n}\n', "unknown variant `banana`"),  # a value of the wrong kind: serde's message, not its debug text
    ],
)
def test_a_bad_zenoh_config_file_is_a_located_user_error(tmp_path, text, says):
    pytest.importorskip("zenoh")
    bad = tmp_path / "z.json5"
    bad.write_text(text)
    res = CliRunner().invoke(
        main, ["run", "architecture/auv_vortex.yaml", "--cosim", "zenoh", "--zenoh-config", str(bad), "-o", str(tmp_path / "o")]
    )
    assert res.exit_code == 2, res.output
    (line,) = [ln for ln in res.output.splitlines() if ln.strip()]
    assert line.startswith(f"{bad}:") and "not a valid zenoh configuration" in line and says in line and "Message {" not in line, line
    assert not (tmp_path / "o").exists()
