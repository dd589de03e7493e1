/*
 * tilt_traj.c — on-board reference trajectory. API and numerics: see tilt_traj.h.
 */
#include "tilt_traj.h"

#include "tilt_math.h"

#if TILT_MATH_ABI != 1
#error "tilt_traj.c was written against TILT_MATH_ABI 1"
#endif
#if TILT_RUNTIME_ABI != 3
#error "tilt_traj.c was written against TILT_RUNTIME_ABI 3"
#endif

float tilt_traj_time(const uint32_t step, const float dt)
{
    /* Intentional: the conversion rounds for step >= 2^24 (documented in the header). */
    return (float)step * dt;
}

void tilt_traj_eval(const tilt_traj_t *const traj, const uint32_t step, const float dt,
                    float ref[TILT_TRAJ_NREF])
{
    const float t = tilt_traj_time(step, dt);
    for (int32_t i = 0; i < TILT_TRAJ_NAXES; ++i) {
        const float amp = traj->amplitude[i];
        const float nu = traj->frequency[i];
        const float arg = nu * t + traj->phase[i];
        float sn;
        float cs;
        tilt_sincosf(arg, &sn, &cs);   /* tilt_sinf's and tilt_cosf's bits, one reduction */
        ref[i] = traj->offset[i] + amp * sn;
        ref[TILT_TRAJ_NAXES + i] = (amp * nu) * cs;
        ref[2 * TILT_TRAJ_NAXES + i] = -((amp * nu) * nu) * sn;
    }
}

bool tilt_traj_valid(const tilt_traj_t *const traj)
{
    if (traj == NULL) {
        return false;
    }
    for (int32_t i = 0; i < TILT_TRAJ_NAXES; ++i) {
        if (!tilt_isfinitef(traj->amplitude[i]) || !tilt_isfinitef(traj->frequency[i])
            || !tilt_isfinitef(traj->phase[i]) || !tilt_isfinitef(traj->offset[i])
            || traj->frequency[i] < 0.0f) {
            return false;
        }
    }
    return true;
}
