/* The writers' row encoder, compiled: the bytes of every row of a table, each row the parts
 * side by side, written in one pass over the rows. It writes exactly what the column-wise numpy
 * encoder of ``simparc.output.columns`` writes (the tests compare the two), which stays the
 * reference and the fallback when this module is not built.
 *
 * A part is a tuple:
 *   (0, bytes)                      constant text
 *   (1, int64[n], empty | None)     str(int); rows where ``empty`` (uint8[n]) is non-zero: no text
 *   (2, int64[n], empty | None)     exact decimal seconds of integer nanoseconds (units.format_ns)
 *   (3, int64[n])                   repr(ns / 1000.0): microseconds as the Chrome trace has them
 *   (4, float64[n])                 repr(float); NaN: no text
 *   (5, intp[n], tuple of bytes)    names[i], the index clipped into the table (numpy's take)
 *   (6, uint8[n, w])                a row matrix: each row's bytes without its zero bytes
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <stdint.h>
#include <string.h>

enum { K_CONST, K_INT, K_NS, K_US, K_FLOAT, K_NAMES, K_MATRIX };

#define NS_PER_S 1000000000ULL
#define US_EXACT 1000000000000000LL /* below it, repr(ns / 1000.0) is the exact decimal quotient */
#define NUMBER_BOUND 32             /* bytes of the longest number any kind writes */
#define SHORT 32                    /* texts up to this long are copied as one fixed-size block */

typedef struct {
    int kind;
    Py_buffer data;  /* the column (kind 0: the constant) */
    Py_buffer empty; /* kinds 1 and 2: the empty mask, when given */
    int has_data, has_empty;
    Py_ssize_t width;       /* kind 6: the matrix's row width */
    Py_ssize_t n_names;     /* kind 5 */
    const char **names;     /* kind 5: the texts (of ``names_ref``'s items) */
    PyObject *names_ref;    /* kind 5: the tuple of names, held while the part is in use */
    Py_ssize_t *name_len;   /* kind 5 */
    Py_ssize_t bound;       /* the most bytes a row of this part takes */
    char text[SHORT];       /* kind 0: a short constant, padded */
    char suffix[SHORT];     /* a short constant that follows the field, merged into it */
    Py_ssize_t suffix_len;
    char *table;            /* kind 5: the names padded to SHORT bytes each, when all are short */
    int merged;             /* a constant written as the suffix of the part before it */
} Part;

static const char DIGIT_PAIRS[201] =
    "00010203040506070809101112131415161718192021222324252627282930313233343536373839"
    "40414243444546474849505152535455565758596061626364656667686970717273747576777879"
    "8081828384858687888990919293949596979899";

static inline int n_digits(uint64_t v) {
    int k = 1;
    while (v >= 10000) {
        v /= 10000;
        k += 4;
    }
    return k + (v >= 10) + (v >= 100) + (v >= 1000);
}

/* the decimal digits of v at p (no sign); the bytes written */
static inline Py_ssize_t put_u64(char *p, uint64_t v) {
    int k = n_digits(v);
    char *e = p + k;
    while (v >= 100) {
        unsigned r = (unsigned)(v % 100);
        v /= 100;
        e -= 2;
        memcpy(e, DIGIT_PAIRS + 2 * r, 2);
    }
    if (v >= 10)
        memcpy(e - 2, DIGIT_PAIRS + 2 * v, 2);
    else
        e[-1] = (char)('0' + v);
    return k;
}

static inline uint64_t magnitude(int64_t v) { return v < 0 ? (uint64_t)0 - (uint64_t)v : (uint64_t)v; }

static inline Py_ssize_t put_int(char *p, int64_t v) {
    Py_ssize_t k = 0;
    if (v < 0) p[k++] = '-';
    return k + put_u64(p + k, magnitude(v));
}

/* the nine digits of 0 <= f < 10**9, zero-padded */
static inline void put_nine(char *p, uint32_t f) {
    uint32_t hi = f / 100000000, r = f % 100000000;
    uint32_t a = r / 10000, b = r % 10000;
    p[0] = (char)('0' + hi);
    memcpy(p + 1, DIGIT_PAIRS + 2 * (a / 100), 2);
    memcpy(p + 3, DIGIT_PAIRS + 2 * (a % 100), 2);
    memcpy(p + 5, DIGIT_PAIRS + 2 * (b / 100), 2);
    memcpy(p + 7, DIGIT_PAIRS + 2 * (b % 100), 2);
}

static inline Py_ssize_t put_ns(char *p, int64_t v) {
    Py_ssize_t k = 0;
    if (v < 0) p[k++] = '-';
    uint64_t m = magnitude(v);
    k += put_u64(p + k, m / NS_PER_S);
    p[k++] = '.';
    put_nine(p + k, (uint32_t)(m % NS_PER_S));
    return k + 9;
}

/* repr(x) by Python itself; -1 when it fails (an exception set) */
static Py_ssize_t put_repr_python(char *p, double x) {
    char *s = PyOS_double_to_string(x, 'r', 0, Py_DTSF_ADD_DOT_0, NULL);
    if (s == NULL) return -1;
    size_t k = strlen(s);
    if (k > NUMBER_BOUND) k = NUMBER_BOUND; /* a double's repr is at most 24 bytes */
    memcpy(p, s, k);
    PyMem_Free(s);
    return (Py_ssize_t)k;
}

/* Python's repr of a float is the shortest decimal that reads back as the same double, the
 * nearest to it among the shortest, laid out positionally for decimal exponents -4..15 and in
 * exponent form otherwise. ``shortest`` finds those digits exactly in 128-bit integers for the
 * normal doubles in 1e-15 <= |x| < 1e37, where the numbers involved fit: the 15-digit rounding
 * of x if it reads back (any shorter decimal that does is it without its trailing zeros:
 * distinct decimals of up to 15 digits are distinct doubles), else the 16-digit one (when it
 * does not read back, no other 16-digit decimal does: it is the nearest, and the interval that
 * reads back is symmetric), else the 17-digit one (which always does). A power of two, whose
 * interval is not symmetric, is taken only when a rounding is x exactly (1.0, 0.5, 1024.0). Any
 * other double, and a rounding that falls exactly half way, is left to Python's own repr. */
typedef unsigned __int128 u128;

static const uint64_t POW10[20] = {
    1ULL, 10ULL, 100ULL, 1000ULL, 10000ULL, 100000ULL, 1000000ULL, 10000000ULL, 100000000ULL, 1000000000ULL,
    10000000000ULL, 100000000000ULL, 1000000000000ULL, 10000000000000ULL, 100000000000000ULL, 1000000000000000ULL,
    10000000000000000ULL, 100000000000000000ULL, 1000000000000000000ULL, 10000000000000000000ULL,
};

static const uint64_t POW5[28] = {
    1ULL, 5ULL, 25ULL, 125ULL,
    625ULL, 3125ULL, 15625ULL, 78125ULL,
    390625ULL, 1953125ULL, 9765625ULL, 48828125ULL,
    244140625ULL, 1220703125ULL, 6103515625ULL, 30517578125ULL,
    152587890625ULL, 762939453125ULL, 3814697265625ULL, 19073486328125ULL,
    95367431640625ULL, 476837158203125ULL, 2384185791015625ULL, 11920928955078125ULL,
    59604644775390625ULL, 298023223876953125ULL, 1490116119384765625ULL, 7450580596923828125ULL,
};

static inline u128 pow5(int k) { return k < 28 ? (u128)POW5[k] : (u128)POW5[27] * POW5[k - 27]; }

static inline int trailing_zeros(u128 v) {
    uint64_t lo = (uint64_t)v;
    return lo ? __builtin_ctzll(lo) : 64 + __builtin_ctzll((uint64_t)(v >> 64));
}

/* the shortest digits of x > 0 (into ``digits``, no trailing zeros) and the decimal exponent
 * of the first; their count, or 0 when it is left to Python */
static int shortest(double x, char *digits, int *exponent) {
    uint64_t bits;
    memcpy(&bits, &x, 8);
    uint64_t frac = bits & ((1ULL << 52) - 1);
    int biased = (int)((bits >> 52) & 0x7ff);
    if (biased <= 1 || biased == 0x7ff) return 0; /* subnormal (or next to them), inf, nan */
    int pow2 = frac == 0; /* its lower neighbour is nearer than its upper: only an exact decimal is taken */
    uint64_t m = frac | (1ULL << 52);
    int e = biased - 1075; /* x = m * 2**e */
    if (!(x >= 1e-15 && x < 1e37)) return 0;
    /* the first digit's exponent, from log2(x) ~ (biased - 1023) + frac / 2**52 (within one:
     * corrected below) */
    double l10 = ((double)(biased - 1023) + (double)frac / 4503599627370496.0) * 0.30102999566398120;
    int E = (int)l10;
    if (l10 < (double)E) E--;
    for (int attempt = 0; attempt < 3; attempt++) {
        /* x * 10**s = Xn / Dd with 17 digits before the point; a half ulp * 10**s = Hn / Dd */
        int sc = 16 - E;
        u128 Xn, Dd, Hn;
        if (sc >= 0) {
            if (sc > 31) return 0;
            int g = e + sc; /* x * 10**s = m * 5**s * 2**g */
            u128 f = pow5(sc);
            if (g >= 0) {
                if (g > 60) return 0;
                Xn = ((u128)m * f) << (g + 1);
                Hn = f << g;
                Dd = 2;
            } else {
                if (-g > 120) return 0;
                Xn = ((u128)m * f) << 1;
                Hn = f;
                Dd = (u128)1 << (1 - g);
            }
        } else {
            int t = -sc; /* x / 10**t = m * 2**(e - t) / 5**t */
            if (t > 21) return 0;
            int g = e - t;
            u128 f = pow5(t);
            if (g >= 0) {
                if (g > 70) return 0;
                Xn = (u128)m << (g + 1);
                Hn = (u128)1 << g;
                Dd = f << 1;
            } else {
                Xn = (u128)m << 1;
                Hn = 1;
                if (-g > 50) return 0;
                Dd = f << (1 - g);
            }
        }
        /* Dd = O * 2**a, O odd (1 or 5**t): the quotient by a shift, then a division by O */
        int sh = trailing_zeros(Dd);
        u128 O = Dd >> sh;
        u128 hi = Xn >> sh;
        uint64_t whole = (uint64_t)(O == 1 ? hi : hi / O); /* 17 digits if E is right */
        if (whole >= POW10[17]) {
            E++;
            continue;
        }
        if (whole < POW10[16]) {
            E--;
            continue;
        }
        u128 rest = Xn - (u128)whole * Dd; /* Xn = whole * Dd + rest */
        for (int j = 2; j >= 0; j--) { /* 15, 16, then 17 digits */
            int p = 17 - j;
            uint64_t c = whole / POW10[j];
            u128 T = Dd * POW10[j];
            u128 r = (u128)(whole - c * POW10[j]) * Dd + rest; /* Xn = c * T + r */
            if (2 * r == T) return 0; /* exactly half way: Python decides */
            u128 dist;
            if (2 * r > T) {
                c++;
                dist = T - r;
            } else {
                dist = r;
            }
            if (pow2 && dist) return 0;
            if (dist < Hn || (dist == Hn && (m & 1) == 0)) {
                int exp10 = E;
                if (c == POW10[p]) { /* rounded up to the next power of ten */
                    c = 1;
                    exp10++;
                }
                while (c % 10 == 0) c /= 10;
                int n = (int)put_u64(digits, c);
                *exponent = exp10;
                return n;
            }
        }
        return 0; /* not reached: 17 digits always read back */
    }
    return 0;
}

/* repr(x) as Python writes a float; -1 when it fails (an exception set) */
static Py_ssize_t put_repr(char *p, double x) {
    char d[24];
    if (x == 0) { /* 0.0 or -0.0 */
        uint64_t bits;
        memcpy(&bits, &x, 8);
        if (bits >> 63) {
            memcpy(p, "-0.0", 4);
            return 4;
        }
        memcpy(p, "0.0", 3);
        return 3;
    }
    int E, n = x > 0 ? shortest(x, d, &E) : shortest(-x, d, &E);
    if (n == 0) return put_repr_python(p, x);
    Py_ssize_t k = 0;
    if (x < 0) p[k++] = '-';
    if (E < -4 || E >= 16) { /* d.ddde+XX */
        p[k++] = d[0];
        if (n > 1) {
            p[k++] = '.';
            memcpy(p + k, d + 1, (size_t)(n - 1));
            k += n - 1;
        }
        p[k++] = 'e';
        p[k++] = E < 0 ? '-' : '+';
        int a = E < 0 ? -E : E;
        if (a < 10) p[k++] = '0';
        k += put_u64(p + k, (uint64_t)a);
    } else if (E >= 0) { /* ddd.ddd */
        if (n <= E + 1) {
            memcpy(p + k, d, (size_t)n);
            k += n;
            memset(p + k, '0', (size_t)(E + 1 - n));
            k += E + 1 - n;
            p[k++] = '.';
            p[k++] = '0';
        } else {
            memcpy(p + k, d, (size_t)(E + 1));
            k += E + 1;
            p[k++] = '.';
            memcpy(p + k, d + E + 1, (size_t)(n - E - 1));
            k += n - E - 1;
        }
    } else { /* 0.000ddd */
        p[k++] = '0';
        p[k++] = '.';
        memset(p + k, '0', (size_t)(-E - 1));
        k += -E - 1;
        memcpy(p + k, d, (size_t)n);
        k += n;
    }
    return k;
}

/* repr(v / 1000.0) for 0 <= v < US_EXACT: the exact decimal quotient, trailing zeros dropped */
static inline Py_ssize_t put_us(char *p, int64_t v) {
    Py_ssize_t k = put_u64(p, (uint64_t)v / 1000);
    unsigned f = (unsigned)((uint64_t)v % 1000);
    p[k++] = '.';
    p[k++] = (char)('0' + f / 100);
    if (f % 100) {
        p[k++] = (char)('0' + f / 10 % 10);
        if (f % 10) p[k++] = (char)('0' + f % 10);
    }
    return k;
}

static void release(Part *parts, Py_ssize_t n) {
    for (Py_ssize_t i = 0; i < n; i++) {
        if (parts[i].has_data) PyBuffer_Release(&parts[i].data);
        if (parts[i].has_empty) PyBuffer_Release(&parts[i].empty);
        PyMem_Free(parts[i].names);
        PyMem_Free(parts[i].name_len);
        PyMem_Free(parts[i].table);
        Py_XDECREF(parts[i].names_ref);
    }
    PyMem_Free(parts);
}

static int column(PyObject *obj, Py_buffer *view, Py_ssize_t itemsize, Py_ssize_t rows, const char *what) {
    if (PyObject_GetBuffer(obj, view, PyBUF_C_CONTIGUOUS) < 0) return -1;
    if (view->itemsize != itemsize || rows > PY_SSIZE_T_MAX / itemsize || view->len != rows * itemsize) {
        PyBuffer_Release(view);
        PyErr_Format(PyExc_ValueError, "%s: a contiguous column of %zd items of %zd bytes expected (every part has the same rows)", what,
                     rows, itemsize);
        return -1;
    }
    return 0;
}

/* the parts of ``seq`` for ``rows`` rows, or NULL (an exception set) */
static Part *parse(PyObject *seq, Py_ssize_t rows, Py_ssize_t *count) {
    PyObject *fast = PySequence_Fast(seq, "parts must be a sequence");
    if (fast == NULL) return NULL;
    Py_ssize_t n = PySequence_Fast_GET_SIZE(fast);
    Part *parts = PyMem_Calloc((size_t)(n ? n : 1), sizeof(Part));
    if (parts == NULL) {
        Py_DECREF(fast);
        PyErr_NoMemory();
        return NULL;
    }
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject *t = PySequence_Fast_GET_ITEM(fast, i);
        Part *q = &parts[i];
        if (!PyTuple_Check(t) || PyTuple_GET_SIZE(t) < 2) {
            PyErr_SetString(PyExc_TypeError, "a part is a (kind, data, ...) tuple");
            goto fail;
        }
        long kind = PyLong_AsLong(PyTuple_GET_ITEM(t, 0));
        if (kind == -1 && PyErr_Occurred()) goto fail;
        q->kind = (int)kind;
        PyObject *data = PyTuple_GET_ITEM(t, 1);
        PyObject *extra = PyTuple_GET_SIZE(t) > 2 ? PyTuple_GET_ITEM(t, 2) : Py_None;
        switch (kind) {
        case K_CONST:
            if (PyObject_GetBuffer(data, &q->data, PyBUF_SIMPLE) < 0) goto fail;
            q->has_data = 1;
            q->bound = q->data.len;
            if (q->data.len <= SHORT) memcpy(q->text, q->data.buf, (size_t)q->data.len);
            /* a short constant after a field rides with it: one part less per row */
            if (i > 0 && q->data.len <= SHORT && parts[i - 1].kind != K_CONST && !parts[i - 1].suffix_len) {
                memcpy(parts[i - 1].suffix, q->data.buf, (size_t)q->data.len);
                parts[i - 1].suffix_len = q->data.len;
                parts[i - 1].bound += q->data.len;
                q->merged = 1;
                q->bound = 0;
            }
            break;
        case K_INT:
        case K_NS:
            if (column(data, &q->data, 8, rows, "int64") < 0) goto fail;
            q->has_data = 1;
            if (extra != Py_None) {
                if (column(extra, &q->empty, 1, rows, "empty mask") < 0) goto fail;
                q->has_empty = 1;
            }
            q->bound = NUMBER_BOUND;
            break;
        case K_US:
            if (column(data, &q->data, 8, rows, "int64") < 0) goto fail;
            q->has_data = 1;
            q->bound = NUMBER_BOUND;
            break;
        case K_FLOAT:
            if (column(data, &q->data, 8, rows, "float64") < 0) goto fail;
            q->has_data = 1;
            q->bound = NUMBER_BOUND;
            break;
        case K_NAMES: {
            if (column(data, &q->data, (Py_ssize_t)sizeof(Py_ssize_t), rows, "intp") < 0) goto fail;
            q->has_data = 1;
            if (!PyTuple_Check(extra) || PyTuple_GET_SIZE(extra) == 0) {
                PyErr_SetString(PyExc_TypeError, "names: a non-empty tuple of bytes expected");
                goto fail;
            }
            Py_ssize_t m = PyTuple_GET_SIZE(extra);
            Py_INCREF(extra);
            q->names_ref = extra;
            q->n_names = m;
            q->names = PyMem_Calloc((size_t)m, sizeof(char *));
            q->name_len = PyMem_Calloc((size_t)m, sizeof(Py_ssize_t));
            if (q->names == NULL || q->name_len == NULL) {
                PyErr_NoMemory();
                goto fail;
            }
            for (Py_ssize_t k = 0; k < m; k++) {
                PyObject *b = PyTuple_GET_ITEM(extra, k);
                if (!PyBytes_Check(b)) {
                    PyErr_SetString(PyExc_TypeError, "names: a non-empty tuple of bytes expected");
                    goto fail;
                }
                q->names[k] = PyBytes_AS_STRING(b);
                q->name_len[k] = PyBytes_GET_SIZE(b);
                if (q->name_len[k] > q->bound) q->bound = q->name_len[k];
            }
            if (q->bound <= SHORT) {
                q->table = PyMem_Calloc((size_t)m, SHORT);
                if (q->table == NULL) {
                    PyErr_NoMemory();
                    goto fail;
                }
                for (Py_ssize_t k = 0; k < m; k++) memcpy(q->table + k * SHORT, q->names[k], (size_t)q->name_len[k]);
            }
            break;
        }
        case K_MATRIX:
            if (PyObject_GetBuffer(data, &q->data, PyBUF_C_CONTIGUOUS | PyBUF_ND) < 0) goto fail;
            q->has_data = 1;
            if (q->data.ndim != 2 || q->data.itemsize != 1 || q->data.shape[0] != rows) {
                PyErr_SetString(PyExc_ValueError, "matrix: a contiguous (rows, width) uint8 matrix expected (every part has the same rows)");
                goto fail;
            }
            q->width = q->data.shape[1];
            q->bound = q->width;
            break;
        default:
            PyErr_Format(PyExc_ValueError, "unknown part kind %ld", kind);
            goto fail;
        }
    }
    Py_DECREF(fast);
    *count = n;
    return parts;
fail:
    Py_DECREF(fast);
    release(parts, n);
    return NULL;
}

static PyObject *encode(PyObject *Py_UNUSED(self), PyObject *args) {
    Py_buffer out;
    Py_ssize_t rows, count;
    PyObject *seq;
    if (!PyArg_ParseTuple(args, "w*nO", &out, &rows, &seq)) return NULL;
    if (rows < 0) {
        PyBuffer_Release(&out);
        PyErr_SetString(PyExc_ValueError, "rows must not be negative");
        return NULL;
    }
    Part *parts = parse(seq, rows, &count);
    if (parts == NULL) {
        PyBuffer_Release(&out);
        return NULL;
    }
    Py_ssize_t bound = 0;
    for (Py_ssize_t i = 0; i < count; i++) bound += parts[i].bound;
    /* rows * bound bytes, and SHORT more: the fixed-size copies of short texts may write up to
     * SHORT bytes past the end of what they write (a bound of 0 included) */
    if (rows > 0 && (out.len < SHORT || (bound && rows > (out.len - SHORT) / bound))) {
        /* too small: the size it needs, negated, nothing written */
        release(parts, count);
        PyBuffer_Release(&out);
        return PyLong_FromSsize_t(bound && rows > (PY_SSIZE_T_MAX - SHORT) / bound ? -PY_SSIZE_T_MAX : -(rows * bound + SHORT));
    }
    Py_ssize_t active = 0; /* the parts written, in order (merged constants left out) */
    for (Py_ssize_t i = 0; i < count; i++)
        if (!parts[i].merged) active++;
    Part **run = PyMem_Calloc((size_t)(active ? active : 1), sizeof(Part *));
    if (run == NULL) {
        PyErr_NoMemory();
        goto fail;
    }
    for (Py_ssize_t i = 0, a = 0; i < count; i++)
        if (!parts[i].merged) run[a++] = &parts[i];
    /* only Python's repr of a float needs the interpreter (its allocator): without floats, other
     * threads run meanwhile, and the interpreter is taken back for a microsecond value that
     * needs repr (outside 0 .. 10**15 ns) */
    int floats = 0;
    for (Py_ssize_t i = 0; i < active; i++) floats |= run[i]->kind == K_FLOAT;
    PyThreadState *save = floats ? NULL : PyEval_SaveThread();
    char *p = out.buf;
    for (Py_ssize_t r = 0; r < rows; r++) {
        for (Py_ssize_t i = 0; i < active; i++) {
            Part *q = run[i];
            Py_ssize_t k = 0;
            switch (q->kind) {
            case K_CONST:
                k = q->data.len;
                if (k <= SHORT)
                    memcpy(p, q->text, SHORT);
                else
                    memcpy(p, q->data.buf, (size_t)k);
                break;
            case K_INT:
                if (!(q->has_empty && ((const uint8_t *)q->empty.buf)[r])) k = put_int(p, ((const int64_t *)q->data.buf)[r]);
                break;
            case K_NS:
                if (!(q->has_empty && ((const uint8_t *)q->empty.buf)[r])) k = put_ns(p, ((const int64_t *)q->data.buf)[r]);
                break;
            case K_US: {
                int64_t v = ((const int64_t *)q->data.buf)[r];
                if (v >= 0 && v < US_EXACT) {
                    k = put_us(p, v);
                } else {
                    if (save) PyEval_RestoreThread(save);
                    k = put_repr(p, (double)v / 1000.0);
                    save = save && k >= 0 ? PyEval_SaveThread() : NULL; /* a failure keeps the interpreter */
                }
                break;
            }
            case K_FLOAT: {
                double x = ((const double *)q->data.buf)[r];
                if (x == x) k = put_repr(p, x);
                break;
            }
            case K_NAMES: {
                Py_ssize_t j = ((const Py_ssize_t *)q->data.buf)[r];
                j = j < 0 ? 0 : j >= q->n_names ? q->n_names - 1 : j;
                if (q->table)
                    memcpy(p, q->table + j * SHORT, SHORT);
                else
                    memcpy(p, q->names[j], (size_t)q->name_len[j]);
                k = q->name_len[j];
                break;
            }
            case K_MATRIX: {
                const char *src = (const char *)q->data.buf + r * q->width;
                for (Py_ssize_t c = 0; c < q->width; c++)
                    if (src[c]) p[k++] = src[c];
                break;
            }
            }
            if (k < 0) { /* only Python's repr fails (no memory), and it holds the interpreter */
                if (save) PyEval_RestoreThread(save);
                PyMem_Free(run);
                goto fail;
            }
            if (q->suffix_len) {
                memcpy(p + k, q->suffix, SHORT);
                k += q->suffix_len;
            }
            p += k;
        }
    }
    if (save) PyEval_RestoreThread(save);
    PyMem_Free(run);
    Py_ssize_t written = p - (char *)out.buf;
    release(parts, count);
    PyBuffer_Release(&out);
    return PyLong_FromSsize_t(written);
fail:
    release(parts, count);
    PyBuffer_Release(&out);
    return NULL;
}

static PyMethodDef methods[] = {
    {"encode", encode, METH_VARARGS,
     "encode(out, rows, parts) -> int: write the rows' bytes into the writable buffer ``out``; the number of "
     "bytes written, or, when ``out`` may be too small, minus the size it needs (nothing written)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_records", "The writers' row encoder, compiled (see simparc.output.columns).", -1, methods,
    NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__records(void) { return PyModule_Create(&module); }
