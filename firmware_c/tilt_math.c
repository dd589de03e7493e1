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

#if defined(__FAST_MATH__)
#error "tilt_math.c must not be built with -ffast-math (results would no longer be reproducible)"
#endif
#if defined(__GNUC__) && !defined(__NO_MATH_ERRNO__)
#error "build tilt_math.c with -fno-math-errno, otherwise __builtin_sqrtf may call libm's sqrtf"
#endif
#if (FLT_EVAL_METHOD != 0) && !defined(TILT_MATH_ALLOW_EXCESS_PRECISION)
#error "float expressions are evaluated in excess precision (x87?): use -msse2 -mfpmath=sse"
#endif

/* C99 has no _Static_assert: a negative array size stops the build instead. */
typedef char tilt_math_float_is_binary32_[(sizeof(float) == 4u && FLT_MANT_DIG == 24) ? 1 : -1];

/* ---- Declarations internal to this file ---------------------------------------------------- */
static inline float tilt_exp_reduced_(float x, int32_t* n);
static inline float tilt_pow2i_(int32_t n);
static inline float tilt_expf_inline_(float x);
static inline float tilt_sin_poly_(float r, float z);
static inline float tilt_cos_poly_(float z);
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
    /* Cephes expf minimax polynomial for (e^r - 1 - r) / r^2 on [-ln2/2, ln2/2]. */
    const float p = (((((1.9875691500e-4f * r + 1.3981999507e-3f) * r + 8.3334519073e-3f) * r
                       + 4.1665795894e-2f) * r + 1.6666665459e-1f) * r + 5.0000001201e-1f);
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

float tilt_tanhf(const float x)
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

float tilt_sigmoidf(const float x)
{
    const uint32_t ux = tilt_float_to_bits(x);
    if ((ux & 0x7FFFFFFFu) > 0x7F800000u) {
        return tilt_nanf();
    }
    {
        /* t = e^-|x| in (0, 1]: never overflows. For x < 0 use e^x / (1 + e^x) rather than
         * 1 - 1/(1 + e^-x), so the lower tail keeps full relative accuracy down to subnormals. */
        const float t = tilt_expf_inline_(-tilt_fabsf(x));
        const float d = 1.0f + t;
        return ((ux & 0x80000000u) != 0u) ? (t / d) : (1.0f / d);
    }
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
        uint32_t big;
        uint32_t idx;
        float t;
        float z;
        float p;
        float r;
        /* 0 < mn <= mx, both finite. Tiny pairs are scaled up exactly by 2^100 so that neither
         * the octant test nor the (mn - mx) / (mn + mx) form sees subnormal rounding. */
        if (mx < 0x1p-100f) {
            mx *= 0x1p100f;
            mn *= 0x1p100f;
        }
        /* mn/mx > tan(pi/8), tested as mn * (1 + sqrt 2) > mx: an overflow to inf (mn > 1.4e38)
         * still gives the right answer. */
        if (mn * 2.41421356f > mx) {
            /* atan(mn/mx) = pi/4 + atan((mn - mx) / (mn + mx)): one rounded division instead
             * of forming mn/mx first. Scale by an exact 1/4 where mn + mx could overflow. */
            if (mx > 1.0e38f) {
                mx *= 0.25f;
                mn *= 0.25f;
            }
            t = (mn - mx) / (mn + mx);
            big = 1u;
        } else {
            t = mn / mx;
            big = 0u;
        }
        z = t * t;
        /* Cephes atanf minimax polynomial on [-tan(pi/8), tan(pi/8)]. */
        p = (((8.05374449538e-2f * z - 1.38776856032e-1f) * z + 1.99777106478e-1f) * z
             - 3.33329491539e-1f) * z * t + t;
        idx = (swap << 2) | (xneg << 1) | big;
        if ((swap ^ xneg) != 0u) {
            p = -p;
        }
        /* Add the low part first so the octant constant costs a single rounding. */
        r = tilt_atan2_k_hi_[idx] + (tilt_atan2_k_lo_[idx] + p);
        return tilt_bits_to_float(tilt_float_to_bits(r) | (uy & 0x80000000u));
    }
}

/* ---- sin, cos ------------------------------------------------------------------------------- */

/* Cody-Waite splits of pi/2, in hex so the values are exact. Each short piece has few enough
 * significant bits that n * Ci is exact and every running subtraction is exact (the operands are
 * close and share a grain); only the last, full-precision piece rounds, and its product is so
 * small that even the float nearest a multiple of pi/2 (|r| = 8.4e-9 at 505.796) keeps < 1 ulp.
 * Near path (|x| < 6400, n < 2^12): three 12-bit pieces + one float, residual 2e-21.
 * Far path (|x| <= 2^17, n < 2^17): five 7-bit pieces + one float, residual 2e-21. */
#define TILT_2_OVER_PI_F 0x1.45f306p-1f
#define TILT_PIO2_A1_F 0x1.922p+0f
#define TILT_PIO2_A2_F -0x1.2aep-18f
#define TILT_PIO2_A3_F -0x1.deap-31f
#define TILT_PIO2_A4_F 0x1.184698p-44f
#define TILT_PIO2_B1_F 0x1.94p+0f
#define TILT_PIO2_B2_F -0x1.ep-8f
#define TILT_PIO2_B3_F -0x1.2cp-18f
#define TILT_PIO2_B4_F 0x1.1p-26f
#define TILT_PIO2_B5_F 0x1.0cp-34f
#define TILT_PIO2_B6_F -0x1.73dcb4p-43f

/* Cephes sinf / cosf minimax polynomials on [-pi/4, pi/4]. */
static inline float tilt_sin_poly_(const float r, const float z)
{
    return ((-1.9515295891e-4f * z + 8.3321608736e-3f) * z - 1.6666654611e-1f) * z * r + r;
}

static inline float tilt_cos_poly_(const float z)
{
    return (((2.443315711809948e-5f * z - 1.388731625493765e-3f) * z + 4.166664568298827e-2f) * z)
           * z - 0.5f * z + 1.0f;
}

/* sin(ax + quadrant_offset * pi/2), sign bit xored with `sign`; 0 <= ax <= TILT_TRIG_MAX_ARG. */
static inline float tilt_sincos_core_(const float ax, const uint32_t quadrant_offset,
                                      const uint32_t sign)
{
    /* ax >= 0, so truncation is floor: n = round-half-up(ax * 2/pi) <= 83444. Any n within one
     * of the nearest works: the polynomials stay accurate slightly beyond pi/4. */
    const int32_t n = (int32_t)(ax * TILT_2_OVER_PI_F + 0.5f);
    const float nf = (float)n;
    float r;
    if (ax < 6400.0f) {
        r = (((ax - nf * TILT_PIO2_A1_F) - nf * TILT_PIO2_A2_F) - nf * TILT_PIO2_A3_F)
            - nf * TILT_PIO2_A4_F;
    } else {
        r = (((((ax - nf * TILT_PIO2_B1_F) - nf * TILT_PIO2_B2_F) - nf * TILT_PIO2_B3_F)
              - nf * TILT_PIO2_B4_F) - nf * TILT_PIO2_B5_F) - nf * TILT_PIO2_B6_F;
    }
    {
        const float z = r * r;
        const uint32_t q = ((uint32_t)n + quadrant_offset) & 3u;
        const float v = ((q & 1u) != 0u) ? tilt_cos_poly_(z) : tilt_sin_poly_(r, z);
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
    /* The inner rounding (<= 0.5 ulp) is halved by the outer sqrt: total < 0.75 ulp. */
    return __builtin_sqrtf(__builtin_sqrtf(x));
}
