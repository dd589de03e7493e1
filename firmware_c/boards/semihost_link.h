/*
 * semihost_link.h — the emulator-only byte path of the QEMU boards' lockstep builds
 * (TILT_LINK_SEMIHOST=1: make m4f-semihost, m7-semihost, f405-semihost; semihost_link.c).
 *
 * The link is two host FIFOs in QEMU's working directory, "tilt-link.in" and "tilt-link.out", read
 * and written with semihosting SYS_READ / SYS_WRITE: a whole frame per trap, where QEMU's UART
 * models take one received byte per main-loop pass (20-30 us a byte measured, most of a lockstep
 * step; see hil/transports.py QemuSemihostTransport). The parser, the protocol and the step are the
 * same code as on the UART; only where the bytes come from differs. semihost_link.c defines the
 * tilt_board.h byte hooks (tilt_uart_write, tilt_board_read) in place of the board's UART ones.
 *
 * Emulator only (a semihosting call without a debugger faults on silicon) and lockstep clock only:
 * SYS_READ blocks in the host until bytes come, with no timeout, so a board's wall-clock build
 * cannot take it (board_mps2.c refuses TILT_LINK_SEMIHOST with TILT_MPS2_REALTIME). The board clock
 * stands still while the guest waits, as in the UART lockstep builds, so the failsafe cannot fire;
 * the end of the host's FIFO (the harness closed it) is TILT_BOARD_EOF, and the firmware exits 0.
 */
#ifndef TILT_SEMIHOST_LINK_H_INCLUDED
#define TILT_SEMIHOST_LINK_H_INCLUDED

#ifndef TILT_LINK_SEMIHOST
#define TILT_LINK_SEMIHOST 0
#endif

/* Open the two FIFOs (the harness created them and holds both open, so neither open blocks); on
 * failure report through semihosting and exit 3. Call before the first byte is sent. */
void tilt_semihost_link_open(void);

#endif /* TILT_SEMIHOST_LINK_H_INCLUDED */
