/* Bare-metal start-up for the Cortex-M4F image (qemu-system-arm -M mps2-an386): vector table,
 * .data copy and .bss clear, FPU enable, then main(); its return code ends the run through
 * semihosting (QEMU's exit code: 0 success, 1 failure). No C library start-up or stdio. */
#include <stdint.h>
#include "semihost.h"

extern uint32_t __etext, __data_start__, __data_end__, __bss_start__, __bss_end__, __StackTop;
extern int main(void);

void Reset_Handler(void);
void Default_Handler(void);

void Default_Handler(void)
{
    qp_sh_puts("FAULT\n");
    qp_sh_exit(1); /* any fault ends the run with a failure code */
}

__attribute__((section(".vectors"), used)) static const void *const vectors[16] = {
    &__StackTop, (const void *)Reset_Handler, (const void *)Default_Handler,
    (const void *)Default_Handler, (const void *)Default_Handler, (const void *)Default_Handler,
    (const void *)Default_Handler, 0, 0, 0, 0, (const void *)Default_Handler,
    (const void *)Default_Handler, 0, (const void *)Default_Handler, (const void *)Default_Handler};

void Reset_Handler(void)
{
    uint32_t *src = &__etext, *dst = &__data_start__;
    while (dst < &__data_end__) *dst++ = *src++;
    for (dst = &__bss_start__; dst < &__bss_end__;) *dst++ = 0;
    /* CPACR: full access to CP10 and CP11 (the single-precision FPU) */
    *(volatile uint32_t *)0xE000ED88u |= (0xFu << 20);
    __asm volatile("dsb\n\tisb");
    qp_sh_exit(main());
}
