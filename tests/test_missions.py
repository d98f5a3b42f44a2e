"""The shipped missions behave as documented (slow: run by CI's slow step)."""

from __future__ import annotations

import pytest

import simparc
from simparc.ideal import simulate_ideal

pytestmark = pytest.mark.slow


def test_vortex_degrades_against_ideal_but_stays_safe():
    m = simparc.load("architecture/auv_vortex.yaml")
    r = simparc.simulate(m)
    ideal = simulate_ideal(m).control
    c = r.summary["control"]
    assert not c["collided"] and not ideal["collided"]
    # the computer's latencies cost tracking: more error, more time outside the tube
    assert c["altitude_error_settled"]["rms"] > 1.03 * ideal["altitude_error_settled"]["rms"]
    assert c["tube_violation_time"] > ideal["tube_violation_time"]
    assert all(t["deadline_misses"] == 0 for t in r.summary["tasks"].values())


def test_overloaded_vortex_misses_deadlines_and_loses_the_bottom():
    r = simparc.simulate(simparc.load("architecture/auv_vortex_overloaded.yaml"))
    s = r.summary
    assert s["cpus"]["ctrl"]["utilization"] > 0.99
    assert s["tasks"]["low_level"]["deadline_misses"] > 1000
    good = simparc.simulate(simparc.load("architecture/auv_vortex.yaml")).summary["control"]
    c = s["control"]
    assert c["collided"] or (
        c["altitude_error_settled"]["rms"] > 1.1 * good["altitude_error_settled"]["rms"] and c["min_altitude"] < good["min_altitude"]
    )


def test_profile_varying_bottom_cost_function_and_switching():
    """Figs. 20-21 over the same bottom: neither collides (the paper's section 7.4; Fig. 21's other
    claims are judged in scripts/paper_table.py and tests/test_random_profiles.py)."""
    c20 = simparc.simulate(simparc.load("architecture/paper/fig20_varying_costfn.yaml")).summary["control"]
    c21 = simparc.simulate(simparc.load("architecture/paper/fig21_varying_switching.yaml")).summary["control"]
    assert not c20["collided"] and not c21["collided"]
