"""The plug-in registry of schedulers and bus kinds (``simparc.policy``)."""

from __future__ import annotations

import json
import sys
import textwrap

import pytest

from simparc.policy import BUS_KINDS, SCHEDULERS, BusKind, Scheduler, discover

from .conftest import cli, simulate


def test_registry_holds_every_scheduler_and_bus_kind_read_only():
    assert set(SCHEDULERS) == {"fixed_priority", "fixed_priority_np", "edf", "round_robin", "global_fixed_priority", "global_edf", "edzl"}
    assert set(BUS_KINDS) == {"shared", "can", "switched", "tdma"}
    with pytest.raises(TypeError):
        SCHEDULERS["mine"] = Scheduler  # type: ignore[index]
    for name, s in SCHEDULERS.items():
        assert s.name == name and s.summary and s.runtime in ("heap", "fifo", "global")
    for name, k in BUS_KINDS.items():
        assert k.name == name and k.summary


def test_uniprocessor_schedulers_differ_only_by_key_and_preemptiveness():
    fp, np_, edf = SCHEDULERS["fixed_priority"], SCHEDULERS["fixed_priority_np"], SCHEDULERS["edf"]
    assert (fp.runtime, fp.key, fp.preemptive) == ("heap", "priority", True)
    assert (np_.runtime, np_.key, np_.preemptive) == ("heap", "priority", False)
    assert (edf.runtime, edf.key, edf.preemptive) == ("heap", "deadline", True)
    assert SCHEDULERS["round_robin"].runtime == "fifo" and SCHEDULERS["round_robin"].key is None


def test_schema_lists_the_registry(tmp_path):
    p = cli("schema")
    assert p.returncode == 0, p.stderr
    doc = json.loads(p.stdout)
    text = json.dumps(doc)
    for name in SCHEDULERS:
        assert f'"{name}"' in text
    for name in BUS_KINDS:
        assert f'"{name}"' in text
    for key in ("quantum", "cores", "migration", "affinity"):
        assert f'"{key}"' in text


def test_discovery_registers_each_public_module_and_skips_helpers(tmp_path, monkeypatch):
    pkg = tmp_path / "extra_policies"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "lifo.py").write_text(
        textwrap.dedent(
            """
            from simparc.policy import Scheduler

            class Lifo(Scheduler):
                name = "lifo"
                key = "priority"
            """
        )
    )
    (pkg / "_helper.py").write_text("from simparc.policy import Scheduler\nclass Hidden(Scheduler):\n    name = 'hidden'\n")
    (pkg / "tdma2.py").write_text("from simparc.policy import BusKind\nclass T2(BusKind):\n    name = 't2'\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    try:
        found = discover("extra_policies", Scheduler)
        assert list(found) == ["lifo"] and found["lifo"].__name__ == "Lifo"
        assert list(discover("extra_policies", BusKind)) == ["t2"]
        (pkg / "again.py").write_text("from simparc.policy import Scheduler\nclass Again(Scheduler):\n    name = 'lifo'\n")
        with pytest.raises(ImportError, match="two Scheduler plug-ins named 'lifo'"):
            discover("extra_policies", Scheduler)
    finally:
        for m in [m for m in sys.modules if m.startswith("extra_policies")]:
            del sys.modules[m]


def test_default_analysis_is_not_analysable():
    class Mine(Scheduler):
        name = "mine"

    class T:
        name = "a"

    assert Mine.analyse(None, "c", [T()], []) == {("task", "a"): "no analysis for this scheduler (mine)"}


def test_bus_kind_framing_is_the_kinds():
    r = simulate(
        """
        duration: 10 ms
        cpus: [{name: a, scheduler: fixed_priority}, {name: b, scheduler: fixed_priority}]
        buses: [{name: can0, kind: can, bandwidth: 1 Mbit/s}]
        tasks:
          - {name: s, cpu: a, period: 10 ms, wcet: 1 us}
          - {name: d, cpu: b, trigger: m, wcet: 1 us}
        messages: [{name: m, from: s, to: d, bus: can0, size: 10 B}]
        """
    )
    # 10 bytes: a frame of 8 (55 + 80 bits) and one of 2 (55 + 20 bits) at 1 Mbit/s
    f = r.bus_frames
    assert (f["end"] - f["start"]).tolist() == [135_000, 75_000]
