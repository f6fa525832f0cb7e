/*
 * Minimal Cortex-M4F startup for the example firmware (use your vendor's startup file and linker
 * script in a real project): vector table, .data copy, .bss clear, FPU enable, main().
 * No C library start-up code (linked with -nostartfiles), no heap, no syscalls.
 */
#include <stdint.h>

/* Defined by cortex_m4.ld. */
extern uint32_t _sidata; /* load address of .data in flash */
extern uint32_t _sdata;
extern uint32_t _edata;
extern uint32_t _sbss;
extern uint32_t _ebss;
extern uint32_t _estack; /* initial stack pointer: top of RAM */

int main(void);
void Reset_Handler(void);
void Default_Handler(void);

void Reset_Handler(void) {
    volatile uint32_t *const cpacr = (volatile uint32_t *)0xE000ED88u; /* SCB->CPACR */
    const uint32_t *src = &_sidata;
    uint32_t *dst = &_sdata;
    while (dst < &_edata) {
        *dst++ = *src++;
    }
    for (dst = &_sbss; dst < &_ebss; ++dst) {
        *dst = 0u;
    }
    /* Full access to CP10/CP11 (the FPU) before the first floating-point instruction. */
    *cpacr |= 0xFu << 20;
    __asm__ volatile("dsb\n\tisb" ::: "memory");
    (void)main();
    for (;;) {
        /* main returned: stay here (a debugger can read the results) */
    }
}

void Default_Handler(void) {
    for (;;) {
    }
}

/* The first 16 entries (stack pointer and the system exceptions); device interrupts would follow. */
typedef union {
    void (*handler)(void);
    void *stack;
} Vector;

__attribute__((section(".isr_vector"), used)) const Vector g_vectors[16] = {
    {.stack = &_estack},
    {Reset_Handler},
    {Default_Handler}, /* NMI */
    {Default_Handler}, /* HardFault */
    {Default_Handler}, /* MemManage */
    {Default_Handler}, /* BusFault */
    {Default_Handler}, /* UsageFault */
    {0},
    {0},
    {0},
    {0},
    {Default_Handler}, /* SVCall */
    {Default_Handler}, /* DebugMonitor */
    {0},
    {Default_Handler}, /* PendSV */
    {Default_Handler}, /* SysTick */
};
