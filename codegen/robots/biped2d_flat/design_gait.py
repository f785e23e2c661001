"""Where biped2d_flat's nominal COM x trajectory (robot.toml, [trajectory.nominal.com_x]) comes from.

On a flat foot the stance ankle's torque is carried by the sole, so the
step's ZMP must stay on it. biped2d's COM at constant velocity, or the
linear inverted pendulum, would not do here: the swing leg (a third of the
mass) swings 0.6 m in 0.4 s low under the COM, and its acceleration moves
the ZMP of exact tracking (with the rest of the nominal step as robot.toml
has it) from 0.38 m ahead to 0.29 m behind the ankle (the pendulum, COM from
-0.10 to 0.20 m about a ZMP at 0.05 m) or from 0.18 to -0.08 m (constant
velocity): off a sole that spans [-0.05, 0.15] m. This script fits the COM instead:

    x(t) = -d0 + L t / T + a t (t - T/2) (t - T) + b t^2 (t - T)^2,

which starts d0 behind the ankle, ends L - d0 ahead (so the next step starts
where this one did, L = 0.3 m the step length) and has xdot(0) = xdot(T)
(a repeatable step), with (d0, a, b) the least-squares fit of the ZMP of
exact tracking (every output on its nominal trajectory: q, qdot, qddot by
inverse kinematics, the wrench by RNEA) to the sole's middle, 0.05 m ahead of
the ankle, at 41 instants of the step. It prints the coefficients of t^0..t^4
that robot.toml holds and the ZMP range they give.

Run: .venv/bin/python codegen/robots/biped2d_flat/design_gait.py
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from scipy.optimize import least_squares

from robot.contact import zmp
from robot.robot_model import load_robot
from robot.spec import NominalSpec, load_spec
from robot.trajectory import nominal_coefficients
from sim_harness.pin_numerics import PinNumerics
from sim_harness.reference import ReferenceController

STEP_LENGTH = 0.3
ZMP_TARGET = 0.05
Q_GUESS = np.array([-0.2, 0.5, -0.3, -0.3, 0.5, -0.2])   # knees forward (scenario.toml)


def com_coefficients(d0: float, a: float, b: float, T: float) -> np.ndarray:
    P = np.polynomial.polynomial
    c = np.zeros(5)
    c[:2] += [-d0, STEP_LENGTH / T]
    c[:4] += a * P.polyfromroots([0, T / 2, T])
    c += b * P.polyfromroots([0, 0, T, T])
    return c


def exact_tracking_zmp(robot, com_x: np.ndarray, samples: int = 41) -> np.ndarray:
    """Per instant: (ZMP x, f_z, max |tau| / u_max) with every output exactly on its nominal trajectory."""
    spec = robot.spec
    ref = ReferenceController(robot)
    pn, n = PinNumerics(robot), robot.n
    alpha = np.concatenate([com_x if o.name == "com_x" else nominal_coefficients(nm, spec.duration, spec.degree)
                            for o, nm in zip(spec.outputs, spec.nominal)])
    q = Q_GUESS.copy()
    out = []
    for t in np.linspace(0.0, spec.duration, samples):
        yd, yd_dot, yd_ddot = ref.desired(t, alpha)
        for _ in range(50):
            o = pn.outputs(q, np.zeros(n))
            e = yd - o.y
            if np.max(np.abs(e)) < 1e-12:
                break
            q = q + np.linalg.solve(o.J, e)
        qd = np.linalg.solve(o.J, yd_dot)
        o = pn.outputs(q, qd)
        qdd = np.linalg.solve(o.J, yd_ddot - o.Jdqd)
        px, _, fz = zmp(pn.contact_wrench(q, qd, qdd))
        tau = pin.rnea(robot.model, pn.data, q, qd, qdd)
        out.append((px, fz, float(np.max(np.abs(tau) / robot.u_max))))
    return np.array(out)


def main() -> None:
    robot = load_robot(load_spec("biped2d_flat"))
    T = robot.spec.duration
    fit = least_squares(lambda p: exact_tracking_zmp(robot, com_coefficients(*p, T))[:, 0] - ZMP_TARGET,
                        [0.1, -1.0, 0.0], diff_step=1e-4)
    c = com_coefficients(*fit.x, T)
    z = exact_tracking_zmp(robot, c)
    print("d0, a, b =", np.round(fit.x, 6))
    print("coeffs =", [round(float(v), 6) for v in c])
    print(f"ZMP of exact tracking in [{z[:, 0].min():.4f}, {z[:, 0].max():.4f}] m, f_z >= {z[:, 1].min():.1f} N, "
          f"max |tau|/u_max {z[:, 2].max():.3f}")


if __name__ == "__main__":
    main()
