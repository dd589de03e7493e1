/*
 * tilt_ctl_api.h — the contract between the generated controller and everything that calls it
 * (the firmware's control loop, the in-process SIL library, the tests). Hand-written, never templated.
 *
 * firmware_c/tilt_ctl.c implements it once for every controller (the status rules); the struct
 * tilt_ctl_t (all memory the controller needs: trajectory, optional model state) is defined in
 * firmware_c/tilt_ctl.h; what depends on the trained model is generated into the controller folder
 * (`tiltctl export`). No function allocates, recurses or reads a clock.
 */
#ifndef TILT_CTL_API_H_INCLUDED
#define TILT_CTL_API_H_INCLUDED

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Bump when any type or function below changes; generated code checks it with #error.
 * 2: tilt_ctl_sizeof declared here (every controller has always had to export it).
 * 3: the validity envelope's statuses TILT_OUTSIDE_ENVELOPE and TILT_OUTSIDE_ENVELOPE_SAFE. */
#define TILT_RUNTIME_ABI 3

/* Negative: the safe output was given. Positive: a command was computed, with a flag. */
typedef int32_t tilt_status_t;
#define TILT_OK              0   /* command computed */
#define TILT_SATURATED       1   /* command computed, a rotor speed clipped to w_max */
#define TILT_OUTSIDE_ENVELOPE 2  /* command computed, but the state is outside the nets' training
                                    envelope (export --outside fly); takes precedence over saturated */
#define TILT_REJECTED_INPUT (-1) /* input NaN/inf or outside the input range: safe output given */
#define TILT_SINGULAR       (-2) /* G G^T not positive definite enough: safe output given */
#define TILT_BAD_ARGUMENT   (-3) /* NULL pointer or invalid trajectory/dt */
#define TILT_OUTSIDE_ENVELOPE_SAFE (-4) /* state outside the nets' training envelope (export --outside
                                           safe): safe output given */

/* Reference trajectory, per axis i of x_bar = [X Y Z phi theta psi] (metres, radians, rad/s):
 *   x_d,i(t) = offset_i + amplitude_i * sin(frequency_i * t + phase_i)
 * Derivatives are analytic. Generated on board by the same C at every level (SIL, host, M4F). */
typedef struct {
    float amplitude[6];
    float frequency[6];
    float phase[6];
    float offset[6];
} tilt_traj_t;

/* One control step's input: the step counter k (time t = k * dt) and the measured x_bar, x_bar_dot. */
typedef struct {
    uint32_t step;
    float x[6];
    float x_dot[6];
} tilt_ctl_in_t;

/* One control step's output: rotor speeds (rad/s, 0..w_max), hedral angles (rad), sliding surface. */
typedef struct {
    float w[4];
    float beta[4];
    float s[6];
} tilt_ctl_out_t;

struct tilt_ctl_s;                 /* defined by the generated tilt_ctl.h */
typedef struct tilt_ctl_s tilt_ctl_t;

/* Store the trajectory and the control period dt (s, > 0); reset any network state. */
tilt_status_t tilt_ctl_init(tilt_ctl_t *ctl, const tilt_traj_t *traj, float dt);
/* Reset network state (stateful LSTM h, c) without changing the trajectory. */
void tilt_ctl_reset(tilt_ctl_t *ctl);
/* One control step. Always writes a finite command into *out (the safe output on error). */
tilt_status_t tilt_ctl_step(tilt_ctl_t *ctl, const tilt_ctl_in_t *in, tilt_ctl_out_t *out);
/* The controller's safe command (level hover thrust, zero tilt), used on errors and by the failsafe. */
void tilt_ctl_safe_output(tilt_ctl_out_t *out);
/* sizeof(tilt_ctl_t): for callers that see only this header (the firmware's TILT_TRAJ_ACK, the SIL
 * that allocates the struct itself). */
size_t tilt_ctl_sizeof(void);

#ifdef __cplusplus
}
#endif
#endif /* TILT_CTL_API_H_INCLUDED */
