/*
 * semihost.h — Arm semihosting for the emulated boards (QEMU with -semihosting-config enable=on):
 * text to QEMU's stderr, host files (the emulator-only link, semihost_link.c) and an exit with a
 * status. Board-independent (Cortex-M bkpt 0xab). Without semihosting enabled a bkpt halts the
 * core: only the emulated builds use these.
 */
#ifndef TILT_SEMIHOST_H_INCLUDED
#define TILT_SEMIHOST_H_INCLUDED

#include <stdint.h>

/* SYS_WRITE0: a NUL-terminated string to the host (QEMU's stderr). */
void tilt_semihost_write0(const char *s);
/* v as 8 hex digits and a newline (for benchmark programs that print counts). */
void tilt_semihost_put_hex(uint32_t v);
/* SYS_OPEN: a host file (QEMU: relative to its working directory) in ISO C fopen mode `mode`
 * (0 "r", 4 "w"; Arm semihosting numbering); the handle, or -1. */
int32_t tilt_semihost_open(const char *name, uint32_t mode);
/* SYS_READ: up to len bytes from handle into buf; the host blocks until at least one byte (a pipe)
 * or end of file. Returns the number of bytes NOT read (len: end of file). */
uint32_t tilt_semihost_read(int32_t handle, uint8_t *buf, uint32_t len);
/* SYS_WRITE: len bytes to handle; the number of bytes NOT written (0: all). */
uint32_t tilt_semihost_write(int32_t handle, const uint8_t *buf, uint32_t len);
/* SYS_EXIT_EXTENDED: QEMU exits with `code`. */
void tilt_semihost_exit(int code) __attribute__((noreturn));

#endif /* TILT_SEMIHOST_H_INCLUDED */
