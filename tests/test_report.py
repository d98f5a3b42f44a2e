"""The terminal tables of ``simparc run``: a large model shows its worst rows, and says so."""

from __future__ import annotations

import re
from pathlib import Path

from click.testing import CliRunner

from simparc.cli import main
from simparc.report import TABLE_ROWS


def _model(tmp_path: Path, tasks: int) -> Path:
    """``tasks`` tasks of 0.3 ms every 10 ms on one fixed-priority CPU (priority = index): above
    33 tasks it is overloaded, and the lowest priorities miss their deadlines."""
    rows = "\n".join(f"  - {{name: task{i:02d}, cpu: c, period: 10 ms, wcet: 300 us, priority: {i}}}" for i in range(tasks))
    f = tmp_path / "m.yaml"
    f.write_text(f"duration: 200 ms\ncpus: [{{name: c, scheduler: fixed_priority}}]\ntasks:\n{rows}\n")
    return f


def _shown(out: str) -> list[str]:
    return re.findall(r"│ (task\d\d) ", out)


def test_a_large_model_shows_its_worst_tasks_first(tmp_path: Path) -> None:
    res = CliRunner().invoke(main, ["run", str(_model(tmp_path, 40)), "-o", str(tmp_path / "o"), "--no-plots"])
    assert res.exit_code == 0, res.output
    shown = _shown(res.output)
    assert len(shown) == TABLE_ROWS == 30
    # 33 tasks of 0.3 ms fit in a 10 ms period: task33 gets 0.1 ms of each (its backlog grows),
    # task34..39 never run. Those with the most jobs missed or unfinished come first (the six
    # that never run tie: the model's order), then the longest responses (lower priorities)
    assert shown[:7] == [f"task{i}" for i in range(34, 40)] + ["task33"]
    assert shown[7:] == [f"task{i}" for i in range(32, 9, -1)]
    assert "30 of 40 tasks shown" in " ".join(res.output.split())


def test_a_small_model_shows_every_task_in_order(tmp_path: Path) -> None:
    res = CliRunner().invoke(main, ["run", str(_model(tmp_path, 12)), "-o", str(tmp_path / "o"), "--no-plots"])
    assert res.exit_code == 0, res.output
    assert _shown(res.output) == [f"task{i:02d}" for i in range(12)]
    assert "shown" not in res.output


def test_a_large_analysis_shows_its_worst_items_first(tmp_path: Path) -> None:
    res = CliRunner().invoke(main, ["analyze", str(_model(tmp_path, 40)), "--no-sim"])
    assert res.exit_code == 0, res.output
    shown = _shown(res.output)
    assert len(shown) == TABLE_ROWS
    # task33..39 cannot be bounded (their level's utilisation is above 1: 34 x 0.03 = 1.02 from
    # task33 on); they come first, then the bounds nearest their deadlines (lower priorities)
    assert set(shown[:7]) == {f"task{i}" for i in range(33, 40)}
    assert shown[7:] == [f"task{i}" for i in range(32, 9, -1)]
    caption = " ".join(res.output.split())
    assert "30 of 40 items shown, simulated values above their bound, then deadline misses, items not bounded" in caption
