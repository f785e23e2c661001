"""The feasible-parameter QCQP (24): the derived rows against the paper's H, k, d, A, b; the C SQP against Ipopt."""

from __future__ import annotations

import json
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from codegen.pipeline import derive_all
from codegen.qcqp import qcqp_expressions
from robot.trajectory import desired_outputs
from conftest import random_states
from sim_harness.closed_loop import run_step
from sim_harness.library import CController
from sim_harness.reference import ReferenceController, omega_target

ROOT = Path(__file__).resolve().parent.parent
U_FIG1 = np.full(5, 55.0)


@pytest.fixture(scope="module")
def derived(robot2d):
    return derive_all(robot2d)


def params(ref: ReferenceController, t, x, s, omega, sv=0.0):
    """The QCQP's parameter vector p (codegen/qcqp.py: QcqpLayout.p_parts) from the reference's pin numerics."""
    A, b, d = ref.constraint_rows(t, x)
    # The input rows (18) in v = mu + yddot^d: A_mu v - b_mu <= 0, i.e. R = A_mu, r = -b_mu.
    return np.r_[t, ref.alpha, d["eta"], d["A_mu"].ravel(order="F"), -d["b_mu"], s, sv, omega]


def test_rows_and_cost_equal_the_papers_formulas(robot2d, derived, x0_2d):
    """g(z, p) from the derivation equals the paper's alpha*'H alpha* + k'alpha* + d, A alpha* + b (and the cost),
    with the normalised width's CLF margin ((c3/eps) ((V(e) + V_f) w - V_f), sv = 1) or without it (sv = 0)."""
    functions, clf, lq, layout = derived
    ev = next(f for f in functions if f.name().endswith("qcqp_eval"))
    ref = ReferenceController(robot2d)
    rng = np.random.default_rng(4)
    worst = 0.0
    for t, x in random_states(robot2d, x0_2d, 120, seed=31):
        s = rng.choice([0.0, 1.0], size=layout.nrows)
        omega = rng.uniform(0, 50)
        sv = float(rng.choice([0.0, 1.0]))
        ref.alpha = ref.alpha + rng.normal(0, 0.01, ref.alpha.size)
        A, b, d = ref.constraint_rows(t, x)
        q = ref.qcqp.build(t, ref.alpha, d["eta"], d["A_mu"], d["b_mu"], s, omega, sv=sv,
                           v_floor=robot2d.spec.v_floor)
        z = np.r_[ref.alpha + rng.normal(0, 0.05, ref.alpha.size), rng.uniform(-10, 10)]
        f, _, g, _ = (np.array(v).ravel() for v in ev(z, params(ref, t, x, s, omega, sv)))
        g_paper = q.constraints(z)
        scale = 1 + np.abs(g_paper)
        worst = max(worst, float(np.max(np.abs(g - g_paper) / scale)), abs(f[0] - q.cost(z)) / (1 + abs(q.cost(z))))
    assert worst < 1e-9, worst


def test_the_papers_tau_is_the_desired_outputs_jacobian(robot2d):
    """e(alpha*) = eta(alpha) - tau (alpha* - alpha) holds with tau = d(y^d, ydot^d)/d alpha = -d eta/d alpha."""
    spec = robot2d.spec
    m, k = spec.n_outputs, spec.degree + 1
    t = ca.SX.sym("t")
    a = ca.SX.sym("a", m * k)
    yd, ydd, _ = desired_outputs(t, a, m, spec.degree)
    tau = ca.Function("tau", [t, a], [ca.jacobian(ca.vertcat(yd, ydd), a)])
    from sim_harness.reference_qcqp import desired_jacobians
    for tt in (0.0, 0.13, 0.4):
        B, Bd, _ = desired_jacobians(tt, m, spec.degree)
        assert np.allclose(np.array(tau(tt, np.zeros(m * k))), np.vstack([B, Bd]))


def test_cost_is_rank_deficient_without_the_regulariser(robot2d, derived):
    functions, clf, lq, layout = derived
    z, p, f, g, e, Tm, *_ = qcqp_expressions(layout, clf, lq, robot2d.spec.duration, robot2d.spec.degree, 0.0)
    H0 = ca.Function("H0", [z, p], [ca.hessian(f, z)[0]])
    z1, p1, f1, *_ = qcqp_expressions(layout, clf, lq, robot2d.spec.duration, robot2d.spec.degree,
                                      robot2d.spec.reset_regularization)
    H1 = ca.Function("H1", [z1, p1], [ca.hessian(f1, z1)[0]])
    pn = np.zeros(layout.np)
    for t in (0.0, 0.2, 0.39):
        pn[0] = t
        A0 = np.array(H0(np.zeros(layout.nz), pn))[:-1, :-1]
        A1 = np.array(H1(np.zeros(layout.nz), pn))[:-1, :-1]
        assert np.linalg.matrix_rank(A0, tol=1e-9 * np.max(np.abs(A0))) == 2 * layout.m
        assert np.min(np.linalg.eigvalsh(A1)) > 0


def sample_instances(lib, robot, scenario, x0, count):
    """(t, x, alpha, omega_target) along closed-loop steps, with targets that make the reset work."""
    ref = ReferenceController(robot, u_max=U_FIG1)
    states = []
    for u_max, dx in ((U_FIG1, 0.0), (None, 0.01)):
        c = CController(lib, enable_reset=0, u_max=u_max)
        tr = run_step(c, robot, scenario, x0 + dx)
        states += list(zip(tr.t, tr.x))
    rng = np.random.default_rng(8)
    idx = rng.choice(len(states), size=count, replace=False)
    target = omega_target(robot.spec, robot.spec.omega_star)
    # U(0.5, 1.25): the normalised width is at most 1, and 1.25 omega_target (0.94) stays below it
    return [(states[i][0], states[i][1], target * rng.uniform(0.5, 1.25)) for i in idx], ref


def test_c_sqp_matches_ipopt(lib2d, robot2d, scenario2d, x0_2d):
    instances, ref = sample_instances(lib2d, robot2d, scenario2d, x0_2d, 220)
    ratio = robot2d.spec.reset_target / robot2d.spec.omega_star
    counts = {"instances": 0, "converged_and_agree": 0, "not_converged": 0, "trivial": 0,
              "ipopt_failed": 0, "max_rel_objective_gap": 0.0, "max_violation": 0.0}
    bad = []
    for t, x, target in instances:
        c = CController(lib2d, enable_reset=1, omega_star=target / ratio, u_max=U_FIG1)
        a_c, r = c.reset_solve(t, x)
        ref.omega_star, ref.omega_target = target / ratio, target
        q = ref.reset_qcqp(t, x)
        ip = ref.qcqp.solve_ipopt(q)
        counts["instances"] += 1
        if not ip["success"]:
            counts["ipopt_failed"] += 1
        if r["status"] != 0:
            counts["not_converged"] += 1
            continue
        f_ip = ip["f"]
        gap = abs(r["objective"] - f_ip) / max(abs(f_ip), 1e-10)
        viol = float(max(0.0, np.max(q.constraints(np.r_[a_c, r["w"]]))))
        if f_ip < 1e-12 and r["objective"] < 1e-12:
            counts["trivial"] += 1
            gap = 0.0
        counts["max_violation"] = max(counts["max_violation"], viol)
        if ip["success"]:
            counts["max_rel_objective_gap"] = max(counts["max_rel_objective_gap"], gap)
        if ip["success"] and gap <= 1e-6 and viol < 1e-8:
            counts["converged_and_agree"] += 1
        elif ip["success"] or viol >= 1e-8:
            bad.append((t, target, r, ip["f"], ip["status"], gap, viol))
    out = ROOT / "build" / "biped2d" / "sqp_vs_ipopt.json"
    out.write_text(json.dumps(counts, indent=1))
    print(counts)
    assert not bad, bad[:3]
    assert counts["instances"] >= 200
    assert counts["converged_and_agree"] >= 0.9 * counts["instances"], counts
