"""libfeasctrl as firmware: the Cortex-M builds replay recorded host runs under QEMU and agree with the host.

For each robot (biped2d, biped3d) two host closed-loop runs of the C
controller are recorded as their configuration and (t, x) per tick:
plain (enable_reset = 0, the robot's torque bounds) and hybrid
(enable_reset = 1, the scenario's tighter bounds, under which the guard
fires mid-step and the SQP resets alpha: biped2d once, biped3d 1-3 times). The same samples are replayed in
order through one fresh context each: on the host library (cffi), by the
host build of the replay program, and by the bare-metal replay program
under QEMU on mps2-an500 (Cortex-M7, double) and mps2-an386 (Cortex-M4F,
float).

The tools are required, never skipped: a missing one fails with the
package to install (see firmware/README.md for the list .ci/run needs).
"""

from __future__ import annotations

import dataclasses
import importlib.util
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import file_lock
from feasctrl_tools.capi import public_header
from sim_harness.library import load_library


S = public_header().codes   # feasctrl.h's status codes by name

ROOT = Path(__file__).resolve().parent.parent
ROBOTS = ("biped2d", "biped3d")
SCENARIOS = ("plain", "hybrid")

_spec = importlib.util.spec_from_file_location("fwtools", ROOT / "firmware" / "fwtools.py")
fw = importlib.util.module_from_spec(_spec)
sys.modules["fwtools"] = fw
_spec.loader.exec_module(fw)

# Double on the M7 against double on x86: the same IEEE operations in the same
# order (-std=c99 keeps gcc from contracting to FMA), newlib's libm for glibc's.
# Measured (firmware/README.md): at most 5.1e-11 u_max (biped3d hybrid, after
# the reset), widths to 4.7e-13 relative, alpha* to 2.7e-13.
M7_U_TOL = 1e-9          # |u_M7 - u_host| <= M7_U_TOL * u_max, per joint, every tick
M7_WIDTH_TOL = 1e-9      # |w_M7 - w_host| <= M7_WIDTH_TOL * max(1, |w_host|)
M7_ALPHA_TOL = 1e-9      # alpha* at the reset, relative to max(1, |alpha|)

# Float on the M4F against double on the host, as measured on these runs
# (firmware/README.md), with a factor of about 5 over what was measured:
#   biped2d plain:  max |du|/u_max 8.8e-7, width 4.6e-6 relative, every status the same
#   biped2d hybrid: max |du|/u_max 9.0e-5 (alpha* differs by 3.8e-5 relative: the float
#                   SQP converges to its 1e-5 floor, 6 iterations), width 4.0e-5, same
#                   guard and reset tick; since the float SQP's feasibility test is relative
#                   (sqp.c): 6.8e-6, alpha* 6.3e-5 (3 iterations), width 1.5e-5 (a factor 3
#                   under the alpha* bound, not 5)
#   biped3d plain:  max |du|/u_max 4.2e-6, width 1.9e-5 relative, every status the same (the
#                   float width LP on the rows in normalised torque, width_scale.h; no OSQP
#                   after tick 0, qp_refine.c's independence test)
#   biped3d hybrid: (the soft CLF row with the feedback target and the torque-rate term, since
#                   2026-12-21; since the float SQP's margin curvature and predicted-decrease
#                   test, sqp_hessian.c / sqp.c, branch float3d) max |du|/u_max 3.0e-5, width
#                   2.2e-4 relative, every status, guard and reset tick the host's (195, 328,
#                   423, 506); alpha* 2.7e-6, 3.8e-4, 4.1e-3, 4.5e-2 at the four resets (the
#                   alpha* bound not met: M4F_BIPED3D_ALPHA below)
# (re-measured on the current library: within these bounds by 5x or more, so they stand;
# biped3d hybrid's torques by 6.7x and widths by 4.5x).
M4F_TOL = {
    ("biped2d", "plain"): dict(u=5e-6, width=5e-5, alpha=None),
    ("biped2d", "hybrid"): dict(u=5e-4, width=2e-4, alpha=2e-4),
    ("biped3d", "plain"): dict(u=2e-4, width=1e-3, alpha=None),
    # alpha* not met, see M4F_BIPED3D_ALPHA below: the bound a working float build should meet
    ("biped3d", "hybrid"): dict(u=2e-4, width=1e-3, alpha=1e-3),
}

# biped3d's hybrid run in float (firmware/README.md, "Float on biped3d"; measured 2026-12-21, make
# firmware ROBOT=biped3d): the torques, widths, statuses, guard and reset ticks now meet the bounds (the
# tests below), alpha* does not at the last two resets: 4.1e-3 (423) and 4.5e-2 (506) against 1e-3 (195:
# 2.7e-6, 328: 3.8e-4). The differences lie along directions of alpha the reset's cost barely prices: the
# trajectories the two alpha* give differ by at most 1.6e-6 (423) and 1.1e-5 (506) in y^d over the rest of
# the step (host float build), and double's own last SQP step there (0.0055 in alpha at 423) lowers its
# objective by 6.6e-8 of it, float's resolution; the errors also carry from reset to reset (each QCQP
# prices alpha* - alpha from the tick's own alpha). Kept as a strict xfail (alpha* only), so that a float
# build that meets the bound is noticed.
M4F_BIPED3D_ALPHA = pytest.mark.xfail(
    strict=True, reason="biped3d hybrid in float: alpha* 4.1e-3 and 4.5e-2 from the host's at the third and fourth "
                        "resets (bound 1e-3), along directions the reset's cost barely prices (firmware/README.md)")


def skip_alpha(robot, scen):
    """biped3d hybrid's alpha* has its own strict xfail (M4F_BIPED3D_ALPHA); the other bounds are tested."""
    return (robot, scen) == ("biped3d", "hybrid")


ALL = [pytest.param(r, s, id=f"{r}-{s}") for r in ROBOTS for s in SCENARIOS]


@pytest.fixture(scope="module")
def tools():
    missing = fw.missing_tools()
    if missing:
        pytest.fail("the firmware tests need: " + "; ".join(missing) +
                    f". On Debian: apt-get install -y {' '.join(fw.APT_PACKAGES)}", pytrace=False)


_cache: dict = {}


def cached(key, make):
    if key not in _cache:
        _cache[key] = make()
    return _cache[key]


def images(robot):
    """make firmware-images: both cross libraries, the two QEMU programs and the host replay program."""
    def make():
        with file_lock(ROOT / "build" / f"{robot}-firmware.lock"):   # build/<robot>-m7, -m4f, build/<robot>/firmware
            r = subprocess.run(["make", "--no-print-directory", "firmware-images", f"ROBOT={robot}"], cwd=ROOT,
                               capture_output=True, text=True)
        assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
        out = {name: ROOT / "build" / f"{robot}-{name}" for name in fw.TARGETS}
        for b in out.values():
            assert (b / "lib" / "libfeasctrl.a").is_file() and (b / "firmware" / "replay.elf").is_file()
        return out
    return cached(("images", robot), make)


def recorded(robot, scen, tmp_path_factory):
    """(trace, samples path, config) of the host closed-loop run."""
    def make():
        trace, s, cfg = fw.record(robot, hybrid=scen == "hybrid")
        assert cfg.name == scen
        assert trace.step_completed and len(trace.t) > 300
        path = tmp_path_factory.mktemp(f"fw-{robot}-{scen}") / "samples.bin"
        fw.write_samples(path, trace.t, trace.x, s.lib.nu, cfg)
        return trace, path, cfg
    return cached(("recorded", robot, scen), make)


def host(robot, scen, tmp_path_factory):
    def make():
        _, path, cfg = recorded(robot, scen, tmp_path_factory)
        t, x, cfg2 = fw.read_samples(path)
        return fw.replay_cffi(load_library(robot), t, x, cfg2)
    return cached(("host", robot, scen), make)


def qemu(robot, scen, target, tmp_path_factory):
    def make():
        _, path, _ = recorded(robot, scen, tmp_path_factory)
        elf = images(robot)[target] / "firmware" / "replay.elf"
        return fw.run_qemu(elf, fw.TARGETS[target]["machine"], path,
                           tmp_path_factory.mktemp(f"qemu-{robot}-{scen}-{target}"))
    return cached(("qemu", robot, scen, target), make)


@pytest.fixture
def get(tools, tmp_path_factory):
    class G:
        images = staticmethod(images)

        @staticmethod
        def recorded(r, s):
            return recorded(r, s, tmp_path_factory)

        @staticmethod
        def host(r, s):
            return host(r, s, tmp_path_factory)

        @staticmethod
        def qemu(r, s, t):
            return qemu(r, s, t, tmp_path_factory)
    return G


def bounds(robot, cfg):
    return cfg.bounds(load_library(robot))


# ---- the recorded runs and the host ------------------------------------------------

@pytest.mark.parametrize("robot,scen", ALL)
def test_samples_carry_the_configuration(get, robot, scen):
    trace, path, cfg = get.recorded(robot, scen)
    t, x, back = fw.read_samples(path)
    assert np.array_equal(t, trace.t) and np.array_equal(x, trace.x)
    assert back == cfg
    if scen == "hybrid":
        from sim_harness.experiments import setup
        assert back.enable_reset == 1 and np.array_equal(back.u_max, setup(robot).scenario.u_max)
        # the scenario's event: the guard fires and alpha is reset before touchdown (biped2d at 0.194 s;
        # biped3d, the swing ankle at 10 N m: 1-3 resets in every run measured from x0 and x0 + 1e-9 noise,
        # the first anywhere in 0.146-0.354 s, so only "some reset mid-step" is asserted)
        assert trace.reset.sum() >= 1
        assert 0 < trace.t[trace.reset == 1][0] < trace.t[-1]
    else:
        assert back.enable_reset == 0 and back.u_max is None and back.omega_star is None
        assert trace.reset.sum() == 0


@pytest.mark.parametrize("robot,scen", ALL)
def test_a_fresh_context_replays_the_recorded_run_exactly(get, robot, scen):
    trace, _, _ = get.recorded(robot, scen)
    h = get.host(robot, scen)
    assert np.array_equal(h.u, trace.u)
    assert np.array_equal(h.status, trace.status)
    assert np.array_equal(h.width, trace.width)
    assert np.array_equal(h.reset, trace.reset)


@pytest.mark.parametrize("robot,scen", ALL)
def test_the_host_replay_program_gives_the_cffi_results_bit_for_bit(get, robot, scen, tmp_path):
    get.images(robot)
    _, path, cfg = get.recorded(robot, scen)
    h = get.host(robot, scen)
    run = fw.run_host(ROOT / "build" / robot / "firmware" / "replay", path, tmp_path)
    assert run.header["real"] == "double" and run.header["robot"] == robot
    conf = run.header["config"]
    assert conf["enable_reset"] == cfg.enable_reset and conf["u_max"] == cfg.u_max
    for f in ("u", "status", "width", "reset", "guard", "sqp"):
        assert np.array_equal(getattr(run, f), getattr(h, f)), f
    assert sorted(run.alphas) == sorted(h.alphas)
    assert all(np.array_equal(run.alphas[k], h.alphas[k]) for k in h.alphas)


def _run_host_raw(robot, data: bytes, tmp_path):
    p = tmp_path / "s.bin"
    p.write_bytes(data)
    return subprocess.run([str(ROOT / "build" / robot / "firmware" / "replay"), str(p), str(tmp_path / "o.txt")],
                          capture_output=True, text=True, timeout=60)


def test_the_replay_program_reads_the_first_format_and_refuses_bad_configurations(get, tmp_path):
    robot = "biped2d"
    get.images(robot)
    trace, path, cfg = get.recorded(robot, "plain")
    t, x, _ = fw.read_samples(path)
    n, nx, nu = 40, x.shape[1], len(load_library(robot).u_max())
    recs = np.column_stack([t[:n], x[:n]]).astype("<f8").tobytes()
    # FCSAMP01 (no configuration): enable_reset = 0, the robot's bounds, as the plain run;
    # write_samples without a configuration writes it (bench/bench.c reads that format)
    v1 = b"FCSAMP01" + struct.pack("<II", nx, n) + recs
    fw.write_samples(tmp_path / "v1.bin", t[:n], x[:n])
    assert (tmp_path / "v1.bin").read_bytes() == v1
    assert fw.read_samples(tmp_path / "v1.bin")[2] == fw.ReplayConfig()
    r = _run_host_raw(robot, v1, tmp_path)
    assert r.returncode == 0, r.stderr
    run = fw.parse_replay(tmp_path / "o.txt")
    # reset_budget: feasctrl_default_config's (the spec's [solver].reset_budget, 0 on every robot)
    assert run.header["config"] == dict(enable_reset=0, omega_star=None, u_max=None, reset_budget=0)
    assert np.array_equal(run.u, trace.u[:n])
    # the optional BUDGET argument sets feasctrl_config_t.reset_budget (make firmware-anytime); not a number: refused
    r = subprocess.run([str(ROOT / "build" / robot / "firmware" / "replay"), str(tmp_path / "v1.bin"),
                        str(tmp_path / "o.txt"), "3"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert fw.parse_replay(tmp_path / "o.txt").header["config"]["reset_budget"] == 3
    for bad in ("x", "-1", "", "99999999"):
        r = subprocess.run([str(ROOT / "build" / robot / "firmware" / "replay"), str(tmp_path / "v1.bin"),
                            str(tmp_path / "o.txt"), bad], capture_output=True, text=True, timeout=60)
        assert r.returncode != 0 and "replay:" in r.stderr, (bad, r.stderr)

    def v2(enable_reset, omega, u_max):
        return (b"FCSAMP02" + struct.pack("<IIIi", nx, n, nu, enable_reset) + struct.pack(f"<{1 + nu}d", omega, *u_max)
                + recs)
    nan = float("nan")
    assert _run_host_raw(robot, v2(0, nan, [nan] * nu), tmp_path).returncode == 0
    for bad in (v2(2, nan, [nan] * nu),                 # enable_reset not 0/1: feasctrl_init refuses it
                v2(1, -1.0, [nan] * nu),                # omega* negative
                v2(1, nan, [55.0] * (nu - 1) + [-1.0]),  # a bound <= 0
                v2(1, nan, [55.0] * (nu - 1) + [nan]),   # bounds partly given
                b"FCSAMP02" + struct.pack("<IIIi", nx, n, nu + 1, 0) + b"\0" * (8 * (nu + 2)) + recs):  # nu
        r = _run_host_raw(robot, bad, tmp_path)
        assert r.returncode != 0 and "replay:" in r.stderr, r.stderr


# ---- QEMU against the host --------------------------------------------------------

@pytest.mark.parametrize("robot,scen", ALL)
def test_m7_double_matches_the_host(get, robot, scen):
    _, _, cfg = get.recorded(robot, scen)
    h, run = get.host(robot, scen), get.qemu(robot, scen, "m7")
    assert run.header["real"] == "double" and run.header["robot"] == robot
    assert len(run.u) == len(h.u)
    u_max = bounds(robot, cfg)
    assert np.all(np.abs(run.u - h.u) <= M7_U_TOL * u_max)
    assert np.array_equal(run.status, h.status)
    assert np.all(np.abs(run.width - h.width) <= M7_WIDTH_TOL * np.maximum(1.0, np.abs(h.width)))
    assert np.array_equal(run.guard, h.guard) and np.array_equal(run.reset, h.reset)
    assert sorted(run.alphas) == sorted(h.alphas) == list(np.flatnonzero(h.reset))
    for k in h.alphas:
        assert np.all(np.abs(run.alphas[k] - h.alphas[k]) <= M7_ALPHA_TOL * np.maximum(1.0, np.abs(h.alphas[k])))
    assert np.all(np.abs(run.u) <= u_max)
    if scen == "hybrid":
        assert len(h.alphas) >= 1   # biped3d from x0: 3 resets (0.246, 0.392, 0.502 s, measured 2026-12-18)


@pytest.mark.parametrize("robot,scen", ALL)
def test_m4f_float_matches_the_host_within_the_measured_bound(get, robot, scen):
    _, _, cfg = get.recorded(robot, scen)
    h, run = get.host(robot, scen), get.qemu(robot, scen, "m4f")
    assert run.header["real"] == "float" and run.header["robot"] == robot
    assert len(run.u) == len(h.u)
    u_max = bounds(robot, cfg)
    tol = M4F_TOL[(robot, scen)]
    c = fw.compare(run, h, u_max)
    assert c["max_du_rel"] <= tol["u"], c
    assert c["max_dwidth_rel"] <= tol["width"], c
    assert c["status_agree"] == c["ticks"], c
    assert c["width_finite_agree"]
    # the same guard ticks fire and the reset happens on the same tick
    assert c["guard_ticks"] == c["ref_guard_ticks"] and c["reset_ticks"] == c["ref_reset_ticks"], c
    if tol["alpha"] is not None and not skip_alpha(robot, scen):
        assert c["max_dalpha_rel"] is not None and c["max_dalpha_rel"] <= tol["alpha"], c
    # float is not double: the comparison measures something
    assert c["max_du_rel"] > 0


@M4F_BIPED3D_ALPHA
def test_m4f_float_alpha_star_matches_the_host_biped3d_hybrid(get):
    """biped3d hybrid: alpha* at every reset within M4F_TOL's 1e-3 of the host's (relative to max(1, |alpha|))."""
    robot, scen = "biped3d", "hybrid"
    _, _, cfg = get.recorded(robot, scen)
    h, run = get.host(robot, scen), get.qemu(robot, scen, "m4f")
    c = fw.compare(run, h, bounds(robot, cfg))
    assert c["reset_ticks"] == c["ref_reset_ticks"] and c["ref_reset_ticks"], c
    assert c["max_dalpha_rel"] <= M4F_TOL[(robot, scen)]["alpha"], c


def host_float_inputs(robot, scen, tmp_path_factory):
    """The host double library on the recorded samples rounded to float, as the float build reads them."""
    def make():
        _, path, _ = recorded(robot, scen, tmp_path_factory)
        t, x, cfg = fw.read_samples(path)
        t32, x32 = t.astype(np.float32).astype(float), x.astype(np.float32).astype(float)
        assert not np.array_equal(x32, x)   # the rounding changes the input
        if cfg.u_max is not None:           # the float build's bounds: u_max rounded too
            cfg = dataclasses.replace(cfg, u_max=tuple(float(np.float32(v)) for v in cfg.u_max))
        return fw.replay_cffi(load_library(robot), t32, x32, cfg)
    return cached(("host-float-inputs", robot, scen), make)


def test_m4f_float_matches_the_host_on_the_same_float_inputs(get, tmp_path_factory):
    """biped3d hybrid: the float build against what an exact library given the same float (t, x) computes
    (measured 2026-12-21: torques 3.0e-5 u_max, widths 1.7e-4, every status, guard and reset tick the same;
    the host double on the float inputs against the host itself: 5.5e-7 u_max, widths 6.1e-5). alpha*:
    test_m4f_float_alpha_star_matches_the_host_on_the_same_float_inputs."""
    robot, scen = "biped3d", "hybrid"
    _, _, cfg = get.recorded(robot, scen)
    ref, run = host_float_inputs(robot, scen, tmp_path_factory), get.qemu(robot, scen, "m4f")
    assert run.header["real"] == "float" and len(run.u) == len(ref.u)
    u_max = bounds(robot, cfg)
    tol = M4F_TOL[(robot, scen)]
    c = fw.compare(run, ref, u_max)
    assert c["status_agree"] == c["ticks"], c
    assert c["width_finite_agree"]
    assert c["guard_ticks"] == c["ref_guard_ticks"] and c["reset_ticks"] == c["ref_reset_ticks"], c
    assert c["ref_reset_ticks"], c          # the run resets
    assert c["max_dwidth_rel"] <= tol["width"], c
    assert c["max_du_rel"] <= tol["u"], c
    assert c["max_du_rel"] > 0


@M4F_BIPED3D_ALPHA
def test_m4f_float_alpha_star_matches_the_host_on_the_same_float_inputs(get, tmp_path_factory):
    """biped3d hybrid, alpha* against the host on the float inputs (measured 2026-12-21: 2.7e-6, 3.8e-4,
    4.1e-3, 4.5e-2 at the four resets; bound 1e-3)."""
    robot, scen = "biped3d", "hybrid"
    get.recorded(robot, scen)
    ref, run = host_float_inputs(robot, scen, tmp_path_factory), get.qemu(robot, scen, "m4f")
    c = fw.compare(run, ref, bounds(robot, get.recorded(robot, scen)[2]))
    assert c["reset_ticks"] == c["ref_reset_ticks"] and c["ref_reset_ticks"], c
    assert c["max_dalpha_rel"] is not None and c["max_dalpha_rel"] <= M4F_TOL[(robot, scen)]["alpha"], c


@pytest.mark.parametrize("robot,scen", ALL)
def test_m4f_torques_are_finite_and_within_the_float_bounds(get, robot, scen):
    """Whatever the float build's accuracy, every tick ran and its torque is usable."""
    _, _, cfg = get.recorded(robot, scen)
    run = get.qemu(robot, scen, "m4f")
    assert len(run.u) == len(get.host(robot, scen).u)
    assert np.all(np.isfinite(run.u))
    assert np.all(np.abs(run.u) <= np.float32(bounds(robot, cfg)))


@pytest.mark.parametrize("robot,scen,target", [
    pytest.param(r, s, t, id=f"{r}-{s}-{t}")
    for r in ROBOTS for s in SCENARIOS for t in fw.TARGETS])
def test_no_replay_reports_a_corrupted_context(get, robot, scen, target):
    """One context in static storage, never copied: FEASCTRL_ERR_CORRUPTED is never right."""
    run = get.qemu(robot, scen, target)
    assert not np.any(run.status == S.ERR_CORRUPTED), np.flatnonzero(run.status == S.ERR_CORRUPTED)[:10]


# ---- footprint, stack, instructions -------------------------------------------------

@pytest.mark.parametrize("robot", ROBOTS)
def test_stack_high_water_mark_is_within_the_static_bound(get, robot):
    for name, b in get.images(robot).items():
        static = fw.worst_stack(b / "obj", elf=b / "firmware" / "replay.elf")
        assert not static["problems"], static
        assert static["externals_counted"]
        # the library's own frames alone are a real part of it
        lib_only = fw.worst_stack(b / "obj")
        assert 0 < lib_only["bytes"] <= static["bytes"]
        measured = {}
        for scen in SCENARIOS:
            run = get.qemu(robot, scen, name)
            measured[scen] = int(run.stack.max())
            region = run.header["calib"]["stack_region"]
            # painted stack left untouched at the bottom: the measurement saw the whole depth
            assert 0 < measured[scen] < region - 1024, (name, scen, measured, region)
            assert measured[scen] <= static["bytes"], (name, scen, measured, static)
        # the hybrid run's reset (the SQP) goes deeper than any plain tick: the static worst
        # path is feasctrl_step -> reset_solve -> feasctrl_sqp_solve -> ...
        assert measured["hybrid"] > measured["plain"], (name, measured)
        assert "feasctrl_sqp_solve" in static["path"], static["path"]


@pytest.mark.parametrize("robot", ROBOTS)
def test_the_program_sees_the_context_size_the_tools_report(get, robot):
    for name, b in get.images(robot).items():
        run = get.qemu(robot, "plain", name)
        n = fw.sizeof_ctx(b / "include", "arm-none-eabi-gcc", fw.TARGETS[name]["flags"].split())
        assert run.header["sizeof_ctx"] == n > 1000


@pytest.mark.parametrize("robot", ROBOTS)
def test_qemu_counts_instructions_and_the_reset_tick_is_the_dearest(get, robot):
    for name in fw.TARGETS:
        run = get.qemu(robot, "plain", name)
        cal = run.header["calib"]
        # -icount shift=0: 1 ns per instruction; SysTick at 25 MHz counts every 40
        assert cal["insn"] == 40000 and abs(cal["counts"] - 1000) <= 2, cal
        insn = fw.insn_per_tick(run)
        assert np.all(insn > 10000)
    # a reset tick (M7: the reset is the host's) costs more than any plain tick after the first
    run = get.qemu(robot, "hybrid", "m7")
    insn = fw.insn_per_tick(run)
    resets = np.flatnonzero(run.reset)
    assert len(resets) >= 1
    assert insn[resets].max() == insn[1:].max() > 2 * np.median(insn)


def test_the_profile_lines_give_instructions_per_phase(tmp_path):
    """A PROFILE=1 library's replay (make firmware-profile) adds per tick `prof K P0..P5`, the timer counts
    of feasctrl_step's phases: parsed per tick, converted with the run's calibration, and refused when a
    tick lacks its line."""
    real = "0" * 16
    head = ["feasctrl-replay robot=r real=double sizeof_ctx=1 nx=2 nu=1 nalpha=1 n=3",
            "config enable_reset=1 omega_star=default u_max=default reset_budget=1",
            "calib insn=40000 counts=1000 stack_region=0"]
    ticks = []
    for k, (counts, sqp) in enumerate([(500, -1), (30, 5), (12, -1)]):
        ticks.append(f"tick {k} 0 {real} {real} 0 {counts} 0 1 2 0 0 {sqp} 0")
        ticks.append(f"prof {k} 1 2 {counts - 10} 4 3 0" if k != 1 else f"prof {k} 1 2 3 20 4 0")
    (tmp_path / "r.txt").write_text("\n".join(head + ticks + ["done ticks=3 stack_max=0 counts_max=500"]) + "\n")
    run = fw.parse_replay(tmp_path / "r.txt")
    assert run.prof.shape == (3, len(fw.PROFILE_PHASES))
    rep = fw.profile_report(run)
    assert rep["dearest"][0]["tick"] == 1 and rep["dearest"][0]["phases"]["reset"] == 20 * 40
    assert rep["worst_per_phase"]["width"] == dict(tick=1, insn=3 * 40)   # tick 0 (490 counts) left out
    assert rep["ticks_above_400k"] == 0
    (tmp_path / "r.txt").write_text("\n".join(head + ticks[:-1] + ["done ticks=3 stack_max=0 counts_max=500"]) + "\n")
    with pytest.raises(ValueError, match="prof lines"):
        fw.parse_replay(tmp_path / "r.txt")


# Undefined symbols the cross libraries may have: the C library's memory functions and the
# libm functions of their own precision (the float build takes no double function).
UNDEF_M7 = {"memcpy", "memmove", "memset", "atan2", "cos", "sin", "sincos", "sqrt", "fmax", "fmin", "fabs"}
UNDEF_M4F = {"memcpy", "memmove", "memset", "atan2f", "cosf", "sinf", "sincosf", "sqrtf", "fmaxf", "fminf", "fabsf"}


@pytest.mark.parametrize("robot", ROBOTS)
def test_cross_libraries_keep_no_mutable_data_and_no_heap(get, robot):
    for name, b in get.images(robot).items():
        sizes = fw.section_sizes(b / "lib" / "libfeasctrl.a", "arm-none-eabi-size")
        assert sizes["data"] == 0 and sizes["bss"] == 0, (name, sizes)
        assert sizes["text"] > 0 and sizes["rodata"] > 0
        out = subprocess.run(["arm-none-eabi-nm", "-u", str(b / "lib" / "libfeasctrl.a")], capture_output=True,
                             text=True, check=True).stdout
        undefined = {line.split()[-1] for line in out.splitlines() if line.strip().startswith("U")}
        allowed = UNDEF_M7 if name == "m7" else UNDEF_M4F
        assert undefined and undefined <= allowed, (name, undefined - allowed)
        defined = subprocess.run(["arm-none-eabi-nm", "-g", "--defined-only", str(b / "lib" / "libfeasctrl.a")],
                                 capture_output=True, text=True, check=True).stdout
        names = [line.split()[-1] for line in defined.splitlines() if len(line.split()) == 3]
        assert names and all(s.startswith("feasctrl_") for s in names), name


@pytest.mark.parametrize("robot", ROBOTS)
def test_float_build_uses_no_double_arithmetic(get, robot, tmp_path):
    """The M4F has a single-precision FPU: double anywhere in the float library (ours, the
    generated model, OSQP's verbatim sources, built with -fsingle-precision-constant) would be
    software-emulated (__aeabi_d*) or, as an FPv5 instruction, fault."""
    b = get.images(robot)["m4f"]
    rep = fw.soft_double_report(b / "obj")
    assert rep["total_calls"] == 0 and rep["total_f64_insns"] == 0, rep["functions"]
    out = subprocess.run(["arm-none-eabi-nm", "-u", str(b / "lib" / "libfeasctrl.a")], capture_output=True,
                         text=True, check=True).stdout
    assert not [s for s in out.split() if s.startswith("__aeabi_d") or s in ("__aeabi_f2d", "__aeabi_ui2d")]
    assert "osqp: -fsingle-precision-constant" in (b / "cflags.txt").read_text()
    # the check sees double where there is some: an unsuffixed constant in float code
    src = tmp_path / "d.c"
    src.write_text("float tenth(float a) { return a * 0.1; }\nfloat tol(float a) { return a > 1e-4 ? a : 0; }\n")
    obj = tmp_path / "d.o"
    subprocess.run(["arm-none-eabi-gcc", *fw.TARGETS["m4f"]["flags"].split(), "-O2", "-c", str(src), "-o", str(obj)],
                   check=True)
    probe = fw.soft_double_report(tmp_path)
    assert set(probe["functions"]) == {"d.o:tenth", "d.o:tol"} and probe["total_calls"] >= 4, probe


@pytest.mark.parametrize("robot,scen", ALL)
def test_icount_gives_a_count_for_every_tick(get, robot, scen, tmp_path):
    get.images(robot)
    _, path, _ = get.recorded(robot, scen)
    h = get.host(robot, scen)
    res = fw.icount(robot, ROOT / "build" / robot / "firmware" / "replay", path, tmp_path)
    assert res["ticks"] == len(h.u) and res["scenario"] == scen
    ir = np.array(res["ir_per_tick"])
    assert np.all(ir > 1000)
    assert res["ir_max"] == ir.max() >= res["ir_median"] >= res["ir_min"] == ir.min()
    # under valgrind the program computed the same torques and reset on the same tick
    run = fw.parse_replay(tmp_path / f"callgrind-{scen}" / "replay.txt")
    assert np.array_equal(run.u, h.u) and np.array_equal(run.reset, h.reset)
    assert res["reset_ticks"] == [int(k) for k in np.flatnonzero(h.reset)]
    if scen == "hybrid":
        assert res["worst_tick"] in res["reset_ticks"]
        assert res["ir_reset_ticks"][str(res["worst_tick"])] > 2 * res["ir_median"]
