# The C driver (tests/c/feasctrl_driver.c) under AddressSanitizer +
# UndefinedBehaviorSanitizer, and under valgrind's memcheck.
#
#   make sanitize ROBOT=r     ASan+UBSan build of the library in build/r-asan/, the driver
#                             linked against its static and its shared library, both run clean
#   make memcheck ROBOT=r     the driver against the normal build/r/ under valgrind memcheck
#   make driver ROBOT=r       the driver against build/r/ (build/r-tests/feasctrl_driver)
#   make driver-data ROBOT=r  build/r-tests/driver_data.txt (closed-loop ticks etc.; tests/c/driver_data.py)
#
# Tools: clang with its sanitizer runtimes (Debian: clang libclang-rt-14-dev), valgrind.
# A missing tool is an error, never a skip.

SAN_CC ?= clang
SAN_FLAGS ?= -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer -g
SAN_OPT ?= -O1
SAN_BUILD ?= build/$(ROBOT)-asan
REF_BUILD := build/$(ROBOT)
TESTS_BUILD ?= build/$(ROBOT)-tests
DRIVER_DATA ?= $(TESTS_BUILD)/driver_data.txt
DRIVER_ARGS ?=
# The shared-library driver repeats a lighter matrix: the point is the link step.
DRIVER_SHARED_ARGS ?= --random 20 --flip-stride 16
MEMCHECK_ARGS ?= --random 40 --flip-stride 16
VALGRIND ?= valgrind
VALGRIND_FLAGS ?= --tool=memcheck --error-exitcode=1 --leak-check=full --quiet
ASAN_OPTIONS_RUN ?= detect_leaks=1:halt_on_error=1:detect_stack_use_after_return=1:strict_string_checks=1:check_initialization_order=1
UBSAN_OPTIONS_RUN ?= print_stacktrace=1:halt_on_error=1

DRIVER_SRC := tests/c/feasctrl_driver.c
DRIVER_CFLAGS := -std=c99 -Wall -Wextra -Werror -pedantic -g

# $(call require_tool,command,debian packages,what needs it)
require_tool = command -v $(1) >/dev/null 2>&1 || { echo "make $(3): '$(1)' not found: install it (Debian: apt-get install -y $(2))" >&2; exit 1; }

.PHONY: sanitize memcheck driver driver-data sanitize-tools

sanitize-tools:
	@$(SYSDEPS) sanitize
	@$(call require_tool,$(SAN_CC),clang libclang-rt-14-dev,sanitize)
	@printf 'int main(void){return 0;}\n' > $(or $(TMPDIR),/tmp)/feasctrl-san-probe.c
	@$(SAN_CC) $(SAN_FLAGS) $(or $(TMPDIR),/tmp)/feasctrl-san-probe.c -o $(or $(TMPDIR),/tmp)/feasctrl-san-probe 2>/dev/null || \
	  { echo "make sanitize: $(SAN_CC) cannot link $(SAN_FLAGS): the sanitizer runtimes are missing (Debian: apt-get install -y libclang-rt-14-dev)" >&2; exit 1; }
	@rm -f $(or $(TMPDIR),/tmp)/feasctrl-san-probe.c $(or $(TMPDIR),/tmp)/feasctrl-san-probe

driver-data: $(VENV)/.installed
	$(MAKE) --no-print-directory build ROBOT=$(ROBOT) FLOAT=0 BUILD=$(REF_BUILD)
	$(MAKE) --no-print-directory $(DRIVER_DATA)

# The data come from the normal double build (the closed loop runs on it through cffi).
$(DRIVER_DATA): tests/c/driver_data.py $(wildcard $(REF_BUILD)/lib/libfeasctrl.so)
	$(PY) tests/c/driver_data.py $(ROBOT) $@

driver: $(VENV)/.installed
	$(MAKE) --no-print-directory build ROBOT=$(ROBOT) FLOAT=0 BUILD=$(REF_BUILD)
	$(MAKE) --no-print-directory $(TESTS_BUILD)/feasctrl_driver

$(TESTS_BUILD)/feasctrl_driver: $(DRIVER_SRC) $(wildcard $(REF_BUILD)/lib/libfeasctrl.a $(REF_BUILD)/include/*.h)
	@mkdir -p $(dir $@)
	$(CC) $(DRIVER_CFLAGS) -O1 -I$(REF_BUILD)/include $< $(REF_BUILD)/lib/libfeasctrl.a -lm -o $@

# The library's shared-object link step takes no sanitizer flags (the Makefile
# passes neither EXTRA_CFLAGS nor LDFLAGS to it): the .so then carries
# unresolved __asan_*/__ubsan_* references, which the sanitized driver
# executable (it links the runtimes and exports them) resolves at load time.
$(SAN_BUILD)/bin/feasctrl_driver: $(DRIVER_SRC) $(wildcard $(SAN_BUILD)/lib/libfeasctrl.a $(SAN_BUILD)/include/*.h)
	@mkdir -p $(dir $@)
	$(SAN_CC) $(DRIVER_CFLAGS) $(SAN_FLAGS) $(SAN_OPT) -I$(SAN_BUILD)/include $< $(SAN_BUILD)/lib/libfeasctrl.a -lm -o $@

$(SAN_BUILD)/bin/feasctrl_driver_shared: $(DRIVER_SRC) $(wildcard $(SAN_BUILD)/lib/libfeasctrl.so $(SAN_BUILD)/include/*.h)
	@mkdir -p $(dir $@)
	$(SAN_CC) $(DRIVER_CFLAGS) $(SAN_FLAGS) $(SAN_OPT) -I$(SAN_BUILD)/include $< -L$(SAN_BUILD)/lib -l:libfeasctrl.so \
	  -Wl,-rpath,$(abspath $(SAN_BUILD)/lib) -lm -o $@

sanitize: $(VENV)/.installed sanitize-tools
	$(MAKE) --no-print-directory driver-data ROBOT=$(ROBOT)
	@echo '$(SAN_CC) $(SAN_OPT) $(SAN_FLAGS)' | cmp -s - $(SAN_BUILD)/.flags || \
	  { rm -rf $(SAN_BUILD) && mkdir -p $(SAN_BUILD) && echo '$(SAN_CC) $(SAN_OPT) $(SAN_FLAGS)' > $(SAN_BUILD)/.flags; }
	$(MAKE) --no-print-directory build ROBOT=$(ROBOT) FLOAT=0 BUILD=$(SAN_BUILD) CC=$(SAN_CC) OPT=$(SAN_OPT) EXTRA_CFLAGS="$(SAN_FLAGS)"
	$(MAKE) --no-print-directory $(SAN_BUILD)/bin/feasctrl_driver $(SAN_BUILD)/bin/feasctrl_driver_shared
	ASAN_OPTIONS=$(ASAN_OPTIONS_RUN) UBSAN_OPTIONS=$(UBSAN_OPTIONS_RUN) $(SAN_BUILD)/bin/feasctrl_driver $(DRIVER_DATA) $(DRIVER_ARGS)
	ASAN_OPTIONS=$(ASAN_OPTIONS_RUN) UBSAN_OPTIONS=$(UBSAN_OPTIONS_RUN) $(SAN_BUILD)/bin/feasctrl_driver_shared $(DRIVER_DATA) $(DRIVER_SHARED_ARGS)

memcheck: $(VENV)/.installed
	@$(SYSDEPS) memcheck
	@$(call require_tool,$(VALGRIND),valgrind,memcheck)
	$(MAKE) --no-print-directory driver-data ROBOT=$(ROBOT)
	$(MAKE) --no-print-directory driver ROBOT=$(ROBOT)
	@echo '$(VALGRIND) $(VALGRIND_FLAGS) $(TESTS_BUILD)/feasctrl_driver $(DRIVER_DATA) $(MEMCHECK_ARGS)'
	@$(VALGRIND) $(VALGRIND_FLAGS) $(TESTS_BUILD)/feasctrl_driver $(DRIVER_DATA) $(MEMCHECK_ARGS) > $(TESTS_BUILD)/memcheck.txt 2>&1; \
	  st=$$?; cat $(TESTS_BUILD)/memcheck.txt; [ $$st = 0 ] || exit $$st; \
	  n=$$(sed -n 's/^OK: no violations[^:]*: \([0-9]*\) cases.*/\1/p' $(TESTS_BUILD)/memcheck.txt); \
	  echo "memcheck: valgrind memcheck found no invalid access, no use of uninitialised memory and no leak in $$n cases" \
	       "of the C driver (tests/c/feasctrl_driver.c $(MEMCHECK_ARGS)) against $(REF_BUILD)/lib/libfeasctrl.a"
