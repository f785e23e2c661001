"""The C driver (tests/c/feasctrl_driver.c) under ASan + UBSan (make sanitize) and valgrind (make memcheck).

Both must run clean. Each has a negative control: the driver's --selftest
modes hand the library a state that is one element short, misaligned or
never written, and the tool must stop it with a report inside the library,
so a tool that is not watching (or a library built without it) fails here.
A missing tool is a failure with the package to install, never a skip.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from robot.spec import load_spec

sys.path.insert(0, str(Path(__file__).resolve().parent / "c"))
import pyhelpers as H  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
ROBOT = "biped2d"
SAN_DRIVER = ROOT / "build" / f"{ROBOT}-asan" / "bin" / "feasctrl_driver"
DRIVER = ROOT / "build" / f"{ROBOT}-tests" / "feasctrl_driver"

# The matrix the driver must have run (its summary table), case counts included,
# so that the matrix cannot silently shrink. Full run (make sanitize's static driver).
EXPECTED_CASES = {
    "valid: closed-loop ticks": None,            # the recorded run's length
    "random: states near the gait": 150,
    "random: wide states": 150,
    "bad x: NaN/Inf": 45,
    "bad x: absurd magnitudes": 70,
    "edge x: at the limit (valid)": 20,
    "edge x: -0 and subnormals (valid)": 10,
    "bad t": 14,
    "edge t: 0, -0, subnormal, t_max (valid)": 5,
    "NULL: feasctrl_step arguments": 16,
    "NULL: the other functions": 6,
    "feasctrl_width: bad rows": 41,
    "feasctrl_width: scales": 7,
    "feasctrl_status_message": 142,
    "uninitialised context": 16,
    "corrupted context: byte flips outside the OSQP workspace": None,  # every byte of the context's layout
    "corrupted context: guard words overwritten": 11,
    "copied context (memcpy of a used feasctrl_t)": 3,
    "bad config: omega*": 7,
    "bad config: enable_reset": 6,
    "bad config: infeasible_policy": 4,
    "bad config: alpha0 NaN/Inf": 75,
    "bad config: alpha0 beyond 1e6": 29,         # nalpha + 4
    "bad config: u_max": 35,                      # 7 per joint
    "bad config: several fields": 1,
    "edge config (valid)": 22,
    "edge config: u_max (valid)": 5,
    "singular J_y": None,                         # 3 ticks per singular configuration found
    "extreme trajectories (a top coefficient at +-1e6)": 10,   # 2 per output
    "QP failure (ERR_QP_FAILED)": 1,
}
# Library bugs the driver reports as KNOWN-BUG (see known_bugs[] in the driver): the
# driver exits non-zero when one of them stops reproducing (unless another one masks
# it: B6 keeps every QP failure, so B7, from being reached), so this stays true.
# B1, B2, B3 and B5 of the first report are fixed: the driver checks them as contract.
KNOWN_BUGS: set[str] = set()   # B6 and B7 are fixed too


def require(tool: str, packages: str):
    if shutil.which(tool) is None:
        pytest.fail(f"'{tool}' is not installed: the sanitizer/memcheck tests need it "
                    f"(Debian: apt-get install -y {packages}; .ci/run must install it)")


@pytest.fixture(scope="module")
def data(tmp_path_factory) -> Path:
    """The driver's data file, written by this test (closed-loop ticks from the normal build)."""
    path = tmp_path_factory.mktemp("driver") / "driver_data.txt"
    H.load_module("driver_data").write(ROBOT, path)
    return path


def make(*args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    return H.make(ROBOT, *args, timeout=timeout)


def summary(out: str) -> dict[str, tuple[int, int]]:
    table = {}
    for line in out.splitlines():
        m = re.match(r"^(.*?)\s+(\d+)\s+(\d+)$", line)
        if m and m.group(1) != "category":
            table[m.group(1)] = (int(m.group(2)), int(m.group(3)))
    return table


def check_driver_output(out: str, full: bool, empty: frozenset[str] = frozenset()):
    """The driver's summary: no failure, no unknown bug, every category of EXPECTED_CASES run with cases
    (with ``full``, their exact counts), except the categories in ``empty``, which must have none."""
    fails = [line for line in out.splitlines() if line.startswith(("FAIL", "FAILED"))]
    assert not fails, "\n".join(fails)[:4000]
    table = summary(out)
    seen = set(re.findall(r"^known bug (\S+):", out, re.M))
    assert seen <= KNOWN_BUGS, seen
    for name, want in EXPECTED_CASES.items():
        assert name in table, f"the driver did not run '{name}'"
        cases, failed = table[name]
        if name in empty:
            assert cases == 0 and failed == 0, (name, cases, failed)
            continue
        assert failed == 0 and cases > 0, (name, cases, failed)
        if full and want is not None:
            assert cases == want, f"'{name}': {cases} cases, expected {want}"


@pytest.fixture(scope="module")
def sanitize(data):
    require("clang", "clang libclang-rt-14-dev")
    r = make("sanitize", f"DRIVER_DATA={data}")
    return r


def test_sanitize_driver_runs_clean(sanitize):
    out = sanitize.stdout + sanitize.stderr
    assert sanitize.returncode == 0, out[-6000:]
    for marker in ("ERROR: AddressSanitizer", "ERROR: LeakSanitizer", "runtime error:", "UndefinedBehaviorSanitizer"):
        assert marker not in out, marker
    runs = re.split(r"^OK: no violations.*$", out, flags=re.M)
    assert len(runs) == 3, "both drivers (static and shared library) must finish clean"
    check_driver_output(runs[0], full=True)
    check_driver_output(runs[1], full=False)
    # the library was really built with the sanitizers
    nm = subprocess.run(["nm", "-u", str(ROOT / "build" / f"{ROBOT}-asan" / "lib" / "libfeasctrl.a")],
                        capture_output=True, text=True).stdout
    assert "__asan_" in nm and "__ubsan_" in nm


@pytest.mark.parametrize("kind, marker", [("oob", "AddressSanitizer: heap-buffer-overflow"),
                                          ("misaligned", "runtime error: load of misaligned address")])
def test_sanitizers_stop_a_planted_fault_inside_the_library(sanitize, data, kind, marker):
    assert sanitize.returncode == 0
    r = subprocess.run([str(SAN_DRIVER), str(data), "--selftest", kind], capture_output=True, text=True, timeout=60)
    out = r.stdout + r.stderr
    assert r.returncode != 0, out
    assert marker in out, out[-3000:]
    assert "c_runtime/src/" in out, "the report must point into the library's own sources"
    assert "no tool stopped it" not in out


@pytest.fixture(scope="module")
def memcheck(data):
    require("valgrind", "valgrind")
    return make("memcheck", f"DRIVER_DATA={data}")


def test_memcheck_driver_runs_clean(memcheck):
    out = memcheck.stdout + memcheck.stderr
    assert memcheck.returncode == 0, out[-6000:]
    assert re.search(r"^OK: no violations: \d+ cases in \d+ categories checked, no known bugs listed$", out, re.M)
    assert re.search(r"^memcheck: valgrind memcheck found no invalid access, no use of uninitialised memory "
                     r"and no leak in \d+ cases", out, re.M), out[-2000:]
    assert not re.search(r"==\d+== (Invalid|Conditional|Use of uninitialised|.*definitely lost)", out), out[-4000:]
    check_driver_output(out, full=False)


@pytest.mark.parametrize("kind, marker", [("oob", "Invalid read of size"),
                                          ("uninit", "Conditional jump or move depends on uninitialised value")])
def test_memcheck_stops_a_planted_fault_inside_the_library(memcheck, data, kind, marker):
    assert memcheck.returncode == 0
    r = subprocess.run(["valgrind", "--tool=memcheck", "--error-exitcode=1", "--leak-check=full", str(DRIVER),
                        str(data), "--selftest", kind], capture_output=True, text=True, timeout=120)
    out = r.stdout + r.stderr
    assert r.returncode == 1, out[-3000:]
    assert marker in out and "feasctrl_step" in out, out[-3000:]


def sweep(data: Path, which: str, stride: int) -> tuple[dict, dict, str, dict]:
    """The driver's --workspace-sweep over one OSQP workspace: every stride-th byte flipped (one per
    forked child) right after init, then the call that runs that solver. Returns the coverage the
    library claims (tests/c/pyhelpers.py: osqp_coverage), {(covered, outcome): count}, the output and
    {member: count} of the crashes, hangs and invalid answers."""
    cov = H.osqp_coverage(ROOT, ROBOT, which)
    args = [str(DRIVER), str(data), "--workspace-sweep", str(stride), "--sweep-list"] + \
        (["--sweep-sqp"] if which == "sqp" else [])
    r = subprocess.run(args, capture_output=True, text=True, timeout=300)
    counts: dict = {}
    per_member: dict = {}
    for line in r.stdout.splitlines():
        if line.startswith("sweep ") and not line.startswith("sweep reference"):
            _, off, outcome = line.split()
            key = (H.is_covered(cov, int(off)), outcome)
            counts[key] = counts.get(key, 0) + 1
            if outcome in ("crash", "hang", "invalid"):
                m = H.member_of(cov, int(off))
                per_member[m] = per_member.get(m, 0) + 1
    assert sum(counts.values()) == -(-cov["size"] // stride), (counts, cov["size"])
    print(f"{which} workspace ({cov['size']} bytes, every {stride}): {counts}; failures by member: {per_member}")
    return cov, counts, r.stdout, per_member


# B4 (fixed). What is guaranteed: before OSQP runs on a workspace, a digest of
# its invariant parts (the structs of pointers and sizes, the sparsity patterns, the
# symbolic factorisation), its bounding settings (max_iter, scaling, check_termination,
# adaptive_rho_interval) and the solver's own pointers must match init. So a flip in any
# byte the generated *_digest()/*_SETTINGS_OK()/*_BOUND() claims to cover must give
# ERR_CORRUPTED, with a zero torque, the next time OSQP runs: the sweep flips right after
# init and runs the first tick, which always runs OSQP (there is no previous active set).
# Later ticks usually skip OSQP (the exact active-set solve from the previous tick's
# active set), so a flip after the first tick is caught only when OSQP next runs.
# What is NOT covered: the numeric parts (values of P, A, q, l, u, the iterates, rho,
# the numeric factor L_x/D/Dinv, the scaling vectors) — they are recomputed or only
# make the answer wrong, which the exact refinement and the torque clamp bound — and the
# scalars OSQP updates as it runs in the structs that mix them with pointers (OSQPData,
# OSQPWorkspace, the QDLDL solver, OSQPScaling): of those the pointers and sizes are
# checked (codegen/emit_osqp.py: mixed_structs_bound; the pointers OSQP swaps itself
# against the set they swap among), so no flip anywhere crashes a tick.


@pytest.mark.parametrize("which, stride", [("tick", 1), ("sqp", 2)])
def test_flips_in_the_digested_osqp_parts_are_caught_when_osqp_runs(memcheck, data, which, stride):
    assert memcheck.returncode == 0          # the driver is built
    cov, counts, out, _ = sweep(data, which, stride)
    ref = re.search(r"^sweep reference: (.*)$", out, re.M)
    assert ref, out[-2000:]
    if which == "tick":
        assert "OSQP ran: yes" in ref.group(1), ref.group(1)   # else the sweep proves nothing
    covered = {k[1]: v for k, v in counts.items() if k[0]}
    assert sum(covered.values()) > 0.2 * cov["size"] / stride, counts   # the digest covers a real share
    assert set(covered) == {"detected"}, f"flips in digested bytes not caught: {covered}"


def test_osqp_workspace_flips_never_crash(memcheck, data):
    """Every byte of the tick's OSQP workspace flipped (one per forked child): never a crash, a hang
    or an invalid torque, whatever else happens."""
    assert memcheck.returncode == 0
    _, counts, _, per_member = sweep(data, "tick", 1)
    bad = {k: v for k, v in counts.items() if k[1] in ("crash", "hang", "invalid")}
    assert not bad, (bad, per_member)


# The same driver on the 10-joint biped3d (contact rows, re-rooted): its plain build (no tool),
# a lighter matrix (every 64th scratch byte). The whole matrix's categories must run clean.
OTHER_ROBOT = "biped3d"


def test_driver_runs_clean_on_biped3d(tmp_path):
    path = H.load_module("driver_data").write(OTHER_ROBOT, tmp_path / "driver_data.txt")
    r = H.make(OTHER_ROBOT, "driver")
    assert r.returncode == 0, (r.stdout + r.stderr)[-4000:]
    exe = ROOT / "build" / f"{OTHER_ROBOT}-tests" / "feasctrl_driver"
    r = subprocess.run([str(exe), str(path), "--random", "30", "--flip-stride", "64"], capture_output=True, text=True,
                       timeout=600)
    out = r.stdout + r.stderr
    assert r.returncode == 0, out[-6000:]
    assert re.search(r"^OK: no violations: \d+ cases", out, re.M)
    # biped3d's soft CLF row ([solver].clf_soft_gain): its tick QP starts at the CLF-relaxed stage, and
    # driver_data's search (a top coefficient at +-1e3..1e6) finds no tick that fails it (measured
    # 2026-12-21); the biped2d runs above keep the ERR_QP_FAILED path covered
    empty = frozenset({"QP failure (ERR_QP_FAILED)"}) if load_spec(OTHER_ROBOT).solver.clf_soft_gain > 0 else frozenset()
    if empty:
        assert "note: the data has no QP-failure case" in out
    check_driver_output(out, full=False, empty=empty)
