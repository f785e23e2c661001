"""Helpers shared by the robustness tests (tests/test_bad_inputs.py, tests/test_properties.py).

Raw cffi access to libfeasctrl: contexts whose bytes the tests can damage,
ticks with any argument NULL, bit-level comparison of two contexts' answers.
Loaded by path (tests/c is not a package):

    helpers = load_helpers()
"""

from __future__ import annotations

import contextlib
import fcntl
import importlib.util
import os
import struct
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from feasctrl_tools.capi import private_fields, public_header

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]


@contextlib.contextmanager
def file_lock(path: Path):
    """An exclusive flock on ``path`` (created if missing) for the duration of the block.

    The suite runs in parallel (pytest-xdist): work that writes into a fixed place in the tree
    (a build directory, a cache file) holds the lock next to it, so a second worker, or a second
    pytest, waits and then finds the work done (make: up to date) instead of racing the first."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


# The build directory each make target of the sanitizer and fuzz tests writes (mk/sanitize.mk, mk/fuzz.mk),
# by target: its lock is build/<robot>-<suffix>.lock.
MAKE_LOCKS = {"sanitize": "asan", "memcheck": "tests", "driver": "tests", "driver-data": "tests",
              "fuzz": "fuzz", "fuzz-build": "fuzz", "fuzz-runs": "fuzz", "fuzz-regress": "fuzz"}

# feasctrl_info_t's scalar fields (ints, reals) and its status codes, from feasctrl.h itself
# (feasctrl_tools.capi): a field or a status the header gains is here without an edit.
HEADER = public_header()
INFO_REALS = HEADER.fields("info", kind="real", scalar=True)
INFO_INTS = HEADER.fields("info", kind="int", scalar=True)
INFO_ARRAYS = HEADER.fields("info", scalar=False)   # mu: compared element by element (ny of them)
if INFO_ARRAYS != ("mu",):
    raise RuntimeError(f"feasctrl_info_t has arrays {INFO_ARRAYS}: Raw.step compares mu only")

# Status codes: OK, WARN_..., ERR_... as module names (enum feasctrl_status without FEASCTRL_).
globals().update(HEADER.status)
WARNINGS = set(HEADER.warnings)
KNOWN = set(HEADER.status.values())


def layout_fields(build: Path) -> tuple[str, ...]:
    """feasctrl_t's fields, private ones included, from the built header itself (feasctrl_tools.capi
    through cffi): a field added in C is here without an edit."""
    return private_fields(Path(build) / "include")


def layout(build: Path) -> dict[str, tuple[int, int]]:
    """(offset, size) of feasctrl_t's fields, by compiling offsetof against build/include (cached there)."""
    build = Path(build)
    out = build / "tests" / "layout.txt"
    header = build / "include" / "feasctrl.h"
    fields = layout_fields(build)
    with file_lock(build / "tests.lock"):     # the cache file is shared by the suite's workers
        return _layout(build, out, header, fields)


def _layout(build: Path, out: Path, header: Path, fields) -> dict[str, tuple[int, int]]:
    stale = not out.is_file() or out.stat().st_mtime < header.stat().st_mtime or \
        {line.split()[0] for line in out.read_text().splitlines()} != {"sizeof", *fields}
    if stale:
        import subprocess
        import tempfile
        lines = ['#include <stdio.h>', '#include <stddef.h>', '#include "feasctrl.h"', "int main(void) {",
                 '    printf("sizeof %lu %lu\\n", (unsigned long)sizeof(feasctrl_t), (unsigned long)sizeof(feasctrl_t));']
        for f in fields:
            lines.append(f'    printf("{f} %lu %lu\\n", (unsigned long)offsetof(feasctrl_t, {f}), '
                         f'(unsigned long)sizeof(((feasctrl_t *)0)->{f}));')
        lines += ["    return 0;", "}"]
        out.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory() as d:
            src, exe = Path(d) / "layout.c", Path(d) / "layout"
            src.write_text("\n".join(lines) + "\n")
            subprocess.run(["cc", "-std=c99", f"-I{build / 'include'}", str(src), "-o", str(exe)], check=True)
            text = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout
        tmp = out.with_name(f"{out.name}.{os.getpid()}")
        tmp.write_text(text)
        os.replace(tmp, out)
    return {k: (int(a), int(b)) for k, a, b in (line.split() for line in out.read_text().splitlines())}


def load_module(name: str):
    spec = importlib.util.spec_from_file_location(f"_feasctrl_tests_{name}", HERE / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def bits(v: float) -> bytes:
    return struct.pack("<d", float(v))


@dataclass
class Tick:
    status: int
    u: np.ndarray | None     # None when u was NULL
    info: tuple | None       # every field, reals as their bits; None when info was NULL
    info_status: int | None


class Raw:
    """libfeasctrl through cffi with nothing in the way (sim_harness.library.CController raises on errors)."""

    def __init__(self, L):
        self.L, self.ffi, self.c = L, L.ffi, L.lib
        self.nx, self.nu, self.ny, self.na, self.nr = L.nx, L.nu, L.ny, L.nalpha, L.nrows
        self.u_max = L.u_max()
        self.t_max = float(self.c.feasctrl_t_max())
        self.size = self.ffi.sizeof("feasctrl_t")
        # The private layout (for the fault injection), from the compiler: offsetof on the header.
        lay = layout(L.build)
        if lay["sizeof"] != (self.size, self.size):
            raise RuntimeError(f"feasctrl_t is {lay['sizeof'][0]} bytes to cc, {self.size} to cffi")
        self.layout = lay
        self.off_head = lay["guard_head"][0]
        self.off_alpha = lay["alpha"][0]
        self.off_omega = lay["omega_star"][0]
        self.off_enable_reset = lay["enable_reset"][0]
        self.off_u_last = lay["u_last"][0]
        self.off_u_max = lay["u_max"][0]
        self.off_param_check = lay["param_check"][0]
        self.off_tail = lay["guard_tail"][0]

    # -- contexts -------------------------------------------------------------
    def new_ctx(self):
        return self.ffi.new("feasctrl_t *")

    def config(self, alpha0=None, omega_star=None, enable_reset=0, u_max=None):
        cfg = self.ffi.new("feasctrl_config_t *")
        self.c.feasctrl_default_config(cfg)
        keep = []
        if alpha0 is not None:
            keep.append(self.ffi.new("feasctrl_real[]", [float(a) for a in alpha0]))
            cfg.alpha0 = keep[-1]
        if u_max is not None:
            keep.append(self.ffi.new("feasctrl_real[]", [float(a) for a in u_max]))
            cfg.u_max = keep[-1]
        if omega_star is not None:
            cfg.omega_star = omega_star
        cfg.enable_reset = enable_reset
        return cfg, keep

    def init(self, ctx, alpha0=None, omega_star=None, enable_reset=0, u_max=None) -> int:
        cfg, _keep = self.config(alpha0, omega_star, enable_reset, u_max)
        return self.c.feasctrl_init(ctx, cfg)

    def buf(self, ctx):
        return self.ffi.buffer(ctx, self.size)

    # -- ticks ------------------------------------------------------------------
    def step(self, ctx, t, x, give_u=True, give_info=True, poison=0xA5) -> Tick:
        ffi = self.ffi
        xa = ffi.NULL if x is None else ffi.new("feasctrl_real[]", [float(v) for v in x])
        ua = ffi.new("feasctrl_real[]", [float("nan")] * self.nu) if give_u else ffi.NULL
        ia = ffi.new("feasctrl_info_t *") if give_info else ffi.NULL
        if give_info:
            ffi.memmove(ia, bytes([poison]) * ffi.sizeof("feasctrl_info_t"), ffi.sizeof("feasctrl_info_t"))
        st = self.c.feasctrl_step(ctx if ctx is not None else ffi.NULL, float(t), xa, ua, ia)
        u = np.array([ua[i] for i in range(self.nu)]) if give_u else None
        info = None
        ist = None
        if give_info:
            info = tuple(getattr(ia, f) for f in INFO_INTS) + tuple(bits(getattr(ia, f)) for f in INFO_REALS) + \
                tuple(bits(ia.mu[i]) for i in range(self.ny))
            ist = ia.status
        return Tick(status=st, u=u, info=info, info_status=ist)

    def last_qp(self, ctx):
        ffi = self.ffi
        A = ffi.new("feasctrl_real[]", self.nr * self.ny)
        b = ffi.new("feasctrl_real[]", self.nr)
        lam = ffi.new("feasctrl_real[]", self.nr)
        st = self.c.feasctrl_last_qp(ctx, A, b, lam)
        return st, bytes(ffi.buffer(A)), bytes(ffi.buffer(b)), bytes(ffi.buffer(lam))

    def alpha(self, ctx) -> bytes:
        a = self.ffi.new("feasctrl_real[]", [float("nan")] * self.na)
        self.c.feasctrl_get_alpha(ctx, a)
        return bytes(self.ffi.buffer(a))

    def nominal_alpha(self) -> np.ndarray:
        return self.L.nominal_alpha()


def torque_problems(raw: Raw, tick: Tick, safe: np.ndarray | None) -> list[str]:
    """What is wrong with a tick's torque: not written, not finite, beyond u_max, not the safe torque."""
    out = []
    u = tick.u
    if u is None:
        return out
    if not np.all(np.isfinite(u)):
        out.append(f"u not finite (or not written): {u}")
    elif np.any(np.abs(u) > raw.u_max):
        out.append(f"|u| beyond u_max: {u}")
    if safe is not None and not (np.all(np.isfinite(u)) and u.tobytes() == np.asarray(safe, float).tobytes()):
        out.append(f"u = {u} is not the safe torque {safe}")
    return out


class TwinPair:
    """S sees the bad inputs, T only the valid ticks; every valid tick must give both the same bits."""

    def __init__(self, raw: Raw, ticks, **cfg):
        self.raw, self.ticks, self.cfg = raw, ticks, cfg
        self.S, self.T = raw.new_ctx(), raw.new_ctx()
        self.last_u = None
        assert raw.init(self.S, **cfg) == OK and raw.init(self.T, **cfg) == OK

    def reinit(self):
        assert self.raw.init(self.S, **self.cfg) == OK and self.raw.init(self.T, **self.cfg) == OK
        self.last_u = None

    def safe(self) -> np.ndarray:
        return np.zeros(self.raw.nu) if self.last_u is None else self.last_u.copy()

    def valid(self, t, x) -> list[str]:
        r = self.raw
        a = r.step(self.S, t, x, poison=0x00)
        b = r.step(self.T, t, x, poison=0xFF)   # different poisons: an unwritten info field differs
        out = []
        if a.status != b.status or a.u.tobytes() != b.u.tobytes() or a.info != b.info:
            out.append(f"tick at t={t}: S gave {a.status} {a.u}, its twin {b.status} {b.u} (or info differs)")
        if r.last_qp(self.S) != r.last_qp(self.T):
            out.append(f"tick at t={t}: feasctrl_last_qp differs from the twin's")
        if r.alpha(self.S) != r.alpha(self.T):
            out.append(f"tick at t={t}: alpha differs from the twin's")
        if a.status not in KNOWN or a.info_status != a.status:
            out.append(f"tick at t={t}: status {a.status}, info.status {a.info_status}")
        out += torque_problems(r, a, None)
        if a.status >= 0:
            self.last_u = a.u
        return out

    def history(self, k0: int, n: int) -> tuple[list[str], int]:
        out = []
        for k in range(k0, k0 + n):
            out += self.valid(*self.ticks[k])
        return out, k0 + n


# -- the embedded OSQP workspaces inside feasctrl_t (for the byte-flip sweep) -----------------


def osqp_coverage(root: Path, robot: str, which: str) -> dict:
    """What the library says it checks in one OSQP workspace (which: 'tick' -> feasctrl_t.qp, 'sqp' -> .qp_sqp).

    Read from the generated sources themselves, so the test holds the library to its
    own claim: the members that feasctrl_<robot>_osqp_<which>_digest() hashes, the
    settings that <..>_SETTINGS_OK() compares, the solver pointers that <..>_BOUND()
    compares. Returns {"members": [(name, offset, size, covered)], "start": offset of
    the workspace in feasctrl_t, "size": its size}; offsets are from feasctrl_t's start.
    """
    import re
    import subprocess
    import tempfile
    root = Path(root)
    gen = root / "generated" / robot
    build = root / "build" / robot
    field = {"tick": "qp", "sqp": "qp_sqp"}[which]
    header = (build / "include" / f"feasctrl_{robot}_osqp_{which}.h").read_text()
    source = (gen / f"feasctrl_{robot}_osqp_{which}.c").read_text()
    body = re.search(r"typedef struct \{(.*?)\} feasctrl_\w+_osqp_\w+_t;", header, re.S).group(1)
    members = re.findall(r"^\s*[A-Za-z_][\w\s\*]*?\b(\w+)(?:\[\d+\])?;", body, re.M)
    digest = re.search(r"_digest\(const [^)]*\)\s*\{(.*?)\n\}", source, re.S).group(1)
    # whole members: the bytes of structs, the index arrays by value (digest_ints over all their entries)
    covered = (re.findall(r"digest_bytes\(h, &w->([\w.]+), sizeof", digest)
               + re.findall(r"digest_ints\(h, w->([\w.]+), \d+\)", digest))
    settings = re.findall(r"\(w\)->ws_settings\.(\w+)", re.search(r"_SETTINGS_OK\(w\)(.*?)\n\n", header, re.S).group(1))
    bound = re.findall(r"\(w\)->ws_solver\.(\w+)", re.search(r"_BOUND\(w\)(.*?)\n\n", header, re.S).group(1))
    exprs = [m for m in members] + covered + [f"ws_settings.{s}" for s in settings] + [f"ws_solver.{b}" for b in bound]
    lines = ["#include <stdio.h>", "#include <stddef.h>", '#include "feasctrl.h"', "int main(void) {",
             f'    printf("ws %lu %lu\\n", (unsigned long)offsetof(feasctrl_t, {field}), '
             f'(unsigned long)sizeof(((feasctrl_t *)0)->{field}));']
    for e in exprs:
        lines.append(f'    printf("{e} %lu %lu\\n", (unsigned long)offsetof(feasctrl_t, {field}.{e}), '
                     f'(unsigned long)sizeof(((feasctrl_t *)0)->{field}.{e}));')
    lines += ["    return 0;", "}"]
    with tempfile.TemporaryDirectory() as d:
        src, exe = Path(d) / "ws_layout.c", Path(d) / "ws_layout"
        src.write_text("\n".join(lines) + "\n")
        subprocess.run(["cc", "-std=c99", f"-I{build / 'include'}", str(src), "-o", str(exe)], check=True)
        out = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout
    table = {}
    for line in out.splitlines():
        name, off, size = line.split()
        table[name] = (int(off), int(size))
    start, size = table.pop("ws")
    cov_spans = [table[e] for e in covered] + [table[f"ws_settings.{s}"] for s in settings] + \
        [table[f"ws_solver.{b}"] for b in bound]
    return dict(start=start, size=size, covered_spans=cov_spans,
                members=[(m, *table[m]) for m in members], digest_members=covered, settings=settings, bound=bound)


def member_of(cov: dict, off: int) -> str:
    for name, o, n in cov["members"]:
        if o <= off < o + n:
            return name
    return "padding"


def is_covered(cov: dict, off: int) -> bool:
    return any(o <= off < o + n for o, n in cov["covered_spans"])


def make(robot: str, *args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    """``make ARGS ROBOT=robot`` at the repository's top, output captured (the sanitizer and fuzz tests)."""
    root = Path(__file__).resolve().parents[2]
    lock = root / "build" / f"{robot}-{MAKE_LOCKS.get(args[0], 'make')}.lock"
    with file_lock(lock):
        return subprocess.run(["make", "--no-print-directory", *args, f"ROBOT={robot}"], cwd=root, capture_output=True,
                              text=True, timeout=timeout)
