"""The walking-aware reset, [feasibility].reset_keep = "step_end" (codegen/qcqp.py): alpha* = alpha + Z delta,
Z = kron(I_m, Z_b) a basis of the null space of the end-condition rows at T, so y^d, ydot^d, yddot^d at T
(the footfall and the touchdown state) stay exactly. Built on a biped2d variant (the robots keep "none")."""

from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path

import numpy as np
import pytest

from conftest import build_variant, robot_variant
from codegen.clf import res_clf
from codegen.qcqp import lqr, qcqp_functions, qcqp_layout
from robot.robot_model import load_robot
from robot.scenario import load_scenario
from robot.spec import load_spec
from robot.trajectory import end_condition_rows, step_end_basis, step_end_basis_full
from sim_harness.closed_loop import run_step
from sim_harness.initial_state import nominal_initial_state
from sim_harness.library import CController
from sim_harness.reference import ReferenceController, omega_target
from sim_harness.reference_qcqp import basis

ROOT = Path(__file__).resolve().parent.parent
NAME = "biped2dkeep"
U_FIG1 = np.full(5, 55.0)


def numpy_basis(T: float, degree: int) -> np.ndarray:
    """The null space of the end rows built directly: scipy's SVD basis (another construction than
    step_end_basis's QR of the (t - T)^3 t^k polynomials)."""
    import scipy.linalg
    E = np.array([basis(T, degree, r) for r in range(3)])
    return scipy.linalg.null_space(E)


@pytest.mark.parametrize("T,degree", [(0.4, 4), (0.35, 4), (0.55, 5), (1.0, 6)])
def test_basis_is_orthonormal_and_spans_the_end_conditions_null_space(T, degree):
    Z = step_end_basis(T, degree)
    E = end_condition_rows(T, degree)
    assert Z.shape == (degree + 1, degree - 2)
    assert np.abs(E @ Z).max() < 1e-12
    assert np.abs(Z.T @ Z - np.eye(degree - 2)).max() < 1e-12
    N = numpy_basis(T, degree)
    # the same subspace: the projectors agree
    assert np.abs(Z @ Z.T - N @ N.T).max() < 1e-10
    assert np.array_equal(Z, step_end_basis(T, degree))   # one deterministic function of (T, degree)


@pytest.fixture(scope="module")
def variant(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("keep")

    def edit(toml):
        toml, n = re.subn(r"\n\[feasibility\]\n", '\n[feasibility]\nreset_keep = "step_end"\n', toml)
        assert n == 1
        return toml

    folder = robot_variant(tmp, NAME, edit)
    lib = build_variant(folder, tmp)
    robot = load_robot(load_spec(folder))
    sc = load_scenario(robot)
    x0 = nominal_initial_state(robot, ReferenceController(robot).desired, sc.q_guess)
    return dict(lib=lib, robot=robot, scenario=sc, x0=x0, gen=tmp / "generated" / NAME)


def params(ref, t, x, s, omega, sv=0.0):
    A, b, d = ref.constraint_rows(t, x)
    return np.r_[t, ref.alpha, d["eta"], d["A_mu"].ravel(order="F"), -d["b_mu"], s, sv, omega]


def end_state(alpha, T, m, degree):
    k = degree + 1
    a = np.asarray(alpha).reshape(m, k)
    return np.concatenate([a @ basis(T, degree, r) for r in range(3)])


@pytest.mark.parametrize("reset_input", ["lqr", "free"])
def test_rows_and_cost_equal_the_references_at_alpha_plus_z_delta(variant, reset_input):
    """The CasADi rows and cost over z = (delta, [v], w) equal the reference's numpy QCQP (built from the paper's
    H, k, d, A, b, or from the width LP's rows with the input free) at alpha* = alpha + Z delta, Z built by numpy."""
    robot = variant["robot"]
    spec = robot.spec
    clf = res_clf(spec.n_outputs, spec.epsilon, spec.q_weights)
    lq = lqr(clf, spec.lqr_r)
    layout = dataclasses.replace(qcqp_layout(spec, robot.n), free_input=reset_input == "free")
    assert layout.keep_step_end and layout.ntraj == 2 * layout.m
    ev = next(f for f in qcqp_functions("t", layout, clf, lq, spec.duration, spec.degree, spec.reset_regularization,
                                        spec.v_floor) if f.name().endswith("qcqp_eval"))
    ref = ReferenceController(robot)
    rng = np.random.default_rng(11)
    Z = np.kron(np.eye(layout.m), numpy_basis(spec.duration, spec.degree))
    # the numpy basis and the library's differ by a rotation: delta maps through it
    Zl = step_end_basis_full(layout.m, spec.duration, spec.degree)
    rot = Zl.T @ Z
    from conftest import random_states
    worst = 0.0
    for t, x in random_states(robot, variant["x0"], 60, seed=5):
        s = rng.choice([0.0, 1.0], size=layout.nrows)
        omega, sv = rng.uniform(0, 2), float(rng.choice([0.0, 1.0]))
        ref.alpha = ref.alpha + rng.normal(0, 0.01, ref.alpha.size)
        A, b, d = ref.constraint_rows(t, x)
        q = ref.qcqp.build(t, ref.alpha, d["eta"], d["A_mu"], d["b_mu"], s, omega, sv=sv, v_floor=spec.v_floor,
                           free=reset_input == "free")          # alpha-space, keep "none"
        delta_np = rng.normal(0, 0.05, Z.shape[1])
        a_star = ref.alpha + Z @ delta_np
        v = rng.normal(0, 5, layout.m) if reset_input == "free" else np.zeros(0)
        w = rng.uniform(-1, 1)
        z = np.r_[rot @ delta_np, v, w]
        f, _, g, _ = (np.array(o).ravel() for o in ev(z, params(ref, t, x, s, omega, sv)))
        g_ref = q.constraints(np.r_[a_star, v, w])
        worst = max(worst, float(np.max(np.abs(g - g_ref) / (1 + np.abs(g_ref)))),
                    abs(f[0] - q.cost(np.r_[a_star, v, w])) / (1 + abs(q.cost(np.r_[a_star, v, w]))))
        assert np.abs(end_state(a_star, spec.duration, layout.m, spec.degree)
                      - end_state(ref.alpha, spec.duration, layout.m, spec.degree)).max() < 1e-9
    assert worst < 1e-9, worst


def test_variant_emits_the_basis_and_the_smaller_qcqp(variant):
    h = (variant["gen"] / "feasctrl_robot.h").read_text()
    assert "#define FEASCTRL_RESET_KEEP_STEP_END 1" in h
    assert re.search(r"#define FEASCTRL_QCQP_NZ 11\b", h), re.findall(r"FEASCTRL_QCQP_NZ \d+", h)   # 2m + 1
    data = (variant["gen"] / f"feasctrl_{NAME}_data.c").read_text()
    assert f"feasctrl_{NAME}_reset_Z[10]" in data


def sample_instances(variant, count, seed=8):
    robot, lib = variant["robot"], variant["lib"]
    states = []
    for u_max, dx in ((U_FIG1, 0.0), (None, 0.01)):
        tr = run_step(CController(lib, enable_reset=0, u_max=u_max), robot, variant["scenario"], variant["x0"] + dx)
        states += list(zip(tr.t, tr.x))
    rng = np.random.default_rng(seed)
    idx = rng.choice(len(states), size=count, replace=False)
    target = omega_target(robot.spec, robot.spec.omega_star)
    return [(states[i][0], states[i][1], target * rng.uniform(0.5, 1.25)) for i in idx]


def test_c_sqp_matches_ipopt_and_keeps_the_step_end(variant):
    """C's SQP over (delta, w) against Ipopt over the same variables, along two closed-loop steps; every
    answer keeps y^d, ydot^d, yddot^d at T to 1e-9 (so the step-end acceptance test holds by construction)."""
    robot, lib = variant["robot"], variant["lib"]
    spec = robot.spec
    ref = ReferenceController(robot, u_max=U_FIG1)
    ratio = spec.reset_target / spec.omega_star
    counts = {"instances": 0, "c_converged": 0, "ipopt_success": 0, "agree_1e-6": 0, "c_lower": 0,
              "trivial": 0, "max_rel_objective_gap": 0.0, "max_violation": 0.0, "max_step_end_change": 0.0}
    bad = []
    T, m = spec.duration, spec.n_outputs
    for t, x, target in sample_instances(variant, 120):
        c = CController(lib, enable_reset=1, omega_star=target / ratio, u_max=U_FIG1)
        a0 = lib.nominal_alpha()
        a_c, r = c.reset_solve(t, x)
        ref.omega_star, ref.omega_target = target / ratio, target
        ref.alpha = a0.copy()
        q = ref.reset_qcqp(t, x)
        assert q.Z is not None
        ip = ref.qcqp.solve_ipopt(q)
        counts["instances"] += 1
        counts["ipopt_success"] += int(ip["success"])
        assert np.all(np.isfinite(a_c))
        change = float(np.abs(end_state(a_c, T, m, spec.degree) - end_state(a0, T, m, spec.degree)).max())
        counts["max_step_end_change"] = max(counts["max_step_end_change"], change)
        if r["status"] != 0:
            continue
        counts["c_converged"] += 1
        viol = float(max(0.0, np.max(q.constraints(np.r_[a_c, r["w"]]))))
        counts["max_violation"] = max(counts["max_violation"], viol)
        f_ip = ip["f"]
        if f_ip < 1e-12 and r["objective"] < 1e-12:
            counts["trivial"] += 1
            counts["agree_1e-6"] += 1
            continue
        gap = abs(r["objective"] - f_ip) / max(abs(f_ip), 1e-10)
        if ip["success"]:
            counts["max_rel_objective_gap"] = max(counts["max_rel_objective_gap"], gap)
        if ip["success"] and gap <= 1e-6 and viol < 1e-8:
            counts["agree_1e-6"] += 1
        elif r["objective"] < f_ip and viol < 1e-8:
            counts["c_lower"] += 1
        else:
            bad.append((t, target, r, f_ip, ip["status"], gap, viol))
    out = ROOT / "build" / "biped2d" / "sqp_vs_ipopt_step_end.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(counts, indent=1))
    print(counts)
    assert counts["max_step_end_change"] < 1e-9, counts
    assert counts["c_converged"] >= 0.9 * counts["instances"], counts
    assert counts["agree_1e-6"] >= 0.9 * counts["c_converged"], (counts, bad[:3])


@pytest.mark.parametrize("dt", [-1e-2, -1e-3, -1e-5, 0.0, 1e-3, 0.05])
def test_near_the_step_end_the_reset_reports_it_could_not_never_nan(variant, dt):
    """T Z vanishes at t = T (the kept end conditions leave no authority over eta there): the reset returns a
    status and a finite alpha* that keeps the step end, or says it could not; never a NaN."""
    robot, lib = variant["robot"], variant["lib"]
    T = robot.spec.duration
    tr = run_step(CController(lib, enable_reset=0, u_max=U_FIG1), robot, variant["scenario"], variant["x0"])
    i = int(np.argmin(np.abs(np.asarray(tr.t) - min(T + dt, tr.t[-1]))))
    t = T + dt
    c = CController(lib, enable_reset=1, u_max=U_FIG1, omega_star=0.9)
    a0 = lib.nominal_alpha()
    a_c, r = c.reset_solve(t, tr.x[i])
    assert np.all(np.isfinite(a_c)) and np.isfinite(r["objective"]) and np.isfinite(r["w"]), r
    assert np.abs(end_state(a_c, T, robot.spec.n_outputs, robot.spec.degree)
                  - end_state(a0, T, robot.spec.n_outputs, robot.spec.degree)).max() < 1e-9


def test_anytime_reset_keeps_the_step_end_and_equals_the_immediate_one(variant):
    """The anytime reset (budget 2) applies alpha + Z delta with the alpha its SQP was set up with: on Fig. 1
    (welded, 55 N m) replayed open loop, its first alpha* is the immediate reset's bit for bit, and every
    reset of the closed loop keeps y^d, ydot^d, yddot^d at T of the alpha before it."""
    from test_anytime_reset import Probe, check_same_alpha, controller, replay

    robot, lib, sc = variant["robot"], variant["lib"], variant["scenario"]
    spec = robot.spec
    imm = Probe(controller(lib, 0, enable_reset=1, u_max=U_FIG1))
    tr = run_step(imm, robot, sc, variant["x0"])
    assert tr.step_completed
    before = lib.nominal_alpha()
    n = 0
    for k in imm.ticks:
        if k["reset"]:
            n += 1
            assert np.abs(end_state(k["alpha"], spec.duration, spec.n_outputs, spec.degree)
                          - end_state(before, spec.duration, spec.n_outputs, spec.degree)).max() < 1e-9
            before = k["alpha"]
    assert n >= 1
    any_ = replay(controller(lib, 2, enable_reset=1, u_max=U_FIG1), imm.events)
    check_same_alpha(imm, any_, 2)
