/*
 * What the replay program needs from the machine it runs on. Two
 * implementations: semihost.c (bare metal under QEMU, ARM semihosting) and
 * plat_host.c (a hosted C library: the same replay on x86, under valgrind).
 * Nothing here is part of libfeasctrl.
 */
#ifndef FEASCTRL_FW_PLATFORM_H
#define FEASCTRL_FW_PLATFORM_H

#include <stddef.h>

/* The program's arguments, split at spaces (at most max; argv[0] is the program). */
int plat_args(char **argv, int max);

/* Files: open for reading (binary) or writing; a handle >= 0, or -1. */
int plat_open(const char *path, int write);
/* Read exactly n bytes: 0 on success, -1 on a short read or an error. */
int plat_read(int h, void *buf, size_t n);
/* Write n bytes: 0 on success, -1 on error. */
int plat_write(int h, const void *buf, size_t n);
void plat_close(int h);
/* A line on the console (progress and errors). */
void plat_log(const char *text);

/* What one controller tick cost, as far as the platform can tell; 0 where
 * it cannot (the host leaves the counting to valgrind). */
typedef struct {
    unsigned long stack_bytes;  /* deepest stack use below the caller's stack pointer */
    unsigned long timer_counts; /* SysTick counts over the tick (QEMU -icount: see plat_timer_calibrate) */
} plat_tick_cost_t;

/* Bracket exactly one feasctrl_step() call. plat_tick_begin() must be called
 * from the function that calls feasctrl_step(), so that both see the same
 * stack pointer (the measured depth is relative to it). */
void plat_tick_begin(void);
void plat_tick_end(plat_tick_cost_t *cost);

/* Timer counts over a loop of *n_insn instructions (0 without a timer): with
 * QEMU's -icount shift=0 one instruction is 1 ns, so the ratio gives
 * instructions per count. */
unsigned long plat_timer_calibrate(unsigned long *n_insn);
/* The stack region the measurement can see, in bytes (0: not measured). */
unsigned long plat_stack_size(void);

/* A free-running timer count for the library's per-phase profile (a PROFILE=1
 * build's feasctrl_profile_clock): SysTick counts made monotonic (the 24-bit
 * counter's wraps are added up, so two reads must be fewer than 2^24 counts
 * apart: 671 M instructions under QEMU); 0 where there is no timer. */
unsigned long long plat_clock(void);

#endif /* FEASCTRL_FW_PLATFORM_H */
