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


#: bottoms drawn by hand, not by the generator, within its domain (slopes within +-55 deg,
#: breaks from -100 to +70 deg): a -100 deg edge at the top of a 50 deg climb (the map sees
#: the top of the climb and the first metres of the far side as one run until the far side is
#: long enough to cut), a staircase of 30 deg breaks, and rounded slopes
HAND = {
    "ridge": [
        {"line": "200 m"},
        {"break": "50 deg"},
        {"line": "80 m"},
        {"break": "-100 deg"},
        {"line": "80 m"},
        {"break": "50 deg"},
        {"line": "500 m"},
    ],
    "stairs": [
        {"line": "150 m"},
        {"break": "30 deg"},
        {"line": "60 m"},
        {"break": "-30 deg"},
        {"line": "80 m"},
        {"break": "30 deg"},
        {"line": "60 m"},
        {"break": "-30 deg"},
        {"line": "400 m"},
    ],
    "rounded": [
        {"line": "150 m"},
        {"arc": "300 m", "angle": "25 deg"},
        {"line": "100 m"},
        {"arc": "200 m", "angle": "-40 deg"},
        {"line": "500 m"},
    ],
}


@pytest.mark.parametrize("name", sorted(HAND))
def test_switching_follower_on_hand_drawn_bottoms(name):
    import yaml

    import simparc

    d = yaml.safe_load(rp.FILES["switching"].read_text(encoding="utf-8"))
    d["plant"]["params"]["seabed"] = {"start": ["0 m", "600 m"], "segments": HAND[name]}
    m = rp.criteria(simparc.simulate(simparc.loads(yaml.safe_dump(d), name=name)))
    assert rp.verdict(m) == [], m
