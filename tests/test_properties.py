"""Property tests (hypothesis) of the C tick.

* Near the gait (x0 from sim_harness.experiments.setup, perturbed; t in [0, T]):
  the status is 0 or a documented warning, the torques are within bounds, and
  the C tick agrees with the reference controller (same status, u within
  1e-6 u_max).
* Any float (NaN, Inf, huge, subnormal) in any entry of x or in t: the status
  is the documented one for the input's class, the torque the safe torque.
* Any interleaving of valid and bad ticks: every valid tick gives exactly what
  a twin context that saw only the valid ticks gives.

The profile is fixed (derandomize, no deadline, no example database, bounded
example counts) so that CI runs the same examples every time.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

sys.path.insert(0, str(Path(__file__).resolve().parent / "c"))
import pyhelpers as H  # noqa: E402

driver_data = H.load_module("driver_data")

settings.register_profile("feasctrl-ci", derandomize=True, deadline=None, max_examples=200, database=None,
                          print_blob=True, suppress_health_check=[HealthCheck.too_slow])
CI = settings.get_profile("feasctrl-ci")

DQ, DQD = 0.25, 1.5   # the perturbation of the suite's random_states (tests/conftest.py)


@pytest.fixture(scope="module")
def env():
    from sim_harness.experiments import setup
    from sim_harness.reference import ReferenceController
    s = setup("biped2d")
    return dict(s=s, raw=H.Raw(s.lib), ref=ReferenceController(s.robot), T=s.robot.spec.duration,
                lim=driver_data.state_limits(s.robot), n=s.robot.n)


def near_gait(n: int, T: float):
    unit = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)
    return st.tuples(st.floats(0.0, T, allow_nan=False, allow_infinity=False),
                     st.lists(unit, min_size=n, max_size=n), st.lists(unit, min_size=n, max_size=n))


N = 5        # biped2d's joints: the strategies are built before the fixtures
T_STEP = 0.4


def state_of(env, dq, dqd):
    return env["s"].x0 + np.r_[DQ * np.asarray(dq), DQD * np.asarray(dqd)]


@CI
@given(sample=near_gait(N, T_STEP))
def test_near_gait_agrees_with_the_reference(env, sample):
    assert env["n"] == N and env["T"] == T_STEP
    t, dq, dqd = sample
    x = state_of(env, dq, dqd)
    raw, ref = env["raw"], env["ref"]
    ctx = raw.new_ctx()
    assert raw.init(ctx) == H.OK
    tk = raw.step(ctx, t, x)
    assert tk.status == 0 or tk.status in H.WARNINGS, tk.status
    assert tk.info_status == tk.status
    assert not H.torque_problems(raw, tk, None)
    ref.u_last = None   # a fresh context each sample: no last torque for the torque-rate term, in both
    u_ref, i_ref = ref.step(t, x)
    assert tk.status == i_ref.status
    assert np.all(np.abs(tk.u - u_ref) <= 1e-6 * raw.u_max), np.abs(tk.u - u_ref)


ANY_FLOAT = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                      st.sampled_from([math.nan, math.inf, -math.inf, 5e-324, -0.0, sys.float_info.max]))


@CI
@given(sample=near_gait(N, T_STEP), index=st.integers(0, 2 * N), value=ANY_FLOAT)
def test_any_float_in_x_or_t_gets_the_documented_status(env, sample, index, value):
    """index 2N stands for t; the others for x[index]."""
    raw, lim = env["raw"], env["lim"]
    t, dq, dqd = sample
    x = state_of(env, dq, dqd)
    if index == 2 * N:
        t = value
    else:
        x[index] = value
    t_ok = math.isfinite(t) and 0 <= t <= raw.t_max
    x_ok = bool(np.all(np.isfinite(x)) and np.all(np.abs(x) <= lim))
    S, T = raw.new_ctx(), raw.new_ctx()
    assert raw.init(S) == H.OK and raw.init(T) == H.OK
    t0, x0 = 0.0, env["s"].x0
    first = raw.step(S, t0, x0)
    raw.step(T, t0, x0)
    tk = raw.step(S, t, x)
    if not t_ok:
        assert tk.status == H.ERR_BAD_TIME or (not x_ok and tk.status == H.ERR_BAD_STATE), tk.status
    elif not x_ok:
        assert tk.status == H.ERR_BAD_STATE, tk.status
    else:
        assert tk.status in H.KNOWN and tk.status not in (H.ERR_BAD_TIME, H.ERR_BAD_STATE), tk.status
    assert tk.info_status == tk.status
    assert not H.torque_problems(raw, tk, first.u if tk.status < 0 else None)
    if tk.status < 0:
        # the context is as it was: the next valid tick is the twin's, bit for bit
        a, b = raw.step(S, 0.001, x0), raw.step(T, 0.001, x0)
        assert a.status == b.status and a.u.tobytes() == b.u.tobytes() and a.info == b.info


BAD_TICK = st.one_of(
    st.tuples(st.just("x"), st.integers(0, 2 * N - 1), st.sampled_from([math.nan, math.inf, -math.inf, 1e300])),
    st.tuples(st.just("t"), st.just(0), st.sampled_from([math.nan, -1.0, 1e9, -math.inf])),
    st.tuples(st.just("null_x"), st.just(0), st.just(0.0)),
    st.tuples(st.just("null_u"), st.just(0), st.just(0.0)),
    st.tuples(st.just("singular"), st.just(0), st.just(0.0)),
)
OP = st.one_of(st.tuples(st.just("valid"), near_gait(N, T_STEP)), st.tuples(st.just("bad"), BAD_TICK))


@settings(CI, max_examples=100)
@given(ops=st.lists(OP, min_size=1, max_size=8))
def test_error_ticks_leave_the_context_as_it_was(env, ops):
    raw = env["raw"]
    pair = H.TwinPair(raw, [])
    n = env["n"]
    problems = []
    for kind, arg in ops:
        if kind == "valid":
            t, dq, dqd = arg
            problems += pair.valid(t, state_of(env, dq, dqd))
            continue
        what, i, v = arg
        t, x = 0.2, env["s"].x0.copy()
        give_u = what != "null_u"
        if what == "x":
            x[i] = v
        elif what == "t":
            t = v
        elif what == "singular":
            x[:n] = 0.0                        # biped2d: every link vertical, J_y singular
        want = {"x": H.ERR_BAD_STATE, "t": H.ERR_BAD_TIME, "null_x": H.ERR_NULL, "null_u": H.ERR_NULL,
                "singular": H.ERR_SINGULAR}[what]
        tk = raw.step(pair.S, t, None if what == "null_x" else x, give_u=give_u)
        if tk.status != want:
            problems.append(f"{arg}: status {tk.status}, want {want}")
        problems += H.torque_problems(raw, tk, pair.safe())
    assert not problems, problems
