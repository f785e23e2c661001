# libFuzzer on feasctrl_init / feasctrl_step (fuzz/fuzz_step.c), ASan + UBSan.
#
#   make fuzz ROBOT=r [FUZZ_SECONDS=60]     fuzz for a set time; corpus in build/r-fuzz/corpus,
#                                           crashes in build/r-fuzz/artifacts/
#   make fuzz-runs ROBOT=r [FUZZ_RUNS=20000 FUZZ_SEED=1]
#                                           a fixed-count, fixed-seed run from the seeds alone
#                                           (fresh corpus each time: deterministic)
#   make fuzz-regress ROBOT=r               replay fuzz/regressions/* and the seeds once each
#
# Any robot: ROBOT=biped3d works as ROBOT=biped2d (the seeds take the build's
# FEASCTRL_NX; the harness takes x0 and the limits from the robot's driver data).
#
# The library is built with -fsanitize=fuzzer-no-link so that libFuzzer's
# coverage feedback reaches into it (build/r-fuzz/), the harness with
# -fsanitize=fuzzer. The library's comparisons are not traced
# (-fno-sanitize-coverage=trace-cmp): its inputs are floating point, which
# trace-cmp does not follow, and tracing its integer compares made every
# execution 6x slower (measured: 50 runs of one input, 0.77 s -> 0.13 s).
# Tools: clang, libclang-rt-14-dev (Debian).

FUZZ_CC ?= clang
FUZZ_BUILD ?= build/$(ROBOT)-fuzz
FUZZ_SAN := -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer -g
FUZZ_LIB_FLAGS := -fsanitize=fuzzer-no-link -fno-sanitize-coverage=trace-cmp $(FUZZ_SAN)
FUZZ_LIB_OPT ?= -O2
FUZZ_SECONDS ?= 60
FUZZ_RUNS ?= 20000
FUZZ_SEED ?= 1
FUZZ_MAX_LEN ?= 256
FUZZ_TIMEOUT ?= 10
FUZZ_ARGS ?=
FUZZ_BIN := $(FUZZ_BUILD)/bin/fuzz_step
# Negative control: the same harness with a false invariant (no tick may return status 5).
FUZZ_SELFTEST_BIN := $(FUZZ_BUILD)/bin/fuzz_step_selftest
# The harness with the known-bug checks on (fuzz/fuzz_step.c: FUZZ_CHECK_KNOWN_BUGS).
FUZZ_KNOWN_BIN := $(FUZZ_BUILD)/bin/fuzz_step_known_bugs
FUZZ_SEEDS := $(FUZZ_BUILD)/seeds
FUZZ_ENV = FEASCTRL_FUZZ_DATA=$(DRIVER_DATA) ASAN_OPTIONS=detect_leaks=1:halt_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
FUZZ_COMMON = -max_len=$(FUZZ_MAX_LEN) -timeout=$(FUZZ_TIMEOUT) -print_final_stats=1 -artifact_prefix=$(FUZZ_BUILD)/artifacts/

.PHONY: fuzz fuzz-build fuzz-runs fuzz-regress fuzz-tools

fuzz-tools:
	@$(SYSDEPS) sanitize
	@$(call require_tool,$(FUZZ_CC),clang libclang-rt-14-dev,fuzz)
	@printf '#include <stddef.h>\n#include <stdint.h>\nint LLVMFuzzerTestOneInput(const uint8_t *d, size_t n);\nint LLVMFuzzerTestOneInput(const uint8_t *d, size_t n) { (void)d; (void)n; return 0; }\n' \
	  > $(or $(TMPDIR),/tmp)/feasctrl-fuzz-probe.c
	@$(FUZZ_CC) -fsanitize=fuzzer,address,undefined $(or $(TMPDIR),/tmp)/feasctrl-fuzz-probe.c -o $(or $(TMPDIR),/tmp)/feasctrl-fuzz-probe 2>/dev/null || \
	  { echo "make fuzz: $(FUZZ_CC) cannot link -fsanitize=fuzzer,address,undefined: libFuzzer/sanitizer runtimes missing (Debian: apt-get install -y libclang-rt-14-dev)" >&2; exit 1; }
	@rm -f $(or $(TMPDIR),/tmp)/feasctrl-fuzz-probe.c $(or $(TMPDIR),/tmp)/feasctrl-fuzz-probe

fuzz-build: $(VENV)/.installed fuzz-tools
	$(MAKE) --no-print-directory driver-data ROBOT=$(ROBOT)
	@echo '$(FUZZ_CC) $(FUZZ_LIB_OPT) $(FUZZ_LIB_FLAGS)' | cmp -s - $(FUZZ_BUILD)/.flags || \
	  { rm -rf $(FUZZ_BUILD) && mkdir -p $(FUZZ_BUILD) && echo '$(FUZZ_CC) $(FUZZ_LIB_OPT) $(FUZZ_LIB_FLAGS)' > $(FUZZ_BUILD)/.flags; }
	$(MAKE) --no-print-directory build ROBOT=$(ROBOT) FLOAT=0 BUILD=$(FUZZ_BUILD) CC=$(FUZZ_CC) OPT=$(FUZZ_LIB_OPT) \
	  EXTRA_CFLAGS="$(FUZZ_LIB_FLAGS)"
	$(MAKE) --no-print-directory $(FUZZ_BIN) $(FUZZ_SELFTEST_BIN) $(FUZZ_KNOWN_BIN)
	rm -rf $(FUZZ_SEEDS) && $(PY) fuzz/seeds.py $(FUZZ_SEEDS) \
	  $$(sed -n 's/^#define FEASCTRL_NX \([0-9]*\).*/\1/p' $(FUZZ_BUILD)/include/feasctrl_robot_dims.h)
	@mkdir -p $(FUZZ_BUILD)/corpus $(FUZZ_BUILD)/artifacts

FUZZ_HARNESS = $(FUZZ_CC) -std=c99 -Wall -Wextra -Werror -pedantic -O1 -fsanitize=fuzzer $(FUZZ_SAN) -I$(FUZZ_BUILD)/include

$(FUZZ_BIN): fuzz/fuzz_step.c $(wildcard $(FUZZ_BUILD)/lib/libfeasctrl.a $(FUZZ_BUILD)/include/*.h)
	@mkdir -p $(dir $@)
	$(FUZZ_HARNESS) $< $(FUZZ_BUILD)/lib/libfeasctrl.a -lm -o $@

$(FUZZ_SELFTEST_BIN): fuzz/fuzz_step.c $(wildcard $(FUZZ_BUILD)/lib/libfeasctrl.a $(FUZZ_BUILD)/include/*.h)
	@mkdir -p $(dir $@)
	$(FUZZ_HARNESS) -DFUZZ_SELFTEST_FORBID_STATUS=5 $< $(FUZZ_BUILD)/lib/libfeasctrl.a -lm -o $@

$(FUZZ_KNOWN_BIN): fuzz/fuzz_step.c $(wildcard $(FUZZ_BUILD)/lib/libfeasctrl.a $(FUZZ_BUILD)/include/*.h)
	@mkdir -p $(dir $@)
	$(FUZZ_HARNESS) -DFUZZ_CHECK_KNOWN_BUGS $< $(FUZZ_BUILD)/lib/libfeasctrl.a -lm -o $@

fuzz: fuzz-build
	$(FUZZ_ENV) $(FUZZ_BIN) $(FUZZ_BUILD)/corpus $(FUZZ_SEEDS) fuzz/regressions $(FUZZ_COMMON) \
	  -max_total_time=$(FUZZ_SECONDS) $(FUZZ_ARGS)

fuzz-runs: fuzz-build
	rm -rf $(FUZZ_BUILD)/corpus-runs && mkdir -p $(FUZZ_BUILD)/corpus-runs
	$(FUZZ_ENV) $(FUZZ_BIN) $(FUZZ_BUILD)/corpus-runs $(FUZZ_SEEDS) $(FUZZ_COMMON) -runs=$(FUZZ_RUNS) -seed=$(FUZZ_SEED) $(FUZZ_ARGS)

fuzz-regress: fuzz-build
	$(FUZZ_ENV) $(FUZZ_BIN) $(FUZZ_COMMON) $(sort $(filter-out %.md fuzz/regressions/known-bugs,$(wildcard fuzz/regressions/*))) $(sort $(wildcard $(FUZZ_SEEDS)/*))

# Source coverage of the library reached by the corpus (llvm-cov): every input
# in build/r-fuzz/corpus, the seeds and fuzz/regressions run once.
FUZZ_COV_BUILD ?= build/$(ROBOT)-fuzzcov
FUZZ_COV_FLAGS := -fprofile-instr-generate -fcoverage-mapping
LLVM_PROFDATA ?= llvm-profdata
LLVM_COV ?= llvm-cov

.PHONY: fuzz-coverage
fuzz-coverage: fuzz-build
	@$(call require_tool,$(LLVM_COV),llvm,fuzz-coverage)
	$(MAKE) --no-print-directory build ROBOT=$(ROBOT) FLOAT=0 BUILD=$(FUZZ_COV_BUILD) CC=$(FUZZ_CC) OPT=-O1 EXTRA_CFLAGS="$(FUZZ_COV_FLAGS)"
	$(FUZZ_CC) -std=c99 -O1 -fsanitize=fuzzer $(FUZZ_COV_FLAGS) -I$(FUZZ_COV_BUILD)/include fuzz/fuzz_step.c \
	  $(FUZZ_COV_BUILD)/lib/libfeasctrl.a -lm -o $(FUZZ_COV_BUILD)/fuzz_step_cov
	rm -f $(FUZZ_COV_BUILD)/fuzz.profraw
	FEASCTRL_FUZZ_DATA=$(DRIVER_DATA) LLVM_PROFILE_FILE=$(FUZZ_COV_BUILD)/fuzz.profraw $(FUZZ_COV_BUILD)/fuzz_step_cov \
	  -runs=0 $(FUZZ_BUILD)/corpus $(FUZZ_SEEDS) fuzz/regressions
	$(LLVM_PROFDATA) merge -sparse $(FUZZ_COV_BUILD)/fuzz.profraw -o $(FUZZ_COV_BUILD)/fuzz.profdata
	$(LLVM_COV) report $(FUZZ_COV_BUILD)/fuzz_step_cov -instr-profile=$(FUZZ_COV_BUILD)/fuzz.profdata c_runtime/src/*.c
