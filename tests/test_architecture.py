"""The house rules of the layout (docs/architecture.md), checked on the source.

Each Python package imports only the packages below it:

    feasctrl_tools   (capi, progress, samples, callgrind, targets)   <- nothing of the project
    robot            (the robot's description)                       <- nothing of the project
    codegen          (derivation + emission)                         <- robot, feasctrl_tools
    sim_harness      (cffi harness, plants, reference)               <- robot, feasctrl_tools
    bench, firmware  (measurements, scripts run by make)             <- all of the above, not each other

Inside codegen, derivation and emission meet only in the pipeline (tests/test_codegen_structure.py). The
C runtime's files stay small (one job each); the shared layouts are checked by tests/test_layout.py,
tests/test_capi.py and tests/test_targets.py.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PROJECT = {"robot", "feasctrl_tools", "codegen", "sim_harness", "bench", "firmware", "tests", "fuzz"}
ALLOWED = {
    "robot": set(),
    "feasctrl_tools": set(),
    "codegen": {"robot", "feasctrl_tools"},
    "sim_harness": {"robot", "feasctrl_tools"},
    "bench": {"robot", "feasctrl_tools", "codegen", "sim_harness"},
    "firmware": {"robot", "feasctrl_tools", "codegen", "sim_harness"},
}
RUNTIME_MAX_LINES = 450   # "none over about 400 lines" (issue 14): a file past this does two jobs


def _imports(path: Path) -> set[str]:
    """The project packages a module imports (absolute imports; relative ones stay in the package)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.add(node.module.split(".")[0])
    return out & PROJECT


@pytest.mark.parametrize("package", sorted(ALLOWED))
def test_packages_import_only_the_layers_below(package):
    bad = []
    for f in sorted((ROOT / package).rglob("*.py")):
        if "robots" in f.relative_to(ROOT).parts:  # a robot folder's own scripts (how its URDF was made)
            continue
        for dep in sorted(_imports(f) - ALLOWED[package] - {package}):
            bad.append(f"{f.relative_to(ROOT)} imports {dep}")
    assert not bad, "\n".join(bad)


def test_the_rules_see_every_package():
    """A new top-level Python package gets a place in ALLOWED (so the rules cannot silently miss it)."""
    packages = {p.parent.name for p in ROOT.glob("*/__init__.py")}
    assert packages <= set(ALLOWED), packages - set(ALLOWED)


def test_an_import_across_the_layers_is_seen(tmp_path):
    """The checker itself: a harness module importing the generator is reported."""
    f = tmp_path / "m.py"
    f.write_text("import numpy\nfrom codegen.pipeline import generate\nfrom .x import y\n")
    assert _imports(f) == {"codegen"}


def test_runtime_sources_do_one_job_each():
    big = {p.name: n for p in sorted((ROOT / "c_runtime" / "src").glob("*.c"))
           if (n := len(p.read_text().splitlines())) > RUNTIME_MAX_LINES}
    assert not big, big
