"""The cheap bound of trace.json's size, which the CLI checks before estimating the size: above
the estimate (itself above the file's size) on runs with ISRs, several cores and a bus."""

from __future__ import annotations

from pathlib import Path

import pytest

import simparc
from simparc.output.trace import trace_size, trace_size_bound, write_chrome_trace

from .conftest import ROOT


@pytest.mark.parametrize("name, duration", [("minimal.yaml", "2 s"), ("vortex_2cpu.yaml", "2 s"), ("can_davis2007.yaml", "1 s")])
def test_the_cheap_bound_is_above_the_trace_size_and_the_file(name: str, duration: str, tmp_path: Path) -> None:
    r = simparc.simulate(simparc.load(ROOT / "architecture" / "timing" / name, [f"duration={duration}"]))
    write_chrome_trace(r, tmp_path / "trace.json")
    bound = trace_size_bound(r)
    assert bound >= trace_size(r) >= (tmp_path / "trace.json").stat().st_size
    assert bound < 2 * trace_size(r)  # a bound, not a guess: close enough to skip the estimate
