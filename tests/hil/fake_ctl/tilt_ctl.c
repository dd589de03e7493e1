/* Fake controller: see tilt_ctl.h. */
#include "tilt_ctl.h"

#include <string.h>

static float poly_sin(float u);
static float poly_cos(float u);
static int is_finite(float v);

/* A polynomial stand-in for sin on a folded argument: only + - *, deterministic everywhere. */
static float poly_sin(const float u)
{
    /* fold by a fake period of 6; |u| is bounded first so the int conversion is defined */
    const float b = (u > 1.0e6f || u < -1.0e6f) ? 0.0f : u;
    const float v = b - 6.0f * (float)(int32_t)(b * 0.16666667f);
    const float v2 = v * v;
    return v * (1.0f - v2 * (0.16666667f - v2 * 0.008333334f));
}

static float poly_cos(const float u)
{
    /* fold by a fake period of 6; |u| is bounded first so the int conversion is defined */
    const float b = (u > 1.0e6f || u < -1.0e6f) ? 0.0f : u;
    const float v = b - 6.0f * (float)(int32_t)(b * 0.16666667f);
    const float v2 = v * v;
    return 1.0f - v2 * (0.5f - v2 * 0.041666668f);
}

static int is_finite(const float v)
{
    uint32_t b;
    memcpy(&b, &v, sizeof(b));
    return ((b >> 23) & 0xFFu) != 0xFFu;
}

size_t tilt_ctl_sizeof(void)
{
    return sizeof(tilt_ctl_t);
}

tilt_status_t tilt_ctl_init(tilt_ctl_t *const ctl, const tilt_traj_t *const traj, const float dt)
{
    if (ctl == NULL || traj == NULL || !(dt > 0.0f) || !is_finite(dt)) {
        return TILT_BAD_ARGUMENT;
    }
    ctl->traj = *traj;
    ctl->dt = dt;
    tilt_ctl_reset(ctl);
    return TILT_OK;
}

void tilt_ctl_reset(tilt_ctl_t *const ctl)
{
    if (ctl == NULL) {
        return;
    }
    for (int i = 0; i < 4; i++) {
        ctl->acc[i] = 0.0f;
    }
    ctl->steps = 0u;
}

void tilt_ctl_safe_output(tilt_ctl_out_t *const out)
{
    for (int i = 0; i < 4; i++) {
        out->w[i] = 639.5f;
        out->beta[i] = 0.0f;
    }
    for (int i = 0; i < 6; i++) {
        out->s[i] = 0.0f;
    }
}

tilt_status_t tilt_ctl_step(tilt_ctl_t *const ctl, const tilt_ctl_in_t *const in, tilt_ctl_out_t *const out)
{
    if (ctl == NULL || in == NULL || out == NULL) {
        if (out != NULL) {
            tilt_ctl_safe_output(out);
        }
        return TILT_BAD_ARGUMENT;
    }
    for (int i = 0; i < 6; i++) {
        if (!is_finite(in->x[i]) || !is_finite(in->x_dot[i])) {
            tilt_ctl_safe_output(out);
            return TILT_REJECTED_INPUT;
        }
    }
    const float t = (float)in->step * ctl->dt;
    float e_sum = 0.0f;
    for (int i = 0; i < 6; i++) {
        const float arg = ctl->traj.frequency[i] * t + ctl->traj.phase[i];
        const float xd = ctl->traj.offset[i] + ctl->traj.amplitude[i] * poly_sin(arg);
        const float xd_dot = ctl->traj.amplitude[i] * ctl->traj.frequency[i] * poly_cos(arg);
        const float e = in->x[i] - xd;
        const float e_dot = in->x_dot[i] - xd_dot;
        out->s[i] = e_dot + 2.5f * e;
        e_sum = e_sum + out->s[i] * out->s[i];
    }
    tilt_status_t st = TILT_OK;
    for (int i = 0; i < 4; i++) {
        const float s0 = out->s[i];
        const float s1 = out->s[i + 1];
        const float s2 = out->s[(i + 2) % 6];
        ctl->acc[i] = ctl->acc[i] * 0.999f + s0 * ctl->dt;
        float w = 600.0f + 40.0f * s0 - 15.0f * s1 * s2 + 3.0f * ctl->acc[i] + 0.5f * e_sum;
        if (w > 1000.0f) {
            w = 1000.0f;
            st = TILT_SATURATED;
        } else if (w < 0.0f) {
            w = 0.0f;
            st = TILT_SATURATED;
        } else {
            /* within range */
        }
        out->w[i] = w;
        out->beta[i] = 0.1f * s1 - 0.03f * s0 * s2 + 0.01f * ctl->acc[i];
    }
    ctl->steps++;
    return st;
}
