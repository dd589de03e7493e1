/*
 * cortex_m.c — the start-up code every Cortex-M board shares (cortex_m.h). No libc start-up
 * (-nostartfiles): nothing here needs constructors, so __libc_init_array is not called.
 */
#include "cortex_m.h"

extern uint32_t _sidata, _sdata, _edata, _sbss, _ebss;

void tilt_cm_enable_fpu(void)
{
    SCB_CPACR |= (0xFu << 20);
    __asm__ volatile("dsb\n\tisb" ::: "memory");
}

void tilt_cm_zero_words(uint32_t *const from, const uint32_t *const to)
{
    /* volatile: keep gcc from turning the loop into a library call (memset) before .data exists */
    for (volatile uint32_t *dst = from; dst < to; dst++) {
        *dst = 0u;
    }
}

void tilt_cm_init_ram(void)
{
    volatile const uint32_t *src = &_sidata;
    volatile uint32_t *dst = &_sdata;
    while (dst < &_edata) {
        *dst++ = *src++;
    }
    tilt_cm_zero_words(&_sbss, &_ebss);
}

__attribute__((naked)) void HardFault_Handler(void)
{
    __asm__ volatile(
        "tst lr, #4\n\t"
        "ite eq\n\t"
        "mrseq r0, msp\n\t"
        "mrsne r0, psp\n\t"
        "mrs r1, ipsr\n\t"
        "b tilt_fault_report\n\t");
}

__attribute__((naked)) void Default_Handler(void)
{
    __asm__ volatile(
        "mrs r0, msp\n\t"
        "mrs r1, ipsr\n\t"
        "b tilt_fault_report\n\t");
}

static void put_hex(const char *const label, const uint32_t v)
{
    static const char digits[] = "0123456789abcdef";
    char buf[12];
    buf[0] = '0';
    buf[1] = 'x';
    for (int i = 0; i < 8; i++) {
        buf[2 + i] = digits[(v >> (28 - 4 * i)) & 0xFu];
    }
    buf[10] = ' ';
    buf[11] = '\0';
    tilt_startup_fault_puts(label);
    tilt_startup_fault_puts(buf);
}

void tilt_fault_report(const uint32_t *const frame, const uint32_t kind)
{
    tilt_startup_fault_begin();
    tilt_startup_fault_puts("\nFAULT exc=");
    put_hex("", kind);
    put_hex("cfsr=", SCB_CFSR);
    put_hex("hfsr=", SCB_HFSR);
    put_hex("mmfar=", SCB_MMFAR);
    put_hex("bfar=", SCB_BFAR);
    put_hex("pc=", frame[6]);
    put_hex("lr=", frame[5]);
    tilt_startup_fault_puts("\n");
    tilt_startup_fault_stop(TILT_FAULT_EXIT);
}
