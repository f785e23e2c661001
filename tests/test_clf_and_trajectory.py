"""The RES-CLF constants and the nominal trajectory, checked from their definitions."""

from __future__ import annotations

import numpy as np

from codegen.clf import res_clf
from robot.trajectory import nominal_alpha


def test_care_residual_and_shapes(robot2d):
    spec = robot2d.spec
    m = spec.n_outputs
    c = res_clf(m, spec.epsilon, spec.q_weights)
    assert c.care_residual < 1e-10
    assert np.all(np.linalg.eigvalsh(c.P) > 0)
    eps = spec.epsilon
    I_eps = np.diag(np.r_[np.full(m, 1 / eps), np.ones(m)])
    assert np.allclose(c.P_eps, I_eps @ c.P @ I_eps)
    assert np.isclose(c.c3, np.min(np.linalg.eigvalsh(c.Q)) / np.max(np.linalg.eigvalsh(c.P)))


def test_min_norm_mu_satisfies_the_clf_row_and_decreases_V(robot2d):
    """For any eta the unconstrained min-norm mu of (17) exists and gives Vdot <= -(c3/eps) V."""
    spec = robot2d.spec
    m = spec.n_outputs
    c = res_clf(m, spec.epsilon, spec.q_weights)
    rng = np.random.default_rng(11)
    for _ in range(500):
        eta = rng.normal(size=2 * m) * rng.choice([1e-3, 1.0, 10.0])
        a = 2 * eta @ c.P_eps @ c.G            # A_CLF
        b = -eta @ c.M @ eta                   # b_CLF
        mu = np.zeros(m) if b >= 0 else a * b / (a @ a)
        assert a @ mu <= b + 1e-9 * (1 + abs(b))
        V = eta @ c.P_eps @ eta
        Vdot = eta @ (c.F.T @ c.P_eps + c.P_eps @ c.F) @ eta + 2 * eta @ c.P_eps @ c.G @ mu
        assert Vdot <= -(c.c3 / c.epsilon) * V + 1e-9 * (1 + V)


def test_nominal_alpha_encodes_the_papers_goals(robot2d):
    spec = robot2d.spec
    T = spec.duration
    k = spec.degree + 1
    alpha = nominal_alpha(spec).reshape(spec.n_outputs, k)
    names = [o.name for o in spec.outputs]

    def y(i, t):
        return sum(alpha[i, j] * t**j for j in range(k))

    def ydot(i, t):
        return sum(j * alpha[i, j] * t ** (j - 1) for j in range(1, k))

    ts = np.linspace(0, T, 9)
    for i, nom in enumerate(spec.nominal):
        if nom.shape == "linear":        # constant velocity from start to end
            assert np.isclose(y(i, 0), nom.start) and np.isclose(y(i, T), nom.end), names[i]
            assert np.allclose([ydot(i, t) for t in ts], (nom.end - nom.start) / T), names[i]
        elif nom.shape == "constant":
            assert np.allclose([y(i, t) for t in ts], nom.value), names[i]
        elif nom.shape == "parabola":    # lift-off to touch-down, apex at mid-step
            assert np.isclose(y(i, 0), nom.start) and np.isclose(y(i, T), nom.end), names[i]
            assert np.isclose(y(i, T / 2), (nom.start + nom.end) / 2 + nom.apex), names[i]
            assert np.isclose(ydot(i, T / 2), (nom.end - nom.start) / T), names[i]
    shapes = dict(zip(names, (n.shape for n in spec.nominal)))
    assert shapes == {"com_x": "linear", "com_z": "constant", "swing_foot_x": "linear",
                      "swing_foot_z": "parabola", "torso_pitch": "constant"}
