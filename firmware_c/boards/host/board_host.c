/*
 * Host board: the firmware as a POSIX process. Raw bytes on stdin/stdout (default), on an open file
 * descriptor (--fd N, read and write), or on a device/pty path (opened O_RDWR, set raw if a tty).
 *
 * Cost unit: wall-clock nanoseconds of CLOCK_MONOTONIC (TILT_COST_NS): informative, not
 * deterministic. The board clock is CLOCK_MONOTONIC milliseconds since start.
 * Exit codes: 0 shutdown command or end of input, 2 bad arguments, 3 link write error.
 */
#define _DEFAULT_SOURCE 1

#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include "tilt_board.h"
#include "tilt_ctl.h"
#include "tilt_fw.h"

static int s_in_fd = 0;
static int s_out_fd = 1;
static uint64_t s_t0_ns;

static uint64_t now_ns(void);

static uint64_t now_ns(void)
{
    struct timespec ts;
    (void)clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint64_t)ts.tv_sec * 1000000000u + (uint64_t)ts.tv_nsec;
}

void tilt_uart_write(const uint8_t *const buf, const size_t len)
{
    size_t done = 0u;
    while (done < len) {
        const ssize_t n = write(s_out_fd, buf + done, len - done);
        if (n < 0) {
            if (errno == EINTR || errno == EAGAIN) {
                continue;
            }
            tilt_board_exit(3);
        }
        done += (size_t)n;
    }
}

int32_t tilt_board_read(uint8_t *const buf, const size_t cap, const uint32_t timeout_ms)
{
    struct pollfd p;
    p.fd = s_in_fd;
    p.events = POLLIN;
    p.revents = 0;
    const int r = poll(&p, 1, (int)timeout_ms);
    if (r <= 0) {
        return 0; /* timeout or EINTR */
    }
    const ssize_t n = read(s_in_fd, buf, cap);
    if (n == 0) {
        return TILT_BOARD_EOF;
    }
    if (n < 0) {
        if (errno == EINTR || errno == EAGAIN) {
            return 0;
        }
        return TILT_BOARD_EOF; /* EIO: the pty master closed */
    }
    return (int32_t)n;
}

uint32_t tilt_board_cycles(void)
{
    return (uint32_t)now_ns();
}

uint32_t tilt_board_cost(const uint32_t start_cycles)
{
    return tilt_board_cycles() - start_cycles;
}

uint8_t tilt_board_cost_unit(void)
{
    return (uint8_t)TILT_COST_NS;
}

uint32_t tilt_board_millis(void)
{
    return (uint32_t)((now_ns() - s_t0_ns) / 1000000u);
}

void tilt_board_actuate(const tilt_ctl_out_t *const cmd, const int32_t status)
{
    (void)cmd; /* no actuators on the host */
    (void)status;
}

void tilt_board_exit(const int code)
{
    exit(code);
}

int main(int argc, char **argv)
{
    static tilt_ctl_t ctl;
    static tilt_fw_t fw;
    (void)signal(SIGPIPE, SIG_IGN);
    s_t0_ns = now_ns();
    if (argc == 3 && strcmp(argv[1], "--fd") == 0) {
        s_in_fd = atoi(argv[2]);
        s_out_fd = s_in_fd;
    } else if (argc == 2) {
        const int fd = open(argv[1], O_RDWR | O_NOCTTY);
        if (fd < 0) {
            return 2;
        }
        if (isatty(fd)) {
            struct termios tio;
            if (tcgetattr(fd, &tio) == 0) {
                cfmakeraw(&tio);
                (void)tcsetattr(fd, TCSANOW, &tio);
            }
        }
        s_in_fd = fd;
        s_out_fd = fd;
    } else if (argc != 1) {
        return 2;
    } else {
        /* stdin/stdout */
    }
    if (isatty(s_in_fd)) {
        struct termios tio;
        if (tcgetattr(s_in_fd, &tio) == 0) {
            cfmakeraw(&tio);
            (void)tcsetattr(s_in_fd, TCSANOW, &tio);
        }
    }
    tilt_board_exit(tilt_fw_run(&fw, &ctl));
    return 0;
}
