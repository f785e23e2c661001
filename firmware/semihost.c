/*
 * The replay program's platform on bare metal: ARM semihosting (QEMU
 * -semihosting-config enable=on,target=native) for the arguments, files and
 * the console; SysTick for tick costs; stack painting for the stack depth.
 * Our own minimal calls (bkpt 0xab), so nothing of newlib's stdio or its
 * rdimon start-up is linked.
 */
#include <stdint.h>
#include <string.h>

#include "fw_platform.h"

#define SYS_OPEN 0x01
#define SYS_CLOSE 0x02
#define SYS_WRITE0 0x04
#define SYS_WRITE 0x05
#define SYS_READ 0x06
#define SYS_GET_CMDLINE 0x15
#define SYS_EXIT 0x18
#define ADP_STOPPED_APPLICATION_EXIT 0x20026
#define ADP_STOPPED_RUN_TIME_ERROR 0x20023

static int semihost(int op, void *arg) {
    register int r0 __asm__("r0") = op;
    register void *r1 __asm__("r1") = arg;
    __asm__ __volatile__("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

void fw_exit(int code) {
    semihost(SYS_EXIT, (void *)(uintptr_t)(code == 0 ? ADP_STOPPED_APPLICATION_EXIT : ADP_STOPPED_RUN_TIME_ERROR));
    for (;;) {
    }
}

void plat_log(const char *text) {
    semihost(SYS_WRITE0, (void *)text);
    semihost(SYS_WRITE0, (void *)"\n");
}

int plat_args(char **argv, int max) {
    static char cmdline[256];
    uintptr_t block[2];
    int argc = 0;
    char *p;
    block[0] = (uintptr_t)cmdline;
    block[1] = sizeof(cmdline) - 1;
    if (semihost(SYS_GET_CMDLINE, block) != 0) return 0;
    cmdline[sizeof(cmdline) - 1] = 0;
    for (p = cmdline; *p && argc < max;) {
        while (*p == ' ') *p++ = 0;
        if (!*p) break;
        argv[argc++] = p;
        while (*p && *p != ' ') ++p;
    }
    return argc;
}

int plat_open(const char *path, int write) {
    uintptr_t block[3];
    block[0] = (uintptr_t)path;
    block[1] = write ? 4 : 1; /* "w" : "rb" */
    block[2] = strlen(path);
    return semihost(SYS_OPEN, block);
}

int plat_read(int h, void *buf, size_t n) {
    uintptr_t block[3];
    block[0] = (uintptr_t)h;
    block[1] = (uintptr_t)buf;
    block[2] = n;
    return semihost(SYS_READ, block) == 0 ? 0 : -1; /* returns the bytes NOT read */
}

int plat_write(int h, const void *buf, size_t n) {
    uintptr_t block[3];
    block[0] = (uintptr_t)h;
    block[1] = (uintptr_t)buf;
    block[2] = n;
    return semihost(SYS_WRITE, block) == 0 ? 0 : -1;
}

void plat_close(int h) {
    uintptr_t block[1];
    block[0] = (uintptr_t)h;
    semihost(SYS_CLOSE, block);
}

/* ---- tick costs: SysTick and stack painting -------------------------------- */

#define SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018u)
#define SYST_MASK 0x00FFFFFFu

#define PAINT 0x5AA5C33Cu

extern uint32_t __StackLimit[];   /* from mps2.ld */
extern uint32_t __StackTop[];

static uint32_t tick_sp;      /* the caller's stack pointer at plat_tick_begin() */
static uint32_t tick_systick; /* SysTick at the start of the tick */

static void systick_start(void) {
    if (!(SYST_CSR & 1u)) {
        SYST_RVR = SYST_MASK;
        SYST_CVR = 0;
        SYST_CSR = 5u; /* enabled, processor clock, no interrupt */
    }
}

/* Called by plat_tick_begin with the caller's stack pointer. */
void fw_tick_begin(uint32_t caller_sp);
void fw_tick_begin(uint32_t caller_sp) {
    volatile uint32_t *p = __StackLimit;
    uint32_t here = (uint32_t)(uintptr_t)&p; /* within this frame: paint below it */
    tick_sp = caller_sp;
    while ((uint32_t)(uintptr_t)p + 64u < here) *p++ = PAINT;
    systick_start();
    tick_systick = SYST_CVR & SYST_MASK;
}

/* The caller's stack pointer is sp at entry: hand it on as the argument. */
__attribute__((naked)) void plat_tick_begin(void) {
    __asm__ __volatile__("mov r0, sp\n\tb fw_tick_begin\n");
}

void plat_tick_end(plat_tick_cost_t *cost) {
    uint32_t now = SYST_CVR & SYST_MASK;
    const volatile uint32_t *p = __StackLimit;
    cost->timer_counts = (unsigned long)((tick_systick - now) & SYST_MASK);
    while ((uint32_t)(uintptr_t)p < tick_sp && *p == PAINT) ++p;
    cost->stack_bytes = (unsigned long)(tick_sp - (uint32_t)(uintptr_t)p);
}

static uint32_t clock_last;       /* SysTick at the last plat_clock() */
static unsigned long long clock_sum; /* counts up to then */

unsigned long long plat_clock(void) {
    uint32_t now;
    systick_start();
    now = SYST_CVR & SYST_MASK;
    clock_sum += (clock_last - now) & SYST_MASK; /* SysTick counts down */
    clock_last = now;
    return clock_sum;
}

unsigned long plat_stack_size(void) {
    return (unsigned long)((uintptr_t)__StackTop - (uintptr_t)__StackLimit);
}

/* 20000 iterations of a 2-instruction loop (subs, bne), plus 4 around it. */
unsigned long plat_timer_calibrate(unsigned long *n_insn) {
    uint32_t a, b;
    systick_start();
    a = SYST_CVR & SYST_MASK;
    __asm__ __volatile__("mov r2, %0\n1:\n\tsubs r2, r2, #1\n\tbne 1b\n" : : "r"(20000) : "r2", "cc");
    b = SYST_CVR & SYST_MASK;
    *n_insn = 2ul * 20000ul;
    return (unsigned long)((a - b) & SYST_MASK);
}
