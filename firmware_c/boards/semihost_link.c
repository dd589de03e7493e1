/*
 * semihost_link.c — the emulator-only byte path (semihost_link.h): linked only into the
 * TILT_LINK_SEMIHOST=1 builds, in place of the board's UART byte hooks (linked into a UART build
 * too, the two definitions of each hook would fail the link).
 */
#include "semihost_link.h"

#include "semihost.h"
#include "tilt_board.h"

static int32_t s_link_in = -1;
static int32_t s_link_out = -1;

void tilt_semihost_link_open(void)
{
    s_link_in = tilt_semihost_open("tilt-link.in", 0u);   /* "r" */
    s_link_out = tilt_semihost_open("tilt-link.out", 4u); /* "w" */
    if (s_link_in < 0 || s_link_out < 0) {
        tilt_semihost_write0("tilt: cannot open the semihosting link tilt-link.in/.out\n");
        tilt_semihost_exit(3);
    }
}

void tilt_uart_write(const uint8_t *const buf, const size_t len)
{
    if (tilt_semihost_write(s_link_out, buf, (uint32_t)len) != 0u) {
        tilt_semihost_exit(3); /* the host closed the link: as the host board's write error */
    }
}

int32_t tilt_board_read(uint8_t *const buf, const size_t cap, const uint32_t timeout_ms)
{
    (void)timeout_ms; /* SYS_READ waits until bytes come (semihost_link.h) */
    const uint32_t want = (uint32_t)cap;
    const uint32_t left = tilt_semihost_read(s_link_in, buf, want);
    if (left >= want) {
        return TILT_BOARD_EOF; /* end of file (or an error, which QEMU reports as -1) */
    }
    return (int32_t)(want - left);
}
