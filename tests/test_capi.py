"""Python takes feasctrl.h's status codes, policies and info fields from the header itself.

feasctrl_tools.capi reads them through cffi from the runtime's header with no robot
built; sim_harness.library, sim_harness.reference and tests/c/pyhelpers take them
from there. These tests fail where Python and C could disagree: the robot-free
reading against each built library's header and its compiled module, the C
library's status messages against the enum, a header with a status and a field
added (read without an edit here), a private field added to feasctrl_t (the
context's fields pyhelpers fingerprints), and a restated status number in the harness.
"""

from __future__ import annotations

import ast
import dataclasses
import shutil
import sys
from pathlib import Path

import pytest

from feasctrl_tools import capi
from feasctrl_tools.capi import public_header, read_runtime_header

ROOT = Path(__file__).resolve().parent.parent
ROBOTS = ("biped2d", "biped3d", "jvrc1", "biped2d_flat")
H = public_header()


def _shape(h: capi.Header) -> tuple:
    """What does not depend on the robot: every name, kind and value (array lengths are the robot's)."""
    return (h.status, h.status_sentinels, h.reset_status, h.policies,
            [(f.name, f.kind, f.length is None) for f in h.info_fields],
            [(f.name, f.kind, f.length is None) for f in h.reset_info_fields])


def test_the_runtime_header_has_what_python_uses():
    assert H.status["OK"] == 0
    assert H.warnings and all(v > 0 for v in H.warnings) and H.errors and all(v < 0 for v in H.errors)
    assert set(H.status_sentinels) == {"WARN_LAST", "ERR_LAST"}
    assert max(H.warnings) < H.status_sentinels["WARN_LAST"] and min(H.errors) > H.status_sentinels["ERR_LAST"]
    assert {"relaxed", "naive"} <= set(H.policies)
    assert H.real in ("double", "float")


@pytest.mark.parametrize("robot", ROBOTS)
def test_each_built_header_reads_as_the_runtime_header(robot):
    """The staged build/<robot>/include/feasctrl.h (with the robot's real dimensions) gives the same
    names and numbers as the robot-free reading; mu has the robot's ny."""
    from sim_harness.library import load_library

    lib = load_library(robot)
    built = public_header(lib.build / "include")
    assert _shape(built) == _shape(H)
    assert {f.name: f.length for f in built.info_fields if f.length is not None} == {"mu": lib.ny}


@pytest.mark.parametrize("robot", ROBOTS)
def test_the_compiled_module_and_the_c_library_agree(robot):
    """The cffi module compiled against the library (API mode: the compiler checked the header) has
    the same enums and fields, and feasctrl_status_message knows every status and no sentinel."""
    from sim_harness.library import load_library

    lib = load_library(robot)
    ffi = lib.ffi
    status = {k[len("FEASCTRL_"):]: v for k, v in ffi.typeof("enum feasctrl_status").relements.items()}
    assert status == {**H.status, **H.status_sentinels}
    reset = {k[len("FEASCTRL_RESET_"):]: v for k, v in ffi.typeof("enum feasctrl_reset_status").relements.items()}
    assert reset == H.reset_status
    assert [n for n, _ in ffi.typeof("feasctrl_info_t").fields] == [f.name for f in H.info_fields]
    assert [n for n, _ in ffi.typeof("feasctrl_reset_info_t").fields] == [f.name for f in H.reset_info_fields]
    unknown = lib.status_message(10_000)
    messages = {v: lib.status_message(v) for v in H.status.values()}
    assert all(m != unknown for m in messages.values()), messages
    assert len(set(messages.values())) == len(messages)
    assert all(lib.status_message(v) == unknown for v in H.status_sentinels.values())


def _runtime_copy(tmp_path: Path) -> Path:
    inc = tmp_path / "include"
    shutil.copytree(capi.RUNTIME_INCLUDE, inc)
    return inc


def test_a_status_and_a_field_added_to_the_header_appear_in_python(tmp_path):
    inc = _runtime_copy(tmp_path)
    h = inc / "feasctrl.h"
    text = h.read_text()
    last = H.status_sentinels["WARN_LAST"]
    old = f"FEASCTRL_WARN_LAST = {last},"
    assert text.count(old) == 1
    text = text.replace(old, f"FEASCTRL_WARN_TEST_ONLY = {last}, FEASCTRL_WARN_LAST = {last + 1},")
    old = "} feasctrl_info_t;"
    assert text.count(old) == 1
    text = text.replace(old, "    int test_only;\n} feasctrl_info_t;")
    text = text.replace("#define FEASCTRL_POLICY_NAIVE 1", "#define FEASCTRL_POLICY_NAIVE 1\n#define FEASCTRL_POLICY_TEST_ONLY 2")
    h.write_text(text)
    got = read_runtime_header(inc)
    assert got.status == {**H.status, "WARN_TEST_ONLY": last}
    assert got.status_sentinels["WARN_LAST"] == last + 1
    assert got.warnings == H.warnings | {last}
    assert got.fields("info", kind="int", scalar=True) == H.fields("info", kind="int", scalar=True) + ("test_only",)
    assert got.policies == {**H.policies, "test_only": 2}


@pytest.mark.parametrize("robot", ROBOTS)
def test_a_private_field_added_to_the_context_appears_in_python(robot, tmp_path):
    """feasctrl_t's private fields (tests/c/pyhelpers.py fingerprints them) come from the built header,
    feasctrl_work.h's and the solvers' types with it: a field added in C is read without an edit."""
    build = ROOT / "build" / robot
    if not (build / "include" / "feasctrl.h").is_file():
        pytest.skip(f"run `make build ROBOT={robot}` first")
    fields = capi.private_fields(build / "include")
    assert fields[0] == "guard_head" and fields[-1] == "guard_tail"
    assert {"alpha", "omega_star", "u_max", "param_check", "u_last", "qp", "qp_sqp", "work"} <= set(fields)
    inc = tmp_path / "include"
    shutil.copytree(build / "include", inc)
    h = inc / "feasctrl.h"
    text = h.read_text()
    old = "    unsigned long guard_tail;\n} feasctrl_t;"
    assert text.count(old) == 1
    h.write_text(text.replace(old, "    int test_only;\n" + old))
    assert capi.private_fields(inc) == fields[:-1] + ("test_only", "guard_tail")


def test_a_new_generated_include_fails_the_robot_free_reading(tmp_path):
    """A header that starts to include another generated file is not read with a silent gap."""
    inc = _runtime_copy(tmp_path)
    h = inc / "feasctrl.h"
    h.write_text(h.read_text().replace('#include "feasctrl_robot_dims.h"',
                                       '#include "feasctrl_robot_dims.h"\n#include "feasctrl_new_layout.h"', 1))
    with pytest.raises(RuntimeError, match="feasctrl_new_layout.h"):
        read_runtime_header(inc)


def test_the_users_take_their_names_from_the_header():
    from sim_harness import library, reference

    sys.path.insert(0, str(ROOT / "tests" / "c"))
    import pyhelpers

    assert library.INFO_FIELDS == H.fields("info", scalar=True)
    assert [f.name for f in dataclasses.fields(library.CInfo)] == [*H.fields("info", scalar=True), "mu"]
    assert library.POLICIES == H.policies
    every = set(H.fields("info"))
    assert set(pyhelpers.INFO_INTS) | set(pyhelpers.INFO_REALS) | set(pyhelpers.INFO_ARRAYS) == every
    assert pyhelpers.KNOWN == set(H.status.values()) and pyhelpers.WARNINGS == set(H.warnings)
    for name, value in H.status.items():
        assert getattr(pyhelpers, name) == value
    # Every status name the reference uses is the header's, with the header's value.
    tree = ast.parse((ROOT / "sim_harness" / "reference.py").read_text())
    used = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name) and (n.id == "OK" or n.id.startswith(("WARN_", "ERR_")))}
    assert used >= {"OK", "WARN_QP_INFEASIBLE", "WARN_RESET_FAILED", "WARN_CONTACT_RELAXED"}
    for name in used:
        assert getattr(reference, name) == H.status[name], name


def _int(node) -> int | None:
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
        v = _int(node.operand)
        return None if v is None else -v
    if isinstance(node, ast.Constant) and isinstance(node.value, int) and not isinstance(node.value, bool):
        return node.value
    return None


def _field(node) -> str | None:
    if isinstance(node, ast.Attribute) and not (isinstance(node.value, ast.Name) and node.value.id == "res"):
        return node.attr
    return node.id if isinstance(node, ast.Name) else None


def _status_literals(path: Path) -> list[str]:
    """Comparisons of a status (x.status, x.sqp_status) with an integer: a restated code. Allowed:
    a status against 0 (success, and the sign that tells warnings from errors: the header's
    convention), an SQP status against 0 by sign only (0 is RESET_CONVERGED)."""
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if not isinstance(node, ast.Compare):
            continue
        fields = {_field(s) for s in (node.left, *node.comparators)} & {"status", "sqp_status"}
        if not fields:
            continue
        for op, s in zip(node.ops, node.comparators):
            for c in list(s.elts) if isinstance(s, (ast.Tuple, ast.Set, ast.List)) else [s]:
                v = _int(c)
                if v is None or (v == 0 and (fields == {"status"} or isinstance(op, (ast.Lt, ast.LtE, ast.Gt, ast.GtE)))):
                    continue
                out.append(f"{path.relative_to(ROOT)}:{node.lineno}")
    return out


def test_no_status_number_is_restated():
    """sim_harness/, bench/, firmware/ and the tests name the status codes (by the header's names)
    instead of writing their numbers. (res.status is scipy's linprog result, another enum.)"""
    files = [p for d in ("sim_harness", "bench", "firmware", "tests") for p in sorted((ROOT / d).rglob("*.py"))]
    hits = [h for p in files for h in _status_literals(p)]
    assert not hits, hits
