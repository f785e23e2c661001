"""The rewrite of OSQP's emitted workspace.c into a per-instance struct and bind() (codegen/emit_osqp.py).

The rewrite is the one step that edits text OSQP wrote: these tests run it on
a real OSQP codegen output of a tiny QP and check what it keeps (every global,
every initialiser), what it changes (references become the instance's own
members) and what it refuses; and that the emitted solver, compiled with
OSQP's sources, solves the QP as OSQP's Python interface does, in two
instances that do not share state.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import osqp
import pytest
import scipy.sparse as sp

from codegen.emit_osqp import _strip_comments, _top_level_decls, copy_osqp_sources, emit_qp, transform_workspace
from codegen.records import QpProblem, osqp_settings
from robot.errors import GenerationError

P = sp.csc_matrix(np.triu(np.array([[4.0, 1.0], [1.0, 2.0]])))
A = sp.csc_matrix(np.array([[1.0, 1.0], [1.0, 0.0], [0.0, 1.0]]))
Q = np.array([1.0, 1.0])
L = np.array([1.0, 0.0, 0.0])
U = np.array([1.0, 0.7, 0.7])
SETTINGS = osqp_settings(eps_abs=1e-9, eps_rel=1e-9, max_iter=4000, rho=0.1, check_termination=5)


@pytest.fixture(scope="module")
def workspace() -> str:
    solver = osqp.OSQP()
    solver.setup(P, Q, A, L, U, verbose=False, **SETTINGS)
    with tempfile.TemporaryDirectory() as tmp:
        solver.codegen(tmp, parameters="matrices", prefix="ws_", extension_name=None, force_rewrite=True,
                       include_codegen_src=False)
        return (Path(tmp) / "ws_workspace.c").read_text()


def globals_of(ws: str) -> dict[str, tuple[str, str | None, str | None]]:
    """name -> (type, dim, initialiser) of every top-level definition, read independently of the rewrite."""
    body = re.sub(r"^\s*#.*$", "", _strip_comments(ws), flags=re.M)
    out = {}
    for d in _top_level_decls(body):
        m = re.match(r"(\w+)\s+(\w+)\s*(?:\[(\d+)\])?\s*(?:=\s*\{(.*)\})?\s*$", d, re.S)
        assert m, d[:80]
        out[m.group(2)] = (m.group(1), m.group(3), m.group(4))
    return out


def test_every_global_becomes_a_member_and_every_array_keeps_its_values(workspace):
    members, tables, bind, digest, includes, _ = transform_workspace(workspace, "t_qp", "t_qp_bind")
    g = globals_of(workspace)
    assert len(g) > 20
    member_lines = {ln.strip() for ln in members.splitlines()}
    for name, (typ, dim, init) in g.items():
        assert (f"{typ} {name}[{dim}];" if dim else f"{typ} {name};") in member_lines, name
        if dim and init is not None:
            vals = [v.strip() for v in init.split(",") if v.strip()]
            m = re.search(rf"static const {typ} {name}_init\[{dim}\] = \{{(.*?)\}};", tables, re.S)
            assert m, name
            assert [v.strip() for v in m.group(1).split(",") if v.strip()] == vals, name
            assert f"memcpy(w->{name}, {name}_init, sizeof(w->{name}));" in bind
    assert len(member_lines - {""}) == len(g)
    assert includes == ["types.h", "algebra_impl.h", "qdldl_interface.h"]


def test_references_between_globals_become_the_instances_members(workspace):
    _, _, bind, _, _, _ = transform_workspace(workspace, "t_qp", "t_qp_bind")
    names = sorted(globals_of(workspace), key=len, reverse=True)
    bare = re.compile(r"(?<![\w>])(" + "|".join(names) + r")\b(?!_init)")
    for line in bind.splitlines():
        if line.strip().startswith("memcpy("):
            continue
        assert not bare.search(line), line
    assert "w->ws_data_P_csc" in bind and "&w->ws_data_A" in bind


@pytest.mark.parametrize("mutate, message", [
    (lambda ws: ws + "\nstatic int extra = 3;\n", "unexpected declaration"),
    (lambda ws: re.sub(r"(OSQPFloat ws_data_q_val\[2\] = \{)[^}]*\}", r"\1 &ws_sol_x, 0 }", ws), "addresses"),
    (lambda ws: re.sub(r"OSQPScaling ws_scaling = \{.*?\};", "", ws, flags=re.S), "expected one each"),
    (lambda ws: re.sub(r"(OSQPScaling ws_scaling = \{)", r"\1 0, ", ws), "initialisers"),
    (lambda ws: ws + "\nint f(void) { return 0; }\n", "trailing text"),
])
def test_other_shapes_are_refused_not_guessed(workspace, mutate, message):
    changed = mutate(workspace)
    assert changed != workspace
    with pytest.raises(GenerationError, match=message):
        transform_workspace(changed, "t_qp", "t_qp_bind")


DRIVER = r"""
#include <stdio.h>
#include "osqp.h"
#include "t_qp.h"
int main(void) {
  static t_qp_t a, b;
  unsigned long da, db;
  int i;
  t_qp_bind(&a);
  t_qp_bind(&b);
  if (!T_QP_BOUND(&a) || !T_QP_BOUND(&b) || !T_QP_SETTINGS_OK(&a)) return 2;
  da = t_qp_digest(&a);
  db = t_qp_digest(&b);
  {
    OSQPFloat q2[2] = {-1.0, 0.5};
    osqp_update_data_vec(&b.ws_solver, q2, NULL, NULL);   /* b's data only */
  }
  osqp_solve(&a.ws_solver);
  osqp_solve(&b.ws_solver);
  if (t_qp_digest(&a) != da || t_qp_digest(&b) != db) return 3;   /* what the digest covers, OSQP never changes */
  for (i = 0; i < 2; ++i) printf("%.17g %.17g\n", a.ws_solver.solution->x[i], b.ws_solver.solution->x[i]);
  return 0;
}
"""


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")
def test_the_emitted_solver_solves_as_osqp_does_in_two_independent_instances(tmp_path):
    qp = emit_qp(QpProblem(name="a test QP", P=P, q=Q, A=A, l=L, u=U, settings=SETTINGS), "t_qp", "/* test */")
    (tmp_path / "t_qp.h").write_text(qp.header)
    (tmp_path / "t_qp.c").write_text(qp.source)
    (tmp_path / "main.c").write_text(DRIVER)
    (tmp_path / "feasctrl_build_config.h").write_text("/* double */\n")
    srcs = [str(p) for p in copy_osqp_sources(tmp_path, "/* test */") if p.suffix == ".c"]
    exe = tmp_path / "qp"
    r = subprocess.run(["cc", "-std=c99", "-O1", "-I", str(tmp_path), "-I", str(tmp_path / "feasctrl_osqp"),
                        str(tmp_path / "main.c"), str(tmp_path / "t_qp.c"), *srcs, "-lm", "-o", str(exe)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-2000:]
    out = subprocess.run([str(exe)], capture_output=True, text=True)
    assert out.returncode == 0, out.returncode
    xa, xb = np.array([[float(v) for v in ln.split()] for ln in out.stdout.split("\n") if ln.strip()]).T
    for q, x in ((Q, xa), (np.array([-1.0, 0.5]), xb)):
        ref = osqp.OSQP()
        ref.setup(P, q, A, L, U, verbose=False, **SETTINGS)
        np.testing.assert_allclose(x, ref.solve(raise_error=True).x, atol=1e-6)
    assert not np.allclose(xa, xb)
