"""The layouts Python and C share: what the C runtime fills is what the Python layout objects say.

The QCQP's parameter vector p (records.QcqpLayout.p_parts: the order the
generated qcqp_eval/qcqp_hess read p in), the tick QP's rows and sparse
columns and its cost's pattern (records.TickQpLayout: the patterns the
embedded OSQP is set up with) and the SQP subproblem's P and A
(records.SqpQpLayout) are filled in C (reset_setup, build_qp, tick_cost,
sqp.c's subproblem) through feasctrl_robot_layout.h's macros. tests/c/layout_probe.c runs one tick and one feasctrl_reset_solve on
a built library and prints the filled arrays with the pieces they are made of;
here each piece is looked up where the Python layout says it is. A fill that
disagrees with the Python side (a macro not generated from the layout, a
hand-written index, a reordered part) fails, on every robot.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

from codegen.clf import res_clf
from codegen.emit_robot import emit_layout_header
from codegen.qcqp import qcqp_layout
from codegen.records import QCQP_P_C_NAMES
from codegen.tick_qp import tick_qp_layout
from feasctrl_tools.capi import public_header
from robot.robot_model import load_robot
from robot.spec import load_spec

ROOT = Path(__file__).resolve().parent.parent
ROBOTS = ["biped2d", "biped3d", "jvrc1", "biped2d_flat"]
OSQP_INFTY = 1e30            # OSQP's "no bound" (osqp_api_constants.h)


def probe(robot: str, tmp: Path, t: float, dv: float, dv2: float) -> dict[str, np.ndarray]:
    build = ROOT / "build" / robot
    lib = build / "lib" / "libfeasctrl.a"
    assert lib.is_file(), f"run `make build ROBOT={robot}` first"
    exe = tmp / f"probe_{robot}"
    r = subprocess.run(["cc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-I", str(build / "include"),
                        str(ROOT / "tests" / "c" / "layout_probe.c"), str(lib), "-lm", "-o", str(exe)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-3000:]
    out = subprocess.run([str(exe), repr(t), repr(dv), repr(dv2)], capture_output=True, text=True)
    assert out.returncode == 0, (out.returncode, out.stdout[-2000:])
    return {ln.split()[0]: np.array([float(v) for v in ln.split()[1:]]) for ln in out.stdout.splitlines()}


@pytest.fixture(scope="module", params=ROBOTS)
def case(request, tmp_path_factory):
    robot = load_robot(load_spec(request.param))
    # dv2 = 2: a second tick far enough off the trajectory that the width is below the torque-rate
    # term's onset (the cost's mu block then dense where the robot has the term)
    d = probe(request.param, tmp_path_factory.mktemp("layout"), 0.3 * robot.spec.duration, 0.05, 2.0)
    return robot, d


def test_the_tick_qp_the_c_fills_is_the_python_layouts(case):
    robot, d = case
    lay = tick_qp_layout(robot)
    m, n, nc, nin = lay.m, lay.n, lay.nc, 2 * lay.n + lay.nc
    assert d["step_status"][0] >= 0 and d["qp_relaxed"][0] == 0
    N = d["N"].reshape(m, n).T                       # column-major NU x NY
    Rin = d["tick_Rin"].reshape(m, nin).T            # column-major NIN x NY
    # The rows as the Python layout places them (tick_qp.py's docstring), from the C's own pieces.
    want = np.zeros((lay.nrows, lay.nz))
    want[lay.row_clf, :m] = d["a_clf"]
    want[lay.row_clf, lay.col_delta] = -1
    want[lay.row_torque:lay.row_torque + n, :m] = N
    want[lay.row_delta, lay.col_delta] = 1
    if nc:
        want[lay.row_zmp:lay.row_zmp + nc, :m] = Rin[2 * n:]
        want[lay.row_zmp:lay.row_zmp + nc, lay.col_zeta] = -1
        want[lay.row_zeta, lay.col_zeta] = 1
    # OSQP's values in the pattern OSQP was set up with (records.TickQpLayout.pattern).
    indptr, indices = lay.pattern()
    assert d["qp_Ax"].size == indptr[-1]
    sparse = np.zeros_like(want)
    for j in range(lay.nz):
        sparse[indices[indptr[j]:indptr[j + 1]], j] = d["qp_Ax"][indptr[j]:indptr[j + 1]]
    np.testing.assert_array_equal(sparse, want)
    np.testing.assert_array_equal(d["qp_C"].reshape(lay.nrows, lay.nz), want)
    # The bounds of the rows that do not depend on the torque box (stage 0: delta and zeta held at 0; with
    # the soft CLF row, [solver].clf_soft_gain > 0, the tick starts at the CLF-relaxed stage: delta in [0, inf)).
    assert d["qp_u"][lay.row_clf] == d["b_clf"][0] and d["qp_l"][lay.row_clf] <= -1e29
    assert d["qp_l"][lay.row_delta] == 0
    assert d["qp_u"][lay.row_delta] == (OSQP_INFTY if robot.spec.solver.clf_soft_gain > 0 else 0)
    if nc:
        np.testing.assert_array_equal(d["qp_u"][lay.row_zmp:lay.row_zmp + nc], d["tick_b"][1 + 2 * n:])
        assert d["qp_l"][lay.row_zeta] == d["qp_u"][lay.row_zeta] == 0


def test_the_qcqp_parameters_the_c_fills_are_where_the_python_layout_reads_them(case):
    robot, d = case
    spec = robot.spec
    lay = qcqp_layout(spec, robot.n)
    p = d["p"]
    assert p.size == lay.np
    part = {name: p[k:k + size] for name, (k, size) in lay.p_offsets().items()}
    assert part["t"][0] == pytest.approx(0.3 * spec.duration, abs=0, rel=1e-15)
    np.testing.assert_array_equal(part["alpha"], d["alpha"])
    np.testing.assert_array_equal(part["eta"], d["eta"])
    np.testing.assert_array_equal(part["R"], d["Rin"])
    np.testing.assert_array_equal(part["r"], d["rin"])
    normalized = spec.width_mode == "normalized"
    want_s = np.r_[0.0, d["width_scale"][1:]] if normalized else np.ones(lay.nrows)
    np.testing.assert_array_equal(part["s"], want_s)
    assert part["sv"][0] == (1.0 if normalized else 0.0)
    V, omega_star = d["V_omega_star"]
    ratio = spec.reset_target / spec.omega_star if spec.omega_star > 0 else 1.0
    assert part["omega"][0] == pytest.approx(omega_star * ratio, rel=1e-15)
    # eta in p is the tick's error: V = eta' P_eps eta with the CLF the generator derived.
    clf = res_clf(spec.n_outputs, spec.epsilon, spec.q_weights)
    assert part["eta"] @ clf.P_eps @ part["eta"] == pytest.approx(V, rel=1e-9)
    assert V > 0          # the probe's state is off the trajectory: eta is not all zeros


def from_csc(values: np.ndarray, pattern: tuple[np.ndarray, np.ndarray], shape: tuple[int, int]) -> np.ndarray:
    """The dense matrix OSQP holds: ``values`` placed where the Python layout's pattern says."""
    indptr, indices = pattern
    assert values.size == indptr[-1]
    out = np.zeros(shape)
    for j in range(shape[1]):
        out[indices[indptr[j]:indptr[j + 1]], j] = values[indptr[j]:indptr[j + 1]]
    return out


def test_the_tick_qp_cost_the_c_fills_is_the_python_layouts(case):
    """P's values (tick_cost) where records.TickQpLayout.P_column_rows puts them: the mu block's upper
    triangle is the C's own dense P (qp_L's strict upper triangle, which the factor leaves), the
    relaxations' diagonal their weights, the mu diagonal 1 + the torque-rate term."""
    robot, d = case
    lay = tick_qp_layout(robot)
    m, n, nz = lay.m, lay.n, lay.nz
    assert d["step2_status"][0] >= 0
    P = from_csc(d["qp_Px"], lay.P_pattern(), (nz, nz))
    np.testing.assert_array_equal(np.tril(P, -1), 0)
    H = d["qp_L"].reshape(nz, nz).T                  # column-major NZ x NZ
    np.testing.assert_array_equal(np.triu(P, 1), np.triu(H, 1))
    np.testing.assert_array_equal(P[m:, :m], 0)
    s = robot.spec.solver
    # the CLF relaxation's weight: relax_weight, or with the soft row gain / |a|^2 (|a|^2 floored at 1e-12)
    delta_weight = s.clf_soft_gain / max(float(d["a_clf2"] @ d["a_clf2"]), 1e-12) if s.clf_soft_gain > 0 else s.relax_weight
    want_relax = [delta_weight] + ([s.contact_relax_weight] if lay.has_zeta else [])
    np.testing.assert_allclose(np.diag(P)[m:], want_relax, rtol=1e-14, atol=0)
    lam = d["rate_weight"][0]
    N = d["N2"].reshape(m, n).T
    S2 = 1 / d["u_max"] ** 2
    want_mu = np.eye(m) + lam * N.T @ (S2[:, None] * N)
    np.testing.assert_allclose(np.triu(P[:m, :m]), np.triu(want_mu), rtol=1e-12, atol=1e-12)
    if s.torque_rate_weight > 0:     # the rate term on: the mu block's upper triangle is not the identity's
        assert lam > 0 and np.count_nonzero(np.triu(P[:m, :m], 1)) > 0


def test_the_sqp_subproblem_the_c_fills_is_the_python_layouts(case):
    """The SQP's last subproblem (a converged SQP: the Hessian and Jacobian it used are the final ones):
    OSQP's P and A values (sqp.c) placed by records.SqpQpLayout's patterns are the C's dense Hessian's
    upper triangle and g's Jacobian."""
    robot, d = case
    sq = qcqp_layout(robot.spec, robot.n).sqp_qp()
    nz, ng = sq.nz, sq.ng
    assert d["sqp_status"][0] == public_header().reset_status["CONVERGED"]
    H = d["sqp_Huse"].reshape(nz, nz).T
    Jg = d["sqp_Jg"].reshape(nz, ng).T               # column-major NG x NZ
    np.testing.assert_array_equal(from_csc(d["sqp_Px"], sq.P_pattern(), (nz, nz)), np.triu(H))
    np.testing.assert_array_equal(from_csc(d["sqp_Ax"], sq.A_pattern(), (ng, nz)), Jg)
    assert np.count_nonzero(Jg[sq.row_target]) == 1 and Jg[sq.row_target, sq.col_target] != 0


@pytest.mark.parametrize("robot", ROBOTS)
def test_the_built_layout_header_is_the_one_the_python_layouts_give(robot):
    """The header the library was built with says what the layout objects say now (a stale build fails)."""
    r = load_robot(load_spec(robot))
    staged = (ROOT / "build" / robot / "include" / "feasctrl_robot_layout.h").read_text()
    body = staged.split("*/", 1)[1]
    fresh = emit_layout_header("/* */", qcqp_layout(r.spec, r.n), tick_qp_layout(r)).split("*/", 1)[1]
    assert body == fresh
    macros = dict(re.findall(r"#define (FEASCTRL_QCQP_P_\w+) (\d+)", staged))
    for name, (k, size) in qcqp_layout(r.spec, r.n).p_offsets().items():
        assert int(macros[f"FEASCTRL_QCQP_P_{QCQP_P_C_NAMES[name]}"]) == k
        assert int(macros[f"FEASCTRL_QCQP_P_{QCQP_P_C_NAMES[name]}_N"]) == size
