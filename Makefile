# feasctrl: codegen (Python) -> generated/ (emitted C) + c_runtime/ (hand-written C)
#           -> build/<robot>/ (libfeasctrl.{a,so} + include/) -> sim_harness (cffi) -> tests
#
# mk/sysdeps.sh checks (as root: installs) the system packages each of env, build, demo
# and test needs before anything else runs. `make help` prints this table:
#
## feasctrl: make TARGET [ROBOT=biped2d|biped3d|jvrc1]   (README.md: Requirements, Make targets)
##
##   make demo [ROBOT=r] [STEPS=N]      system packages, env, generate, build; the paper's events (biped2d's
##                                      Fig. 1, biped3d's Figs. 2-3; or robot r's) on both plants and
##                                      N-step walks, plots and summaries in results/<robot>/
##   make test                          system packages, env, the builds of TEST_ROBOTS, the whole suite
##   make env                           .venv with the pinned Python dependencies
##   make generate ROBOT=r              generated/r/ from codegen/robots/r/
##   make build ROBOT=r [FLOAT=1] [PROFILE=1]
##                                      build/r/ (-float, -prof): lib/libfeasctrl.{a,so}, include/,
##                                      lib/pkgconfig/feasctrl.pc, lib/cmake/feasctrl/
##   make hil [ROBOT=r] [STEPS=N]       HIL-style study: noise, delay, rate, saturation (results/r/hil.json)
##   make bench ROBOT=r                 tick, reset, QP, LP against the reference and peers (bench/results/)
##   make firmware ROBOT=r              Cortex-M7/M4F cross builds, QEMU replays, footprint
##   make icount ROBOT=r                x86-64 instructions per tick under callgrind
##   make sanitize / memcheck ROBOT=r   the C driver under ASan+UBSan (clang) / valgrind memcheck
##   make fuzz / fuzz-regress / fuzz-coverage ROBOT=r   libFuzzer on feasctrl_init/feasctrl_step
##   make campaign ROBOT=r [RUNS=N] [SCHEDULER=tcp://host:port]
##                                      N perturbed MuJoCo runs x 3 controllers on Dask: results/r/campaign/
##   make bench-campaign ROBOT=r        campaign runs/s: 1 and 2 local workers, and through a scheduler
##   make sysdeps [SYSDEPS_GROUPS=test] only check/install the system packages (mk/sysdeps.sh)
##   make clean                         remove build/, generated/<robot>/ and results/

ROBOT ?= biped2d
FLOAT ?= 0
PYTHON3 ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
CC ?= cc
AR ?= ar
LD ?= ld
OBJCOPY ?= objcopy

# FLOAT=1 is recorded in the staged feasctrl_build_config.h, which every
# source (ours, OSQP's, CasADi's) includes: one switch, no -D flags to forget.
# PROFILE=1 likewise records FEASCTRL_PROFILE (per-phase timing; see feasctrl.h).
PROFILE ?= 0
ifeq ($(FLOAT),1)
BUILD ?= build/$(ROBOT)-float
REAL_DEF := float
else ifeq ($(PROFILE),1)
BUILD ?= build/$(ROBOT)-prof
REAL_DEF :=
else
BUILD ?= build/$(ROBOT)
REAL_DEF :=
endif
# Mixed precision in a float build: FLOAT_DOUBLE_FNS names generated CasADi functions (model, model_1,
# traj, clf, qcqp_eval, qcqp_hess) computed in double, their inputs and outputs still float
# (codegen/templates/casadi_prelude.c.in); FLOAT_WIDE_ETA=1 sums eta's J qdot in double (tick_rows.c).
# Ignored at FLOAT=0. Off by default: a single-precision FPU does that double in software (biped3d on
# the M4F, measured: "model traj clf" + FLOAT_WIDE_ETA 152 k -> 970 k instructions a median tick; "qcqp_eval
# qcqp_hess" only the reset ticks, 7.5-8.0 M -> 14.9-33.1 M; the hard row's runs). biped3d's hybrid run meets
# the firmware tests' torque bound of 2e-4 u_max without them since branch float3d (firmware/README.md,
# "Float on biped3d"); its alpha* at the last two resets not even with "qcqp_eval qcqp_hess" (host float build).
FLOAT_DOUBLE_FNS ?=
FLOAT_WIDE_ETA ?= 0
MIXED := $(if $(REAL_DEF),$(strip $(FLOAT_DOUBLE_FNS) $(if $(filter 1,$(FLOAT_WIDE_ETA)),wide_eta)))
GEN := generated/$(ROBOT)
ROBOT_DIR := codegen/robots/$(ROBOT)

# Our C (hand-written and emitted) builds warning-free under these flags.
CSTD := -std=c99
WARN := -Wall -Wextra -Werror -pedantic
# -O3: on the bench's recorded biped3d and biped2d runs it gives the -O2 build's results bit for bit
# (ISO C's floating point: -std=c99 turns contraction off, and neither reassociates) in 4-11 % fewer
# instructions per tick and per reset (the dense loops vectorised), for 19 % more text (docs/figures.md, "Cost").
# The cross builds set their own (firmware.mk FW_OPT, -O2).
OPT ?= -O3
# Objects compile in parallel (the CasADi functions, one file each, are most of a build's time), unless
# the caller's make already runs jobs (-j, or a jobserver it hands down).
JOBS ?= $(shell nproc 2>/dev/null || echo 1)
PAR = $(if $(filter -j% --jobserver%,$(MAKEFLAGS)),,-j$(JOBS))
LDFLAGS ?=
PIC ?= -fPIC
CFLAGS_ALL := $(CSTD) $(WARN) $(OPT) $(PIC) -ffunction-sections -fdata-sections $(EXTRA_CFLAGS)
# OSQP's own sources, copied verbatim: the same flags minus the warnings they
# are known to trip (unused static helpers and parameters of embedded mode,
# an && inside || without parentheses, empty printing macros, and partial
# struct initialisers in its emitted workspace).
# CasADi's emitted functions all take (arg, res, iw, w, mem), which SX
# functions leave partly unused.
CASADI_NOWARN := -Wno-unused-parameter
OSQP_NOWARN := -Wno-unused-parameter -Wno-unused-function -Wno-parentheses -Wno-empty-body \
               -Wno-missing-field-initializers

CODEGEN_SRCS := $(wildcard codegen/*.py codegen/templates/*.in robot/*.py)
ROBOT_INPUTS := $(wildcard $(ROBOT_DIR)/*.toml $(ROBOT_DIR)/*.urdf)
RUNTIME_SRCS := $(wildcard c_runtime/src/*.c)
RUNTIME_HDRS := $(wildcard c_runtime/include/*.h c_runtime/src/*.h)

.DELETE_ON_ERROR:
.PHONY: all help env generate build libs build-static demo demo-robot hil test clean

all: build

# The system packages a target needs (mk/sysdeps.sh: installs them as root, else names the command).
SYSDEPS = FEASCTRL_SYSDEPS_TARGET='make $@' bash mk/sysdeps.sh

# The targets table: the lines of this file that start with "##".
help:
	@sed -n 's/^## \{0,1\}//p' $(firstword $(MAKEFILE_LIST))

SYSDEPS_GROUPS ?= test
.PHONY: sysdeps
sysdeps:
	@$(SYSDEPS) $(SYSDEPS_GROUPS)

# ---- Python environment ---------------------------------------------------
$(VENV)/.installed: pyproject.toml
	@$(SYSDEPS) env
	test -x $(PY) || $(PYTHON3) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip 'tqdm>=4.66'
	$(PY) mk/progress.py --silent --unit pkg --desc 'make env: pip install -e .[dev]' --count '^(Collecting|Requirement already|Obtaining)' \
	  --quiet 'is ignored: it is neither a file nor a directory' \
	  --done '$(VENV)/: the pinned Python dependencies and feasctrl (editable); python: $(PY)' \
	  -- $(PY) -m pip install --progress-bar off -e '.[dev]'
	touch $@

env: $(VENV)/.installed

# ---- generation -------------------------------------------------------------
# MANIFEST.json is written last by the generator: its presence marks a
# complete folder, and a refused spec leaves the old folder untouched.
$(GEN)/MANIFEST.json: $(CODEGEN_SRCS) $(ROBOT_INPUTS) | $(VENV)/.installed
	$(PY) -m codegen generate $(ROBOT)

generate: $(VENV)/.installed
	$(PY) -m codegen generate $(ROBOT)

# ---- build ------------------------------------------------------------------
GEN_SRCS = $(wildcard $(GEN)/*.c)
OSQP_SRCS = $(wildcard $(GEN)/feasctrl_osqp/*.c)
OBJS = $(patsubst c_runtime/src/%.c,$(BUILD)/obj/rt_%.o,$(RUNTIME_SRCS)) \
       $(patsubst $(GEN)/%.c,$(BUILD)/obj/gen_%.o,$(GEN_SRCS)) \
       $(patsubst $(GEN)/feasctrl_osqp/%.c,$(BUILD)/obj/osqp_%.o,$(OSQP_SRCS))

# The build's configuration, rewritten only when it changes: a build directory
# reused with other flags (FLOAT, PROFILE, CC, ...) is re-staged and rebuilt.
BUILD_CONFIG := FLOAT=$(FLOAT) PROFILE=$(PROFILE) CC=$(CC) OPT=$(OPT) PIC=$(PIC) EXTRA_CFLAGS=$(EXTRA_CFLAGS)$(if $(MIXED), MIXED=$(MIXED))
$(BUILD)/.config: FORCE
	@mkdir -p $(BUILD)
	@if [ "$$(cat $@ 2>/dev/null)" != '$(BUILD_CONFIG)' ]; then printf '%s\n' '$(BUILD_CONFIG)' > $@; fi

.PHONY: FORCE
FORCE:

$(BUILD)/include/.staged: $(GEN)/MANIFEST.json $(RUNTIME_HDRS) $(BUILD)/.config
	rm -rf $(BUILD)/include
	mkdir -p $(BUILD)/include/feasctrl_osqp
	cp c_runtime/include/*.h $(GEN)/*.h $(BUILD)/include/
	cp $(GEN)/feasctrl_osqp/*.h $(BUILD)/include/feasctrl_osqp/
	{ printf '/* Written by the build: how libfeasctrl was built. */\n#ifndef FEASCTRL_BUILD_CONFIG_H\n#define FEASCTRL_BUILD_CONFIG_H\n%s\n%s\n' \
	  "$(if $(REAL_DEF),#define FEASCTRL_USE_FLOAT 1,/* double */)" \
	  "$(if $(filter 1,$(PROFILE)),#define FEASCTRL_PROFILE 1,/* no profiling */)"; \
	  for f in $(MIXED); do if [ $$f = wide_eta ]; then echo '#define FEASCTRL_WIDE_ETA 1'; \
	  else echo "#define FEASCTRL_CASADI_DOUBLE_$$(echo $$f | tr a-z A-Z) 1"; fi; done; \
	  printf '#endif\n'; } > $(BUILD)/include/feasctrl_build_config.h
	touch $@

INC := -I$(BUILD)/include -Ic_runtime/src

$(BUILD)/obj/rt_%.o: c_runtime/src/%.c $(BUILD)/include/.staged
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_ALL) $(INC) -c $< -o $@

# Emitted files by origin: *_casadi.c from CasADi, *_osqp_*.c from OSQP's
# workspace (its struct initialisers are partial; the rest is zero).
gen_nowarn = $(if $(findstring _casadi,$*),$(CASADI_NOWARN)) $(if $(findstring _osqp_,$*),-Wno-missing-field-initializers)

$(BUILD)/obj/gen_%.o: $(GEN)/%.c $(BUILD)/include/.staged
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_ALL) $(gen_nowarn) $(INC) -c $< -o $@

$(BUILD)/obj/osqp_%.o: $(GEN)/feasctrl_osqp/%.c $(BUILD)/include/.staged
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_ALL) $(OSQP_NOWARN) $(INC) -c $< -o $@

# The static library is one relocatable object in which only feasctrl_*
# symbols stay global: OSQP's internals cannot clash with firmware code.
$(BUILD)/lib/libfeasctrl.a: $(OBJS)
	@mkdir -p $(dir $@)
	$(LD) -r -o $(BUILD)/obj/feasctrl_all.o $^
	$(OBJCOPY) --wildcard --keep-global-symbol='feasctrl_*' $(BUILD)/obj/feasctrl_all.o
	rm -f $@.tmp && $(AR) rcs $@.tmp $(BUILD)/obj/feasctrl_all.o && mv $@.tmp $@

# The shared library exports feasctrl_* only; its soname names the robot so
# that two robots' libraries can be loaded into one process.
$(BUILD)/lib/libfeasctrl.so: $(OBJS) c_runtime/exports.map
	@mkdir -p $(dir $@)
	$(CC) -shared $(LDFLAGS) -o $@.tmp $(OBJS) -Wl,-soname,libfeasctrl-$(ROBOT).so.0 -Wl,--version-script=c_runtime/exports.map \
	  -Wl,-Bsymbolic -Wl,--gc-sections -lm && mv $@.tmp $@

# The soname's link, its own target so that a lost link is made again.
$(BUILD)/lib/libfeasctrl-$(ROBOT).so.0: $(BUILD)/lib/libfeasctrl.so
	ln -sf libfeasctrl.so $@

# Two passes: the list of generated sources is known only once generation ran.
# The libraries' step under a progress bar over its compile commands (mk/progress.py).
build:
	@$(SYSDEPS) build env
	$(MAKE) --no-print-directory $(VENV)/.installed
	$(MAKE) --no-print-directory $(GEN)/MANIFEST.json
	@n=$$($(MAKE) -n --no-print-directory libs 2>/dev/null | grep -c -- ' -c '); \
	  $(PY) mk/progress.py --unit object --desc 'build $(BUILD)' --count ' -c ' --total $$n \
	    --done '$(BUILD)/: lib/libfeasctrl.a, lib/libfeasctrl.so, include/, lib/pkgconfig/feasctrl.pc, lib/cmake/feasctrl/' \
	    -- $(MAKE) --no-print-directory $(PAR) libs

# pkg-config and CMake descriptions of the tree (mk/linkconfig.sh; README: Linking into firmware).
VERSION := $(shell sed -n 's/^version = "\(.*\)"/\1/p' pyproject.toml)
$(BUILD)/lib/pkgconfig/feasctrl.pc: mk/linkconfig.sh pyproject.toml $(BUILD)/.config
	sh mk/linkconfig.sh $(BUILD) $(ROBOT) $(VERSION)

libs: $(BUILD)/lib/libfeasctrl.a $(BUILD)/lib/libfeasctrl.so $(BUILD)/lib/libfeasctrl-$(ROBOT).so.0 \
      $(BUILD)/lib/pkgconfig/feasctrl.pc

# The static library alone (cross builds: override CC, AR, LD, OBJCOPY, PIC=, EXTRA_CFLAGS, BUILD).
build-static: $(VENV)/.installed
	$(MAKE) --no-print-directory $(GEN)/MANIFEST.json
	$(MAKE) --no-print-directory $(PAR) $(BUILD)/lib/libfeasctrl.a

# ---- runs -------------------------------------------------------------------
# STEPS: the walk's number of steps (empty: the robot's scenario.toml [walking].steps).
STEPS ?=
# Without ROBOT= on the command line, the paper's figures: Fig. 1 (biped2d) and Figs. 2-3 (biped3d).
DEMO_ROBOTS := $(if $(filter command line,$(origin ROBOT)),$(ROBOT),biped2d biped3d)
demo:
	@$(SYSDEPS) demo
	@for r in $(DEMO_ROBOTS); do $(MAKE) --no-print-directory demo-robot ROBOT=$$r || exit 1; done

# One robot's three jobs (make demo runs it per robot).
demo-robot:
	$(MAKE) --no-print-directory build
	$(PY) -m sim_harness.demo $(ROBOT)
	if $(PY) -c 'import sys, tomllib; sys.exit("walking" not in tomllib.load(open("$(ROBOT_DIR)/scenario.toml", "rb")))'; \
	then $(PY) -m sim_harness.walk_demo $(ROBOT) $(if $(STEPS),--steps $(STEPS)); \
	else echo "$(ROBOT): no [walking] in $(ROBOT_DIR)/scenario.toml, no walk"; fi
	$(PY) -m sim_harness.mujoco_demo $(ROBOT) $(if $(STEPS),--steps $(STEPS))

# HIL-style study: noise, delay, control rate, plant saturation (results/<robot>/hil.json).
hil: $(VENV)/.installed build
	$(PY) -m sim_harness.hil_study $(ROBOT) $(if $(STEPS),--steps $(STEPS))

# The suite runs against the robots' builds; it builds them first.
TEST_ROBOTS ?= biped2d biped3d jvrc1 biped2d_flat
# ... on TEST_JOBS pytest-xdist workers (0: in this process), one test module per worker at a time: its
# module fixtures are made once and the build directories its make calls write are its own (tests/conftest.py).
TEST_JOBS ?= $(JOBS)

test:
	@$(SYSDEPS) test
	$(MAKE) --no-print-directory $(VENV)/.installed
	for r in $(TEST_ROBOTS); do $(MAKE) --no-print-directory build ROBOT=$$r FLOAT=0 BUILD=build/$$r || exit 1; done
	$(PY) -m pytest -q -n $(TEST_JOBS) --dist loadgroup --no-loadscope-reorder

clean:
	rm -rf build results generated/*/ generated/.tmp-* generated/.old-*

# Optional parts (firmware, sanitizers, fuzzing, benchmarks) keep their rules in mk/.
-include $(sort $(wildcard mk/*.mk))
