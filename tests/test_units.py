from fractions import Fraction

import pytest

from simparc.units import duration_ns, format_ns, parse_quantity


@pytest.mark.parametrize(
    "text, ns",
    [
        ("7 ms", 7_000_000),
        ("250 us", 250_000),
        ("250µs", 250_000),
        ("2 min", 120_000_000_000),
        ("0.1", 100_000_000),
        (0.03, 30_000_000),
        (3, 3_000_000_000),
        ("1e-3 s", 1_000_000),
        ("15 ns", 15),
    ],
)
def test_durations_are_exact_nanoseconds(text, ns):
    assert duration_ns(text) == ns


def test_periods_like_a_tenth_never_drift():
    # 0.1 s is exactly 10^8 ns: a million periods land exactly on 10^5 s
    assert duration_ns(0.1) * 1_000_000 == 100_000 * 10**9


@pytest.mark.parametrize("text", ["7 kg", "7 B", "ms", "seven ms", "7 mss", True, None, [1]])
def test_bad_durations_are_refused(text):
    with pytest.raises(ValueError):
        duration_ns(text)


def test_wrong_dimension_names_the_dimension():
    with pytest.raises(ValueError, match="'B' is a size"):
        duration_ns("64 B")


def test_sub_nanosecond_duration_is_refused():
    with pytest.raises(ValueError, match="whole number of nanoseconds"):
        duration_ns("0.5 ns")


def test_sizes_rates_angles():
    assert parse_quantity("64 B", "size") == 64
    assert parse_quantity("1 KiB", "size") == 1024
    assert parse_quantity("10 Mbit/s", "rate") == 10**7
    assert parse_quantity("1 MB/s", "rate") == 8 * 10**6
    assert float(parse_quantity("180 deg", "angle")) == pytest.approx(3.141592653589793)
    assert parse_quantity("5 m", "length") == Fraction(5)


@pytest.mark.parametrize("ns, text", [(0, "0.000000000"), (1, "0.000000001"), (1_500_000_000, "1.500000000"), (-2, "-0.000000002")])
def test_format_keeps_nanoseconds(ns, text):
    assert format_ns(ns) == text
