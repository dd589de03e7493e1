/*
 * tilt_fw.c — the HIL control loop. API and protocol are documented in tilt_fw.h; this file gives
 * the rationale only.
 *
 * The parser is mavlink_frame_char_buffer() on buffers inside tilt_fw_t (not mavlink_parse_char's
 * static per-channel state), so the loop is re-entrant and the loopback test can run two instances.
 * Sending uses mavlink's pack functions (sequence numbers from its channel 0 status) and one
 * tilt_uart_write per frame.
 */
#include "tilt_fw.h"

#include <string.h>

#include "tilt_board.h"
#include "tilt_math.h"

/* The controller's input range (model.STATE_LIMITS) from the generated tilt_ctl.h; a controller
 * that publishes none (the tests' fake) is given the model's values. */
#ifndef TILT_CTL_X_LIMITS
#define TILT_CTL_X_LIMITS {1000.0f, 1000.0f, 1000.0f, 1000.0f, 1.48352981f, 1000.0f}
#endif
#ifndef TILT_CTL_XDOT_LIMITS
#define TILT_CTL_XDOT_LIMITS {100.0f, 100.0f, 100.0f, 100.0f, 100.0f, 100.0f}
#endif

/* Declarations internal to this file */
static void send_msg(const mavlink_message_t *msg);
static void send_heartbeat(void);
static void send_step_out(const tilt_fw_t *fw, uint32_t step, const tilt_ctl_out_t *out,
                          uint32_t cost, int32_t status);
static void handle_frame(tilt_fw_t *fw, const mavlink_message_t *msg, uint32_t now_ms);
static void handle_traj(tilt_fw_t *fw, const mavlink_message_t *msg, uint32_t now_ms);
static void handle_step(tilt_fw_t *fw, const mavlink_message_t *msg, uint32_t now_ms);
static void handle_command(tilt_fw_t *fw, const mavlink_message_t *msg, uint32_t now_ms);
static void enter_failsafe(tilt_fw_t *fw, uint32_t now_ms);
static bool traj_plausible(const mavlink_tilt_traj_t *t);
static bool param_exact_i32(float p, int32_t *value);
static bool addressed_to_us(uint8_t target_system, uint8_t target_component);

static void send_msg(const mavlink_message_t *const msg)
{
    uint8_t buf[MAVLINK_MAX_PACKET_LEN];
    const uint16_t len = mavlink_msg_to_send_buffer(buf, msg);
    tilt_uart_write(buf, len);
}

static void send_heartbeat(void)
{
    mavlink_message_t msg;
    (void)mavlink_msg_heartbeat_pack(TILT_FW_SYSID, TILT_FW_COMPID, &msg, MAV_TYPE_GENERIC,
                                     MAV_AUTOPILOT_INVALID, 0u, 0u, MAV_STATE_ACTIVE);
    send_msg(&msg);
}

void tilt_fw_send_status(tilt_fw_t *const fw, const uint32_t now_ms)
{
    mavlink_message_t msg;
    const tilt_link_stats_t *const s = &fw->stats;
    (void)mavlink_msg_tilt_status_pack(TILT_FW_SYSID, TILT_FW_COMPID, &msg, s->frames_ok, s->bad_crc,
                                       s->unknown_id, s->out_of_order, s->repeats, s->failsafe_count,
                                       fw->last_step, s->parse_errors, now_ms, s->outside_envelope);
    send_msg(&msg);
}

static void send_step_out(const tilt_fw_t *const fw, const uint32_t step,
                          const tilt_ctl_out_t *const out, const uint32_t cost, const int32_t status)
{
    mavlink_message_t msg;
    (void)fw;
    (void)mavlink_msg_tilt_step_out_pack(TILT_FW_SYSID, TILT_FW_COMPID, &msg, step, out->w, out->beta,
                                         cost, (int8_t)status);
    send_msg(&msg);
}

void tilt_fw_init(tilt_fw_t *const fw, tilt_ctl_t *const ctl, const uint32_t now_ms)
{
    memset(fw, 0, sizeof(*fw));
    fw->ctl = ctl;
    fw->timeout_ms = TILT_FW_TIMEOUT_MS_DEFAULT;
    fw->last_hb_ms = now_ms;
    fw->last_input_ms = now_ms;
    tilt_ctl_safe_output(&fw->last_out);
    fw->last_status = TILT_FW_FAILSAFE;
    send_heartbeat();
    tilt_fw_send_status(fw, now_ms);
}

/* tilt_ctl_init checks finiteness and frequency >= 0 only: finite but absurd values (frequency
 * 1e30, amplitude 1e38, dt 1e-45) would be accepted and every later step rejected. The bounds
 * and their reasons: tilt_fw.h. Each comparison fails for NaN; a sum or product that overflows
 * to inf fails it too. */
static bool traj_plausible(const mavlink_tilt_traj_t *const t)
{
    static const float x_limits[6] = TILT_CTL_X_LIMITS;
    static const float xdot_limits[6] = TILT_CTL_XDOT_LIMITS;
    bool ok = (t->dt >= TILT_FW_DT_MIN) && (t->dt <= TILT_FW_DT_MAX);
    for (int32_t i = 0; i < 6; i++) {
        const float amp = tilt_fabsf(t->amplitude[i]);
        const float nu = t->frequency[i];
        ok = ok && (nu >= 0.0f) && (nu * t->dt <= TILT_FW_NU_DT_MAX);
        ok = ok && (tilt_fabsf(t->offset[i]) + amp <= x_limits[i]);
        ok = ok && (amp * nu <= xdot_limits[i]);
        ok = ok && (tilt_fabsf(t->phase[i]) <= TILT_TRIG_MAX_ARG);
    }
    return ok;
}

static void handle_traj(tilt_fw_t *const fw, const mavlink_message_t *const msg, const uint32_t now_ms)
{
    mavlink_tilt_traj_t t;
    tilt_traj_t traj;
    mavlink_message_t ack;
    mavlink_msg_tilt_traj_decode(msg, &t);
    /* In flight, the command the actuators hold belongs to the old reference: from here until
     * step 0 of the new one (for good if it is rejected) they get the safe output, as a failsafe
     * entry (counted and reported), so an upload can never leave a stale command applied. */
    if (fw->traj_ok && fw->has_last && !fw->failsafe) {
        enter_failsafe(fw, now_ms);
    }
    memcpy(traj.amplitude, t.amplitude, sizeof(traj.amplitude));
    memcpy(traj.frequency, t.frequency, sizeof(traj.frequency));
    memcpy(traj.phase, t.phase, sizeof(traj.phase));
    memcpy(traj.offset, t.offset, sizeof(traj.offset));
    tilt_status_t st = tilt_ctl_init(fw->ctl, &traj, t.dt);
    if (st == TILT_OK && !traj_plausible(&t)) {
        st = TILT_FW_TRAJ_IMPLAUSIBLE; /* the controller's verdict on non-finite values comes first */
    }
    fw->traj_ok = (st == TILT_OK);
    fw->has_last = false; /* last_step stays: the failsafe reports echo it */
    fw->timeout_ms = (t.timeout_ms != 0u) ? (uint32_t)t.timeout_ms : TILT_FW_TIMEOUT_MS_DEFAULT;
    fw->last_input_ms = now_ms;
    tilt_ctl_safe_output(&fw->last_out);
    (void)mavlink_msg_tilt_traj_ack_pack(TILT_FW_SYSID, TILT_FW_COMPID, &ack, (uint32_t)tilt_ctl_sizeof(),
                                         (uint32_t)msg->checksum, (int8_t)st, tilt_board_cost_unit(),
                                         (uint8_t)TILT_RUNTIME_ABI, (uint8_t)TILT_FW_PROTO_VERSION);
    send_msg(&ack);
}

static void handle_step(tilt_fw_t *const fw, const mavlink_message_t *const msg, const uint32_t now_ms)
{
    tilt_ctl_in_t in;
    const uint32_t step = mavlink_msg_tilt_step_in_get_step(msg);
    if (!fw->traj_ok) {
        fw->stats.out_of_order++;
        return;
    }
    if (fw->has_last && step == fw->last_step) {
        /* The host missed our reply: answer again, the controller is not run twice. A repeat is
         * valid input: it leaves failsafe, and the actuators get the command the answer carries,
         * so a host is never told of a command the board is not applying. */
        fw->stats.repeats++;
        fw->last_input_ms = now_ms;
        fw->failsafe = false;
        tilt_board_actuate(&fw->last_out, fw->last_status);
        send_step_out(fw, step, &fw->last_out, fw->last_cost, fw->last_status);
        return;
    }
    const uint32_t expected = fw->has_last ? fw->last_step + 1u : 0u;
    if (step != expected) {
        fw->stats.out_of_order++;
        return;
    }
    in.step = step;
    (void)mavlink_msg_tilt_step_in_get_x(msg, in.x);
    (void)mavlink_msg_tilt_step_in_get_x_dot(msg, in.x_dot);

    const uint32_t c0 = tilt_board_cycles();
    const tilt_status_t st = tilt_ctl_step(fw->ctl, &in, &fw->last_out);
    const uint32_t cost = tilt_board_cost(c0);

    fw->stats.steps++;
    if ((st == TILT_OUTSIDE_ENVELOPE) || (st == TILT_OUTSIDE_ENVELOPE_SAFE)) {
        fw->stats.outside_envelope++;
    }
    fw->last_status = st;
    fw->last_cost = cost;
    fw->last_step = step;
    fw->has_last = true;
    fw->failsafe = false;
    fw->last_input_ms = now_ms;
    tilt_board_actuate(&fw->last_out, st);
    send_step_out(fw, step, &fw->last_out, cost, st);
}

/* An integer parameter travels as a float: only an exact integer in int32 range is one (2.7 is not
 * 2, 42504.9 is not 42504). The range test comes first: (int32_t) of a NaN or out-of-range float
 * is undefined behaviour (found by fuzzing: param1 = -5.3e16). */
static bool param_exact_i32(const float p, int32_t *const value)
{
    if (!((p >= -2147483648.0f) && (p < 2147483648.0f))) {
        return false;
    }
    const int32_t i = (int32_t)p;
    const float back = (float)i; /* exact: a float of magnitude >= 2^24 is an integer already */
    *value = i;
    return (back <= p) && (back >= p);
}

/* MAVLink routing (mavlink.io, guide/routing): a component processes the messages addressed to
 * its system and component, and broadcasts (target_system 0: all systems; target_component 0:
 * all components of the system). */
static bool addressed_to_us(const uint8_t target_system, const uint8_t target_component)
{
    return ((target_system == 0u) || (target_system == TILT_FW_SYSID))
           && ((target_component == 0u) || (target_component == TILT_FW_COMPID));
}

static void handle_command(tilt_fw_t *const fw, const mavlink_message_t *const msg, const uint32_t now_ms)
{
    mavlink_command_long_t c;
    int32_t p1 = 0;
    mavlink_msg_command_long_decode(msg, &c);
    const bool ours = addressed_to_us(c.target_system, c.target_component);
    const bool p1_integer = param_exact_i32(c.param1, &p1);
    if (ours && p1_integer && c.command == MAV_CMD_REQUEST_MESSAGE) {
        if (p1 == (int32_t)MAVLINK_MSG_ID_TILT_STATUS) {
            tilt_fw_send_status(fw, now_ms);
            return;
        }
        if (p1 == (int32_t)MAVLINK_MSG_ID_HEARTBEAT) {
            send_heartbeat();
            return;
        }
    } else if (ours && p1_integer && c.command == MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN && p1 == 2) {
        tilt_fw_send_status(fw, now_ms);
        fw->exit_requested = true;
        fw->exit_code = 0;
        return;
    } else {
        /* another system's or component's command, a param1 that is no exact integer, or a
         * command this firmware does not implement: below */
    }
    /* Not acted upon and not answered (this firmware sends no COMMAND_ACK): counted. */
    fw->stats.unknown_id++;
}

static void handle_frame(tilt_fw_t *const fw, const mavlink_message_t *const msg, const uint32_t now_ms)
{
    switch (msg->msgid) {
    case MAVLINK_MSG_ID_TILT_STEP_IN:
        handle_step(fw, msg, now_ms);
        break;
    case MAVLINK_MSG_ID_TILT_TRAJ:
        handle_traj(fw, msg, now_ms);
        break;
    case MAVLINK_MSG_ID_COMMAND_LONG:
        handle_command(fw, msg, now_ms);
        break;
    case MAVLINK_MSG_ID_HEARTBEAT:
        break;
    default:
        fw->stats.unknown_id++;
        break;
    }
}

void tilt_fw_rx_byte(tilt_fw_t *const fw, const uint8_t c, const uint32_t now_ms)
{
    /* Bytes between frames (not a start byte while the parser is idle) are skipped by mavlink
     * without a count; count them here so that line noise is never silent (INVARIANTS.md 2; found
     * by fault injection, hil/faults.py "garbage"). */
    const bool between_frames = fw->rx_status.parse_state <= MAVLINK_PARSE_STATE_IDLE;
    if (between_frames && c != MAVLINK_STX && c != MAVLINK_STX_MAVLINK1) {
        fw->stats.parse_errors++;
    }
    /* r_message = NULL: a complete frame stays in rx_buf until the next byte, and is handled right
     * here, so mavlink's 291-byte copy of every frame is not needed. */
    const uint8_t r = mavlink_frame_char_buffer(&fw->rx_buf, &fw->rx_status, c, NULL, &fw->rx_out_status);
    /* frame_char_buffer reports the bytes it dropped since the last call, then clears the count. */
    fw->stats.parse_errors += fw->rx_out_status.packet_rx_drop_count;
    fw->rx_out_status.packet_rx_drop_count = 0u;
    /* A frame is counted once, when it has ended. A signed frame ends after its 13-byte signature,
     * and mavlink reports a bad CRC twice for it: at the CRC (then waits for the signature) and
     * again at the end of the signature (INVARIANTS.md 2). */
    const bool frame_ended = fw->rx_status.parse_state == MAVLINK_PARSE_STATE_IDLE;
    if (r == MAVLINK_FRAMING_OK) {
        fw->stats.frames_ok++;
        if ((fw->rx_buf.incompat_flags & MAVLINK_IFLAG_SIGNED) != 0u) {
            /* No signing keys on this link: a signed frame is not ours. */
            fw->stats.unknown_id++;
            return;
        }
        if (fw->rx_buf.magic == MAVLINK_STX_MAVLINK1) {
            /* A MAVLink 2 only link: the dialect's ids (42500...) do not fit v1's 8-bit id, and a
             * v1 peer could not read the v2 answers. Not acted upon, not answered. */
            fw->stats.unknown_id++;
            return;
        }
        /* A payload longer than the message is a newer sender's extension fields: the decoders
         * read the fields they know and ignore the rest, as MAVLink 2 asks. */
        handle_frame(fw, &fw->rx_buf, now_ms);
    } else if ((r == MAVLINK_FRAMING_BAD_CRC || r == MAVLINK_FRAMING_BAD_SIGNATURE) && frame_ended) {
        if (mavlink_get_msg_entry(fw->rx_buf.msgid) == NULL) {
            fw->stats.unknown_id++;
        } else {
            fw->stats.bad_crc++;
        }
    } else {
        /* incomplete, or a bad CRC reported before the signature: nothing to do yet */
    }
}

static void enter_failsafe(tilt_fw_t *const fw, const uint32_t now_ms)
{
    tilt_ctl_out_t safe;
    fw->failsafe = true;
    fw->stats.failsafe_count++;
    fw->last_fs_ms = now_ms;
    tilt_ctl_safe_output(&safe);
    tilt_board_actuate(&safe, TILT_FW_FAILSAFE);
    send_step_out(fw, fw->last_step, &safe, 0u, TILT_FW_FAILSAFE);
    tilt_fw_send_status(fw, now_ms);
}

void tilt_fw_poll(tilt_fw_t *const fw, const uint32_t now_ms)
{
    const bool flying = fw->traj_ok && fw->has_last;
    if (flying && !fw->failsafe && (uint32_t)(now_ms - fw->last_input_ms) >= fw->timeout_ms) {
        enter_failsafe(fw, now_ms);
    } else if (fw->failsafe) {
        tilt_ctl_out_t safe;
        tilt_ctl_safe_output(&safe);
        tilt_board_actuate(&safe, TILT_FW_FAILSAFE);
        if ((uint32_t)(now_ms - fw->last_fs_ms) >= fw->timeout_ms) {
            fw->last_fs_ms = now_ms;
            send_step_out(fw, fw->last_step, &safe, 0u, TILT_FW_FAILSAFE);
        }
    } else {
        /* normal flight or idle: the last command stands */
    }
    if ((uint32_t)(now_ms - fw->last_hb_ms) >= TILT_FW_HEARTBEAT_MS) {
        fw->last_hb_ms = now_ms;
        send_heartbeat();
        tilt_fw_send_status(fw, now_ms);
    }
}

uint32_t tilt_fw_wait_ms(const tilt_fw_t *const fw, const uint32_t now_ms)
{
    uint32_t wait = TILT_FW_HEARTBEAT_MS - (uint32_t)(now_ms - fw->last_hb_ms);
    if (wait > TILT_FW_HEARTBEAT_MS) {
        wait = 0u;
    }
    if (fw->failsafe || (fw->traj_ok && fw->has_last)) {
        const uint32_t ref = fw->failsafe ? fw->last_fs_ms : fw->last_input_ms;
        const uint32_t elapsed = (uint32_t)(now_ms - ref);
        const uint32_t left = (elapsed >= fw->timeout_ms) ? 0u : fw->timeout_ms - elapsed;
        if (left < wait) {
            wait = left;
        }
    }
    return wait;
}

int tilt_fw_run(tilt_fw_t *const fw, tilt_ctl_t *const ctl)
{
    uint8_t buf[64];
    tilt_fw_init(fw, ctl, tilt_board_millis());
    for (;;) {
        const int32_t n = tilt_board_read(buf, sizeof(buf), tilt_fw_wait_ms(fw, tilt_board_millis()));
        if (n == TILT_BOARD_EOF) {
            return 0;
        }
        const uint32_t now = tilt_board_millis();
        for (int32_t i = 0; i < n; i++) {
            tilt_fw_rx_byte(fw, buf[i], now);
            if (fw->exit_requested) {
                return fw->exit_code;
            }
        }
        tilt_fw_poll(fw, tilt_board_millis());
    }
}
