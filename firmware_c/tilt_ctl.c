/*
 * tilt_ctl.c — tilt_ctl_api.h for every generated controller: the status rules (hand-written).
 *
 * tilt_ctl_step applies tiltctl.control.smc.SMC.command's rules in the same order, so that the C and
 * the Python design give the same status on every input:
 *   1. ref = tilt_traj_eval(trajectory, step, dt), generated on board;
 *      valid = x, x_dot, ref all finite and every |x_i|, |x_dot_i| within the input range (theta's
 *      limit is the Euler envelope); when not valid, x, x_dot and ref are replaced by zeros (as the
 *      Python does), so that a stateful model still advances exactly as the Python one does;
 *   2. a, G from the model (tilt_ctl_model_affine); valid &= the model's output is finite; inside =
 *      every checked net input within its training range (the validity envelope; always true for a
 *      model without one);
 *   3. not valid -> TILT_REJECTED_INPUT and the safe output (the law is not evaluated: its result
 *      would be discarded); outside the envelope with the "safe" policy (TILT_CTL_OUTSIDE_SAFE) ->
 *      TILT_OUTSIDE_ENVELOPE_SAFE and the safe output, likewise;
 *   4. the law; status = saturated if its saturated flag is set, else ok;
 *   5. the pivot below TILT_CTL_PIVOT_MIN (or NaN), or a command w/beta or s not finite -> singular;
 *   6. status < 0 -> the safe output (TILT_CTL_W_HOVER on every rotor, beta = 0, s = 0);
 *   7. outside the envelope with the "fly" policy -> TILT_OUTSIDE_ENVELOPE (over ok and saturated).
 * Every path writes a finite command into *out. The controller state beta_hat (the slew-aware
 * allocation's servo estimate) advances once per step whatever the verdict, as the Python's does: to
 * the law's beta_next when its command is given, else by the servo rule towards the safe zero tilt.
 */
#include "tilt_ctl.h"

#include <stdbool.h>

#include "tilt_math.h"
#include "tilt_smc_law.h"

#if TILT_RUNTIME_ABI != 3
#error "tilt_ctl.c implements TILT_RUNTIME_ABI 3 of tilt_ctl_api.h"
#endif
#if defined(__FAST_MATH__)
#error "never build the control path with -ffast-math"
#endif

/* C99 static assertions: a negative array size stops the build. */
typedef char tilt_ctl_float32_[(sizeof(float) == 4u) ? 1 : -1];
typedef char tilt_ctl_traj_nref_[(TILT_TRAJ_NREF == TILT_SMC_LAW_REF_NUMEL) ? 1 : -1];
typedef char tilt_ctl_law_a_[(TILT_SMC_LAW_A_NUMEL == 6) ? 1 : -1];
typedef char tilt_ctl_law_g_[(TILT_SMC_LAW_G_NUMEL == 48) ? 1 : -1];
typedef char tilt_ctl_law_w_[((TILT_SMC_LAW_W_NUMEL == 4) && (TILT_SMC_LAW_BETA_NUMEL == 4)) ? 1 : -1];
typedef char tilt_ctl_law_s_[(TILT_SMC_LAW_S_NUMEL == 6) ? 1 : -1];
typedef char tilt_ctl_law_state_[((TILT_SMC_LAW_BETA_HAT_NUMEL == 4) && (TILT_SMC_LAW_BETA_NEXT_NUMEL == 4)
                                  && (TILT_SMC_LAW_DT_NUMEL == 1)) ? 1 : -1];

/* ---- Declarations internal to this file ---- */
static bool tilt_ctl_all_finite_(const float* const v, const int32_t n);
static tilt_ctl_model_state_t* tilt_ctl_model_state_(tilt_ctl_t* const ctl);
static void tilt_ctl_servo_to_safe_(tilt_ctl_t* const ctl);

/* Without branches (half the cost of a short-circuit loop): the exponent field plus one carries
 * into bit 31 exactly when it is all ones (inf, NaN). */
static bool tilt_ctl_all_finite_(const float* const v, const int32_t n)
{
    uint32_t carry = 0u;
    for (int32_t i = 0; i < n; ++i) {
        carry |= (tilt_float_to_bits(v[i]) & 0x7F800000u) + 0x00800000u;
    }
    return (carry & 0x80000000u) == 0u;
}

static tilt_ctl_model_state_t* tilt_ctl_model_state_(tilt_ctl_t* const ctl)
{
#if TILT_CTL_MODEL_STATEFUL
    return &ctl->model;
#else
    (void)ctl;
    return NULL;       /* a stateless model has no state (and ignores the pointer) */
#endif
}

/* beta_hat after a step that gave the safe output (zero tilt): the servo rule of
 * tiltctl.control.smc.servo_advance, beta_hat + clip(0 - beta_hat, +-slew dt); unlimited: 0. */
static void tilt_ctl_servo_to_safe_(tilt_ctl_t* const ctl)
{
#if TILT_CTL_SLEW_LIMITED
    const float reach = TILT_CTL_SLEW_RAD_S * ctl->dt;
    for (int32_t n = 0; n < 4; ++n) {
        ctl->beta_hat[n] = ctl->beta_hat[n] + tilt_fminf(tilt_fmaxf(0.0f - ctl->beta_hat[n], -reach), reach);
    }
#else
    for (int32_t n = 0; n < 4; ++n) {
        ctl->beta_hat[n] = 0.0f;
    }
#endif
}

size_t tilt_ctl_sizeof(void)
{
    return sizeof(tilt_ctl_t);
}

void tilt_ctl_safe_output(tilt_ctl_out_t* const out)
{
    if (out == NULL) {
        return;
    }
    for (int32_t n = 0; n < 4; ++n) {
        out->w[n] = TILT_CTL_W_HOVER;
        out->beta[n] = 0.0f;
    }
    for (int32_t i = 0; i < 6; ++i) {
        out->s[i] = 0.0f;
    }
}

void tilt_ctl_reset(tilt_ctl_t* const ctl)
{
    if (ctl == NULL) {
        return;
    }
    tilt_ctl_model_reset(tilt_ctl_model_state_(ctl));
    for (int32_t n = 0; n < 4; ++n) {
        ctl->beta_hat[n] = TILT_CTL_INITIAL_BETA;
    }
}

tilt_status_t tilt_ctl_init(tilt_ctl_t* const ctl, const tilt_traj_t* const traj, const float dt)
{
    if ((ctl == NULL) || !tilt_traj_valid(traj) || !tilt_isfinitef(dt) || !(dt > 0.0f)) {
        if (ctl != NULL) {
            ctl->magic = 0u;
        }
        return TILT_BAD_ARGUMENT;
    }
    ctl->traj = *traj;
    ctl->dt = dt;
    ctl->magic = TILT_CTL_MAGIC;
    tilt_ctl_reset(ctl);
    return TILT_OK;
}

tilt_status_t tilt_ctl_step(tilt_ctl_t* const ctl, const tilt_ctl_in_t* const in, tilt_ctl_out_t* const out)
{
    float ref[TILT_TRAJ_NREF];
    float x[6];
    float x_dot[6];
    float a[6];
    float g[48];
    float w[4];
    float beta[4];
    float s[6];
    float beta_next[4];
    float pivot = 0.0f;
    float saturated = 0.0f;
    bool valid;
    bool inside = true;
    tilt_status_t status;
    static const float x_limits[6] = TILT_CTL_X_LIMITS;
    static const float xdot_limits[6] = TILT_CTL_XDOT_LIMITS;
    if (out == NULL) {
        return TILT_BAD_ARGUMENT;
    }
    if ((ctl == NULL) || (in == NULL) || (ctl->magic != TILT_CTL_MAGIC)) {
        tilt_ctl_safe_output(out);
        return TILT_BAD_ARGUMENT;
    }
    /* 1. reference on board; input validation (finite x, x_dot, ref; within the input range) */
    tilt_traj_eval(&ctl->traj, in->step, ctl->dt, ref);
    valid = tilt_ctl_all_finite_(in->x, 6) && tilt_ctl_all_finite_(in->x_dot, 6)
            && tilt_ctl_all_finite_(ref, TILT_TRAJ_NREF);
    for (int32_t i = 0; i < 6; ++i) {   /* the input range (NaN fails every comparison) */
        valid = valid && (tilt_fabsf(in->x[i]) <= x_limits[i]) && (tilt_fabsf(in->x_dot[i]) <= xdot_limits[i]);
    }
    for (int32_t i = 0; i < 6; ++i) {   /* rejected rows are evaluated at zero, as in Python */
        x[i] = valid ? in->x[i] : 0.0f;
        x_dot[i] = valid ? in->x_dot[i] : 0.0f;
    }
    if (!valid) {
        for (int32_t i = 0; i < TILT_TRAJ_NREF; ++i) {
            ref[i] = 0.0f;
        }
    }
    /* 2. a, G from the model (a stateful one advances whatever the verdict) */
    valid = tilt_ctl_model_affine(tilt_ctl_model_state_(ctl), x, x_dot, a, g, &inside) && valid;
    /* 3. rejected (or outside the envelope under the safe policy): the safe output */
    if (!valid) {
        tilt_ctl_safe_output(out);
        tilt_ctl_servo_to_safe_(ctl);
        return TILT_REJECTED_INPUT;
    }
#if TILT_CTL_OUTSIDE_SAFE
    if (!inside) {
        tilt_ctl_safe_output(out);
        tilt_ctl_servo_to_safe_(ctl);
        return TILT_OUTSIDE_ENVELOPE_SAFE;
    }
#endif
    /* 4. the law (from beta_hat); saturated / ok */
    tilt_smc_law(x, x_dot, ref, a, g, ctl->beta_hat, &ctl->dt, w, beta, s, &pivot, &saturated, beta_next);
    status = (saturated > 0.0f) ? TILT_SATURATED : TILT_OK;
    /* 5. singular: pivot too small (or NaN), or a non-finite command */
    if (!(pivot >= TILT_CTL_PIVOT_MIN) || !tilt_ctl_all_finite_(w, 4) || !tilt_ctl_all_finite_(beta, 4)
        || !tilt_ctl_all_finite_(s, 6)) {
        status = TILT_SINGULAR;
    }
    /* 6. unsafe -> the safe output */
    if (status < 0) {
        tilt_ctl_safe_output(out);
        tilt_ctl_servo_to_safe_(ctl);
        return status;
    }
    for (int32_t n = 0; n < 4; ++n) {
        out->w[n] = w[n];
        out->beta[n] = beta[n];
        ctl->beta_hat[n] = beta_next[n];
    }
    for (int32_t i = 0; i < 6; ++i) {
        out->s[i] = s[i];
    }
    /* 7. outside the envelope, flying on: flagged */
    return inside ? status : TILT_OUTSIDE_ENVELOPE;
}
