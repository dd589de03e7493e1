/*
 * tilt_math.h - deterministic float32 math for the tiltctl control path.
 *
 * Every function here is built from IEEE-754 binary32 + - * / and sqrt only (sqrt through
 * __builtin_sqrtf, a single correctly rounded sqrtss / vsqrt.f32 with -fno-math-errno), and the
 * table kernels' explicit fmaf (exactly rounded: VFMA.F32, vfmadd, or libm's fmaf on an x86-64
 * build without -mfma, the one libm call). No double arithmetic, no implicit FMA. Compiled with the
 * project's flags (-std=c99
 * -ffp-contract=off -fno-math-errno, never -ffast-math) every result is bit-for-bit identical on
 * x86-64 (SSE) and on the Cortex-M4F (FPv4-SP), NaN results included.
 *
 * Floating-point environment assumed (the reset defaults on both targets; nothing in tiltctl
 * changes them):
 *   - round to nearest, ties to even (MXCSR.RC = 0, FPSCR.RMode = 0);
 *   - IEEE subnormals: no flush-to-zero (MXCSR FTZ/DAZ = 0, FPSCR.FZ = 0);
 *   - NaN propagation is not relied upon: every NaN these functions return is the canonical quiet
 *     NaN 0x7FC00000 (TILT_NAN_BITS), because x86 and ARM produce differently signed default NaNs.
 * Float -> int conversions use C's truncation (cvttss2si / vcvt.s32.f32, which ignore the
 * rounding mode) and are only applied to values proven to be in int32_t range.
 *
 * Accuracy is measured against float64 references (numpy) on dense sweeps plus special values
 * (1e6-point linspace + 1e6 random points per range, tiny/subnormal arguments, and for sin/cos
 * every float nearest k*pi/2 up to the range limit); ulp = |result - exact| / ulp(exact), with
 * ulp of subnormals = 2^-149. Cost = instructions per call, net of the call/loop overhead, over
 * the "cost inputs" of the table below: host x86-64 gcc 12 -O2 counted by valgrind callgrind,
 * Cortex-M4F arm-none-eabi-gcc 12 -O2 counted exactly by qemu-system-arm -icount. The tests
 * (tests/compiled/test_tilt_math.py) assert the ulp bounds, the special values below, bitwise
 * identity of gcc, clang and the M4F under QEMU, and cost ceilings; re-measure with
 *     .venv/bin/python -m tiltctl.benchmarks.math_bench
 *
 * Methods
 *   tilt_expf      n = floor(x/ln2 + 1/2) by truncation; Cody-Waite r = x - n ln2 (ln2 split into
 *                  a 9-bit head, so n*head is exact, and a float tail); degree-6 minimax
 *                  polynomial 1 + r + r^2 P4(r) on |r| <= ln2/2 (fitted for this file, 0.07 ulp
 *                  approximation error); times 2^n built from bits (in two exact
 *                  steps for subnormal and near-overflow results, so those round once too).
 *   tilt_tanhf     |x| < 0.625: x + x^3 P(x^2) (Cephes; relative accuracy down to subnormals);
 *                  0.625 <= |x| < 9.1: 1 - 2/(e^{2|x|} + 1); beyond: 1. Sign restored by bit.
 *   tilt_sigmoidf  1/(1 + e^-x) for both signs (monotone by construction; never 1 - s, so the
 *                  lower tail keeps relative accuracy); e^x once e^-x >= 2^100 (x < -69.3).
 *   tilt_sinf/cosf n = round(|x| 2/pi); r = |x| - n pi/2 with an exact Cody-Waite head and a tail
 *                  whose rounding errors are tracked (Fast2Sum) in lo; Cephes sin (degree 7) and
 *                  cos (degree 8) polynomials in r plus the first-order terms in lo; quadrant
 *                  from n & 3, sign by bit.
 *   tilt_atan2f    octant from |y| vs |x| and mn/mx vs tan(pi/8); t = mn/mx or
 *                  (mn - mx)/(mn + mx); Cephes degree-9 odd polynomial; plus the octant constant
 *                  as hi + lo; exact 2^100 / 2^-2 rescaling of tiny / huge pairs.
 *   tilt_sqrtf     __builtin_sqrtf (one sqrtss / vsqrt.f32); tilt_fourth_rootf: sqrt(sqrt(x)).
 *   tilt_sincosf   tilt_sinf's and tilt_cosf's operations, the reduction done once: the same bits.
 *   tilt_tanhf_table, tilt_sigmoidf_table: one float32 cubic per segment as three fmaf, t exact (see
 *                  tilt_math.c): tanh on 1/32-wide segments of |x| < 9 (575 rows, 9,200 bytes; odd by
 *                  construction, the middle row fitted for relative accuracy down to the subnormals),
 *                  sigmoid on 1/16-wide segments of |x| < 16 (511 rows, 8,176 bytes); other arguments
 *                  go to tilt_tanhf / tilt_sigmoidf, so special values, tails and NaN handling are theirs.
 *                  fmaf (C99, exactly rounded) is VFMA.F32 on the M4F and the FMA instruction with -mfma,
 *                  a libm call on an x86-64 build without it: the same bits. The *_table16/32 variants
 *                  take the argument already scaled (the fast LSTM kernel's gates); tilt_tanh32_rows_
 *                  (the rows times 32, 9,200 bytes) gives 32 tanh for its cell.
 *
 * Measured (math_bench; glibc / newlib called from the same drivers in parentheses)
 *   function        max ulp  sweep                          host (glibc)  M4F (newlib)  cost inputs
 *   tilt_expf        0.99    every float in [-104, 89]         35  (28)      39  (68)    [-10, 10]
 *   tilt_tanhf       1.33    every float (|x| < 9.2)           44 (113)      52 (104)    [-5, 5]
 *   tilt_sigmoidf    2.48    every float in [-110, 20]         48  (37)      54  (75)    [-10, 10]
 *   tilt_sinf        1.26    |x| <= 2^17 + nearest k*pi/2      58  (58)      57 (1341)   [-1000, 1000]
 *   tilt_cosf        1.22    |x| <= 2^17 + nearest k*pi/2      57  (58)      55 (1402)   [-1000, 1000]
 *   tilt_atan2f      2.17    radius 1e-30..1e30, subnormals    59 (130)      72 (106)    [-10, 10]^2
 *   tilt_sqrtf       0.50    all positive floats                3             3
 *   tilt_fourth_rootf 0.85   all positive floats                4             3
 *   tilt_tanhf_table 1.380   every float, |x| < 9.2          16 (-mfma)     15           [-5, 5]
 *   tilt_sigmoidf_table 1.069 sweeps, |x| < 16 (2.48 with   16 (-mfma)     14           [-10, 10]
 *                            tilt_sigmoidf's tails, every float in [-110, 20])
 *     (beyond those ranges: tilt_tanhf's / tilt_sigmoidf's figures.) Host without -mfma: 39 each
 *     (three libm fmaf calls). Revision 5's table kernels (Horner without FMA, tanh on 1/32 of a
 *     binade): 1.003 and 1.084 ulp, 21 and 20 M4F instructions. Odd (tanh) on every float; not
 *     monotone (steps back by an ulp at some segment boundaries, as revision 5's).
 *   (glibc sigmoid = 1/(1+expf(-x)); glibc's expf is table-driven in double, hence cheaper.)
 *   Max absolute errors: sin/cos 7.5e-8, tanh 7.9e-8, sigmoid 8.9e-8, atan2 1.8e-7 rad.
 *   "every float": exhaustive run (math_bench --exhaustive), which also found exp, tanh and
 *   sigmoid monotone and tanh odd on every input; the other rows are the sweeps of the tests
 *   (exhaustive sin/cos/fourth-root runs were not completed).
 *
 * Versions: TILT_MATH_ABI changes when a signature or a documented behaviour (range, special
 * value, accuracy bound) changes: generated code checks it (#if TILT_MATH_ABI != 1 / #error).
 * TILT_MATH_REVISION changes whenever any result changes by even one bit: anything that stores
 * golden bit patterns (self-test vectors, HIL logs) should record it and compare on load.
 * Revision 2: sin/cos tail tracking (2.3 -> 1.26 ulp). Revision 3: degree-6 exp polynomial
 * (exp, tanh for |x| >= 0.625 and sigmoid change by <= 1 ulp; 2-3 instructions fewer each).
 * Revision 4: sigmoid as 1/(1 + e^-x) for both signs (monotone by construction; t/(1+t) was not).
 * Revision 5: adds tilt_tanhf_table, tilt_sigmoidf_table and tilt_sincosf (no earlier result
 * changed). Revision 6: the table kernels as fmaf cubics on uniform segments (their results change;
 * no other function's), and their prescaled variants (issue 14). Revision 7: the table kernels'
 * rows refitted by a portable fit (codegen/activation_tables.py; their results change by an ulp or
 * so in a few segments, no other function's).
 */
#ifndef TILT_MATH_H_INCLUDED
#define TILT_MATH_H_INCLUDED

#include <stdbool.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define TILT_MATH_ABI 1
#define TILT_MATH_REVISION 7

/* Bit pattern of the only NaN the tilt_ functions return (positive quiet NaN). */
#define TILT_NAN_BITS 0x7FC00000u

/* Largest |x| for which tilt_sinf/tilt_cosf reduce the argument accurately (see below). */
#define TILT_TRIG_MAX_ARG 131072.0f

/* ---- Bit-level helpers (no FP arithmetic, so no rounding and no FP exceptions) -------------- */

/* Type punning through a union: defined in C99 (TC3, 6.5.2.3 footnote 82) and supported by gcc
 * and clang in C++ as well. Intentional deviation (MISRA 19.2): a union is the one portable way
 * to reinterpret the bits without memcpy. */
typedef union {
    float f;
    uint32_t u;
} tilt_f32_bits_t;

static inline uint32_t tilt_float_to_bits(const float x)
{
    tilt_f32_bits_t b;
    b.f = x;
    return b.u;
}

static inline float tilt_bits_to_float(const uint32_t u)
{
    tilt_f32_bits_t b;
    b.u = u;
    return b.f;
}

/* The canonical quiet NaN (0x7FC00000). */
static inline float tilt_nanf(void)
{
    return tilt_bits_to_float(TILT_NAN_BITS);
}

/* |x| by clearing the sign bit: exact for every input, NaN included. */
static inline float tilt_fabsf(const float x)
{
    return tilt_bits_to_float(tilt_float_to_bits(x) & 0x7FFFFFFFu);
}

/* |mag| with the sign bit of sgn (like C99 copysignf). */
static inline float tilt_copysignf(const float mag, const float sgn)
{
    return tilt_bits_to_float((tilt_float_to_bits(mag) & 0x7FFFFFFFu)
                              | (tilt_float_to_bits(sgn) & 0x80000000u));
}

static inline bool tilt_isnanf(const float x)
{
    return (tilt_float_to_bits(x) & 0x7FFFFFFFu) > 0x7F800000u;
}

static inline bool tilt_isinff(const float x)
{
    return (tilt_float_to_bits(x) & 0x7FFFFFFFu) == 0x7F800000u;
}

/* True for zero, subnormal and normal numbers; false for +-inf and NaN. */
static inline bool tilt_isfinitef(const float x)
{
    return (tilt_float_to_bits(x) & 0x7FFFFFFFu) < 0x7F800000u;
}

/* Clamp x to [lo, hi] (requires lo <= hi). A NaN x is returned unchanged: check with
 * tilt_isfinitef where that matters. -0 and +0 are both inside [0, hi]. */
static inline float tilt_clampf(const float x, const float lo, const float hi)
{
    return (x < lo) ? lo : ((x > hi) ? hi : x);
}

/* x * x, one rounding (the generated law's CasADi sq). */
static inline float tilt_sqf(const float x)
{
    return x * x;
}

/* C99 fminf / fmaxf semantics without libm: a NaN operand gives the other operand (as std::fmin /
 * std::fmax in CasADi's float64 evaluation of the same law); otherwise the smaller / larger, and for
 * equal operands (two zeros of either sign included) the first one. */
static inline float tilt_fminf(const float x, const float y)
{
    if (tilt_isnanf(x)) {
        return y;
    }
    if (tilt_isnanf(y)) {
        return x;
    }
    return (y < x) ? y : x;
}

static inline float tilt_fmaxf(const float x, const float y)
{
    if (tilt_isnanf(x)) {
        return y;
    }
    if (tilt_isnanf(y)) {
        return x;
    }
    return (y > x) ? y : x;
}

/* ---- Elementary functions ------------------------------------------------------------------ */

/* e^x. Overflows to +inf for x > 88.72284, underflows (through correctly scaled subnormals) to +0
 * for x < -103.97208; exp(+-0) = 1, exp(+inf) = +inf, exp(-inf) = +0, NaN -> canonical NaN. */
float tilt_expf(float x);

/* tanh(x), odd: tilt_tanhf(-x) == -tilt_tanhf(x) bit for bit, monotone non-decreasing. Relative
 * accuracy near 0 (tanh(x) = x for tiny and subnormal x, sign of zero kept); exactly +-1 from
 * |x| = 9.0109 on (the correctly rounded value; no exp is evaluated for |x| >= 9.1);
 * +-inf -> +-1, NaN -> canonical NaN. */
float tilt_tanhf(float x);

/* 1 / (1 + e^-x), in [0, 1], monotone non-decreasing (checked on every float). Relative accuracy
 * for both tails (it never computes 1 - something), subnormal results down to x = -103.97;
 * sigmoid(+-0) = 0.5, -inf -> 0, +inf -> 1, NaN -> canonical NaN. */
float tilt_sigmoidf(float x);

/* tanh(x) and 1 / (1 + e^-x) from a table of cubics (see tilt_math.c): cheaper than tilt_tanhf and
 * tilt_sigmoidf (no exp, no division on |x| < 9 and |x| < 16), same special values (they hand tiny,
 * large, infinite and NaN arguments to them or return x), accuracy in the table below. tilt_tanhf_table
 * is odd bit for bit. Flash: 15,488 + 8,176 bytes of table. */
float tilt_tanhf_table(float x);
float tilt_sigmoidf_table(float x);

/* The same two kernels inline (tilt_tanhf_table and tilt_sigmoidf_table are these: the same
 * operations, so the same bits), for the generated nets' hot loops (codegen kernel "fast"), where
 * a call costs about a quarter of the kernel. The rows are in tilt_math.c. Each kernel: i = trunc(S x)
 * (defined: |S x| < S lim), t = S x - i (exact), one row of four floats, three fmaf. */
#define TILT_TANH_SCALE_ 32.0f
#define TILT_TANH_HALF_ROWS_ 287         /* |x| < 9: trunc(32 x) in [-287, 287] */
#define TILT_TANH_LIM_BITS_ 0x41100000u  /* 9.0 */
#define TILT_SIGMOID_SCALE_ 16.0f
#define TILT_SIGMOID_HALF_ROWS_ 255      /* |x| < 16: trunc(16 x) in [-255, 255] */
#define TILT_SIGMOID_LIM_BITS_ 0x41800000u /* 16.0 */
/* From these arguments on, tilt_tanhf returns +-1 and tilt_sigmoidf 1 (found on every float): the
 * table kernels return it at once. */
#define TILT_TANH_ONE_BITS_ 0x41102CB4u    /* 9.010914 */
#define TILT_SIGMOID_ONE_BITS_ 0x41851592u /* 16.635532 */
extern const float tilt_tanh_rows_[2 * TILT_TANH_HALF_ROWS_ + 1][4];
extern const float tilt_tanh32_rows_[2 * TILT_TANH_HALF_ROWS_ + 1][4];   /* the same times 32, exactly */
extern const float tilt_sigmoid_rows_[2 * TILT_SIGMOID_HALF_ROWS_ + 1][4];

/* One row's four floats: on the M4F one VLDM into four caller-saved registers (s0..s3 for sigmoid,
 * s4..s7 for tanh, so that a sigmoid times a tanh, as in an LSTM cell, needs no register move; four
 * VLDRs otherwise), elsewhere plain loads: the same values either way. */
#if defined(__GNUC__) && defined(__arm__) && defined(__ARM_FP)
#define TILT_ROW_LOAD_(p, c0, c1, c2, c3, r0, r1, r2, r3, list)                                    \
    register float c0 __asm__(r0);                                                                 \
    register float c1 __asm__(r1);                                                                 \
    register float c2 __asm__(r2);                                                                 \
    register float c3 __asm__(r3);                                                                 \
    __asm__("vldmia %4, {" list "}" : "=t"(c0), "=t"(c1), "=t"(c2), "=t"(c3)                       \
            : "r"(p), "m"(*(const float (*)[4])(p)))
#else
#define TILT_ROW_LOAD_(p, c0, c1, c2, c3, r0, r1, r2, r3, list)                                    \
    const float c0 = (p)[0];                                                                       \
    const float c1 = (p)[1];                                                                       \
    const float c2 = (p)[2];                                                                       \
    const float c3 = (p)[3]
#endif

/* fmaf(fmaf(fmaf(c3, t, c2), t, c1), t, c0) of row i of the tanh / sigmoid table (i may be negative:
 * the middle row is row 0). __builtin_fmaf is C99's fmaf, exactly rounded: VFMA.F32 on the M4F, the
 * FMA instruction (or libm's fmaf) on the host. */
static inline float tilt_tanh_cubic_(const int32_t i, const float t)
{
    const float* const mid = tilt_tanh_rows_[TILT_TANH_HALF_ROWS_];   /* this form: one add per index on the M4F */
    const float* const p = mid + 4 * i;
    TILT_ROW_LOAD_(p, c0, c1, c2, c3, "s4", "s5", "s6", "s7", "s4-s7");
    return __builtin_fmaf(__builtin_fmaf(__builtin_fmaf(c3, t, c2), t, c1), t, c0);
}

static inline float tilt_tanh32_cubic_(const int32_t i, const float t)   /* 32 times tilt_tanh_cubic_ */
{
    const float* const mid = tilt_tanh32_rows_[TILT_TANH_HALF_ROWS_];
    const float* const p = mid + 4 * i;
    TILT_ROW_LOAD_(p, c0, c1, c2, c3, "s4", "s5", "s6", "s7", "s4-s7");
    return __builtin_fmaf(__builtin_fmaf(__builtin_fmaf(c3, t, c2), t, c1), t, c0);
}

static inline float tilt_sigmoid_cubic_(const int32_t i, const float t)
{
    const float* const mid = tilt_sigmoid_rows_[TILT_SIGMOID_HALF_ROWS_];
    const float* const p = mid + 4 * i;
    TILT_ROW_LOAD_(p, c0, c1, c2, c3, "s0", "s1", "s2", "s3", "s0-s3");
    return __builtin_fmaf(__builtin_fmaf(__builtin_fmaf(c3, t, c2), t, c1), t, c0);
}

static inline float tilt_tanhf_table_inline(const float x)
{
    if (tilt_float_to_bits(__builtin_fabsf(x)) >= TILT_TANH_LIM_BITS_) { /* |x| >= 9, inf, NaN */
        /* saturated (a net's pre-activation often is): tilt_tanhf's +-1, without its branches */
        const uint32_t off = tilt_float_to_bits(__builtin_fabsf(x)) - TILT_TANH_ONE_BITS_;
        return (off <= (0x7F800000u - TILT_TANH_ONE_BITS_)) ? tilt_copysignf(1.0f, x) : tilt_tanhf(x);
    }
    {
        const float y = x * TILT_TANH_SCALE_;     /* exact */
        const int32_t i = (int32_t)y;             /* truncation, |y| < 288 */
        const float t = y - (float)i;             /* exact: i and y have the same sign and |i| <= |y| < |i| + 1 */
        return tilt_tanh_cubic_(i, t);
    }
}

static inline float tilt_sigmoidf_table_inline(const float x)
{
    if (tilt_float_to_bits(__builtin_fabsf(x)) >= TILT_SIGMOID_LIM_BITS_) { /* |x| >= 16, inf, NaN */
        /* x >= 16.635532 up to +inf: tilt_sigmoidf's 1, without its exp */
        const uint32_t off = tilt_float_to_bits(x) - TILT_SIGMOID_ONE_BITS_;
        return (off <= (0x7F800000u - TILT_SIGMOID_ONE_BITS_)) ? 1.0f : tilt_sigmoidf(x);
    }
    {
        const float y = x * TILT_SIGMOID_SCALE_;  /* exact */
        const int32_t i = (int32_t)y;             /* truncation, |y| < 256 */
        const float t = y - (float)i;             /* exact, as above */
        return tilt_sigmoid_cubic_(i, t);
    }
}

/* The same two kernels of an argument given already times the table's scale, y = 32 x (tanh) and
 * y = 16 x (sigmoid): the fast LSTM kernel folds the scale into its gate weights (a power of two, so
 * exactly). tilt_tanhf_table32_inline(32 x) == tilt_tanhf_table_inline(x) and
 * tilt_sigmoidf_table16_inline(16 x) == tilt_sigmoidf_table_inline(x) bit for bit for every x whose
 * scaled value is finite (tests/compiled/test_tilt_math.py). */
#define TILT_TANH_LIM32_BITS_ 0x43800000u    /* 256.0 = 32 * 8 (an ARM immediate; 8 <= |x| < 9 takes tilt_tanhf_table_inline's table path) */
#define TILT_SIGMOID_LIM16_BITS_ 0x43800000u /* 256.0 = 16 * 16 */
static inline float tilt_tanhf_table32_inline(const float y)
{
    if (tilt_float_to_bits(__builtin_fabsf(y)) >= TILT_TANH_LIM32_BITS_) { /* |y| >= 256, inf, NaN */
        return tilt_tanhf_table_inline(y * (1.0f / TILT_TANH_SCALE_));     /* exact */
    }
    {
        const int32_t i = (int32_t)y;             /* truncation, |y| < 256 */
        const float t = y - (float)i;             /* exact */
        return tilt_tanh_cubic_(i, t);
    }
}

/* 32 tanh(y / 32): the fast LSTM's c = i*g then comes scaled by 32, the argument
 * tilt_tanhf_table32_inline takes (the rows times 32: the same roundings scaled, so
 * tilt_tanhf_table32x32_inline(y) == 32 * tilt_tanhf_table32_inline(y) bit for bit unless a partial
 * result is subnormal, |y| < 2^-120 or so; tests/compiled/test_tilt_math.py). */
static inline float tilt_tanhf_table32x32_inline(const float y)
{
    if (tilt_float_to_bits(__builtin_fabsf(y)) >= TILT_TANH_LIM32_BITS_) { /* |y| >= 256, inf, NaN */
        return 32.0f * tilt_tanhf_table_inline(y * (1.0f / TILT_TANH_SCALE_));   /* exact */
    }
    {
        const int32_t i = (int32_t)y;             /* truncation, |y| < 256 */
        const float t = y - (float)i;             /* exact */
        return tilt_tanh32_cubic_(i, t);
    }
}

static inline float tilt_sigmoidf_table16_inline(const float y)
{
    if (tilt_float_to_bits(__builtin_fabsf(y)) >= TILT_SIGMOID_LIM16_BITS_) { /* |y| >= 256, inf, NaN */
        return tilt_sigmoidf_table_inline(y * (1.0f / TILT_SIGMOID_SCALE_));   /* exact; its |x| >= 16 path */
    }
    {
        const int32_t i = (int32_t)y;             /* truncation, |y| < 256 */
        const float t = y - (float)i;             /* exact */
        return tilt_sigmoid_cubic_(i, t);
    }
}

/* atan2(y, x) in [-pi, pi] with all the C99 special cases: signed zeros (atan2(+-0, -0) = +-pi,
 * atan2(+-0, +0) = +-0), infinities (atan2(+-inf, -inf) = +-3pi/4, ...). NaN -> canonical NaN. */
float tilt_atan2f(float y, float x);

/* sin(x), cos(x) in [-1, 1], for |x| <= TILT_TRIG_MAX_ARG (2^17 rad = 131072, about 36 hours of
 * a 1 rad/s phase): accurate argument reduction over the whole range (<= 1.26 ulp, also at the
 * floats nearest multiples of pi/2). |x| > TILT_TRIG_MAX_ARG, +-inf and NaN -> canonical NaN (no
 * silent garbage: a float that large has a spacing >= 1/64 rad, so its phase is meaningless
 * anyway; wrap phases before they grow). sin(+-0) = +-0, sin of a subnormal is itself, cos(0) = 1.
 * tilt_sinf is odd and tilt_cosf even, bit for bit. */
float tilt_sinf(float x);
float tilt_cosf(float x);

/* *s = tilt_sinf(x) and *c = tilt_cosf(x), bit for bit, with one argument reduction. */
void tilt_sincosf(float x, float* s, float* c);

/* sqrt(x), correctly rounded (one hardware instruction). sqrt(-0) = -0, sqrt(+inf) = +inf,
 * x < 0 and NaN -> canonical NaN. */
float tilt_sqrtf(float x);

/* x^(1/4) as sqrt(sqrt(x)), <= 0.85 ulp measured. (-0)^(1/4) = -0, +inf -> +inf, x < 0 and NaN ->
 * canonical NaN. */
float tilt_fourth_rootf(float x);

#ifdef __cplusplus
}
#endif

#endif /* TILT_MATH_H_INCLUDED */
