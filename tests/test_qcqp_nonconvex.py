"""The reset's SQP on nonconvex QCQPs (24) against Ipopt: a biped2d variant with lqr_r = 1, whose
W = sym(M - 2 P_eps G K) is indefinite (eigenvalues -36 to 415; 0.01, the robot's, gives a negative
definite W and an inactive CLF row), so the CLF row's curvature is indefinite where it is active.
codegen refuses such a spec (pipeline.check_lqr: the LQR input must meet the CLF decrease for every
e); the test constructs it anyway, with that check switched off for its own generation. Measured: the
CLF row is active at all 80 instances; with the robots' cap of 15 SQP iterations 71 of 80 stop at the
cap (the convexified Hessian converges slowly there), so the variant's cap is 200: all 80 converge (at
most 42 iterations) and agree with Ipopt to 1.9e-9 relative objective."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from conftest import build_variant, robot_variant
from codegen.pipeline import generate
from codegen.qcqp import lqr
from robot.robot_model import load_robot
from robot.spec import load_spec
from codegen.clf import res_clf
from sim_harness.closed_loop import run_step
from sim_harness.library import CController
from sim_harness.reference import ReferenceController
from robot.scenario import load_scenario
from sim_harness.initial_state import nominal_initial_state

NAME = "biped2dnc"
SQP_ITER = 200


@pytest.fixture(scope="module")
def variant(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("nonconvex")

    def edit(toml):
        toml, n = re.subn(r"\nlqr_r = [0-9.e-]+", "\nlqr_r = 1.0", toml)
        assert n == 1
        return toml.replace("[solver]\n", f"[solver]\nsqp_max_iter = {SQP_ITER}\n", 1)

    folder = robot_variant(tmp, NAME, edit)
    import codegen.pipeline as pipeline

    def generate_unchecked(folder, gen_root):
        # codegen refuses an indefinite W for a real robot (check_lqr): this variant is built to exercise it
        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(pipeline, "check_lqr", lambda robot, lq: None)
            generate(folder, gen_root)

    lib = build_variant(folder, tmp, generate=generate_unchecked)
    robot = load_robot(load_spec(folder))
    return dict(lib=lib, robot=robot, scenario=load_scenario(robot), tmp=tmp)


def test_w_is_indefinite(variant):
    spec = variant["robot"].spec
    clf = res_clf(spec.n_outputs, spec.epsilon, spec.q_weights)
    ev = np.linalg.eigvalsh(lqr(clf, spec.lqr_r).W)
    assert ev.min() < 0 < ev.max()


def test_c_sqp_matches_ipopt_where_the_clf_row_is_nonconvex(variant):
    lib, robot, scenario = variant["lib"], variant["robot"], variant["scenario"]
    u_max = scenario.u_max
    ref = ReferenceController(robot, u_max=u_max)
    x0 = nominal_initial_state(robot, ref.desired, scenario.q_guess) + np.r_[scenario.dq, scenario.dqd]
    tr = run_step(CController(lib, enable_reset=0, u_max=u_max), robot, scenario, x0)
    rng = np.random.default_rng(3)
    idx = rng.choice(len(tr.t), size=80, replace=False)
    ratio = robot.spec.reset_target / robot.spec.omega_star
    counts = {"instances": 0, "clf_active": 0, "agree": 0, "c_not_converged": 0, "ipopt_failed": 0,
              "differ": 0, "max_rel_gap_where_agree": 0.0}
    bad = []
    for i in idx:
        t, x = float(tr.t[i]), tr.x[i]
        target = rng.uniform(0.3, 0.9)
        c = CController(lib, enable_reset=1, omega_star=target / ratio, u_max=u_max)
        a_c, r = c.reset_solve(t, x)
        ref.omega_star, ref.omega_target = target / ratio, target
        q = ref.reset_qcqp(t, x)
        ip = ref.qcqp.solve_ipopt(q)
        counts["instances"] += 1
        counts["max_c_iterations"] = max(counts.get("max_c_iterations", 0), r["iterations"])
        active = ip["success"] and ip["lam_g"][0] > 1e-9
        counts["clf_active"] += int(active)
        if not ip["success"]:
            counts["ipopt_failed"] += 1
            continue
        if r["status"] != 0:
            counts["c_not_converged"] += 1
            key = f"c_status_{r['status']}"
            counts[key] = counts.get(key, 0) + 1
            continue
        viol = float(max(0.0, np.max(q.constraints(np.r_[a_c, r["w"]]))))
        gap = abs(r["objective"] - ip["f"]) / max(abs(ip["f"]), 1e-10)
        if viol > 1e-8:
            bad.append((t, target, viol))
        if gap <= 1e-6:
            counts["agree"] += 1
            counts["max_rel_gap_where_agree"] = max(counts["max_rel_gap_where_agree"], gap)
        else:
            counts["differ"] += 1   # two local solvers on a nonconvex problem: reported, not asserted
    (variant["tmp"] / "sqp_vs_ipopt_nonconvex.json").write_text(json.dumps(counts, indent=1))
    print(counts)
    assert not bad, bad[:3]            # a converged SQP answer is always feasible
    assert counts["clf_active"] >= 10, counts
    assert counts["agree"] >= 0.9 * counts["instances"], counts
