"""The Cortex-M targets have one source, firmware/targets.mk: make includes it, Python reads it.

What feasctrl_tools.targets reads must be what make expands (asked of make itself, through
the main Makefile, which includes mk/firmware.mk, which includes the file), and the reader
refuses make syntax it would misread rather than guess.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from feasctrl_tools import targets

ROOT = Path(__file__).resolve().parent.parent


def make_sees() -> dict[str, dict]:
    rule = ('_fw_print_targets: ; @$(foreach t,$(FW_TARGETS),printf "%s|%s|%s|%s|%s\\n" '
            '"$(t)" "$(FW_$(t)_ARCH)" "$(FW_$(t)_FLOAT)" "$(FW_$(t)_CPU)" "$(FW_$(t)_MACHINE)";)')
    r = subprocess.run(["make", "-s", "--no-print-directory", "--eval", rule, "_fw_print_targets"], cwd=ROOT,
                       capture_output=True, text=True, check=True)
    out = {}
    for line in r.stdout.splitlines():
        name, arch, flt, cpu, machine = line.split("|")
        out[name.lower()] = dict(machine=machine, cpu=cpu, real="float" if flt == "1" else "double", flags=arch)
    return out


def test_python_reads_what_make_expands():
    seen = make_sees()
    assert seen == targets.TARGETS
    assert list(seen) == list(targets.TARGETS) == ["m7", "m4f"]
    assert {t["real"] for t in seen.values()} == {"double", "float"}
    assert all("-mcpu=" in t["flags"] and "-mthumb" in t["flags"] for t in seen.values())


def test_the_firmware_makefile_restates_no_flags():
    """mk/firmware.mk takes the arch flags and the FLOAT switch from the targets file only."""
    mk = (ROOT / "mk" / "firmware.mk").read_text()
    assert "include firmware/targets.mk" in mk
    for t in targets.TARGETS.values():
        for flag in t["flags"].split():
            if flag.startswith(("-mcpu", "-mfpu")):
                assert flag not in mk, flag


@pytest.mark.parametrize("line", ["FW_EXTRA = -mcpu=cortex-m7", "FW_EXTRA := $(X) -mthumb",
                                  "FW_EXTRA += -mthumb", "FW_EXTRA := -mthumb \\", "ifeq ($(A),1)",
                                  "FW_EXTRA := -mthumb # a comment", "FW_M7_ARCH := -mthumb"])
def test_the_reader_refuses_what_it_would_misread(tmp_path, line):
    p = tmp_path / "targets.mk"
    p.write_text((targets.TARGETS_MK.read_text()) + line + "\n")
    with pytest.raises(ValueError):
        targets.read_targets(p)


def test_the_reader_takes_a_plain_line_and_a_new_target(tmp_path):
    p = tmp_path / "targets.mk"
    text = targets.TARGETS_MK.read_text().replace("FW_TARGETS := M7 M4F", "FW_TARGETS := M7 M4F M33")
    p.write_text(text + "FW_M33_ARCH := -mcpu=cortex-m33 -mthumb\nFW_M33_FLOAT := 1\nFW_M33_CPU := Cortex-M33\n"
                 "FW_M33_MACHINE := mps2-an505\n")
    got = targets.read_targets(p)
    assert list(got) == ["m7", "m4f", "m33"] and got["m33"]["real"] == "float"
    p.write_text(text)
    with pytest.raises(ValueError, match="M33"):
        targets.read_targets(p)
