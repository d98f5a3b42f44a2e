"""Physical quantities in architecture files.

A plain number is in SI base units (seconds, bytes, bit/s, metres, radians); a string carries its
unit (``"7 ms"``, ``"64 B"``, ``"10 Mbit/s"``, ``"10 deg"``). Durations become integer
nanoseconds, the kernel's clock unit, computed with exact decimal arithmetic so that ``0.1 s`` is
exactly 100 000 000 ns.
"""

from __future__ import annotations

import math
import re
from decimal import Decimal, InvalidOperation
from fractions import Fraction

__all__ = [
    "DIMENSIONS",
    "MAX_DURATION_NS",
    "MAX_SIZE_BITS",
    "format_ns",
    "ns_to_s",
    "parse_quantity",
]

#: The clock is a signed 64-bit count of nanoseconds (2^63 ns, about 292 years). One duration in
#: a file is limited to half of it (2^62 - 1 ns, about 146 years), so that an instant plus a
#: duration (a release plus its deadline, a send plus a frame time) always fits in the clock.
MAX_DURATION_NS = 2**62 - 1
#: the largest size, in bits (about 576 PB)
MAX_SIZE_BITS = 2**62 - 1
#: decimal exponents beyond this are refused before any exact arithmetic (``1e400000000``)
_MAX_EXPONENT = 40
#: longest number literal read (a million-digit string is not a quantity)
_MAX_LITERAL = 64

#: unit symbol -> factor to the base unit, per dimension. Base units: ns for durations (the
#: kernel clock), byte for sizes, bit/s for rates, metre, radian, m/s.
DIMENSIONS: dict[str, dict[str, Fraction]] = {
    "duration": {
        "ns": Fraction(1),
        "us": Fraction(1000),
        "µs": Fraction(1000),
        "ms": Fraction(10**6),
        "s": Fraction(10**9),
        "min": Fraction(60 * 10**9),
        "h": Fraction(3600 * 10**9),
    },
    "size": {
        "bit": Fraction(1, 8),
        "B": Fraction(1),
        "kB": Fraction(1000),
        "KiB": Fraction(1024),
        "MB": Fraction(10**6),
        "MiB": Fraction(1024**2),
        "GB": Fraction(10**9),
        "GiB": Fraction(1024**3),
        "TB": Fraction(10**12),
        "TiB": Fraction(1024**4),
    },
    "rate": {
        "bit/s": Fraction(1),
        "kbit/s": Fraction(10**3),
        "Mbit/s": Fraction(10**6),
        "Gbit/s": Fraction(10**9),
        "B/s": Fraction(8),
        "kB/s": Fraction(8 * 10**3),
        "MB/s": Fraction(8 * 10**6),
    },
    "length": {
        "mm": Fraction(1, 1000),
        "cm": Fraction(1, 100),
        "m": Fraction(1),
        "km": Fraction(1000),
    },
    "angle": {
        "rad": Fraction(1),
        "deg": Fraction(math.pi) / 180,
    },
    "speed": {
        "m/s": Fraction(1),
        "km/h": Fraction(1000, 3600),
        "kn": Fraction(1852, 3600),
    },
    "frequency": {
        "Hz": Fraction(1),
        "kHz": Fraction(1000),
        "MHz": Fraction(10**6),
    },
    "number": {},  # dimensionless: no unit
}

#: what a plain number means, per dimension (its factor to the base unit)
_PLAIN: dict[str, Fraction] = {
    "duration": Fraction(10**9),  # seconds
    "size": Fraction(1),
    "rate": Fraction(1),
    "length": Fraction(1),
    "angle": Fraction(1),
    "speed": Fraction(1),
    "frequency": Fraction(1),
    "number": Fraction(1),
}

_PLAIN_NAME = {
    "duration": "seconds",
    "size": "bytes",
    "rate": "bit/s",
    "length": "metres",
    "angle": "radians",
    "speed": "m/s",
    "frequency": "Hz",
    "number": "a plain number",
}

_QUANTITY = re.compile(r"^\s*([-+]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][-+]?\d+)?)\s*([^\d\s].*?)?\s*$")


def _exact(number: str | int | float) -> Fraction:
    """Exact value of a decimal literal (a float is read back through its shortest repr)."""
    if isinstance(number, bool):
        raise ValueError("expected a number, got a boolean")
    text = str(number) if not isinstance(number, str) else number
    if len(text) > _MAX_LITERAL:
        raise ValueError(f"number too long ({len(text)} characters; at most {_MAX_LITERAL})")
    if not text.isascii():
        raise ValueError(f"not a number: {_clip(text)} (only ASCII digits are numbers)")
    try:
        d = Decimal(text)
    except (InvalidOperation, ValueError) as exc:
        raise ValueError(f"not a number: {_clip(text)}") from exc
    if not d.is_finite():
        raise ValueError("must be finite")
    if d and abs(d.adjusted()) > _MAX_EXPONENT:
        raise ValueError(f"{_clip(text)} is out of range (|exponent| at most {_MAX_EXPONENT})")
    return Fraction(d)


def written_ratio(x: float) -> Fraction:
    """A float as the decimal it was written as (its shortest repr), exactly: ``0.3`` is 3/10,
    not the binary float's 5404319552844595/18014398509481984 (a CPU ``speed``: 3 ms of work at
    speed 0.3 is exactly 10 ms)."""
    return Fraction(repr(float(x)))


def _clip(text: str) -> str:
    r = repr(text)
    return r if len(r) <= 40 else r[:37] + "..."


def parse_quantity(value: object, dimension: str) -> Fraction:
    """Exact value of ``value`` in the base unit of ``dimension``.

    Raises ``ValueError`` with a message fit for a user when the value is malformed or its unit
    does not belong to the dimension.
    """
    units = DIMENSIONS[dimension]
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise ValueError(f"expected a {dimension} (a number in {_PLAIN_NAME[dimension]} or a string with a unit)")
    if isinstance(value, (int, float)):
        if isinstance(value, float) and not math.isfinite(value):
            raise ValueError(f"{dimension} must be finite")
        if isinstance(value, int) and value.bit_length() > 128:
            raise ValueError(f"{dimension} out of range")
        return _exact(value) * _PLAIN[dimension]
    if len(value) > 200:
        raise ValueError(f"malformed {dimension}: {len(value)} characters")
    match = _QUANTITY.match(value)
    if not match:
        if not units:  # a plain number: no unit to give
            raise ValueError(f"malformed {dimension} {value!r}: expected a number, e.g. {_example(dimension)}")
        raise ValueError(f"malformed {dimension} {value!r}: expected a number and a unit, e.g. {_example(dimension)}")
    number, unit = match.group(1), match.group(2)
    if unit is None:
        return _exact(number) * _PLAIN[dimension]
    unit = unit.strip().replace("\u03bc", "\u00b5")  # Greek mu (μ) read as the micro sign (µ)
    if unit not in units:
        other = next((d for d, u in DIMENSIONS.items() if unit in u), None)
        hint = f" ({unit!r} is a {other})" if other else ""
        if not units:
            raise ValueError(f"expected {_PLAIN_NAME[dimension]}, without a unit ({unit!r}{hint})")
        raise ValueError(
            f"unit {unit!r} is not {'an' if dimension[0] in 'aeiou' else 'a'} {dimension} unit{hint}; use one of {', '.join(units)}"
        )
    return _exact(number) * units[unit]


def _example(dimension: str) -> str:
    return {
        "duration": "'7 ms'",
        "size": "'64 B'",
        "rate": "'10 Mbit/s'",
        "length": "'5 m'",
        "angle": "'10 deg'",
        "speed": "'3 m/s'",
        "frequency": "'10 Hz'",
        "number": "'1e-3'",
    }[dimension]


def duration_ns(value: object) -> int:
    """A duration in integer nanoseconds; a value that is not a whole number of ns is an error."""
    exact = parse_quantity(value, "duration")
    if exact.denominator != 1:
        raise ValueError(f"duration {value!r} is not a whole number of nanoseconds")
    if abs(exact) > MAX_DURATION_NS:
        raise ValueError(f"duration {value!r} is beyond the clock's range (at most 2^62 - 1 ns, about 146 years)")
    return int(exact)


def ns_to_s(ns: int) -> float:
    """Nanoseconds to float seconds (the plant and task-code boundary)."""
    return ns / 1e9


def format_ns(ns: int) -> str:
    """Exact decimal seconds for an integer nanosecond time (``1500`` -> ``"0.000001500"``)."""
    sign = "-" if ns < 0 else ""
    ns = abs(ns)
    return f"{sign}{ns // 1_000_000_000}.{ns % 1_000_000_000:09d}"


def human_ns(ns: float) -> str:
    """A short human reading of a duration in ns (``1.5 ms``) for terminal tables."""
    a = abs(ns)
    if a >= 1e9:
        return f"{ns / 1e9:.4g} s"
    if a >= 1e6:
        return f"{ns / 1e6:.4g} ms"
    if a >= 1e3:
        return f"{ns / 1e3:.4g} us"
    return f"{ns:.4g} ns"
