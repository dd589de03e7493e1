/*
 * QEMU mps2-an386 (Cortex-M4F): 4 MiB at 0x0 (code and vectors; RAM in QEMU) and 4 MiB at
 * 0x20000000 (data). The stack is reserved right after .bss (TILT_STACK_SIZE) instead of at the top
 * of the 4 MiB, so that data + bss + stack is the RAM a real part (192 KiB) would need.
 * 0x21000000 (PSRAM) is not implemented by QEMU and is not used.
 */
ENTRY(Reset_Handler)

TILT_STACK_SIZE = DEFINED(TILT_STACK_SIZE) ? TILT_STACK_SIZE : 16K;

MEMORY
{
    FLASH (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
    RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}

SECTIONS
{
    .isr_vector : { KEEP(*(.isr_vector)) } > FLASH

    .text :
    {
        *(.text .text.*)
        *(.rodata .rodata.*)
        . = ALIGN(4);
    } > FLASH

    .ARM.extab : { *(.ARM.extab* .gnu.linkonce.armextab.*) } > FLASH
    .ARM.exidx : { *(.ARM.exidx* .gnu.linkonce.armexidx.*) } > FLASH

    _sidata = LOADADDR(.data);
    .data :
    {
        . = ALIGN(4);
        _sdata = .;
        *(.data .data.*)
        . = ALIGN(4);
        _edata = .;
    } > RAM AT> FLASH

    .bss (NOLOAD) :
    {
        . = ALIGN(4);
        _sbss = .;
        *(.bss .bss.* COMMON)
        . = ALIGN(4);
        _ebss = .;
    } > RAM

    .stack (NOLOAD) :
    {
        . = ALIGN(8);
        _sstack = .;
        . = . + TILT_STACK_SIZE;
        . = ALIGN(8);
        _estack = .;
    } > RAM

    end = _estack;   /* for newlib's _sbrk, never called: no heap */
    _end = end;
}
