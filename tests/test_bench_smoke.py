"""The benchmark (make bench) in its fast mode: a few ticks and instances through every part of it.

It checks that the outputs are well-formed and that the answers agree (the
replay with the loop, the reference with the C tick, the peers' QPs and LPs
with ours, the C SQP and the other NLP solvers with Ipopt). It never asserts
a timing: the figures are bench/results/, from `make bench`.
"""

from __future__ import annotations

import importlib.util
import contextlib
import io
import json
import re
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import file_lock

ROOT = Path(__file__).resolve().parent.parent
ROBOT = "biped2d"


def _load(name: str):
    sys.path.insert(0, str(ROOT / "bench"))
    spec = importlib.util.spec_from_file_location(name, ROOT / "bench" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def prepared():
    """make bench-prep: the peers in .venv, the profiling build and the C driver against both builds."""
    with file_lock(ROOT / "build" / f"{ROBOT}-bench.lock"):    # build/<robot>-prof, build/<robot>/bench
        r = subprocess.run(["make", "--no-print-directory", "bench-prep", f"ROBOT={ROBOT}"], cwd=ROOT,
                           capture_output=True, text=True)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    return _load("run")


@pytest.fixture(scope="module")
def fast(prepared, tmp_path_factory):
    out = tmp_path_factory.mktemp("bench")
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        res = prepared.run(ROBOT, prepared.FAST, out)
    prepared.printed = printed.getvalue()   # the closing lines (test_closing_lines)
    return res, out


def test_closing_lines_name_the_figures_and_the_files(prepared, fast):
    res, out = fast
    # the last two lines (qpOASES prints its banner on stdout before them, through CasADi)
    lines = prepared.printed.strip().splitlines()[-2:]
    assert "{" not in prepared.printed, prepared.printed
    met = sum(t["met"] for t in res["targets"])
    assert lines[0].startswith(f"{ROBOT} (fast, ") and f"targets met {met} of {len(res['targets'])}" in lines[0]
    assert lines[1] == f"wrote {out / (ROBOT + '.json')} and {out / (ROBOT + '.md')}"


def finite_stats(st: dict) -> bool:
    return all(math.isfinite(st[k]) for k in ("median", "p99", "max", "min")) and \
        0 < st["min"] <= st["median"] <= st["p99"] <= st["max"] and st["count"] > 0


def test_results_are_written_and_well_formed(fast):
    res, out = fast
    on_disk = json.loads((out / f"{ROBOT}.json").read_text())
    assert on_disk["robot"] == ROBOT and on_disk["mode"] == "fast"
    assert on_disk["n_joints"] == 5 and on_disk["nrows"] == 11
    m = on_disk["machine"]
    assert m["cpu"] and m["cores"] >= 1 and m["compiler"] and re.search(r"(^| )-O[0-3s]( |$)", m["cflags"]) and m["date"]
    md = (out / f"{ROBOT}.md").read_text()
    for heading in ("## All robots measured", "## The tick", "## The floor", "## The tick QP (19)",
                    "## The width LP (11)", "## The reset", "## Targets", "## Where the instructions go"):
        assert heading in md, heading
    for p in on_disk["qp"]["peers"]:
        assert f"| {p['name']} |" in md
    for t in on_disk["targets"]:
        assert isinstance(t["met"], bool) and t["value"] and t["goal"]


def test_tick_replay_is_the_loop_and_is_timed_per_phase(fast):
    res, _ = fast
    cb = sys.modules["cbench"]
    for name in ("hybrid", "plain"):
        b = res["tick"][name]
        assert b["replay_matches_loop"], name          # bit for bit, both builds
        assert finite_stats(b["plain"]) and finite_stats(b["prof"]) and finite_stats(b["plain_per_tick_median"])
        assert list(b["phases"]) == list(cb.PHASES)
        # the phases partition the profiled tick: their sum is its total, to the clock reads between
        assert sum(v["median"] for v in b["phases"].values()) <= 1.5 * b["prof_total_median"]
        assert b["phases"]["QP"]["median"] > 0 and b["phases"]["model"]["median"] > 0
        ic = b["icount"]
        assert ic["ticks"] == res["plan"]["icount_ticks"] and 0 < ic["ir_min"] <= ic["ir_median"] <= ic["ir_max"]
    # the Fig. 1 run keeps its reset tick even in the fast mode, and the reset is in the reset phase
    h = res["tick"]["hybrid"]
    assert h["enable_reset"] == 1 and len(h["resets"]) >= 1 and h["reset_ticks"][0]["sqp_iter"] >= 1
    assert h["reset_ticks"][0]["phases_median_ns"]["reset SQP"] > h["phases"]["reset SQP"]["median"]
    assert res["tick"]["plain"]["enable_reset"] == 0 and res["tick"]["plain"]["resets"] == []


def test_the_anytime_reset_run_is_measured_beside_the_immediate_one(fast):
    """The hybrid controller twice: the immediate reset (reset_budget 0, the whole SQP on the guard tick) and the
    anytime reset at one SQP phase per tick (its own closed loop), each named as such in the report and the
    targets; the anytime run spreads its SQP over several ticks, at most one phase each."""
    res, out = fast
    h, a = res["tick"]["hybrid"], res["tick"]["anytime"]
    assert h["reset_budget"] == 0 and a["reset_budget"] == 1 and a["enable_reset"] == 1
    assert a["replay_matches_loop"] and finite_stats(a["plain"]) and a["reference"] is None
    assert len(h["reset_work_ticks"]) == len(h["resets"]) >= 1        # immediate: the guard tick does it all
    assert len(a["reset_work_ticks"]) > 1 and all(t["phases"] == 1 for t in a["reset_work_ticks"])
    assert a["reset_work_ticks"][0]["guard"] == 1
    names = [t["target"] for t in res["targets"]]
    assert "tick median (hybrid, immediate reset)" in names and "tick median (hybrid, anytime reset b = 1)" in names
    assert "tick p99 / median (hybrid, anytime reset b = 1)" in names
    md = (out / f"{ROBOT}.md").read_text()
    assert "the immediate reset (reset_budget = 0)" in md and "the anytime reset (reset_budget = 1" in md


def test_reference_agrees_with_the_c_tick(fast):
    res, _ = fast
    for name in ("hybrid", "plain"):
        r = res["tick"][name]["reference"]
        assert r["ticks"] >= 2 and finite_stats(r["ns"]) and r["ratio_of_medians"] > 0
        # the README's C-vs-reference tolerance: within 1e-6 of u_max
        assert r["max_du_vs_c"] <= 1e-6 * max(res["tick"][name]["u_max"]), r["max_du_vs_c"]


def test_qp_peers_agree_with_ours(fast):
    res, _ = fast
    q = res["qp"]
    assert q["instances"] >= 5 and q["reference_kkt_max"] < 1e-9
    assert q["ours"]["err_max"] < 1e-9 and q["ours"]["kkt_max"] < 1e-8 and finite_stats(q["ours"]["ns"])
    names = {p["name"] for p in q["peers"]}
    assert {"daqp", "quadprog", "qpoases (casadi conic)", "osqp (tight, cold)"} <= names and len(names) >= 6
    for p in q["peers"]:
        assert p["solved"] >= 1, p
        assert finite_stats(p["ns"]), p["name"]
        # every peer's answer is ours to its own tolerance: OSQP at our loose settings (1e-7 relative) and
        # the interior-point peers, whose eps 1e-9 bounds residuals, not the point: on the QPs the tick
        # solves (slew-rate rows included) ProxQP is 2.5e-6 and PIQP 1.3e-5 from quadprog (full runs:
        # bench/results), ours 1e-15
        loose = "our settings" in p["name"] or p["name"].startswith(("proxqp", "piqp"))
        assert p["err_max"] < (1e-4 if loose else 1e-6), (p["name"], p["err_max"])
        if p["name"] in ("daqp", "quadprog", "qpoases (casadi conic)", "osqp (tight, cold)"):
            assert p["failed"] == 0 and p["err_max"] < 1e-9, (p["name"], p["err_max"])


def test_width_lp_agrees_with_highs(fast):
    res, _ = fast
    lp = res["lp"]
    assert lp["instances"] >= 5
    assert lp["ours"]["status_nonzero"] == 0 and finite_stats(lp["ours"]["ns"])
    assert lp["ours"]["same_as_tick"]["max_rel"] < 1e-9 and lp["ours"]["same_as_tick"]["infinities_agree"]
    for k in ("highs_scipy", "highspy"):
        assert lp[k]["vs_ours"]["max_rel"] < 1e-6 and lp[k]["vs_ours"]["infinities_agree"], (k, lp[k])
        assert finite_stats(lp[k]["ns"])


def test_reset_solvers_agree_with_ipopt(fast):
    res, _ = fast
    r = res["reset"]
    assert r["instances"] == res["plan"]["instances"]
    assert r["parametric_nlp_vs_reference_solve_ipopt_max_rel_gap"] < 1e-8
    c = r["c"]
    assert c["converged"] == c["instances"] and finite_stats(c["ns"])
    assert c["objective_rel_gap_to_ipopt_max"] <= 1e-6 and c["violation_max"] < 1e-8
    ip = r["peers"][0]
    assert ip["name"].startswith("Ipopt") and ip["converged"] == ip["instances"]
    sq = next(p for p in r["peers"] if "qpOASES" in p["name"])
    assert sq["converged"] >= 1 and sq["objective_rel_gap_to_ipopt_max"] <= 1e-6 and sq["violation_max"] < 1e-8


def test_model_floor_and_profile(fast):
    res, _ = fast
    mo = res["model"]
    assert mo["function"] == f"feasctrl_{ROBOT}_model" and finite_stats(mo["ns"]) and math.isfinite(mo["checksum"])
    assert 0 < mo["ir_per_call"] < res["tick"]["hybrid"]["icount"]["ir_min"]
    for key, fn in (("tick", "feasctrl_step"), ("reset", "feasctrl_reset_solve")):
        p = res["profile"][key]
        assert p["collected_in"] == fn and p["total_ir"] > 0 and p["exclusive"]
        shares = [x["share"] for x in p["exclusive"]]
        assert shares == sorted(shares, reverse=True) and sum(shares) <= 1.0 + 1e-9


def test_driver_refuses_bad_input(prepared, tmp_path):
    cb = sys.modules["cbench"]
    bad = tmp_path / "bad.bin"
    bad.write_bytes(b"NOTSAMPL" + bytes(8))
    with pytest.raises(RuntimeError, match="not a samples file"):
        cb.run_driver(cb.driver(ROBOT, False), "tick", bad, tmp_path / "o.bin", 1, cb.tick_args(0, np.full(5, 55.0)))
    with pytest.raises(ValueError, match="not a bench output"):
        cb.read_out(bad)


def test_ab_replays_two_drivers_on_the_same_states(prepared, fast, tmp_path):
    """bench/ab.py (a change's before/after): both drivers on the fast run's recorded states, interleaved;
    the same driver twice is the same bit for bit, and a changed output is named."""
    _, out = fast
    ab = _load("ab")
    samples, args = ab.scenario_args(ROBOT, "hybrid", out / f"{ROBOT}.json", ROOT / "build" / ROBOT / "bench" / "work-fast")
    exe = sys.modules["cbench"].driver(ROBOT, False)
    r = ab.interleaved(exe, exe, samples, args, 2, 1, tmp_path)
    assert [len(r["median_ns"][k]) for k in ("old", "new")] == [2, 2]
    assert all(v > 0 for k in ("old", "new") for v in r["median_ns"][k])
    old, new = r["outputs"]["old"], r["outputs"]["new"]
    assert old.n == new.n > 0 and ab.same_outputs(old, new) == []
    new.items["width"] = new.items["width"].copy()
    new.items["width"][-1] = np.nextafter(new.items["width"][-1], np.inf)
    assert ab.same_outputs(old, new) == ["width"]
