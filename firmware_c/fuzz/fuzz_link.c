/*
 * fuzz_link.c — libFuzzer target: bytes into the firmware's input path (tilt_fw_rx_byte, the MAVLink
 * parser, the dispatch, tilt_ctl_step of the real generated controller, the failsafe), with a board
 * stub that checks the invariants of firmware_c/INVARIANTS.md on every call and aborts on a breach.
 *
 *   clang -g -O1 -std=c99 -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all \
 *     -ffp-contract=off -fno-math-errno -I firmware_c -I GEN_DIR -I MAVLINK_C_DIR \
 *     firmware_c/fuzz/fuzz_link.c firmware_c/tilt_fw.c firmware_c/tilt_math.c GEN_DIR/ *.c -o fuzz_link
 *   ./fuzz_link -max_total_time=60 firmware_c/fuzz/corpus     (see firmware_c/fuzz/README.md)
 *
 * Input format: byte 0 selects the mode.
 *   even: raw — every following byte goes to tilt_fw_rx_byte; byte values 0xF0..0xFF after a
 *         0x00 byte advance the board clock by (b - 0xEF) * 16 ms and run tilt_fw_poll (so the
 *         failsafe and heartbeats are reached), otherwise the clock advances 1 ms per 64 bytes.
 *   odd:  structured — records [sel][len][len payload bytes]: (sel & 7) % 5 picks TILT_STEP_IN,
 *         TILT_TRAJ, COMMAND_LONG, HEARTBEAT or a raw byte run; the record is packed as a valid
 *         frame (good CRC) by mavlink's own finaliser, so the fuzzer reaches the dispatch and the
 *         controller with arbitrary field bits (NaN payloads, inf, huge, any step number). With sel
 *         bit 3 set a TILT_STEP_IN takes step = last + 1 (in sequence); sel bit 4 advances the clock
 *         by 60 ms and polls (failsafe).
 *
 * Invariants checked (abort() = a crash report):
 *   I1  every frame the firmware sends parses with a good CRC (one frame per tilt_uart_write);
 *   I2  counters only increase; at most one frame (frames_ok or bad_crc) ends per byte;
 *   I3  tilt_ctl_step runs at most once per byte, and stats.steps == the steps answered in order;
 *   I4  every command given to the actuators is finite, w in [0, w_max]; status -10 (failsafe)
 *       and status < 0 carry exactly tilt_ctl_safe_output();
 *   I5  TILT_STEP_OUT with status != -10 carries the bits of the last tilt_ctl_step output.
 */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "tilt_board.h"
#include "tilt_ctl.h"
#include "tilt_fw.h"

#ifndef TILT_CTL_W_MAX
#define TILT_CTL_W_MAX 1.0e30f
#endif

static uint32_t s_now;
static tilt_fw_t s_fw;
static tilt_ctl_t s_ctl;
static mavlink_message_t s_out_msg;
static mavlink_status_t s_out_st;
static mavlink_status_t s_out_st2;

#define REQUIRE(c)     \
    do {               \
        if (!(c)) {    \
            abort();   \
        }              \
    } while (0)

static int finite_f(const float v)
{
    return (v == v) && (v - v == 0.0f);
}

static int same_bits(const float *const a, const float *const b, const size_t n)
{
    return memcmp(a, b, n * sizeof(float)) == 0;
}

void tilt_uart_write(const uint8_t *const buf, const size_t len)
{
    /* I1: one complete good frame per write, nothing else */
    int frames = 0;
    for (size_t i = 0; i < len; i++) {
        const uint8_t r = mavlink_frame_char_buffer(&s_out_msg, &s_out_st, buf[i], NULL, &s_out_st2);
        REQUIRE(r != MAVLINK_FRAMING_BAD_CRC && r != MAVLINK_FRAMING_BAD_SIGNATURE);
        if (r == MAVLINK_FRAMING_OK) {
            REQUIRE(i + 1u == len);
            frames++;
            if (s_out_msg.msgid == MAVLINK_MSG_ID_TILT_STEP_OUT) {
                mavlink_tilt_step_out_t o;
                mavlink_msg_tilt_step_out_decode(&s_out_msg, &o);
                if (o.status != TILT_FW_FAILSAFE) { /* I5 */
                    REQUIRE(same_bits(o.w, s_fw.last_out.w, 4) && same_bits(o.beta, s_fw.last_out.beta, 4));
                    REQUIRE(o.step == s_fw.last_step);
                }
            }
        }
    }
    REQUIRE(frames == 1);
}

int32_t tilt_board_read(uint8_t *const buf, const size_t cap, const uint32_t timeout_ms)
{
    (void)buf;
    (void)cap;
    (void)timeout_ms;
    return TILT_BOARD_EOF;
}
uint32_t tilt_board_cycles(void) { return 0u; }
uint32_t tilt_board_cost(const uint32_t start) { return 100u + start; }
uint8_t tilt_board_cost_unit(void) { return 1u; }
uint32_t tilt_board_millis(void) { return s_now; }
void tilt_board_exit(const int code) { (void)code; abort(); }

void tilt_board_actuate(const tilt_ctl_out_t *const cmd, const int32_t status)
{
    /* I4 */
    for (int i = 0; i < 4; i++) {
        REQUIRE(finite_f(cmd->w[i]) && finite_f(cmd->beta[i]));
        REQUIRE(cmd->w[i] >= 0.0f && cmd->w[i] <= TILT_CTL_W_MAX);
    }
    if (status < 0) {
        tilt_ctl_out_t safe;
        tilt_ctl_safe_output(&safe);
        REQUIRE(same_bits(cmd->w, safe.w, 4) && same_bits(cmd->beta, safe.beta, 4));
    }
}

static void check_counters(const tilt_link_stats_t *const a, const tilt_link_stats_t *const b)
{
    /* I2, I3: b is after one byte, a before */
    REQUIRE(b->frames_ok >= a->frames_ok && b->bad_crc >= a->bad_crc && b->unknown_id >= a->unknown_id);
    REQUIRE(b->out_of_order >= a->out_of_order && b->repeats >= a->repeats);
    REQUIRE(b->failsafe_count >= a->failsafe_count && b->parse_errors >= a->parse_errors);
    REQUIRE(b->steps >= a->steps && b->steps - a->steps <= 1u);
    /* at most one frame ends per byte (a good frame the firmware does not handle is counted in
     * frames_ok and in unknown_id: INVARIANTS.md 2) */
    REQUIRE((b->frames_ok - a->frames_ok) + (b->bad_crc - a->bad_crc) <= 1u);
    REQUIRE(b->unknown_id - a->unknown_id <= 1u);
}

static void feed(const uint8_t c)
{
    const tilt_link_stats_t before = s_fw.stats;
    const uint32_t steps_before = s_fw.stats.steps;
    const uint32_t last_before = s_fw.last_step;
    const int had_last = s_fw.has_last ? 1 : 0;
    tilt_fw_rx_byte(&s_fw, c, s_now);
    check_counters(&before, &s_fw.stats);
    if (s_fw.stats.steps != steps_before) { /* I3: in order */
        REQUIRE(had_last ? (s_fw.last_step == last_before + 1u) : (s_fw.last_step == 0u));
    }
    if (s_fw.exit_requested) {  /* a shutdown command: start again, as a reboot would */
        tilt_fw_init(&s_fw, &s_ctl, s_now);
    }
}

static void tick(const uint32_t ms)
{
    const tilt_link_stats_t before = s_fw.stats;
    s_now += ms;
    tilt_fw_poll(&s_fw, s_now);
    REQUIRE(s_fw.stats.steps == before.steps);
    (void)tilt_fw_wait_ms(&s_fw, s_now);
}

static void send_packed(mavlink_message_t *const msg)
{
    uint8_t buf[MAVLINK_MAX_PACKET_LEN];
    const uint16_t n = mavlink_msg_to_send_buffer(buf, msg);
    for (uint16_t i = 0; i < n; i++) {
        feed(buf[i]);
    }
}

static void structured(const uint8_t *data, size_t size)
{
    while (size >= 2u) {
        const uint8_t sel = data[0];
        size_t len = data[1];
        data += 2;
        size -= 2;
        if (len > size) {
            len = size;
        }
        uint8_t payload[MAVLINK_MAX_PAYLOAD_LEN];
        memset(payload, 0, sizeof(payload));
        memcpy(payload, data, len);
        data += len;
        size -= len;
        if ((sel & 0x10u) != 0u) {
            tick(60u);
        }
        mavlink_message_t msg;
        switch ((sel & 7u) % 5u) {
        case 0: {
            mavlink_tilt_step_in_t in;
            memcpy(&in, payload, sizeof(in));
            if ((sel & 0x08u) != 0u) {
                in.step = s_fw.has_last ? s_fw.last_step + 1u : 0u;
            }
            (void)mavlink_msg_tilt_step_in_encode(255, 190, &msg, &in);
            send_packed(&msg);
            break;
        }
        case 1: {
            mavlink_tilt_traj_t t;
            memcpy(&t, payload, sizeof(t));
            (void)mavlink_msg_tilt_traj_encode(255, 190, &msg, &t);
            send_packed(&msg);
            break;
        }
        case 2: {
            mavlink_command_long_t c;
            memcpy(&c, payload, sizeof(c));
            (void)mavlink_msg_command_long_encode(255, 190, &msg, &c);
            send_packed(&msg);
            break;
        }
        case 3: {
            mavlink_heartbeat_t h;
            memcpy(&h, payload, sizeof(h));
            (void)mavlink_msg_heartbeat_encode(255, 190, &msg, &h);
            send_packed(&msg);
            break;
        }
        default:
            for (size_t i = 0; i < len; i++) {
                feed(payload[i]);
            }
            break;
        }
    }
}

static void raw(const uint8_t *const data, const size_t size)
{
    int after_zero = 0;
    for (size_t i = 0; i < size; i++) {
        const uint8_t c = data[i];
        if (after_zero && c >= 0xF0u) {
            tick((uint32_t)(c - 0xEFu) * 16u);
        }
        after_zero = (c == 0u);
        feed(c);
        if ((i & 63u) == 63u) {
            tick(1u);
        }
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    s_now = 1000u;
    memset(&s_ctl, 0, sizeof(s_ctl));
    memset(&s_out_st, 0, sizeof(s_out_st));
    tilt_fw_init(&s_fw, &s_ctl, s_now);
    if (size == 0u) {
        return 0;
    }
    if ((data[0] & 1u) != 0u) {
        structured(data + 1, size - 1u);
    } else {
        raw(data + 1, size - 1u);
    }
    tick(200u);
    return 0;
}
