/* Memory map of the MPS2 AN386 (Cortex-M4F) as modelled by qemu-system-arm -M mps2-an386:
   4 MB code SRAM at 0x00000000 (the image and its vector table), 4 MB data SRAM at 0x20000000. */
MEMORY
{
    CODE (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
    DATA (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}
ENTRY(Reset_Handler)
SECTIONS
{
    .text :
    {
        KEEP(*(.vectors))
        *(.text*)
        *(.rodata*)
        . = ALIGN(4);
    } > CODE
    .ARM.exidx : { *(.ARM.exidx*) } > CODE
    __etext = .;
    .data : AT(__etext)
    {
        __data_start__ = .;
        *(.data*)
        . = ALIGN(4);
        __data_end__ = .;
    } > DATA
    .bss (NOLOAD) :
    {
        __bss_start__ = .;
        *(.bss*)
        *(COMMON)
        . = ALIGN(4);
        __bss_end__ = .;
    } > DATA
    end = .;
    __end__ = .;
    __StackTop = ORIGIN(DATA) + LENGTH(DATA);
    __StackLimit = __StackTop - 0x10000;
    __HeapLimit = __StackLimit;
}
