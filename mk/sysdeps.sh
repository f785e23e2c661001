#!/usr/bin/env bash
# The system packages a make target needs (Debian/Ubuntu names), found or installed.
#
#   bash mk/sysdeps.sh [--check] GROUP...
#
# GROUP: env (Python 3.11+ with venv), build (C compiler, make, binutils), demo (env + build),
# firmware (ARM cross gcc + newlib, QEMU, valgrind's callgrind.h), sanitize (clang + its
# runtimes), memcheck (valgrind), link (pkg-config, cmake), test (all of them).
#
# Nothing missing: silent, exit 0. Something missing:
#   * as root with apt-get: says what it installs, installs it (apt-get update + install), checks again;
#   * otherwise, or with --check: prints the one command that installs it and exits 1, so that the
#     make target stops before anything else runs.
# Every probe is of the tool itself (a command, a header, a runtime library), not of a package
# database: a tool installed some other way counts as present.
set -uo pipefail

check_only=0
groups=()
for a in "$@"; do
    case "$a" in
        --check) check_only=1 ;;
        env|build|demo|firmware|sanitize|memcheck|link|test) groups+=("$a") ;;
        *) echo "mk/sysdeps.sh: unknown argument '$a' (groups: env build demo firmware sanitize memcheck link test)" >&2
           exit 2 ;;
    esac
done
((${#groups[@]})) || groups=(test)
# FEASCTRL_SYSDEPS_TARGET names the make target in the messages (default: the groups).
target=${FEASCTRL_SYSDEPS_TARGET:-make ${groups[*]}}

want() { local g; for g in "${groups[@]}"; do [[ " $* " == *" $g "* ]] && return 0; done; return 1; }
have() { command -v "$1" >/dev/null 2>&1; }

# The clang major version: the installed clang's, else the candidate apt would install.
clang_major() {
    if have clang; then clang -dumpversion 2>/dev/null | cut -d. -f1; return; fi
    apt-cache depends clang 2>/dev/null | sed -n 's/^ *Depends: clang-\([0-9][0-9]*\)$/\1/p' | head -n1
}

missing=()   # packages
why=()       # what each is for
need() { local p; for p in "${missing[@]}"; do [ "$p" = "$1" ] && return; done; missing+=("$1"); why+=("$2"); }

probe() {
    missing=(); why=()
    if want env demo test; then
        if ! have python3; then need python3 "Python 3.11+"
        elif ! python3 -c 'import sys; sys.exit(sys.version_info < (3, 11))' 2>/dev/null; then
            echo "$target: python3 is $(python3 -V 2>&1 | cut -d' ' -f2); feasctrl needs Python 3.11 or newer" \
                 "(set PYTHON3=/path/to/python3.11 or newer)" >&2
            exit 1
        fi
        have python3 && ! python3 -c 'import venv, ensurepip' 2>/dev/null && need python3-venv "the .venv environment"
    fi
    if want build demo test; then
        have cc || need build-essential "the C compiler"
        have make || need make "make"
        for t in ld ar objcopy nm; do have "$t" || need binutils "the linker and objcopy/nm"; done
    fi
    if want link test; then
        have pkg-config || need pkg-config "the pkg-config link test"
        have cmake || need cmake "the CMake find_package test"
    fi
    if want firmware test; then
        have arm-none-eabi-gcc || need gcc-arm-none-eabi "the Cortex-M cross builds"
        if have arm-none-eabi-gcc && ! arm-none-eabi-gcc -print-file-name=libm.a 2>/dev/null | grep -q /; then
            need libnewlib-arm-none-eabi "the Cortex-M C library (newlib)"
        elif ! have arm-none-eabi-gcc; then
            need libnewlib-arm-none-eabi "the Cortex-M C library (newlib)"
        fi
        have qemu-system-arm || need qemu-system-arm "the QEMU replays on the MPS2 boards"
    fi
    if want firmware memcheck test; then
        { have valgrind && [ -f /usr/include/valgrind/callgrind.h ]; } || need valgrind "memcheck and the instruction counts"
    fi
    if want sanitize test; then
        have clang || need clang "the ASan/UBSan and libFuzzer builds"
        local v; v=$(clang_major)
        if [ -z "$v" ]; then
            need libclang-rt-dev "clang's sanitizer and libFuzzer runtimes"
        elif ! ls /usr/lib/llvm-"$v"/lib/clang/*/lib/linux/libclang_rt.fuzzer-x86_64.a >/dev/null 2>&1 \
             && ! ls /usr/lib/clang/*/lib/linux/libclang_rt.fuzzer-x86_64.a >/dev/null 2>&1; then
            need "libclang-rt-$v-dev" "clang's sanitizer and libFuzzer runtimes"
        fi
    fi
}

report() {
    local i
    for i in "${!missing[@]}"; do printf '  %-26s %s\n' "${missing[$i]}" "${why[$i]}" >&2; done
}

probe
((${#missing[@]})) || exit 0

if [ "$check_only" = 1 ] || [ "$(id -u)" != 0 ] || ! have apt-get; then
    echo "$target: missing system packages:" >&2
    report
    sudo=""; [ "$(id -u)" != 0 ] && sudo="sudo "
    echo "Install them with this one command, then run $target again:" >&2
    echo "  ${sudo}apt-get install -y ${missing[*]}" >&2
    echo "(if apt-get cannot find a package, run '${sudo}apt-get update' first)" >&2
    exit 1
fi

log=${TMPDIR:-/tmp}/feasctrl-apt.log
echo "$target: installing the missing system packages (apt-get; log: $log):" >&2
report
export DEBIAN_FRONTEND=noninteractive
if ! { apt-get update -qq && apt-get install -y -qq -o DPkg::Lock::Timeout=300 "${missing[@]}"; } >"$log" 2>&1; then
    tail -n 20 "$log" >&2
    echo "$target: apt-get install failed (see $log)" >&2
    exit 1
fi
# clang's runtime package is named after the version just installed: a second round.
probe
if ((${#missing[@]})); then
    echo "$target: installing:" >&2
    report
    apt-get install -y -qq -o DPkg::Lock::Timeout=300 "${missing[@]}" >>"$log" 2>&1 || { tail -n 20 "$log" >&2; exit 1; }
    probe
fi
if ((${#missing[@]})); then
    echo "$target: still missing after apt-get install:" >&2
    report
    exit 1
fi
echo "$target: system packages installed" >&2
