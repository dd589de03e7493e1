"""The table kernels' coefficients (tilt_tanhf_table, tilt_sigmoidf_table of firmware_c/tilt_math.c):
their fit, portable to any CPU, and the generated file that holds them, firmware_c/tilt_math_tables.inc.

    .venv/bin/python -m codegen.activation_tables --check   # refit and compare with the file (exit 1 if not equal)
    .venv/bin/python -m codegen.activation_tables --write   # refit and write the file

The file is generated, never edited; it is committed so that every C build (the firmware, the CMake
library, the tests' compiles) finds it beside tilt_math.c, and tests/compiled/test_tilt_math.py refits
it on every run and demands the same bytes, under more than one BLAS kernel and SIMD dispatch.

Any machine, any CPU: every operation of the fit is IEEE-defined. Nothing passes through BLAS or
LAPACK (no lstsq, no ``@``), numpy's CPU-dispatched transcendentals (np.tanh, np.exp, np.cos differ
in their last bits between SIMD paths) or an unordered reduction: the reference functions are
evaluated from +, -, *, / (each correctly rounded, elementwise) by ``tanh64`` and ``sigmoid64``; the
least squares are normal equations summed by math.fsum (correctly rounded, so order-free) and solved
in Python floats; the Chebyshev nodes come from mpmath.
"""
from __future__ import annotations

import argparse
import functools
import math
import re
import sys
from fractions import Fraction
from pathlib import Path

import numpy as np

TABLES_FILE = Path(__file__).resolve().parents[1] / "firmware_c" / "tilt_math_tables.inc"

# ---- the table kernels (tilt_tanhf_table, tilt_sigmoidf_table): their coefficients ----------------
#
# Both kernels evaluate one cubic per segment as three fused multiply-adds (fmaf, one rounding each:
# VFMA.F32 on the M4F, the FMA instruction or libm's exactly rounded fmaf on the host),
#     fmaf(fmaf(fmaf(c3, t, c2), t, c1), t, c0),
# on segments of a fixed width 1/S, with t exact: i = trunc(S x) (|S x| < S lim, so the conversion
# is defined), t = S x - i in (-1, 1), row i + HALF_ROWS:
#   tanh:    S = 32 on |x| < 9 (575 rows). Rows of x < 0 are those of -x with c0 and c2 negated
#            (q(t) = -p(-t): the same roundings, negated), so tanh(-x) = -tanh(x) bit for bit; the
#            row of |x| < 1/32 is odd (c0 = -0, which keeps the sign of a zero result, and c2 = 0),
#            fitted for relative accuracy down to the subnormals;
#   sigmoid: S = 16 on |x| < 16 (511 rows).
# Fit: weighted least squares on Chebyshev nodes refined by Lawson iterations (minimax relative error
# in float64), coefficients rounded to float32, then c0..c2 nudged by up to 3 ulp each where that lowers
# the float32 error on 20,001 floats of the segment (the C's own arithmetic: fmaf emulated exactly,
# fma_f32).

TANH_SCALE = 32.0              # segments of 1/32
TANH_HALF_ROWS = 287           # i = trunc(32 x) in [-287, 287], |x| < 9
TANH_ROWS = 2 * TANH_HALF_ROWS + 1
SIGMOID_SCALE = 16.0           # segments of 1/16
SIGMOID_HALF_ROWS = 255        # i = trunc(16 x) in [-255, 255], |x| < 16
SIGMOID_ROWS = 2 * SIGMOID_HALF_ROWS + 1
_FIT_POINTS = 20_001
_NODES = 200
# Max error in ulp of the table kernels over EVERY float32 where they are not trivially saturated
# (math_bench.EXHAUSTIVE_RANGES: tanh |x| < 9.2, sigmoid -110 < x < 20, their tails included; an
# exhaustive_table run): what a net's activation can be off by, the bound tests/codegen/test_onnx_c.py
# derives the nets' C-vs-onnxruntime tolerance from. tanh's worst case is in its table (x = 0.0154910),
# sigmoid's in tilt_sigmoidf's tail (x = -16.6357).
TABLE_MAX_ULP = {"tilt_tanhf_table": 1.3798, "tilt_sigmoidf_table": 2.4808}
# Inside the tables (|x| < 9, |x| < 16): tanh the same (exhaustive); sigmoid 1.0694 on the dense and
# random sweeps of tests/compiled/test_tilt_math.py (20,001 floats a segment in the fit).
TABLE_RANGE_ULP = {"tilt_tanhf_table": 1.3798, "tilt_sigmoidf_table": 1.0694}


# ---- float64 reference functions from IEEE-defined operations only ---------------------------------

_LN2_HI = 6.93147180369123816490e-01      # fdlibm's split of ln 2: k * _LN2_HI is exact for |k| < 2^20
_LN2_LO = 1.90821492927058770002e-10
_INV_LN2 = 1.44269504088896338700e+00
# 1/n! for n = 1..17, each correctly rounded (exact rational, then one rounding)
_INV_FACT = [float(Fraction(1, math.factorial(n))) for n in range(1, 18)]


def expm1_64(y) -> np.ndarray:
    """expm1(y) on float64 arrays with |y| < 700, within a few ulp, from +, -, *, / alone (so the same
    bits on every CPU): y = k ln2 + r (Cody-Waite, |r| <= ln2 / 2), expm1(r) by its Taylor series to
    r^17 (the rest is below 2^-70 of it), then 2^k (1 + expm1(r)) - 1."""
    y = np.asarray(y, dtype=np.float64)
    k = np.rint(y * _INV_LN2)
    r = (y - k * _LN2_HI) - k * _LN2_LO
    p = np.full_like(r, _INV_FACT[-1])
    for c in reversed(_INV_FACT[:-1]):          # r (1 + r/2 (1 + ...)): Horner on 1/n!
        p = p * r + c
    em = p * r
    scaled = np.ldexp(1.0 + em, k.astype(np.int64)) - 1.0
    return np.where(k == 0.0, em, scaled)


def tanh64(x) -> np.ndarray:
    """tanh on float64 arrays (|x| < 350), deterministic: -u / (2 + u) with u = expm1(-2|x|), the sign
    of x put back (relative accuracy kept for tiny x, since expm1 keeps it)."""
    x = np.asarray(x, dtype=np.float64)
    u = expm1_64(-2.0 * np.abs(x))
    return np.copysign(-u / (2.0 + u), x)


def sigmoid64(v) -> np.ndarray:
    """1 / (1 + exp(-v)) on float64 arrays (|v| < 700), deterministic."""
    v = np.asarray(v, dtype=np.float64)
    return 1.0 / (2.0 + expm1_64(-v))


# ---- the fit ------------------------------------------------------------------------------------

def _solve(m: list, b: list) -> list:
    """m x = b for a small dense system, Gaussian elimination with partial pivoting in Python floats."""
    n = len(b)
    m = [list(row) + [bi] for row, bi in zip(m, b)]
    for col in range(n):
        piv = max(range(col, n), key=lambda r: abs(m[r][col]))
        m[col], m[piv] = m[piv], m[col]
        for r in range(col + 1, n):
            f = m[r][col] / m[col][col]
            m[r] = [a - f * p for a, p in zip(m[r], m[col])]
    x = [0.0] * n
    for r in reversed(range(n)):
        x[r] = (m[r][n] - math.fsum(m[r][c] * x[c] for c in range(r + 1, n))) / m[r][r]
    return x


def _weighted_lstsq(cols: list, y: np.ndarray, ww: np.ndarray) -> list:
    """min || ww (sum_j c_j cols_j - y) ||: normal equations, each entry a correctly rounded sum
    (math.fsum, so order-free) of elementwise, correctly rounded products."""
    wc = np.stack([c * ww for c in cols])
    gram = wc[:, None, :] * wc[None, :, :]
    rhs = wc * (y * ww)
    n = len(cols)
    m = [[0.0] * n for _ in range(n)]
    for j in range(n):
        for k in range(j, n):
            m[j][k] = m[k][j] = math.fsum(gram[j, k].tolist())
    return _solve(m, [math.fsum(rhs[j].tolist()) for j in range(n)])


def _combine(cols: list, c: list) -> np.ndarray:
    """sum_j c_j cols_j, elementwise in a fixed order (no BLAS)."""
    out = cols[0] * c[0]
    for col, cj in zip(cols[1:], c[1:]):
        out = out + col * cj
    return out


def _lawson(cols: list, y: np.ndarray, iterations: int = 40) -> list:
    """Coefficients c of sum_j c_j cols_j ~ y with the least max relative error: Lawson's iteratively
    reweighted least squares, the best of ``iterations`` rounds."""
    w = 1.0 / np.abs(y)
    lw, best = np.ones_like(y), None
    for _ in range(iterations):
        ww = w * np.sqrt(lw)
        c = _weighted_lstsq(cols, y, ww)
        e = np.abs(_combine(cols, c) - y) * w
        emax = float(e.max())
        if best is None or emax < best[0]:
            best = (emax, c)
        lw = lw * (e + 1e-30 * emax)
        lw = lw / math.fsum(lw.tolist())
    return best[1]


@functools.lru_cache(maxsize=None)
def _chebyshev_unit(n: int) -> tuple:
    """(cos(pi (k + 1/2) / n) + 1) / 2 for k < n, each correctly rounded (mpmath at 80 digits)."""
    import mpmath

    with mpmath.workdps(80):
        return tuple(float((mpmath.cos(mpmath.pi * (k + mpmath.mpf(1) / 2) / n) + 1) / 2) for k in range(n))


def _lawson_cubic(g, lo: float, hi: float) -> list:
    u = np.array(_chebyshev_unit(_NODES))
    t = np.concatenate([lo + (hi - lo) * u, [lo, hi]])
    y = g(t)
    return _lawson([np.ones_like(t), t, t * t, t * t * t], y)


def _fma_f32_exact(p: np.ndarray, cd: np.ndarray) -> np.ndarray:
    """float32(p + cd) rounded once, for float64 p (an exact float32 product) and cd (a float32):
    s = fl64(p + cd) with its exact error e (TwoSum) rounds to float32 as p + cd does, except when s
    lies exactly half-way between two floats, where e's sign decides."""
    s = p + cd
    bb = s - p
    e = (p - (s - bb)) + (cd - bb)
    with np.errstate(over="ignore"):
        r = s.astype(np.float32)
        toward = np.nextafter(r, np.where(s > r, np.float32(np.inf), np.float32(-np.inf)).astype(np.float32))
    half = (r.astype(np.float64) + toward.astype(np.float64)) / 2.0
    tie = (s == half) & (e != 0.0) & (s != r)
    fix = np.where(e > 0, np.maximum(r, toward), np.minimum(r, toward))
    return np.where(tie, fix, r).astype(np.float32)


_HALF_ULP32_BITS = np.uint64(1 << 28)      # a float64 half-way between two normal float32: low 29 bits 1000...0
_LOW29 = np.uint64((1 << 29) - 1)


def fma_f32(a, b, c) -> np.ndarray:
    """C99 fmaf(a, b, c) on float32 arrays, exactly: a*b is exact in float64 (24 + 24 bits), and
    fl64(a*b + c) rounds to float32 as a*b + c does except where it lies exactly half-way between
    two float32 (low 29 mantissa bits 1 followed by zeros) or in float32's subnormal range; those few
    are rounded by _fma_f32_exact."""
    a, b, c = (np.asarray(v, dtype=np.float32) for v in (a, b, c))
    p = a.astype(np.float64) * b.astype(np.float64)
    cd = np.broadcast_to(c.astype(np.float64), p.shape)
    s = p + cd
    with np.errstate(over="ignore"):
        r = s.astype(np.float32)
    slow = ((s.view(np.uint64) & _LOW29) == _HALF_ULP32_BITS) | (np.abs(s) < 2.0 ** -126)
    if slow.any():
        r = np.array(r, copy=True)
        r[slow] = _fma_f32_exact(p[slow], cd[slow])
    return r


def horner_f32(c, t: np.ndarray) -> np.ndarray:
    """fmaf(fmaf(fmaf(c3, t, c2), t, c1), t, c0) in float32, as the C computes it."""
    c0, c1, c2, c3 = (np.float32(v) for v in c)
    return fma_f32(fma_f32(fma_f32(c3, t, c2), t, c1), t, c0)


def ulp_error(y: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """|y - ref| in units of ulp(ref) (binary32, subnormal ulp 2^-149). A reference beyond the
    float range counts as exact when y is the correctly rounded infinity."""
    ref = np.asarray(ref, dtype=np.float64)
    yd = np.asarray(y, dtype=np.float64)
    with np.errstate(over="ignore"):
        ref32 = ref.astype(np.float32).astype(np.float64)
    exp2 = np.frexp(ref)[1] - 1
    ulp = np.ldexp(1.0, np.maximum(exp2, -126) - 23)
    with np.errstate(invalid="ignore"):
        err = np.abs(yd - ref) / ulp
    err = np.where(np.isinf(ref32) & (yd == ref32), 0.0, err)
    return np.where(np.isnan(err), np.inf, err)


def _bit_range(a: int, b: int, n: int) -> np.ndarray:
    """n float bit patterns spread over [a, b) (all of them if there are fewer), both ends included
    (linspace is elementwise multiply and add: correctly rounded, the same on every CPU)."""
    if b - a <= n:
        return np.arange(a, b, dtype=np.uint64).astype(np.uint32)
    v = np.linspace(a, b - 1, n).round().astype(np.uint64)       # non-decreasing: duplicates are neighbours
    return v[np.r_[True, v[1:] != v[:-1]]].astype(np.uint32)


class _MaxUlp:
    """max ulp_error(y, ref) for many y against one finite ref: ulp(ref) is a power of two, so
    |y - ref| * (1 / ulp) is the same float as ulp_error's |y - ref| / ulp, computed once."""

    def __init__(self, ref: np.ndarray, t: np.ndarray):
        self.ref = np.asarray(ref, dtype=np.float64)
        self.inv_ulp = np.ldexp(1.0, 23 - np.maximum(np.frexp(self.ref)[1] - 1, -126))
        self.t = t

    def errors(self, c32: list, at=slice(None)) -> np.ndarray:
        return np.abs(horner_f32(c32, self.t[at]).astype(np.float64) - self.ref[at]) * self.inv_ulp[at]


_PROBE = 512       # the current best's worst points, where a candidate is tried first


def _nudge(c32: list, t: np.ndarray, ref: np.ndarray, free=(0, 1, 2)) -> list:
    """Coordinate search over the coefficients ``free`` (+-1..3 ulp) for the lowest max ulp error on
    (t, ref). A candidate is first evaluated on the current best's _PROBE worst points: its max there
    is a lower bound of its max everywhere, so when that already fails to improve, it is rejected
    without the full evaluation (the same decisions as evaluating every point)."""
    meter = _MaxUlp(ref, t)

    def probe_of(err):
        return np.argpartition(err, len(err) - _PROBE)[-_PROBE:] if len(err) > _PROBE else slice(None)
    err = meter.errors(c32)
    best_err, best, probe = float(err.max()), list(c32), probe_of(err)
    for _ in range(3):
        improved = False
        for j in free:
            for steps in (-3, -2, -1, 1, 2, 3):
                cand = list(best)
                v = cand[j]
                for _ in range(abs(steps)):
                    v = np.nextafter(v, np.float32(np.inf if steps > 0 else -np.inf))
                cand[j] = v
                if float(meter.errors(cand, probe).max()) >= best_err - 1e-9:
                    continue
                err = meter.errors(cand)
                e = float(err.max())
                if e < best_err - 1e-9:
                    best_err, best, improved, probe = e, cand, True, probe_of(err)
        if not improved:
            break
    return best


def _bits(v: float) -> int:
    return int(np.float32(v).view(np.uint32))


def _segment_x(i: int, scale: float) -> np.ndarray:
    """20,001 floats (40,002 for i = 0) of the segment trunc(scale x) = i, in increasing order."""
    parts = []
    if i <= 0:    # x in (-(|i|+1)/S, -|i|/S]: bit patterns from -|i|/S outwards, reversed
        parts.append(_bit_range(_bits(-i / scale) | 0x80000000, _bits((1 - i) / scale) | 0x80000000, _FIT_POINTS)[::-1])
    if i >= 0:    # x in [i/S, (i+1)/S)
        parts.append(_bit_range(_bits(i / scale), _bits((i + 1) / scale), _FIT_POINTS))
    return np.concatenate(parts).view(np.float32)


def _segment_t(x: np.ndarray, scale: float) -> np.ndarray:
    y = np.asarray(x, dtype=np.float32) * np.float32(scale)
    return y - y.astype(np.int32).astype(np.float32)


def _tanh_odd_row() -> list:
    """The row of |x| < 1/32: c1 t + c3 t^3 (c0 = -0, c2 = 0), minimax relative on t in (0, 1), then
    c1 and c3 nudged; its floats reach down to 2^-40 (below, tanh x = x to far under an ulp: the
    relative error is c1's, which the sweep above it already sees)."""
    u = np.array(_chebyshev_unit(_NODES))                    # t^2 nodes in (0, 1)
    t = np.sqrt(u)
    g = tanh64(t / TANH_SCALE) / t                             # ~ c1 + c3 t^2, relative weight 1/g
    c1, c3 = _lawson([np.ones_like(u), u], g)
    x = _bit_range(_bits(2.0 ** -40), _bits(1 / TANH_SCALE), _FIT_POINTS).view(np.float32)
    c32 = [np.float32(-0.0), np.float32(c1), np.float32(0.0), np.float32(c3)]
    return _nudge(c32, _segment_t(x, TANH_SCALE), tanh64(x.astype(np.float64)), free=(1, 3))


def _tanh_row(i: int) -> list:
    """The row of segment i >= 1 (x in [i/32, (i+1)/32))."""
    c = _lawson_cubic(lambda t: tanh64((i + t) / TANH_SCALE), 0.0, 1.0)
    x = _segment_x(i, TANH_SCALE)
    return _nudge([np.float32(v) for v in c], _segment_t(x, TANH_SCALE), tanh64(x.astype(np.float64)))


def tanh_table_rows(which=None) -> np.ndarray:
    """(TANH_ROWS, 4) float32: row i + 287 is the cubic in t = 32 x - trunc(32 x); rows of x < 0 are
    derived from those of x > 0 (c0, c2 negated); ``which``: fit only these rows (the others stay 0)."""
    n = TANH_HALF_ROWS
    rows = np.zeros((TANH_ROWS, 4), dtype=np.float32)
    fitted: dict[int, list] = {}                 # segment i -> its row, fitted once for both signs
    for r in (range(TANH_ROWS) if which is None else which):
        i = abs(r - n)
        if i == 0:
            rows[r] = _tanh_odd_row()
            continue
        if i not in fitted:
            fitted[i] = _tanh_row(i)
        p = fitted[i]
        rows[r] = p if r > n else [-p[0], p[1], -p[2], p[3]]
    return rows


def sigmoid_table_rows(which=None) -> np.ndarray:
    """(SIGMOID_ROWS, 4) float32: row i + 255 is the cubic in t = 16 x - trunc(16 x);
    ``which``: fit only these rows (each on its own; the others stay 0)."""
    n = SIGMOID_HALF_ROWS
    rows = np.zeros((SIGMOID_ROWS, 4), dtype=np.float32)
    for i in (range(-n, n + 1) if which is None else [r - n for r in which]):
        lo, hi = (-1.0 if i <= 0 else 0.0), (1.0 if i >= 0 else 0.0)
        c = _lawson_cubic(lambda t: sigmoid64((i + t) / SIGMOID_SCALE), lo, hi)
        x = _segment_x(i, SIGMOID_SCALE)
        rows[i + n] = _nudge([np.float32(v) for v in c], _segment_t(x, SIGMOID_SCALE),
                             sigmoid64(x.astype(np.float64)))
    return rows


# ---- the generated file -------------------------------------------------------------------------

_TANH_DECL = "const float tilt_tanh_rows_[2 * TILT_TANH_HALF_ROWS_ + 1][4] = {"
_TANH32_DECL = "const float tilt_tanh32_rows_[2 * TILT_TANH_HALF_ROWS_ + 1][4] = {"
_SIGMOID_DECL = "const float tilt_sigmoid_rows_[2 * TILT_SIGMOID_HALF_ROWS_ + 1][4] = {"
_BANNER = """\
/* GENERATED by codegen/activation_tables.py (python -m codegen.activation_tables --write): do not edit.
 * The coefficient rows of tilt_tanhf_table and tilt_sigmoidf_table, included by tilt_math.c: one cubic
 * per segment, fmaf(fmaf(fmaf(c3, t, c2), t, c1), t, c0) (tilt_math.h). The fit is exact and portable
 * (IEEE-defined operations only); tests/compiled/test_tilt_math.py refits it and demands these bytes. */
"""


def _c_float(v) -> str:
    s = f"{float(v):.9g}"
    return (s if any(ch in s for ch in ".en") else s + ".0") + "f"


def _c_rows(decl: str, rows) -> list:
    return [decl, *(f"    {{{', '.join(_c_float(v) for v in row)}}}," for row in rows), "};"]


def activation_tables_c(tanh_rows=None, sigmoid_rows=None) -> str:
    """The whole text of firmware_c/tilt_math_tables.inc (both tables, and tanh's rows times 32)."""
    tanh_rows = tanh_table_rows() if tanh_rows is None else tanh_rows
    sigmoid_rows = sigmoid_table_rows() if sigmoid_rows is None else sigmoid_rows
    # the same rows times 32 (exact: a power of two): 32 tanh(x), the fast LSTM's cell input scaled
    tanh32 = [[np.float32(32.0) * v for v in row] for row in tanh_rows]
    out = [*_c_rows(_TANH_DECL, tanh_rows), "", *_c_rows(_TANH32_DECL, tanh32), "",
           *_c_rows(_SIGMOID_DECL, sigmoid_rows)]
    return _BANNER + "\n" + "\n".join(out) + "\n"


def _floats(block: str) -> np.ndarray:
    vals = re.findall(r"[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?f", block)
    return np.array([np.float32(v[:-1]) for v in vals], dtype=np.float32).reshape(-1, 4)


def tables_in_source(text: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(tanh rows, tanh rows times 32, sigmoid rows) parsed back from the generated file's text."""
    def block(decl: str) -> np.ndarray:
        return _floats(text.split(decl, 1)[1].split("};", 1)[0])
    return block(_TANH_DECL), block(_TANH32_DECL), block(_SIGMOID_DECL)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        description="Refit the activation tables of firmware_c/tilt_math_tables.inc (about a minute).",
        epilog="exit status: 0 the file equals the fit (--check) or was written (--write); 1 --check found "
               "a difference; 2 bad usage")
    mode = ap.add_mutually_exclusive_group(required=True)
    mode.add_argument("--check", action="store_true", help="refit and compare with the file, byte for byte")
    mode.add_argument("--write", action="store_true", help="refit and write the file")
    mode.add_argument("--print", action="store_true", help="refit and print the file's text")
    ap.add_argument("--file", type=Path, default=TABLES_FILE, help=f"the file (default {TABLES_FILE})")
    args = ap.parse_args(argv)
    text = activation_tables_c()
    if args.print:
        sys.stdout.write(text)
        return 0
    if args.write:
        from tiltctl.common.fileio import write_atomic
        write_atomic(args.file, text)
        print(f"wrote {args.file}")
        return 0
    try:
        old = args.file.read_text()
    except OSError as exc:
        print(f"activation_tables: cannot read {args.file}: {exc.strerror}", file=sys.stderr)
        return 2
    if old == text:
        print(f"{args.file}: equal to the fit")
        return 0
    differ = [k for k, (a, b) in enumerate(zip(old.splitlines(), text.splitlines())) if a != b]
    print(f"{args.file}: differs from the fit on {len(differ)} line(s), first at line {differ[0] + 1 if differ else '?'}",
          file=sys.stderr)
    return 1


if __name__ == "__main__":
    raise SystemExit(main())
