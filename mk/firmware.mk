# Firmware: libfeasctrl cross-compiled for Cortex-M, a bare-metal replay
# program run under QEMU, the memory footprint, instruction counts per tick.
# See firmware/README.md.
#
#   make firmware ROBOT=r        both cross libraries, the replay programs, two recorded host runs (plain and
#                                hybrid) replayed under QEMU on both boards; build/r-m7/footprint.json, build/r-m4f/footprint.json
#                                and the table
#   make firmware-libs ROBOT=r   only build/r-m7/lib/libfeasctrl.a and build/r-m4f/lib/libfeasctrl.a
#   make firmware-images ROBOT=r the libraries, the two QEMU replay ELFs and the host replay program
#   make icount ROBOT=r          x86 instructions per feasctrl_step under callgrind, both recorded runs:
#                                build/r/icount.json
#   make firmware-anytime ROBOT=r [FW_BUDGETS="1 2 4"]
#                                the hybrid run recorded on the host with each anytime budget
#                                (feasctrl_config_t.reset_budget, overriding the spec's) and replayed
#                                with it on both boards: build/r-*/firmware/qemu/hybrid-b<B>/
#   make firmware-profile ROBOT=r [FW_BUDGETS="1 2 4"]
#                                the M7 library built with PROFILE=1 (build/r-m7-prof/, its
#                                feasctrl_profile_clock the replay's SysTick), the hybrid runs (b = 0
#                                and FW_BUDGETS) replayed: QEMU instructions per tick and per phase of
#                                feasctrl_step (model, rows, width, reset, QP, rest), profile.json
#
# Targets (firmware/targets.mk: their flags, boards and scalars, which firmware/fwtools.py reads too):
#   build/<robot>-m7/   Cortex-M7, FPv5 double-precision FPU, double build  (QEMU mps2-an500)
#   build/<robot>-m4f/  Cortex-M4F, FPv4 single-precision FPU, FLOAT=1 build (QEMU mps2-an386)
# Both use the main Makefile's build-static target with the cross tools.

include firmware/targets.mk

FW_CROSS ?= arm-none-eabi-
# -O2: the M7 spends its time in floating-point loops, and the code (~45 KB)
# fits any M7's flash either way; FW_OPT=-Os gives the smaller build (figures
# for both in firmware/README.md).
FW_OPT ?= -O2
# Per-function stack frames and the call graph, for the static worst path
# (informational outputs: the code is the same).
FW_STACK_INFO := -fstack-usage -fcallgraph-info=su
# OSQP's verbatim sources in the float build: their unsuffixed constants
# (0., 1e-4, OSQP_DIVISION_TOL = 1.0 / OSQP_INFTY, ...) make float operands
# double, which the M4F's single-precision FPU leaves to software
# (__aeabi_dadd, __aeabi_f2d, ...): 46 calls in 9 functions. Single-precision
# constants for OSQP's objects only (ours have no unsuffixed constants in
# float code: a test checks) remove every one; firmware/README.md has the
# figures. Empty FW_M4F_OSQP_FLAGS= gives OSQP as it is.
FW_M4F_OSQP_FLAGS ?= -fsingle-precision-constant

FW_M7 := build/$(ROBOT)-m7
FW_M4F := build/$(ROBOT)-m4f
FW_HOSTB := build/$(ROBOT)
# Two recorded host runs: plain (enable_reset = 0, the robot's bounds) and hybrid
# (enable_reset = 1, the scenario's bounds: the guard fires and alpha is reset).
FW_SAMPLES := $(FW_HOSTB)/firmware/samples.bin
FW_SAMPLES_HYBRID := $(FW_HOSTB)/firmware/samples-hybrid.bin

FW_CFLAGS := -std=c99 -Wall -Wextra -Werror -pedantic $(FW_OPT) -ffunction-sections -fdata-sections
FW_SRCS := firmware/startup.c firmware/semihost.c firmware/replay.c
FW_HDRS := firmware/fw_platform.h
FW_LDFLAGS := -nostartfiles --specs=nano.specs -T firmware/mps2.ld -Wl,--gc-sections
FW_HOSTCC ?= cc
FW_CALLGRIND := $(if $(wildcard /usr/include/valgrind/callgrind.h),-DFEASCTRL_FW_CALLGRIND)

.PHONY: firmware firmware-libs firmware-images firmware-tools icount firmware-anytime firmware-profile

firmware-tools: $(VENV)/.installed
	@$(SYSDEPS) firmware
	@$(PY) firmware/fwtools.py check-tools

# One cross build: $(1) build dir, $(2) FLOAT, $(3) compiler flags, $(4) extra
# flags for OSQP's objects only, $(5) PROFILE (empty: 0). The object rules do not
# depend on flags, so a change of flags starts afresh.
define fw_static_lib
	@f='$(strip $(3) $(FW_OPT) $(FW_STACK_INFO))$(if $(strip $(4)), osqp: $(strip $(4)))$(if $(strip $(5)), profile)'; \
	if [ -f $(1)/cflags.txt ] && [ "$$(cat $(1)/cflags.txt)" != "$$f" ]; then rm -rf $(1)/obj $(1)/lib; fi; \
	mkdir -p $(1) && printf '%s\n' "$$f" > $(1)/cflags.txt
	$(MAKE) --no-print-directory build-static ROBOT=$(ROBOT) BUILD=$(1) FLOAT=$(2) PROFILE=$(or $(strip $(5)),0) \
	  CC=$(FW_CROSS)gcc AR=$(FW_CROSS)ar LD=$(FW_CROSS)ld OBJCOPY=$(FW_CROSS)objcopy PIC= OPT=$(FW_OPT) \
	  EXTRA_CFLAGS="$(strip $(3) $(FW_STACK_INFO))" FW_OSQP_CFLAGS="$(strip $(4))"
endef

# In that sub-make (this file is part of the main Makefile), the OSQP object
# rule's flags gain FW_OSQP_CFLAGS: a pattern-specific value of the variable
# it already expands there.
ifneq ($(strip $(FW_OSQP_CFLAGS)),)
$(BUILD)/obj/osqp_%.o: OSQP_NOWARN += $(FW_OSQP_CFLAGS)
endif

firmware-libs: firmware-tools
	$(call fw_static_lib,$(FW_M7),$(FW_M7_FLOAT),$(FW_M7_ARCH))
	$(call fw_static_lib,$(FW_M4F),$(FW_M4F_FLOAT),$(FW_M4F_ARCH),$(FW_M4F_OSQP_FLAGS))

# The replay program: bare metal for each board, and hosted (x86) against build/<robot>/.
FW_M7P := build/$(ROBOT)-m7-prof
$(FW_M7)/firmware/replay.elf $(FW_M7P)/firmware/replay.elf: FW_ARCH = $(FW_M7_ARCH)
$(FW_M4F)/firmware/replay.elf: FW_ARCH = $(FW_M4F_ARCH)
$(FW_M7)/firmware/replay.elf $(FW_M4F)/firmware/replay.elf $(FW_M7P)/firmware/replay.elf: build/%/firmware/replay.elf: \
    $(FW_SRCS) $(FW_HDRS) firmware/mps2.ld build/%/lib/libfeasctrl.a
	@mkdir -p $(dir $@)
	$(FW_CROSS)gcc $(FW_ARCH) $(FW_CFLAGS) -Ibuild/$*/include $(FW_LDFLAGS) -Wl,-Map=$(@:.elf=.map) \
	  $(FW_SRCS) build/$*/lib/libfeasctrl.a -lm -lc -lgcc -o $@.tmp && mv $@.tmp $@

$(FW_HOSTB)/firmware/replay: firmware/replay.c firmware/plat_host.c $(FW_HDRS) $(FW_HOSTB)/lib/libfeasctrl.a
	@mkdir -p $(dir $@)
	$(FW_HOSTCC) $(FW_CFLAGS) $(FW_CALLGRIND) -I$(FW_HOSTB)/include firmware/replay.c firmware/plat_host.c \
	  $(FW_HOSTB)/lib/libfeasctrl.a -lm -o $@.tmp && mv $@.tmp $@

fw_host_build = $(MAKE) --no-print-directory build ROBOT=$(ROBOT) FLOAT=0 BUILD=$(FW_HOSTB)

firmware-images: firmware-libs
	$(fw_host_build)
	$(MAKE) --no-print-directory $(FW_M7)/firmware/replay.elf $(FW_M4F)/firmware/replay.elf $(FW_HOSTB)/firmware/replay

# Host closed-loop runs with the C controller, recorded as the configuration and (t, x) per tick.
FW_SCENARIO = codegen/robots/$(ROBOT)/scenario.toml
$(FW_SAMPLES): $(FW_HOSTB)/lib/libfeasctrl.so firmware/fwtools.py $(FW_SCENARIO)
	@mkdir -p $(dir $@)
	$(PY) firmware/fwtools.py record $(ROBOT) $@
$(FW_SAMPLES_HYBRID): $(FW_HOSTB)/lib/libfeasctrl.so firmware/fwtools.py $(FW_SCENARIO)
	@mkdir -p $(dir $@)
	$(PY) firmware/fwtools.py record $(ROBOT) $@ --hybrid

firmware: firmware-images
	$(MAKE) --no-print-directory $(FW_SAMPLES) $(FW_SAMPLES_HYBRID)
	$(PY) firmware/fwtools.py qemu $(ROBOT) $(FW_SAMPLES) $(FW_SAMPLES_HYBRID)
	$(PY) firmware/fwtools.py footprint $(ROBOT)

# The anytime reset: one recorded hybrid run per budget (the run depends on it: alpha* lands later),
# each replayed with the same budget (the samples file does not carry it: the replay's BUDGET argument).
FW_BUDGETS ?= 1 2 4
$(FW_HOSTB)/firmware/samples-hybrid-b%.bin: $(FW_HOSTB)/lib/libfeasctrl.so firmware/fwtools.py $(FW_SCENARIO)
	@mkdir -p $(dir $@)
	$(PY) firmware/fwtools.py record $(ROBOT) $@ --hybrid --budget $*

firmware-anytime: firmware-images
	$(MAKE) --no-print-directory $(foreach b,$(FW_BUDGETS),$(FW_HOSTB)/firmware/samples-hybrid-b$(b).bin)
	$(foreach b,$(FW_BUDGETS),$(PY) firmware/fwtools.py qemu $(ROBOT) --budget $(b) $(FW_HOSTB)/firmware/samples-hybrid-b$(b).bin &&) true

# The M7 library with PROFILE=1: feasctrl_step times its phases with the replay's SysTick (its
# own object files: a profiling build is not the measured library, the counts agree to the
# clock calls' ~100 instructions per tick).
firmware-profile: firmware-images
	$(call fw_static_lib,$(FW_M7P),$(FW_M7_FLOAT),$(FW_M7_ARCH),,1)
	$(MAKE) --no-print-directory $(FW_M7P)/firmware/replay.elf $(FW_SAMPLES_HYBRID) \
	  $(foreach b,$(FW_BUDGETS),$(FW_HOSTB)/firmware/samples-hybrid-b$(b).bin)
	$(PY) firmware/fwtools.py profile $(ROBOT) $(FW_SAMPLES_HYBRID)
	$(foreach b,$(FW_BUDGETS),$(PY) firmware/fwtools.py profile $(ROBOT) --budget $(b) $(FW_HOSTB)/firmware/samples-hybrid-b$(b).bin &&) true

icount: $(VENV)/.installed
	@$(SYSDEPS) memcheck
	@command -v valgrind >/dev/null || { echo "make icount needs valgrind (apt-get install valgrind)" >&2; exit 1; }
	@test -n "$(FW_CALLGRIND)" || { echo "make icount needs /usr/include/valgrind/callgrind.h (apt-get install valgrind)" >&2; exit 1; }
	$(fw_host_build)
	$(MAKE) --no-print-directory $(FW_HOSTB)/firmware/replay $(FW_SAMPLES) $(FW_SAMPLES_HYBRID)
	$(PY) firmware/fwtools.py icount $(ROBOT) $(FW_HOSTB)/firmware/replay $(FW_SAMPLES) $(FW_SAMPLES_HYBRID)
