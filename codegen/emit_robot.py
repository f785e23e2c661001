"""Emit the robot's configuration: dimensions, constants and the generic names the runtime uses.

Three files:

* ``feasctrl_robot_dims.h``: dimensions only (also read by the cffi cdef);
* ``feasctrl_robot.h``: the generated functions and solver workspaces under
  the generic ``FEASCTRL_GEN_*`` names, scalar constants as macros;
* ``feasctrl_<robot>_data.c``: the constant tables (torque bounds, nominal
  alpha and state, state sanity bounds), all ``const``.
"""

from __future__ import annotations

import math

import numpy as np

from .clf import ResClf
from robot.contact import contact_rows
from .emit_osqp import EmittedQp
from .qcqp import QcqpLayout
from robot.robot_model import RobotModel


def c_real(x: float) -> str:
    """A feasctrl_real literal that round-trips the double exactly."""
    if not math.isfinite(x):
        raise ValueError(f"non-finite constant {x}")
    return f"((feasctrl_real){float(x)!r})"


def c_table(name: str, values) -> str:
    vals = ",\n  ".join(repr(float(v)) for v in np.ravel(values))
    return f"const feasctrl_real {name}[{np.size(values)}] = {{\n  {vals}\n}};"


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


def emit_robot_files(robot: RobotModel, banner: str, work_sizes: dict, alpha_nominal: np.ndarray,
                     qps: dict[str, EmittedQp], clf: ResClf, layout: QcqpLayout,
                     x_nominal: np.ndarray) -> dict[str, str]:
    spec = robot.spec
    name = spec.name
    n, m = robot.n, spec.n_outputs
    nalpha = m * (spec.degree + 1)
    pre = f"feasctrl_{name}"
    nzmp = layout.nzmp
    qp, sq = qps["tick"], qps["sqp"]
    contact_tables, contact_decl = "", ""
    if spec.contact is not None:
        C, d = contact_rows(spec.contact)
        contact_tables = (f"\n/* The contact rows C w <= d on the sole wrench w = (f, n) (robot/contact.py), C row-major. */\n"
                          f"{c_table(f'{pre}_zmp_C', C)}\n{c_table(f'{pre}_zmp_d', d)}\n")
        contact_decl = (f"extern const feasctrl_real {pre}_zmp_C[FEASCTRL_NZMP * 6];\n"
                        f"extern const feasctrl_real {pre}_zmp_d[FEASCTRL_NZMP];\n"
                        f"#define FEASCTRL_ZMP_C {pre}_zmp_C\n#define FEASCTRL_ZMP_D {pre}_zmp_d\n")
    ratio = spec.reset_target / spec.omega_star if spec.omega_star > 0 else 1.0
    relabel_table, relabel_decl = "", "#define FEASCTRL_HAS_RELABEL 0\n"
    if spec.walking is not None:
        relabel_table = (f"\n/* The leg swap x+ = (R q, R qdot) of [walking] (robot/relabel.py), R row-major. */\n"
                         f"{c_table(f'{pre}_relabel', np.array(spec.walking.relabel))}\n")
        relabel_decl = (f"extern const feasctrl_real {pre}_relabel[FEASCTRL_NQ * FEASCTRL_NQ];\n"
                        f"#define FEASCTRL_HAS_RELABEL 1\n#define FEASCTRL_RELABEL {pre}_relabel\n")

    dims = f"""{banner}
#ifndef FEASCTRL_ROBOT_DIMS_H
#define FEASCTRL_ROBOT_DIMS_H

#define FEASCTRL_ROBOT_NAME "{name}"
#define FEASCTRL_NQ {n}            /* joints; x = (q, qdot) in the URDF's joint order */
#define FEASCTRL_NX {2 * n}
#define FEASCTRL_NU {n}            /* actuated joints */
#define FEASCTRL_NY {m}            /* outputs y = y^a(q) - y^d(t, alpha), (14) */
#define FEASCTRL_NETA {2 * m}      /* eta = (y, ydot) */
#define FEASCTRL_DEGREE {spec.degree}         /* of the polynomials y^d, (35) */
#define FEASCTRL_NALPHA {nalpha}
#define FEASCTRL_NZMP {nzmp}            /* input rows beyond the torque bounds */
#define FEASCTRL_NIN (2 * FEASCTRL_NU + FEASCTRL_NZMP)        /* input rows (18): torque, ZMP */
#define FEASCTRL_NROWS (1 + FEASCTRL_NIN)                      /* rows of (10): CLF, then the input rows */

#endif /* FEASCTRL_ROBOT_DIMS_H */
"""

    def biggest(key: str) -> int:
        return max(max(1, s[key]) for s in work_sizes.values())

    width_norm = 1 if spec.width_mode == "normalized" else 0
    header = f"""{banner}
#ifndef FEASCTRL_ROBOT_H
#define FEASCTRL_ROBOT_H

#include "feasctrl_real.h"
#include "feasctrl_robot_dims.h"
#include "{pre}_casadi.h"
#include "{qp.type_name}.h"
#include "{sq.type_name}.h"

/* The generated model, trajectory and CLF functions (CasADi). */
#define FEASCTRL_GEN_MODEL {pre}_model
#define FEASCTRL_GEN_TRAJ {pre}_traj
#define FEASCTRL_GEN_CLF {pre}_clf
#define FEASCTRL_GEN_SZ_ARG {biggest('arg')}
#define FEASCTRL_GEN_SZ_RES {biggest('res')}
#define FEASCTRL_GEN_SZ_IW {biggest('iw')}
#define FEASCTRL_GEN_SZ_W {biggest('w')}

/* The QCQP (24) of the reset, over z = (alpha*, w) with parameters p; see codegen/qcqp.py. */
#define FEASCTRL_GEN_QCQP_EVAL {pre}_qcqp_eval
#define FEASCTRL_GEN_QCQP_HESS {pre}_qcqp_hess
#define FEASCTRL_QCQP_NZ {layout.nz}
#define FEASCTRL_QCQP_NG {layout.ng}
#define FEASCTRL_QCQP_NP {layout.np}

/* The SQP's QP subproblem: embedded OSQP over the step d; pattern in codegen/qcqp.py. */
typedef {sq.type_name}_t feasctrl_qp_sqp_ws_t;
#define FEASCTRL_QP_SQP_BIND {sq.type_name}_bind
#define FEASCTRL_QP_SQP_DIGEST {sq.type_name}_digest
#define FEASCTRL_QP_SQP_BOUND {sq.type_name.upper()}_BOUND
#define FEASCTRL_QP_SQP_SETTINGS_OK {sq.type_name.upper()}_SETTINGS_OK
#define FEASCTRL_QP_SQP_NZ {sq.n}
#define FEASCTRL_QP_SQP_NC {sq.m}
#define FEASCTRL_QP_SQP_NNZ_A {sq.nnz_A}
#define FEASCTRL_QP_SQP_NNZ_P {sq.nnz_P}

/* The tick's QP (19): embedded OSQP over z = (mu, delta); see codegen/tick_qp.py. */
typedef {qp.type_name}_t feasctrl_qp_tick_ws_t;
#define FEASCTRL_QP_TICK_BIND {qp.type_name}_bind
#define FEASCTRL_QP_TICK_DIGEST {qp.type_name}_digest
#define FEASCTRL_QP_TICK_BOUND {qp.type_name.upper()}_BOUND
#define FEASCTRL_QP_TICK_SETTINGS_OK {qp.type_name.upper()}_SETTINGS_OK
#define FEASCTRL_QP_TICK_NZ {qp.n}
#define FEASCTRL_QP_TICK_NC {qp.m}
#define FEASCTRL_QP_TICK_NNZ_A {qp.nnz_A}
#define FEASCTRL_QP_TICK_NNZ_P {qp.nnz_P}

/* Constants from the spec. */
extern const feasctrl_real {pre}_u_max[FEASCTRL_NU];
extern const feasctrl_real {pre}_alpha_nominal[FEASCTRL_NALPHA];
extern const feasctrl_real {pre}_x_nominal[FEASCTRL_NX];
extern const feasctrl_real {pre}_x_abs_max[FEASCTRL_NX];
extern const feasctrl_real {pre}_p_eps[FEASCTRL_NETA * FEASCTRL_NETA];
{contact_decl}{relabel_decl}
#define FEASCTRL_U_MAX {pre}_u_max
#define FEASCTRL_ALPHA_NOMINAL {pre}_alpha_nominal
#define FEASCTRL_X_NOMINAL {pre}_x_nominal
#define FEASCTRL_X_ABS_MAX {pre}_x_abs_max
#define FEASCTRL_P_EPS {pre}_p_eps
#define FEASCTRL_C3_OVER_EPS {c_real(clf.c3 / clf.epsilon)}
#define FEASCTRL_OMEGA_STAR_DEFAULT {c_real(spec.omega_star)}
#define FEASCTRL_STEP_DURATION {c_real(spec.duration)}
#define FEASCTRL_T_MAX {c_real(spec.t_max)}
#define FEASCTRL_WIDTH_NORMALIZED {width_norm}
#define FEASCTRL_V_FLOOR {c_real(spec.v_floor)}  /* V_f of the normalised width's CLF row (width_scale.h) */
#define FEASCTRL_RELAX_WEIGHT {c_real(spec.solver.relax_weight)}
#define FEASCTRL_CONTACT_RELAX_WEIGHT {c_real(spec.solver.contact_relax_weight)}
#define FEASCTRL_TORQUE_RATE_WEIGHT {c_real(spec.solver.torque_rate_weight)}  /* lambda of |(u - u_prev)/u_max|^2 */
#define FEASCTRL_RATE_ONSET {c_real(spec.solver.torque_rate_onset)}  /* the width below which it starts */
#define FEASCTRL_RATE_FULL {c_real(spec.solver.torque_rate_full)}  /* the width below which it is whole */
#define FEASCTRL_TORQUE_RATE_MAX {c_real(spec.solver.torque_rate_max)}  /* r of |u - u_prev| <= r u_max (0: off) */
#define FEASCTRL_QP_MAX_ITER {spec.solver.qp_max_iter}
#define FEASCTRL_QP_WARM_ACTIVE_SET {1 if spec.solver.qp_warm_active_set else 0}  /* see feasctrl.c: solve_qp */
#define FEASCTRL_LP_MAX_ITER {spec.solver.lp_max_iter}
#define FEASCTRL_RESET_TARGET_RATIO {c_real(ratio)}  /* omega_target / omega* of the QCQP (24) */
#define FEASCTRL_SQP_ITER_CAP {spec.solver.sqp_max_iter}
#define FEASCTRL_RESET_BUDGET {spec.solver.reset_budget}
#define FEASCTRL_QCQP_FREE_INPUT {1 if spec.reset_input == "free" else 0}  /* [feasibility].reset_input: z = (alpha*, v, w) */
#define FEASCTRL_SQP_TOL {c_real(spec.solver.sqp_tol)}
#define FEASCTRL_RESET_STEP_END_MAX {c_real(spec.reset_step_end_max)}  /* [feasibility].reset_step_end_max (0: no test) */

#endif /* FEASCTRL_ROBOT_H */
"""

    data = f"""{banner}
#include "feasctrl_robot.h"

/* Torque bounds u_max (N m or N), A_u = [I; -I], b_u = [u_max; u_max] of (9). */
{c_table(f"{pre}_u_max", robot.u_max)}

/* The nominal alpha of (35), output-major: alpha[i * (deg + 1) + j] = alpha_ij. */
{c_table(f"{pre}_alpha_nominal", alpha_nominal)}

/* The nominal post-impact state x0 = (q0, q0dot) on the nominal trajectory at t = 0
 * (codegen/nominal_state.py): eta = 0 there. */
{c_table(f"{pre}_x_nominal", x_nominal)}

/* |x_i| beyond these is refused as absurd sensor data (codegen/emit_robot.py: state_abs_max). */
{c_table(f"{pre}_x_abs_max", state_abs_max(robot))}

/* P_eps of the RES-CLF V = eta' P_eps eta (column-major; symmetric). */
{c_table(f"{pre}_p_eps", clf.P_eps.T)}
{contact_tables}{relabel_table}"""
    return {"feasctrl_robot_dims.h": dims, "feasctrl_robot.h": header, f"{pre}_data.c": data}
