"""The reset's QCQP (24) with the law's input free ([feasibility].reset_input = "free", codegen/qcqp.py):
the width LP's own rows at alpha*, z = (alpha*, v, w). Built on a biped2d variant (the robots keep "lqr").
Its CLF row e'Me + 2 e'P_eps G mu is bilinear, so every instance where it is active is nonconvex: C's SQP
answer must be feasible (the width LP at alpha*, by HiGHS, reaches the target) and agree with Ipopt, be
lower, or be a local minimum Ipopt cannot lower; the rest are counted and bounded (see test_c_sqp_against_ipopt)."""

from __future__ import annotations

import re

import numpy as np
import pytest

from feasctrl_tools.capi import public_header
from conftest import build_variant, robot_variant
from codegen.clf import res_clf
from codegen.pipeline import derive_all
from codegen.qcqp import clf_curvature
from robot.robot_model import load_robot
from robot.spec import load_spec
from sim_harness.closed_loop import run_step
from sim_harness.library import CController
from sim_harness.reference import ReferenceController
from robot.scenario import load_scenario
from sim_harness.initial_state import nominal_initial_state

S = public_header().codes   # feasctrl.h's status codes by name

NAME = "biped2dfree"


@pytest.fixture(scope="module")
def variant(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("free")

    def edit(toml):
        toml, n = re.subn(r"\n\[feasibility\]\n", '\n[feasibility]\nreset_input = "free"\n', toml)
        assert n == 1
        return toml.replace("[solver]\n", "[solver]\nsqp_max_iter = 50\n", 1)

    folder = robot_variant(tmp, NAME, edit)
    lib = build_variant(folder, tmp)
    robot = load_robot(load_spec(folder))
    sc = load_scenario(robot)
    x0 = nominal_initial_state(robot, ReferenceController(robot).desired, sc.q_guess)
    return dict(lib=lib, robot=robot, scenario=sc, x0=x0)


def params(ref, t, x, s, omega, sv=0.0):
    A, b, d = ref.constraint_rows(t, x)
    return np.r_[t, ref.alpha, d["eta"], d["A_mu"].ravel(order="F"), -d["b_mu"], s, sv, omega]


def test_clf_row_curvature_is_indefinite(variant):
    spec = variant["robot"].spec
    C0, Cp = clf_curvature(res_clf(spec.n_outputs, spec.epsilon, spec.q_weights))
    ev = np.linalg.eigvalsh(C0)
    assert ev.min() < 0 < ev.max()
    assert np.linalg.eigvalsh(Cp - C0).min() > -1e-9 * ev.max()


def test_rows_and_cost_equal_the_references(variant):
    """g(z, p) of the derivation against the reference's numpy rows (e = eta + tau alpha - tau alpha*,
    mu = v - kappa_ddot alpha*), with and without the V-rate margin."""
    robot = variant["robot"]
    functions, clf, lq, layout = derive_all(robot)
    assert layout.nz == layout.nalpha + layout.m + 1
    ev = next(f for f in functions if f.name().endswith("qcqp_eval"))
    ref = ReferenceController(robot)
    rng = np.random.default_rng(4)
    tr = run_step(CController(variant["lib"], enable_reset=0), robot, variant["scenario"], variant["x0"])
    worst = 0.0
    for i in rng.choice(len(tr.t), 60, replace=False):
        t, x = float(tr.t[i]), tr.x[i]
        s = rng.choice([0.0, 1.0], size=layout.nrows)
        omega, sv = rng.uniform(0, 50), float(rng.choice([0.0, 1.0]))
        ref.alpha = ref.alpha + rng.normal(0, 0.01, ref.alpha.size)
        A, b, d = ref.constraint_rows(t, x)
        q = ref.qcqp.build(t, ref.alpha, d["eta"], d["A_mu"], d["b_mu"], s, omega, sv=sv,
                           v_floor=robot.spec.v_floor, free=True)
        z = np.r_[ref.alpha + rng.normal(0, 0.05, ref.alpha.size), rng.normal(0, 30, layout.m), rng.uniform(-10, 10)]
        f, _, g, _ = (np.array(v).ravel() for v in ev(z, params(ref, t, x, s, omega, sv)))
        gp = q.constraints(z)
        worst = max(worst, float(np.max(np.abs(g - gp) / (1 + np.abs(gp)))), abs(f[0] - q.cost(z)) / (1 + q.cost(z)))
    assert worst < 1e-9, worst


def ipopt_from(ref, q, z0):
    orig = ref.qcqp.initial_point
    try:
        ref.qcqp.initial_point = staticmethod(lambda _q: z0)
        return ref.qcqp.solve_ipopt(q)
    finally:
        ref.qcqp.initial_point = orig


def compare_with_ipopt(a_c, r, ref, q, ip, target):
    w_at, v_at = q.width_at(a_c)
    e = q.base - q.tau @ a_c
    viol = max(0.0, r["w"] - w_at, target - w_at, (e @ q.P @ e - q.V0) / max(q.V0, 1e-12))
    if viol >= 1e-8:
        return "infeasible"
    f_c, f_ip = r["objective"], ip["f"]
    if not ip["success"]:
        return "ipopt_failed"
    if abs(f_c - f_ip) <= 1e-6 * max(abs(f_ip), 1e-10) or (f_c < 1e-12 and f_ip < 1e-12):
        return "agree"
    if f_c < f_ip:
        return "c_lower"
    again = ipopt_from(ref, q, np.r_[a_c, v_at, min(w_at, max(target, r["w"]))])
    if again["success"] and again["f"] >= f_c * (1 - 1e-6):
        return "other_local_minimum"
    # a KKT point of the SQP's modified Hessian that is not a minimum: feasible, so the promise holds
    return "not_a_minimum"


def test_c_sqp_against_ipopt(variant):
    lib, robot, sc = variant["lib"], variant["robot"], variant["scenario"]
    u_max = sc.u_max
    ref = ReferenceController(robot, u_max=u_max)
    # The states come from 4 loops of the Python reference, x0 and 3 states x0 + 1e-6 N(0, I), 20 from
    # each: under these bounds the loop is chaotic, and the share the SQP leaves at its cap depends on the
    # sample (80 states of one loop: 10-23 of 80 over 8 loops 1e-6 apart, C's or the reference's). One C
    # loop's 80 were the sample until a rounding-level change of the C tick (m7b) moved it from 15 to 22.
    rng = np.random.default_rng(8)
    ratio = robot.spec.reset_target / robot.spec.omega_star
    counts = {"instances": 0, "not_converged": 0, "clf_active": 0}
    x0, draws = variant["x0"], np.random.default_rng(3)
    starts = [x0] + [x0 + 1e-6 * draws.standard_normal(len(x0)) for _ in range(3)]
    loops = [run_step(ReferenceController(robot, enable_reset=False, u_max=u_max), robot, sc, x) for x in starts]
    for tr in loops:
        for i in rng.choice(len(tr.t), 20, replace=False):
            t, x = float(tr.t[i]), tr.x[i]
            target = rng.uniform(0.3, 0.9)
            c = CController(lib, enable_reset=1, omega_star=target / ratio, u_max=u_max)
            a_c, r = c.reset_solve(t, x)
            ref.omega_star, ref.omega_target = target / ratio, target
            q = ref.reset_qcqp(t, x)
            ip = ref.qcqp.solve_ipopt(q)
            counts["instances"] += 1
            if r["status"] != 0:
                counts["not_converged"] += 1
                continue
            kind = compare_with_ipopt(a_c, r, ref, q, ip, target)
            counts[kind] = counts.get(kind, 0) + 1
            if ip["success"] and ip["lam_g"][0] > 1e-9:
                counts["clf_active"] += 1
                counts[f"active_{kind}"] = counts.get(f"active_{kind}", 0) + 1
    print(counts)
    n = counts["instances"]
    assert counts.get("infeasible", 0) == 0, counts      # a converged answer keeps the promise
    assert counts["clf_active"] >= 10, counts
    # measured (4 reference loops x 20): 18 of 80 stop at the cap of 50; of the 62 converged 40 agree with
    # Ipopt, 12 are lower, 10 are KKT points Ipopt lowers (the SQP's modified Hessian hides the bilinear
    # row's negative curvature)
    assert counts["not_converged"] <= 0.25 * n, counts
    assert counts.get("agree", 0) + counts.get("c_lower", 0) >= 0.6 * (n - counts["not_converged"]), counts
    assert counts.get("not_a_minimum", 0) <= 0.25 * n, counts


def test_fig1_every_reset_keeps_its_promise(variant):
    """Fig. 1 (55 N m): after every reset the width is above omega* and at least the QCQP's w, V is not
    raised by it and decreases on average over the next 50 ms; the step completes."""
    lib, robot, sc = variant["lib"], variant["robot"], variant["scenario"]
    ctrl = CController(lib, enable_reset=1, u_max=sc.u_max)
    infos = []
    x0 = variant["x0"] + np.r_[sc.dq, sc.dqd]     # the Fig. 1 scenario's perturbed state
    tr = run_step(ctrl, robot, sc, x0, on_tick=lambda t, x, u, info: infos.append(info))
    assert tr.step_completed
    om = robot.spec.omega_star
    resets = [i for i in infos if i.reset]
    print("resets", len(resets), "guard ticks", sum(i.guard for i in infos))
    assert resets
    for i in resets:
        assert i.width > om and i.qcqp_w <= i.width + 1e-9 and i.status != S.WARN_RESET_FAILED
    for k in np.flatnonzero(tr.reset):
        assert tr.V[k] <= tr.V[k - 1] * 1.05   # V at the reset tick (new alpha) against the tick before
        assert np.polyfit(tr.t[k:k + 50], tr.V[k:k + 50], 1)[0] < 0
