"""The robot's configuration as numbers: what feasctrl_robot*.h and feasctrl_<robot>_data.c hold.

Derivation, not emission: the contact rows, the reset's target ratio, the
state sanity bounds and the scalar constants are computed here into a
records.RobotConstants; emit_robot.py only renders that record.
"""

from __future__ import annotations

import numpy as np

from .clf import ResClf
from .records import RobotConstants
from robot.contact import contact_rows
from robot.robot_model import RobotModel
from robot.trajectory import placement_constants, step_end_basis


def state_abs_max(robot: RobotModel) -> np.ndarray:
    """Bounds beyond which a measured state is refused as absurd (not a gait limit).

    |q_i| <= max(|lower_i|, |upper_i|) + pi; |qdot_i| <= 10 x the URDF velocity limit
    (1000 rad/s where the URDF gives none).
    """
    m = robot.model
    qmax = np.maximum(np.abs(m.lowerPositionLimit), np.abs(m.upperPositionLimit))
    qmax = np.where(np.isfinite(qmax), qmax, 1e3) + np.pi
    vlim = np.array(m.velocityLimit, dtype=float)
    vmax = np.where(np.isfinite(vlim) & (vlim > 0), 10.0 * vlim, 1e3)
    return np.r_[qmax, vmax]


def robot_constants(robot: RobotModel, clf: ResClf, alpha_nominal: np.ndarray,
                    x_nominal: np.ndarray) -> RobotConstants:
    spec = robot.spec
    sol = spec.solver
    C = d = None
    if spec.contact is not None:
        C, d = contact_rows(spec.contact)
    relabel = np.array(spec.walking.relabel) if spec.walking is not None else None
    return RobotConstants(
        name=spec.name, n=robot.n, m=spec.n_outputs, degree=spec.degree,
        nalpha=spec.n_outputs * (spec.degree + 1), nzmp=spec.nzmp,
        u_max=np.asarray(robot.u_max), alpha_nominal=np.asarray(alpha_nominal), x_nominal=np.asarray(x_nominal),
        x_abs_max=(state_abs_max(robot) if robot.mirrored is None
                   else np.maximum(state_abs_max(robot), state_abs_max(robot.mirrored))), contact_C=C, contact_d=d, relabel=relabel,
        c3_over_eps=clf.c3 / clf.epsilon, omega_star=spec.omega_star, duration=spec.duration, t_max=spec.t_max,
        width_normalized=spec.width_mode == "normalized", v_floor=spec.v_floor,
        relax_weight=sol.relax_weight, contact_relax_weight=sol.contact_relax_weight,
        torque_rate_weight=sol.torque_rate_weight, torque_rate_onset=sol.torque_rate_onset,
        torque_rate_full=sol.torque_rate_full, torque_rate_max=sol.torque_rate_max,
        qp_warm_active_set=bool(sol.qp_warm_active_set), lp_max_iter=sol.lp_max_iter,
        reset_target_ratio=spec.reset_target / spec.omega_star if spec.omega_star > 0 else 1.0,
        sqp_iter_cap=sol.sqp_max_iter, reset_budget=sol.reset_budget, free_input=spec.reset_input == "free", sqp_tol=sol.sqp_tol,
        reset_step_end_max=spec.reset_step_end_max,
        reset_keep_basis=step_end_basis(spec.duration, spec.degree) if spec.reset_keep == "step_end" else None,
        stance_models=1 if robot.mirrored is None else 2, placement=placement_constants(spec),
        rate_guard_until=spec.rate_guard_until, rate_guard_omega=spec.rate_guard_omega,
        clf_soft_gain=sol.clf_soft_gain, clf_feedback=sol.clf_feedback_gain / (2.0 * spec.epsilon))
