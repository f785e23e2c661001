"""make bench-campaign: how fast a robustness campaign runs, locally and through a Dask scheduler.

    python bench/campaign_scaling.py ROBOT [--runs N] [--out DIR]

Three campaigns of the same N runs (the same seed, so the same runs), each
into a fresh folder, so none resumes from another:

* ``local-1``: a LocalCluster of 1 worker process;
* ``local-2``: a LocalCluster of 2 worker processes (this machine's cores);
* ``scheduler-1``: ``SCHEDULER=tcp://127.0.0.1:port`` to a ``dask
  scheduler`` and one ``dask worker`` started here as separate programs
  (loopback), the distributed path of a real cluster.

The three must give the same outcomes (the runs are seeded and
deterministic); the file says whether they did. runs/s is the executed runs over the campaign's execution wall time, which
includes starting the cluster and each worker's one-off set-up (loading the
robot and a nominal walk that places the ground step); the run time alone
is also reported (mean over runs, measured inside the worker). Writes
DIR/ROBOT-campaign.json (default bench/results/).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))

from sim_harness.campaign.job import DEFAULT_STEPS, run_campaign  # noqa: E402
from sim_harness.campaign.local_scheduler import loopback_cluster  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="bench/campaign_scaling.py", description=__doc__.splitlines()[0])
    ap.add_argument("robot")
    ap.add_argument("--runs", type=int, default=24)
    ap.add_argument("--steps", type=int, default=DEFAULT_STEPS)
    ap.add_argument("--out", type=Path, default=HERE / "results")
    args = ap.parse_args(argv)
    rows = {}
    for label, kw in (("local-1", {"workers": 1}), ("local-2", {"workers": 2}), ("scheduler-1", None)):
        with tempfile.TemporaryDirectory(prefix="feasctrl-campaign-bench-") as tmp:
            if kw is None:
                with loopback_cluster(workers=1) as address:
                    s = run_campaign(args.robot, args.runs, out=Path(tmp), scheduler=address, steps=args.steps,
                                     build=False)
            else:
                s = run_campaign(args.robot, args.runs, out=Path(tmp), steps=args.steps, build=label == "local-1",
                                 **kw)
        rows[label] = {"workers": s["workers"], "runs": s["runs_executed"],
                       "execution_wall_time_s": round(s["execution_wall_time_s"], 2),
                       "runs_per_second": round(s["runs_per_second"], 3),
                       "run_wall_time_s_mean": round(s["run_wall_time_s_mean"], 3),
                       "success_rate": s["success_rate"], "failures": s["failures"]}
        print(f"{label:12s} {s['workers']} worker(s): {s['runs_executed']} runs in {s['execution_wall_time_s']:.1f} s "
              f"= {s['runs_per_second']:.2f} runs/s (a run: {s['run_wall_time_s_mean']:.2f} s in its worker)")
    outcomes = {label: (r["success_rate"], r["failures"]) for label, r in rows.items()}
    same = len({json.dumps(v, sort_keys=True) for v in outcomes.values()}) == 1
    print("the three paths gave the same outcomes" if same else f"OUTCOMES DIFFER between paths: {outcomes}")
    result = {"robot": args.robot, "same_outcomes_on_every_path": same, "runs": args.runs, "steps": args.steps, "cpu_count": os.cpu_count(),
              "machine": platform.processor() or platform.machine(), "python": platform.python_version(),
              "campaigns": rows}
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / f"{args.robot}-campaign.json"
    path.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {path.relative_to(ROOT) if path.is_relative_to(ROOT) else path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
