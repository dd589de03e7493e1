/*
 * Loopback test of the firmware's link layer (mavlink testmav.c style): frames are packed with the
 * generated mavlink C, fed byte by byte into tilt_fw_rx_byte, and every byte the firmware sends
 * through tilt_uart_write is parsed back and checked. The board hooks below are fakes: a settable
 * clock and a byte buffer. Built with ASan/UBSan by tests/hil/test_loopback.py.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "tilt_board.h"
#include "tilt_ctl.h"
#include "tilt_fw.h"

static uint8_t s_out[1 << 16];
static size_t s_out_len;
static uint32_t s_now;
static int s_failures;

#define CHECK(cond)                                                                  \
    do {                                                                             \
        if (!(cond)) {                                                               \
            fprintf(stderr, "%s:%d: CHECK failed: %s\n", __FILE__, __LINE__, #cond); \
            s_failures++;                                                            \
        }                                                                            \
    } while (0)

void tilt_uart_write(const uint8_t *const buf, const size_t len)
{
    if (s_out_len + len <= sizeof(s_out)) {
        memcpy(s_out + s_out_len, buf, len);
        s_out_len += len;
    }
}
int32_t tilt_board_read(uint8_t *const buf, const size_t cap, const uint32_t timeout_ms)
{
    (void)buf; (void)cap; (void)timeout_ms;
    return TILT_BOARD_EOF;
}
uint32_t tilt_board_cycles(void) { return 1000u; }
uint32_t tilt_board_cost(const uint32_t start) { return 1234u + 0u * start; }
uint8_t tilt_board_cost_unit(void) { return 2u; }
uint32_t tilt_board_millis(void) { return s_now; }
static int s_actuated;
void tilt_board_actuate(const tilt_ctl_out_t *const cmd, const int32_t status)
{
    (void)cmd; (void)status;
    s_actuated++;
}
void tilt_board_exit(const int code) { exit(code); }

/* Parse everything the firmware sent since the last call into msgs[]; returns the count. */
static int take_output(mavlink_message_t *const msgs, const int cap)
{
    static mavlink_message_t buf;
    static mavlink_status_t st, st2;
    int n = 0;
    for (size_t i = 0; i < s_out_len; i++) {
        mavlink_message_t m;
        const uint8_t r = mavlink_frame_char_buffer(&buf, &st, s_out[i], &m, &st2);
        CHECK(r != MAVLINK_FRAMING_BAD_CRC);
        if (r == MAVLINK_FRAMING_OK && n < cap) {
            msgs[n++] = m;
        }
    }
    s_out_len = 0;
    return n;
}

static void feed(tilt_fw_t *const fw, const uint8_t *const bytes, const size_t len)
{
    for (size_t i = 0; i < len; i++) {
        tilt_fw_rx_byte(fw, bytes[i], s_now);
    }
}

static size_t frame_bytes(const mavlink_message_t *const msg, uint8_t *const buf)
{
    return mavlink_msg_to_send_buffer(buf, msg);
}

static void send_step(tilt_fw_t *const fw, const uint32_t step, const float *const x, const float *const xd)
{
    mavlink_message_t m;
    uint8_t buf[MAVLINK_MAX_PACKET_LEN];
    (void)mavlink_msg_tilt_step_in_pack(255, 190, &m, step, x, xd);
    feed(fw, buf, frame_bytes(&m, buf));
}

static int find(const mavlink_message_t *const msgs, const int n, const uint32_t id)
{
    for (int i = 0; i < n; i++) {
        if (msgs[i].msgid == id) {
            return i;
        }
    }
    return -1;
}

/* The firmware's answer must carry exactly the bits a direct tilt_ctl_step gives. */
static void check_step_out(const mavlink_message_t *const m, tilt_ctl_t *const ref, const uint32_t step,
                           const float *const x, const float *const xd)
{
    tilt_ctl_in_t in;
    tilt_ctl_out_t out;
    mavlink_tilt_step_out_t so;
    in.step = step;
    memcpy(in.x, x, sizeof(in.x));
    memcpy(in.x_dot, xd, sizeof(in.x_dot));
    const tilt_status_t st = tilt_ctl_step(ref, &in, &out);
    mavlink_msg_tilt_step_out_decode(m, &so);
    CHECK(so.step == step);
    CHECK(so.status == st);
    CHECK(so.cost == 1234u);
    CHECK(memcmp(so.w, out.w, sizeof(out.w)) == 0);
    CHECK(memcmp(so.beta, out.beta, sizeof(out.beta)) == 0);
}

int main(void)
{
    static tilt_ctl_t ctl, ref;
    static tilt_fw_t fw;
    mavlink_message_t msgs[64];
    mavlink_message_t m;
    uint8_t buf[MAVLINK_MAX_PACKET_LEN];
    int n;
    float x[6] = {0.1f, -0.2f, 1.0f, 0.01f, -0.02f, 0.3f};
    float xd[6] = {0.5f, 0.25f, -0.125f, 1e-3f, 2e-3f, -4e-3f};
    const float zero[6] = {0};
    tilt_traj_t traj;
    for (int i = 0; i < 6; i++) {
        traj.amplitude[i] = 0.1f * (float)(i + 1);
        traj.frequency[i] = 0.5f + (float)i;
        traj.phase[i] = 0.05f * (float)i;
        traj.offset[i] = (i == 2) ? 1.0f : 0.0f;
    }

    /* start-up: HEARTBEAT and TILT_STATUS */
    tilt_fw_init(&fw, &ctl, s_now);
    n = take_output(msgs, 64);
    CHECK(n == 2);
    CHECK(find(msgs, n, MAVLINK_MSG_ID_HEARTBEAT) >= 0);
    CHECK(find(msgs, n, MAVLINK_MSG_ID_TILT_STATUS) >= 0);

    /* a step before any trajectory: counted, no answer */
    send_step(&fw, 0, x, xd);
    CHECK(take_output(msgs, 64) == 0);
    CHECK(fw.stats.out_of_order == 1u);

    /* trajectory upload -> ack */
    (void)mavlink_msg_tilt_traj_pack(255, 190, &m, traj.amplitude, traj.frequency, traj.phase, traj.offset,
                                     0.001f, 50u, 0u);
    feed(&fw, buf, frame_bytes(&m, buf));
    n = take_output(msgs, 64);
    CHECK(n == 1 && msgs[0].msgid == MAVLINK_MSG_ID_TILT_TRAJ_ACK);
    if (n == 1) {
        mavlink_tilt_traj_ack_t a;
        mavlink_msg_tilt_traj_ack_decode(&msgs[0], &a);
        CHECK(a.status == 0);
        CHECK(a.ctl_size == sizeof(tilt_ctl_t));
        CHECK(a.traj_crc == m.checksum);
        CHECK(a.cost_unit == 2u);
        CHECK(a.abi == TILT_RUNTIME_ABI);
    }
    CHECK(tilt_ctl_init(&ref, &traj, 0.001f) == TILT_OK);

    /* step 0 -> answer with the exact bits */
    send_step(&fw, 0, x, xd);
    n = take_output(msgs, 64);
    CHECK(n == 1 && msgs[0].msgid == MAVLINK_MSG_ID_TILT_STEP_OUT);
    if (n == 1) {
        check_step_out(&msgs[0], &ref, 0, x, xd);
    }
    const mavlink_message_t first = msgs[0];

    /* repeat of step 0 -> the cached answer, the controller is not run again */
    send_step(&fw, 0, x, xd);
    n = take_output(msgs, 64);
    CHECK(n == 1 && fw.stats.repeats == 1u && fw.stats.steps == 1u);
    CHECK(n == 1 && memcmp(_MAV_PAYLOAD(&msgs[0]), _MAV_PAYLOAD(&first), first.len) == 0);

    /* out of order step 5: counted, dropped */
    send_step(&fw, 5, x, xd);
    CHECK(take_output(msgs, 64) == 0);
    CHECK(fw.stats.out_of_order == 2u);

    /* bad CRC: one payload bit flipped */
    (void)mavlink_msg_tilt_step_in_pack(255, 190, &m, 1, x, xd);
    {
        const size_t len = frame_bytes(&m, buf);
        buf[14] ^= 0x01u;
        feed(&fw, buf, len);
    }
    CHECK(take_output(msgs, 64) == 0);
    CHECK(fw.stats.bad_crc == 1u);

    /* unknown id: msgid bytes changed to 0x7FFFF0 */
    (void)mavlink_msg_tilt_step_in_pack(255, 190, &m, 1, x, xd);
    {
        const size_t len = frame_bytes(&m, buf);
        buf[7] = 0xF0u;
        buf[8] = 0xFFu;
        buf[9] = 0x7Fu;
        feed(&fw, buf, len);
    }
    CHECK(fw.stats.unknown_id == 1u);

    /* a good frame the firmware does not handle (ATTITUDE): unknown_id */
    (void)mavlink_msg_attitude_pack(255, 190, &m, 1u, 0.1f, 0.2f, 0.3f, 0.f, 0.f, 0.f);
    feed(&fw, buf, frame_bytes(&m, buf));
    CHECK(fw.stats.unknown_id == 2u);
    CHECK(take_output(msgs, 64) == 0);

    /* garbage (pseudo-random, 0xFD included), then zeros to flush any false frame start */
    {
        uint32_t r = 12345u;
        for (int i = 0; i < 5000; i++) {
            r = r * 1103515245u + 12345u;
            const uint8_t c = (uint8_t)(r >> 16);
            tilt_fw_rx_byte(&fw, c, s_now);
        }
        for (int i = 0; i < 300; i++) {
            tilt_fw_rx_byte(&fw, 0u, s_now);
        }
    }
    (void)take_output(msgs, 64); /* garbage may have decoded as nothing we answer */
    /* the garbage was counted, not acted upon */
    CHECK(fw.stats.bad_crc + fw.stats.unknown_id + fw.stats.parse_errors > 1u + 2u);
    const uint32_t steps_before = fw.stats.steps;

    /* step 1 with x_dot all zero: MAVLink v2 trims the trailing zero payload, the firmware refills */
    send_step(&fw, 1, x, zero);
    n = take_output(msgs, 64);
    CHECK(n == 1 && fw.stats.steps == steps_before + 1u);
    if (n == 1) {
        check_step_out(&msgs[0], &ref, 1, x, zero);
    }

    /* failsafe: 60 ms without input */
    s_now += 60u;
    s_actuated = 0;
    tilt_fw_poll(&fw, s_now);
    n = take_output(msgs, 64);
    CHECK(fw.failsafe && fw.stats.failsafe_count == 1u);
    CHECK(find(msgs, n, MAVLINK_MSG_ID_TILT_STATUS) >= 0);
    {
        const int i = find(msgs, n, MAVLINK_MSG_ID_TILT_STEP_OUT);
        CHECK(i >= 0);
        if (i >= 0) {
            mavlink_tilt_step_out_t so;
            tilt_ctl_out_t safe;
            tilt_ctl_safe_output(&safe);
            mavlink_msg_tilt_step_out_decode(&msgs[i], &so);
            CHECK(so.status == TILT_FW_FAILSAFE && so.step == 1u && so.cost == 0u);
            CHECK(memcmp(so.w, safe.w, sizeof(safe.w)) == 0);
        }
    }
    s_now += 10u;
    tilt_fw_poll(&fw, s_now); /* safe output commanded again, no report yet */
    CHECK(take_output(msgs, 64) == 0);
    CHECK(s_actuated == 2);
    s_now += 45u;
    tilt_fw_poll(&fw, s_now); /* a further report after timeout_ms */
    n = take_output(msgs, 64);
    CHECK(n == 1 && msgs[0].msgid == MAVLINK_MSG_ID_TILT_STEP_OUT);
    CHECK(fw.stats.failsafe_count == 1u);

    /* the next step leaves failsafe, computed normally */
    x[0] = 0.15f;
    send_step(&fw, 2, x, xd);
    n = take_output(msgs, 64);
    CHECK(n == 1 && !fw.failsafe);
    if (n == 1) {
        check_step_out(&msgs[0], &ref, 2, x, xd);
    }

    /* NaN input: the controller's rejected-input status and safe output, the link survives */
    {
        float bad[6];
        uint32_t nan_bits = 0x7FC12345u;
        memcpy(bad, x, sizeof(bad));
        memcpy(&bad[3], &nan_bits, sizeof(float));
        send_step(&fw, 3, bad, xd);
        n = take_output(msgs, 64);
        CHECK(n == 1);
        if (n == 1) {
            check_step_out(&msgs[0], &ref, 3, bad, xd);
        }
    }

    /* heartbeat after a second */
    s_now += 1000u;
    send_step(&fw, 4, x, xd);
    tilt_fw_poll(&fw, s_now);
    n = take_output(msgs, 64);
    CHECK(find(msgs, n, MAVLINK_MSG_ID_HEARTBEAT) >= 0);

    /* status request and shutdown */
    (void)mavlink_msg_command_long_pack(255, 190, &m, 1, 1, MAV_CMD_REQUEST_MESSAGE, 0,
                                        (float)MAVLINK_MSG_ID_TILT_STATUS, 0, 0, 0, 0, 0, 0);
    feed(&fw, buf, frame_bytes(&m, buf));
    n = take_output(msgs, 64);
    CHECK(n == 1 && msgs[0].msgid == MAVLINK_MSG_ID_TILT_STATUS);
    if (n == 1) {
        mavlink_tilt_status_t s;
        mavlink_msg_tilt_status_decode(&msgs[0], &s);
        CHECK(s.bad_crc >= 1u && s.unknown_id >= 2u && s.out_of_order == 2u && s.repeats == 1u);
        CHECK(s.failsafe_count == 1u && s.last_step == 4u);
    }
    (void)mavlink_msg_command_long_pack(255, 190, &m, 1, 1, MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 0,
                                        2.0f, 0, 0, 0, 0, 0, 0);
    feed(&fw, buf, frame_bytes(&m, buf));
    CHECK(fw.exit_requested && fw.exit_code == 0);

    printf("frames_ok=%u bad_crc=%u unknown_id=%u out_of_order=%u repeats=%u failsafe=%u parse_errors=%u\n",
           (unsigned)fw.stats.frames_ok, (unsigned)fw.stats.bad_crc, (unsigned)fw.stats.unknown_id,
           (unsigned)fw.stats.out_of_order, (unsigned)fw.stats.repeats, (unsigned)fw.stats.failsafe_count,
           (unsigned)fw.stats.parse_errors);
    if (s_failures != 0) {
        fprintf(stderr, "%d check(s) failed\n", s_failures);
        return 1;
    }
    printf("loopback OK\n");
    return 0;
}
