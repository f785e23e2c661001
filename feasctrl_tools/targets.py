"""The Cortex-M targets of make firmware, read from firmware/targets.mk (which mk/firmware.mk includes).

    TARGETS["m7"] == dict(machine="mps2-an500", cpu="Cortex-M7", real="double", flags="-mcpu=...")

The file is make syntax restricted to plain ``NAME := value`` lines (and comments):
anything else is refused rather than guessed at, so what Python reads is what make
expands (tests/test_targets.py asks make).
"""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TARGETS_MK = ROOT / "firmware" / "targets.mk"
KEYS = ("ARCH", "FLOAT", "CPU", "MACHINE")

_LINE = re.compile(r"^(FW_[A-Z0-9_]+)\s*:=\s*(.*?)\s*$")


def read_assignments(path: Path = TARGETS_MK) -> dict[str, str]:
    """The file's ``NAME := value`` lines; a line of any other form, or a value with ``$``, is an error."""
    out = {}
    for k, line in enumerate(Path(path).read_text().splitlines(), 1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        m = _LINE.match(line)
        if not m or "$" in m.group(2) or "#" in m.group(2) or line.endswith("\\"):
            raise ValueError(f"{path}:{k}: not a plain `FW_NAME := value` line: {line!r}")
        if m.group(1) in out:
            raise ValueError(f"{path}:{k}: {m.group(1)} assigned twice")
        out[m.group(1)] = m.group(2)
    return out


def read_targets(path: Path = TARGETS_MK) -> dict[str, dict]:
    """{name (lower case, the build directory's suffix): machine, cpu, real, flags}, in FW_TARGETS order."""
    a = read_assignments(path)
    names = a.get("FW_TARGETS", "").split()
    if not names:
        raise ValueError(f"{path}: no FW_TARGETS")
    out = {}
    for n in names:
        missing = [f"FW_{n}_{k}" for k in KEYS if f"FW_{n}_{k}" not in a]
        if missing:
            raise ValueError(f"{path}: target {n} lacks {missing}")
        if a[f"FW_{n}_FLOAT"] not in ("0", "1"):
            raise ValueError(f"{path}: FW_{n}_FLOAT must be 0 or 1")
        out[n.lower()] = dict(machine=a[f"FW_{n}_MACHINE"], cpu=a[f"FW_{n}_CPU"],
                              real="float" if a[f"FW_{n}_FLOAT"] == "1" else "double", flags=a[f"FW_{n}_ARCH"])
    return out


TARGETS = read_targets()

