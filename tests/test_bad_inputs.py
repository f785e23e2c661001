"""Bad inputs at the Python level (cffi): the C driver's matrix, case by case, with counts.

For every bad input: the documented negative status, info.status equal to
the return value, the torque written, finite, within bounds and equal to the
safe torque (the last torque returned, or zero before the first one or for
a context that is not usable), and the context still usable: the next valid
ticks give exactly (bit for bit: u, every info field, feasctrl_last_qp,
feasctrl_get_alpha) what a twin context that never saw the bad input gives.
A destroyed context (uninitialised, corrupted, refused init) must refuse
until feasctrl_init and then match a fresh twin.

The library bugs found while writing these are the xfail(strict=True) tests
at the end: each is a minimal reproducer, and each turns into a failure (to
be removed) once the library is fixed. B1, B2, B3 and B5 of the first report
are fixed: their reproducers are ordinary tests of the fixed behaviour now.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent / "c"))
import pyhelpers as H  # noqa: E402

driver_data = H.load_module("driver_data")


@pytest.fixture(scope="module")
def env():
    from sim_harness.experiments import run_c, setup
    s = setup("biped2d")
    raw = H.Raw(s.lib)
    trace, _ = run_c(s, enable_reset=0)
    ticks = list(zip(trace.t.tolist(), [np.array(x) for x in trace.x]))
    assert len(ticks) > 300
    return dict(s=s, raw=raw, ticks=ticks, lim=driver_data.state_limits(s.robot))


def run_cases(env, cases, check_bad, history=3, counts=None):
    """Each case: a fresh twin pair, `history` valid ticks, the bad input on S, then two valid ticks on both."""
    problems = []
    raw, ticks = env["raw"], env["ticks"]
    for n, case in enumerate(cases):
        k0 = (7 * n) % (len(ticks) - history - 4)
        pair = H.TwinPair(raw, ticks)
        p, k = pair.history(k0, history)
        p += check_bad(pair, k, case)
        p += pair.valid(*ticks[k])
        p += pair.valid(*ticks[k + 1])
        problems += [f"{case!r}: {m}" for m in p]
    assert not problems, "\n".join(problems[:20]) + f"\n({len(problems)} problems)"
    return len(cases)


def bad_tick(pair, t, x, want, want2=None, give_u=True, give_info=True):
    """The bad tick twice on S: the expected status, the safe torque, the same answer both times."""
    raw = pair.raw
    a = raw.step(pair.S, t, x, give_u, give_info, poison=0x00)
    b = raw.step(pair.S, t, x, give_u, give_info, poison=0xFF)
    out = []
    if a.status not in (want, want2):
        out.append(f"status {a.status}, want {want}")
    if give_info and (a.info_status != a.status or a.info != b.info):
        out.append(f"info.status {a.info_status} != {a.status}, or info differs when repeated")
    if b.status != a.status or (give_u and a.u.tobytes() != b.u.tobytes()):
        out.append("a different answer when repeated")
    out += H.torque_problems(raw, a, pair.safe())
    return out


# -- x and t --------------------------------------------------------------------------


def test_nonfinite_states(env):
    nx = env["raw"].nx
    cases = [(i, v) for i in range(nx) for v in (math.nan, math.inf, -math.inf)]

    def check(pair, k, case):
        t, x = env["ticks"][k]
        x = x.copy()
        x[case[0]] = case[1]
        return bad_tick(pair, t, x, H.ERR_BAD_STATE)

    assert run_cases(env, cases, check) == 3 * nx == 30


def test_absurd_states(env):
    lim = env["lim"]
    cases = [(i, v) for i in range(len(lim))
             for v in (np.nextafter(lim[i], np.inf), -np.nextafter(lim[i], np.inf), 1e300, -1e300, np.finfo(float).max)]

    def check(pair, k, case):
        t, x = env["ticks"][k]
        x = x.copy()
        x[case[0]] = case[1]
        return bad_tick(pair, t, x, H.ERR_BAD_STATE)

    assert run_cases(env, cases, check) == 50


def test_states_at_the_limit_are_accepted(env):
    """|x_i| equal to its limit is a valid (if odd) state: any status but -5, bounded torques."""
    raw, lim = env["raw"], env["lim"]
    n = 0
    for i in range(len(lim)):
        for sign in (1, -1):
            t, x = env["ticks"][50]
            x = x.copy()
            x[i] = sign * lim[i]
            c = raw.new_ctx()
            assert raw.init(c) == H.OK
            tk = raw.step(c, t, x)
            assert tk.status in H.KNOWN and tk.status != H.ERR_BAD_STATE, (i, sign, tk.status)
            assert not H.torque_problems(raw, tk, None)
            n += 1
    assert n == 20


def test_bad_times(env):
    raw = env["raw"]
    tm = raw.t_max
    cases = [math.nan, math.inf, -math.inf, -5e-324, -1e-9, -1.0, float(np.nextafter(tm, np.inf)), 2 * tm, 1e300]

    def check(pair, k, t):
        return bad_tick(pair, t, env["ticks"][k][1], H.ERR_BAD_TIME)

    assert run_cases(env, cases, check) == 9


def test_edge_times_are_accepted(env):
    raw = env["raw"]
    cases = [0.0, -0.0, 5e-324, raw.t_max]

    def check(pair, k, t):
        return pair.valid(t, env["ticks"][k][1])

    assert run_cases(env, cases, check) == 4


# -- NULL pointers -----------------------------------------------------------------------


def test_null_arguments(env):
    """Every combination of NULL among (c, x, u, info) that leaves a required pointer NULL: ERR_NULL."""
    cases = [(c, x, u, i) for c in (0, 1) for x in (0, 1) for u in (0, 1) for i in (0, 1) if c or x or u]

    def check(pair, k, case):
        null_c, null_x, null_u, null_i = case
        t, x = env["ticks"][k]
        raw = pair.raw
        if null_c:
            tk = raw.step(None, t, None if null_x else x, not null_u, not null_i)
            out = [] if tk.status == H.ERR_NULL else [f"status {tk.status}"]
            if not null_i and tk.info_status != tk.status:
                out.append("info.status")
            return out + H.torque_problems(raw, tk, np.zeros(raw.nu))
        return bad_tick(pair, t, None if null_x else x, H.ERR_NULL, give_u=not null_u, give_info=not null_i)

    assert run_cases(env, cases, check) == 14


def test_null_info_is_a_valid_tick(env):
    raw, ticks = env["raw"], env["ticks"]
    pair = H.TwinPair(raw, ticks)
    p, k = pair.history(0, 3)
    a = raw.step(pair.S, *ticks[k], give_info=False)
    b = raw.step(pair.T, *ticks[k])
    assert a.status == b.status and a.u.tobytes() == b.u.tobytes()
    pair.last_u = a.u
    p += pair.valid(*ticks[k + 1]) + pair.valid(*ticks[k + 2])
    assert not p, p


def test_null_in_the_other_functions(env):
    raw = env["raw"]
    ffi, c = raw.ffi, raw.c
    cfg, _ = raw.config()
    ctx = raw.new_ctx()
    assert c.feasctrl_init(ffi.NULL, cfg) == H.ERR_NULL
    assert c.feasctrl_init(ctx, ffi.NULL) == H.ERR_NULL
    assert raw.step(ctx, 0.0, env["ticks"][0][1]).status == H.ERR_NOT_INITIALISED
    assert c.feasctrl_init(ctx, cfg) == H.OK
    assert c.feasctrl_last_qp(ffi.NULL, ffi.NULL, ffi.NULL, ffi.NULL) == H.ERR_NULL
    assert c.feasctrl_last_qp(ctx, ffi.NULL, ffi.NULL, ffi.NULL) == H.ERR_NOT_INITIALISED  # no tick yet
    assert raw.step(ctx, *env["ticks"][0]).status >= 0
    assert c.feasctrl_last_qp(ctx, ffi.NULL, ffi.NULL, ffi.NULL) == H.OK
    assert c.feasctrl_desired(ffi.NULL, 0.0, ffi.NULL, ffi.NULL, ffi.NULL) == H.ERR_NULL
    assert c.feasctrl_desired(ctx, 0.0, ffi.NULL, ffi.NULL, ffi.NULL) == H.OK
    assert c.feasctrl_desired(ctx, math.nan, ffi.NULL, ffi.NULL, ffi.NULL) == H.ERR_BAD_TIME
    w = ffi.new("feasctrl_real *")
    A = ffi.new("feasctrl_real[]", raw.nr * raw.ny)
    b = ffi.new("feasctrl_real[]", raw.nr)
    c.feasctrl_last_qp(ctx, A, b, ffi.NULL)
    assert c.feasctrl_width(ffi.NULL, A, b, raw.nr, ffi.NULL, w, ffi.NULL, ffi.NULL) == H.ERR_NULL
    assert c.feasctrl_width(ctx, ffi.NULL, b, raw.nr, ffi.NULL, w, ffi.NULL, ffi.NULL) == H.ERR_NULL
    assert c.feasctrl_width(ctx, A, ffi.NULL, raw.nr, ffi.NULL, w, ffi.NULL, ffi.NULL) == H.ERR_NULL
    assert c.feasctrl_width(ctx, A, b, raw.nr, ffi.NULL, ffi.NULL, ffi.NULL, ffi.NULL) == H.ERR_NULL
    for n in (0, -1, raw.nr + 1, -2**31, 2**31 - 1):
        assert c.feasctrl_width(ctx, A, b, n, ffi.NULL, w, ffi.NULL, ffi.NULL) == H.ERR_BAD_CONFIG
    a = ffi.new("feasctrl_real[]", [1.0] * raw.na)
    c.feasctrl_get_alpha(ffi.NULL, a)
    assert all(a[i] == 0 for i in range(raw.na))
    c.feasctrl_get_alpha(ctx, ffi.NULL)
    c.feasctrl_u_max(ffi.NULL)
    c.feasctrl_nominal_alpha(ffi.NULL)
    c.feasctrl_default_config(ffi.NULL)
    for s in range(-40, 41):
        msg = ffi.string(c.feasctrl_status_message(s)).decode()
        assert msg and ((msg == "unknown status code") == (s not in H.KNOWN)), (s, msg)


def test_width_utility_on_bad_rows_leaves_the_controller_alone(env):
    """feasctrl_width with NaN/Inf rows or a bad row count: a documented status, and the next ticks unchanged."""
    raw = env["raw"]
    cases = [("n", n) for n in (0, -1, raw.nr + 1)]
    cases += [(w, i, v) for w in ("A", "b", "scales") for i in (0, 4, 9) for v in (math.nan, math.inf, -math.inf)]

    def check(pair, k, case):
        ffi, c = raw.ffi, raw.c
        A = ffi.new("feasctrl_real[]", raw.nr * raw.ny)
        b = ffi.new("feasctrl_real[]", raw.nr)
        c.feasctrl_last_qp(pair.S, A, b, ffi.NULL)
        scales = ffi.new("feasctrl_real[]", [1.0] * raw.nr)
        n = raw.nr
        if case[0] == "n":
            n = case[1]
        elif case[0] == "A":
            A[case[1] * raw.ny] = case[2]
        elif case[0] == "b":
            b[case[1]] = case[2]
        else:
            scales[case[1]] = case[2]
        w = ffi.new("feasctrl_real *")
        it = ffi.new("int *")
        st = c.feasctrl_width(pair.S, A, b, n, scales if case[0] == "scales" else ffi.NULL, w, ffi.NULL, it)
        # a bad row count, and NaN/Inf in A, b or the scales (B5, fixed): refused
        return [] if st == H.ERR_BAD_CONFIG else [f"status {st}"]

    assert run_cases(env, cases, check) == 3 + 27


# -- uninitialised and corrupted contexts --------------------------------------------------


def refuses(raw, ctx, want, t, x) -> list[str]:
    out = []
    tk = raw.step(ctx, t, x)
    if tk.status not in want:
        out.append(f"step: status {tk.status}, want {want}")
    out += H.torque_problems(raw, tk, np.zeros(raw.nu))
    if tk.info_status != tk.status:
        out.append("info.status")
    st = raw.last_qp(ctx)[0]
    if st not in want:
        out.append(f"last_qp: {st}")
    if raw.alpha(ctx) != bytes(8 * raw.na):
        out.append("get_alpha is not zeros")
    return out


def test_uninitialised_contexts(env):
    rng = np.random.default_rng(3)
    size = env["raw"].size
    cases = [b"\x00" * size, b"\xff" * size] + [rng.integers(0, 256, size, dtype=np.uint8).tobytes() for _ in range(6)]

    def check(pair, k, content):
        raw = pair.raw
        raw.buf(pair.S)[:] = content
        out = refuses(raw, pair.S, {H.ERR_NOT_INITIALISED}, *env["ticks"][k])
        pair.reinit()
        return out

    assert run_cases(env, cases, check, history=0) == 8


def corrupt_cases(raw):
    """(offset, xor mask, expected statuses): every byte of the guard words, the checksum, alpha, the gait's
    alpha, omega*, enable_reset, the stance leg, u_max, and of the last torque with its checksum (have_u_last, u_last,
    u_last_check: the torque-rate term of the tick QP reads them, so a flip there is detected like a
    parameter's instead of passing unnoticed, issue 13)."""
    lay = raw.layout
    cases = [(o, m, {H.ERR_NOT_INITIALISED, H.ERR_CORRUPTED}) for o in range(raw.off_head, raw.off_head + 8)
             for m in (0x01, 0xFF)]
    spans = [lay["alpha"], lay["alpha_gait"], lay["omega_star"], lay["enable_reset"], lay["stance"], lay["u_max"],
             lay["param_check"],
             lay["guard_tail"], lay["have_u_last"], lay["u_last"], lay["u_last_check"]]
    for lo, n in spans:                 # omega*: every byte (B1, fixed), and the torque bounds
        cases += [(o, m, {H.ERR_CORRUPTED}) for o in range(lo, lo + n) for m in (0x01, 0xFF)]
    return cases


def test_corrupted_contexts(env):
    raw = env["raw"]
    cases = corrupt_cases(raw)

    def check(pair, k, case):
        off, mask, want = case
        buf = raw.buf(pair.S)
        buf[off] = bytes([buf[off][0] ^ mask])
        out = refuses(raw, pair.S, want, *env["ticks"][k])
        out += refuses(raw, pair.S, want, *env["ticks"][k])   # and it keeps refusing
        pair.reinit()
        return out

    n = run_cases(env, cases, check, history=2)
    lay = raw.layout
    last_torque = lay["have_u_last"][1] + lay["u_last"][1] + lay["u_last_check"][1]
    assert n == 2 * (8 + 2 * 8 * raw.na + 8 + 4 + 4 + 8 * raw.nu + 8 + 8 + last_torque)   # alpha and the gait's alpha
    # (the 4 + 4: enable_reset and the stance leg, which selects the model with [walking].stance_models = "per_leg")


# -- configurations ------------------------------------------------------------------------------


def bad_config_cases(raw):
    nominal = raw.nominal_alpha()
    cases = [dict(omega_star=w) for w in (-1.0, -1e-300, -5e-324, -math.inf, math.inf, -sys.float_info.max)]
    cases += [dict(enable_reset=r) for r in (2, -1, 3, 256, 2**31 - 1, -2**31)]
    for i in range(raw.na):
        for v in (math.nan, math.inf, -math.inf):
            a = nominal.copy()
            a[i] = v
            cases.append(dict(alpha0=a))
    for i in (0, raw.na - 1):                 # |alpha0_i| > 1e6 is refused at init
        for v in (np.nextafter(1e6, np.inf), -1e300):
            a = nominal.copy()
            a[i] = v
            cases.append(dict(alpha0=a))
    for i in range(raw.nu):                   # u_max must be finite and > 0
        for v in (math.nan, math.inf, 0.0, -1.0):
            um = raw.u_max.copy()
            um[i] = v
            cases.append(dict(u_max=um))
    return cases


def test_bad_configs(env):
    raw = env["raw"]
    cases = bad_config_cases(raw)

    def check(pair, k, cfg):
        out = []
        st = raw.init(pair.S, **cfg)           # on a used context: refused, left uninitialised
        if st != H.ERR_BAD_CONFIG:
            out.append(f"feasctrl_init: {st}")
        out += refuses(raw, pair.S, {H.ERR_NOT_INITIALISED}, *env["ticks"][k])
        fresh = raw.new_ctx()
        if raw.init(fresh, **cfg) != H.ERR_BAD_CONFIG:
            out.append("fresh feasctrl_init accepted it")
        pair.reinit()
        return out

    assert run_cases(env, cases, check) == 6 + 6 + 3 * raw.na + 4 + 4 * raw.nu == 111


def test_edge_configs_are_accepted(env):
    """omega* NaN means the default; 0, -0, tiny and huge finite omega* are valid. (A huge omega* with the
    reset on makes the guard fire every tick: WARN_RESET_FAILED or a reset, both documented.)"""
    raw, ticks = env["raw"], env["ticks"]
    n = 0
    for w in (math.nan, -math.nan, 0.0, -0.0, 5e-324, 1e-300, 70.0, sys.float_info.max):
        for r in (0, 1):
            pair = H.TwinPair(raw, ticks, omega_star=w, enable_reset=r)
            p, _ = pair.history(10, 3)
            assert not p, (w, r, p)
            n += 1
    assert n == 16


def test_caller_torque_bounds_hold_for_every_tick(env):
    """A valid u_max of the caller's (finite, > 0): every torque within it, the safe torque too, and the
    library keeps its own copy (the caller's array may change after init)."""
    raw, ticks = env["raw"], env["ticks"]
    ffi = raw.ffi
    n = 0
    for scale in (0.5, 1e-3, 2.0):
        for reset in (0, 1):
            um = raw.u_max * scale
            cfg, keep = raw.config(enable_reset=reset, u_max=um)
            ctx = raw.new_ctx()
            assert raw.c.feasctrl_init(ctx, cfg) == H.OK
            keep[-1][0] = math.nan                 # the caller's copy, damaged after init
            for k in range(0, 300, 37):
                t, x = ticks[k]
                x = x.copy()
                if k == 148:
                    x[1] = math.nan
                tk = raw.step(ctx, t, x)
                assert tk.status in H.KNOWN and (k != 148 or tk.status == H.ERR_BAD_STATE), (scale, reset, k, tk.status)
                assert np.all(np.isfinite(tk.u)) and np.all(np.abs(tk.u) <= um), (scale, reset, k, tk.u, um)
                n += 1
    a = ffi.new("feasctrl_real[]", raw.nu)
    raw.c.feasctrl_u_max(a)
    assert [a[i] for i in range(raw.nu)] == list(raw.u_max)   # the robot's bounds are untouched
    assert n == 6 * 9


def test_alpha0_at_the_limit_is_accepted(env):
    raw = env["raw"]
    for v in (1e6, -1e6, 5e-324):
        a = raw.nominal_alpha()
        a[:] = v
        ctx = raw.new_ctx()
        assert raw.init(ctx, alpha0=a) == H.OK, v
        tk = raw.step(ctx, *env["ticks"][0])
        assert tk.status in H.KNOWN and not H.torque_problems(raw, tk, None), (v, tk.status)


# -- errors after the model was evaluated ------------------------------------------------------


@pytest.fixture(scope="module")
def singular(env):
    s = env["s"]
    qs = driver_data.singular_configurations(s)
    assert qs, "no singular configuration found"
    return qs


def test_singular_states(env, singular):
    n = env["raw"].nx // 2
    x0 = env["s"].x0
    cases = [(t, np.r_[q, qd]) for q in singular for t, qd in ((0.0, np.zeros(n)), (0.2, x0[n:]), (0.6, -x0[n:]))]

    def check(pair, k, case):
        return bad_tick(pair, case[0], case[1], H.ERR_SINGULAR)

    assert run_cases(env, cases, check) == 3 * len(singular)


def b6_reproduces(env) -> bool:
    """B6: a second OSQP run on an intact context reads as corrupted (see the xfail test below)."""
    raw = env["raw"]
    a = raw.nominal_alpha()
    a[raw.na // raw.ny - 1] = 1e3               # output 0's top coefficient: OSQP must run again at t = 0.1
    ctx = raw.new_ctx()
    assert raw.init(ctx, alpha0=a) == H.OK
    raw.step(ctx, 0.0, env["s"].x0)
    return raw.step(ctx, 0.1, env["s"].x0).status == H.ERR_CORRUPTED


@pytest.fixture(scope="module")
def qp_failed(env):
    case = driver_data.qp_failed_case(env["s"])
    assert case is not None, ("no configuration found under which a tick's QP fails (tests/c/driver_data.py: "
                              "qp_failed_case): the ERR_QP_FAILED path is untested; if the library no longer fails "
                              "there, find another case or retire this test")
    return case


def test_qp_failure_gives_the_safe_torque(env, qp_failed):
    """ERR_QP_FAILED: the safe torque; the next tick (OSQP cold-started, README) gives the twin's torque to 1e-9 u_max."""
    raw = env["raw"]
    k, value, t1, t2, tf, tn = qp_failed
    alpha = raw.nominal_alpha()
    alpha[k] = value
    x0 = env["s"].x0
    pair = H.TwinPair(raw, env["ticks"], alpha0=alpha)
    p = pair.valid(t1, x0) + pair.valid(t2, x0)
    p += bad_tick(pair, tf, x0, H.ERR_QP_FAILED)
    a, b = raw.step(pair.S, tn, x0), raw.step(pair.T, tn, x0)
    assert a.status == b.status >= 0
    assert np.all(np.abs(a.u - b.u) <= 1e-9 * raw.u_max)
    assert not p, p


# -- the first report's bugs, fixed: their reproducers as ordinary tests ------------------------


def test_b1_every_byte_of_omega_star_is_checked(env):
    """B1 (fixed): the sign/exponent byte of omega* (70 -> -70) is in the checksum."""
    raw = env["raw"]
    ctx = raw.new_ctx()
    assert raw.init(ctx) == H.OK
    buf = raw.buf(ctx)
    off = raw.off_omega + raw.layout["omega_star"][1] - 1   # the sign/exponent byte (little-endian)
    buf[off] = bytes([buf[off][0] ^ 0x80])
    tk = raw.step(ctx, *env["ticks"][0])
    assert tk.status == H.ERR_CORRUPTED and not H.torque_problems(raw, tk, np.zeros(raw.nu))


def test_b2_error_ticks_leave_last_qp_alone(env, singular):
    """B2 (fixed): feasctrl_last_qp is the last successful tick's, whatever error ticks came after."""
    raw, ticks = env["raw"], env["ticks"]
    ctx = raw.new_ctx()
    assert raw.init(ctx) == H.OK
    assert raw.step(ctx, *ticks[5]).status >= 0
    before = raw.last_qp(ctx)
    nx = raw.nx
    t, x = ticks[6]
    bad = [(t, np.r_[singular[0], np.zeros(nx // 2)]), (math.nan, x), (t, np.full(nx, math.nan)), (t, None), (-1.0, x)]
    for bt, bx in bad:
        assert raw.step(ctx, bt, bx).status < 0
        assert raw.last_qp(ctx) == before, (bt, bx)


def test_b3_a_copied_context_is_refused_and_the_original_untouched(env):
    """B3 (fixed): the copy's solvers point into the original: it must be refused (ERR_CORRUPTED, zero torque),
    and stepping it must not change the original's next ticks."""
    raw, ticks = env["raw"], env["ticks"]
    pair = H.TwinPair(raw, ticks)
    p, k = pair.history(0, 3)
    copy = raw.new_ctx()
    raw.buf(copy)[:] = bytes(raw.buf(pair.S))
    for _ in range(2):
        tk = raw.step(copy, *ticks[200])
        assert tk.status == H.ERR_CORRUPTED and not H.torque_problems(raw, tk, np.zeros(raw.nu))
    assert raw.last_qp(copy)[0] == H.ERR_CORRUPTED
    p += pair.valid(*ticks[k]) + pair.valid(*ticks[k + 1])
    assert not p, p


def test_b5_width_of_nonfinite_rows_is_refused(env):
    """B5 (fixed): feasctrl_width refuses NaN/Inf rows with FEASCTRL_ERR_BAD_CONFIG."""
    raw = env["raw"]
    ffi, c = raw.ffi, raw.c
    ctx = raw.new_ctx()
    assert raw.init(ctx) == H.OK and raw.step(ctx, *env["ticks"][0]).status >= 0
    A = ffi.new("feasctrl_real[]", raw.nr * raw.ny)
    b = ffi.new("feasctrl_real[]", raw.nr)
    c.feasctrl_last_qp(ctx, A, b, ffi.NULL)
    b[2] = math.nan
    w = ffi.new("feasctrl_real *")
    assert c.feasctrl_width(ctx, A, b, raw.nr, ffi.NULL, w, ffi.NULL, ffi.NULL) == H.ERR_BAD_CONFIG


# -- fixed library bugs: their minimal reproducers as ordinary tests ----------------------------


def test_b6_second_osqp_run_is_not_corruption(env):
    """B6: OSQP swaps data->l/u with its work vectors; the workspace check once called that corruption."""
    assert not b6_reproduces(env)


def test_b6_fig1_bounds_closed_loop(env):
    from sim_harness.experiments import run_c
    s = env["s"]
    tr, _ = run_c(s, enable_reset=0, u_max=s.scenario.u_max)
    assert H.ERR_CORRUPTED not in set(tr.status.tolist())


def test_b7_reset_solve_keeps_last_qp(env):
    """B7: feasctrl_last_qp read the warm-start flag, which a reset solve clears."""
    raw = env["raw"]
    ffi, c = raw.ffi, raw.c
    ctx = raw.new_ctx()
    assert raw.init(ctx, enable_reset=1) == H.OK
    t, x = env["ticks"][5]
    assert raw.step(ctx, t, x).status >= 0
    before = raw.last_qp(ctx)
    a = ffi.new("feasctrl_real[]", raw.na)
    r = ffi.new("feasctrl_reset_info_t *")
    xa = ffi.new("feasctrl_real[]", [float(v) for v in x])
    assert c.feasctrl_reset_solve(ctx, t, xa, a, r) >= 0
    assert raw.last_qp(ctx) == before          # "without changing the context's controller state"


def test_b7_qp_failure_keeps_last_qp(env):
    raw = env["raw"]
    alpha = raw.nominal_alpha()
    alpha[2 * (raw.na // raw.ny) - 1] = 1e6      # output 1's top coefficient
    ctx = raw.new_ctx()
    x0 = env["s"].x0
    assert raw.init(ctx, alpha0=alpha) == H.OK
    sts = [raw.step(ctx, t, x0).status for t in (0.2, 0.3)]
    assert min(sts) >= 0
    before = raw.last_qp(ctx)
    assert raw.step(ctx, 0.4, x0).status == H.ERR_QP_FAILED
    assert raw.last_qp(ctx) == before
