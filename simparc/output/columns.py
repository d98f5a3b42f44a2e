"""Column tables (dicts of numpy arrays) read in bounded slices, and turned into CSV text a
whole column at a time, for the writers.

A formatted column is a ``(rows, width)`` ``uint8`` matrix of ASCII/UTF-8 bytes, right- or
left-padded with zero bytes, which are not text: ``csv_rows`` lays the columns side by side with
commas and newlines and drops every zero byte, giving the rows' bytes in one piece (the values
written — names, numbers — never contain a NUL character). Values come out exactly as the
per-value functions write them (``units.format_ns``, ``str(int)``, ``repr(float)``)."""

from __future__ import annotations

from collections.abc import Iterator, Sequence

import numpy as np

__all__ = ["chunks", "csv_rows", "flag_field", "float_field", "int_field", "name_field", "ns_field", "slices"]

_NS_PER_S = 1_000_000_000
_ZERO = ord("0")


def chunks(columns: dict[str, np.ndarray], names: tuple[str, ...], size: int = 65536) -> Iterator[tuple[list[int], ...]]:
    """The named columns as Python lists, ``size`` rows at a time (bounded memory)."""
    n = len(columns[names[0]])
    for a in range(0, n, size):
        yield tuple(columns[c][a : a + size].tolist() for c in names)


def slices(n: int, size: int = 65536) -> Iterator[slice]:
    """Row slices of at most ``size`` rows covering ``range(n)`` (bounded memory)."""
    for a in range(0, n, size):
        yield slice(a, min(a + size, n))


def _digits(x: np.ndarray, out: np.ndarray, leading_zeros: bool) -> None:
    """Write the decimal digits of the non-negative ``x`` into the ``(rows, width)`` ``out``
    (right-aligned); without ``leading_zeros`` the leading zeros (all but the last digit of 0)
    are padding."""
    width = out.shape[1]
    x = x.astype(np.int32 if width <= 9 else np.int64)  # a copy: divided in place below
    digit = np.empty_like(x)
    for k in range(width - 1, -1, -1):
        np.remainder(x, 10, out=digit)
        np.add(digit, _ZERO, out=out[:, k], casting="unsafe")
        np.floor_divide(x, 10, out=x)
    if not leading_zeros:
        x0 = np.zeros(len(out), dtype=bool)
        for k in range(width - 1):  # a digit is padding while every digit left of it is 0
            x0 |= out[:, k] != _ZERO
            out[~x0, k] = 0


def _width(x: np.ndarray) -> int:
    """Digits in the largest of the non-negative ``x`` (at least one)."""
    return len(str(int(x.max()))) if len(x) else 1


def _number(a: np.ndarray, empty: np.ndarray | None, fraction: bool) -> np.ndarray:
    """The byte matrix of the integers ``a`` (``fraction``: nanoseconds as seconds)."""
    a = np.asarray(a, dtype=np.int64)
    if empty is not None:
        a = np.where(empty, 0, a)  # their text is dropped; keep them from widening the column
    neg = a < 0
    signed = bool(neg.any())
    mag = np.abs(a) if signed else a
    whole = mag // _NS_PER_S if fraction else mag
    w = _width(whole)
    sign = int(signed)
    m = np.empty((len(a), sign + w + (10 if fraction else 0)), dtype=np.uint8)
    if signed:
        m[:, 0] = np.where(neg, ord("-"), 0)
    _digits(whole, m[:, sign : sign + w], leading_zeros=False)
    if fraction:
        m[:, sign + w] = ord(".")
        _digits(mag % _NS_PER_S, m[:, sign + w + 1 :], leading_zeros=True)
    if empty is not None:
        m[np.asarray(empty, dtype=bool)] = 0
    return m


def ns_field(ns: np.ndarray, empty: np.ndarray | None = None) -> np.ndarray:
    """Integer nanoseconds as exact decimal seconds, as ``units.format_ns`` writes one value
    (``1500`` -> ``0.000001500``, ``-1500`` -> ``-0.000001500``); rows where ``empty`` is true
    become empty fields."""
    return _number(ns, empty, fraction=True)


def int_field(values: np.ndarray, empty: np.ndarray | None = None) -> np.ndarray:
    """Integers in decimal, as ``str(int)``; rows where ``empty`` is true become empty fields."""
    return _number(values, empty, fraction=False)


def flag_field(flags: np.ndarray, bit: int) -> np.ndarray:
    """``1`` where ``bit`` is set in ``flags``, else ``0``."""
    return ((np.asarray(flags) & bit) != 0).astype(np.uint8).reshape(-1, 1) + np.uint8(_ZERO)


def _bytes_matrix(text: np.ndarray) -> np.ndarray:
    """An ``S``-dtype array (NUL-padded) as its ``(rows, itemsize)`` byte matrix."""
    text = np.ascontiguousarray(text)
    return text.view(np.uint8).reshape(len(text), text.dtype.itemsize)


def name_field(names: Sequence[str], index: np.ndarray) -> np.ndarray:
    """``names[i]`` (UTF-8) for every index ``i`` in the column."""
    table = np.array([n.encode("utf-8") for n in names] or [b""], dtype="S")
    if table.dtype.itemsize == 0:  # every name empty
        table = table.astype("S1")
    return _bytes_matrix(table[np.asarray(index, dtype=np.intp)])


def float_field(values: np.ndarray) -> np.ndarray:
    """Floats as Python's ``repr(float)`` writes them; NaN becomes an empty field.

    The digits come from ``repr`` itself (numpy's float printing differs from it in places), one
    bulk ``map`` over the column."""
    a = np.asarray(values, dtype=np.float64)
    text = np.array(list(map(repr, a.tolist())) or ["0"], dtype="S")[: len(a)]
    m = _bytes_matrix(text).copy()
    m[np.isnan(a)] = 0
    return m


def csv_rows(fields: Sequence[np.ndarray]) -> bytes:
    """The bytes of complete CSV rows (each ending in a newline) from equal-length formatted
    columns (see the module docstring)."""
    if not fields or not len(fields[0]):
        return b""
    n = len(fields[0])
    comma = np.full((n, 1), ord(","), dtype=np.uint8)
    parts: list[np.ndarray] = []
    for col in fields:
        parts += [col, comma]
    parts[-1] = np.full((n, 1), ord("\n"), dtype=np.uint8)
    flat = np.hstack(parts).reshape(-1)
    return flat[flat != 0].tobytes()
