/*
 * cortex_m.h — what every Cortex-M board's start-up shares (ARMv7-M: the architecture's System
 * Control Block, the same on the M4F and the M7): FPU access, the C run-time's RAM set-up, the fault
 * handlers and the fault report. A board's start-up file keeps its vector table and Reset_Handler
 * and supplies the three tilt_startup_fault_* hooks (where the report goes, how the core stops).
 */
#ifndef TILT_CORTEX_M_H_INCLUDED
#define TILT_CORTEX_M_H_INCLUDED

#include <stdint.h>

#define TILT_SCB_REG(addr) (*(volatile uint32_t *)(uintptr_t)(addr))
#define SCB_CPACR         TILT_SCB_REG(0xE000ED88u)
#define SCB_CFSR          TILT_SCB_REG(0xE000ED28u)
#define SCB_HFSR          TILT_SCB_REG(0xE000ED2Cu)
#define SCB_MMFAR         TILT_SCB_REG(0xE000ED34u)
#define SCB_BFAR          TILT_SCB_REG(0xE000ED38u)

#define TILT_FAULT_EXIT 70   /* the exit status of a fault report (emulated boards) */

/* CP10/CP11 full access, then DSB, ISB: before the first FP instruction (QEMU raises UsageFault
 * NOCP otherwise). */
void tilt_cm_enable_fpu(void);
/* .data from its load address, .bss zeroed (the linker scripts' _sidata, _sdata, _edata, _sbss, _ebss). */
void tilt_cm_init_ram(void);
/* Zero the words [from, to): another zero-initialised section (the F405's CCM .bss). */
void tilt_cm_zero_words(uint32_t *from, const uint32_t *to);

/* The vector table's handlers: both report the stacked frame and the exception number. */
void HardFault_Handler(void);
void Default_Handler(void);
/* The fault registers, the stacked PC and LR through the hooks, then tilt_startup_fault_stop. */
void tilt_fault_report(const uint32_t *frame, uint32_t kind) __attribute__((noreturn));

/* The board's hooks: make the report's output usable (e.g. a UART not set up yet), write text,
 * stop the core with a status (QEMU: semihosting exit). */
void tilt_startup_fault_begin(void);
void tilt_startup_fault_puts(const char *s);
void tilt_startup_fault_stop(int code) __attribute__((noreturn));

#endif /* TILT_CORTEX_M_H_INCLUDED */
