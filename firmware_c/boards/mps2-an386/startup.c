/*
 * startup.c — vector table and reset for QEMU mps2-an386 (Cortex-M4F; also the M7's mps2-an500).
 *
 * Reset: enable the FPU before any FP instruction, copy .data, zero .bss (cortex_m.c), call main
 * with interrupts masked, exit with its status through semihosting. Faults (cortex_m.c's handlers):
 * the report goes through semihosting (QEMU's stderr) and the UART, then exit TILT_FAULT_EXIT.
 */
#include <stdint.h>

#include "cortex_m.h"
#include "mps2.h"
#include "semihost.h"

extern uint32_t _estack;
extern int main(void);

void Reset_Handler(void);

/* Intentional deviation (MISRA 11.1): the vector table mixes the stack address with handlers. */
typedef void (*tilt_vector_t)(void);
__attribute__((section(".isr_vector"), used))
static const tilt_vector_t s_vectors[16 + 32] = {
    (tilt_vector_t)(uintptr_t)&_estack,
    Reset_Handler,
    Default_Handler,   /* NMI */
    HardFault_Handler, /* HardFault */
    HardFault_Handler, /* MemManage */
    HardFault_Handler, /* BusFault */
    HardFault_Handler, /* UsageFault */
    0, 0, 0, 0,
    Default_Handler,   /* SVC */
    Default_Handler,   /* DebugMon */
    0,
    Default_Handler,   /* PendSV */
    Default_Handler,   /* SysTick */
    /* IRQ 0..31: all masked by PRIMASK, they only wake WFI; a handler running is a bug */
    Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
    Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
    Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
    Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
    Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
    Default_Handler, Default_Handler,
};

void Reset_Handler(void)
{
    tilt_cm_enable_fpu();
    tilt_cm_init_ram();
    __asm__ volatile("cpsid i" ::: "memory"); /* interrupts only wake WFI, handlers never run */
    const int code = main();
    tilt_semihost_exit(code);
}

/* the UART may not be set up yet (a fault before main): writing DATA with TX off would hang */
void tilt_startup_fault_begin(void)
{
    tilt_mps2_uart_init();
}

void tilt_startup_fault_puts(const char *s)
{
    tilt_semihost_write0(s);
    while (*s != '\0') {
        tilt_mps2_uart_putc((uint8_t)*s++);
    }
}

void tilt_startup_fault_stop(const int code)
{
    tilt_semihost_exit(code);
}
