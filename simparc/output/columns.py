"""Text tables built a whole column at a time, for the writers: no Python work per row.

A *field* is a ``(rows, width)`` ``uint8`` matrix of ASCII/UTF-8 bytes in which a zero byte is
no byte: the padding of values narrower than the column (the text written never contains a NUL
character). ``records`` lays fields and constant texts side by side and drops every zero byte,
giving the bytes of all rows in one piece; ``csv_rows`` does so with commas and newlines.

Values come out exactly as the per-value functions write them: ``units.format_ns``
(``ns_field``), ``str(int)`` (``int_field``), ``repr(ns / 1000.0)`` (``us_field``: the trace's
microseconds), ``repr(float)`` (``float_field``), a table of names (``name_field``).

How, in a few numpy calls per column: decimal digits by repeated division of 32-bit groups of
at most nine digits, leading zeros turned into padding as they are produced (only in the columns
where a value can be that short); the rows assembled in one preallocated matrix (the constants
broadcast into it once, each field copied into its column range); the padding dropped by
``bytes.replace`` when it is sparse (its cost grows with the number of zero bytes) or by a boolean
mask when it is dense (its cost grows with the bytes).
"""

from __future__ import annotations

import threading
from collections.abc import Iterator, Sequence
from typing import BinaryIO

import numpy as np

__all__ = [
    "CHUNK_ROWS",
    "chunks",
    "csv_rows",
    "flag_field",
    "float_field",
    "int_field",
    "name_field",
    "ns_field",
    "records",
    "slices",
    "us_field",
]

_NS_PER_S = 1_000_000_000
_ZERO = ord("0")
_GROUP = 9  # decimal digits in one 32-bit group
#: below this share of zero bytes ``bytes.replace`` removes them faster than a boolean mask
_SPARSE = 1 / 24

Part = bytes | np.ndarray
"""A piece of every row: constant text, or a field (``(rows, width)`` ``uint8``, 0 = no byte)."""


def chunks(columns: dict[str, np.ndarray], names: tuple[str, ...], size: int = 65536) -> Iterator[tuple[list[int], ...]]:
    """The named columns as Python lists, ``size`` rows at a time (bounded memory)."""
    n = len(columns[names[0]])
    for a in range(0, n, size):
        yield tuple(columns[c][a : a + size].tolist() for c in names)


#: rows formatted at a time by the writers (bounded memory; about 3 MB of text)
CHUNK_ROWS = 32768


def slices(n: int, size: int | None = None) -> Iterator[slice]:
    """Row slices of at most ``size`` (``CHUNK_ROWS``) rows covering ``range(n)``."""
    size = size or CHUNK_ROWS
    for a in range(0, n, size):
        yield slice(a, min(a + size, n))


def _ndigits(v: int) -> int:
    """Decimal digits of the non-negative ``v`` (1 for 0)."""
    return len(str(v))


def _group_digits(part: np.ndarray, out: np.ndarray, pad_from: int, higher: np.ndarray | None) -> None:
    """Write the ``out.shape[1]`` decimal digits of the int32 ``part`` into ``out`` (right-aligned,
    zero-filled); in the columns left of ``pad_from`` a digit with nothing but zeros left of it is
    padding (a zero byte) unless ``higher`` (int32 0/1: the value has digits left of this group).
    ``part`` is not modified."""
    width = out.shape[1]
    scratch = (np.empty_like(part), np.empty_like(part))
    d = np.empty_like(part)
    f = np.empty_like(part) if pad_from > 0 else None
    y = part
    for k in range(width - 1, -1, -1):
        if k == 0 and f is None:  # y < 10: the digit itself
            np.add(y, _ZERO, out=out[:, 0], casting="unsafe")
            break
        q = scratch[k % 2]
        np.floor_divide(y, 10, out=q)
        np.multiply(q, 10, out=d)
        np.subtract(y, d, out=d)
        if k < pad_from:
            assert f is not None
            # the digit is text when anything is left of it, itself included: y > 0 (y >= 0)
            np.minimum(y, 1, out=f)
            if higher is not None:
                np.maximum(f, higher, out=f)
            np.multiply(f, _ZERO, out=f)
            np.add(d, f, out=d)
            np.copyto(out[:, k], d, casting="unsafe")
        else:
            np.add(d, _ZERO, out=out[:, k], casting="unsafe")
        y = q


def _digits(x: np.ndarray, out: np.ndarray, pad: bool = True, shortest: int | None = None) -> None:
    """Write the decimal digits of the non-negative integers ``x`` right-aligned into the
    ``(rows, width)`` ``out`` (``width`` at least the digits of ``x.max()``). With ``pad`` the
    leading zeros are padding (0 stays ``0``), else they are written; ``shortest`` (the digits of
    ``x.min()``, computed when not given) limits the columns where padding can occur."""
    n, width = out.shape
    if n == 0 or width == 0:
        return
    if pad:
        if shortest is None:
            shortest = _ndigits(int(x.min()))
        pad_cols = width - shortest  # columns [0, pad_cols) may be padding
    else:
        pad_cols = 0
    if width <= _GROUP:
        _group_digits(x.astype(np.int32, copy=False), out, pad_cols, None)
        return
    # groups of nine digits from the right; a group's leading zeros are padding only where the
    # value has no digits left of the group
    y = np.asarray(x, dtype=np.int64)
    col = width
    while col > 0:
        take = min(_GROUP, col)
        if col > _GROUP:
            q = y // 10**take
            part = (y - q * 10**take).astype(np.int32)
            higher = np.minimum(q, 1).astype(np.int32) if col - take < pad_cols else None
        else:
            q, part, higher = y, y.astype(np.int32), None
        _group_digits(part, out[:, col - take : col], max(0, pad_cols - (col - take)), higher)
        y = q
        col -= take


def _number(a: np.ndarray, empty: np.ndarray | None, fraction: bool) -> np.ndarray:
    """The field of the integers ``a`` (``fraction``: nanoseconds as seconds with nine decimals)."""
    a = np.asarray(a, dtype=np.int64)
    n = len(a)
    if n == 0:
        return np.zeros((0, 1), dtype=np.uint8)
    if empty is not None:
        empty = np.asarray(empty, dtype=bool)
        if empty.any():
            a = np.where(empty, 0, a)  # their text is dropped; keep them from widening the column
        else:
            empty = None
    lo, hi = int(a.min()), int(a.max())
    signed = lo < 0
    mag = np.abs(a) if signed else a
    top = max(hi, -lo)
    if top < 2**31:
        mag = mag.astype(np.int32)
    bottom = 0 if signed else lo  # the smallest magnitude, as far as padding goes
    if fraction:
        whole = mag // _NS_PER_S
        frac = (mag - whole * _NS_PER_S).astype(np.int32, copy=False)
        w, shortest = _ndigits(top // _NS_PER_S), _ndigits(bottom // _NS_PER_S)
    else:
        whole, frac = mag, None
        w, shortest = _ndigits(top), _ndigits(bottom)
    sign = int(signed)
    m = np.empty((n, sign + w + (10 if fraction else 0)), dtype=np.uint8)
    if signed:
        np.multiply(a < 0, ord("-"), out=m[:, 0], casting="unsafe")
    _digits(whole, m[:, sign : sign + w], pad=True, shortest=shortest)
    if frac is not None:
        m[:, sign + w] = ord(".")
        _digits(frac, m[:, sign + w + 1 :], pad=False)
    if empty is not None:
        m[empty] = 0
    return m


def ns_field(ns: np.ndarray, empty: np.ndarray | None = None) -> np.ndarray:
    """Integer nanoseconds as exact decimal seconds, as ``units.format_ns`` writes one value
    (``1500`` -> ``0.000001500``, ``-1500`` -> ``-0.000001500``); rows where ``empty`` is true
    become empty fields."""
    return _number(ns, empty, fraction=True)


def int_field(values: np.ndarray, empty: np.ndarray | None = None) -> np.ndarray:
    """Integers in decimal, as ``str(int)``; rows where ``empty`` is true become empty fields."""
    return _number(values, empty, fraction=False)


#: below this many nanoseconds ``ns / 1000.0`` has at most 15 significant digits, so its
#: ``repr`` is the exact decimal quotient (no two such decimals share a float)
_US_EXACT = 10**15


def us_field(ns: np.ndarray) -> np.ndarray:
    """Integer nanoseconds as microseconds the way ``repr(ns / 1000.0)`` writes them (``1500``
    -> ``1.5``, ``7000000`` -> ``7000.0``, ``1`` -> ``0.001``): for ``0 <= ns < 10**15`` the exact
    decimal quotient with trailing zeros dropped (one kept after the point), computed a column at
    a time; any other value through ``repr`` itself."""
    a = np.asarray(ns, dtype=np.int64)
    n = len(a)
    if n == 0:
        return np.zeros((0, 1), dtype=np.uint8)
    lo, hi = int(a.min()), int(a.max())
    odd = None
    if lo < 0 or hi >= _US_EXACT:
        odd = (a < 0) | (a >= _US_EXACT)
        a = np.where(odd, 0, a)
        lo, hi = int(a.min()), int(a.max())
    if hi < 2**31:
        a = a.astype(np.int32)
    whole = a // 1000
    frac = (a - whole * 1000).astype(np.int32, copy=False)
    d1 = frac // 100
    rest = frac - d1 * 100  # the last two decimals
    d2 = rest // 10
    d3 = rest - d2 * 10
    # decimals needed by the rows: 3 if any has a third, else 2 if any has a second, else 1
    fw = 3 if d3.any() else 2 if d2.any() else 1
    w = _ndigits(hi // 1000)
    m = np.empty((n, w + 1 + fw), dtype=np.uint8)
    _digits(whole, m[:, :w], pad=True, shortest=_ndigits(lo // 1000))
    m[:, w] = ord(".")
    np.add(d1, _ZERO, out=m[:, w + 1], casting="unsafe")
    if fw > 1:  # the second decimal is text when it or the third is not 0
        np.copyto(m[:, w + 2], (d2 + _ZERO) * (rest > 0), casting="unsafe")
    if fw > 2:
        np.copyto(m[:, w + 3], (d3 + _ZERO) * (d3 > 0), casting="unsafe")
    if odd is not None:
        rows = np.flatnonzero(odd)
        text = _bytes_matrix(np.array([repr(v / 1000.0) for v in np.asarray(ns, dtype=np.int64)[rows].tolist()], dtype="S"))
        if text.shape[1] > m.shape[1]:
            m = np.hstack([m, np.zeros((n, text.shape[1] - m.shape[1]), dtype=np.uint8)])
        m[rows] = 0
        m[rows, : text.shape[1]] = text
    return m


def flag_field(flags: np.ndarray, bit: int) -> np.ndarray:
    """``1`` where ``bit`` is set in ``flags``, else ``0``."""
    out = np.empty((len(flags), 1), dtype=np.uint8)
    np.not_equal(np.bitwise_and(flags, bit), 0, out=out[:, 0], casting="unsafe")
    out += _ZERO
    return out


def _bytes_matrix(text: np.ndarray) -> np.ndarray:
    """An ``S``-dtype array (NUL-padded) as its ``(rows, itemsize)`` byte matrix."""
    if text.dtype.itemsize == 0:  # every string empty
        text = text.astype("S1")
    text = np.ascontiguousarray(text)
    return text.view(np.uint8).reshape(len(text), text.dtype.itemsize)


def name_field(names: Sequence[str], index: np.ndarray) -> np.ndarray:
    """``names[i]`` (UTF-8) for every index ``i`` in the column."""
    table = _bytes_matrix(np.array([n.encode("utf-8") for n in names] or [b""], dtype="S"))
    return np.take(table, np.asarray(index, dtype=np.intp), axis=0, mode="clip")


def float_field(values: np.ndarray) -> np.ndarray:
    """Floats as Python's ``repr(float)`` writes them; NaN becomes an empty field.

    The digits come from ``repr`` itself (numpy's float printing differs from it in places), one
    bulk ``map`` over the column joined into one string, cut into the matrix by the lengths."""
    a = np.asarray(values, dtype=np.float64)
    n = len(a)
    if n == 0:
        return np.zeros((0, 1), dtype=np.uint8)
    texts = list(map(repr, a.tolist()))
    lengths = np.fromiter(map(len, texts), dtype=np.intp, count=n)
    flat = np.frombuffer("".join(texts).encode("ascii"), dtype=np.uint8)
    w = int(lengths.max())
    m = np.zeros((n, w), dtype=np.uint8)
    # right-aligned: every value ends at the last column
    keep = np.arange(w) >= (w - lengths)[:, None]
    m[keep] = flat
    m[np.isnan(a)] = 0
    return m


def _strip_zeros(matrix: np.ndarray) -> bytes | np.ndarray:
    """The bytes of a C-contiguous ``uint8`` matrix without its zero bytes (the matrix itself,
    flattened, when it has none)."""
    flat = matrix.reshape(-1)
    zeros = flat.size - int(np.count_nonzero(flat))
    if zeros == 0:
        return flat
    if zeros < _SPARSE * flat.size:
        return flat.tobytes().replace(b"\0", b"")
    return flat[flat != 0].tobytes()


def _assemble(parts: Sequence[Part], out: np.ndarray | None) -> bytes | np.ndarray:
    """``records`` into ``out`` (a flat ``uint8`` array large enough, or ``None``: a new one)."""
    n = next(len(p) for p in parts if isinstance(p, np.ndarray))
    if n == 0:
        return b""
    widths = [len(p) if isinstance(p, bytes) else p.shape[1] for p in parts]
    total = sum(widths)
    rows = np.empty((n, total), dtype=np.uint8) if out is None else out[: n * total].reshape(n, total)
    template = np.zeros(total, dtype=np.uint8)
    a = 0
    for p, w in zip(parts, widths):
        if isinstance(p, bytes):
            template[a : a + w] = np.frombuffer(p, dtype=np.uint8)
        a += w
    rows[:] = template
    a = 0
    for p, w in zip(parts, widths):
        if not isinstance(p, bytes) and w:
            # copied as one w-byte item per row (a uint8 slab is copied byte by byte)
            src = np.ascontiguousarray(p).view(f"V{w}")[:, 0]
            rows[:, a : a + w].view(f"V{w}")[:, 0] = src
        a += w
    return _strip_zeros(rows)


def records(parts: Sequence[Part]) -> bytes | np.ndarray:
    """The bytes of every row: the parts of a row side by side (constants as given, fields
    without their zero bytes), row after row (a ``uint8`` array or ``bytes``: both are buffers
    that ``file.write`` and ``bytes.join`` take). At least one part must be a field."""
    return _assemble(parts, None)


_scratch = threading.local()


def write_records(f: BinaryIO, parts: Sequence[Part]) -> None:
    """Write ``records(parts)`` to the binary file ``f``, laid out in a buffer kept for the next
    call (in the same thread): the pages of a chunk's matrix are touched once per writer."""
    n = next(len(p) for p in parts if isinstance(p, np.ndarray))
    size = n * sum(len(p) if isinstance(p, bytes) else p.shape[1] for p in parts)
    buf = getattr(_scratch, "buf", None)
    if buf is None or buf.size < size:
        buf = _scratch.buf = np.empty(size, dtype=np.uint8)
    f.write(_assemble(parts, buf))


def csv_rows(fields: Sequence[np.ndarray]) -> bytes:
    """The bytes of complete CSV rows (each ending in a newline) from equal-length fields."""
    if not fields or not len(fields[0]):
        return b""
    parts: list[Part] = []
    for col in fields:
        parts += [col, b","]
    parts[-1] = b"\n"
    return bytes(records(parts))
