"""`make demo`'s job writes what the README promises: summary, per-tick trace, plots."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def test_demo_writes_summary_trace_and_plots(tmp_path, lib2d):
    r = subprocess.run([sys.executable, "-m", "sim_harness.demo", "biped2d", "--out", str(tmp_path)], cwd=ROOT,
                       capture_output=True, text=True, env={**os.environ, "FEASCTRL_PROGRESS": "1"})
    assert r.returncode == 0, r.stderr[-3000:]
    # progress on stderr (tqdm: the job bar and each run's tick bar), a short closing summary on stdout
    assert re.search(r"demo biped2d: 100%\|.*\| 6/6", r.stderr), r.stderr[-2000:]
    for run in ("C with reset + reference", "reference with reset", "C without reset"):
        assert re.search(rf"{re.escape(run)}: +\d+%\|.*tick", r.stderr), run
    out = r.stdout.strip().splitlines()
    assert 4 <= len(out) <= 8 and "{" not in r.stdout, r.stdout
    assert out[1].startswith("  with reset:") and out[2].startswith("  without reset: width < 0 from t = ")
    assert out[-1].startswith(f"wrote {tmp_path}/: ")
    written = out[-1].split(": ", 1)[1].split(", ")
    assert {"summary.json", "trace.npz", "width.png", "torques_without_reset.png"} <= set(written)
    for name in written:
        assert (tmp_path / name).is_file(), name
    s = json.loads((tmp_path / "summary.json").read_text())
    for key in ("step_completed", "t_end", "u_max", "max_u_ratio", "min_width", "c_vs_reference_max_du",
                "guard_time", "resets", "t_fail_without_reset", "max_deviation_from_original", "without_reset"):
        assert key in s, key
    assert s["step_completed"] is True
    assert s["resets"] >= 1 and s["guard_time"] < s["t_fail_without_reset"]
    # the event from perturbed starts (sim_harness.repro): the same first reset in every run, this run's among them
    rep = s["guard_reproducibility"]
    assert rep["runs"] == 4 and rep["first_reset_s"][0] == s["guard_time"] and all(rep["completed"])
    assert rep["reproducible"] and rep["spread_s"] <= 0.005
    assert any(ln.startswith("  welded, hybrid from x0 and 3 states") and ln.endswith("reproducible (within 5 ms)")
               for ln in out), out
    assert set(s["max_deviation_from_original"]) == {"com_x", "com_z", "swing_foot_x", "swing_foot_z", "torso_pitch"}
    assert s["without_reset"]["min_width"] < 0 < s["min_width"]
    assert len(s["u_max"]) == 5 and 0 < s["max_u_ratio"] <= 1.0
    assert s["c_vs_reference_max_du"] <= 1e-6 * min(s["u_max"])
    tr = np.load(tmp_path / "trace.npz")
    ticks = len(tr["t"])
    assert ticks == s["ticks"] > 300
    assert tr["x"].shape == (ticks, 10) and tr["u"].shape == (ticks, 5)
    for key in ("width", "status", "reset"):
        assert tr[key].shape == (ticks,)
    assert np.isclose(np.min(tr["width"]), s["min_width"])
    assert np.isclose(np.max(np.abs(tr["u"]) / np.array(s["u_max"])), s["max_u_ratio"])
    assert np.count_nonzero(tr["reset"]) == s["resets"]
    tr0 = np.load(tmp_path / "trace_without_reset.npz")
    assert np.isclose(np.min(tr0["width"]), s["without_reset"]["min_width"])
    # the loop, not only the statuses: V, tracking and torque rate of both runs, as the traces give them
    um = np.array(s["u_max"])
    for loop, trace in ((s["loop"], tr), (s["without_reset"]["loop"], tr0)):
        rate = np.max(np.abs(np.diff(trace["u"], axis=0)) / um, axis=1)
        assert loop["V_max"] == float(np.max(trace["V"])) and loop["V_end"] == float(trace["V"][-1])
        assert np.isclose(loop["max_torque_rate"], rate.max()) and loop["ticks_at_the_slew_limit"] == np.sum(rate >= 0.099)
        assert 0 < loop["rms_tracking_error"] <= loop["max_tracking_error"]
    # Fig. 1 (measured 2026-12-21): V falls over the 50 ms after its reset; tracking within the MuJoCo runs' bound
    assert len(s["loop"]["V_rate_after_each_reset"]) == s["resets"] and max(s["loop"]["V_rate_after_each_reset"]) < 0
    assert s["loop"]["max_tracking_error"] < 0.2
    assert "V max" in out[1] and "torque rate max" in out[2]
    for png in ("outputs.png", "torques.png", "width.png", "torques_without_reset.png", "snapshots.png"):
        assert (tmp_path / png).stat().st_size > 10_000, png


def test_walk_demo_writes_its_summary_plots_and_animation(tmp_path, lib2d):
    """make demo's walking job on a short walk: every experiment ran, the orbit was found, the files exist."""
    import json

    from PIL import Image

    from sim_harness.walk_demo import closing_lines, run

    s = run("biped2d", 2, tmp_path, animation=True)
    for name in ("walk_width.png", "walk_width_push.png", "walk_width_ground.png", "walk_width_tight.png",
                 "phase_portrait.png", "walk.gif", "summary.json", "steps.json"):
        assert (tmp_path / name).stat().st_size > 1000, name
    assert json.loads((tmp_path / "summary.json").read_text())["steps"] == 2
    assert set(s["runs"]) == {"flat", "push", "ground", "tight"}
    flat = s["runs"]["flat"]["hybrid"]
    assert flat["steps_completed"] == 2 and flat["torque_violations"] == 0 and flat["error_ticks"] == 0
    assert s["periodic_orbit"]["spectral_radius"] < 1.0
    lines = closing_lines(s, tmp_path).splitlines()
    assert len(lines) == 7 and lines[1].startswith("  flat    hybrid 2/2 steps"), lines
    assert lines[-1].startswith(f"wrote {tmp_path}/: ")
    for name in lines[-1].split(": ", 1)[1].split(", "):
        assert (tmp_path / name).is_file(), name
    gif = Image.open(tmp_path / "walk.gif")
    assert gif.n_frames == s["animation_frames"] > 10
    # every frame draws both legs (stance blue, swing orange) and the torso (black), and the figure
    # is as tall as the robot: the legs alone span a third of the frame's height
    for k in (0, gif.n_frames // 2, gif.n_frames - 1):
        gif.seek(k)
        px = np.asarray(gif.convert("RGB")).astype(int)
        drawn = {}
        for part, rgb in (("stance", (31, 119, 180)), ("swing", (255, 127, 14))):
            rows = np.flatnonzero(np.any(np.all(np.abs(px - rgb) < 40, axis=2), axis=1))
            assert len(rows), f"frame {k}: no {part} leg"
            drawn[part] = rows
        legs = np.r_[drawn["stance"], drawn["swing"]]
        assert np.ptp(legs) > px.shape[0] / 3, (k, np.ptp(legs), px.shape)


def test_a_push_of_0_n_or_a_ground_step_of_0_m_is_not_run_and_the_demos_say_so():
    """The scaffold's scenarios (G1, Talos) have no push and no ground step: the demos must not report the
    flat walk again as a "push" or "ground" walk."""
    from types import SimpleNamespace

    from sim_harness.mujoco_demo import table
    from sim_harness.walk_demo import closing_lines, not_configured

    none = SimpleNamespace(push_force=np.zeros(3), ground_height=0.0)
    some = SimpleNamespace(push_force=np.array([0.0, 150.0, 0.0]), ground_height=-0.02)
    assert not_configured(some, some) == {}
    assert set(not_configured(none, some)) == {"push"}
    assert set(not_configured(some, none)) == {"ground"}
    why = not_configured(none, none)
    assert set(why) == {"push", "ground"}
    lines = closing_lines({"robot": "r", "steps": 10, "wall_time_s": 1.0, "runs": {}, "not_run": why,
                           "periodic_orbit": None, "animation_frames": 0}, Path("/tmp/x"))
    assert "push    not run: not configured: [walking.push] has no force" in lines
    assert "ground  not run: not configured: [walking.ground] has height 0" in lines
    assert "ground     not run" in table({"runs": {}, "not_run": why})
