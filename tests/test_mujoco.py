"""The physical plant (MuJoCo) and the naive CLF-QP policy.

The plant: its MJCF comes from the published pin.Model (masses, joints) and
is deterministic; under the welded plant's torques it follows the welded
plant for 50 ms within the soft contact's bound; a standing robot holds
still; a torque that must tip the foot tips it and the run says ``tipped``;
a run's JSON record has every field. The naive policy: at every infeasible
tick mu is the closed form of the CLF QP alone, status 1, u within bounds.
"""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest

from feasctrl_tools.capi import public_header
from sim_harness.closed_loop import run_step
from sim_harness.experiments import perturbed, setup
from sim_harness.library import CController
from sim_harness.mujoco_loop import FAILURES, run_mujoco, run_summary
from sim_harness.mujoco_model import mjcf, published_model
from sim_harness.mujoco_plant import MujocoPlant
from sim_harness.mujoco_timestep import open_loop_vs_welded

S = public_header().codes   # feasctrl.h's status codes by name


@pytest.fixture(scope="module")
def s3d():
    return setup("biped3d")


def standing_state(s):
    """The nominal initial state at rest with the swing foot lifted (hip and knee of the swing leg bent more)."""
    n = s.robot.n
    q = s.x0[:n].copy()
    joints = list(s.robot.spec.joints)
    q[joints.index("leg_left_3_joint")] -= 0.15
    q[joints.index("leg_left_4_joint")] += 0.3
    return np.r_[q, np.zeros(n)]


class Hold:
    """Gravity compensation of the sole-rooted model at q0 plus a joint PD, and an optional extra torque.

    The gains keep kd dt / I below 2 for the lightest link (the foot), or the sampled PD itself oscillates."""

    def __init__(self, robot, q0, extra=None, kp=300.0, kd=8.0):
        self.model, self.data = robot.model, robot.model.createData()
        self.n = robot.n
        self.q0 = np.array(q0, float)
        self.g = pin.computeGeneralizedGravity(self.model, self.data, self.q0).copy()
        self.extra = np.zeros(self.n) if extra is None else np.asarray(extra, float)
        self.kp, self.kd = kp, kd
        self.u_max = robot.u_max

    def step(self, t, x):
        n = self.n
        u = self.g + self.kp * (self.q0 - x[:n]) - self.kd * x[n:] + self.extra
        u = np.clip(u, -self.u_max, self.u_max)
        return u, SimpleNamespace(status=0, width=0.0, reset=0, V=0.0)


def test_mjcf_is_the_published_model_and_deterministic(s3d):
    import mujoco
    robot = s3d.robot
    text = mjcf(robot, robot.u_max)
    assert text == mjcf(robot, robot.u_max)
    m = mujoco.MjModel.from_xml_string(text)
    pub = published_model(robot)
    assert m.nq == 7 + robot.n and m.nu == robot.n          # free joint + the controlled joints
    assert abs(m.body_mass.sum() - sum(I.mass for I in pub.inertias)) < 1e-9
    for name, um in zip(robot.spec.joints, robot.u_max):
        assert np.allclose(m.actuator(name).ctrlrange, [-um, um])
        j = pub.getJointId(name)
        assert np.allclose(m.jnt_range[m.joint(name).id],
                           [pub.lowerPositionLimit[pub.joints[j].idx_q], pub.upperPositionLimit[pub.joints[j].idx_q]])
    assert m.geom("right_sole_link").friction[0] == robot.spec.contact.friction


def test_mujoco_follows_the_welded_plant_for_50_ms():
    """Same torques (the welded closed loop's, roomy bounds) for 50 ms: joints within 3e-3 rad.

    Measured 1.1e-3 rad (biped3d, 0.5 ms, solref 5 ms; python -m sim_harness.mujoco_timestep): the
    soft contact lets the stance sole sink 0.15 mm and rock; MuJoCo's default contact (20 ms) gives 7e-3."""
    r = open_loop_vs_welded("biped3d")
    assert r["ticks"] >= 50
    assert r["max_u_ratio"] < 0.9          # a roomy step: no torque at its bound
    assert r["max_dq"] < 3e-3, r
    assert r["max_sink"] < 1e-3, r


def test_standing_robot_holds_still(s3d):
    """The nominal single-support state at rest, gravity compensation + joint PD: 1 s without a failure."""
    robot = s3d.robot
    n = robot.n
    x0 = standing_state(s3d)
    r = run_mujoco(Hold(robot, x0[:n]), robot, x0, 1, u_max=robot.u_max, control_dt=1e-3, touchdown_after=0.99,
                   t_max=1.0)
    assert r.failure == "t_max"              # the step clock ran out: nothing else happened
    tk = r.ticks
    assert tk["t"][-1] >= 0.999
    assert np.max(np.abs(tk["x"][:, :n] - x0[:n])) < 5e-3      # measured 9e-4 rad
    assert np.max(np.abs(tk["x"][:, n:])) < 0.1                   # measured 0.07 rad/s, settling into the contact
    assert np.max(tk["stance_slip"]) < 1e-3 and np.max(tk["stance_tilt_deg"]) < 0.5
    assert np.max(np.abs(tk["root_height"] - tk["root_height"][0])) < 2e-3


def test_a_torque_that_must_tip_the_foot_tips_it(s3d):
    """150 N m on the stance ankle pitch: the sole's ZMP cannot carry it (~90 N m at most), the foot rolls."""
    robot = s3d.robot
    n = robot.n
    x0 = standing_state(s3d)
    extra = np.zeros(n)
    extra[robot.spec.joints.index("leg_right_5_joint")] = -150.0
    r = run_mujoco(Hold(robot, x0[:n], extra=extra), robot, x0, 1, u_max=robot.u_max, control_dt=1e-3,
                   touchdown_after=0.99, t_max=1.0)
    assert r.failure == "tipped", (r.failure, r.detail)
    assert r.t_failure < 0.5
    # and the same state without the extra torque does not (the test can tell them apart)
    held = run_mujoco(Hold(robot, x0[:n]), robot, x0, 1, u_max=robot.u_max, control_dt=1e-3,
                      touchdown_after=0.99, t_max=r.t_failure + 0.05)
    assert held.failure == "t_max"


def test_run_record_has_every_field(s3d):
    ctrl = CController(s3d.lib, enable_reset=1, u_max=s3d.scenario.u_max)
    r = run_mujoco(ctrl, s3d.robot, s3d.x0, 1, u_max=s3d.scenario.u_max, control_dt=1e-3, touchdown_after=0.5,
                   t_max=0.05)
    rec = run_summary(r, "hybrid", "step")
    assert rec["controller"] == "hybrid" and rec["experiment"] == "step"
    assert rec["completed"] is False and rec["failure"] == "t_max" and rec["t_failure"] == pytest.approx(0.051)
    assert rec["steps_completed"] == 0 and rec["ticks"] == 51
    for key in ("max_V", "rms_tracking_error", "max_torque_rate", "min_zmp_margin", "max_friction_ratio",
                "min_width"):
        assert isinstance(rec[key], float) and np.isfinite(rec[key]), key
    assert isinstance(rec["resets"], int)
    assert 0 < rec["min_zmp_margin"] < 0.2 and 0 <= rec["max_friction_ratio"] < s3d.robot.spec.contact.friction + 1e-6
    assert rec["rms_tracking_error"] < 0.05 and rec["max_V"] < 1.0
    tk = r.ticks
    assert tk["zmp"].shape == (51, 2) and np.all(tk["normal_force"] > 0)


def test_plant_places_the_stance_sole_flat_at_rest(s3d):
    from sim_harness.mujoco_plant import SEAT_DEPTH
    plant = MujocoPlant(s3d.robot, s3d.robot.u_max)
    plant.place(s3d.x0)
    p, R = plant.site_pose("right_sole_link")
    assert np.allclose(p, [0, 0, -SEAT_DEPTH], atol=1e-12) and np.allclose(R, np.eye(3), atol=1e-12)
    assert np.array_equal(plant.measure(), s3d.x0)


def test_every_perturbed_start_is_seated_on_the_sole():
    """At z = 0 exactly the sign of the pose's rounding decided whether MuJoCo saw the stance sole's contacts on
    the first step (biped3d, states x0 + 1e-6 N(0, I): 4 contacts or none, about half each way); seated
    SEAT_DEPTH below, every start has the same contacts, each below the ground."""
    for name in ("biped3d", "biped2d_flat"):
        s = setup(name)
        plant = MujocoPlant(s.robot, s.robot.u_max)
        counts = set()
        for si in perturbed(s, 12, 1e-6, seed=3):
            plant.place(si.x0)
            counts.add(plant.d.ncon)
            assert max(plant.d.contact[k].dist for k in range(plant.d.ncon)) < -0.5e-9, name
        assert len(counts) == 1 and counts.pop() >= 4, (name, counts)


# -- the naive policy (C library) ---------------------------------------------------------------------

def test_naive_policy_is_the_clf_qp_alone_clipped():
    """Fig. 1's tight bounds (biped2d): at every infeasible tick mu = 0 or a b / |a|^2 of the CLF row."""
    s = setup("biped2d")
    u_max = s.scenario.u_max
    ctrl = CController(s.lib, enable_reset=0, u_max=u_max, infeasible_policy="naive")
    checked = []

    def check(t, x, u, info):
        if info.status != S.WARN_QP_INFEASIBLE:
            return
        A, b, _ = ctrl.last_qp()
        a, bc = A[0], b[0]
        mu = np.zeros_like(a) if bc >= 0 else a * bc / (a @ a)
        assert np.allclose(info.mu, mu, rtol=1e-12, atol=1e-12 * (1 + np.abs(mu).max()))
        assert np.all(np.abs(u) <= u_max * (1 + 1e-12))
        checked.append(np.any(np.isclose(np.abs(u), u_max)))

    tr = run_step(ctrl, s.robot, s.scenario, s.x0, on_tick=check)
    assert len(checked) >= 3, "the scenario must reach infeasible ticks"
    assert any(checked), "some naive tick must be clipped at a bound"
    relaxed, _ = run_step_relaxed(s, u_max)
    assert not np.allclose(relaxed.u[: len(tr.u)], tr.u[: len(relaxed.u)])   # the policies differ


def run_step_relaxed(s, u_max):
    ctrl = CController(s.lib, enable_reset=0, u_max=u_max)
    return run_step(ctrl, s.robot, s.scenario, s.x0), ctrl


def test_bad_infeasible_policy_is_refused():
    s = setup("biped2d")
    for bad in (2, -1):
        with pytest.raises(ValueError, match="-4"):
            CController(s.lib, infeasible_policy=bad)
    CController(s.lib, infeasible_policy=1)


# -- walking on the plant -----------------------------------------------------------------------------

@pytest.mark.parametrize("robot", ["biped3d", "biped2d_flat"])
def test_walks_three_steps_with_the_leg_swap(robot):
    """Three steps on flat ground, the robot's own bounds: every touchdown sensed, the encoders relabelled on
    the other leg's steps, no failure; the footfalls advance (forwards, and alternate sideways on biped3d)."""
    from sim_harness.walk_demo import Gait
    s = setup(robot)
    g = Gait(s)
    ctrl = g.controller(0)
    r = run_mujoco(ctrl, s.robot, g.x0, 3, u_max=g.u_max, control_dt=s.scenario.control_dt,
                   touchdown_after=s.scenario.touchdown_after)
    assert r.failure is None and r.completed, (r.failure, r.detail)
    assert len(r.touchdowns) == 3 and np.all(np.diff(r.touchdowns) > 0.5 * s.robot.spec.duration)
    x = [f[0] for f in r.footfalls]
    assert x[0] > 0.1 and np.all(np.diff(x) > 0.1)
    if robot == "biped3d":
        y = [f[1] for f in r.footfalls]
        assert y[0] > 0.1 and y[1] < 0.05 and y[2] > 0.1      # left, right, left
    assert set(np.unique(r.ticks["step"])) == {0, 1, 2}
    rmax = s.robot.spec.solver.torque_rate_max
    if rmax > 0:      # the slew-rate rows hold within steps and, relabelled by begin_step, across touchdowns
        assert np.max(r.ticks["torque_rate"]) <= rmax + 1e-9


def test_biped3d_step_on_mujoco_within_the_torque_rate(s3d):
    """The Figs. 2-3 step (90 N m, the swing ankle 10 N m) on MuJoCo, hybrid, from x0 and from x0 + 1e-9 N(0, I):
    the torque stays within 0.1 u_max per tick (2.0 before the slew-rate rows) on every tick, reset ticks
    included, and the run gets past 0.45 s. Not asserted: that it lands. Measured (3 runs 1e-9 apart): from x0
    no guard fires and it diverges at 0.505 s as relaxed does; from the two perturbed states it lands with one
    reset; the figs branch measured 2 landings in 4 runs 1e-6 apart (diverged at 0.493 s otherwise)."""
    um = s3d.scenario.u_max
    for k, s in enumerate(perturbed(s3d, 2, 1e-9, seed=5)):
        ctrl = CController(s.lib, enable_reset=1, u_max=um)
        r = run_mujoco(ctrl, s.robot, s.x0, 1, u_max=um, control_dt=s.scenario.control_dt,
                       touchdown_after=s.scenario.touchdown_after)
        assert r.completed or r.t_failure > 0.45, (k, r.failure, r.t_failure, r.detail)
        assert np.max(r.ticks["torque_rate"]) <= 0.1 + 1e-9, k


def test_biped2d_runs_on_its_footed_stand_in():
    from sim_harness.mujoco_demo import plant_robot
    assert plant_robot("biped2d") == "biped2d_flat"
    assert plant_robot("biped3d") == "biped3d"


def test_demo_closing_line_names_the_folder_and_counts_what_it_wrote(tmp_path):
    from sim_harness.mujoco_demo import written_line
    names = ["step-naive.json", "step-hybrid.json", "summary.json", "step_overview.png", "step_torques.png", "walk.gif"]
    line = written_line(tmp_path, [str(tmp_path / n) for n in names])
    assert line.startswith(f"wrote {tmp_path}/: ") and "\n" not in line
    assert "2 runs" in line and "summary.json" in line and "2 plots" in line and line.endswith("walk.gif")


def test_demo_runs_a_diverged_run_on_to_its_physical_outcome(tmp_path):
    """make demo's MuJoCo job: a run the tracking bound stopped (diverged) is run again with count_diverged=False,
    and its physical outcome is in its JSON and the table (biped3d's Figs. 2-3 step with its setting since
    2026-12-21: naive diverges at ~0.53 s and, run on, lands; relaxed and hybrid complete). The step's guard is
    also run from three starts 1e-6 away (sim_harness.repro): the first reset at 0.152 s in all four."""
    from sim_harness.mujoco_demo import physically, run, table
    summary = run("biped3d", None, tmp_path, animation=False, experiments=("step",))
    runs = summary["runs"]["step"]
    assert any(r["failure"] == "diverged" for r in runs.values()), {k: r["failure"] for k, r in runs.items()}
    for label, r in runs.items():
        if r["failure"] == "diverged":
            p = r["physically"]
            assert p["failure"] != "diverged" and (p["completed"] or p["failure"] in FAILURES), (label, p)
            saved = json.loads((tmp_path / f"step-{label}.json").read_text())
            assert saved["physically"] == p
        else:
            assert "physically" not in r
    lines = table(summary).splitlines()
    assert lines[0].rstrip().endswith("past diverged")
    for label, r in runs.items():
        line = next(ln for ln in lines[1:] if ln.split()[1] == label)
        p = r.get("physically")
        want = "-" if p is None else (f"completed {p['steps_completed']}/1" if p["completed"] else f"{p['failure']} @ ")
        assert physically(r).startswith(want) and line.rstrip().endswith(physically(r).rstrip()), (label, line)
    rep = summary["step_guard_reproducibility"]
    assert rep["plant"] == "mujoco" and rep["runs"] == 4 and all(rep["completed"]) and rep["reproducible"], rep
    assert json.loads((tmp_path / "summary.json").read_text())["step_guard_reproducibility"] == rep
