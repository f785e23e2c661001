/*
 * The replay program's platform on a hosted C library (x86 or any host):
 * stdio files, and per-tick callgrind dumps when run under
 * valgrind --tool=callgrind (the client requests are no-ops otherwise).
 * The host build defines FEASCTRL_FW_CALLGRIND when valgrind's header is there.
 */
#include <stdio.h>
#include <string.h>

#include "fw_platform.h"

#ifdef FEASCTRL_FW_CALLGRIND
#include <valgrind/callgrind.h>
#endif

#define MAX_FILES 4
static FILE *files[MAX_FILES];
static int host_argc;
static char **host_argv;
static unsigned long tick_no;

int replay_main(void);

int main(int argc, char **argv) {
    host_argc = argc;
    host_argv = argv;
    return replay_main();
}

int plat_args(char **argv, int max) {
    int i;
    for (i = 0; i < host_argc && i < max; ++i) argv[i] = host_argv[i];
    return host_argc;
}

int plat_open(const char *path, int write) {
    int h;
    for (h = 0; h < MAX_FILES; ++h)
        if (!files[h]) {
            files[h] = fopen(path, write ? "w" : "rb");
            return files[h] ? h : -1;
        }
    return -1;
}

int plat_read(int h, void *buf, size_t n) { return fread(buf, 1, n, files[h]) == n ? 0 : -1; }

int plat_write(int h, const void *buf, size_t n) { return fwrite(buf, 1, n, files[h]) == n ? 0 : -1; }

void plat_close(int h) {
    fclose(files[h]);
    files[h] = NULL;
}

void plat_log(const char *text) { fprintf(stderr, "%s\n", text); }

void plat_tick_begin(void) {}

void plat_tick_end(plat_tick_cost_t *cost) {
#ifdef FEASCTRL_FW_CALLGRIND
    /* run with --collect-atstart=no --toggle-collect=feasctrl_step: the dump
     * holds exactly this tick's feasctrl_step, callees included */
    char name[32];
    sprintf(name, "tick %lu", tick_no);
    CALLGRIND_DUMP_STATS_AT(name);
#endif
    ++tick_no;
    cost->stack_bytes = 0;
    cost->timer_counts = 0;
}

unsigned long plat_timer_calibrate(unsigned long *n_insn) {
    *n_insn = 0;
    return 0;
}

unsigned long plat_stack_size(void) { return 0; }

unsigned long long plat_clock(void) { return 0; }
