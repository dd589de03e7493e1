/*
 * tilt_fw.h — the board-agnostic HIL control loop: MAVLink in, tilt_ctl_step, MAVLink out.
 *
 * Protocol (dialect firmware_c/proto/tiltctl.xml, MAVLink v2 only, sysid 1 compid 1; the rules on
 * bad input are in firmware_c/INVARIANTS.md):
 *   - start-up: HEARTBEAT (MAV_TYPE_GENERIC, MAV_AUTOPILOT_INVALID) and TILT_STATUS; both again
 *     every TILT_FW_HEARTBEAT_MS of the board clock.
 *   - TILT_TRAJ -> tilt_ctl_init(ctl, traj, dt), then the plausibility bounds below ->
 *     TILT_TRAJ_ACK {status, ctl_size, traj_crc, cost_unit, abi}: status 0 accepted, tilt_ctl_init's
 *     status if it refused (-3: a non-finite value, a negative frequency, dt <= 0), or
 *     TILT_FW_TRAJ_IMPLAUSIBLE (-11). Resets the step sequence: the next step accepted is 0.
 *     A TILT_TRAJ in flight (a step has run since the last upload, not in failsafe) enters failsafe
 *     first: the safe output until step 0 of the new trajectory, for good if it is refused.
 *   - Plausibility (finite values tilt_ctl_init accepts but no flight can follow), per axis i:
 *       TILT_FW_DT_MIN <= dt <= TILT_FW_DT_MAX   a control rate of 10 Hz .. 100 kHz (the paper's is
 *                                               1 kHz); dt 1e-45 or 1e30 make t = k dt meaningless
 *       frequency_i * dt <= TILT_FW_NU_DT_MAX     at most half a turn of the sinusoid per step
 *                                               (Nyquist: a faster reference is aliased by the
 *                                               sampling and its derivatives are unflyable)
 *       |offset_i| + |amplitude_i| <= x_limit_i  the reference stays inside the controller's input
 *                                               range (TILT_CTL_X_LIMITS, model.STATE_LIMITS:
 *                                               1000 m / rad, theta the 85 degree envelope): a
 *                                               vehicle tracking it would reach states it rejects
 *       |amplitude_i| * frequency_i <= xdot_limit_i   the same for the rate (TILT_CTL_XDOT_LIMITS,
 *                                               100 m/s, rad/s); with the Nyquist bound it also
 *                                               keeps the acceleration reference finite in float32
 *       |phase_i| <= TILT_TRIG_MAX_ARG (2^17)    the range of tilt_sinf/tilt_cosf, the trajectory
 *                                               generator: beyond it the reference is NaN at step 0
 *     all evaluated in float32, each comparison false for NaN (so never weaker than the controller).
 *     A flight still ends where frequency * t + phase leaves 2^17 rad (tilt_traj.h): not checked.
 *   - TILT_STEP_IN(k, x, x_dot):
 *       k == last + 1 (or k == 0 after TILT_TRAJ): run tilt_ctl_step, measure its cost with the
 *           board counter (tilt_board_cost), command the actuators, reply TILT_STEP_OUT(k, w,
 *           beta, cost, status);
 *       k == last: a repeat (the host missed our reply): command the cached output again and
 *           answer from the cache without running the controller (counted in stats.repeats);
 *       anything else, or any step before a successful TILT_TRAJ: counted in stats.out_of_order,
 *           dropped, no reply.
 *     A valid step or repeat is "valid input": it feeds the failsafe watchdog and leaves failsafe.
 *   - COMMAND_LONG, acted upon only when addressed to us (target_system 1 or 0 = broadcast,
 *     target_component 1 or 0 = broadcast, the MAVLink routing rule) and when param1, which
 *     carries an integer, is an exact integer (2.7 is not 2):
 *       MAV_CMD_REQUEST_MESSAGE(param1 = TILT_STATUS id, or 0 = HEARTBEAT): that message;
 *       MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN(param1 = 2): send TILT_STATUS, then the loop returns 0
 *       (the board exits: process exit code / QEMU semihosting exit code).
 *     No COMMAND_ACK is sent; any other command, or one not addressed to us, or with a param1 that
 *     is no exact integer: stats.unknown_id, not answered.
 *   - HEARTBEAT from the host: accepted, ignored. Any other message with a good CRC: stats.unknown_id.
 *   - Framing: every frame that ends with a good CRC counts in stats.frames_ok. MAVLink v1 frames
 *     and signed frames (no keys on this link) are then counted in stats.unknown_id and not acted
 *     upon. A payload longer than its message is handled as the message (the extra bytes are a
 *     newer sender's extension fields: ignored, as MAVLink 2 asks).
 *   - Bad CRC: stats.bad_crc if the id is in the dialect, else stats.unknown_id (an unknown id cannot
 *     have its CRC checked: mavlink has no CRC_EXTRA for it), once per frame, when it has ended (a
 *     signed one after its signature). Bytes dropped by the parser (bad length or incompatibility
 *     flags) and bytes skipped between frames (not a start byte while the parser is idle):
 *     stats.parse_errors. Nothing on the input path can stop the loop.
 *
 * Failsafe: entered (stats.failsafe_count += 1) when, flying (a trajectory accepted and a step run
 * since), no valid input arrives within timeout_ms of the board clock (TILT_TRAJ.timeout_ms,
 * 0 = TILT_FW_TIMEOUT_MS_DEFAULT = 50), or when a TILT_TRAJ arrives in flight. Then:
 *   - the command becomes tilt_ctl_safe_output(): tilt_board_actuate(safe, TILT_FW_FAILSAFE) at every
 *     pass of the loop (continuously) while in failsafe;
 *   - reported on entry with TILT_STEP_OUT {step = last valid step, safe w and beta, cost 0, status =
 *     TILT_FW_FAILSAFE (-10)} and a TILT_STATUS, and the same TILT_STEP_OUT again every timeout_ms
 *     while in failsafe. Hosts must not take a status -10 frame as the answer to a step.
 *   - The controller is not stepped nor reset in failsafe; the next valid input (step last + 1, or
 *     0 after an upload, computed normally; or a repeat of the last step, answered from the cache)
 *     leaves failsafe, so a stall does not change the bits of later steps. A TILT_TRAJ in failsafe
 *     keeps it. Every answer with a status other than -10 is the command the actuators hold.
 *
 * Memory: everything lives in tilt_fw_t and the caller's tilt_ctl_t; no heap, no recursion.
 */
#ifndef TILT_FW_H_INCLUDED
#define TILT_FW_H_INCLUDED

#include <stdbool.h>
#include <stdint.h>

#include "tilt_ctl_api.h"
#include "tilt_mavlink.h"

#ifdef __cplusplus
extern "C" {
#endif

#define TILT_FW_PROTO_VERSION 1
#define TILT_FW_SYSID 1
#define TILT_FW_COMPID 1
#define TILT_FW_TIMEOUT_MS_DEFAULT 50u
#define TILT_FW_HEARTBEAT_MS 1000u
#define TILT_FW_FAILSAFE (-10)
/* TILT_TRAJ_ACK.status of a trajectory tilt_ctl_init accepts (finite, frequencies >= 0) but that
 * no flight can follow; the bounds, each with its reason, are in the comment at the top. */
#define TILT_FW_TRAJ_IMPLAUSIBLE (-11)
#define TILT_FW_DT_MIN 1.0e-5f      /* s: 100 kHz */
#define TILT_FW_DT_MAX 0.1f         /* s: 10 Hz */
#define TILT_FW_NU_DT_MAX 3.14159274f /* frequency * dt: half a turn per step (Nyquist), float(pi) */

/* Link statistics; counters only ever increase (libcanard-style error counters). */
typedef struct {
    uint32_t frames_ok;      /* frames that ended with a good CRC (v1 and signed ones too) */
    uint32_t bad_crc;        /* bad CRC, id in the dialect */
    uint32_t unknown_id;     /* id not in the dialect, or a good frame the firmware does not act upon */
    uint32_t out_of_order;   /* TILT_STEP_IN neither last+1 nor last, or before a trajectory */
    uint32_t repeats;        /* TILT_STEP_IN repeating the last step, answered from the cache */
    uint32_t failsafe_count; /* failsafe entries: watchdog timeouts and uploads in flight */
    uint32_t parse_errors;   /* bytes dropped by the parser or skipped between frames */
    uint32_t steps;          /* tilt_ctl_step calls */
    uint32_t outside_envelope; /* tilt_ctl_step calls outside the nets' training envelope (status 2 or -4) */
} tilt_link_stats_t;

typedef struct {
    tilt_ctl_t *ctl;
    mavlink_message_t rx_buf;   /* parser working frame; holds a complete frame when one is handled */
    mavlink_status_t rx_status; /* parser state */
    mavlink_status_t rx_out_status;
    tilt_link_stats_t stats;
    bool traj_ok;        /* the last TILT_TRAJ was accepted (tilt_ctl_init, plausibility) */
    bool has_last;       /* a step has run since the trajectory (last_step is valid for repeats) */
    bool failsafe;
    bool exit_requested;
    uint32_t last_step;  /* the last step run (kept over an upload: the failsafe reports echo it) */
    tilt_ctl_out_t last_out;
    int32_t last_status;
    uint32_t last_cost;
    uint32_t timeout_ms;
    uint32_t last_input_ms;  /* board time of the last valid input */
    uint32_t last_fs_ms;     /* board time of the last failsafe report */
    uint32_t last_hb_ms;     /* board time of the last heartbeat */
    int exit_code;
} tilt_fw_t;

/* Reset *fw, attach the controller storage, announce (HEARTBEAT + TILT_STATUS). */
void tilt_fw_init(tilt_fw_t *fw, tilt_ctl_t *ctl, uint32_t now_ms);
/* Feed one received byte. May send replies through tilt_uart_write. */
void tilt_fw_rx_byte(tilt_fw_t *fw, uint8_t c, uint32_t now_ms);
/* Time-driven work: failsafe entry and its reports, heartbeats. Call often (after every read). */
void tilt_fw_poll(tilt_fw_t *fw, uint32_t now_ms);
/* Milliseconds until tilt_fw_poll has work (0..TILT_FW_HEARTBEAT_MS): the read timeout to use. */
uint32_t tilt_fw_wait_ms(const tilt_fw_t *fw, uint32_t now_ms);
/* The whole loop on the board hooks: init, then read/rx/poll until a shutdown command (returns its
 * code) or the end of input (returns 0). */
int tilt_fw_run(tilt_fw_t *fw, tilt_ctl_t *ctl);
/* Send a TILT_STATUS now. */
void tilt_fw_send_status(tilt_fw_t *fw, uint32_t now_ms);

#ifdef __cplusplus
}
#endif
#endif /* TILT_FW_H_INCLUDED */
