/*
 * board_mps2.c — the tilt_board.h hooks on QEMU mps2-an386 (Cortex-M4F, CMSDK UART0).
 *
 * Cost counter: SysTick, CLKSOURCE=1 (25 MHz of virtual time), no interrupt, started by
 * tilt_board_cycles() and stopped by tilt_board_cost() around each step. Under
 * `-icount shift=7,align=off,sleep=off` one instruction is 128 ns = 3.2 ticks, so tilt_board_cost
 * returns instructions = round(ticks / 3.2) = (5 * ticks + 8) / 16, exactly (TILT_COST_INSTRUCTIONS;
 * the count includes the two or three instructions of the measurement itself). A step must stay
 * under 2^24 ticks (about 5.2 million instructions). Without -icount the figure is not an
 * instruction count.
 *
 * RX wait: WFI with the UART0 RX interrupt enabled in the UART and the NVIC but masked by PRIMASK
 * (cpsid i in Reset_Handler), so it only wakes the core (TARGET.md: 2-5x faster than polling).
 *
 * Two clock variants (make target m4f / m4f-rt):
 *
 * TILT_MPS2_REALTIME=0 (m4f, the lockstep HIL build, run under -icount sleep=off): no timer runs
 *   while the core sleeps. This matters: under sleep=off QEMU jumps virtual time to the next timer
 *   deadline whenever the core sleeps, so any running timer (SysTick wrap, TIMER0) makes virtual time
 *   race ahead while waiting for a byte and costs host CPU (measured: 100-270 steps/s and hundreds of
 *   spurious failsafe entries, against 800+ steps/s with no running timer). The board clock
 *   (tilt_board_millis) is then the virtual time spent inside measured steps: it stands still while
 *   the core waits, so the failsafe and the periodic heartbeat cannot fire while the host is silent.
 *   tilt_board_read waits for a byte whatever the timeout.
 *
 * TILT_MPS2_REALTIME=1 (m4f-rt, run under -icount ...,sleep=on or without -icount): TIMER0 runs
 *   free (32-bit, 25 MHz) as the board clock, TIMER1 interrupts every millisecond to wake WFI for the
 *   read timeout. With sleep=on idle virtual time follows the host's clock, so the 50 ms failsafe
 *   and the heartbeats behave as on a real board. Step costs are the same instruction counts.
 *
 * Two byte paths (make target m4f / m4f-semihost, m7 / m7-semihost):
 *
 * TILT_LINK_SEMIHOST=0 (m4f, m7): the link is UART0, as on a real board.
 *
 * TILT_LINK_SEMIHOST=1 (m4f-semihost, m7-semihost, emulator only, lockstep clock only): the link is
 *   two host FIFOs through semihosting, a frame per trap (../semihost_link.h, which defines the byte
 *   hooks then); the parser, the protocol and the step are the same code.
 */
#include "tilt_board.h"
#include "tilt_ctl.h"
#include "tilt_fw.h"
#include "mps2.h"
#include "semihost.h"
#include "semihost_link.h"

#ifndef TILT_MPS2_REALTIME
#define TILT_MPS2_REALTIME 0
#endif
#if TILT_LINK_SEMIHOST && TILT_MPS2_REALTIME
#error "the semihosting link has no read timeout: it is for the lockstep clock only"
#endif

#if TILT_MPS2_REALTIME
static uint32_t s_clock_last;    /* TIMER0 value at the last millis update */
#endif
static uint32_t s_clock_rem;     /* ticks not yet counted as a millisecond */
static uint32_t s_millis;

static void clock_init(void);
static void clock_add_ticks(uint32_t ticks);

#if !TILT_LINK_SEMIHOST
void tilt_uart_write(const uint8_t *const buf, const size_t len)
{
    for (size_t i = 0u; i < len; i++) {
        tilt_mps2_uart_putc(buf[i]);
    }
}
#endif

static void clock_init(void)
{
    SYST_CSR = 0x4u; /* CLKSOURCE=1 (processor clock), stopped, no TICKINT */
    SYST_RVR = 0x00FFFFFFu;
    SYST_CVR = 0u;
#if TILT_MPS2_REALTIME
    TIMER_CTRL(TIMER0_BASE) = 0u;
    TIMER_RELOAD(TIMER0_BASE) = 0xFFFFFFFFu;
    TIMER_VALUE(TIMER0_BASE) = 0xFFFFFFFFu;
    TIMER_CTRL(TIMER0_BASE) = TIMER_CTRL_EN;
    s_clock_last = TIMER_VALUE(TIMER0_BASE);
    TIMER_CTRL(TIMER1_BASE) = 0u;
    TIMER_RELOAD(TIMER1_BASE) = TILT_CLOCK_HZ / 1000u - 1u;
    TIMER_VALUE(TIMER1_BASE) = TILT_CLOCK_HZ / 1000u - 1u;
    TIMER_INTCLEAR(TIMER1_BASE) = 1u;
    TIMER_CTRL(TIMER1_BASE) = TIMER_CTRL_EN | TIMER_CTRL_IRQEN;
    NVIC_ISER0 = (1u << UART0_RX_IRQn) | (1u << TIMER1_IRQn);
#else
    NVIC_ISER0 = (1u << UART0_RX_IRQn);
#endif
}

/* Add elapsed 25 MHz ticks to the millisecond clock. */
static void clock_add_ticks(const uint32_t ticks)
{
    const uint32_t per_ms = TILT_CLOCK_HZ / 1000u;
    s_clock_rem += ticks;
    if (s_clock_rem >= per_ms) {
        const uint32_t ms = s_clock_rem / per_ms;
        s_millis += ms;
        s_clock_rem -= ms * per_ms;
    }
}

uint32_t tilt_board_millis(void)
{
#if TILT_MPS2_REALTIME
    const uint32_t now = TIMER_VALUE(TIMER0_BASE);
    clock_add_ticks(s_clock_last - now); /* down counter: elapsed = last - now (mod 2^32) */
    s_clock_last = now;
#endif
    return s_millis;
}

#if !TILT_LINK_SEMIHOST
int32_t tilt_board_read(uint8_t *const buf, const size_t cap, const uint32_t timeout_ms)
{
    (void)cap;
    const uint32_t start = tilt_board_millis();
    for (;;) {
        if ((UART0_STATE & UART_STATE_RXFULL) != 0u) {
            buf[0] = (uint8_t)UART0_DATA;
            return 1;
        }
#if TILT_MPS2_REALTIME
        if ((uint32_t)(tilt_board_millis() - start) >= timeout_ms) {
            return 0;
        }
#else
        (void)start;
        (void)timeout_ms;
#endif
        __asm__ volatile("wfi" ::: "memory");
        /* clear the sources first (level-sensitive), then the NVIC pending bits */
        UART0_INTCLEAR = UART_INT_RX;
#if TILT_MPS2_REALTIME
        TIMER_INTCLEAR(TIMER1_BASE) = 1u;
        NVIC_ICPR0 = (1u << UART0_RX_IRQn) | (1u << TIMER1_IRQn);
#else
        NVIC_ICPR0 = (1u << UART0_RX_IRQn);
#endif
    }
}
#endif

uint32_t tilt_board_cycles(void)
{
    SYST_CVR = 0u;   /* any write clears the counter: it reloads 0xFFFFFF on the next tick */
    SYST_CSR = 0x5u; /* CLKSOURCE=1, ENABLE */
    return SYST_CVR;
}

uint32_t tilt_board_cost(const uint32_t start_cycles)
{
    const uint32_t ticks = (start_cycles - SYST_CVR) & 0x00FFFFFFu; /* down counter */
    SYST_CSR = 0x4u; /* stop: no timer deadline while the core sleeps */
#if !TILT_MPS2_REALTIME
    clock_add_ticks(ticks);
#endif
    return (5u * ticks + 8u) / 16u;
}

uint8_t tilt_board_cost_unit(void)
{
    return (uint8_t)TILT_COST_INSTRUCTIONS;
}

void tilt_board_actuate(const tilt_ctl_out_t *const cmd, const int32_t status)
{
    (void)cmd; /* QEMU has no actuators: a real board writes its ESC/servo outputs here */
    (void)status;
}

void tilt_board_exit(const int code)
{
    tilt_semihost_exit(code);
}

#if defined(TILT_MPS2_LINK_BENCH)
/* Test builds only (tests/hil/test_qemu.py): the instructions the whole firmware spends per step,
 * link included, with no host in the loop. Canned TILT_STEP_IN frames are fed to tilt_fw_rx_byte;
 * TIMER0 (no WFI here, so no time warp) measures from the first byte to the end of the reply. */
static void put_u32(uint32_t v)
{
    char buf[12];
    int i = 11;
    buf[i] = '\0';
    do {
        buf[--i] = (char)('0' + (v % 10u));
        v /= 10u;
    } while (v != 0u && i > 0);
    tilt_semihost_write0(&buf[i]);
}

static void link_bench(tilt_fw_t *const fw, tilt_ctl_t *const ctl)
{
    static mavlink_message_t m;
    static uint8_t frame[MAVLINK_MAX_PACKET_LEN];
    tilt_traj_t tr;
    float x[6];
    float xd[6];
    uint32_t tmax = 0u;
    uint32_t tmin = 0xFFFFFFFFu;
    uint32_t cmax = 0u;
    const uint32_t n = 200u;
    for (int i = 0; i < 6; i++) {
        tr.amplitude[i] = 0.1f;
        tr.frequency[i] = 1.0f;
        tr.phase[i] = 0.0f;
        tr.offset[i] = 0.0f;
    }
    TIMER_CTRL(TIMER0_BASE) = 0u;
    TIMER_RELOAD(TIMER0_BASE) = 0xFFFFFFFFu;
    TIMER_VALUE(TIMER0_BASE) = 0xFFFFFFFFu;
    TIMER_CTRL(TIMER0_BASE) = TIMER_CTRL_EN;
    tilt_fw_init(fw, ctl, 0u);
    (void)mavlink_msg_tilt_traj_pack(255, 190, &m, tr.amplitude, tr.frequency, tr.phase, tr.offset,
                                     0.001f, 0u, 0u);
    uint16_t len = mavlink_msg_to_send_buffer(frame, &m);
    for (uint16_t i = 0u; i < len; i++) {
        tilt_fw_rx_byte(fw, frame[i], 0u);
    }
    for (uint32_t k = 0u; k < n; k++) {
        for (int i = 0; i < 6; i++) {
            x[i] = 0.01f * (float)(int32_t)(k + (uint32_t)i) + 0.5f;
            xd[i] = 0.02f * (float)(int32_t)k - 0.25f;
        }
        (void)mavlink_msg_tilt_step_in_pack(255, 190, &m, k, x, xd);
        len = mavlink_msg_to_send_buffer(frame, &m);
        const uint32_t t0 = TIMER_VALUE(TIMER0_BASE);
        for (uint16_t i = 0u; i < len; i++) {
            tilt_fw_rx_byte(fw, frame[i], 0u);
        }
        const uint32_t ticks = t0 - TIMER_VALUE(TIMER0_BASE);
        tmax = (ticks > tmax) ? ticks : tmax;
        tmin = (ticks < tmin) ? ticks : tmin;
        cmax = (fw->last_cost > cmax) ? fw->last_cost : cmax;
    }
    tilt_semihost_write0("LINKBENCH steps=");
    put_u32(fw->stats.steps);
    tilt_semihost_write0(" total_instr_max=");
    put_u32((5u * tmax + 8u) / 16u);
    tilt_semihost_write0(" total_instr_min=");
    put_u32((5u * tmin + 8u) / 16u);
    tilt_semihost_write0(" ctl_instr_max=");
    put_u32(cmax);
    tilt_semihost_write0("\n");
    tilt_semihost_exit(0);
}
#endif

int main(void)
{
    static tilt_ctl_t ctl;
    static tilt_fw_t fw;
    tilt_mps2_uart_init();
    clock_init();
#if TILT_LINK_SEMIHOST
    tilt_semihost_link_open();
#endif
#if defined(TILT_MPS2_FAULT_TEST)
    /* test builds only (tests/hil/test_qemu.py): an undefined instruction must reach the fault
     * handler, which reports and exits non-zero */
    __asm__ volatile("udf #0");
#endif
#if defined(TILT_MPS2_LINK_BENCH)
    link_bench(&fw, &ctl);
#endif
    return tilt_fw_run(&fw, &ctl);
}
