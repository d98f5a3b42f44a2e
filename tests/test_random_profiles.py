"""Both followers over ten seeded random bottoms (slow: run by CI's slow step), judged by Fig. 21's
claims made measurable (scripts/random_profiles.py; the table is docs/random-profiles.md).

Every figure is computed from the run's recorded timeseries. The targets the switching follower
does not reach yet are marked ``xfail(strict=True)`` with the figure measured, so that one that
starts passing is noticed; none is loosened.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

_spec = importlib.util.spec_from_file_location("random_profiles", Path(__file__).resolve().parent.parent / "scripts" / "random_profiles.py")
rp = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(rp)  # type: ignore[union-attr]

#: measured when this test was written (docs/random-profiles.md): the targets each profile misses
#: (none: every profile meets all three; a target missed again is a plain failure)
MISSED: dict[int, set[str]] = {}


@pytest.fixture(scope="module")
def switching() -> dict[int, dict]:
    return {seed: rp.run("switching", seed) for seed in rp.SEEDS}


@pytest.mark.parametrize("seed", rp.SEEDS)
def test_switching_follower_never_collides(switching, seed):
    assert not switching[seed]["collided"]


def _target(name: str, seed: int):
    marks = [pytest.mark.xfail(strict=True, reason=f"profile {seed}: target not reached yet")] if name in MISSED.get(seed, ()) else []
    return pytest.param(name, seed, marks=marks, id=f"{name}-{seed}")


@pytest.mark.parametrize(("name", "seed"), [_target(n, s) for n in ("inside", "rate", "rms") for s in rp.SEEDS])
def test_switching_follower_targets(switching, name, seed):
    m = switching[seed]
    if name == "inside":
        assert m["inside"] >= rp.INSIDE_MIN  # inside y_d +- 10 m at least 85 % of the time
    elif name == "rate":
        assert m["rate_run"] <= rp.RATE_RUN_MAX  # no sustained bang-bang on the pitch rate
    else:
        assert m["rms"] <= rp.RMS_MAX  # settled rms altitude error


@pytest.mark.parametrize("seed", rp.SEEDS)
def test_cost_function_follower_stays_in_its_tube(seed):
    m = rp.run("cost_function", seed)
    assert not m["collided"]
    assert m["inside"] == 1.0
