"""Robustness campaigns on Dask (sim_harness/campaign/): sampling, a run, the local and distributed paths.

The campaigns here are short (3 steps per run): what is checked is the
machinery (which runs exist, where they ran, what was written and that
nothing is run twice), and that a run's record is the MuJoCo loop's.
"""

from __future__ import annotations

import json
import os

import numpy as np
import pyarrow.parquet as pq
import pytest

from sim_harness.campaign import outputs, sampling
from sim_harness.campaign.engine import shard_path
from sim_harness.campaign.job import ranges_for, run_campaign
from sim_harness.campaign.local_scheduler import loopback_cluster
from sim_harness.campaign.runner import Encoders, execute, library_sha256

ROBOT, PLANT = "biped2d", "biped2d_flat"
STEPS = 3


def test_latin_hypercube_puts_one_point_in_each_stratum_and_is_seeded():
    u = sampling.latin_hypercube(7, 5, seed=3)
    for j in range(5):
        assert sorted(np.floor(u[:, j] * 7).astype(int)) == list(range(7))
    assert np.array_equal(u, sampling.latin_hypercube(7, 5, seed=3))
    assert not np.array_equal(u, sampling.latin_hypercube(7, 5, seed=4))


def test_runs_cross_every_sample_with_the_three_controllers_and_have_stable_ids():
    r = sampling.Ranges(push_max=150.0, omega_star=0.3, planar=True)
    a = sampling.runs(ROBOT, PLANT, 7, STEPS, 0, r, "0" * 64)
    assert [s.controller for s in a] == ["naive", "relaxed", "hybrid"] * 2 + ["naive"]
    assert [s.sample for s in a] == [0, 0, 0, 1, 1, 1, 2]
    assert a[0].values == a[1].values == a[2].values and a[0].values != a[3].values
    assert a[0].noise_seed == a[2].noise_seed != a[3].noise_seed     # common random numbers per sample
    ids = [s.run_id for s in a]
    assert len(set(ids)) == len(ids)
    assert ids == [s.run_id for s in sampling.runs(ROBOT, PLANT, 7, STEPS, 0, r, "0" * 64)]
    assert ids[0] != sampling.runs(ROBOT, PLANT, 7, STEPS, 0, r, "1" * 64)[0].run_id    # a new library: new runs
    for f in sampling.factors(r):
        vals = [s.values[f.name] for s in a]
        assert all(f.lo <= v <= f.hi for v in vals), f.name


class _Recorder:
    """A controller that records what it is handed."""

    def __init__(self):
        self.seen = []

    def step(self, t, x):
        self.seen.append(np.array(x))
        return np.zeros(2), None

    def relabel(self, x):
        return -np.asarray(x)

    def begin_step(self, x):
        self.seen.append(("begin", np.array(x)))
        return 0


def test_encoders_delay_whole_ticks_and_relabel_the_buffer_at_a_leg_swap():
    c = _Recorder()
    enc = Encoders(c, 1, 0.0, 2, seed=0)
    for k in range(4):
        enc.step(0.0, [k, 10 * k])
    assert [list(v) for v in c.seen] == [[0, 0], [0, 0], [0, 0], [1, 10]]
    enc.begin_step([4, 40])     # the buffer (2, 3) relabelled; begin_step sees the oldest: -2
    assert c.seen[-1][0] == "begin" and list(c.seen[-1][1]) == [-2, -20]
    noisy = Encoders(_Recorder(), 1, 1e-3, 0, seed=1)
    noisy.step(0.0, [0.0, 0.0])
    assert noisy.c.seen[0][0] != 0.0 and abs(noisy.c.seen[0][0]) < 1e-2


def _nominal_values():
    rng = ranges_for(PLANT, ROBOT)
    return rng, {"push_N": 0.0, "push_direction_deg": 0.0, "push_phase": 0.5, "torque_derating": 1.0,
                 "omega_star": rng.omega_star, "noise_q_rad": 0.0, "delay_ticks": 0.0, "ground_m": 0.0,
                 "x0_scale": 1.0}


def test_an_unperturbed_run_walks_and_a_hard_push_makes_it_fail():
    sha = library_sha256(PLANT)
    rng, v = _nominal_values()
    ok = execute(sampling.RunSpec(ROBOT, PLANT, 0, "relaxed", STEPS, 0, v, sha))
    assert ok["error"] is None and ok["completed"] and ok["steps_completed"] == STEPS and ok["failure"] is None
    assert 0 < ok["max_torque_rate"] and ok["min_width"] is not None
    hard = execute(sampling.RunSpec(ROBOT, PLANT, 0, "relaxed", STEPS, 0,
                                    dict(v, push_N=4 * rng.push_max, push_phase=0.2), sha))
    assert hard["error"] is None and not hard["completed"] and hard["failure"] in ("fell", "tipped", "slipped",
                                                                                  "diverged")


def test_a_worker_with_another_library_refuses_the_run():
    _, v = _nominal_values()
    with pytest.raises(RuntimeError, match="make build ROBOT=biped2d_flat"):
        execute(sampling.RunSpec(ROBOT, PLANT, 0, "relaxed", STEPS, 0, v, "f" * 64))


def _check_outputs(out, summary, n_runs):
    table = pq.read_table(out / "records.parquet")
    fs = sampling.factors(ranges_for(PLANT, ROBOT))
    assert table.schema.equals(outputs.schema(fs))
    rows = table.to_pylist()
    assert len(rows) == n_runs == summary["runs"]
    assert len({r["run_id"] for r in rows}) == n_runs
    for r in rows:
        assert r["failure"] in (None, "fell", "tipped", "slipped", "diverged", "controller_error", "t_max")
        assert r["error"] is None
        assert r["completed"] == (r["failure"] is None and r["steps_completed"] == STEPS)
        assert r["wall_time_s"] > 0 and r["max_torque_rate"] >= 0
    for c in sampling.CONTROLLERS:
        mine = [r for r in rows if r["controller"] == c]
        if mine:
            assert summary["success_rate"][c] == pytest.approx(np.mean([r["completed"] for r in mine]))
    for name in ("naive", "relaxed", "hybrid", "hybrid_minus_relaxed"):
        assert (out / f"success_map_{name}.png").stat().st_size > 1000
    assert json.loads((out / "summary.json").read_text())["runs"] == n_runs
    return rows


def test_twelve_runs_on_a_local_cluster_of_two_workers_then_resume_runs_nothing(tmp_path):
    s = run_campaign(ROBOT, 12, out=tmp_path, workers=2, steps=STEPS, build=False)
    assert s["workers"] == 2 and s["runs_executed"] == 12 and s["runs_resumed"] == 0
    rows = _check_outputs(tmp_path, s, 12)
    assert sorted(r["controller"] for r in rows) == sorted(["naive", "relaxed", "hybrid"] * 4)
    before = pq.read_table(tmp_path / "records.parquet")
    again = run_campaign(ROBOT, 12, out=tmp_path, workers=2, steps=STEPS, build=False)
    assert again["runs_executed"] == 0 and again["runs_resumed"] == 12
    assert pq.read_table(tmp_path / "records.parquet").equals(before)
    # one lost shard: exactly that run again, with the same outcome
    spec = sampling.runs(ROBOT, PLANT, 12, STEPS, 0, ranges_for(PLANT, ROBOT), library_sha256(PLANT))[5]
    lost = json.loads(shard_path(tmp_path, spec).read_text())
    os.remove(shard_path(tmp_path, spec))
    third = run_campaign(ROBOT, 12, out=tmp_path, workers=1, steps=STEPS, build=False)
    assert third["runs_executed"] == 1
    redone = json.loads(shard_path(tmp_path, spec).read_text())
    for k in ("completed", "failure", "steps_completed", "max_V", "max_torque_rate", "min_width"):
        assert redone[k] == lost[k], k     # seeded: the same run gives the same record


def test_four_runs_through_a_scheduler_address_on_loopback(tmp_path):
    with loopback_cluster(workers=1) as address:
        assert address.startswith("tcp://127.0.0.1:")
        s = run_campaign(ROBOT, 4, out=tmp_path, scheduler=address, steps=STEPS, build=False)
    assert s["scheduler"] == address and s["workers"] == 1 and s["runs_executed"] == 4
    rows = _check_outputs(tmp_path, s, 4)
    assert len({r["worker"] for r in rows}) == 1
    assert rows[0]["worker"].split(":")[1] != str(os.getpid())     # run in the worker process, not here
