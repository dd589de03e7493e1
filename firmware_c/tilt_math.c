/*
 * tilt_math.c - deterministic float32 math. API, accuracy and cost: see tilt_math.h.
 *
 * Rationale notes only here. Every operation is a single IEEE binary32 + - * / or sqrt whose
 * result is fixed by the standard, so the only ways results could differ between targets are
 * (a) contraction into FMA, (b) excess precision, (c) libm, (d) NaN encodings, (e) out-of-range
 * float->int conversions (UB in C; x86 gives INT_MIN, ARM saturates). (a)-(b) are refused at
 * compile time below, (c) is never used, (d) is avoided by returning one canonical NaN, and (e) by
 * converting only values that were range-checked first.
 */
#include "tilt_math.h"

#include <float.h>

/* Contraction must be off. gcc ignores (and warns about) the standard pragma but turns
 * contraction off itself in ISO modes (-std=c99/c11) and with -ffp-contract=off, which the
 * project passes everywhere; clang contracts by default even in ISO modes, so tell it here. */
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#endif

#if defined(__FAST_MATH__)
#error "tilt_math.c must not be built with -ffast-math (results would no longer be reproducible)"
#endif
#if defined(__GNUC__) && !defined(__NO_MATH_ERRNO__)
#error "build tilt_math.c with -fno-math-errno, otherwise __builtin_sqrtf may call libm's sqrtf"
#endif
#if (FLT_EVAL_METHOD != 0) && !defined(TILT_MATH_ALLOW_EXCESS_PRECISION)
#error "float expressions are evaluated in excess precision (x87?): use -msse2 -mfpmath=sse"
#endif

/* The table kernels hand rare arguments to tilt_tanhf/tilt_sigmoidf: keep those out of line (a
 * call on the edge path, not a copy of their code in each table kernel). */
#if defined(__GNUC__)
#define TILT_NOINLINE_ __attribute__((noinline))
#else
#define TILT_NOINLINE_
#endif

/* C99 has no _Static_assert: a negative array size stops the build instead. */
typedef char tilt_math_float_is_binary32_[(sizeof(float) == 4u && FLT_MANT_DIG == 24) ? 1 : -1];

/* ---- Declarations internal to this file ---------------------------------------------------- */
static inline float tilt_exp_reduced_(float x, int32_t* n);
static inline float tilt_pow2i_(int32_t n);
static inline float tilt_expf_inline_(float x);
static inline void tilt_sub_tracked_(float* r, float p, float* lo, bool first);
static inline float tilt_sin_poly_(float r, float lo, float z);
static inline float tilt_cos_poly_(float r, float lo, float z);
static inline int32_t tilt_trig_reduce_(float ax, float* r, float* lo);
static inline float tilt_sincos_core_(float ax, uint32_t quadrant_offset, uint32_t sign);
static float tilt_atan2_special_(uint32_t uy, uint32_t ux);

/* ---- exp ------------------------------------------------------------------------------------ */

/* ln 2 split Cody-Waite style: LN2_HI has 9 significant bits, so n * LN2_HI is exact for
 * |n| <= 2^15 and x - n * LN2_HI is exact (Sterbenz); LN2_LO carries the next 24 bits. */
#define TILT_LOG2E_F 1.44269502e+00f
#define TILT_LN2_HI_F 6.93359375e-01f
#define TILT_LN2_LO_F -2.12194442e-04f

/* Reduce x = n ln2 + r, |r| <= ~0.3466, and return e^r (in [0.707, 1.415]).
 * Requires |x| <= 128 so that every step is in range. */
static inline float tilt_exp_reduced_(const float x, int32_t* const n)
{
    /* floor(x log2e + 0.5) via truncation of a positive number (C's float->int conversion
     * truncates whatever the rounding mode, on both targets); the +256 keeps it positive. */
    const int32_t k = (int32_t)(x * TILT_LOG2E_F + 256.5f) - 256;
    const float kf = (float)k;
    const float r = (x - kf * TILT_LN2_HI_F) - kf * TILT_LN2_LO_F;
    const float z = r * r;
    /* (e^r - 1 - r) / r^2 on |r| <= 0.3471 by a degree-4 polynomial fitted here for minimax
     * relative error of e^r (Lawson iteration; 4.3e-9 = 0.07 ulp with these float coefficients).
     * (Cephes' degree-5 P, degree 7 overall, is more accurate than a float result can use.) */
    const float p = ((((1.38143893e-3f * r + 8.36881716e-3f) * r + 4.16683964e-2f) * r
                      + 1.66665196e-1f) * r + 4.99999940e-1f);
    *n = k;
    return (p * z + r) + 1.0f;
}

/* 2^n as a float, exact, for -126 <= n <= 127. */
static inline float tilt_pow2i_(const int32_t n)
{
    return tilt_bits_to_float((uint32_t)(n + 127) << 23);
}

static inline float tilt_expf_inline_(const float x)
{
    const uint32_t ax = tilt_float_to_bits(x) & 0x7FFFFFFFu;
    int32_t n;
    if (ax < 0x42AE0000u) { /* |x| < 87: n in [-126, 126], 2^n is a normal float */
        const float y = tilt_exp_reduced_(x, &n);
        /* One rounding: exact when the result is normal, correctly rounded when subnormal. */
        return y * tilt_pow2i_(n);
    }
    if (ax > 0x7F800000u) {
        return tilt_nanf();
    }
    {
        /* Clamping keeps n in [-150, 128]; the scaling below then overflows to +inf
         * (x > 88.72284) or underflows to +0 (x < -103.97208) on its own. */
        const float xc = tilt_clampf(x, -104.0f, 89.0f);
        const float y = tilt_exp_reduced_(xc, &n);
        const int32_t n1 = n / 2;
        const int32_t n2 = n - n1;
        /* y * 2^n1 is exact (normal, n1 >= -75), the second product rounds once. */
        return (y * tilt_pow2i_(n1)) * tilt_pow2i_(n2);
    }
}

float tilt_expf(const float x)
{
    return tilt_expf_inline_(x);
}

/* ---- tanh, sigmoid -------------------------------------------------------------------------- */

TILT_NOINLINE_ float tilt_tanhf(const float x)
{
    const uint32_t ux = tilt_float_to_bits(x);
    const uint32_t sign = ux & 0x80000000u;
    const uint32_t abits = ux & 0x7FFFFFFFu;
    const float ax = tilt_bits_to_float(abits);
    float t;
    if (abits < 0x3F200000u) { /* |x| < 0.625: odd polynomial, no cancellation near 0 */
        const float z = ax * ax;
        /* Cephes tanhf minimax coefficients: tanh(x) = x + x^3 P(x^2). */
        const float p = ((((-5.70498872745e-3f * z + 2.06390887954e-2f) * z - 5.37397155531e-2f) * z
                          + 1.33314422036e-1f) * z - 3.33332819422e-1f);
        t = (p * z) * ax + ax;
    } else if (abits < 0x41119999u) { /* |x| < 9.1 */
        int32_t n;
        /* 2|x| < 18.2, so the plain scaling is in range. 1 - 2/(e^2x + 1) loses at most about
         * one bit to cancellation at |x| = 0.625 and none as |x| grows. */
        const float e = tilt_exp_reduced_(ax + ax, &n) * tilt_pow2i_(n);
        t = 1.0f - 2.0f / (e + 1.0f);
    } else if (abits <= 0x7F800000u) {
        /* 1 - tanh(9.1) < 2^-25: the rounded result is 1 exactly, so saturating is invisible. */
        t = 1.0f;
    } else {
        return tilt_nanf();
    }
    /* Sign restored by bit: tanh(-x) == -tanh(x) exactly, including -0. */
    return tilt_bits_to_float(tilt_float_to_bits(t) | sign);
}

TILT_NOINLINE_ float tilt_sigmoidf(const float x)
{
    const uint32_t ux = tilt_float_to_bits(x);
    if ((ux & 0x7FFFFFFFu) > 0x7F800000u) {
        return tilt_nanf();
    }
    {
        /* 1 / (1 + e^-x) directly, for both signs: a chain of correctly rounded monotone steps
         * (exp is monotone), so the result is monotone by construction. (t / (1 + t) with
         * t = e^x is not: the rounding of 1 + t makes it dip by an ulp here and there.) The
         * lower tail keeps relative accuracy: e^-x is large there, not 1 - something. Once
         * e^-x >= 2^100 (x < -69.3), 1 + e^-x rounds to e^-x and would overflow below x = -88.7,
         * so s = e^x instead, which keeps the subnormal tail. */
        const float e = tilt_expf_inline_(-x);
        return (e < 0x1p100f) ? (1.0f / (1.0f + e)) : tilt_expf_inline_(x);
    }
}

/* ---- table kernels: tanh and sigmoid by one cubic per segment -------------------------------- */

/* One float32 cubic per segment of width 1/S, fmaf(fmaf(fmaf(c3, t, c2), t, c1), t, c0) (three
 * fused multiply-adds, one rounding each), t = S x - trunc(S x) exact, so every result is one table
 * row and three roundings: no exp, no division. The rows are fitted by codegen/activation_tables.py
 * (minimax relative error, then each row's coefficients nudged by a few ulp against the exact fmaf
 * arithmetic; every operation IEEE-defined, so the same rows on any CPU) into tilt_math_tables.inc
 * (`python -m codegen.activation_tables --write`); tests/compiled/test_tilt_math.py refits every
 * row and demands the file's bytes.
 *   tanh:    S = 32 on |x| < 9, row i + 287: the rows of x < 0 are those of -x with c0 and c2 negated,
 *            so tilt_tanhf_table(-x) == -tilt_tanhf_table(x) bit for bit; the middle row (|x| < 1/32)
 *            is odd, c0 = -0 (a zero t gives x's zero: -0 + -0 = -0, +0 + -0 = +0) and c2 = 0, fitted
 *            for relative accuracy (tiny and subnormal x included). |x| >= 9, inf and NaN: tilt_tanhf's
 *            results (+-1 at once from 9.010914 on).
 *   sigmoid: S = 16 on |x| < 16, row i + 255. |x| >= 16, inf and NaN go to tilt_sigmoidf (its relative
 *            accuracy in the tails, its special values; 1 at once from 16.635532 on). */
/* The constants (TILT_TANH_*, TILT_SIGMOID_*) and the kernels' bodies are in tilt_math.h, inline. */
/* The rows: generated by codegen/activation_tables.py into tilt_math_tables.inc, never edited. */
#include "tilt_math_tables.inc"

/* the tables cover their ranges: 32 * 9 = 287 + 1 and 16 * 16 = 255 + 1 segments per sign */
typedef char tilt_tanh_rows_cover_the_range_[((TILT_TANH_HALF_ROWS_ + 1) == 32 * 9) ? 1 : -1];
typedef char tilt_sigmoid_rows_cover_the_range_[((TILT_SIGMOID_HALF_ROWS_ + 1) == 16 * 16) ? 1 : -1];

float tilt_tanhf_table(const float x)
{
    return tilt_tanhf_table_inline(x);
}

float tilt_sigmoidf_table(const float x)
{
    return tilt_sigmoidf_table_inline(x);
}

/* ---- atan2 ---------------------------------------------------------------------------------- */

/* Octant constants K (hi + lo parts) and the sign s of the polynomial term, so that
 * atan2 = K + s * atan(t) with |t| <= tan(pi/8). Index: swap*4 + xneg*2 + big. */
static const float tilt_atan2_k_hi_[8] = {
    0.0f, 7.85398185e-01f, 3.14159274e+00f, 2.35619450e+00f,
    1.57079637e+00f, 7.85398185e-01f, 1.57079637e+00f, 2.35619450e+00f,
};
static const float tilt_atan2_k_lo_[8] = {
    0.0f, -2.18556941e-08f, -8.74227766e-08f, -5.96244032e-09f,
    -4.37113883e-08f, -2.18556941e-08f, -4.37113883e-08f, -5.96244032e-09f,
};

/* C99 Annex F atan2 for the inputs the main path does not take: a zero, an infinity or a NaN. */
static float tilt_atan2_special_(const uint32_t uy, const uint32_t ux)
{
    const uint32_t axb = ux & 0x7FFFFFFFu;
    const uint32_t ayb = uy & 0x7FFFFFFFu;
    const bool xneg = (ux & 0x80000000u) != 0u;
    float r;
    if (axb > 0x7F800000u || ayb > 0x7F800000u) {
        return tilt_nanf();
    }
    if (ayb == 0u) {
        r = xneg ? tilt_atan2_k_hi_[2] : 0.0f; /* +-0 or +-pi, also for x = +-0 and +-inf */
    } else if (ayb == 0x7F800000u) {
        r = (axb == 0x7F800000u) ? (xneg ? tilt_atan2_k_hi_[3] : tilt_atan2_k_hi_[1])
                                 : tilt_atan2_k_hi_[4];
    } else if (axb == 0u) {
        r = tilt_atan2_k_hi_[4]; /* +-pi/2 */
    } else {
        r = xneg ? tilt_atan2_k_hi_[2] : 0.0f; /* x = +-inf, y finite */
    }
    return tilt_bits_to_float(tilt_float_to_bits(r) | (uy & 0x80000000u));
}

float tilt_atan2f(const float y, const float x)
{
    const uint32_t ux = tilt_float_to_bits(x);
    const uint32_t uy = tilt_float_to_bits(y);
    const uint32_t axb = ux & 0x7FFFFFFFu;
    const uint32_t ayb = uy & 0x7FFFFFFFu;
    /* (b - 1) wraps for 0: one unsigned compare each sends zeros, infinities and NaNs aside. */
    if ((axb - 1u) >= 0x7F7FFFFFu || (ayb - 1u) >= 0x7F7FFFFFu) {
        return tilt_atan2_special_(uy, ux);
    }
    {
        /* Integer compare of the magnitudes is the float compare for non-NaN values. */
        const uint32_t swap = (ayb > axb) ? 1u : 0u;
        const uint32_t xneg = ux >> 31;
        float mx = tilt_bits_to_float((swap != 0u) ? ayb : axb);
        float mn = tilt_bits_to_float((swap != 0u) ? axb : ayb);
        /* 0 < mn <= mx, both finite. Exact power-of-two rescaling: tiny pairs by 2^100 so that
         * neither the octant test nor (mn - mx) / (mn + mx) sees subnormal rounding, huge pairs by
         * 1/4 so that mn + mx cannot overflow (a subnormal mn then rounds, but mn/mx underflows
         * to 0 anyway). */
        if (mx < 0x1p-100f) {
            mx *= 0x1p100f;
            mn *= 0x1p100f;
        } else if (mx > 1.0e38f) {
            mx *= 0.25f;
            mn *= 0.25f;
        }
        {
            /* mn/mx > tan(pi/8), tested as mn * (1 + sqrt 2) > mx. Above it, atan(mn/mx) =
             * pi/4 + atan((mn - mx) / (mn + mx)): one rounded division, not mn/mx first. */
            const uint32_t big = (mn * 2.41421356f > mx) ? 1u : 0u;
            const float t = (big != 0u) ? ((mn - mx) / (mn + mx)) : (mn / mx);
            const float z = t * t;
            /* Cephes atanf minimax polynomial on [-tan(pi/8), tan(pi/8)]. */
            const float p = (((8.05374449538e-2f * z - 1.38776856032e-1f) * z + 1.99777106478e-1f) * z
                             - 3.33329491539e-1f) * z * t + t;
            const uint32_t idx = (swap << 2) | (xneg << 1) | big;
            const float ps = ((swap ^ xneg) != 0u) ? -p : p;
            /* Add the low part first so the octant constant costs a single rounding. */
            const float r = tilt_atan2_k_hi_[idx] + (tilt_atan2_k_lo_[idx] + ps);
            return tilt_bits_to_float(tilt_float_to_bits(r) | (uy & 0x80000000u));
        }
    }
}

/* ---- sin, cos ------------------------------------------------------------------------------- */

/* Cody-Waite splits of pi/2, in hex so the values are exact. The leading pieces have few enough
 * significant bits that n * Ci is exact, and they stop at 2^-24, so ax - n C1 - n C2 - ... is exact
 * (the result is a multiple of 2^-24 below 1 in magnitude; also checked by brute force against
 * float64 on every 7th float below 6400 and every 3rd float in [6400, 2^17]). The remaining
 * pieces are subtracted with their rounding errors tracked (Fast2Sum) in lo, and the polynomials
 * take r + lo. Even the float nearest a multiple of pi/2 (|r| = 8.4e-9 at 505.796) stays < 1 ulp.
 * Near path (|x| < 6400, n < 2^12): 12 + 7 bits exact, then 9 bits + a float (residual 8e-20).
 * Far path (|x| <= 2^17, n < 2^17): 3 x 7 bits exact, then 7 + 7 bits + a float (residual 2e-21). */
#define TILT_2_OVER_PI_F 0x1.45f306p-1f
#define TILT_PIO2_A1_F 0x1.922p+0f
#define TILT_PIO2_A2_F -0x1.2cp-18f
#define TILT_PIO2_A3_F 0x1.11p-26f
#define TILT_PIO2_A4_F 0x1.68c234p-39f
#define TILT_PIO2_B1_F 0x1.94p+0f
#define TILT_PIO2_B2_F -0x1.ep-8f
#define TILT_PIO2_B3_F -0x1.2cp-18f
#define TILT_PIO2_B4_F 0x1.1p-26f
#define TILT_PIO2_B5_F 0x1.0cp-34f
#define TILT_PIO2_B6_F -0x1.73dcb4p-43f

/* r -= p, accumulating the rounding error of the subtraction into *lo (Fast2Sum: exact when
 * |r| >= |p|, and when |r| < |p| the subtraction itself is exact, so the error term is 0). */
static inline void tilt_sub_tracked_(float* const r, const float p, float* const lo,
                                     const bool first)
{
    const float s = *r - p;
    const float e = (*r - s) - p;
    *lo = first ? e : (*lo + e); /* (not 0 + e: gcc may not fold that, because of -0) */
    *r = s;
}

/* sin(r + lo) and cos(r + lo) for |r| <= ~pi/4, |lo| <= ~2 ulp(r): Cephes sinf / cosf minimax
 * polynomials in r, plus the first-order term of lo (lo cos r ~ lo (1 - r^2/2), -lo sin r ~ -lo r). */
static inline float tilt_sin_poly_(const float r, const float lo, const float z)
{
    const float p = ((-1.9515295891e-4f * z + 8.3321608736e-3f) * z - 1.6666654611e-1f) * z * r;
    return r + (p + (lo - (0.5f * z) * lo));
}

static inline float tilt_cos_poly_(const float r, const float lo, const float z)
{
    const float p = (((2.443315711809948e-5f * z - 1.388731625493765e-3f) * z + 4.166664568298827e-2f)
                     * z) * z;
    return ((p - 0.5f * z) - r * lo) + 1.0f;
}

/* n = round(ax 2/pi) and ax - n pi/2 = r + lo; 0 <= ax <= TILT_TRIG_MAX_ARG. */
static inline int32_t tilt_trig_reduce_(const float ax, float* const r, float* const lo)
{
    /* ax >= 0, so truncation is floor: n = round-half-up(ax * 2/pi) <= 83444. Any n within one
     * of the nearest works: the polynomials stay accurate slightly beyond pi/4. */
    const int32_t n = (int32_t)(ax * TILT_2_OVER_PI_F + 0.5f);
    const float nf = (float)n;
    if (ax < 6400.0f) {
        *r = (ax - nf * TILT_PIO2_A1_F) - nf * TILT_PIO2_A2_F; /* exact */
        tilt_sub_tracked_(r, nf * TILT_PIO2_A3_F, lo, true);
        tilt_sub_tracked_(r, nf * TILT_PIO2_A4_F, lo, false);
    } else {
        *r = ((ax - nf * TILT_PIO2_B1_F) - nf * TILT_PIO2_B2_F) - nf * TILT_PIO2_B3_F; /* exact */
        tilt_sub_tracked_(r, nf * TILT_PIO2_B4_F, lo, true);
        tilt_sub_tracked_(r, nf * TILT_PIO2_B5_F, lo, false);
        tilt_sub_tracked_(r, nf * TILT_PIO2_B6_F, lo, false);
    }
    return n;
}

/* sin(ax + quadrant_offset * pi/2), sign bit xored with `sign`; 0 <= ax <= TILT_TRIG_MAX_ARG. */
static inline float tilt_sincos_core_(const float ax, const uint32_t quadrant_offset,
                                      const uint32_t sign)
{
    float r;
    float lo;
    const int32_t n = tilt_trig_reduce_(ax, &r, &lo);
    {
        const float z = r * r;
        const uint32_t q = ((uint32_t)n + quadrant_offset) & 3u;
        const float v = ((q & 1u) != 0u) ? tilt_cos_poly_(r, lo, z) : tilt_sin_poly_(r, lo, z);
        return tilt_bits_to_float(tilt_float_to_bits(v) ^ (((q & 2u) << 30) ^ sign));
    }
}

float tilt_sinf(const float x)
{
    const uint32_t ux = tilt_float_to_bits(x);
    const uint32_t abits = ux & 0x7FFFFFFFu;
    if (abits > 0x48000000u) { /* |x| > 2^17, inf, NaN */
        return tilt_nanf();
    }
    return tilt_sincos_core_(tilt_bits_to_float(abits), 0u, ux & 0x80000000u);
}

float tilt_cosf(const float x)
{
    const uint32_t abits = tilt_float_to_bits(x) & 0x7FFFFFFFu;
    if (abits > 0x48000000u) {
        return tilt_nanf();
    }
    return tilt_sincos_core_(tilt_bits_to_float(abits), 1u, 0u);
}

/* The reduction of tilt_sincos_core_ once and both polynomials: the same bits as tilt_sinf(x) and
 * tilt_cosf(x) (same operations in the same order), for about the price of one. */
void tilt_sincosf(const float x, float* const s, float* const c)
{
    const uint32_t ux = tilt_float_to_bits(x);
    const uint32_t abits = ux & 0x7FFFFFFFu;
    if (abits > 0x48000000u) { /* |x| > 2^17, inf, NaN */
        *s = tilt_nanf();
        *c = tilt_nanf();
        return;
    }
    {
        float r;
        float lo;
        const int32_t n = tilt_trig_reduce_(tilt_bits_to_float(abits), &r, &lo);
        {
            const float z = r * r;
            const float ps = tilt_sin_poly_(r, lo, z);
            const float pc = tilt_cos_poly_(r, lo, z);
            const uint32_t qs = (uint32_t)n & 3u;
            const uint32_t qc = ((uint32_t)n + 1u) & 3u;
            const float vs = ((qs & 1u) != 0u) ? pc : ps;
            const float vc = ((qc & 1u) != 0u) ? pc : ps;
            *s = tilt_bits_to_float(tilt_float_to_bits(vs) ^ (((qs & 2u) << 30) ^ (ux & 0x80000000u)));
            *c = tilt_bits_to_float(tilt_float_to_bits(vc) ^ ((qc & 2u) << 30));
        }
    }
}

/* ---- roots ---------------------------------------------------------------------------------- */

float tilt_sqrtf(const float x)
{
    /* x86 returns a negative default NaN for sqrt(-1), ARM a positive one: canonicalise.
     * !(x >= 0) is true for x < 0 and NaN, false for -0 (sqrt(-0) = -0). */
    if (!(x >= 0.0f)) {
        return tilt_nanf();
    }
    return __builtin_sqrtf(x);
}

float tilt_fourth_rootf(const float x)
{
    if (!(x >= 0.0f)) {
        return tilt_nanf();
    }
    /* The inner rounding (relative <= 2^-24) is halved by the outer sqrt, then one more
     * rounding: < 1.5 ulp in theory, 0.85 ulp measured. */
    return __builtin_sqrtf(__builtin_sqrtf(x));
}
