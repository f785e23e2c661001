"""Firmware tooling: record a host closed-loop run, replay it (host cffi, host
program, QEMU), read the replay program's output, and the footprint and
instruction-count reports behind ``make firmware`` and ``make icount``.

    python firmware/fwtools.py record ROBOT SAMPLES [--hybrid] [--budget B]
                                                  (plain: enable_reset=0; hybrid: 1, scenario u_max;
                                                   B: feasctrl_config_t.reset_budget, else the spec's)
    python firmware/fwtools.py qemu ROBOT [--budget B] SAMPLES...
                                                  (replay on both boards, compare with the host; B: the
                                                   budget the samples were recorded with)
    python firmware/fwtools.py footprint ROBOT                   (after the builds; writes the footprint json files)
    python firmware/fwtools.py profile ROBOT [--budget B] SAMPLES...
                                                  (the M7 replay of the PROFILE=1 library: instructions per
                                                   tick and phase, make firmware-profile)
    python firmware/fwtools.py icount ROBOT REPLAY_EXE SAMPLES... (the host replay under callgrind)

Nothing here is imported by the library's harness; tests/test_firmware.py
imports it by path. What bench shares with it (the samples file, callgrind,
the targets) is in the package feasctrl_tools; the names are re-exported here.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import statistics
import struct
import subprocess
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
if __name__ == "__main__":   # run as a script (make firmware): the tree's packages first
    sys.path.insert(0, str(ROOT))

from feasctrl_tools import callgrind  # noqa: E402
from feasctrl_tools.samples import MAGIC, MAGIC_V1, ReplayConfig, read_samples, write_samples  # noqa: E402,F401
# The cross builds (firmware/targets.mk, which make includes): build directory suffix -> QEMU
# board, core, scalar, compiler flags.
from feasctrl_tools.targets import TARGETS  # noqa: E402

FIRMWARE = ROOT / "firmware"

# What CI must install for the firmware tests (Debian 12 package names).
APT_PACKAGES = ("gcc-arm-none-eabi", "libnewlib-arm-none-eabi", "qemu-system-arm", "valgrind")
TOOLS = {"arm-none-eabi-gcc": "gcc-arm-none-eabi", "arm-none-eabi-size": "binutils-arm-none-eabi",
         "qemu-system-arm": "qemu-system-arm", "valgrind": "valgrind"}


def build_opt(robot: str) -> str:
    """The optimisation flag build/<robot>/ was built with (its .config, the Makefile's BUILD_CONFIG)."""
    cfg = ROOT / "build" / robot / ".config"
    m = re.search(r"\bOPT=(\S+)", cfg.read_text()) if cfg.exists() else None
    return m.group(1) if m else "unknown"


def missing_tools() -> list[str]:
    """Tools the firmware tests need that are not on PATH, with the Debian package of each."""
    out = [f"{t} (apt-get install {pkg})" for t, pkg in TOOLS.items() if shutil.which(t) is None]
    if shutil.which("arm-none-eabi-gcc"):
        for tgt in TARGETS.values():   # each target's multilib (the hard-float ones a partial install lacks)
            r = subprocess.run(["arm-none-eabi-gcc", *tgt["flags"].split(), "-print-file-name=libm.a"],
                               capture_output=True, text=True)
            if r.returncode != 0 or not Path(r.stdout.strip()).is_file():
                out.append(f"newlib's libm for arm-none-eabi, {tgt['cpu']} (apt-get install libnewlib-arm-none-eabi)")
                break
    return out


# ---- samples -------------------------------------------------------------------

def replay_controller(cfg: ReplayConfig, lib, budget: int | None = None):
    """A fresh CController as feasctrl_init is given it for a replay of cfg (alpha0: the nominal alpha;
    budget: feasctrl_config_t.reset_budget, None: the spec's, as feasctrl_default_config gives it)."""
    from sim_harness.library import CController

    return CController(lib, enable_reset=cfg.enable_reset, omega_star=cfg.omega_star,
                       u_max=None if cfg.u_max is None else np.array(cfg.u_max), reset_budget=budget)


@dataclass
class Run:
    """A replay's per-tick results (arrays in tick order)."""

    u: np.ndarray
    status: np.ndarray
    width: np.ndarray
    reset: np.ndarray
    guard: np.ndarray
    stack: np.ndarray | None = None
    counts: np.ndarray | None = None
    iters: np.ndarray | None = None  # per tick: OSQP iterations, LP pivots, refinement steps
    sqp: np.ndarray | None = None    # per tick: info.sqp_status, info.sqp_iter
    alphas: dict = field(default_factory=dict)  # tick -> alpha after that tick's reset
    header: dict = field(default_factory=dict)
    prof: np.ndarray | None = None   # per tick: timer counts of feasctrl_step's 6 phases (a PROFILE=1 library)


def record(robot: str, hybrid: bool = False, budget: int | None = None):
    """A host closed-loop run with the C controller: (Trace, Setup, ReplayConfig).

    Plain: enable_reset = 0 and the robot's omega* and torque bounds. Hybrid: enable_reset = 1
    and the scenario's torque bounds (scenario.toml's controller.u_max), under
    which the guard fires mid-step and alpha is reset. budget: the anytime reset's
    feasctrl_config_t.reset_budget (None: the spec's); the samples file does not carry it, so
    a replay must be given the same value (replay's BUDGET argument, ``budget=`` below)."""
    from sim_harness.closed_loop import run_step
    from sim_harness.experiments import setup

    s = setup(robot)
    if hybrid:
        if s.scenario.u_max is None:
            raise SystemExit(f"{robot}: scenario.toml has no controller.u_max for the hybrid run")
        cfg = ReplayConfig(enable_reset=1, u_max=tuple(float(v) for v in s.scenario.u_max))
    else:
        cfg = ReplayConfig(enable_reset=0)
    return run_step(replay_controller(cfg, s.lib, budget), s.robot, s.scenario, s.x0), s, cfg


def replay_cffi(lib, t: np.ndarray, x: np.ndarray, cfg: ReplayConfig = ReplayConfig(),
                budget: int | None = None) -> Run:
    """Replay (t, x) in order through one fresh context of the host library (cffi)."""
    ctrl = replay_controller(cfg, lib, budget)
    us, st, w, rs, gd, sq, al = [], [], [], [], [], [], {}
    for k, (tk, xk) in enumerate(zip(t, x)):
        u, info = ctrl.step(float(tk), xk)
        us.append(u)
        st.append(info.status)
        w.append(info.width)
        rs.append(info.reset)
        gd.append(info.guard)
        sq.append((info.sqp_status, info.sqp_iter))
        if info.reset:
            al[k] = ctrl.alpha
    return Run(u=np.array(us), status=np.array(st), width=np.array(w), reset=np.array(rs), guard=np.array(gd),
               sqp=np.array(sq).reshape(-1, 2), alphas=al)


# ---- the replay program's output ------------------------------------------------

def _hex_real(h: str) -> float:
    if len(h) == 16:
        return struct.unpack(">d", bytes.fromhex(h))[0]
    if len(h) == 8:
        return float(struct.unpack(">f", bytes.fromhex(h))[0])
    raise ValueError(f"bad real {h!r}")


def _kv(line: str) -> dict:
    out = {}
    for tok in line.split()[1:]:
        k, _, v = tok.partition("=")
        out[k] = int(v) if re.fullmatch(r"-?\d+", v) else v
    return out


def parse_replay(path: Path) -> Run:
    lines = Path(path).read_text().splitlines()
    if not lines or not lines[0].startswith("feasctrl-replay "):
        raise ValueError(f"{path}: no replay header (output: {lines[:3]})")
    header = _kv(lines[0])
    nu, na = header["nu"], header["nalpha"]
    calib, config, done, rows, alphas, prof = {}, {}, None, [], {}, {}
    for line in lines[1:]:
        if line.startswith("calib "):
            calib = _kv(line)
        elif line.startswith("config "):
            config = _kv(line)
            config["omega_star"] = (None if config["omega_star"] == "default" else _hex_real(config["omega_star"]))
            config["u_max"] = (None if config["u_max"] == "default"
                               else tuple(_hex_real(v) for v in config["u_max"].split(",")))
        elif line.startswith("tick "):
            p = line.split()
            if len(p) != 13 + nu:
                raise ValueError(f"{path}: bad tick line {line!r}")
            rows.append((int(p[2]), _hex_real(p[3]), [_hex_real(v) for v in p[4:4 + nu]], int(p[4 + nu]),
                         int(p[5 + nu]), [int(v) for v in p[6 + nu:9 + nu]], [int(v) for v in p[9 + nu:13 + nu]]))
        elif line.startswith("alpha "):
            p = line.split()
            if len(p) != 2 + na:
                raise ValueError(f"{path}: bad alpha line {line[:80]!r}")
            alphas[int(p[1])] = np.array([_hex_real(v) for v in p[2:]])
        elif line.startswith("prof "):
            p = line.split()
            prof[int(p[1])] = [int(v) for v in p[2:]]
        elif line.startswith("done "):
            done = _kv(line)
    if done is None or done["ticks"] != len(rows) or len(rows) != header["n"]:
        raise ValueError(f"{path}: incomplete replay ({len(rows)} of {header.get('n')} ticks, done={done})")
    header.update(calib=calib, config=config, done=done)
    ex = np.array([r[6] for r in rows], dtype=int).reshape(-1, 4)
    if sorted(alphas) != [k for k in range(len(rows)) if ex[k, 0]]:
        raise ValueError(f"{path}: alpha lines {sorted(alphas)} are not the reset ticks")
    if prof and sorted(prof) != list(range(len(rows))):
        raise ValueError(f"{path}: prof lines for {len(prof)} of {len(rows)} ticks")
    return Run(u=np.array([r[2] for r in rows]), status=np.array([r[0] for r in rows]),
               width=np.array([r[1] for r in rows]), reset=ex[:, 0], guard=ex[:, 1],
               stack=np.array([r[3] for r in rows]), counts=np.array([r[4] for r in rows]),
               iters=np.array([r[5] for r in rows]).reshape(-1, 3), sqp=ex[:, 2:4], alphas=alphas, header=header,
               prof=np.array([prof[k] for k in range(len(rows))]) if prof else None)


def run_qemu(elf: Path, machine: str, samples: Path, workdir: Path, timeout: float = 120.0,
             budget: int | None = None) -> Run:
    """Run the replay ELF on a QEMU MPS2 board; -icount shift=0 makes SysTick count instructions.
    budget: the replay's BUDGET argument (reset_budget; None: the spec's)."""
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(samples, workdir / "samples.bin")
    out = workdir / "replay.txt"
    if out.exists():
        out.unlink()
    cmd = ["qemu-system-arm", "-M", machine, "-nodefaults", "-display", "none", "-net", "none", "-icount", "shift=0",
           "-semihosting-config", "enable=on,target=native,arg=replay,arg=samples.bin,arg=replay.txt"
           + ("" if budget is None else f",arg={int(budget)}"),
           "-kernel", str(Path(elf).resolve())]
    r = subprocess.run(cmd, cwd=workdir, capture_output=True, text=True, timeout=timeout)
    if r.returncode != 0 or not out.is_file():
        raise RuntimeError(f"{' '.join(cmd)}: exit {r.returncode}\nstdout: {r.stdout[-2000:]}\nstderr: {r.stderr[-2000:]}")
    return parse_replay(out)


def run_host(exe: Path, samples: Path, workdir: Path, budget: int | None = None) -> Run:
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    out = workdir / "replay.txt"
    r = subprocess.run([str(exe), str(samples), str(out), *([] if budget is None else [str(int(budget))])],
                       capture_output=True, text=True, timeout=120)
    if r.returncode != 0:
        raise RuntimeError(f"{exe}: exit {r.returncode}\n{r.stdout}\n{r.stderr}")
    return parse_replay(out)


def insn_per_tick(run: Run) -> np.ndarray | None:
    """QEMU guest instructions per tick from the SysTick counts and the run's calibration (None without)."""
    cal = run.header.get("calib", {})
    if not cal.get("counts"):
        return None
    return run.counts * (cal["insn"] / cal["counts"])


# ---- comparisons --------------------------------------------------------------

def compare(run: Run, ref: Run, u_max: np.ndarray) -> dict:
    """How far a replay is from the reference replay, per the figures the report gives."""
    du = np.abs(run.u - ref.u) / u_max
    fin = np.isfinite(ref.width) & np.isfinite(run.width)
    dw = np.abs(run.width - ref.width)[fin]
    common = sorted(set(run.alphas) & set(ref.alphas))
    dalpha = [float(np.max(np.abs(run.alphas[k] - ref.alphas[k]) / np.maximum(1.0, np.abs(ref.alphas[k]))))
              for k in common]
    return dict(
        ticks=int(len(ref.u)),
        max_du_rel=float(du.max()),            # max over ticks and joints of |u - u_ref| / u_max
        median_du_rel=float(np.median(du.max(axis=1))),
        worst_du_tick=int(np.argmax(du.max(axis=1))),
        max_dwidth=float(dw.max()) if dw.size else 0.0,
        max_dwidth_rel=float((dw / np.maximum(1.0, np.abs(ref.width[fin]))).max()) if dw.size else 0.0,
        status_agree=int(np.sum(run.status == ref.status)),
        status_differ_ticks=[int(k) for k in np.flatnonzero(run.status != ref.status)[:20]],
        statuses={str(k): int(v) for k, v in zip(*np.unique(run.status, return_counts=True))},
        width_finite_agree=bool(np.all(np.isfinite(run.width) == np.isfinite(ref.width))),
        guard_ticks=[int(k) for k in np.flatnonzero(run.guard)],
        ref_guard_ticks=[int(k) for k in np.flatnonzero(ref.guard)],
        reset_ticks=[int(k) for k in np.flatnonzero(run.reset)],
        ref_reset_ticks=[int(k) for k in np.flatnonzero(ref.reset)],
        max_dalpha_rel=max(dalpha) if dalpha else None,  # at the ticks both reset, relative to max(1, |alpha|)
    )


# ---- footprint -------------------------------------------------------------------

def section_sizes(obj: Path, size_tool: str) -> dict:
    """.text/.rodata/.data/.bss of an object or library, by section name prefix (size -A)."""
    out = subprocess.run([size_tool, "-A", str(obj)], capture_output=True, text=True, check=True).stdout
    sizes = dict(text=0, rodata=0, data=0, bss=0)
    for line in out.splitlines():
        p = line.split()
        if len(p) < 2 or not p[0].startswith(".") or not p[1].isdigit():
            continue
        name, n = p[0], int(p[1])
        for key in ("text", "rodata", "data", "bss"):
            if name == "." + key or name.startswith("." + key + "."):
                sizes[key] += n
        if name.startswith(".data.rel.ro"):   # read-only after relocation: count it with rodata
            sizes["data"] -= n
            sizes["rodata"] += n
    return sizes


def sizeof_ctx(include: Path, cc: str, flags: list[str]) -> int:
    """sizeof(feasctrl_t) for a target without running it: the size nm reports of an array that large."""
    nm = cc[: -len("gcc")] + "nm" if cc.endswith("gcc") else "nm"
    with tempfile.TemporaryDirectory() as d:
        c, o = Path(d) / "s.c", Path(d) / "s.o"
        c.write_text('#include "feasctrl.h"\nchar feasctrl_fw_sizeof_ctx[sizeof(feasctrl_t)];\n')
        subprocess.run([cc, *flags, "-std=c99", "-fno-common", f"-I{include}", "-c", str(c), "-o", str(o)], check=True)
        out = subprocess.run([nm, "-S", str(o)], capture_output=True, text=True, check=True).stdout
    return int(next(l.split()[1] for l in out.splitlines() if l.endswith(" feasctrl_fw_sizeof_ctx")), 16)


# ---- worst-case stack from -fstack-usage / -fcallgraph-info=su ------------------

_NODE = re.compile(r'node:\s*\{\s*title:\s*"([^"]+)"\s*label:\s*"([^"]*)"')
_EDGE = re.compile(r'edge:\s*\{\s*sourcename:\s*"([^"]+)"\s*targetname:\s*"([^"]+)"')


def stack_graph(objdir: Path) -> tuple[dict, dict, dict]:
    """Nodes (title -> (bytes, qualifier, label)) and edges (title -> set of titles) of all .ci files."""
    nodes, edges, files = {}, {}, {}
    for ci in sorted(Path(objdir).glob("*.ci")):
        text = ci.read_text()
        for m in _NODE.finditer(text):
            title, label = m.group(1), m.group(2)
            su = re.search(r"\\n(\d+) bytes \(([^)]*)\)", label)
            if su:
                nodes[title] = (int(su.group(1)), su.group(2), label)
            else:
                nodes.setdefault(title, (None, "external", label))
            files.setdefault(title, ci.name)
        for m in _EDGE.finditer(text):
            edges.setdefault(m.group(1), set()).add(m.group(2))
    return nodes, edges, files


# Relocations that take an address (rather than branch to it or describe unwinding).
_ADDRESS_RELOCS = ("R_ARM_ABS32", "R_ARM_THM_MOVW_ABS_NC", "R_ARM_THM_MOVT_ABS", "R_ARM_MOVW_ABS_NC",
                   "R_ARM_MOVT_ABS", "R_ARM_REL32")


def address_taken(objdir: Path, readelf: str = "arm-none-eabi-readelf") -> set[str]:
    """Functions whose address the library takes (any relocation but a call's): the targets of its
    indirect calls (OSQP's linear-system interface), with -ffunction-sections' .text.NAME mapped to NAME."""
    out = set()
    for o in sorted(Path(objdir).glob("*.o")):
        if o.name == "feasctrl_all.o":
            continue
        rel = subprocess.run([readelf, "-rW", str(o)], capture_output=True, text=True, check=True).stdout
        section = ""
        for line in rel.splitlines():
            m = re.match(r"Relocation section '\.rela?(\S+)'", line)
            if m:
                section = m.group(1)
                continue
            p = line.split()
            # a function's own section refers to itself for its jump tables: not an address taken
            if len(p) >= 5 and p[2] in _ADDRESS_RELOCS and p[4] != section:
                out.add(p[4][len(".text."):] if p[4].startswith(".text.") else p[4])
    return out


# ---- stack of the C library's functions, from the linked program's code ---------

_FUNC = re.compile(r"^([0-9a-f]+) <([^>]+)>:$")
_INSN = re.compile(r"^\s+[0-9a-f]+:\s+(\S+)\s*(.*)$")


def _reglist(text: str) -> tuple[int, int]:
    """(core registers, bytes of FP registers) in an ARM register list."""
    m = re.search(r"\{([^}]*)\}", text)
    core, fp = 0, 0
    for item in (m.group(1).split(",") if m else []):
        item = item.strip()
        a, _, b = item.partition("-")
        if a[:1] in "ds" and a[1:].isdigit():
            n = int(b[1:]) - int(a[1:]) + 1 if b else 1
            fp += n * (8 if a[0] == "d" else 4)
        elif a:
            core += (int(b[1:]) - int(a[1:]) + 1) if b else 1
    return core, fp


def elf_frames(elf: Path, objdump: str = "arm-none-eabi-objdump") -> dict:
    """Per function of a linked ARM program: (frame bytes, callees, flags), by reading its code.

    Conservative: every stack allocation anywhere in the function counts
    (push/stmdb/vpush, sub sp, pre-indexed stores to sp); bl and tail branches
    to another function's start are calls; blx/bx to a register (other than lr)
    and any other write of sp are flagged."""
    text = subprocess.run([objdump, "-d", "--no-show-raw-insn", str(elf)], capture_output=True, text=True,
                          check=True).stdout
    funcs, cur, start = {}, None, {}
    for line in text.splitlines():
        m = _FUNC.match(line)
        if m:
            cur = m.group(2)
            funcs[cur] = [0, set(), set()]
            start[int(m.group(1), 16)] = cur
            continue
        m = _INSN.match(line)
        if not m or cur is None:
            continue
        op, args = m.group(1), m.group(2).split("@")[0].strip()
        f = funcs[cur]
        if op in ("push", "push.w") or (op.startswith("stmdb") and args.startswith("sp!")):
            core, fp = _reglist(args)
            f[0] += 4 * core + fp
        elif op in ("vpush", "vpush.64", "vpush.32") or (op.startswith("vstmdb") and args.startswith("sp!")):
            f[0] += _reglist(args)[1]
        elif op in ("sub", "sub.w", "subw", "subs") and re.match(r"sp, (sp, )?#\d+$", args):
            f[0] += int(args.split("#")[1])
        elif op.startswith("str") and re.search(r"\[sp, #-(\d+)\]!", args):
            f[0] += int(re.search(r"\[sp, #-(\d+)\]!", args).group(1))
        elif re.match(r"sp, ", args) and op not in ("cmp", "str", "strd", "ldr", "ldrd", "add", "add.w", "addw",
                                                      "ldmia.w", "ldmia", "pop", "pop.w"):
            f[2].add(f"writes sp: {op} {args}")
        if op in ("bl", "b", "b.w", "b.n") or (op.startswith("b") and len(op) in (3, 5) and op[1:3] in (
                "eq", "ne", "cs", "cc", "mi", "pl", "vs", "vc", "hi", "ls", "ge", "lt", "gt", "le")):
            t = re.search(r"<([^>+]+)>", args)
            if t and t.group(1) != cur and "+" not in args.split("<")[1]:
                f[1].add(t.group(1))
        elif op in ("blx", "bx") and args != "lr":
            f[2].add(f"indirect: {op} {args}")
    out = {k: (v[0], v[1], v[2]) for k, v in funcs.items()}
    # aliases (__aeabi_dadd is __adddf3): every function symbol at a known start
    nm = objdump[: -len("objdump")] + "nm" if objdump.endswith("objdump") else "nm"
    for line in subprocess.run([nm, str(elf)], capture_output=True, text=True, check=True).stdout.splitlines():
        p = line.split()
        if len(p) == 3 and p[1] in "tTwW":
            name = start.get(int(p[0], 16) & ~1)
            if name is not None and p[2] not in out:
                out[p[2]] = out[name]
    return out


def elf_worst(frames: dict, root: str, _memo=None, _stack=()) -> tuple[int, list[str], set[str]]:
    memo = {} if _memo is None else _memo
    if root in _stack:
        return 0, [root], {"recursion through " + root}
    if root in memo:
        return memo[root]
    if root not in frames:
        return 0, [root], {f"{root}: not in the program"}
    size, callees, flags = frames[root]
    best, path, problems = 0, [], set(flags)
    for c in sorted(callees):
        s, p, pr = elf_worst(frames, c, memo, (*_stack, root))
        problems |= pr
        if s > best:
            best, path = s, p
    memo[root] = (size + best, [root, *path], problems)
    return memo[root]


def worst_stack(objdir: Path, root: str = "feasctrl_step", elf: Path | None = None) -> dict:
    """The deepest call path from root, summing the frames gcc reported (-fstack-usage,
    -fcallgraph-info=su) along it.

    Indirect calls go to any function whose address the library takes.
    Callees outside the library (the C library's sin, memcpy, ...) are sized
    from the linked program's code when elf is given (elf_frames), else
    counted as 0 and listed. A dynamic frame or recursion makes the bound
    invalid, and is reported in problems.
    """
    nodes, edges, _ = stack_graph(objdir)
    by_name = {}
    for title, (size, _, _) in nodes.items():
        if size is not None:
            by_name.setdefault(title.split(":")[-1], []).append(title)

    def resolve(t):
        if t in nodes and nodes[t][0] is not None:
            return t
        cands = by_name.get(t.split(":")[-1], [])
        return cands[0] if len(cands) == 1 else t

    start = resolve(root)
    if start not in nodes or nodes[start][0] is None:
        raise ValueError(f"no stack usage for {root} in {objdir}: build with -fstack-usage -fcallgraph-info=su")
    targets = sorted(resolve(f) for f in address_taken(objdir) if resolve(f) in nodes and nodes[resolve(f)][0] is not None)
    frames = elf_frames(elf) if elf is not None and Path(elf).is_file() else None
    memo, problems, external = {}, set(), {}

    def walk(t, stack):
        if t in stack:
            problems.add("recursion: " + " -> ".join([*stack[stack.index(t):], t]))
            return 0, [t]
        if t in memo:
            return memo[t]
        if t == "__indirect_call":
            best, path = 0, [t]
            for f in targets:
                s, p = walk(f, stack + [t])
                if s > best:
                    best, path = s, ["(indirect)", *p]
            memo[t] = (best, path)
            return memo[t]
        size, qual, label = nodes.get(t, (None, "external", ""))
        if size is None:
            name = t.split(":")[-1]
            if frames is not None:
                s, p, pr = elf_worst(frames, name)
                problems.update(f"{name}: {x}" for x in pr)
                external[name] = s
                memo[t] = (s, [f"{x} [C library]" for x in p])
            else:
                external[name] = None
                memo[t] = (0, [name + " [C library, not counted]"])
            return memo[t]
        if qual != "static":
            problems.add(f"{t}: {qual} frame")
        best, path = 0, []
        for callee in sorted(edges.get(t, ())):
            s, p = walk(resolve(callee), stack + [t])
            if s > best:
                best, path = s, p
        memo[t] = (size + best, [t, *path])
        return memo[t]

    total, path = walk(start, [])
    return dict(bytes=total, path=[p.split(":")[-1] for p in path], indirect_call_targets=[t.split(":")[-1] for t in targets],
                external_callees=external, externals_counted=frames is not None, problems=sorted(problems))


# ---- make firmware: the report --------------------------------------------------

SCENARIOS = ("plain", "hybrid")


def measured_figures(run: Run) -> dict:
    """What one QEMU replay measured: stack, statuses, instructions per tick (all and at the resets)."""
    cal = run.header["calib"]
    out = dict(ticks=int(len(run.u)), config=run.header.get("config", {}),
               stack_high_water_feasctrl_step=int(run.stack.max()),
               stack_high_water_tick=int(np.argmax(run.stack)),
               stack_region=int(cal["stack_region"]), sizeof_feasctrl_t=int(run.header["sizeof_ctx"]),
               statuses={str(k): int(v) for k, v in zip(*np.unique(run.status, return_counts=True))},
               guard_ticks=[int(k) for k in np.flatnonzero(run.guard)],
               reset_ticks=[int(k) for k in np.flatnonzero(run.reset)])
    insn = insn_per_tick(run)
    if insn is not None:
        ipc = cal["insn"] / cal["counts"]
        worst = int(np.argmax(insn))
        out["qemu_icount"] = dict(
            instructions_per_timer_count=ipc,
            insn_per_tick_median=float(np.median(insn)), insn_per_tick_max=float(insn.max()), worst_tick=worst,
            worst_tick_status=int(run.status[worst]), worst_tick_qp_iter=int(run.iters[worst, 0]),
            insn_first_tick=float(insn[0]),
            insn_per_tick_median_after_first=float(np.median(insn[1:])) if len(insn) > 1 else None,
            insn_per_tick_max_after_first=float(insn[1:].max()) if len(insn) > 1 else None,
            insn_reset_ticks={str(k): float(insn[k]) for k in np.flatnonzero(run.reset)},
            ticks_osqp_ran=int(np.sum(run.iters[:, 0] > 0)),
            note="QEMU -icount shift=0: guest instructions executed, read through SysTick "
                 f"(resolution {ipc:.0f} instructions); not cycles")
    return out


def footprint(robot: str) -> dict:
    """Write build/<robot>-<target>/footprint.json for each target built, and return all figures."""
    report = {}
    host = ROOT / "build" / robot
    for name, tgt in TARGETS.items():
        b = ROOT / "build" / f"{robot}-{name}"
        lib = b / "lib" / "libfeasctrl.a"
        if not lib.is_file():
            raise SystemExit(f"{lib} missing: run `make firmware ROBOT={robot}`")
        fp = dict(robot=robot, target=name, cpu=tgt["cpu"], qemu_machine=tgt["machine"], real=tgt["real"],
                  cflags=(b / "cflags.txt").read_text().strip() if (b / "cflags.txt").is_file() else "",
                  library=section_sizes(lib, "arm-none-eabi-size"),
                  sizeof_feasctrl_t=sizeof_ctx(b / "include", "arm-none-eabi-gcc", tgt["flags"].split()),
                  static_stack_feasctrl_step_library_only=worst_stack(b / "obj"),
                  double_in_float_build=soft_double_report(b / "obj") if tgt["real"] == "float" else None)
        elf = b / "firmware" / "replay.elf"
        if elf.is_file():
            fp["static_stack_feasctrl_step"] = worst_stack(b / "obj", elf=elf)
            fp["replay_elf"] = section_sizes(elf, "arm-none-eabi-size")
        fp["measured"] = {}
        for scen in SCENARIOS:
            d = b / "firmware" / "qemu" / scen
            if (d / "replay.txt").is_file():
                m = measured_figures(parse_replay(d / "replay.txt"))
                m["samples"] = str((d / "samples.bin").relative_to(ROOT))
                if (d / "accuracy.json").is_file():
                    m["accuracy_vs_host_double"] = json.loads((d / "accuracy.json").read_text())
                fp["measured"][scen] = m
        (b / "footprint.json").write_text(json.dumps(fp, indent=2) + "\n")
        report[name] = fp
    hostinc = host / "include"
    if hostinc.is_dir():
        report["host"] = dict(sizeof_feasctrl_t=sizeof_ctx(hostinc, "cc", []),
                              library=section_sizes(host / "lib" / "libfeasctrl.a", "size"))
        if (host / "icount.json").is_file():
            report["host"]["icount"] = json.loads((host / "icount.json").read_text())
    return report


def print_footprint(report: dict) -> None:
    rows = [("", "M7 (double)", "M4F (float)")]
    m7, m4 = report["m7"], report["m4f"]

    def row(label, f):
        def g(x):
            try:
                return str(f(x))
            except (KeyError, TypeError):
                return "-"
        rows.append((label, *(g(x) for x in (m7, m4))))

    row("library .text", lambda r: r["library"]["text"])
    row("library .rodata", lambda r: r["library"]["rodata"])
    row("library .data", lambda r: r["library"]["data"])
    row("library .bss", lambda r: r["library"]["bss"])
    row("sizeof(feasctrl_t)", lambda r: r["sizeof_feasctrl_t"])
    row("feasctrl_step stack, static (library frames)", lambda r: r["static_stack_feasctrl_step_library_only"]["bytes"])
    row("feasctrl_step stack, static (+ C library)", lambda r: r["static_stack_feasctrl_step"]["bytes"])
    for scen in SCENARIOS:
        row(f"[{scen}] stack, measured", lambda r: r["measured"][scen]["stack_high_water_feasctrl_step"])
        row(f"[{scen}] insn/tick median (QEMU)",
            lambda r: f'{r["measured"][scen]["qemu_icount"]["insn_per_tick_median"]:.0f}')
        row(f"[{scen}] insn/tick max (QEMU)", lambda r: "%.0f (tick %d)" % (
            r["measured"][scen]["qemu_icount"]["insn_per_tick_max"], r["measured"][scen]["qemu_icount"]["worst_tick"]))
        row(f"[{scen}] insn/tick max after tick 0 (QEMU)",
            lambda r: f'{r["measured"][scen]["qemu_icount"]["insn_per_tick_max_after_first"]:.0f}')
        row(f"[{scen}] reset ticks: insn (QEMU)", lambda r: ", ".join(
            f"{k}: {v:.0f}" for k, v in r["measured"][scen]["qemu_icount"]["insn_reset_ticks"].items()) or "none")
    w = [max(len(r[i]) for r in rows) for i in range(3)]
    print(f"footprint of libfeasctrl for {m7['robot']} (bytes)")
    for r in rows:
        print(f"  {r[0]:<{w[0]}}  {r[1]:>{w[1]}}  {r[2]:>{w[2]}}")
    if "host" in report:
        print(f"  host x86-64: sizeof(feasctrl_t) = {report['host']['sizeof_feasctrl_t']}")
    for name in ("m7", "m4f"):
        s = report[name].get("static_stack_feasctrl_step", report[name]["static_stack_feasctrl_step_library_only"])
        print(f"  {name} static worst path ({s['bytes']} B): {' -> '.join(s['path'])}"
              + (f"; PROBLEMS: {s['problems']}" if s["problems"] else ""))
    d = report["m4f"].get("double_in_float_build")
    if d:
        print(f"  m4f: double-precision helper calls in the float library: {d['total_calls']} calls in "
              f"{len(d['functions'])} functions ({', '.join(sorted(d['objects']))})")


# ---- double arithmetic in a float build -----------------------------------------

_SOFT_DOUBLE = re.compile(r"__aeabi_(d[a-z0-9]+|[fil2u]+2d|f2d|d2f|ui2d|ul2d|l2d)\b")


def soft_double_report(objdir: Path, objdump: str = "arm-none-eabi-objdump") -> dict:
    """Where a single-precision build still computes in double: per function, the calls to the
    compiler's software double routines (__aeabi_dadd, __aeabi_f2d, ...) and any FPv5 double
    instruction (vadd.f64, ..., which an FPv4-SP core would fault on), by disassembling each object."""
    funcs, objects, total, f64 = {}, {}, 0, 0
    for o in sorted(Path(objdir).glob("*.o")):
        if o.name == "feasctrl_all.o":
            continue
        text = subprocess.run([objdump, "-dr", "--no-show-raw-insn", str(o)], capture_output=True, text=True,
                              check=True).stdout
        cur = None
        for line in text.splitlines():
            m = re.match(r"^[0-9a-f]+ <([^>]+)>:$", line)
            if m:
                cur = m.group(1)
                continue
            if cur is None:
                continue
            hit = _SOFT_DOUBLE.search(line) if ("R_ARM_THM_CALL" in line or "R_ARM_THM_JUMP24" in line) else None
            dbl = re.search(r"\tv\w+\.f64\b", line)
            if hit or dbl:
                key = f"{o.name}:{cur}"
                e = funcs.setdefault(key, dict(calls={}, f64_insns=0))
                if hit:
                    e["calls"][hit.group(0)] = e["calls"].get(hit.group(0), 0) + 1
                    total += 1
                else:
                    e["f64_insns"] += 1
                    f64 += 1
                objects[o.name] = objects.get(o.name, 0) + 1
    return dict(total_calls=total, total_f64_insns=f64, functions=funcs, objects=objects)


# ---- make icount: instructions per tick under callgrind ------------------------

def icount(robot: str, exe: Path, samples: Path, outdir: Path) -> dict:
    outdir = Path(outdir)
    dumps = outdir / f"callgrind-{read_samples(samples)[2].name}"
    shutil.rmtree(dumps, ignore_errors=True)
    dumps.mkdir(parents=True)
    cmd = [*callgrind.command(f"{dumps}/cg.out", "feasctrl_step"), str(exe), str(samples), str(dumps / "replay.txt")]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)}: exit {r.returncode}\n{r.stderr[-3000:]}")
    run = parse_replay(dumps / "replay.txt")
    per_tick = callgrind.per_tick(dumps)
    n = len(run.u)
    if sorted(per_tick) != list(range(n)):
        raise SystemExit(f"callgrind gave {len(per_tick)} per-tick dumps for {n} ticks")
    ir = [per_tick[k] for k in range(n)]
    worst = int(np.argmax(ir))
    resets = [int(k) for k in np.flatnonzero(run.reset)]
    res = dict(robot=robot, tool="valgrind --tool=callgrind --toggle-collect=feasctrl_step, one dump per tick",
               machine="x86-64 host, build/%s/lib/libfeasctrl.a (%s)" % (robot, build_opt(robot)), samples=str(samples),
               scenario=read_samples(samples)[2].name, config=run.header.get("config", {}),
               ticks=n, ir_median=float(statistics.median(ir)), ir_max=int(ir[worst]), ir_min=int(min(ir)),
               worst_tick=worst, worst_tick_status=int(run.status[worst]), worst_tick_reset=int(run.reset[worst]),
               ir_first_tick=int(ir[0]), ir_max_after_first=int(max(ir[1:])) if n > 1 else None,
               reset_ticks=resets, ir_reset_ticks={str(k): int(ir[k]) for k in resets}, ir_per_tick=ir)
    est = res["ir_max"] / 400e6 * 1e3
    res["estimate_m7_400MHz"] = (
        f"worst tick {res['ir_max']} x86 instructions ~ {est:.2f} ms, {est * 100:.0f}% of a 1 ms period at 400 MHz if "
        "the M7 retired one such instruction per cycle; instruction count is not cycle count (different ISA, FPU "
        "latencies, flash wait states, caches): an order of magnitude, not a budget")
    return res


def scenario_dir(cfg: ReplayConfig, budget: int | None = None) -> str:
    """The replay's directory under build/<robot>-<target>/firmware/qemu/: the scenario, -b<B> with a budget."""
    return cfg.name if budget is None else f"{cfg.name}-b{int(budget)}"


# The phases of feasctrl_step a PROFILE=1 library times (feasctrl.h, feasctrl_profile_read).
PROFILE_PHASES = ("model", "rows", "width", "reset", "qp", "rest")


def profile_report(run: Run, top: int = 12) -> dict:
    """Where a profiled replay's instructions go: per tick and phase (QEMU guest instructions, from the
    timer counts; the resolution is one count), the dearest ticks after tick 0 and each phase's worst."""
    cal = run.header["calib"]
    ipc = cal["insn"] / cal["counts"]
    ph = run.prof * ipc
    tot = insn_per_tick(run)
    order = [int(k) for k in 1 + np.argsort(-tot[1:], kind="stable")[:top]]

    def tick(k):
        return dict(tick=k, insn=float(tot[k]), phases={n: float(ph[k, i]) for i, n in enumerate(PROFILE_PHASES)},
                    status=int(run.status[k]), qp_iter=int(run.iters[k, 0]), lp_iter=int(run.iters[k, 1]),
                    refine_iter=int(run.iters[k, 2]), sqp_status=int(run.sqp[k, 0]), guard=int(run.guard[k]),
                    reset=int(run.reset[k]))
    return dict(instructions_per_count=ipc, ticks=int(len(tot)), config=run.header.get("config", {}),
                median={n: float(np.median(ph[1:, i])) for i, n in enumerate(PROFILE_PHASES)},
                worst_per_phase={n: dict(tick=int(1 + np.argmax(ph[1:, i])), insn=float(ph[1:, i].max()))
                                 for i, n in enumerate(PROFILE_PHASES)},
                dearest=[tick(k) for k in order],
                ticks_above_400k=int(np.sum(tot[1:] > 400e3)),
                ticks_above_400k_without_reset_work=int(np.sum((tot[1:] > 400e3) & (run.sqp[1:, 0] == -1))),
                per_tick=[[float(v) for v in row] for row in ph])


def print_profile(name: str, rep: dict) -> None:
    print(f"[{name}] M7 profile (QEMU instructions, k): median per phase "
          + ", ".join(f"{n} {v / 1e3:.1f}" for n, v in rep["median"].items()))
    print(f"  ticks after tick 0 above 400 k: {rep['ticks_above_400k']} "
          f"({rep['ticks_above_400k_without_reset_work']} with no reset work)")
    print("  worst per phase: " + ", ".join(f"{n} {v['insn'] / 1e3:.0f} (tick {v['tick']})"
                                            for n, v in rep["worst_per_phase"].items()))
    print("  tick    total | " + " ".join(f"{n:>6}" for n in PROFILE_PHASES) + " | lp ref sqp")
    for t in rep["dearest"]:
        print(f"  {t['tick']:4d} {t['insn'] / 1e3:8.0f} | " + " ".join(f"{v / 1e3:6.0f}" for v in t["phases"].values())
              + f" | {t['lp_iter']:2d} {t['refine_iter']:3d} {t['sqp_status']:3d}")


def qemu_profile(robot: str, samples: list[Path], budget: int | None = None) -> dict:
    """Replay each samples file under QEMU on the M7 with the PROFILE=1 library
    (build/<robot>-m7-prof, make firmware-profile): instructions per tick and phase, written to
    build/<robot>-m7-prof/firmware/qemu/<scenario>[-b<B>]/profile.json."""
    b = ROOT / "build" / f"{robot}-m7-prof" / "firmware"
    out = {}
    for path in samples:
        cfg = read_samples(path)[2]
        d = b / "qemu" / scenario_dir(cfg, budget)
        run = run_qemu(b / "replay.elf", TARGETS["m7"]["machine"], path, d, budget=budget)
        if run.prof is None:
            raise SystemExit(f"{b / 'replay.elf'}: no prof lines (not a PROFILE=1 library?)")
        rep = profile_report(run)
        (d / "profile.json").write_text(json.dumps(rep, indent=1) + "\n")
        out[scenario_dir(cfg, budget)] = rep
    return out


def qemu_replays(robot: str, samples: list[Path], budget: int | None = None) -> dict:
    """Replay each samples file on the host library (cffi, fresh context) and under QEMU on both boards;
    write build/<robot>-<target>/firmware/qemu/<scenario>[-b<B>]/accuracy.json (budget: the reset_budget
    the samples were recorded with, given to both replays; None: the spec's)."""
    from sim_harness.library import load_library

    lib = load_library(robot)
    out = {}
    for path in samples:
        t, x, cfg = read_samples(path)
        ref = replay_cffi(lib, t, x, cfg, budget)
        for name, tgt in TARGETS.items():
            b = ROOT / "build" / f"{robot}-{name}" / "firmware"
            run = run_qemu(b / "replay.elf", tgt["machine"], path, b / "qemu" / scenario_dir(cfg, budget),
                           budget=budget)
            c = compare(run, ref, cfg.bounds(lib))
            insn = insn_per_tick(run)
            c["insn_reset_ticks"] = {str(k): float(insn[k]) for k in np.flatnonzero(run.reset)} if insn is not None else {}
            if insn is not None:
                c["insn_median"] = float(np.median(insn))
                c["insn_max_after_first"] = float(insn[1:].max()) if len(insn) > 1 else None
                c["insn_worst_tick_after_first"] = int(1 + np.argmax(insn[1:])) if len(insn) > 1 else None
            out[(scenario_dir(cfg, budget), name)] = c
            (b / "qemu" / scenario_dir(cfg, budget) / "accuracy.json").write_text(json.dumps(c, indent=2) + "\n")
    return out


def main(argv: list[str]) -> int:
    if argv == ["check-tools"]:
        miss = missing_tools()
        if miss:
            print("firmware: missing " + "; ".join(miss), file=sys.stderr)
            return 1
        return 0
    budget = None
    if "--budget" in argv:
        i = argv.index("--budget")
        if i + 1 >= len(argv) or not argv[i + 1].isdigit():
            print("--budget needs a decimal integer >= 0", file=sys.stderr)
            return 2
        budget = int(argv[i + 1])
        argv = argv[:i] + argv[i + 2:]
    if len(argv) >= 3 and argv[0] == "qemu":
        for (scen, name), c in qemu_replays(argv[1], [Path(p) for p in argv[2:]], budget).items():
            print(f"[{scen}] {name} under QEMU {TARGETS[name]['machine']} vs host double, {c['ticks']} ticks: "
                  f"max |du|/u_max {c['max_du_rel']:.3g}, max |dwidth| {c['max_dwidth']:.3g} "
                  f"(relative {c['max_dwidth_rel']:.3g}), status agrees on {c['status_agree']}/{c['ticks']}"
                  + (f" (differs at {c['status_differ_ticks'][:5]}...)" if c["status_agree"] < c["ticks"] else ""))
            if c["ref_guard_ticks"] or c["guard_ticks"]:
                print(f"      guard ticks {c['guard_ticks']} (host {c['ref_guard_ticks']}), resets at "
                      f"{c['reset_ticks']} (host {c['ref_reset_ticks']}), max |dalpha| rel {c['max_dalpha_rel']}, "
                      f"reset-tick instructions {c['insn_reset_ticks']}")
            if c.get("insn_median") is not None:
                print(f"      instructions per tick: median {c['insn_median'] / 1e3:.1f} k, worst after tick 0 "
                      f"{c['insn_max_after_first'] / 1e3:.0f} k (tick {c['insn_worst_tick_after_first']})")
        return 0
    if len(argv) >= 3 and argv[0] == "profile":
        for name, rep in qemu_profile(argv[1], [Path(p) for p in argv[2:]], budget).items():
            print_profile(name, rep)
        return 0
    if len(argv) in (3, 4) and argv[0] == "record" and (len(argv) == 3 or argv[3] == "--hybrid"):
        trace, s, cfg = record(argv[1], hybrid=len(argv) == 4, budget=budget)
        write_samples(Path(argv[2]), trace.t, trace.x, s.lib.nu, cfg)
        print(f"recorded {len(trace.t)} ticks of {argv[1]} ({cfg.name}: enable_reset={cfg.enable_reset}, "
              f"u_max={'robot' if cfg.u_max is None else cfg.u_max[0]}"
              f"{'' if budget is None else f', reset_budget={budget}'}; {trace.end_reason}, resets at t = "
              f"{[round(float(v), 4) for v in trace.t[trace.reset == 1]]}) to {argv[2]}")
        return 0
    if len(argv) == 2 and argv[0] == "footprint":
        rep = footprint(argv[1])
        print_footprint(rep)
        return 0
    if len(argv) >= 4 and argv[0] == "icount":
        all_res = {}
        for p in argv[3:]:
            res = icount(argv[1], Path(argv[2]), Path(p), Path(ROOT / "build" / argv[1]))
            all_res[res["scenario"]] = res
            print(f"{argv[1]} [{res['scenario']}]: {res['ticks']} ticks, instructions per feasctrl_step (x86-64, "
                  f"callgrind): median {res['ir_median']:.0f}, worst {res['ir_max']} (tick {res['worst_tick']}), "
                  f"worst after tick 0 {res['ir_max_after_first']}, min {res['ir_min']}; reset ticks "
                  f"{res['ir_reset_ticks'] or 'none'}")
            print("  " + res["estimate_m7_400MHz"])
        out = ROOT / "build" / argv[1] / "icount.json"
        out.write_text(json.dumps(all_res, indent=2) + "\n")
        print(f"  written to {out.relative_to(ROOT)}")
        return 0
    print(__doc__, file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
