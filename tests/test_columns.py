"""The column-wise CSV formatters against the per-value functions they replace."""

from __future__ import annotations

import math

import numpy as np

from simparc.output.columns import csv_rows, flag_field, float_field, int_field, name_field, ns_field, records, us_field
from simparc.units import format_ns

EDGES = [
    0,
    1,
    9,
    10,
    999_999_999,
    1_000_000_000,
    1_000_000_001,
    600 * 10**9 + 7,
    10**18,
    10**18 + 1,
    2**62,
    2**63 - 1,
    -1,
    -1500,
    -(10**9),
    -(2**62),
]


def _lines(*fields: np.ndarray) -> list[str]:
    return csv_rows(fields).decode("utf-8").splitlines()


def test_ns_and_int_fields_match_format_ns_and_str() -> None:
    rng = np.random.default_rng(1)
    a = np.concatenate([np.array(EDGES, dtype=np.int64), rng.integers(-(10**13), 10**13, 5000)])
    empty = rng.random(len(a)) < 0.2
    got = _lines(ns_field(a), ns_field(a, empty), int_field(a), int_field(a, empty))
    want = [f"{format_ns(v)},{'' if e else format_ns(v)},{v},{'' if e else v}" for v, e in zip(a.tolist(), empty.tolist())]
    assert got == want


def test_float_name_and_flag_fields() -> None:
    vals = [0.0, -0.0, 0.1, 1e-7, 1e16, 123456789.123, math.inf, -math.inf, math.nan, 5e-324, 1.7976931348623157e308]
    a = np.array(vals)
    names = ["a", "ünï", "longer_name"]
    idx = np.arange(len(a)) % 3
    got = _lines(float_field(a), name_field(names, idx), flag_field(idx, 2))
    want = [f"{'' if v != v else repr(v)},{names[i]},{1 if i & 2 else 0}" for v, i in zip(vals, idx.tolist())]
    assert got == want


def test_empty_columns_give_no_rows() -> None:
    assert csv_rows([ns_field(np.array([], dtype=np.int64)), float_field(np.array([]))]) == b""


def test_us_field_matches_repr_of_microseconds() -> None:
    edges = [
        0,
        1,
        9,
        10,
        99,
        100,
        999,
        1000,
        1001,
        1500,
        7_000_000,
        1_234_567,
        10**12,
        10**15 - 1,
        10**15,
        10**15 + 1,
        10**18,
        2**62,
        -1,
        -1500,
    ]
    rng = np.random.default_rng(2)
    for scale in (10**3, 10**6, 10**9, 10**12, 10**15, 10**17):
        for vals in (
            edges,
            rng.integers(0, scale, 2000).tolist(),
            (rng.integers(0, scale // 1000, 2000) * 1000).tolist(),
            (rng.integers(0, scale // 100, 2000) * 100).tolist(),
        ):
            a = np.array(vals, dtype=np.int64)
            assert _lines(us_field(a), int_field(a)) == [f"{v / 1000.0!r},{v}" for v in vals]


def test_one_value_columns_and_constant_parts() -> None:
    for v in (0, 1, 10**9, 10**18, -1):
        a = np.array([v, v], dtype=np.int64)
        assert (
            bytes(records([b"<", ns_field(a), b"|", int_field(a), b"|", us_field(a), b">\n"]))
            == f"<{format_ns(v)}|{v}|{v / 1000.0!r}>\n".encode() * 2
        )


def test_empty_columns_give_no_rows_anywhere() -> None:
    e = np.array([], dtype=np.int64)
    assert records([b"x", ns_field(e), int_field(e), us_field(e), name_field(["a"], e), flag_field(e, 1), b"\n"]) == b""
