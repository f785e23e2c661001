"""Desired outputs y^d(t, alpha): one polynomial of degree ``deg`` per output, (35).

    y^d_i(t, alpha) = sum_{j=0}^{deg} alpha_{i,j} t^j,   t in seconds since the step began.

alpha is stored flat, output-major: alpha[i * (deg + 1) + j] = alpha_{i,j}
(nalpha = m (deg + 1) = 25 for the paper's five outputs and degree 4).
The desired outputs are linear in alpha, which is what makes the shift
eta* = tau(t) (alpha* - alpha) of (23) exact.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .spec import NominalSpec, RobotSpec


def nominal_coefficients(nom: NominalSpec, T: float, degree: int) -> np.ndarray:
    """Coefficients alpha_{i,0..deg} of one output's nominal trajectory."""
    c = np.zeros(degree + 1)
    if nom.shape == "constant":
        c[0] = nom.value
    elif nom.shape == "linear":
        c[0], c[1] = nom.start, (nom.end - nom.start) / T
    elif nom.shape == "parabola":
        # start + (end - start) s + 4 apex s (1 - s), s = t / T
        c[0] = nom.start
        c[1] = (nom.end - nom.start) / T + 4.0 * nom.apex / T
        c[2] = -4.0 * nom.apex / T**2
    elif nom.shape == "smooth":
        # start + (end - start) (3 s^2 - 2 s^3)
        d = nom.end - nom.start
        c[0], c[2], c[3] = nom.start, 3.0 * d / T**2, -2.0 * d / T**3
    elif nom.shape == "pendulum":
        c[:] = _pendulum_fit(nom, T, degree)
    else:
        c[:] = nom.coeffs
    return c


def _pendulum_fit(nom: NominalSpec, T: float, degree: int) -> np.ndarray:
    """The LIP's COM y(t) = zmp + a cosh(w t) + b sinh(w t), w = sqrt(g / height), through start and
    end: the polynomial with its values and velocities at 0 and T, least squares in between."""
    w = np.sqrt(9.81 / nom.height)
    A = np.array([[1.0, 0.0], [np.cosh(w * T), np.sinh(w * T)]])
    a, b = np.linalg.solve(A, np.array([nom.start - nom.zmp, nom.end - nom.zmp]))
    ts = np.linspace(0.0, T, 201)
    y = nom.zmp + a * np.cosh(w * ts) + b * np.sinh(w * ts)
    yd = lambda t: w * (a * np.sinh(w * t) + b * np.cosh(w * t))  # noqa: E731
    j = np.arange(degree + 1)
    V = ts[:, None] ** j
    E = np.array([0.0 ** j, T ** j, j * 0.0 ** np.maximum(j - 1, 0) * (j >= 1), j * T ** np.maximum(j - 1, 0)])
    E[0, 0], E[2, 0] = 1.0, 0.0
    e = np.array([nom.start, nom.end, yd(0.0), yd(T)])
    # KKT of min |V c - y|^2 s.t. E c = e
    k = degree + 1
    K = np.block([[V.T @ V, E.T], [E, np.zeros((4, 4))]])
    return np.linalg.solve(K, np.r_[V.T @ y, e])[:k]


def nominal_alpha(spec: RobotSpec) -> np.ndarray:
    """The flat nominal alpha the spec encodes."""
    return np.concatenate([nominal_coefficients(n, spec.duration, spec.degree) for n in spec.nominal])


def desired_outputs(t: ca.SX, alpha: ca.SX, m: int, degree: int) -> tuple[ca.SX, ca.SX, ca.SX]:
    """(y^d, ydot^d, yddot^d) at time t, as expressions in (t, alpha)."""
    k = degree + 1
    basis = ca.vertcat(*[t**j for j in range(k)])
    A = ca.reshape(alpha, k, m).T  # row i: alpha_{i, 0..deg}
    yd = ca.mtimes(A, basis)
    yd_dot = ca.jacobian(yd, t)
    yd_ddot = ca.jacobian(yd_dot, t)
    return yd, yd_dot, yd_ddot


def refit_alpha(alpha_ref: np.ndarray, y0: np.ndarray, yd0: np.ndarray, T: float, degree: int,
                end_shift: np.ndarray | None = None) -> np.ndarray:
    """The trajectory of a new step: it starts at the post-impact outputs and ends as the gait's does.

    Per output, alpha_{i,0} = y_i(x+), alpha_{i,1} = ydot_i(x+) (so eta = 0
    right after the impact and the CLF starts at zero), the middle
    coefficients alpha_{i,2..deg-3} are the gait's, and the top three solve
    y^d, ydot^d, yddot^d (T) = those of the gait alpha_ref at T, plus
    ``end_shift`` (m x 3, [walking.placement]: placement_end_shift) if given.
    Needs degree >= 4; the C library's feasctrl_begin_step does the same.
    """
    if degree < 4:
        raise ValueError("re-fitting a step's trajectory needs polynomials of degree >= 4")
    k = degree + 1
    a_ref = np.asarray(alpha_ref, float).reshape(-1, k)
    j = np.arange(k, dtype=float)
    rows = np.array([T**j, j * T ** np.maximum(j - 1, 0), j * (j - 1) * T ** np.maximum(j - 2, 0)])
    top = slice(k - 3, k)
    a = a_ref.copy()
    a[:, 0], a[:, 1] = y0, yd0
    a[:, top] = 0.0
    target = a_ref @ rows.T - a @ rows.T        # what the top three must add at T
    if end_shift is not None:
        target = target + np.asarray(end_shift, float).reshape(-1, 3)
    a[:, top] = np.linalg.solve(rows[:, top], target.T).T
    return a.reshape(-1)


PLACEMENT_GRAVITY = 9.81   # m/s^2, the LIPM's (as the "pendulum" nominal shape's)


def placement_constants(spec: RobotSpec) -> dict | None:
    """[walking.placement] as numbers: output index pairs (COM, swing foot), omega, cosh(omega T), sinh(omega T),
    the gain, max_shift and min_shift per pair, velocity_weight (what codegen emits as FEASCTRL_PLACEMENT_*); None without the section."""
    pl = spec.walking.placement if spec.walking is not None else None
    if pl is None:
        return None
    names = [o.name for o in spec.outputs]
    w = float(np.sqrt(PLACEMENT_GRAVITY / pl.height))
    return {"pairs": [(names.index(c), names.index(f)) for c, f in pl.pairs], "omega": w,
            "cosh": float(np.cosh(w * spec.duration)), "sinh": float(np.sinh(w * spec.duration)),
            "gain": pl.gain, "max_shift": list(pl.max_shift), "min_shift": list(pl.min_shift),
            "velocity_weight": pl.velocity_weight}


def placement_end_shift(spec: RobotSpec, alpha_ref: np.ndarray, y0: np.ndarray, yd0: np.ndarray) -> np.ndarray | None:
    """The change of the step-end conditions (m x 3: y^d, ydot^d, yddot^d at T) that [walking.placement] asks for.

    Per pair (COM output c, swing foot output f on its axis), on the linear inverted pendulum
    (omega = sqrt(g / height), ch, sh = cosh, sinh (omega T), e = exp(omega T)), in deviations from the
    gait, so no ZMP needs to be known: the COM's deviation at the step's start, dc0 = y_c - y^d_c(0;
    alpha_ref), dv0 = velocity_weight (ydot_c - ydot^d_c(0; alpha_ref)) (the weight < 1 discounts a
    velocity measured in the landing's transient), is the capture point's xi0 = dc0 + dv0 / omega,
    which grows to e xi0 at T. The swing foot lands at the gait's footfall plus
    s = clamp(gain e xi0, min_shift, max_shift) (its end velocity and acceleration the gait's): with gain 1 and no
    clamp, deadbeat on the capture point. What the step does not absorb the ankle does: a constant ZMP
    offset dp = (e xi0 - s) / (e - 1) (0 with gain 1 unclamped), which brings the capture point's deviation
    at T to s, and the COM ends on that pendulum, at the gait's end plus (dc_T, dv_T, omega^2 (dc_T - dp)),
    dc_T = dp + (dc0 - dp) ch + dv0 sh / omega, dv_T = (dc0 - dp) omega sh + dv0 ch. (gain 0: s = 0, the
    ankle returns the capture point to the gait's, the COM's convergent part left free.) None without the
    section (refit_alpha's end_shift: no change). The C library's feasctrl_begin_step does the same."""
    pc = placement_constants(spec)
    if pc is None:
        return None
    shift = np.zeros((spec.n_outputs, 3))
    k = spec.degree + 1
    a_ref = np.asarray(alpha_ref, float).reshape(-1, k)
    w, ch, sh = pc["omega"], pc["cosh"], pc["sinh"]
    e = ch + sh                                  # exp(omega T): the capture point's growth over the step
    for (c, f), lo, hi in zip(pc["pairs"], pc["min_shift"], pc["max_shift"]):
        dc0 = float(y0[c]) - a_ref[c, 0]
        dv0 = pc["velocity_weight"] * (float(yd0[c]) - a_ref[c, 1])
        xi0 = dc0 + dv0 / w
        s = min(max(pc["gain"] * e * xi0, lo), hi)
        dp = (e * xi0 - s) / (e - 1.0)
        dc = dp + (dc0 - dp) * ch + dv0 / w * sh
        dv = (dc0 - dp) * w * sh + dv0 * ch
        shift[c] = (dc, dv, w * w * (dc - dp))
        shift[f, 0] = s
    return shift


def end_condition_rows(T: float, degree: int) -> np.ndarray:
    """E (3 x (deg + 1)): one output's y^d, ydot^d, yddot^d at T are E alpha_i (the rows refit_alpha solves)."""
    j = np.arange(degree + 1, dtype=float)
    return np.array([T**j, j * T ** np.maximum(j - 1, 0), j * (j - 1) * T ** np.maximum(j - 2, 0)])


def step_end_basis(T: float, degree: int) -> np.ndarray:
    """Z_b ((deg + 1) x (deg - 2)): an orthonormal basis of the null space of end_condition_rows(T, degree).

    The reset with [feasibility].reset_keep = "step_end" moves one output's coefficients only by Z_b d,
    which keeps y^d, ydot^d, yddot^d at T (the footfall and the touchdown state). The null space is
    spanned by the polynomials (t - T)^3 t^k, k = 0 .. deg - 3 (a triple root at T); their coefficients are
    orthonormalised by a QR with R's diagonal made positive, so the basis is one deterministic function of
    (T, degree). The same block serves every output (block-diagonal Z = kron(I_m, Z_b))."""
    if degree < 3:
        raise ValueError("keeping the step end needs polynomials of degree >= 3")
    k = degree + 1
    cubic = np.array([-T**3, 3 * T**2, -3 * T, 1.0])          # (t - T)^3, ascending powers
    N = np.zeros((k, degree - 2))
    for c in range(degree - 2):
        N[c:c + 4, c] = cubic
    Q, R = np.linalg.qr(N)
    Q = Q * np.where(np.diag(R) < 0, -1.0, 1.0)[None, :]
    return Q


def step_end_basis_full(m: int, T: float, degree: int) -> np.ndarray:
    """Z = kron(I_m, Z_b) (nalpha x m (deg - 2)): alpha* = alpha + Z delta, output-major as alpha."""
    return np.kron(np.eye(m), step_end_basis(T, degree))
