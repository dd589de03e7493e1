/*
 * rate_loop.c — the 1 kHz control task around tilt_ctl_step (see rate_loop.h).
 *
 * Per tick: convert the estimator's state to the controller's frames, step the controller, check its
 * status, write the actuators. tilt_ctl_step always writes a finite command (the safe output, level
 * hover speed and zero tilt, when it rejects the input or G is singular), so the actuators are written
 * on every tick; a run of RATE_LOOP_MAX_BAD_STEPS safe-output steps hands over to the failsafe, which
 * keeps the safe output (a flight stack would switch to its own land/descend mode there).
 */
#include "rate_loop.h"

#include "tilt_ctl.h"    /* tilt_ctl_t's storage: the library's generated size */

static tilt_ctl_t s_ctl;
static rate_loop_stats_t s_stats;

int rate_loop_arm(const tilt_traj_t *traj)
{
    s_stats = (rate_loop_stats_t){0u, 0u, 0u, 0u, 0};
    return tilt_ctl_init(&s_ctl, traj, RATE_LOOP_DT) == TILT_OK ? 0 : -1;
}

void rate_loop_to_controller(const estimator_state_t *est, uint32_t step, tilt_ctl_in_t *in)
{
    in->step = step;
    in->x[0] = est->pos_ned[0];
    in->x[1] = -est->pos_ned[1];
    in->x[2] = -est->pos_ned[2];
    in->x[3] = est->euler[0];
    in->x[4] = -est->euler[1];
    in->x[5] = -est->euler[2];
    in->x_dot[0] = est->vel_ned[0];
    in->x_dot[1] = -est->vel_ned[1];
    in->x_dot[2] = -est->vel_ned[2];
    in->x_dot[3] = est->euler_rate[0];
    in->x_dot[4] = -est->euler_rate[1];
    in->x_dot[5] = -est->euler_rate[2];
}

tilt_status_t rate_loop_tick(const estimator_state_t *est, actuator_cmd_t *cmd)
{
    tilt_ctl_in_t in;
    tilt_ctl_out_t out;
    tilt_status_t status;
    int i;

    if (s_stats.failsafe) {
        tilt_ctl_safe_output(&out);
        status = TILT_REJECTED_INPUT;
    } else {
        rate_loop_to_controller(est, s_stats.step, &in);
        status = tilt_ctl_step(&s_ctl, &in, &out);
        s_stats.step++;
        switch (status) {
        case TILT_OK:
            s_stats.bad_steps = 0u;
            break;
        case TILT_SATURATED:           /* valid command, a rotor at its limit: fly it, count it */
            s_stats.bad_steps = 0u;
            s_stats.saturated++;
            break;
        case TILT_OUTSIDE_ENVELOPE:    /* valid command, the state beyond the nets' training data: fly it, count it */
            s_stats.bad_steps = 0u;
            s_stats.outside_envelope++;
            break;
        case TILT_OUTSIDE_ENVELOPE_SAFE:   /* the safe output (export --outside safe): count it as both */
            s_stats.outside_envelope++;
            s_stats.bad_steps++;
            if (s_stats.bad_steps >= RATE_LOOP_MAX_BAD_STEPS) {
                s_stats.failsafe = 1;
            }
            break;
        case TILT_REJECTED_INPUT:      /* the safe output was given: tolerate a short run of them */
        case TILT_SINGULAR:
            s_stats.bad_steps++;
            if (s_stats.bad_steps >= RATE_LOOP_MAX_BAD_STEPS) {
                s_stats.failsafe = 1;
            }
            break;
        case TILT_BAD_ARGUMENT:        /* not armed: nothing to fly */
        default:
            s_stats.failsafe = 1;
            break;
        }
    }
    for (i = 0; i < 4; i++) {
        cmd->w[i] = out.w[i];
        cmd->beta[i] = out.beta[i];
    }
    return status;
}

const rate_loop_stats_t *rate_loop_stats(void)
{
    return &s_stats;
}
