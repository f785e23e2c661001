"""The C side of the benchmark: bench/bench.c's input and output files, its runs, and callgrind.

Nothing here times anything in Python: every C figure is measured inside C
(clock_gettime(CLOCK_MONOTONIC) around each call) and read back from the
driver's output file.
"""

from __future__ import annotations

import re
import shutil
import signal
import statistics
import struct
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from feasctrl_tools import callgrind, samples

ROOT = Path(__file__).resolve().parent.parent
PHASES = ("model", "law+rows", "width LP", "reset SQP", "QP", "rest")


def driver(robot: str, profile: bool) -> Path:
    """The driver built by make bench-prep against build/<robot>/ or build/<robot>-prof/."""
    exe = ROOT / "build" / (f"{robot}-prof" if profile else robot) / "bench" / "bench"
    if not exe.is_file():
        raise FileNotFoundError(f"{exe} is missing: run `make bench-prep ROBOT={robot}`")
    return exe


def write_samples(path: Path, t, x) -> None:
    """The replay's input: the samples file (feasctrl_tools.samples, FCSAMP01: the one make icount replays)."""
    samples.write_samples(Path(path), np.asarray(t, float), np.asarray(x, float))


def write_instances(path: Path, u_max, items) -> None:
    """Reset instances: (t, omega_star, x) each, and the torque bounds they share."""
    u_max = np.asarray(u_max, float)
    nx = len(items[0][2]) if items else 0
    with open(path, "wb") as f:
        f.write(b"FCRESET1" + struct.pack("<III", nx, len(u_max), len(items)))
        f.write(u_max.astype("<f8").tobytes())
        for t, omega, x in items:
            f.write(np.r_[t, omega, np.asarray(x, float)].astype("<f8").tobytes())


@dataclass
class DriverOut:
    mode: str
    n: int
    reps: int
    clock_overhead_ns: int
    ns: np.ndarray                      # (reps, n)
    phases: np.ndarray | None           # (reps, n, 6) in a profiling build
    items: dict = field(default_factory=dict)


def write_lps(path: Path, lps) -> None:
    """Width LPs: (A, b, scales) each, A row-major nrows x ny."""
    nrows, ny = lps[0][0].shape
    with open(path, "wb") as f:
        f.write(b"FCWIDTH1" + struct.pack("<III", nrows, ny, len(lps)))
        for A, b, sc in lps:
            f.write(np.r_[np.asarray(A, float).ravel(), b, sc].astype("<f8").tobytes())


def read_out(path: Path) -> DriverOut:
    data = Path(path).read_bytes()
    if data[:8] != b"FCBENCH1":
        raise ValueError(f"{path}: not a bench output")
    mode, n, reps, nphase, nu, nalpha = struct.unpack("<6i", data[8:32])
    (overhead,) = struct.unpack("<Q", data[32:40])
    off = 40
    ns = np.frombuffer(data, "<u8", reps * n, off).reshape(reps, n).astype(np.int64)
    off += 8 * reps * n
    ph = None
    if nphase:
        ph = np.frombuffer(data, "<u8", reps * n * nphase, off).reshape(reps, n, nphase).astype(np.int64)
        off += 8 * reps * n * nphase
    items: dict = {}
    if mode == 0:
        rec = np.dtype([("i", "<i4", 6), ("d", "<f8", 1 + nu)])
        a = np.frombuffer(data, rec, n, off)
        off += rec.itemsize * n
        items = dict(status=a["i"][:, 0].copy(), reset=a["i"][:, 1].copy(), qp_relaxed=a["i"][:, 2].copy(),
                     qp_iter=a["i"][:, 3].copy(), lp_iter=a["i"][:, 4].copy(), sqp_iter=a["i"][:, 5].copy(),
                     width=a["d"][:, 0].copy(), u=a["d"][:, 1:].copy())
    elif mode == 1:
        (items["checksum"],) = struct.unpack("<d", data[off:off + 8])
        off += 8
    elif mode == 3:
        rec = np.dtype([("i", "<i4", 2), ("d", "<f8")])
        a = np.frombuffer(data, rec, n, off)
        off += rec.itemsize * n
        items = dict(ret=a["i"][:, 0].copy(), iterations=a["i"][:, 1].copy(), width=a["d"].copy())
    else:
        rec = np.dtype([("i", "<i4", 3), ("d", "<f8", 3 + nalpha)])
        a = np.frombuffer(data, rec, n, off)
        off += rec.itemsize * n
        items = dict(ret=a["i"][:, 0].copy(), status=a["i"][:, 1].copy(), iterations=a["i"][:, 2].copy(),
                     objective=a["d"][:, 0].copy(), w=a["d"][:, 1].copy(), violation=a["d"][:, 2].copy(),
                     alpha=a["d"][:, 3:].copy())
    if off != len(data):
        raise ValueError(f"{path}: {len(data) - off} trailing bytes")
    return DriverOut(mode=("tick", "model", "reset", "width")[mode], n=n, reps=reps, clock_overhead_ns=int(overhead), ns=ns,
                     phases=ph, items=items)


def merge(outs: list[DriverOut]) -> DriverOut:
    """Chunks of repetitions of the same replay as one: timings stacked, items from the last."""
    ph = [o.phases for o in outs]
    return DriverOut(mode=outs[0].mode, n=outs[0].n, reps=sum(o.reps for o in outs),
                     clock_overhead_ns=int(np.median([o.clock_overhead_ns for o in outs])),
                     ns=np.concatenate([o.ns for o in outs]), phases=None if ph[0] is None else np.concatenate(ph),
                     items=outs[-1].items)


def run_driver(exe: Path, mode: str, inp: Path, out: Path, reps: int, extra=(), dump: bool = False,
               prefix=()) -> DriverOut:
    cmd = [*prefix, str(exe), mode, str(inp), str(out), str(reps), "1" if dump else "0", *map(str, extra)]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        why = f"exit {r.returncode}"
        if r.returncode < 0:   # killed by a signal (subprocess reports -N)
            try:
                why = f"killed by {signal.Signals(-r.returncode).name}"
            except ValueError:
                why = f"killed by signal {-r.returncode}"
        elif prefix and r.returncode > 128:   # valgrind passes the guest's fatal signal on as 128 + N
            try:
                why += f" ({signal.Signals(r.returncode - 128).name} in the driver under {prefix[0]})"
            except ValueError:
                pass
        raise RuntimeError(f"{' '.join(cmd)}: {why}\n{r.stdout[-2000:]}\n{r.stderr[-3000:]}")
    return read_out(out)


def tick_args(enable_reset: int, u_max, reset_budget: int | None = None) -> list[str]:
    """The driver's tick arguments; ``reset_budget`` None: the spec's default (feasctrl_default_config)."""
    return [str(int(enable_reset)), *(repr(float(v)) for v in u_max),
            *([] if reset_budget is None else [str(int(reset_budget))])]


# ---- callgrind ----------------------------------------------------------------

def callgrind_ticks(exe: Path, samples_file: Path, workdir: Path, enable_reset: int, u_max,
                    reset_budget: int | None = None) -> dict:
    """Instructions per feasctrl_step, per tick: make icount's mechanism (feasctrl_tools.callgrind:
    valgrind --tool=callgrind --collect-atstart=no --toggle-collect=feasctrl_step, a dump after every
    tick) on the benchmark's driver, so both scenarios of the benchmark are counted."""
    if shutil.which("valgrind") is None:
        raise RuntimeError("the benchmark needs valgrind (apt-get install valgrind)")
    workdir = Path(workdir)
    shutil.rmtree(workdir, ignore_errors=True)
    workdir.mkdir(parents=True)
    prefix = callgrind.command(f"{workdir}/cg.out", "feasctrl_step")
    res = run_driver(exe, "tick", samples_file, workdir / "out.bin", 1, tick_args(enable_reset, u_max, reset_budget),
                     dump=True, prefix=prefix)
    per_tick = callgrind.per_tick(workdir)
    if sorted(per_tick) != list(range(res.n)):
        raise RuntimeError(f"callgrind gave {len(per_tick)} per-tick dumps for {res.n} ticks")
    ir = np.array([per_tick[k] for k in range(res.n)])
    worst = int(np.argmax(ir))
    return dict(tool="valgrind --tool=callgrind --toggle-collect=feasctrl_step, one dump per tick "
                     "(make icount's mechanism, on bench/bench.c)",
                ticks=int(res.n), ir_median=float(np.median(ir)), ir_p99=float(np.percentile(ir, 99)),
                ir_max=int(ir[worst]), ir_min=int(ir.min()),
                worst_tick=worst, worst_tick_reset=int(res.items["reset"][worst]),
                worst_tick_status=int(res.items["status"][worst]), ir_per_tick=[int(v) for v in ir])


def callgrind_profile(exe: Path, mode: str, inp: Path, workdir: Path, toggle: str, extra=()) -> dict:
    """Where the instructions go: one callgrind run of the driver collecting inside ``toggle``
    (feasctrl_step or feasctrl_reset_solve) only, and callgrind_annotate's exclusive and inclusive
    per-function counts (the top ones)."""
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    out = workdir / "profile.cg"
    prefix = callgrind.command(out, toggle)
    run_driver(exe, mode, inp, workdir / "profile.bin", 1, extra, prefix=prefix)
    top = 15

    def annotate(inclusive: bool) -> tuple[int, list]:
        r = subprocess.run(["callgrind_annotate", f"--inclusive={'yes' if inclusive else 'no'}",
                            f"--threshold=100", str(out)], capture_output=True, text=True, check=True)
        total, rows = 0, []
        for line in r.stdout.splitlines():
            m = re.match(r"^\s*([\d,]+)\s+\(\s*[\d.]+%\)\s+(PROGRAM TOTALS|\S.*)$", line)
            if not m:
                continue
            ir = int(m.group(1).replace(",", ""))
            name = m.group(2).strip()
            if name.startswith("PROGRAM TOTALS"):
                total = ir
                continue
            name = re.sub(r"^\S*:", "", name)          # drop "file:" of "file:function"
            name = re.sub(r"\s*\[.*\]$", "", name)     # and the object in brackets
            rows.append((name, ir))
        return total, rows

    total, excl = annotate(False)
    _, incl = annotate(True)
    # Inclusive counts of the collected function's callees: not the driver's frames above it
    # (main, libc's start, which include everything), nor the function itself.
    incl = [(n, v) for n, v in incl if v < total and not re.match(r"^(main|\(below main\)|__libc_start|0x)", n)]
    return dict(total_ir=total, collected_in=toggle, file=str(out),
                exclusive=[dict(function=n, ir=v, share=v / total) for n, v in excl[:top]],
                inclusive=[dict(function=n, ir=v, share=v / total) for n, v in incl[:2 * top]])


def callgrind_total(exe: Path, mode: str, inp: Path, workdir: Path, toggle: str, reps: int = 1, extra=()) -> int:
    """Instructions executed inside ``toggle`` over one run of the driver (its warm-up included)."""
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    out = workdir / "total.cg"
    prefix = callgrind.command(out, toggle)
    run_driver(exe, mode, inp, workdir / "total.bin", reps, extra, prefix=prefix)
    n = callgrind.total(out.read_text())
    if n is None:
        raise RuntimeError(f"{out}: no callgrind totals")
    return n


def stats_ns(v) -> dict:
    v = np.asarray(v, float)
    return dict(median=float(np.median(v)), p99=float(np.percentile(v, 99)), max=float(v.max()),
                min=float(v.min()), mean=float(v.mean()), count=int(v.size))


__all__ = ["PHASES", "merge", "driver", "write_samples", "write_instances", "write_lps", "read_out", "run_driver", "tick_args",
           "callgrind_ticks", "callgrind_profile", "stats_ns", "statistics"]
