/*
 * stm32f405.h — the STM32F405 registers this board uses (RM0090), and the board's own interface
 * between its start-up, clock, USART and hooks files.
 *
 * QEMU 7.2's netduinoplus2 (probed, /work/shared/TARGET.md): flash at 0x08000000 (aliased at 0),
 * SRAM at 0x20000000 (QEMU maps 192 KiB there; the part has 128 KiB), no CCM at 0x10000000 (an access
 * is a BusFault), USART1 on the first -serial, RCC, FLASH, PWR and GPIO unimplemented (reads 0,
 * writes ignored), SysTick on a fixed 168 MHz clock, DWT CYCCNT reads 0.
 */
#ifndef TILT_STM32F405_H_INCLUDED
#define TILT_STM32F405_H_INCLUDED

#include <stdbool.h>
#include <stdint.h>

#define TILT_REG(addr) (*(volatile uint32_t *)(addr))

/* RCC (RM0090 section 7.3) */
#define RCC_BASE          0x40023800u
#define RCC_CR            TILT_REG(RCC_BASE + 0x00u)
#define RCC_PLLCFGR       TILT_REG(RCC_BASE + 0x04u)
#define RCC_CFGR          TILT_REG(RCC_BASE + 0x08u)
#define RCC_AHB1ENR       TILT_REG(RCC_BASE + 0x30u)
#define RCC_APB1ENR       TILT_REG(RCC_BASE + 0x40u)
#define RCC_APB2ENR       TILT_REG(RCC_BASE + 0x44u)
#define RCC_CR_HSION      (1u << 0)
#define RCC_CR_HSEON      (1u << 16)
#define RCC_CR_HSERDY     (1u << 17)
#define RCC_CR_PLLON      (1u << 24)
#define RCC_CR_PLLRDY     (1u << 25)
#define RCC_PLLCFGR_SRC_HSE (1u << 22)
#define RCC_CFGR_SW_MASK  0x3u
#define RCC_CFGR_SW_PLL   0x2u
#define RCC_CFGR_SWS_MASK 0xCu
#define RCC_CFGR_SWS_PLL  0x8u
#define RCC_CFGR_PPRE1_DIV4 (0x5u << 10)
#define RCC_CFGR_PPRE2_DIV2 (0x4u << 13)
#define RCC_AHB1ENR_GPIOAEN (1u << 0)
#define RCC_APB1ENR_PWREN (1u << 28)
#define RCC_APB2ENR_USART1EN (1u << 4)

/* PWR: voltage scale 1, needed above 144 MHz (RM0090 5.4.1) */
#define PWR_CR            TILT_REG(0x40007000u)
#define PWR_CR_VOS        (1u << 14)

/* Flash interface: 5 wait states at 168 MHz and 2.7-3.6 V (RM0090 table 10), prefetch and caches */
#define FLASH_ACR         TILT_REG(0x40023C00u)
#define FLASH_ACR_LATENCY_5WS 0x5u
#define FLASH_ACR_LATENCY_MASK 0x7u
#define FLASH_ACR_PRFTEN  (1u << 8)
#define FLASH_ACR_ICEN    (1u << 9)
#define FLASH_ACR_DCEN    (1u << 10)

/* GPIOA: USART1 TX on PA9, RX on PA10, alternate function 7 */
#define GPIOA_BASE        0x40020000u
#define GPIOA_MODER       TILT_REG(GPIOA_BASE + 0x00u)
#define GPIOA_OSPEEDR     TILT_REG(GPIOA_BASE + 0x08u)
#define GPIOA_PUPDR       TILT_REG(GPIOA_BASE + 0x0Cu)
#define GPIOA_AFRH        TILT_REG(GPIOA_BASE + 0x24u)

/* USART1 (RM0090 section 30.6) */
#define USART1_BASE       0x40011000u
#define USART1_SR         TILT_REG(USART1_BASE + 0x00u)
#define USART1_DR         TILT_REG(USART1_BASE + 0x04u)
#define USART1_BRR        TILT_REG(USART1_BASE + 0x08u)
#define USART1_CR1        TILT_REG(USART1_BASE + 0x0Cu)
#define USART1_CR2        TILT_REG(USART1_BASE + 0x10u)
#define USART1_CR3        TILT_REG(USART1_BASE + 0x14u)
#define USART_SR_ORE      (1u << 3)
#define USART_SR_RXNE     (1u << 5)
#define USART_SR_TXE      (1u << 7)
#define USART_CR1_RE      (1u << 2)
#define USART_CR1_TE      (1u << 3)
#define USART_CR1_RXNEIE  (1u << 5)
#define USART_CR1_UE      (1u << 13)
#define USART1_IRQn       37u

/* Cortex-M4 system control space */
#define SYST_CSR          TILT_REG(0xE000E010u)
#define SYST_RVR          TILT_REG(0xE000E014u)
#define SYST_CVR          TILT_REG(0xE000E018u)
#define SYST_CSR_ENABLE   (1u << 0)
#define SYST_CSR_TICKINT  (1u << 1)
#define SYST_CSR_CLKSOURCE (1u << 2)
#define NVIC_ISER(n)      TILT_REG(0xE000E100u + 4u * (n))
#define NVIC_ICPR(n)      TILT_REG(0xE000E280u + 4u * (n))
#define SCB_SHPR3         TILT_REG(0xE000ED20u)
#define DEMCR             TILT_REG(0xE000EDFCu)
#define DEMCR_TRCENA      (1u << 24)
#define DWT_CTRL          TILT_REG(0xE0001000u)
#define DWT_CYCCNT        TILT_REG(0xE0001004u)
#define DWT_CTRL_CYCCNTENA (1u << 0)

/* The link's baud rate (8N1); override with -DTILT_F405_BAUD=... */
#ifndef TILT_F405_BAUD
#define TILT_F405_BAUD    921600u
#endif

#define TILT_F405_HSI_HZ  16000000u
#define TILT_F405_HSE_HZ  8000000u
#define TILT_F405_SYSCLK_HZ 168000000u
/* Under QEMU, SysTick (CLKSOURCE=1) runs at a fixed 168 MHz of virtual time whatever RCC says. */
#define TILT_F405_QEMU_SYSTICK_HZ 168000000u
/* Bound of every ready-bit wait of the clock set-up. Each poll is a peripheral read, a test and a
 * branch: at least 4 cycles, so 200,000 polls last at least 50 ms at the 16 MHz HSI (ST's own HSE
 * start-up timeout is 100 ms at up to 168 MHz; a crystal starts in 2-10 ms, the PLL locks in
 * under 0.2 ms). Under QEMU, where no ready bit ever sets, the wait ends after about 1 ms. */
#define TILT_F405_READY_POLLS 200000u

/* The outcome of the clock set-up (clock_stm32f405.c), kept for the board to report. */
typedef enum {
    TILT_F405_CLOCK_PLL_HSE = 0, /* 168 MHz from the 8 MHz crystal (the design) */
    TILT_F405_CLOCK_PLL_HSI = 1, /* 168 MHz from the 16 MHz HSI: no crystal started */
    TILT_F405_CLOCK_HSI = 2      /* 16 MHz HSI: the PLL did not lock, or the flash wait states did not
                                    read back (the emulator: RCC and FLASH are not modelled) */
} tilt_f405_clock_source_t;

typedef struct {
    tilt_f405_clock_source_t source;
    uint32_t sysclk_hz;
    uint32_t pclk2_hz;      /* USART1's clock */
    uint32_t hse_polls;     /* polls spent waiting for HSERDY (TILT_F405_READY_POLLS: timed out) */
    uint32_t pll_polls;
    uint32_t switch_polls;
    bool hse_ready;
    bool pll_ready;
    bool flash_latency_ok;
    bool switched;
} tilt_f405_clock_t;

/* Set by Reset_Handler (startup_stm32f405.c) before main. */
extern tilt_f405_clock_t tilt_f405_clock;
/* True when DWT CYCCNT does not count: the emulator (QEMU models no DWT). Then step costs are
 * instructions (SysTick under -icount), and exits and fault reports go through semihosting, which
 * on silicon without a debugger would be a fault of its own. */
extern bool tilt_f405_emulated;

void tilt_f405_clock_init(tilt_f405_clock_t *out);
void tilt_f405_usart_init(uint32_t pclk2_hz, uint32_t baud);
void tilt_f405_usart_putc(uint8_t c);

#endif /* TILT_STM32F405_H_INCLUDED */
