/*
 * tilt_traj.h — the on-board reference trajectory (hand-written, never templated).
 *
 * Per axis i of x_bar = [X Y Z phi theta psi] (tilt_traj_t in tilt_ctl_api.h):
 *   x_d,i      = offset_i + A_i sin(nu_i t + phase_i)
 *   x_d_dot,i  = A_i nu_i cos(nu_i t + phase_i)
 *   x_d_ddot,i = -A_i nu_i^2 sin(nu_i t + phase_i)
 * evaluated in float32 with tilt_sincosf (tilt_math.h: tilt_sinf's and tilt_cosf's bits, one argument
 * reduction), so every target (SIL on x86-64,
 * PIL on the Cortex-M4F) produces the same bits.
 *
 * Time is derived from the step counter, never accumulated (an accumulated t += dt drifts and its
 * rounding depends on the history):
 *   t   = (float)step * dt          one conversion (exact for step < 2^24, i.e. 4.6 h at 1 kHz)
 *                                   and one correctly rounded multiply
 *   arg = nu_i * t + phase_i        two correctly rounded operations, in this order (no FMA:
 *                                   the project builds with -ffp-contract=off / -std=c99)
 * The float32 time has a relative error <= 2^-24, so at t = 60 s the phase error of the fastest
 * paper axis (nu = 0.5 rad/s) is ~2e-6 rad: MIL (float64 numpy) and SIL agree to that tolerance,
 * SIL and PIL agree bit for bit. tilt_sinf/tilt_cosf reduce exactly for |arg| <= TILT_TRIG_MAX_ARG.
 */
#ifndef TILT_TRAJ_H_INCLUDED
#define TILT_TRAJ_H_INCLUDED

#include <stdbool.h>
#include <stdint.h>

#include "tilt_ctl_api.h"

#ifdef __cplusplus
extern "C" {
#endif

#define TILT_TRAJ_ABI 1
#define TILT_TRAJ_NAXES 6
#define TILT_TRAJ_NREF 18   /* [x_d (6), x_d_dot (6), x_d_ddot (6)] */

/* The step's time t = (float)step * dt (s). */
float tilt_traj_time(uint32_t step, float dt);

/* ref = [x_d, x_d_dot, x_d_ddot] at step `step` of period dt. Cost: 6 tilt_sincosf
 * + 30 multiplies/adds. Non-finite trajectory values give non-finite ref entries (the controller
 * rejects those). */
void tilt_traj_eval(const tilt_traj_t *traj, uint32_t step, float dt, float ref[TILT_TRAJ_NREF]);

/* True if traj is not NULL, every field is finite and every frequency is >= 0. (Long flights,
 * where nu * t leaves TILT_TRIG_MAX_ARG, lose accuracy but never determinism: not checked.) */
bool tilt_traj_valid(const tilt_traj_t *traj);

#ifdef __cplusplus
}
#endif
#endif /* TILT_TRAJ_H_INCLUDED */
