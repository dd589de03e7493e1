/*
 * tilt_board.h — the few hooks a board gives the control loop (tilt_fw.c). Hand-written.
 *
 * One implementation per board, linked at build time: boards/host/board_host.c (a POSIX process on
 * a file descriptor or stdin/stdout) and boards/mps2-an386/board_mps2.c (QEMU's Cortex-M4F with a
 * CMSDK UART). The loop never calls anything else that touches hardware.
 */
#ifndef TILT_BOARD_H_INCLUDED
#define TILT_BOARD_H_INCLUDED

#include <stddef.h>
#include <stdint.h>

#include "tilt_ctl_api.h"

#ifdef __cplusplus
extern "C" {
#endif

/* tilt_board_read returns this when the input has ended for good (host: EOF on the descriptor). */
#define TILT_BOARD_EOF (-1)

/* Write len bytes to the link, blocking until all are queued (mavlink MAVLINK_SEND_UART_BYTES). */
void tilt_uart_write(const uint8_t *buf, size_t len);

/* Read up to cap (>= 1) bytes that have arrived, waiting at most about timeout_ms board milliseconds
 * for the first one. Returns the count (0 on timeout) or TILT_BOARD_EOF. A board may return fewer
 * bytes than are available (the M4F board returns one at a time) and may wake early (spuriously). */
int32_t tilt_board_read(uint8_t *buf, size_t cap, uint32_t timeout_ms);

/* A free-running counter for the per-step cost; only differences are used, via tilt_board_cost. */
uint32_t tilt_board_cycles(void);

/* The cost since a tilt_board_cycles() reading, in the unit tilt_board_cost_unit() names
 * (TILT_COST_* of the dialect: 0 ns, 1 instructions, 2 cycles). Handles the counter's wrap. */
uint32_t tilt_board_cost(uint32_t start_cycles);
uint8_t tilt_board_cost_unit(void);

/* Milliseconds of the board's clock (wraps at 2^32). Used for the failsafe timeout and heartbeats. */
uint32_t tilt_board_millis(void);

/* The command the board applies to its actuators: every step's output, and in failsafe the safe
 * output, at every pass of the loop. status is the TILT_STEP_OUT status. */
void tilt_board_actuate(const tilt_ctl_out_t *cmd, int32_t status);

/* Stop: the host process exits with code; QEMU exits through semihosting SYS_EXIT_EXTENDED. */
void tilt_board_exit(int code);

#ifdef __cplusplus
}
#endif
#endif /* TILT_BOARD_H_INCLUDED */
