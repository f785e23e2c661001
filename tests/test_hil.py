"""The HIL knobs of the closed loop: sensor noise, measurement delay, control rate, plant saturation."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from sim_harness.closed_loop import Hil, run_step
from sim_harness.experiments import setup
from sim_harness.library import CController


@pytest.fixture(scope="module")
def s(lib2d):
    return setup("biped2d")


def run(s, hil=None, scenario=None, seen=None):
    c = CController(s.lib, enable_reset=1)
    hook = None if seen is None else (lambda t, x, u, info: seen.append(np.copy(x)))
    return run_step(c, s.robot, scenario or s.scenario, s.x0, hil=hil, on_tick=hook)


def test_delay_shows_the_controller_the_previous_ticks_state(s):
    seen = []
    tr = run(s, Hil(delay_ticks=1), seen=seen)
    assert tr.step_completed
    seen = np.array(seen)
    assert np.array_equal(seen[0], tr.x[0])
    assert np.array_equal(seen[1:], tr.x[:-1])


def test_noise_has_the_configured_spread_and_is_reproducible(s):
    seen = []
    tr = run(s, Hil(noise_q=1e-3, noise_qd=1e-2, seed=3), seen=seen)
    n = s.robot.n
    e = np.array(seen) - tr.x
    assert 0.8e-3 < np.std(e[:, :n]) < 1.2e-3 and 0.8e-2 < np.std(e[:, n:]) < 1.2e-2
    again = run(s, Hil(noise_q=1e-3, noise_qd=1e-2, seed=3))
    assert np.array_equal(again.u, tr.u)
    assert not np.array_equal(run(s).u, tr.u)


def test_control_rate_sets_the_ticks(s):
    slow = run(s, scenario=dataclasses.replace(s.scenario, control_rate=500.0))
    fast = run(s)
    assert slow.step_completed and fast.step_completed
    assert np.allclose(np.diff(slow.t), 2e-3) and np.allclose(np.diff(fast.t), 1e-3)
    assert abs(len(slow.t) - len(fast.t) / 2) <= 2


def test_plant_saturation_cuts_the_torque_and_is_counted(s):
    ideal = run(s)
    sat = run(s, Hil(saturation=0.4 * s.robot.u_max))
    assert sat.saturated_ticks > 0 and ideal.saturated_ticks == 0
    # the plant did not get what the controller asked: the states part
    assert np.max(np.abs(sat.x[-1] - ideal.x[min(len(ideal.x), len(sat.x)) - 1])) > 1e-6


def test_hil_study_shows_progress_and_closes_with_a_table(tmp_path):
    """make hil's job: a bar per case (tqdm on stderr), one line per case and the path on stdout."""
    import os
    import re
    import subprocess
    import sys
    from pathlib import Path

    out = tmp_path / "hil.json"
    r = subprocess.run([sys.executable, "-m", "sim_harness.hil_study", "biped2d", "--steps", "1", "--out", str(out)],
                       cwd=Path(__file__).resolve().parent.parent, capture_output=True, text=True,
                       env={**os.environ, "FEASCTRL_PROGRESS": "1"}, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    assert re.search(r"hil biped2d: 100%\|.*\| 8/8", r.stderr), r.stderr[-2000:]
    lines = r.stdout.strip().splitlines()
    assert "{" not in r.stdout and len(lines) == 2 + 8 + 1, r.stdout
    assert lines[-1] == f"wrote {out}" and out.is_file()
    assert re.match(r"^  ideal +1/1 ", lines[2]), lines[2]
