"""Sizes a user can ask for by mistake are refused before anything is built: study grids."""

from __future__ import annotations

from pathlib import Path

import pytest

from simparc.errors import ConfigError
from simparc.study import MAX_RUNS, load_study

ARCH = Path(__file__).resolve().parent.parent / "architecture" / "auv_vortex.yaml"


def study(tmp_path: Path, vary: str, seeds: int = 1) -> Path:
    f = tmp_path / "s.yaml"
    f.write_text(f"architecture: {ARCH}\nvary:\n{vary}\nseeds: {seeds}\nmetrics: [control.collided]\n")
    return f


@pytest.mark.parametrize(
    "vary, seeds, where, message",
    [
        ("  tasks.low_level.period: {from: 10 ms, to: 200 ms, num: 1e29}", 1, "vary.tasks.low_level.period.num", "expected a whole number"),
        (
            "  tasks.low_level.period: {from: 10 ms, to: 200 ms, num: 200000}",
            1,
            "vary.tasks.low_level.period.num",
            "less than or equal to 100000",
        ),
        ("  tasks.low_level.period: {from: 10 ms, to: 200 ms, num: 1000}", 2000, "vary", f"at most {MAX_RUNS:,}"),
        (
            "  tasks.low_level.period: {from: 10 ms, to: 200 ms, num: 1000}\n  seed: {from: 1, to: 2000, num: 2000}",
            1,
            "vary",
            "= 2,000,000 runs",
        ),
        ("  tasks.low_level.period: 7", 1, "vary.tasks.low_level.period", "expected a list, not 7"),
    ],
)
def test_oversized_or_malformed_grids_are_located_errors(tmp_path, vary, seeds, where, message):
    with pytest.raises(ConfigError) as e:
        load_study(study(tmp_path, vary, seeds))
    (issue,) = e.value.issues
    assert issue.path == where and message in issue.message and issue.line is not None, issue
