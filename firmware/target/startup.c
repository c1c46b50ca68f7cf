/* Reset and fault handlers of the bare-metal Cortex-M4F image (no C runtime, -nostartfiles).

   Enables the FPU before any floating-point instruction can run (without it a real chip,
   and QEMU, take a UsageFault on the first VFP instruction), copies .data from flash,
   zeroes .bss, runs main() and reports its result through semihosting. */
#include <stdint.h>

#include "semihosting.h"

extern uint32_t _sidata, _sdata, _edata, _sbss, _ebss, _estack;
int main(void);
void Reset_Handler(void);
void Fault_Handler(void);

#define SCB_CPACR (*(volatile uint32_t *)0xE000ED88u)

__attribute__((section(".isr_vector"), used))
const uint32_t arva_es_vector_table[16] = {
    (uint32_t)&_estack,
    (uint32_t)Reset_Handler,
    (uint32_t)Fault_Handler, /* NMI */
    (uint32_t)Fault_Handler, /* HardFault */
    (uint32_t)Fault_Handler, /* MemManage */
    (uint32_t)Fault_Handler, /* BusFault */
    (uint32_t)Fault_Handler, /* UsageFault */
    0u, 0u, 0u, 0u,
    (uint32_t)Fault_Handler, /* SVCall */
    (uint32_t)Fault_Handler, /* DebugMon */
    0u,
    (uint32_t)Fault_Handler, /* PendSV */
    (uint32_t)Fault_Handler, /* SysTick */
};

void Reset_Handler(void)
{
    /* CP10 and CP11 full access, then make sure the change is seen by what follows. */
    SCB_CPACR |= (0xFu << 20);
    __asm__ volatile("dsb\n\tisb" ::: "memory");

    /* volatile: keeps gcc from turning these loops into memcpy/memset calls. */
    volatile uint32_t *src = &_sidata;
    volatile uint32_t *dst = &_sdata;
    while (dst < &_edata) {
        *dst++ = *src++;
    }
    for (dst = &_sbss; dst < &_ebss; dst++) {
        *dst = 0u;
    }

    sh_exit(main() == 0 ? SH_EXIT_OK : SH_EXIT_ERROR);
}

/* Any fault ends the run with an error exit instead of hanging until the host's timeout. */
void Fault_Handler(void)
{
    sh_exit(SH_EXIT_ERROR);
}

/* Referenced by newlib's init/fini arrays when it is linked without its start files. */
void _init(void) {}
void _fini(void) {}
