"""The flight log's CSV row formatter, one kernel (:func:`uav_jsbsim.kernels.kernel`).

:meth:`uav_jsbsim.sim.logger.CsvLogger.flush` writes every logged row as
``"%.10g,%s,%.10g,...,%.10g\\n" % row`` with the member index (column 1)
replaced by the member's name. :func:`format_rows_kernel` writes the same bytes
for a whole block in one call: the name's UTF-8 bytes are copied, every other
cell is formatted as Python's ``'%.10g' % v`` (C ``printf`` semantics: 10
significant digits correctly rounded from the exact binary value, ties to even;
fixed notation when the decimal exponent X of the *rounded* value satisfies
-4 <= X < 10, else ``d.ddde+XX``; trailing zeros and a trailing point removed;
``nan``, ``inf``, ``-inf``, ``-0``).

Correct rounding without big integers: the value is scaled to 10 integer digits
with error-free double arithmetic (Dekker's product with Veltkamp's split; the
powers of ten up to 1e22 are exact doubles), so the rounding decision is exact
for 1e-13 <= |v| < 1e32 and decided with a proven margin for 1e-35 <= |v| < 1e-13
(two scalings). A cell outside that range, or too close to a rounding tie to be
decided, is "hard": the kernel writes nothing for it and records where its text
goes; :func:`format_rows` fills those few cells with Python's own ``%``.
Flight logs have almost none (positions ~1e3, angles ~1, small residuals ~1e-20).
"""

from __future__ import annotations

import math

import numpy as np

from uav_jsbsim.kernels import kernel

__all__ = ["CELL_BYTES", "buffer_size", "encode_names", "format_rows", "format_rows_kernel", "warm_up"]

#: the longest text of one handled cell plus its separator: "-1.234567891e-35,"
CELL_BYTES = 17
#: Veltkamp's split constant for doubles, 2**27 + 1
_SPLIT = 134217729.0
#: exact doubles 10**0 .. 10**22
_POW10 = np.array([float(10**k) for k in range(23)])
#: a two-scaling result whose remainder is within this fraction of the value of a rounding tie is hard
#: (the scaling error is below 2**-102 of the value: a margin of 64)
_TIE_MARGIN = 2.0**-96
#: the doubles nearest 10**k from k = _P10_NEAR_MIN: first guess of the decimal exponent (checked after)
_P10_NEAR_MIN = -37
_P10_NEAR = np.array([float(f"1e{k}") for k in range(_P10_NEAR_MIN, 35)])
_LOG10_2 = 0.30102999566398120
#: 10**0 .. 10**10 as integers: the digits of D
_POW10_INT = np.array([10**k for k in range(11)], np.int64)
_D_MIN = 1_000_000_000  # 10 significant digits: 1e9 <= D < 1e10
_D_MAX = 10_000_000_000


@kernel
def _two_prod(a: float, b: float) -> tuple[float, float]:
    """Dekker's exact product: a * b == p + e exactly (no fused multiply-add needed)."""
    p = a * b
    t = _SPLIT * a
    ah = t - (t - a)
    al = a - ah
    t = _SPLIT * b
    bh = t - (t - b)
    bl = b - bh
    e = ((ah * bh - p) + ah * bl + al * bh) + al * bl
    return p, e


@kernel
def _scale(a: float, x10: int) -> tuple[float, float, int]:
    """``a * 10**(9 - x10)`` as hi + lo, and 0 if out of range, 1 if hi + lo is exact, 2 if it is within
    2**-102 of hi (|lo| <= ulp(hi) / 2 in every case)."""
    s = 9 - x10
    if 0 <= s <= 22:
        hi, lo = _two_prod(a, _POW10[s])
        return hi, lo, 1
    if -22 <= s < 0:
        # correctly rounded quotient; its remainder a - hi * q is a double, computed exactly
        q = _POW10[-s]
        hi = a / q
        p, pe = _two_prod(hi, q)
        r = (a - p) - pe
        return hi, r / q, 1  # r / q: the sign of the remainder, and 0 only when it is 0
    if 22 < s <= 44:
        h1, l1 = _two_prod(a, _POW10[22])
        p2 = _POW10[s - 22]
        h2, l2 = _two_prod(h1, p2)
        s2 = l2 + l1 * p2  # the two roundings here are the only error
        hi = h2 + s2
        lo = s2 - (hi - h2)  # Fast2Sum, |h2| >= |s2|
        return hi, lo, 2
    return 0.0, 0.0, 0


@kernel
def _digits(a: float) -> tuple[int, int]:
    """The 10 significant digits D (1e9 <= D < 1e10) and decimal exponent X of a > 0 correctly rounded
    (ties to even), so that a ~ D * 10**(X - 9); D = 0 when the cell is hard."""
    _, e2 = math.frexp(a)  # 2**(e2 - 1) <= a < 2**e2
    if e2 < -120 or e2 > 107:  # a < 2**-121 < 1e-35 or a >= 2**107 > 1e32: Python's
        return 0, 0
    x10 = math.floor((e2 - 1) * _LOG10_2)  # x10 or x10 - 1 (cheaper than log10)
    if a >= _P10_NEAR[x10 + 1 - _P10_NEAR_MIN]:
        x10 += 1
    hi, lo, ok = _scale(a, x10)
    if ok != 0 and hi >= 1e10:  # the guess was one off (a within an ulp of a power of ten)
        x10 += 1
        hi, lo, ok = _scale(a, x10)
    elif ok != 0 and hi < 1e9:
        x10 -= 1
        hi, lo, ok = _scale(a, x10)
    if ok == 0:
        return 0, x10
    f = math.floor(hi)
    # frac - 1/2 is a multiple of ulp(hi) and |lo| <= ulp(hi) / 2: lo decides only when it is exactly 0
    t = (hi - f) - 0.5
    d = int(f)
    if t > 0.0:
        d += 1
    elif t == 0.0:
        if ok == 2 and abs(lo) <= hi * _TIE_MARGIN:
            return 0, x10
        if lo > 0.0 or (lo == 0.0 and d % 2 == 1):
            d += 1
    if d == _D_MAX:  # %g takes the exponent of the rounded value: 9999999999.5 -> 1e+10
        d = _D_MIN
        x10 += 1
    if d < _D_MIN or d >= _D_MAX:
        return 0, x10
    return d, x10


@kernel
def _put_digits(out: np.ndarray, pos: int, d: int, first: int, last: int) -> int:
    """Digits ``first`` .. ``last - 1`` (0 is the most significant) of the 10-digit ``d`` at ``out[pos:]``;
    returns the next position."""
    u = np.uint64(d) // np.uint64(_POW10_INT[10 - last])  # unsigned: no floor-division sign fix-ups
    for k in range(last - first - 1, -1, -1):
        out[pos + k] = np.uint8(48 + u % np.uint64(10))
        u //= np.uint64(10)
    return pos + last - first


@kernel
def _put_number(out: np.ndarray, pos: int, a: float) -> int:
    """``'%.10g' % a`` of a finite ``a > 0`` at ``out[pos:]``; returns the next position, or -1 when the
    cell is hard (nothing is written then)."""
    d, x10 = _digits(a)
    if d == 0:
        return -1
    nd = 10  # significant digits left once trailing zeros are dropped
    t = d
    while nd > 1 and t % 10 == 0:
        t //= 10
        nd -= 1
    if x10 < -4 or x10 >= 10:  # d.ddde+XX, at least two exponent digits
        pos = _put_digits(out, pos, d, 0, 1)
        if nd > 1:
            out[pos] = 46  # "."
            pos = _put_digits(out, pos + 1, d, 1, nd)
        out[pos] = 101  # "e"
        out[pos + 1] = 45 if x10 < 0 else 43
        pos += 2
        ex = abs(x10)
        if ex >= 100:
            out[pos] = 48 + ex // 100
            pos += 1
        out[pos] = 48 + (ex // 10) % 10
        out[pos + 1] = 48 + ex % 10
        return pos + 2
    if x10 >= 0:  # ddd.ddd
        pos = _put_digits(out, pos, d, 0, x10 + 1)
        if nd > x10 + 1:
            out[pos] = 46
            pos = _put_digits(out, pos + 1, d, x10 + 1, nd)
        return pos
    out[pos] = 48  # 0.000ddd
    out[pos + 1] = 46
    pos += 2
    for _ in range(-x10 - 1):
        out[pos] = 48
        pos += 1
    return _put_digits(out, pos, d, 0, nd)


@kernel
def _put_cell(out: np.ndarray, pos: int, v: float) -> int:
    """``'%.10g' % v`` at ``out[pos:]``; returns the next position, or -1 when the cell is hard."""
    if v != v:
        out[pos] = 110  # "nan" (Python drops the sign of a NaN)
        out[pos + 1] = 97
        out[pos + 2] = 110
        return pos + 3
    if v < 0.0 or (v == 0.0 and math.copysign(1.0, v) < 0.0):
        out[pos] = 45  # "-"
        pos += 1
    a = abs(v)
    if a == 0.0:
        out[pos] = 48
        return pos + 1
    if a == math.inf:
        out[pos] = 105  # "inf"
        out[pos + 1] = 110
        out[pos + 2] = 102
        return pos + 3
    return _put_number(out, pos, a)


@kernel
def format_rows_kernel(
    rows: np.ndarray,
    names: np.ndarray,
    name_len: np.ndarray,
    out: np.ndarray,
    hard_pos: np.ndarray,
    hard_cell: np.ndarray,
) -> tuple[int, int]:
    """Format ``rows`` (n, m >= 2) as CSV lines into ``out`` (uint8, at least :func:`buffer_size` bytes).

    Column 1 is the member index: the bytes ``names[i, :name_len[i]]`` are written in its place; every
    other cell is ``'%.10g' % v``. Returns (bytes written, hard cells); hard cell k belongs at byte
    ``hard_pos[k]`` of the output and is cell ``hard_cell[k]`` of ``rows.ravel()`` (``hard_pos`` and
    ``hard_cell`` hold n * m entries at least). Returns (-1, 0) when a member index is not in
    [0, len(names)).
    """
    n, m = rows.shape
    n_names = name_len.shape[0]
    pos = 0
    n_hard = 0
    for i in range(n):
        for j in range(m):
            if j > 0:
                out[pos] = 44  # ","
                pos += 1
            v = rows[i, j]
            if j == 1:
                if not (v >= 0.0 and v < n_names):
                    return -1, 0
                k = int(v)
                for b in range(name_len[k]):
                    out[pos + b] = names[k, b]
                pos += name_len[k]
                continue
            end = _put_cell(out, pos, v)
            if end < 0:  # hard: Python fills it in at this place
                hard_pos[n_hard] = pos
                hard_cell[n_hard] = i * m + j
                n_hard += 1
            else:
                pos = end
        out[pos] = 10  # "\n"
        pos += 1
    return pos, n_hard


def encode_names(names: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """The members' names as a (n, longest) uint8 matrix of UTF-8 bytes and their lengths (bytes)."""
    raw = [name.encode() for name in names]
    mat = np.zeros((len(raw), max((len(r) for r in raw), default=0)), np.uint8)
    for k, r in enumerate(raw):
        mat[k, : len(r)] = np.frombuffer(r, np.uint8)
    return mat, np.array([len(r) for r in raw], np.int64)


def buffer_size(n_rows: int, n_cols: int, longest_name: int) -> int:
    """Bytes enough for ``n_rows`` formatted lines of ``n_cols`` columns (bytes)."""
    return n_rows * ((n_cols - 1) * CELL_BYTES + longest_name + 2)


def format_rows(rows: np.ndarray, names: np.ndarray, name_len: np.ndarray, scratch: list[np.ndarray]) -> str:
    """The CSV text of ``rows`` (float64 (n, m)), as ``CsvLogger``'s ``%`` format writes it.

    ``scratch`` holds the reusable output buffers (grown here; an empty list to start). A member index
    (column 1) that names no member is a ``ValueError``.
    """
    rows = np.ascontiguousarray(rows, dtype=np.float64)
    n, m = rows.shape
    need = buffer_size(n, m, names.shape[1])
    if not scratch or scratch[0].shape[0] < need or scratch[1].shape[0] < n * m:
        scratch[:] = [np.empty(need, np.uint8), np.empty(n * m, np.int64), np.empty(n * m, np.int64)]
    out, hard_pos, hard_cell = scratch
    n_bytes, n_hard = format_rows_kernel(rows, names, name_len, out, hard_pos, hard_cell)
    if n_bytes < 0:
        raise ValueError(f"a member index in column 1 is not one of 0 .. {name_len.shape[0] - 1}")
    if n_hard == 0:
        return out[:n_bytes].tobytes().decode()
    # the few cells outside the kernel's exact range: Python's own %.10g, spliced in at their place
    flat = rows.ravel()
    parts = []
    start = 0
    for k in range(n_hard):
        p = int(hard_pos[k])
        parts.append(out[start:p].tobytes())
        parts.append(b"%.10g" % float(flat[hard_cell[k]]))
        start = p
    parts.append(out[start:n_bytes].tobytes())
    return b"".join(parts).decode()


def warm_up() -> None:
    """Compile (or load from the disk cache) the formatter on a one-row block, before the first tick."""
    names, name_len = encode_names(["warm-up"])
    format_rows(np.array([[0.0, 0.0, 1.5]]), names, name_len, [])
