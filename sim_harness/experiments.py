"""The runs the demo and the tests share: the C controller in closed loop, checked against the reference.

``compare_in_loop`` drives the plant with the C library and, at every tick,
evaluates the reference controller at the same (t, x): the HIL-style check
that the firmware's torque is the paper's torque. ``run_reference`` closes
the loop on the reference alone, so the two trajectories can be compared
end to end.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from robot.robot_model import RobotModel, load_robot
from robot.spec import load_spec

from .closed_loop import Trace, run_step
from .library import HEADER, CController, Library, load_library
from .reference import ReferenceController
from robot.scenario import Scenario, load_scenario
from .initial_state import nominal_initial_state


@dataclass
class Setup:
    robot: RobotModel
    scenario: Scenario
    lib: Library
    x0: np.ndarray


def setup(robot_name: str) -> Setup:
    spec = load_spec(robot_name)
    robot = load_robot(spec)
    scenario = load_scenario(robot)
    lib = load_library(robot_name)
    ref = ReferenceController(robot)
    x0 = nominal_initial_state(robot, ref.desired, scenario.q_guess) + np.r_[scenario.dq, scenario.dqd]
    return Setup(robot=robot, scenario=scenario, lib=lib, x0=x0)


@dataclass
class Comparison:
    trace: Trace
    du: np.ndarray          # per tick: max_i |u_C - u_ref| (N m)
    dwidth: np.ndarray      # per tick: |width_C - width_ref|
    ref_status: np.ndarray  # per tick: the reference's status
    ref_reset: np.ndarray   # per tick: 1 where the reference reset
    reset_dtraj: list[float]  # at each tick both reset: max |y^d, ydot^d, yddot^d (C) - (ref)| over the rest of the step
    sqp_status: np.ndarray  # per tick: the C's info.sqp_status (RESET_PENDING while an anytime reset is in flight)
    ref_pending: np.ndarray  # per tick: 1 where the reference holds an anytime reset's answer back


def compare_in_loop(s: Setup, enable_reset: int = 0, omega_star: float | None = None,
                    alpha0: np.ndarray | None = None, u_max: np.ndarray | None = None,
                    sync_alpha: bool = False, progress: str | None = None,
                    reset_budget: int | None = None, reset_delays: list[int] | None = None) -> Comparison:
    """The C controller in the loop, the reference evaluated at every tick's (t, x).

    With ``sync_alpha`` the reference starts every tick from the alpha the C
    controller is using, so its torque is compared under the same trajectory:
    a reset's alpha* is determined only to the conditioning of the QCQP's cost
    (about 1e-7 in some coefficients on biped3d), and a closed loop amplifies
    that; the resets themselves are compared at the ticks where both reset.

    ``reset_budget`` sets the C context's anytime reset (None: the spec's); ``reset_delays`` the reference's
    landing delays for it (:func:`anytime_delays` measures them on the same loop).
    """
    ctrl = CController(s.lib, alpha0=alpha0, omega_star=omega_star, enable_reset=enable_reset, u_max=u_max,
                       reset_budget=reset_budget)
    ref = ReferenceController(s.robot, alpha0=alpha0, omega_star=omega_star, enable_reset=bool(enable_reset),
                              u_max=u_max, reset_delays=reset_delays)
    du, dw, rs, rr, dtraj, sq, rp = [], [], [], [], [], [], []
    T = s.robot.spec.duration

    def check(t, x, u, info):
        if sync_alpha:
            ref.alpha = alpha_before[0].copy()
        u_ref, i_ref = ref.step(t, x)
        du.append(float(np.max(np.abs(u - u_ref))))
        dw.append(abs(info.width - i_ref.width) if np.isfinite(info.width) else 0.0)
        rs.append(i_ref.status)
        rr.append(i_ref.reset)
        sq.append(int(info.sqp_status))
        rp.append(i_ref.reset_pending)
        a_c = ctrl.alpha
        if info.reset and i_ref.reset:
            ts = np.linspace(t, max(T, t + 0.25 * T), 25)
            dtraj.append(max(float(np.max(np.abs(np.r_[ref.desired(tt, a_c)] - np.r_[ref.desired(tt, ref.alpha)])))
                             for tt in ts))
        alpha_before[0] = a_c

    alpha_before = [ctrl.alpha]
    trace = run_step(ctrl, s.robot, s.scenario, s.x0, on_tick=check, progress=progress)
    return Comparison(trace=trace, du=np.array(du), dwidth=np.array(dw), ref_status=np.array(rs),
                      ref_reset=np.array(rr), reset_dtraj=dtraj, sqp_status=np.array(sq), ref_pending=np.array(rp))


# feasctrl_reset_status, from the header: no SQP on the tick; an SQP in flight
RESET_NONE, RESET_PENDING = HEADER.reset_status["NONE"], HEADER.reset_status["PENDING"]


def landing_delays(sqp_status) -> list[int]:
    """Per SQP, in order, the ticks from its start to the tick its answer lands on (0: on the guard tick), from
    the C's per-tick ``info.sqp_status``: PENDING while in flight, a final status on the landing tick. An SQP
    still in flight at the end gets one tick past the end: it does not land within the run."""
    out, start = [], None
    for k, st in enumerate(sqp_status):
        if st == RESET_NONE:
            start = None
            continue
        if start is None:
            start = k
        if st != RESET_PENDING:
            out.append(k - start)
            start = None
    if start is not None:
        out.append(len(sqp_status) - start)
    return out


def anytime_delays(s: Setup, reset_budget: int, enable_reset: int = 1, omega_star: float | None = None,
                   u_max: np.ndarray | None = None) -> list[int]:
    """The landing delays of the C's anytime resets on s's closed-loop step (the loop compare_in_loop runs)."""
    ctrl = CController(s.lib, omega_star=omega_star, enable_reset=enable_reset, u_max=u_max,
                       reset_budget=reset_budget)
    st: list[int] = []
    run_step(ctrl, s.robot, s.scenario, s.x0, on_tick=lambda t, x, u, info: st.append(int(info.sqp_status)))
    return landing_delays(st)


def run_reference(s: Setup, enable_reset: bool = False, omega_star: float | None = None,
                  u_max: np.ndarray | None = None, progress: str | None = None) -> tuple[Trace, ReferenceController]:
    ref = ReferenceController(s.robot, omega_star=omega_star, enable_reset=enable_reset, u_max=u_max)
    return run_step(ref, s.robot, s.scenario, s.x0, progress=progress), ref


def run_c(s: Setup, enable_reset: int = 0, omega_star: float | None = None, alpha0=None,
          u_max: np.ndarray | None = None, progress: str | None = None) -> tuple[Trace, CController]:
    ctrl = CController(s.lib, alpha0=alpha0, omega_star=omega_star, enable_reset=enable_reset, u_max=u_max)
    return run_step(ctrl, s.robot, s.scenario, s.x0, progress=progress), ctrl


def perturbed(s: Setup, runs: int = 3, eps: float = 1e-9, seed: int = 0) -> list[Setup]:
    """s itself, then runs - 1 copies of it from x0 + eps N(0, I) (the seed's draws): for assertions on
    closed loops that amplify rounding (biped3d's Figs. 2-3: 1e-6 in x0 grows to 0.1 in ~38 ms), which
    must hold in each run rather than on one run's ticks."""
    rng = np.random.default_rng(seed)
    return [s] + [replace(s, x0=s.x0 + eps * rng.standard_normal(len(s.x0))) for _ in range(runs - 1)]


def load(robot_name: str) -> Setup:
    """Alias of :func:`setup` for interactive use."""
    return setup(robot_name)


__all__ = ["Setup", "Comparison", "setup", "compare_in_loop", "run_reference", "run_c", "perturbed", "load_library",
           "landing_delays", "anytime_delays"]
