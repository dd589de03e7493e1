/*
 * board_stm32f405.c — the tilt_board.h hooks on the STM32F405 (USART1, SysTick, DWT), on silicon
 * and under QEMU's netduinoplus2. Which of the two it runs on is found at reset (startup: DWT CYCCNT
 * counts on silicon only); the image is the same.
 *
 * Silicon:
 *   - step cost: DWT CYCCNT, core clock cycles (TILT_COST_CYCLES), the cycles of tilt_ctl_step plus
 *     the SysTick interrupts that fall inside it (about 30 cycles each, one per millisecond);
 *   - board clock: SysTick interrupt every millisecond (SYSCLK / 1000, the lowest priority)
 *     incrementing the millisecond count; interrupts unmasked, only SysTick enabled;
 *   - RX: USART1 polled (SR.RXNE, then DR: the pair also clears an overrun) until the timeout.
 * Emulator (QEMU 7.2, run under -icount shift=7,align=off,sleep=off as the lockstep HIL does):
 *   - step cost: instructions, as on mps2-an386: SysTick (CLKSOURCE=1, a fixed 168 MHz of virtual
 *     time in QEMU) runs only inside the step; one instruction is 128 ns = 21.504 ticks, so
 *     instructions = round(ticks / 21.504) = (125 ticks + 1344) / 2688 (TILT_COST_INSTRUCTIONS);
 *   - board clock: the virtual time spent inside steps (no timer runs while the core waits: under
 *     sleep=off a running timer makes virtual time race while the host thinks; see mps2-an386);
 *   - RX: WFI, woken by the USART1 interrupt (enabled in the USART and the NVIC, masked by PRIMASK);
 *     waits for a byte whatever the timeout, as the lockstep HIL needs.
 *
 * Byte path: USART1 (make f405, f405-qemu), or, in the emulator-only lockstep build f405-semihost
 * (TILT_LINK_SEMIHOST=1, linked for QEMU as f405-qemu), two host FIFOs through semihosting, a frame
 * per trap (../semihost_link.h, which defines the byte hooks then); the step code is the same.
 *
 * Memory: the controller state and the link's state live in the CCM (zero-wait, CPU only; this
 * firmware uses no DMA), with the stack; .data and the rest of .bss in SRAM (stm32f405.ld).
 * Boot report: two MAVLink STATUSTEXT messages before the first HEARTBEAT, the clock set-up's
 * outcome and the cost unit (the host skips them in the protocol and keeps them for the user).
 */
#include "tilt_board.h"
#include "tilt_ctl.h"
#include "tilt_fw.h"
#include "semihost.h"
#include "semihost_link.h"
#include "stm32f405.h"

#define TILT_CCM __attribute__((section(".bss.tilt_ccm")))

static volatile uint32_t s_tick_ms;   /* silicon: SysTick interrupts */
static uint32_t s_emu_rem;            /* emulator: SysTick ticks not yet counted as a millisecond */
static uint32_t s_emu_ms;

void SysTick_Handler(void);
static void report_boot(void);
static void send_text(uint8_t severity, const char *text);
static size_t append(char *buf, size_t at, size_t cap, const char *s);
static size_t append_u32(char *buf, size_t at, size_t cap, uint32_t v);

void SysTick_Handler(void)
{
    s_tick_ms++;
}

#if !TILT_LINK_SEMIHOST
void tilt_uart_write(const uint8_t *const buf, const size_t len)
{
    for (size_t i = 0u; i < len; i++) {
        tilt_f405_usart_putc(buf[i]);
    }
}
#endif

uint32_t tilt_board_millis(void)
{
    return tilt_f405_emulated ? s_emu_ms : s_tick_ms;
}

#if !TILT_LINK_SEMIHOST
int32_t tilt_board_read(uint8_t *const buf, const size_t cap, const uint32_t timeout_ms)
{
    (void)cap;
    if (!tilt_f405_emulated) {
        const uint32_t start = tilt_board_millis();
        for (;;) {
            if ((USART1_SR & USART_SR_RXNE) != 0u) {
                buf[0] = (uint8_t)USART1_DR;
                return 1;
            }
            if ((uint32_t)(tilt_board_millis() - start) >= timeout_ms) {
                return 0;
            }
        }
    }
    for (;;) {
        /* clear the pending bit first: a byte that arrives after this pends it again (the line
         * rises), so the WFI below cannot sleep through it */
        NVIC_ICPR(USART1_IRQn / 32u) = 1u << (USART1_IRQn % 32u);
        if ((USART1_SR & USART_SR_RXNE) != 0u) {
            buf[0] = (uint8_t)USART1_DR;
            return 1;
        }
        __asm__ volatile("wfi" ::: "memory");
    }
}
#endif

uint32_t tilt_board_cycles(void)
{
    if (!tilt_f405_emulated) {
        return DWT_CYCCNT;
    }
    SYST_CVR = 0u; /* any write clears the counter: it reloads 0xFFFFFF on the next tick */
    SYST_CSR = SYST_CSR_CLKSOURCE | SYST_CSR_ENABLE;
    return SYST_CVR;
}

uint32_t tilt_board_cost(const uint32_t start_cycles)
{
    if (!tilt_f405_emulated) {
        return DWT_CYCCNT - start_cycles; /* wraps after 25.6 s at 168 MHz: far beyond a step */
    }
    const uint32_t ticks = (start_cycles - SYST_CVR) & 0x00FFFFFFu; /* down counter */
    SYST_CSR = SYST_CSR_CLKSOURCE; /* stop: no timer deadline while the core sleeps */
    const uint32_t per_ms = TILT_F405_QEMU_SYSTICK_HZ / 1000u;
    s_emu_rem += ticks;
    if (s_emu_rem >= per_ms) {
        const uint32_t ms = s_emu_rem / per_ms;
        s_emu_ms += ms;
        s_emu_rem -= ms * per_ms;
    }
    return (125u * ticks + 1344u) / 2688u; /* ticks < 2^24, so 125 ticks fits 32 bits */
}

uint8_t tilt_board_cost_unit(void)
{
    return (uint8_t)(tilt_f405_emulated ? TILT_COST_INSTRUCTIONS : TILT_COST_CYCLES);
}

void tilt_board_actuate(const tilt_ctl_out_t *const cmd, const int32_t status)
{
    (void)cmd; /* a flight board writes its ESC and servo outputs (timer PWM or DShot) here */
    (void)status;
}

void tilt_board_exit(const int code)
{
    /* A board cannot switch itself off: the outputs go safe, and the start-up's stop() halts
     * (on the emulator, the semihosting exit with this status). */
    tilt_ctl_out_t safe;
    tilt_ctl_safe_output(&safe);
    tilt_board_actuate(&safe, TILT_FW_FAILSAFE);
    if (tilt_f405_emulated) {
        tilt_semihost_exit(code);
    }
    for (;;) {
        __asm__ volatile("wfi");
    }
}

static void send_text(const uint8_t severity, const char *const text)
{
    mavlink_message_t msg;
    uint8_t frame[MAVLINK_MAX_PACKET_LEN];
    (void)mavlink_msg_statustext_pack(TILT_FW_SYSID, TILT_FW_COMPID, &msg, severity, text, 0u, 0u);
    const uint16_t len = mavlink_msg_to_send_buffer(frame, &msg);
    tilt_uart_write(frame, len);
}

/* Text into buf[0..cap-1] from position at, NUL-terminated, truncated at cap - 1: the new end. */
static size_t append(char *const buf, size_t at, const size_t cap, const char *s)
{
    while (*s != '\0' && at + 1u < cap) {
        buf[at++] = *s++;
    }
    buf[at] = '\0';
    return at;
}

static size_t append_u32(char *const buf, const size_t at, const size_t cap, uint32_t v)
{
    char digits[11];
    size_t i = sizeof(digits) - 1u;
    digits[i] = '\0';
    do {
        digits[--i] = (char)('0' + (char)(v % 10u));
        v /= 10u;
    } while (v != 0u && i > 0u);
    return append(buf, at, cap, &digits[i]);
}

static void report_boot(void)
{
    static const char *const source[] = {"PLL/HSE 8 MHz", "PLL/HSI (no HSE)", "HSI (no PLL)"};
    const tilt_f405_clock_t *const c = &tilt_f405_clock;
    char text[51]; /* STATUSTEXT's 50 characters and a NUL */
    size_t n = append(text, 0u, sizeof(text), "clock ");
    n = append_u32(text, n, sizeof(text), c->sysclk_hz / 1000000u);
    n = append(text, n, sizeof(text), " MHz ");
    n = append(text, n, sizeof(text), source[c->source]);
    n = append(text, n, sizeof(text), " polls ");
    n = append_u32(text, n, sizeof(text), c->hse_polls);
    n = append(text, n, sizeof(text), "/");
    (void)append_u32(text, n, sizeof(text), c->pll_polls);
    send_text(c->source == TILT_F405_CLOCK_PLL_HSE ? MAV_SEVERITY_INFO : MAV_SEVERITY_WARNING, text);
    send_text(MAV_SEVERITY_INFO, tilt_f405_emulated ? "emulated (no DWT): cost in instructions"
                                                    : "silicon: cost in DWT cycles");
}

int main(void)
{
    static tilt_ctl_t ctl TILT_CCM;
    static tilt_fw_t fw TILT_CCM;
    tilt_f405_usart_init(tilt_f405_clock.pclk2_hz, TILT_F405_BAUD);
    SYST_CSR = SYST_CSR_CLKSOURCE; /* stopped */
    SYST_CVR = 0u;
    if (tilt_f405_emulated) {
        SYST_RVR = 0x00FFFFFFu;
        NVIC_ISER(USART1_IRQn / 32u) = 1u << (USART1_IRQn % 32u);
    } else {
        SYST_RVR = tilt_f405_clock.sysclk_hz / 1000u - 1u;
        SCB_SHPR3 |= 0xFFu << 24; /* SysTick at the lowest priority */
        SYST_CSR = SYST_CSR_CLKSOURCE | SYST_CSR_TICKINT | SYST_CSR_ENABLE;
        __asm__ volatile("cpsie i" ::: "memory");
    }
#if defined(TILT_BOARD_FAULT_TEST)
    /* test builds only (tests/hil/test_boards.py): an undefined instruction must reach the fault
     * handler, which reports and exits non-zero */
    __asm__ volatile("udf #0");
#endif
#if TILT_LINK_SEMIHOST
    tilt_semihost_link_open();
#endif
    report_boot(); /* before the loop's HEARTBEAT: the host takes any message, waits for that one */
    return tilt_fw_run(&fw, &ctl);
}
