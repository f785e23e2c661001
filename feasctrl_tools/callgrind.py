"""Instructions executed inside one function under valgrind's callgrind: the mechanism of make
icount (firmware/fwtools.py, on the replay program) and make bench (bench/cbench.py, on its driver).

Both programs call CALLGRIND_DUMP_STATS_AT("tick <k>") after every feasctrl_step when built with
callgrind.h, so a run under ``command(out, "feasctrl_step")`` leaves one dump per tick.
"""

from __future__ import annotations

import re
from pathlib import Path

_TICK = re.compile(r"^desc: Trigger: Client Request: tick (\d+)$", re.M)


def command(out_file: Path | str, toggle: str = "feasctrl_step") -> list[str]:
    """The valgrind prefix: collect inside ``toggle`` only, dumps to out_file (and out_file.<n>)."""
    return ["valgrind", "--tool=callgrind", "--collect-atstart=no", f"--toggle-collect={toggle}",
            f"--callgrind-out-file={out_file}"]


def total(text: str) -> int | None:
    """A dump's total instructions (its summary: line, or totals:), None without either."""
    m = re.search(r"^summary:\s+(\d+)", text, re.M) or re.search(r"^totals:\s+(\d+)", text, re.M)
    return int(m.group(1)) if m else None


def per_tick(dumps: Path, stem: str = "cg.out") -> dict[int, int]:
    """{tick: instructions} from the per-tick dumps <stem>.<n> in dumps/."""
    out = {}
    for f in Path(dumps).glob(f"{stem}.*"):
        text = f.read_text()
        m = _TICK.search(text)
        s = total(text)
        if m and s is not None:
            out[int(m.group(1))] = s
    return out
