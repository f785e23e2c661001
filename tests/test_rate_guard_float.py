"""The rate guard in the float build (FLOAT=1): biped2d_flat's pushed walk on MuJoCo, recorded with the double
library and replayed through the float one on the same states (sim_harness/walk_replay.py; separate processes,
since both builds share a soname). docs/mujoco.md, "The rate guard in float"."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from conftest import ROOT

ROBOT = "biped2d_flat"


def _run(*args) -> str:
    r = subprocess.run([sys.executable, "-m", "sim_harness.walk_replay", *map(str, args)], cwd=ROOT,
                       capture_output=True, text=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    return r.stdout


@pytest.fixture(scope="module")
def walk(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("rgfloat")
    build = tmp / "build-float"
    r = subprocess.run(["make", "--no-print-directory", f"-j{os.cpu_count() or 1}", "libs", f"ROBOT={ROBOT}",
                        "FLOAT=1", f"BUILD={build}"], cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    rec = tmp / "walk.npz"
    _run("record", ROBOT, rec, "--enable-reset", 1)
    return rec, build


def test_the_replay_reproduces_the_recorded_walk_bit_for_bit(walk):
    """The replay's own check: the double build replayed on its own recording gives its ticks exactly."""
    rec, _ = walk
    out = json.loads(_run("replay", ROBOT, rec, "--build", ROOT / "build" / ROBOT))
    assert out["replayed"] == "double"
    assert out["same_status"] == out["same_reset"] == out["same_guard"] == out["ticks"]
    assert out["u_max_rel"] == out["alpha_max_rel"] == out["rate_width_max"] == 0.0


def test_float_rate_guard_takes_the_double_decisions(walk):
    """On every tick of the pushed walk the float build's status, guard and reset are the double's; its alpha*
    within 1e-3 (relative to |alpha|_inf, the firmware's float bound), and its torques and rate-aware widths within
    1e-5 on the median tick. Measured (2026-12-21): every decision the same, 3 resets and 17 guards, alpha* 3.6e-4,
    torques median 1.5e-6 u_max (p99 6.2e-3, max 0.2 at a step's first tick), widths median 9.5e-7."""
    rec, build = walk
    out = json.loads(_run("replay", ROBOT, rec, "--build", build))
    assert out["replayed"] == "float" and out["recorded"] == "double"
    assert out["resets"] >= 2 and out["guards"] >= 2, out     # the walk exercises the rate guard
    assert out["same_status"] == out["same_reset"] == out["same_guard"] == out["ticks"], out
    assert out["alpha_max_rel"] <= 1e-3, out
    assert out["u_median_rel"] <= 1e-5 and out["rate_width_median"] <= 1e-5, out
