"""Mutated shipped architecture files (``tests/fuzz.py``): ``validate`` and a short ``run`` exit 0
or 2, never with a traceback, within a time bound and a memory bound, writing nothing outside
the output folder and no complete-looking output folder for exit 2."""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from . import fuzz

MEMORY_MB = 3000


def _property(source, rnd, n_data, n_text):
    data, ops = fuzz.mutate(source, rnd, n_data, n_text)
    try:
        fuzz.check_mutant(data, source.stem, time_bound=20.0)
    except fuzz.Timeout:
        pytest.fail(f"hang: {source.name} {ops}")
    except AssertionError as exc:
        raise AssertionError(f"{source.name} {ops}: {exc}") from None
    assert fuzz.max_rss_mb() < MEMORY_MB, f"{source.name} {ops}: peak RSS {fuzz.max_rss_mb():.0f} MB"


_SETTINGS = dict(deadline=None, derandomize=True, database=None, suppress_health_check=list(HealthCheck))
_ARGS = (st.sampled_from(fuzz.SHIPPED), st.randoms(use_true_random=False), st.integers(0, 3), st.integers(0, 2))


@settings(max_examples=200, **_SETTINGS)
@given(*_ARGS)
def test_mutants_are_errors_or_clean_runs(source, rnd, n_data, n_text):
    _property(source, rnd, n_data, n_text)


@pytest.mark.slow
@settings(max_examples=1200, **_SETTINGS)
@given(*_ARGS)
def test_many_mutants_are_errors_or_clean_runs(source, rnd, n_data, n_text):
    _property(source, rnd, n_data, n_text)
