"""Emit the robot's configuration: dimensions, constants, layouts and the generic names the runtime uses.

Four files, each rendered from codegen/templates/ (render.py):

* ``feasctrl_robot_dims.h``: dimensions only (also read by the cffi cdef);
* ``feasctrl_robot_layout.h``: the QCQP's parameter vector, the tick QP's
  rows and sparse columns and both QPs' patterns, as offsets
  (records.QcqpLayout, TickQpLayout, SqpQpLayout);
* ``feasctrl_robot.h``: the generated functions and solver workspaces under
  the generic ``FEASCTRL_GEN_*`` names, scalar constants as macros;
* ``feasctrl_<robot>_data.c``: the constant tables (torque bounds, nominal
  alpha and state, state sanity bounds), all ``const``.

Rendering only: every number comes in a records.RobotConstants (computed by
constants.py) or a layout record; nothing here derives anything.
"""

from __future__ import annotations

import math

import numpy as np

from .emit_osqp import EmittedQp
from .records import QCQP_P_C_NAMES, QcqpLayout, RobotConstants, TickQpLayout, upper_dense_columns
from .render import render

LAYOUT_HEADER = "feasctrl_robot_layout.h"


def c_real(x: float) -> str:
    """A feasctrl_real literal that round-trips the double exactly."""
    if not math.isfinite(x):
        raise ValueError(f"non-finite constant {x}")
    return f"((feasctrl_real){float(x)!r})"


def c_table(name: str, values) -> str:
    vals = ",\n  ".join(repr(float(v)) for v in np.ravel(values))
    return f"const feasctrl_real {name}[{np.size(values)}] = {{\n  {vals}\n}};"


def _block(template: str, **values) -> str:
    """An optional block of the data file: a blank line, then the block without its final newline."""
    return "\n\n" + render(template, **values).rstrip("\n")


def emit_layout_header(banner: str, qcqp: QcqpLayout, tick: TickQpLayout) -> str:
    """feasctrl_robot_layout.h: the shared layouts' offsets, from the objects the derivation used."""
    names = [QCQP_P_C_NAMES[name] for name, _ in qcqp.p_parts()]
    if len(set(names)) != len(names):
        raise ValueError(f"QCQP parameter parts with one C name: {names}")
    lines = []
    for name, (k, size) in qcqp.p_offsets().items():
        c = QCQP_P_C_NAMES[name]
        lines += [f"#define FEASCTRL_QCQP_P_{c} {k}", f"#define FEASCTRL_QCQP_P_{c}_N {size}"]
    lines.append(f"#define FEASCTRL_QCQP_P_END {qcqp.np}  /* = FEASCTRL_QCQP_NP */")
    z = tick.has_zeta
    sq = qcqp.sqp_qp()
    if sq.A_column_rows() != [list(range(sq.a_dense_rows)) + ([sq.row_target] if j == sq.col_target else [])
                              for j in range(sq.nz)] or sq.row_target < sq.a_dense_rows:
        raise ValueError("the SQP subproblem's A is not dense rows then the target row in one column")
    tick_dense = upper_dense_columns(tick.P_column_rows())
    return render(
        "feasctrl_robot_layout.h.in", banner=banner, qcqp_p="\n".join(lines) + "\n",
        tick_p_dense_cols=tick_dense, tick_px_diag=tick.P_col_start(tick_dense),
        sqp_p_dense_cols=upper_dense_columns(sq.P_column_rows()), sqp_a_dense_rows=sq.a_dense_rows,
        sqp_row_target=sq.row_target, sqp_col_target=sq.col_target,
        sqp_ax_target=sq.A_col_start(sq.col_target) + sq.a_dense_rows,
        row_clf=tick.row_clf, row_torque=tick.row_torque, row_zmp=tick.row_zmp, row_delta=tick.row_delta,
        has_zeta=int(z), zeta_rows=render("layout_zeta_rows.h.in", row_zeta=tick.row_zeta) if z else "",
        col_mu=0, mu_nnz=tick.nnz_mu_col, col_delta=tick.col_delta, ax_delta=tick.col_start(tick.col_delta),
        delta_nnz=len(tick.column_rows()[tick.col_delta]),
        zeta_cols=render("layout_zeta_cols.h.in", col_zeta=tick.col_zeta, ax_zeta=tick.col_start(tick.col_zeta),
                         zeta_nnz=len(tick.column_rows()[tick.col_zeta])) if z else "")


def emit_robot_files(rc: RobotConstants, banner: str, work_sizes: dict, qps: dict[str, EmittedQp],
                     qcqp: QcqpLayout, tick: TickQpLayout) -> dict[str, str]:
    pre = f"feasctrl_{rc.name}"
    qp, sq = qps["tick"], qps["sqp"]
    contact_tables, contact_decl = "", ""
    if rc.contact_C is not None:
        contact_tables = _block("robot_contact.c.in", C=c_table(f"{pre}_zmp_C", rc.contact_C),
                                d=c_table(f"{pre}_zmp_d", rc.contact_d))
        contact_decl = render("robot_contact.h.in", pre=pre)
    relabel_table, relabel_decl = "", "#define FEASCTRL_HAS_RELABEL 0\n"
    if rc.relabel is not None:
        relabel_table = _block("robot_relabel.c.in", R=c_table(f"{pre}_relabel", rc.relabel))
        relabel_decl = render("robot_relabel.h.in", pre=pre)
    if rc.stance_models > 1:
        relabel_decl += render("robot_stance.h.in", pre=pre, stance_models=rc.stance_models)
    if rc.placement is not None:
        pl = rc.placement
        relabel_decl += render("robot_placement.h.in", npairs=len(pl["pairs"]),
                               pairs=", ".join(f"{c}, {f}" for c, f in pl["pairs"]),
                               names=", ".join(f"({c}, {f})" for c, f in pl["pairs"]),
                               omega=c_real(pl["omega"]), cosh=c_real(pl["cosh"]), sinh=c_real(pl["sinh"]),
                               gain=c_real(pl["gain"]), max_shift=", ".join(c_real(v) for v in pl["max_shift"]),
                               min_shift=", ".join(c_real(v) for v in pl["min_shift"]),
                               velocity_weight=c_real(pl["velocity_weight"]))

    if rc.clf_soft_gain > 0:
        relabel_decl += render("robot_clf_soft.h.in", gain=c_real(rc.clf_soft_gain))
    if rc.clf_feedback > 0:
        relabel_decl += render("robot_clf_feedback.h.in", gain=c_real(rc.clf_feedback))
    if rc.rate_guard_until > 0:
        relabel_decl += render("robot_rate_guard.h.in", until=c_real(rc.rate_guard_until),
                               omega=c_real(rc.rate_guard_omega))
    keep_table, keep_decl = "", ""
    if rc.reset_keep_basis is not None:
        Zb = np.asarray(rc.reset_keep_basis)
        keep_table = _block("robot_keep.c.in", Z=c_table(f"{pre}_reset_Z", Zb))
        keep_decl = render("robot_keep.h.in", pre=pre, nrows=Zb.shape[0], ncols=Zb.shape[1])

    dims = render("feasctrl_robot_dims.h.in", banner=banner, name=rc.name, n=rc.n, nx=2 * rc.n, m=rc.m,
                  neta=2 * rc.m, degree=rc.degree, nalpha=rc.nalpha, nzmp=rc.nzmp)

    def biggest(key: str) -> int:
        return max(max(1, s[key]) for s in work_sizes.values())

    header = render(
        "feasctrl_robot.h.in", banner=banner, pre=pre, tick=qp.type_name, sqp=sq.type_name,
        tick_upper=qp.type_name.upper(), sqp_upper=sq.type_name.upper(),
        sz_arg=biggest("arg"), sz_res=biggest("res"), sz_iw=biggest("iw"), sz_w=biggest("w"),
        qcqp_nz=qcqp.nz, qcqp_ng=qcqp.ng, qcqp_np=qcqp.np,
        sqp_n=sq.n, sqp_m=sq.m, sqp_nnz_A=sq.nnz_A, sqp_nnz_P=sq.nnz_P,
        tick_n=qp.n, tick_m=qp.m, tick_nnz_A=qp.nnz_A, tick_nnz_P=qp.nnz_P,
        contact_decl=contact_decl, relabel_decl=relabel_decl + keep_decl,
        c3_over_eps=c_real(rc.c3_over_eps), omega_star=c_real(rc.omega_star), duration=c_real(rc.duration),
        t_max=c_real(rc.t_max), width_normalized=int(rc.width_normalized), v_floor=c_real(rc.v_floor),
        relax_weight=c_real(rc.relax_weight), contact_relax_weight=c_real(rc.contact_relax_weight),
        torque_rate_weight=c_real(rc.torque_rate_weight), torque_rate_onset=c_real(rc.torque_rate_onset),
        torque_rate_full=c_real(rc.torque_rate_full), torque_rate_max=c_real(rc.torque_rate_max),
        qp_warm_active_set=int(rc.qp_warm_active_set), lp_max_iter=rc.lp_max_iter,
        reset_target_ratio=c_real(rc.reset_target_ratio), sqp_iter_cap=rc.sqp_iter_cap,
        reset_budget=rc.reset_budget,
        free_input=int(rc.free_input), sqp_tol=c_real(rc.sqp_tol), reset_step_end_max=c_real(rc.reset_step_end_max))

    data = render(
        "robot_data.c.in", banner=banner, u_max=c_table(f"{pre}_u_max", rc.u_max),
        alpha_nominal=c_table(f"{pre}_alpha_nominal", rc.alpha_nominal),
        x_nominal=c_table(f"{pre}_x_nominal", rc.x_nominal), x_abs_max=c_table(f"{pre}_x_abs_max", rc.x_abs_max),
        contact_tables=contact_tables, relabel_table=relabel_table + keep_table)
    return {"feasctrl_robot_dims.h": dims, LAYOUT_HEADER: emit_layout_header(banner, qcqp, tick),
            "feasctrl_robot.h": header, f"{pre}_data.c": data}
