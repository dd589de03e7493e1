/*
 * mps2.h — the few QEMU mps2-an386 registers this board uses (see /work/shared/TARGET.md).
 */
#ifndef TILT_MPS2_H_INCLUDED
#define TILT_MPS2_H_INCLUDED

#include <stdint.h>

#define TILT_REG(addr) (*(volatile uint32_t *)(addr))

/* CMSDK APB UART0 */
#define UART0_BASE        0x40004000u
#define UART0_DATA        TILT_REG(UART0_BASE + 0x00u)
#define UART0_STATE       TILT_REG(UART0_BASE + 0x04u)
#define UART0_CTRL        TILT_REG(UART0_BASE + 0x08u)
#define UART0_INTCLEAR    TILT_REG(UART0_BASE + 0x0Cu)
#define UART0_BAUDDIV     TILT_REG(UART0_BASE + 0x10u)
#define UART_STATE_TXFULL 0x1u
#define UART_STATE_RXFULL 0x2u
#define UART_STATE_OVR    0xCu
#define UART_CTRL_TXEN    0x1u
#define UART_CTRL_RXEN    0x2u
#define UART_CTRL_RXIRQ   0x8u
#define UART_INT_RX       0x2u
#define UART0_RX_IRQn     0u

/* CMSDK APB timers (32-bit down counters at 25 MHz) */
#define TIMER0_BASE       0x40000000u
#define TIMER1_BASE       0x40001000u
#define TIMER_CTRL(b)     TILT_REG((b) + 0x00u)
#define TIMER_VALUE(b)    TILT_REG((b) + 0x04u)
#define TIMER_RELOAD(b)   TILT_REG((b) + 0x08u)
#define TIMER_INTCLEAR(b) TILT_REG((b) + 0x0Cu)
#define TIMER_CTRL_EN     0x1u
#define TIMER_CTRL_IRQEN  0x8u
#define TIMER1_IRQn       9u

/* System control space */
#define SYST_CSR          TILT_REG(0xE000E010u)
#define SYST_RVR          TILT_REG(0xE000E014u)
#define SYST_CVR          TILT_REG(0xE000E018u)
#define NVIC_ISER0        TILT_REG(0xE000E100u)
#define NVIC_ICPR0        TILT_REG(0xE000E280u)

#define TILT_CLOCK_HZ     25000000u   /* SysTick CLKSOURCE=1 and the APB timers, virtual time */

void tilt_mps2_uart_init(void);
void tilt_mps2_uart_putc(uint8_t c);

#endif /* TILT_MPS2_H_INCLUDED */
