/*
 * rate_loop.h — a worked integration of the tiltctl controller library (tiltctl::tilt_ctl) into a
 * flight stack's fixed-rate control task, the way a PX4 module's Run() or an ArduPilot vehicle's
 * fast loop would call it. The board (board.h) supplies the estimator's state and takes the outputs.
 */
#ifndef RATE_LOOP_H_INCLUDED
#define RATE_LOOP_H_INCLUDED

#include <stdint.h>

#include "tilt_ctl_api.h"

#define RATE_LOOP_HZ 1000u                 /* the controller is designed and exported for dt = 1 ms */
#define RATE_LOOP_DT (1.0f / (float)RATE_LOOP_HZ)
#define RATE_LOOP_MAX_BAD_STEPS 50u        /* consecutive safe-output steps (50 ms) before the failsafe */

/* What a flight stack's estimator publishes, in its own frames (PX4 vehicle_local_position and
 * vehicle_attitude, ArduPilot's EKF): NED world, FRD body, ZYX Euler angles of FRD -> NED. The Euler
 * angle rates are the estimator's (from the body rates through W^-1), not the gyro's body rates. */
typedef struct {
    float pos_ned[3];        /* m */
    float vel_ned[3];        /* m/s */
    float euler[3];          /* roll, pitch, yaw (rad) */
    float euler_rate[3];     /* their time derivatives (rad/s) */
} estimator_state_t;

/* What the task sends to the ESCs and the tilt servos. */
typedef struct {
    float w[4];              /* rotor speed commands (rad/s) */
    float beta[4];           /* tilt servo commands (rad) */
} actuator_cmd_t;

typedef struct {
    uint32_t step;           /* control steps since arming: t = step * dt on the reference */
    uint32_t bad_steps;      /* consecutive steps that gave the safe output */
    uint32_t saturated;      /* steps with a rotor speed clipped (command still valid) */
    uint32_t outside_envelope; /* steps outside the nets' training envelope (flown, or the safe output) */
    int failsafe;            /* 1: the task stopped flying the trajectory */
} rate_loop_stats_t;

/* Arm: store the trajectory and dt in the controller. 0 on success. */
int rate_loop_arm(const tilt_traj_t *traj);
/* One 1 kHz tick: estimator state in, actuator command out (always finite). Returns the status. */
tilt_status_t rate_loop_tick(const estimator_state_t *est, actuator_cmd_t *cmd);
const rate_loop_stats_t *rate_loop_stats(void);

/* NED/FRD -> the controller's frames (Z up, FLU body): exact in float (sign flips only). */
void rate_loop_to_controller(const estimator_state_t *est, uint32_t step, tilt_ctl_in_t *in);

#endif /* RATE_LOOP_H_INCLUDED */
