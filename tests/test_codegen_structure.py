"""The generator's house rules: derivation and emission meet only in pipeline.py; templates are strict."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from codegen import render as render_mod
from codegen.render import render
from robot.errors import GenerationError

CODEGEN = Path(__file__).resolve().parent.parent / "codegen"
EMITTERS = {"emit_casadi", "emit_osqp", "emit_robot", "render"}
DERIVATION = {"qcqp", "tick_qp", "constants", "clf", "outputs", "nominal_state"}
NEUTRAL = {"records"}


def codegen_imports(module: str) -> set[str]:
    """The codegen modules ``module`` imports (relative or absolute, at any depth of the file)."""
    tree = ast.parse((CODEGEN / f"{module}.py").read_text())
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level == 1 and node.module:
                out.add(node.module.split(".")[0])
            elif node.level == 1:
                out.update(a.name for a in node.names)
            elif node.module and node.module.startswith("codegen."):
                out.add(node.module.split(".")[1])
        elif isinstance(node, ast.Import):
            out.update(a.name.split(".")[1] for a in node.names if a.name.startswith("codegen."))
    return out


def test_every_generator_module_is_classified():
    mods = {p.stem for p in CODEGEN.glob("*.py")} - {"__init__", "__main__", "pipeline", "progress", "scaffold"}
    assert mods == EMITTERS | DERIVATION | NEUTRAL, mods ^ (EMITTERS | DERIVATION | NEUTRAL)


@pytest.mark.parametrize("module", sorted(EMITTERS))
def test_emitters_import_no_derivation(module):
    assert not codegen_imports(module) & (DERIVATION | {"pipeline"})


@pytest.mark.parametrize("module", sorted(DERIVATION))
def test_derivation_imports_no_emitter(module):
    assert not codegen_imports(module) & (EMITTERS | {"pipeline"})


def test_records_import_neither_side():
    assert codegen_imports("records") == set()


def test_every_template_is_rendered_by_the_generator():
    sources = "\n".join(p.read_text() for p in CODEGEN.glob("*.py"))
    templates = sorted(p.name for p in (CODEGEN / "templates").glob("*.in"))
    assert templates
    assert [t for t in templates if f'"{t}"' not in sources] == []


def test_render_refuses_a_missing_or_an_unused_value():
    values = dict(banner="/* b */", name="r", n=1, nx=2, m=1, neta=2, degree=4, nalpha=5, nzmp=0)
    out = render("feasctrl_robot_dims.h.in", **values)
    assert "#define FEASCTRL_NQ 1 " in out and "$" not in out
    with pytest.raises(GenerationError, match="no value for"):
        render("feasctrl_robot_dims.h.in", **{k: v for k, v in values.items() if k != "nalpha"})
    with pytest.raises(GenerationError, match="no placeholder for"):
        render("feasctrl_robot_dims.h.in", **values, stale=1)


def test_templates_ship_with_the_package():
    """pyproject's package-data names the templates' folder and suffix (render reads them as package resources)."""
    text = (CODEGEN.parent / "pyproject.toml").read_text()
    assert '"templates/*.in"' in text
    assert render_mod.TEMPLATES == "templates"
