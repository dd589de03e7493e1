/*
 * semihost.c — Arm semihosting calls (see semihost.h).
 */
#include "semihost.h"

void tilt_semihost_write0(const char *const s)
{
    register uint32_t r0 __asm__("r0") = 0x04u; /* SYS_WRITE0 */
    register const char *r1 __asm__("r1") = s;
    __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
}

void tilt_semihost_put_hex(const uint32_t v)
{
    char s[10];
    for (uint32_t k = 0u; k < 8u; ++k) {
        const uint32_t d = (v >> (28u - 4u * k)) & 0xFu;
        s[k] = (char)((d < 10u) ? ((uint32_t)'0' + d) : ((uint32_t)'a' + d - 10u));
    }
    s[8] = '\n';
    s[9] = '\0';
    tilt_semihost_write0(s);
}

/* One semihosting call with a parameter block: r0 = operation, r1 = block; the result in r0. */
static uint32_t semihost_call(const uint32_t op, const uint32_t *const block)
{
    register uint32_t r0 __asm__("r0") = op;
    register const uint32_t *r1 __asm__("r1") = block;
    __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

static uint32_t str_len(const char *const s)
{
    uint32_t n = 0u;
    while (s[n] != '\0') {
        n++;
    }
    return n;
}

int32_t tilt_semihost_open(const char *const name, const uint32_t mode)
{
    uint32_t block[3];
    block[0] = (uint32_t)(uintptr_t)name;
    block[1] = mode;
    block[2] = str_len(name);
    return (int32_t)semihost_call(0x01u, block); /* SYS_OPEN */
}

uint32_t tilt_semihost_read(const int32_t handle, uint8_t *const buf, const uint32_t len)
{
    uint32_t block[3];
    block[0] = (uint32_t)handle;
    block[1] = (uint32_t)(uintptr_t)buf;
    block[2] = len;
    return semihost_call(0x06u, block); /* SYS_READ */
}

uint32_t tilt_semihost_write(const int32_t handle, const uint8_t *const buf, const uint32_t len)
{
    uint32_t block[3];
    block[0] = (uint32_t)handle;
    block[1] = (uint32_t)(uintptr_t)buf;
    block[2] = len;
    return semihost_call(0x05u, block); /* SYS_WRITE */
}

void tilt_semihost_exit(const int code)
{
    static uint32_t block[2];
    block[0] = 0x20026u; /* ADP_Stopped_ApplicationExit */
    block[1] = (uint32_t)code;
    register uint32_t r0 __asm__("r0") = 0x20u; /* SYS_EXIT_EXTENDED */
    register const uint32_t *r1 __asm__("r1") = block;
    __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
    for (;;) {
        __asm__ volatile("wfi");
    }
}
