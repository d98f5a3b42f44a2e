"""Text tables for the writers, with no Python work per row: the compiled row encoder
(``_records.c``, one pass over the rows in C) when it is built, else the numpy encoder described
here, which writes the same bytes (the tests compare the two).

A *field* is a ``(rows, width)`` ``uint8`` matrix of ASCII/UTF-8 bytes (a ``Field`` writes
itself into one) in which a zero byte is no byte: the padding of values narrower than the column (the text written never contains a NUL
character). ``records`` lays fields and constant texts side by side and drops every zero byte,
giving the bytes of all rows in one piece; ``csv_rows`` does so with commas and newlines.

Values come out exactly as the per-value functions write them: ``units.format_ns``
(``ns_field``), ``str(int)`` (``int_field``), ``repr(ns / 1000.0)`` (``us_field``: the trace's
microseconds), ``repr(float)`` (``float_field``), a table of names (``name_field``).

How, in a few numpy calls per column: decimal digits four at a time, each group's text looked
up in a table of the 10,000 groups (beside it the same texts without their leading zeros, for a
group with nothing left of it), two groups stored as one 8-byte item; a ``Field`` knows its width
before it is written, so it writes straight into its columns of the row matrix (the constants
are broadcast into theirs), every byte written once; the padding dropped by ``bytes.replace``
when it is sparse (its cost grows with the number of zero bytes) or by a boolean mask when it is
dense (its cost grows with the bytes).
"""

from __future__ import annotations

import functools
import threading
from collections.abc import Iterator, Sequence
from typing import BinaryIO

import numpy as np

from ..units import format_ns

try:  # the compiled row encoder (``_records.c``); without it, the numpy encoder below
    from . import _records as _compiled
except ImportError:  # pragma: no cover - a build without a C compiler
    _compiled = None

__all__ = [
    "CHUNK_ROWS",
    "COMPILED",
    "Field",
    "Names",
    "chunks",
    "compiled_records",
    "csv_rows",
    "flag_field",
    "float_field",
    "int_field",
    "name_field",
    "ns_field",
    "numpy_records",
    "records",
    "slices",
    "us_field",
]

#: whether the writers encode rows with the compiled encoder (else with numpy; the same bytes)
COMPILED = _compiled is not None

_NS_PER_S = 1_000_000_000
_INT64_MIN = -(2**63)
_ZERO = ord("0")
#: below this share of zero bytes ``bytes.replace`` removes them faster than a boolean mask
_SPARSE = 1 / 24


def chunks(columns: dict[str, np.ndarray], names: tuple[str, ...], size: int = 65536) -> Iterator[tuple[list[int], ...]]:
    """The named columns as Python lists, ``size`` rows at a time (bounded memory)."""
    n = len(columns[names[0]])
    for a in range(0, n, size):
        yield tuple(columns[c][a : a + size].tolist() for c in names)


#: rows formatted at a time by the writers (bounded memory: a chunk's temporaries, 64 kB a
#: column, are reused by the allocator from chunk to chunk instead of mapped afresh, and its row
#: matrix, under 1 MB, stays in cache while its fields are written into it)
CHUNK_ROWS = 8192


def slices(n: int, size: int | None = None) -> Iterator[slice]:
    """Row slices of at most ``size`` (``CHUNK_ROWS``) rows covering ``range(n)``."""
    size = size or CHUNK_ROWS
    for a in range(0, n, size):
        yield slice(a, min(a + size, n))


def _ndigits(v: int) -> int:
    """Decimal digits of the non-negative ``v`` (1 for 0)."""
    return len(str(v))


def _text_table(texts: Sequence[bytes], width: int) -> np.ndarray:
    """The texts right-aligned in ``width`` bytes (NUL-padded on the left), as a read-only
    ``(len(texts), width)`` ``uint8`` matrix."""
    t = np.zeros((len(texts), width), dtype=np.uint8)
    for i, x in enumerate(texts):
        if x:
            t[i, width - len(x) :] = np.frombuffer(x, dtype=np.uint8)
    t.flags.writeable = False
    return t


def _u32(table: np.ndarray) -> np.ndarray:
    """A ``(rows, 4)`` byte table as one ``uint32`` per row (read-only)."""
    v = np.ascontiguousarray(table).view(np.uint32)[:, 0]
    v.flags.writeable = False
    return v


_G = 4  # decimal digits looked up at a time
_GV = 10**_G
#: the four-digit groups 0000..9999 (index ``g``), then the same right-aligned without their
#: leading zeros (index ``g + 10**4``): a group with no digits left of it. In ``_LOW`` (the
#: units group) 0 is written ``0``; in ``_HIGH`` (a group above it) a 0 with nothing left of it
#: is no text at all.
_FULL = _text_table([f"{v:04d}".encode() for v in range(_GV)], _G)
_LOW = _u32(np.vstack([_FULL, _text_table([str(v).encode() for v in range(_GV)], _G)]))
_HIGH = _u32(np.vstack([_FULL, _text_table([str(v).encode() if v else b"" for v in range(_GV)], _G)]))
#: ``.d`` for a first decimal d (two bytes)
_POINT_DIGIT = _text_table([b"." + str(d).encode() for d in range(10)], 2).view("V2")[:, 0]
#: ``s.d`` for 0 <= s < 1000 and a first decimal d (index 10 s + d): the seconds without their
#: leading zeros, right-aligned in 8 bytes (one ``uint64`` each)
_HEAD = _text_table([f"{v // 10}.{v % 10}".encode() for v in range(10**4)], 8).view(np.uint64)[:, 0]
#: three decimals of microseconds, as repr writes them: ``.d`` then the second and third digit
#: only up to the last one that is not 0 (index: the three decimals as a number)
_US_DECIMALS = _u32(
    np.vstack([np.frombuffer(b"." + f"{v:03d}".rstrip("0").ljust(1, "0").encode().ljust(3, b"\0"), dtype=np.uint8) for v in range(1000)])
)


#: the decimals repr needs for three decimals of microseconds (index: the three as a number)
_US_NEED = np.array([len(f"{v:03d}".rstrip("0")) or 1 for v in range(1000)], dtype=np.uint8)
_US_NEED.flags.writeable = False


def _store(out: np.ndarray, words: np.ndarray, first: bool = False) -> None:
    """Write the last (``first``: the first) ``out.shape[1]`` bytes of each ``uint32`` of
    ``words`` into the rows of ``out`` (at most 4 bytes each, contiguous), one item per row."""
    w = out.shape[1]
    if w == 4:
        out.view(np.uint32)[:, 0] = words
    elif w:
        b = words.view(np.uint8).reshape(len(words), 4)
        src = b[:, :w] if first else b[:, 4 - w :]
        out.view(f"V{w}")[:, 0] = src.view(f"V{w}")[:, 0]


def _digits(x: np.ndarray, out: np.ndarray, pad: bool = True, shortest: int | None = None) -> None:
    """Write the decimal digits of the non-negative integers ``x`` right-aligned into the
    ``(rows, width)`` ``out`` (``width`` at least the digits of ``x.max()``; each row's bytes
    contiguous). With ``pad`` the leading zeros are padding (0 stays ``0``), else they are
    written; ``shortest`` (the digits of ``x.min()``, computed when not given) limits the
    columns where padding can occur.

    Four digits at a time, from the right: the group's text looked up in a table (``_LOW``,
    ``_HIGH``), its padded form where nothing is left of it; two groups stored as one 8-byte
    item."""
    n, width = out.shape
    if n == 0 or width == 0:
        return
    if pad:
        if shortest is None:
            shortest = _ndigits(int(x.min()))
        pad_cols = width - shortest  # columns [0, pad_cols) may be padding
    else:
        pad_cols = 0
    y = np.asarray(x, dtype=np.int64)
    col, low = width, True
    pending: np.ndarray | None = None  # the words of the group right of the current one
    while col > 0:
        take = min(_G, col)
        if col > take:
            q = y // _GV
            g = y - q * _GV
        else:
            q, g = None, y
        table = _LOW if low else _HIGH
        if col - take < pad_cols:  # may be padding where nothing is left of the group
            g = g + _GV if q is None else g + (q == 0) * _GV
        words = np.take(table, g)
        if take == _G and pending is not None:  # this group and the one to its right: 8 bytes
            both = np.left_shift(pending.astype(np.uint64), 32)
            both |= words
            out[:, col - _G : col + _G].view(np.uint64)[:, 0] = both
            pending = None
        elif take == _G and col > _G:
            pending = words
        else:
            if pending is not None:
                _store(out[:, col : col + _G], pending)
                pending = None
            _store(out[:, col - take : col], words)
        y = q
        col -= take
        low = False


class Field:
    """A field of ``len(field)`` rows and ``width`` bytes, written on demand into the columns of a
    row matrix (``fill``) or into a matrix of its own (``array``); a zero byte is no byte. Its
    ``spec`` is the same field as the compiled encoder takes it; its layout in the matrix
    (``width``) is worked out only when the numpy encoder asks for it."""

    def __len__(self) -> int:
        raise NotImplementedError

    @functools.cached_property
    def width(self) -> int:
        """The bytes of the field's widest value (its columns in the row matrix)."""
        return self._lay_out()

    def _lay_out(self) -> int:
        """Work out the numpy layout; the width."""
        raise NotImplementedError

    def spec(self) -> tuple:
        """The field as a part of ``_records.encode``: ``(kind, column, ...)``."""
        raise NotImplementedError

    def fill(self, out: np.ndarray) -> None:
        """Write every byte of the field into ``out`` (``(rows, width)`` ``uint8``; each row's
        bytes contiguous)."""
        raise NotImplementedError

    def array(self) -> np.ndarray:
        """The field as a ``(rows, width)`` ``uint8`` matrix."""
        m = np.empty((len(self), self.width), dtype=np.uint8)
        self.fill(m)
        return m


Part = bytes | np.ndarray | Field
"""A piece of every row: constant text, or a field (a ``Field``, or a ``(rows, width)``
``uint8`` matrix; 0 = no byte)."""


class _Number(Field):
    """Integers in decimal, or integer nanoseconds as seconds with nine decimals."""

    def __init__(self, a: np.ndarray, empty: np.ndarray | None, fraction: bool):
        self.a = np.ascontiguousarray(a, dtype=np.int64)
        self.n = len(self.a)
        self.fraction = fraction
        self.given_empty = empty

    def spec(self) -> tuple:
        e = self.given_empty
        return (2 if self.fraction else 1, self.a, None if e is None else np.ascontiguousarray(e, dtype=bool).view(np.uint8))

    def _lay_out(self) -> int:
        a, n, empty, fraction = self.a, self.n, self.given_empty, self.fraction
        self.empty = None
        if n == 0:
            return 1
        if empty is not None:
            empty = np.asarray(empty, dtype=bool)
            if empty.any():
                a = np.where(empty, 0, a)  # their text is dropped; keep them from widening the column
                self.empty = empty
        lo, hi = int(a.min()), int(a.max())
        self.extreme = None
        if lo == _INT64_MIN:  # its magnitude is no int64: its rows are written apart, at full width
            self.extreme = np.flatnonzero(a == _INT64_MIN)
            a = np.where(a == _INT64_MIN, -1, a)
        self.signed = lo < 0
        top = max(hi, -lo)
        bottom = 0 if self.signed else lo  # the smallest magnitude, as far as padding goes
        unit = _NS_PER_S if fraction else 1
        self.w, self.shortest = _ndigits(top // unit), _ndigits(bottom // unit)
        self.laid = a  # the values laid out (``a``, the column given, is the compiled encoder's)
        return int(self.signed) + self.w + (10 if fraction else 0)

    def __len__(self) -> int:
        return self.n

    def fill(self, out: np.ndarray) -> None:
        if self.n == 0 or not self.width:
            return
        a, w = self.laid, self.w
        sign = int(self.signed)
        if self.signed:
            np.multiply(a < 0, ord("-"), out=out[:, 0], casting="unsafe")
            mag = np.abs(a)
        else:
            mag = a
        if self.fraction:
            whole = mag // _NS_PER_S
            frac = mag - whole * _NS_PER_S
            d = frac // 10**8
            if w <= 3:  # the whole seconds, the point and the first decimal: one lookup
                head = np.take(_HEAD, whole * 10 + d).view(np.uint8).reshape(len(a), 8)[:, 8 - (w + 2) :]
                out[:, sign : sign + w + 2].view(f"V{w + 2}")[:, 0] = head.view(f"V{w + 2}")[:, 0]
            else:
                _digits(whole, out[:, sign : sign + w], pad=True, shortest=self.shortest)
                out[:, sign + w : sign + w + 2].view("V2")[:, 0] = np.take(_POINT_DIGIT, d)
            _digits(frac - d * 10**8, out[:, sign + w + 2 :], pad=False)
        else:
            _digits(mag, out[:, sign : sign + w], pad=True, shortest=self.shortest)
        if self.extreme is not None:
            text = (format_ns(_INT64_MIN) if self.fraction else str(_INT64_MIN)).encode("ascii")
            out[self.extreme] = np.frombuffer(text, dtype=np.uint8)
        if self.empty is not None:
            out[self.empty] = 0


def ns_field(ns: np.ndarray, empty: np.ndarray | None = None) -> Field:
    """Integer nanoseconds as exact decimal seconds, as ``units.format_ns`` writes one value
    (``1500`` -> ``0.000001500``, ``-1500`` -> ``-0.000001500``); rows where ``empty`` is true
    become empty fields."""
    return _Number(ns, empty, fraction=True)


def int_field(values: np.ndarray, empty: np.ndarray | None = None) -> Field:
    """Integers in decimal, as ``str(int)``; rows where ``empty`` is true become empty fields."""
    return _Number(values, empty, fraction=False)


#: below this many nanoseconds ``ns / 1000.0`` has at most 15 significant digits, so its
#: ``repr`` is the exact decimal quotient (no two such decimals share a float)
_US_EXACT = 10**15


class _Micros(Field):
    """Integer nanoseconds as ``repr(ns / 1000.0)`` writes microseconds."""

    def __init__(self, ns: np.ndarray):
        self.ns = np.ascontiguousarray(ns, dtype=np.int64)
        self.n = len(self.ns)

    def spec(self) -> tuple:
        return (3, self.ns)

    def _lay_out(self) -> int:
        a, n = self.ns, self.n
        self.odd: np.ndarray | None = None
        if n == 0:
            return 1
        lo, hi = int(a.min()), int(a.max())
        if lo < 0 or hi >= _US_EXACT:
            odd = (a < 0) | (a >= _US_EXACT)
            self.odd = np.flatnonzero(odd)
            a = np.where(odd, 0, a)
            lo, hi = int(a.min()), int(a.max())
        self.whole = whole = a // 1000
        self.frac = frac = a - whole * 1000
        # decimals needed by the rows: 3 if any has a third, else 2 if any has a second, else 1
        self.fw = int(np.take(_US_NEED, frac).max())
        self.w, self.shortest = _ndigits(hi // 1000), _ndigits(lo // 1000)
        width = self.w + 1 + self.fw
        if self.odd is not None:
            self.texts = _bytes_matrix(np.array([repr(v / 1000.0) for v in self.ns[self.odd].tolist()], dtype="S"))
            width = max(width, self.texts.shape[1])
        return width

    def __len__(self) -> int:
        return self.n

    def fill(self, out: np.ndarray) -> None:
        if self.n == 0 or not self.width:
            return
        w, fw = self.w, self.fw
        _digits(self.whole, out[:, :w], pad=True, shortest=self.shortest)
        _store(out[:, w : w + 1 + fw], np.take(_US_DECIMALS, self.frac), first=True)
        if w + 1 + fw < self.width:
            out[:, w + 1 + fw :] = 0
        if self.odd is not None:
            rows = self.odd
            out[rows] = 0
            out[rows, : self.texts.shape[1]] = self.texts


def us_field(ns: np.ndarray) -> Field:
    """Integer nanoseconds as microseconds the way ``repr(ns / 1000.0)`` writes them (``1500``
    -> ``1.5``, ``7000000`` -> ``7000.0``, ``1`` -> ``0.001``): for ``0 <= ns < 10**15`` the exact
    decimal quotient with trailing zeros dropped (one kept after the point), computed a column at
    a time; any other value through ``repr`` itself."""
    return _Micros(ns)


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


class Names:
    """A table of names (UTF-8) for ``name_field``, encoded once however many chunks of rows
    it serves (a writer of 20,000 tasks' rows builds it once, not once a chunk)."""

    def __init__(self, names: Sequence[str]):
        self.texts = tuple(n.encode("utf-8") for n in names) or (b"",)
        if b"\0" in b"".join(self.texts):  # a zero byte is padding to the numpy encoder
            raise ValueError("a name to write holds a NUL character")

    @functools.cached_property
    def table(self) -> np.ndarray:
        """The names as one fixed-width item each, NUL-padded (the numpy encoder's layout)."""
        m = _bytes_matrix(np.array(self.texts, dtype="S"))
        return m.view(f"V{m.shape[1]}")[:, 0]


class _Names(Field):
    """``names[i]`` (UTF-8) for every index ``i`` in the column."""

    def __init__(self, names: Names, index: np.ndarray):
        self.names = names
        self.index = np.ascontiguousarray(index, dtype=np.intp)

    def spec(self) -> tuple:
        return (5, self.index, self.names.texts)

    def _lay_out(self) -> int:
        return self.names.table.dtype.itemsize

    def __len__(self) -> int:
        return len(self.index)

    def fill(self, out: np.ndarray) -> None:
        w = self.width
        out.view(f"V{w}")[:, 0] = np.take(self.names.table, self.index, mode="clip")


def name_field(names: Sequence[str] | Names, index: np.ndarray) -> Field:
    """``names[i]`` (UTF-8) for every index ``i`` in the column (``names``: a ``Names`` table
    when the same names serve several chunks)."""
    return _Names(names if isinstance(names, Names) else Names(names), index)


class _Floats(Field):
    """Floats as ``repr(float)`` writes them; NaN: no text."""

    def __init__(self, values: np.ndarray):
        self.a = np.ascontiguousarray(values, dtype=np.float64)

    def __len__(self) -> int:
        return len(self.a)

    def spec(self) -> tuple:
        return (4, self.a)

    def _lay_out(self) -> int:
        # the digits come from ``repr`` itself (numpy's float printing differs from it in
        # places), one bulk ``map`` over the column joined into one string, cut into the matrix
        # by the lengths, right-aligned: every value ends at the last column
        a, n = self.a, len(self.a)
        if n == 0:
            self.m = np.zeros((0, 1), dtype=np.uint8)
            return 1
        texts = list(map(repr, a.tolist()))
        lengths = np.fromiter(map(len, texts), dtype=np.intp, count=n)
        flat = np.frombuffer("".join(texts).encode("ascii"), dtype=np.uint8)
        w = int(lengths.max())
        self.m = m = np.zeros((n, w), dtype=np.uint8)
        m[np.arange(w) >= (w - lengths)[:, None]] = flat
        m[np.isnan(a)] = 0
        return w

    def fill(self, out: np.ndarray) -> None:
        if len(self.a) and self.width:
            out.view(f"V{self.width}")[:, 0] = self.m.view(f"V{self.width}")[:, 0]


def float_field(values: np.ndarray) -> Field:
    """Floats as Python's ``repr(float)`` writes them; NaN becomes an empty field."""
    return _Floats(values)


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


def _width(p: Part) -> int:
    return len(p) if isinstance(p, bytes) else p.width if isinstance(p, Field) else p.shape[1]


def _assemble(parts: Sequence[Part], out: np.ndarray | None) -> bytes | np.ndarray:
    """``records`` into ``out`` (a flat ``uint8`` array large enough, or ``None``: a new one).
    Every byte of the row matrix is written once by its part: a constant is broadcast into its
    columns, a ``Field`` fills its own, a matrix is copied as one w-byte item per row."""
    n = next(len(p) for p in parts if not isinstance(p, bytes))
    if n == 0:
        return b""
    widths = [_width(p) for p in parts]
    total = sum(widths)
    rows = np.empty((n, total), dtype=np.uint8) if out is None else out[: n * total].reshape(n, total)
    a = 0
    for p, w in zip(parts, widths):
        if w == 0:
            continue
        dst = rows[:, a : a + w]
        if isinstance(p, bytes):
            dst.view(f"V{w}")[:, 0] = np.frombuffer(p, dtype=f"V{w}")[0]
        elif isinstance(p, Field):
            p.fill(dst)
        else:  # a uint8 slab would be copied byte by byte
            dst.view(f"V{w}")[:, 0] = np.ascontiguousarray(p).view(f"V{w}")[:, 0]
        a += w
    return _strip_zeros(rows)


def _spec(p: Part) -> tuple:
    if isinstance(p, bytes):
        return (0, p)
    if isinstance(p, Field):
        return p.spec()
    return (6, np.ascontiguousarray(p, dtype=np.uint8))


_scratch = threading.local()


def _buffer(size: int) -> np.ndarray:
    """A byte buffer of at least ``size`` bytes, kept for the next call in the same thread (the
    pages of a chunk's bytes are touched once per writer, not mapped afresh)."""
    buf = getattr(_scratch, "buf", None)
    if buf is None or buf.size < size:
        buf = _scratch.buf = np.empty(size, dtype=np.uint8)
    return buf


def compiled_records(parts: Sequence[Part]) -> memoryview:
    """``records`` by the compiled encoder: a view of a per-thread buffer, valid until the next
    call in the thread (``ImportError`` when it is not built)."""
    if _compiled is None:
        raise ImportError("simparc.output._records is not built (no C compiler at install): the numpy encoder is used")
    n = next(len(p) for p in parts if not isinstance(p, bytes))
    specs = [_spec(p) for p in parts]
    buf = _buffer(0)
    k = _compiled.encode(buf, n, specs)
    if k < 0:
        buf = _buffer(-k)
        k = _compiled.encode(buf, n, specs)
    return memoryview(buf)[:k]


def numpy_records(parts: Sequence[Part]) -> bytes | np.ndarray:
    """``records`` by the numpy encoder (a column at a time)."""
    return _assemble(parts, None)


def records(parts: Sequence[Part]) -> bytes:
    """The bytes of every row: the parts of a row side by side (constants as given, fields
    without their zero bytes), row after row. At least one part must be a field."""
    return bytes(compiled_records(parts)) if _compiled is not None else bytes(numpy_records(parts))


def write_records(f: BinaryIO, parts: Sequence[Part]) -> None:
    """Write ``records(parts)`` to the binary file ``f``, laid out in a buffer kept for the next
    call (in the same thread)."""
    if _compiled is not None:
        f.write(compiled_records(parts))
        return
    n = next(len(p) for p in parts if not isinstance(p, bytes))
    f.write(_assemble(parts, _buffer(n * sum(map(_width, parts)))))


def csv_rows(fields: Sequence[np.ndarray | Field]) -> bytes:
    """The bytes of complete CSV rows (each ending in a newline) from equal-length fields."""
    if not fields or not len(fields[0]):
        return b""
    parts: list[Part] = []
    for col in fields:
        parts += [col, b","]
    parts[-1] = b"\n"
    return records(parts)
