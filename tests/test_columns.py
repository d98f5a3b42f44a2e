"""The column-wise CSV formatters against the per-value functions they replace, by both row
encoders (the compiled one and the numpy one), and the two against each other."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

from simparc.output import columns
from simparc.output.columns import (
    compiled_records,
    csv_rows,
    flag_field,
    float_field,
    int_field,
    name_field,
    ns_field,
    numpy_records,
    records,
    us_field,
)
from simparc.units import format_ns

needs_compiled = pytest.mark.skipif(not columns.COMPILED, reason="the compiled row encoder is not built (no C compiler at install)")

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


@pytest.fixture(params=["compiled", "numpy"], autouse=True)
def encoder(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> str:
    """Every test of this file by each encoder (``records`` and ``csv_rows`` use the one chosen)."""
    if request.param == "numpy":
        monkeypatch.setattr(columns, "_compiled", None)
    elif not columns.COMPILED:
        pytest.skip("the compiled row encoder is not built (no C compiler at install)")
    return request.param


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


def test_int64_extremes() -> None:
    vals = [2**63 - 1, -(2**63) + 1, 0, -(2**63), 7]
    a = np.array(vals, dtype=np.int64)
    assert _lines(ns_field(a), int_field(a), us_field(a)) == [f"{format_ns(v)},{v},{v / 1000.0!r}" for v in vals]


def test_long_names_and_constants() -> None:
    """Texts longer than the compiled encoder's short copies, and many names, UTF-8 ones."""
    names = ["x" * 40, "é" * 20, "", "y", *[f"task_{i}" for i in range(500)]]
    idx = np.arange(2000) % len(names)
    head, sep = b'{"a long constant before every row":', b"; and a long constant between two fields; "
    got = records([head, name_field(names, idx), sep, int_field(idx), b"\n"]).decode("utf-8").splitlines()
    assert got == [f"{head.decode()}{names[i]}{sep.decode()}{i}" for i in idx.tolist()]


@needs_compiled
def test_the_two_encoders_write_the_same_bytes(encoder: str) -> None:
    """Random tables of every kind of part, side by side in random orders, by both encoders."""
    if encoder == "numpy":
        pytest.skip("the comparison runs once")
    rng = np.random.default_rng(7)
    names = ["a", "ünï,", "x" * 33, "", "t,"]
    consts = [b",", b"\n", b"", b"--", b"=" * 40, b'{"ph":"X","pid":1,"tid":']
    for trial in range(60):
        n = int(rng.choice([1, 2, 7, 100, 3000]))
        big = rng.integers(-(2**62), 2**62, n)
        small = rng.integers(0, 10 ** int(rng.integers(1, 16)), n)
        mask = rng.random(n) < 0.3
        floats = rng.standard_normal(n) * 10.0 ** rng.integers(-30, 30, n)
        index = rng.integers(-1, len(names) + 1, n)  # out of range: clipped
        kinds = [
            ns_field(small),
            ns_field(big, mask),
            int_field(big),
            int_field(small, mask),
            us_field(small),
            us_field(big),
            float_field(floats),
            name_field(names, index),
            flag_field(small, 1),
        ]
        parts: list = []
        for _ in range(int(rng.integers(1, 8))):
            if rng.random() < 0.5:
                parts.append(consts[int(rng.integers(len(consts)))])
            parts.append(kinds[int(rng.integers(len(kinds)))])
        # each way round: a field laid out by one encoder is the same field to the other
        first = bytes(compiled_records(parts)) if trial % 2 else bytes(numpy_records(parts))
        assert bytes(compiled_records(parts)) == bytes(numpy_records(parts)) == first, trial


@pytest.mark.skipif(not os.environ.get("SIMPARC_EXPECT_COMPILED"), reason="only where the compiled encoder must be built (CI)")
def test_the_compiled_encoder_is_built(encoder: str) -> None:
    assert columns.COMPILED or encoder == "numpy"


def _float_families(n: int, seed: int) -> dict[str, np.ndarray]:
    """Doubles of every kind the compiled encoder treats apart: all bit patterns (subnormals,
    huge and tiny exponents, inf, NaN), the range it computes exactly, short decimals, integers,
    powers of ten and of two and their neighbours, halves and eighths, 15-digit values."""
    rng = np.random.default_rng(seed)
    p10, p2 = 10.0 ** np.arange(-20, 40), 2.0 ** np.arange(-1074, 1024)
    return {
        "bits": np.frombuffer(rng.bytes(8 * n), dtype=np.float64),
        "log-uniform": rng.standard_normal(n) * 10.0 ** rng.integers(-16, 38, n),
        "uniform": rng.random(n),
        "decimals": rng.integers(0, 10**7, n) / 10.0 ** rng.integers(0, 8, n),
        "integers": rng.integers(-(10**17), 10**17, n).astype(np.float64),
        "ratios": rng.integers(1, 10**17, n) / 10.0 ** rng.integers(0, 30, n),
        "15 digits": rng.integers(1, 10**15, n) * 10.0 ** rng.integers(-10, 10, n),
        "eighths": rng.integers(-1000, 1000, n) / 8.0,
        "edges": np.concatenate(
            [p10, np.nextafter(p10, 0), np.nextafter(p10, np.inf), p10 * 9.999999999999999, p10 * 1.5, p2, np.nextafter(p2, 0)]
            + [np.nextafter(p2, np.inf), -p2, [0.0, -0.0, np.inf, -np.inf, np.nan, 5e-324, 2.2250738585072014e-308]]
        ),
    }


def _float_texts(a: np.ndarray) -> list[str]:
    return bytes(records([float_field(a), b"\n"])).decode("ascii").split("\n")[:-1]


def test_float_field_is_repr_for_every_kind_of_double() -> None:
    for family, a in _float_families(20_000, 11).items():
        want = ["" if v != v else repr(v) for v in a.tolist()]
        assert _float_texts(a) == want, family


@pytest.mark.slow
def test_float_field_is_repr_for_millions_of_doubles(encoder: str) -> None:
    if encoder == "numpy":
        pytest.skip("the numpy encoder calls repr itself")
    for seed in (1, 2):
        for family, a in _float_families(1_000_000, seed).items():
            want = ["" if v != v else repr(v) for v in a.tolist()]
            assert _float_texts(a) == want, (family, seed)


def test_write_records_writes_what_records_gives() -> None:
    import io

    a = np.arange(-5, 20_000, 7, dtype=np.int64)

    def parts(x: np.ndarray) -> list:
        return [name_field(["a,", "bb,"], x % 2), ns_field(x, x < 0), b",", us_field(np.abs(x)), b",", float_field(x / 3), b"\n"]

    f = io.BytesIO()
    for s in columns.slices(len(a), 1000):
        columns.write_records(f, parts(a[s]))
    assert f.getvalue() == records(parts(a))


def test_parts_of_different_lengths_are_refused() -> None:
    with pytest.raises(ValueError):
        records([int_field(np.arange(3)), b",", int_field(np.arange(5)), b"\n"])


def test_a_name_with_a_nul_character_is_refused() -> None:
    with pytest.raises(ValueError, match="NUL"):
        name_field(["a", "b\0c"], np.zeros(2, dtype=np.intp))


def test_parts_that_write_nothing() -> None:
    """Rows of empty names and constants only (the compiled encoder's short copies still need
    their room)."""
    idx = np.zeros(3, dtype=np.intp)
    assert records([name_field([""], idx)]) == b""
    assert records([b"", name_field([""], idx), b""]) == b""
    assert records([name_field(["", "x"], np.arange(4) % 2), b""]) == b"xx"


@needs_compiled
def test_microseconds_that_need_repr_hold_the_interpreter(encoder: str) -> None:
    """Microsecond values outside 0..10**15 ns go through Python's repr, which needs the
    interpreter the compiled encoder lets go of otherwise: Python's development mode aborts
    the process if its allocator is called without it."""
    import subprocess
    import sys

    if encoder == "numpy":
        pytest.skip("the compiled encoder's case, in a process of its own")
    code = (
        "import numpy as np\n"
        "from simparc.output.columns import records, us_field\n"
        "v = [123456789012345500, 10**18 + 500, 2**50 * 1000, -(2**50) * 1000, -1500, 1500]\n"
        "print(records([us_field(np.array(v, dtype=np.int64)), b' ']).decode())\n"
    )
    out = subprocess.run([sys.executable, "-X", "dev", "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    vals = [123456789012345500, 10**18 + 500, 2**50 * 1000, -(2**50) * 1000, -1500, 1500]
    assert out.stdout.split() == [repr(v / 1000.0) for v in vals]
