"""The C width LP (11) against HiGHS, on random and on trajectory instances."""

from __future__ import annotations

import numpy as np
import pytest

from sim_harness.library import CController
from sim_harness.reference import width_of
from sim_harness.closed_loop import run_step


def c_width(lib, ctx, A, b, normalized=False, scales=None):
    nr, m = A.shape
    w = lib.ffi.new("feasctrl_real *")
    it = lib.ffi.new("int *")
    mu = lib.array(m)
    if normalized:
        scales = np.linalg.norm(A, axis=1)
    sc = lib.array(scales) if scales is not None else lib.ffi.NULL
    st = lib.lib.feasctrl_width(ctx, lib.array(A.ravel()), lib.array(b), nr, sc, w, mu, it)
    return st, float(w[0]), lib.to_numpy(mu, m), int(it[0])


def fraction_scales(A, V, c3_over_eps, u_max):
    """The normalised width's row scales by its definition (docs/feasibility.md, "The width near eta = 0"): the CLF
    row's margin in V-rate units ((c3/eps) V), the torque rows in fractions of each joint's u_max."""
    return np.r_[c3_over_eps * V, u_max, u_max]


def agree(wc, wh):
    if np.isinf(wh) or np.isinf(wc):
        return wc == wh
    return abs(wc - wh) <= 1e-6 * max(1.0, abs(wh))


def random_instances(lib, count, seed):
    rng = np.random.default_rng(seed)
    nr, m = lib.nrows, lib.ny
    out = []
    for k in range(count):
        kind = k % 4
        if kind == 0:      # generic dense rows
            A = rng.normal(size=(nr, m)) * rng.choice([0.01, 1.0, 100.0])
            b = rng.normal(size=nr) * rng.choice([0.1, 10.0])
        elif kind == 1:    # the controller's structure: a CLF row and +-N box rows
            N = rng.normal(size=(m, m)) * 10
            u0 = rng.normal(size=m) * 50
            um = rng.uniform(20, 150, m)
            a = rng.normal(size=m) * rng.choice([1e-3, 1.0, 1e3])
            A = np.vstack([a, N, -N])
            b = np.r_[rng.normal() * rng.choice([1e-3, 1.0, 1e3]), um - u0, um + u0]
        elif kind == 2:    # a zero CLF row (eta = 0) and b_CLF of either sign
            N = rng.normal(size=(m, m)) * 10
            u0 = rng.normal(size=m) * 30
            A = np.vstack([np.zeros(m), N, -N])
            b = np.r_[rng.choice([-1.0, 0.0, 1.0]) * rng.uniform(0, 1), 100 - u0, 100 + u0]
        else:              # fewer independent directions: duplicated and parallel rows
            base = rng.normal(size=(3, m))
            A = base[rng.integers(0, 3, nr)] * rng.uniform(0.5, 2.0, (nr, 1)) * rng.choice([-1, 1], (nr, 1))
            b = rng.normal(size=nr)
        out.append((A, b))
    return out


@pytest.mark.parametrize("normalized", [False, True])
def test_width_matches_highs_on_random_instances(lib2d, normalized):
    ctx = lib2d.ffi.new("feasctrl_t *")
    bad = []
    for A, b in random_instances(lib2d, 600, seed=5 + normalized):
        st, wc, mu, _ = c_width(lib2d, ctx, A, b, normalized)
        wh = width_of(A, b, normalized=normalized)
        if not (st == 0 and agree(wc, wh)):
            bad.append((st, wc, wh))
    assert not bad, bad[:5]


def test_width_point_is_a_certificate(lib2d):
    """The returned centre mu attains the width: every row holds with slack >= width."""
    ctx = lib2d.ffi.new("feasctrl_t *")
    for A, b in random_instances(lib2d, 200, seed=9):
        st, wc, mu, _ = c_width(lib2d, ctx, A, b)
        if np.isfinite(wc):
            assert np.max(A @ mu + wc - b) <= 1e-9 * (1 + np.max(np.abs(b)) + np.max(np.abs(A @ mu)))


def test_width_on_trajectory_instances(lib2d, robot2d, scenario2d, x0_2d):
    """Every tick's rows of a closed-loop step (from feasctrl_last_qp): the tick's own (normalised:
    fractions of u_max, the CLF row in V-rate units) width, the paper's, and the rows' Chebyshev radius."""
    from sim_harness.reference import ReferenceController
    ctrl = CController(lib2d, enable_reset=0)
    rows = []
    ref = ReferenceController(robot2d)
    c3_over_eps = ref.c3 / robot2d.spec.epsilon

    def grab(t, x, u, info):
        A, b, _ = ctrl.last_qp()
        rows.append((A, b, info.width, info.V))

    run_step(ctrl, robot2d, scenario2d, x0_2d + 0.01, on_tick=grab)
    assert len(rows) > 300
    ctx = lib2d.ffi.new("feasctrl_t *")
    assert robot2d.spec.width_mode == "normalized"
    for A, b, w_tick, V in rows:
        sc = fraction_scales(A, V, c3_over_eps, robot2d.u_max)
        assert agree(w_tick, width_of(A, b, sc)), (w_tick, width_of(A, b, sc))
        assert w_tick <= 1 + 1e-12     # no joint's torque more than its whole range from its bound
        st, wp, _, _ = c_width(lib2d, ctx, A, b)
        assert st == 0 and agree(wp, width_of(A, b))
        st, wn, _, _ = c_width(lib2d, ctx, A, b, normalized=True)
        assert st == 0 and agree(wn, width_of(A, b, normalized=True))


def test_width_edge_cases(lib2d):
    ctx = lib2d.ffi.new("feasctrl_t *")
    m = lib2d.ny
    # One row cannot bound w: unbounded.
    A = np.zeros((1, m)); A[0, 0] = 1.0
    st, w, _, _ = c_width(lib2d, ctx, A, np.array([1.0]))
    assert st == 0 and w == np.inf
    # A box |mu_i| <= 2: width 2 (the row w >= 0 is left out, so it is the half-width).
    A = np.vstack([np.eye(m), -np.eye(m)])
    st, w, mu, _ = c_width(lib2d, ctx, A, np.full(2 * m, 2.0))
    assert st == 0 and np.isclose(w, 2.0) and np.allclose(mu, 0.0)
    # An empty box: mu_0 <= -1 and -mu_0 <= -1: width -1.
    A = np.zeros((2, m)); A[0, 0], A[1, 0] = 1.0, -1.0
    A = np.vstack([A, np.eye(m)[1:], -np.eye(m)[1:]])
    b = np.r_[-1.0, -1.0, np.full(2 * (m - 1), 5.0)]
    st, w, _, _ = c_width(lib2d, ctx, A, b)
    assert st == 0 and np.isclose(w, -1.0)
    # Normalised: a zero row with b < 0 empties the set for every w.
    A = np.vstack([np.zeros(m), np.eye(m), -np.eye(m)])
    st, w, _, _ = c_width(lib2d, ctx, A, np.r_[-1.0, np.ones(2 * m)], normalized=True)
    assert st == 0 and w == -np.inf


def test_negative_scales_are_refused(lib2d):
    """B8: a negative scale would flip its row; refused. Zero marks a zero-norm row (see the edge cases)."""
    ctx = lib2d.ffi.new("feasctrl_t *")
    m = lib2d.ny
    A = np.vstack([np.eye(m), -np.eye(m)])
    b = np.full(2 * m, 2.0)
    sc = np.ones(2 * m)
    assert c_width(lib2d, ctx, A, b, scales=sc)[0] == 0
    sc[3] = -1.0
    assert c_width(lib2d, ctx, A, b, scales=sc)[0] == -4


@pytest.mark.parametrize("robot", ["biped2d", "biped3d"])
def test_warm_started_tick_width_equals_a_cold_solve(robot):
    """The tick's width LP starts from the last tick's optimal basis (width_lp_warm.c feasctrl_width_lp_warm).
    On every tick of a closed-loop step under the scenario's bounds, its width equals a cold solve
    (feasctrl_width, two phases from scratch) of the same rows, scaled by the reference
    (ReferenceController.width_rows); and the warm start is really taken: no pivot on most ticks,
    a few on the others (in all, under 5 % of a cold solve's), a cold solve's count on the first."""
    from sim_harness.experiments import setup
    from sim_harness.reference import ReferenceController

    s = setup(robot)
    um = s.scenario.u_max if s.scenario.u_max is not None else s.robot.u_max
    ctrl = CController(s.lib, enable_reset=1, u_max=um)
    ref = ReferenceController(s.robot, u_max=um)
    ctx = s.lib.ffi.new("feasctrl_t *")
    out = []

    def grab(t, x, u, info):
        A, b, _ = ctrl.last_qp()
        _, _, d = ref.constraint_rows(t, x)
        As, bs = ref.width_rows(A, b, dict(V=info.V, A_u=d["A_u"]))
        st, wc, _, it = c_width(s.lib, ctx, As, bs)
        out.append((info.width, wc, int(info.lp_iter), it, st))

    run_step(ctrl, s.robot, s.scenario, s.x0, on_tick=grab)
    a = np.array(out)
    assert len(a) > 300 and np.all(a[:, 4] == 0)
    rel = np.abs(a[:, 0] - a[:, 1]) / np.maximum(1.0, np.abs(a[:, 1]))
    assert rel.max() <= 1e-9, (int(np.argmax(rel)), rel.max())
    warm, cold = a[1:, 2], a[1:, 3]
    assert a[0, 2] == a[0, 3] > 5                      # the first tick has no basis: a cold solve
    # The warm start's pivots, in aggregate: per-tick fractions move with the chaotic loop's rounding
    # (biped3d, 3 runs 1e-6 apart on 2026-12-20: pivot-free on 78-81 % of ticks, <= 3 pivots on 97.8-98.5 %),
    # the total does not (warm / cold 2.0-2.4 % on biped3d, 0.03 % on biped2d; a cold solve's median 47 / 13).
    assert np.median(warm) == 0                         # the last basis still optimal on most ticks
    assert np.median(cold) > 5 and warm.sum() <= 0.05 * cold.sum(), (warm.sum(), cold.sum())
    # No tick after the first is solved cold: a basis that is neither feasible nor dual feasible is
    # repaired by a phase 1 from it (biped3d 2026-12-20: at most 25 pivots, where a cold solve takes a
    # median 47; before the repair such ticks took a cold solve's 37-65, the M7's dearest widths).
    assert warm.max() < np.median(cold), (int(np.argmax(warm)) + 1, warm.max(), np.median(cold))


@pytest.mark.parametrize("robot", ["biped2d", "biped3d"])
def test_width_rows_in_normalised_torque_give_the_same_width(robot, tmp_path):
    """The float build solves the tick's width LP on its rows in normalised torque u~ = u / u_max
    (width_scale.c feasctrl_width_rows_torque; FEASCTRL_WIDTH_TORQUE_SPACE, on with FEASCTRL_USE_FLOAT):
    torque rows +-e_i, the contact and CLF rows through D's Cholesky factor instead of N = A_io^-1.
    mu -> u~ is affine and one to one and every row keeps its scale, so the width is the same: the
    double build with that switch on gives the double build's widths to rounding, and its torques and
    statuses, on every tick of a recorded hybrid run (the host replay program on both libraries, one
    process each). The widths are not bit for bit the same: the switch took effect."""
    import importlib.util
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    spec = importlib.util.spec_from_file_location("fwtools", root / "firmware" / "fwtools.py")
    fw = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("fwtools", fw)
    spec.loader.exec_module(fw)

    build = f"build/{robot}-torque-space"
    from conftest import file_lock
    with file_lock(root / f"{build}.lock"):
        r = subprocess.run(["make", "--no-print-directory", "build", f"ROBOT={robot}", f"BUILD={build}",
                            "EXTRA_CFLAGS=-DFEASCTRL_WIDTH_TORQUE_SPACE=1"], cwd=root, capture_output=True, text=True)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    trace, s, cfg = fw.record(robot, hybrid=True)
    samples = tmp_path / "samples.bin"
    fw.write_samples(samples, trace.t, trace.x, s.lib.nu, cfg)
    runs = {}
    for name, b in (("mu", f"build/{robot}"), ("torque", build)):
        exe = tmp_path / f"replay-{name}"
        subprocess.run(["cc", "-std=c99", "-O2", f"-I{root / b / 'include'}", str(root / "firmware" / "replay.c"),
                        str(root / "firmware" / "plat_host.c"), str(root / b / "lib" / "libfeasctrl.a"), "-lm",
                        "-o", str(exe)], check=True)
        runs[name] = fw.run_host(exe, samples, tmp_path / name)
    a, t = runs["mu"], runs["torque"]
    assert np.array_equal(a.u, trace.u) and len(a.u) > 300      # the reference replays the recorded run
    u_max = cfg.bounds(s.lib)
    fin = np.isfinite(a.width)
    assert np.array_equal(fin, np.isfinite(t.width))
    rel = np.abs(t.width - a.width)[fin] / np.maximum(1.0, np.abs(a.width[fin]))
    assert rel.max() <= 1e-9, rel.max()
    assert rel.max() > 0
    assert np.all(np.abs(t.u - a.u) <= 1e-9 * u_max)
    assert np.array_equal(t.status, a.status) and np.array_equal(t.reset, a.reset)
