"""The reset-cost study's extra terms (sim_harness/reset_cost_study.py) are what its docstring says they are."""
import numpy as np

from sim_harness.experiments import setup
from sim_harness.reference import ReferenceController
from sim_harness.reference_qcqp import desired_jacobians
from sim_harness.reset_cost_study import com_rows, extra_cost


def test_the_extra_cost_terms_price_only_the_com_outputs():
    s = setup("biped3d")
    spec = s.robot.spec
    m, deg = len(spec.outputs), spec.degree
    B, Bd, _ = desired_jacobians(0.2, m, deg)
    tau = np.vstack([B, Bd])
    assert np.array_equal(extra_cost(s, "shift", 1.0)(0.2, tau), np.zeros((tau.shape[1],) * 2))
    ci = com_rows(s)
    rows = ci + [m + i for i in ci]
    assert np.allclose(extra_cost(s, "shift", 10.0)(0.2, tau), 9.0 * tau[rows].T @ tau[rows])
    Q = extra_cost(s, "course", 3.0)(0.2, tau)
    assert np.allclose(Q, Q.T) and np.min(np.linalg.eigvalsh(Q)) > -1e-9
    per = deg + 1                          # alpha is per output, deg + 1 coefficients each
    other = [j for j in range(m * per) if j // per not in ci]
    assert np.all(Q[np.ix_(other, other)] == 0) and Q[ci[0] * per, ci[0] * per] > 0


def test_no_extra_term_leaves_the_reference_qcqp_as_it_was():
    s = setup("biped3d")
    ref = ReferenceController(s.robot, enable_reset=True, u_max=s.scenario.u_max)
    assert ref.qcqp.cost_extra is None
    q0 = ref.reset_qcqp(0.2, s.x0)
    ref.qcqp.cost_extra = lambda t, tau: np.eye(tau.shape[1])
    q1 = ref.reset_qcqp(0.2, s.x0)
    assert np.allclose(q1.Qc - q0.Qc, np.eye(q0.Qc.shape[0]))
