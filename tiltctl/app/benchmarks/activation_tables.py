"""The table kernels' coefficients (tilt_tanhf_table, tilt_sigmoidf_table in firmware_c/tilt_math.c):
their fit, the C text of the tables, the exact fmaf emulation the fit uses, and the kernels' recorded
ulp bounds. ``python -m tiltctl.app.benchmarks.math_bench --tables`` prints the tables;
tests/compiled/test_tilt_math.py refits every row and compares.
"""
from __future__ import annotations

import re

import numpy as np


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
# the float32 error on 20,001 floats of the segment (the C's own arithmetic: fmaf emulated exactly in
# numpy, fma_f32). Deterministic: the same numpy gives the same table; tests/compiled/test_tilt_math.py
# refits rows and compares them with the tables in tilt_math.c.

TANH_SCALE = 32.0              # segments of 1/32
TANH_HALF_ROWS = 287           # i = trunc(32 x) in [-287, 287], |x| < 9
TANH_ROWS = 2 * TANH_HALF_ROWS + 1
SIGMOID_SCALE = 16.0           # segments of 1/16
SIGMOID_HALF_ROWS = 255        # i = trunc(16 x) in [-255, 255], |x| < 16
_FIT_POINTS = 20_001
# Max error in ulp of the table kernels over EVERY float32 where they are not trivially saturated
# (math_bench.EXHAUSTIVE_RANGES: tanh |x| < 9.2, sigmoid -110 < x < 20, their tails included; an
# exhaustive_table run of revision 6): what a net's activation can be off by, the bound
# tests/codegen/test_onnx_c.py derives the nets' C-vs-onnxruntime tolerance from. tanh's worst case
# is in its table (x = 0.0154910), sigmoid's in tilt_sigmoidf's tail (x = -16.6357).
TABLE_MAX_ULP = {"tilt_tanhf_table": 1.3798, "tilt_sigmoidf_table": 2.4808}
# Inside the tables (|x| < 9, |x| < 16): tanh the same (exhaustive); sigmoid 1.0694 on the dense and
# random sweeps of tests/compiled/test_tilt_math.py (20,001 floats a segment in the fit).
TABLE_RANGE_ULP = {"tilt_tanhf_table": 1.3798, "tilt_sigmoidf_table": 1.0694}


def _lawson(a: np.ndarray, y: np.ndarray, iterations: int = 40) -> np.ndarray:
    """Coefficients c of a @ c ~ y with the least max relative error: Lawson's iteratively reweighted
    least squares, the best of ``iterations`` rounds."""
    w = 1.0 / np.abs(y)
    lw, best = np.ones_like(y), None
    for _ in range(iterations):
        ww = w * np.sqrt(lw)
        c = np.linalg.lstsq(a * ww[:, None], y * ww, rcond=None)[0]
        e = np.abs(a @ c - y) * w
        if best is None or e.max() < best[0]:
            best = (e.max(), c)
        lw = lw * (e + 1e-30 * e.max())
        lw /= lw.sum()
    return best[1]


def _lawson_cubic(g, lo: float, hi: float, n: int = 200) -> np.ndarray:
    k = np.arange(n)
    t = np.concatenate([lo + (hi - lo) * (np.cos(np.pi * (k + 0.5) / n) + 1) / 2, [lo, hi]])
    y = g(t)
    return _lawson(np.vander(t, 4, increasing=True), y)


def fma_f32(a, b, c) -> np.ndarray:
    """C99 fmaf(a, b, c) on float32 arrays, exactly: a*b is exact in float64 (24 + 24 bits); the sum
    s = fl64(a*b + c) with its exact error e (TwoSum) rounds to float32 as a*b + c does, except when s
    lies exactly half-way between two floats, where e's sign decides (a float64 result can double-round
    only there)."""
    a, b, c = (np.asarray(v, dtype=np.float32) for v in (a, b, c))
    p = a.astype(np.float64) * b.astype(np.float64)
    cd = c.astype(np.float64)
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


def horner_f32(c, t: np.ndarray) -> np.ndarray:
    """fmaf(fmaf(fmaf(c3, t, c2), t, c1), t, c0) in float32, as the C computes it."""
    c0, c1, c2, c3 = (np.float32(v) for v in c)
    return fma_f32(fma_f32(fma_f32(c3, t, c2), t, c1), t, c0)


def _bit_range(a: int, b: int, n: int) -> np.ndarray:
    """n float bit patterns spread over [a, b) (all of them if there are fewer), both ends included."""
    if b - a <= n:
        return np.arange(a, b, dtype=np.uint64).astype(np.uint32)
    return np.unique(np.linspace(a, b - 1, n).round().astype(np.uint64)).astype(np.uint32)


def _nudge(c32: list, t: np.ndarray, ref: np.ndarray, free=(0, 1, 2)) -> list:
    """Coordinate search over the coefficients ``free`` (+-1..3 ulp) for the lowest max ulp error on (t, ref)."""
    best_err, best = float(ulp_error(horner_f32(c32, t), ref).max()), list(c32)
    for _ in range(3):
        improved = False
        for j in free:
            for steps in (-3, -2, -1, 1, 2, 3):
                cand = list(best)
                v = cand[j]
                for _ in range(abs(steps)):
                    v = np.nextafter(v, np.float32(np.inf if steps > 0 else -np.inf))
                cand[j] = v
                e = float(ulp_error(horner_f32(cand, t), ref).max())
                if e < best_err - 1e-9:
                    best_err, best, improved = e, cand, True
        if not improved:
            break
    return best


def _segment_x(i: int, scale: float) -> np.ndarray:
    """20,001 floats (40,002 for i = 0) of the segment trunc(scale x) = i, in increasing order."""
    parts = []
    bits = lambda v: int(np.float32(v).view(np.uint32))
    if i <= 0:    # x in (-(|i|+1)/S, -|i|/S]: bit patterns from -|i|/S outwards, reversed
        lo_bits = bits(-i / scale) | 0x80000000
        parts.append(_bit_range(lo_bits, bits((1 - i) / scale) | 0x80000000, _FIT_POINTS)[::-1])
    if i >= 0:    # x in [i/S, (i+1)/S)
        parts.append(_bit_range(bits(i / scale), bits((i + 1) / scale), _FIT_POINTS))
    return np.concatenate(parts).view(np.float32)


def _segment_t(x: np.ndarray, scale: float) -> np.ndarray:
    y = np.asarray(x, dtype=np.float32) * np.float32(scale)
    return y - y.astype(np.int32).astype(np.float32)


def _tanh_odd_row() -> list:
    """The row of |x| < 1/32: c1 t + c3 t^3 (c0 = -0, c2 = 0), minimax relative on t in (0, 1), then
    c1 nudged; its floats reach down to 2^-40 (below, tanh x = x to far under an ulp: the relative
    error is c1's, which the sweep above it already sees)."""
    k = np.arange(200)
    u = (np.cos(np.pi * (k + 0.5) / 200) + 1) / 2            # t^2 nodes in (0, 1)
    t = np.sqrt(u)
    g = np.tanh(t / TANH_SCALE) / t                            # ~ c1 + c3 t^2, relative weight 1/g
    c1, c3 = _lawson(np.stack([np.ones_like(u), u], axis=1), g)
    x = np.concatenate([_bit_range(int(np.float32(2.0 ** -40).view(np.uint32)),
                                   int(np.float32(1 / TANH_SCALE).view(np.uint32)), _FIT_POINTS)]).view(np.float32)
    c32 = [np.float32(-0.0), np.float32(c1), np.float32(0.0), np.float32(c3)]
    return _nudge(c32, _segment_t(x, TANH_SCALE), np.tanh(x.astype(np.float64)), free=(1, 3))


def tanh_table_rows(which=None) -> np.ndarray:
    """(TANH_ROWS, 4) float32: row i + 287 is the cubic in t = 32 x - trunc(32 x); rows of x < 0 are
    derived from those of x > 0 (c0, c2 negated); ``which``: fit only these rows (the others stay 0)."""
    n = TANH_HALF_ROWS
    rows = np.zeros((TANH_ROWS, 4), dtype=np.float32)
    for r in (range(TANH_ROWS) if which is None else which):
        i = abs(r - n)
        if i == 0:
            rows[r] = _tanh_odd_row()
            continue
        c = _lawson_cubic(lambda t: np.tanh((i + t) / TANH_SCALE), 0.0, 1.0)
        x = _segment_x(i, TANH_SCALE)
        p = _nudge([np.float32(v) for v in c], _segment_t(x, TANH_SCALE), np.tanh(x.astype(np.float64)))
        rows[r] = p if r > n else [-p[0], p[1], -p[2], p[3]]
    return rows


def _sigmoid64(v):
    return 1.0 / (1.0 + np.exp(-v))


def sigmoid_table_rows(which=None) -> np.ndarray:
    """(2 * SIGMOID_HALF_ROWS + 1, 4) float32: row i + 255 is the cubic in t = 16 x - trunc(16 x);
    ``which``: fit only these rows (each on its own; the others stay 0)."""
    n = SIGMOID_HALF_ROWS
    rows = np.zeros((2 * n + 1, 4), dtype=np.float32)
    for i in (range(-n, n + 1) if which is None else [r - n for r in which]):
        lo, hi = (-1.0 if i <= 0 else 0.0), (1.0 if i >= 0 else 0.0)
        c = _lawson_cubic(lambda t: _sigmoid64((i + t) / SIGMOID_SCALE), lo, hi)
        x = _segment_x(i, SIGMOID_SCALE)
        rows[i + n] = _nudge([np.float32(v) for v in c], _segment_t(x, SIGMOID_SCALE), _sigmoid64(x.astype(np.float64)))
    return rows


def _c_float(v) -> str:
    s = f"{float(v):.9g}"
    return (s if any(ch in s for ch in ".en") else s + ".0") + "f"


def activation_tables_c(tanh_rows=None, sigmoid_rows=None) -> str:
    """The C text of both tables, as pasted into tilt_math.c between its GENERATED markers."""
    tanh_rows = tanh_table_rows() if tanh_rows is None else tanh_rows
    sigmoid_rows = sigmoid_table_rows() if sigmoid_rows is None else sigmoid_rows
    out = [f"const float tilt_tanh_rows_[2 * TILT_TANH_HALF_ROWS_ + 1][4] = {{"]
    out += [f"    {{{', '.join(_c_float(v) for v in row)}}}," for row in tanh_rows]
    # the same rows times 32 (exact: a power of two): 32 tanh(x), the fast LSTM's cell input scaled
    out += ["};", "", "const float tilt_tanh32_rows_[2 * TILT_TANH_HALF_ROWS_ + 1][4] = {"]
    out += [f"    {{{', '.join(_c_float(np.float32(32.0) * v) for v in row)}}}," for row in tanh_rows]
    out += ["};", "", "const float tilt_sigmoid_rows_[2 * TILT_SIGMOID_HALF_ROWS_ + 1][4] = {"]
    out += [f"    {{{', '.join(_c_float(v) for v in row)}}}," for row in sigmoid_rows]
    out += ["};"]
    return "\n".join(out) + "\n"


def tables_in_source(text: str) -> tuple[np.ndarray, np.ndarray]:
    """(tanh rows, sigmoid rows) parsed back from tilt_math.c."""
    def floats(block: str) -> np.ndarray:
        vals = re.findall(r"[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?f", block)
        return np.array([np.float32(v[:-1]) for v in vals], dtype=np.float32).reshape(-1, 4)
    t = text.split("tilt_tanh_rows_[2 * TILT_TANH_HALF_ROWS_ + 1][4] = {", 1)[1].split("};", 1)[0]
    s = text.split("tilt_sigmoid_rows_[2 * TILT_SIGMOID_HALF_ROWS_ + 1][4] = {", 1)[1].split("};", 1)[0]
    return floats(t), floats(s)


# ---- accuracy (shared with math_bench) ------------------------------------------------------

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
