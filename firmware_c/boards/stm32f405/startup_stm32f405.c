/*
 * startup_stm32f405.c — vector table, reset and fault handlers for the STM32F405 (Cortex-M4F).
 *
 * Reset: enable the FPU (CPACR CP10/CP11 full access, DSB, ISB) before any FP instruction, copy
 * .data, zero .bss and the CCM's .bss, tell silicon from the emulator (below), set up the clock
 * (clock_stm32f405.c: 168 MHz, bounded waits), call main with interrupts masked (PRIMASK; the board
 * unmasks what it uses), exit with main's status.
 *
 * Silicon or emulator: DWT CYCCNT is started and read back after a few instructions. It counts on
 * every STM32F405; QEMU does not model the DWT (it reads 0). Only the emulated build may use
 * semihosting (a bkpt 0xab without a debugger is a fault of its own on silicon), so exits and fault
 * reports take that path only when tilt_f405_emulated is set; on silicon a fault is reported on the
 * UART and the core stops there (a flight controller's watchdog would reset it; none is armed here).
 *
 * Faults (cortex_m.c's handlers): the fault registers and the stacked PC on the UART (and semihosting
 * when emulated), then exit TILT_FAULT_EXIT.
 */
#include <stdint.h>

#include "cortex_m.h"
#include "semihost.h"
#include "stm32f405.h"

extern uint32_t _sccm_bss, _eccm_bss, _estack;
extern int main(void);

tilt_f405_clock_t tilt_f405_clock;
bool tilt_f405_emulated;

void Reset_Handler(void);
void SysTick_Handler(void);

static bool cycle_counter_runs(void);
static void stop(int code) __attribute__((noreturn));

/* Intentional deviation (MISRA 11.1): the vector table mixes the stack address with handlers.
 * 16 system entries and the F405's 82 interrupts (RM0090 table 61: IRQ 0 WWDG .. 81 FPU). */
typedef void (*tilt_vector_t)(void);
#define D Default_Handler
__attribute__((section(".isr_vector"), used))
static const tilt_vector_t s_vectors[16 + 82] = {
    (tilt_vector_t)(uintptr_t)&_estack,
    Reset_Handler,
    Default_Handler,   /* NMI */
    HardFault_Handler, /* HardFault */
    HardFault_Handler, /* MemManage */
    HardFault_Handler, /* BusFault (a CCM stack overflow lands below 0x10000000: here) */
    HardFault_Handler, /* UsageFault */
    0, 0, 0, 0,
    Default_Handler,   /* SVC */
    Default_Handler,   /* DebugMon */
    0,
    Default_Handler,   /* PendSV */
    SysTick_Handler,   /* the board's millisecond tick on silicon */
    /* IRQ 0..81: masked by PRIMASK on the emulator (they only wake WFI), never enabled in the NVIC
     * on silicon; a handler running is a bug */
    D, D, D, D, D, D, D, D, D, D, D, D, D, D, D, D, D, D, D, D, D, D, D, D, D, D, D, D, D, D,
    D, D, D, D, D, D, D, D, D, D, D, D, D, D, D, D, D, D, D, D, D, D, D, D, D, D, D, D, D, D,
    D, D, D, D, D, D, D, D, D, D, D, D, D, D, D, D, D, D, D, D, D, D,
};
#undef D

/* DWT CYCCNT started, then read after a few instructions: 0 means no cycle counter (QEMU). */
static bool cycle_counter_runs(void)
{
    DEMCR |= DEMCR_TRCENA;
    DWT_CYCCNT = 0u;
    DWT_CTRL |= DWT_CTRL_CYCCNTENA;
    __asm__ volatile("nop\n\tnop\n\tnop\n\tnop" ::: "memory");
    return DWT_CYCCNT != 0u;
}

void Reset_Handler(void)
{
    tilt_cm_enable_fpu();
    tilt_cm_init_ram();
    tilt_cm_zero_words(&_sccm_bss, &_eccm_bss);
    __asm__ volatile("cpsid i" ::: "memory");
    tilt_f405_emulated = !cycle_counter_runs();
    tilt_f405_clock_init(&tilt_f405_clock);
    stop(main());
}

static void stop(const int code)
{
    if (tilt_f405_emulated) {
        tilt_semihost_exit(code);
    }
    for (;;) {
        __asm__ volatile("wfi");
    }
}

/* SysTick: the board's millisecond tick on silicon, defined in board_stm32f405.c; a program without
 * it reports the exception as any other (a branch: the stacked frame stays the exception's). */
__attribute__((weak, naked)) void SysTick_Handler(void)
{
    __asm__ volatile("b Default_Handler\n\t");
}

void tilt_startup_fault_begin(void)
{
}

void tilt_startup_fault_puts(const char *s)
{
    if (tilt_f405_emulated) {
        tilt_semihost_write0(s);
    }
    while (*s != '\0') {
        tilt_f405_usart_putc((uint8_t)*s++);
    }
}

void tilt_startup_fault_stop(const int code)
{
    stop(code);
}
