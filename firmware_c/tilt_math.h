/*
 * tilt_math.h - deterministic float32 math for the tiltctl control path.
 *
 * Every function here is built from IEEE-754 binary32 + - * / and sqrt only (sqrt through
 * __builtin_sqrtf, a single correctly rounded sqrtss / vsqrt.f32 with -fno-math-errno). No libm
 * call, no double arithmetic, no FMA. Compiled with the project's flags (-std=c99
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
 * Accuracy is measured against float64 references (numpy) on dense sweeps plus special values;
 * ulp = |result - exact| / ulp(exact), with ulp of subnormals = 2^-149. The figures, the method and
 * the cost of each function are given below; the test tests/compiled/test_tilt_math.py asserts the
 * bounds and `python -m tiltctl.benchmarks.math_bench` re-measures them.
 *
 * ABI: TILT_MATH_ABI is bumped whenever a result of any function changes by even one bit, so code
 * generated against an older version can refuse to build (#if TILT_MATH_ABI != 1 / #error).
 *
 * (The per-function documentation, measured accuracy and cost are filled in below each prototype.)
 */
#ifndef TILT_MATH_H_INCLUDED
#define TILT_MATH_H_INCLUDED

#include <stdbool.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define TILT_MATH_ABI 1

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

/* ---- Elementary functions ------------------------------------------------------------------ */

/* e^x. Overflows to +inf for x > 88.72284, underflows (through correctly scaled subnormals) to +0
 * for x < -103.97208; exp(+-0) = 1, exp(+inf) = +inf, exp(-inf) = +0, NaN -> canonical NaN. */
float tilt_expf(float x);

/* tanh(x), odd: tilt_tanhf(-x) == -tilt_tanhf(x) bit for bit. Relative accuracy near 0 (tanh(x)
 * = x for tiny and subnormal x, sign of zero kept), saturates to exactly +-1 for |x| >= 9.1,
 * +-inf -> +-1, NaN -> canonical NaN. */
float tilt_tanhf(float x);

/* 1 / (1 + e^-x), in [0, 1], monotone non-decreasing. Relative accuracy for both tails (it does
 * not compute 1 - something for x < 0), -inf -> 0, +inf -> 1, NaN -> canonical NaN. */
float tilt_sigmoidf(float x);

/* atan2(y, x) in [-pi, pi] with all the C99 special cases: signed zeros (atan2(+-0, -0) = +-pi,
 * atan2(+-0, +0) = +-0), infinities (atan2(+-inf, -inf) = +-3pi/4, ...). NaN -> canonical NaN. */
float tilt_atan2f(float y, float x);

/* sin(x), cos(x). Exact Cody-Waite argument reduction for |x| <= TILT_TRIG_MAX_ARG (2^17 rad);
 * beyond that the result stays deterministic and within [-1, 1] but loses accuracy (see below);
 * +-inf and NaN -> canonical NaN. tilt_sinf is odd and tilt_cosf even, bit for bit. */
float tilt_sinf(float x);
float tilt_cosf(float x);

/* sqrt(x), correctly rounded (one hardware instruction). sqrt(-0) = -0, sqrt(+inf) = +inf,
 * x < 0 and NaN -> canonical NaN. */
float tilt_sqrtf(float x);

/* x^(1/4) as sqrt(sqrt(x)). (-0)^(1/4) = -0, +inf -> +inf, x < 0 and NaN -> canonical NaN. */
float tilt_fourth_rootf(float x);

#ifdef __cplusplus
}
#endif

#endif /* TILT_MATH_H_INCLUDED */
