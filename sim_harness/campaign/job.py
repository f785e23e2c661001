"""The campaign job: sample, run on Dask, write the files (``make campaign``).

    python -m sim_harness.campaign ROBOT [--runs N] [--scheduler tcp://host:port] [--workers K]
                                         [--steps S] [--seed SEED] [--out DIR]

Writes, under results/<ROBOT>/campaign/ (or --out): runs/<run_id>.json (one
per run, kept for resumption), records.parquet, summary.json and the success
maps success_map_<controller>.png and success_map_hybrid_minus_relaxed.png.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from . import engine, outputs, sampling
from .runner import ROOT, library_sha256

DEFAULT_RUNS = 200
DEFAULT_STEPS = 6     # the push (step 2) and the ground step (third footfall) then have 3 steps to tell


def ranges_for(plant_robot: str, robot: str) -> sampling.Ranges:
    """The robot-dependent factor ends, from the plant robot's spec and walking scenario."""
    from robot.robot_model import load_robot
    from robot.spec import load_spec
    from ..mujoco_demo import asking_walking
    from robot.scenario import load_scenario

    r = load_robot(load_spec(plant_robot))
    ws = load_scenario(r).walking
    if ws is None:
        raise SystemExit(f"{r.spec.folder / 'scenario.toml'}: no [walking] section; a campaign runs walks")
    force = ws.push_force
    if not np.any(force) and plant_robot != robot:
        own = asking_walking(robot)
        force = own.push_force if own is not None else force
    push = float(np.linalg.norm(force))
    return sampling.Ranges(push_max=1.5 * push if push > 0 else 100.0, omega_star=float(r.spec.omega_star),
                           planar=bool(r.spec.contact is not None and r.spec.contact.planar))


def run_campaign(robot: str, n_runs: int = DEFAULT_RUNS, out: Path | None = None, scheduler: str | None = None,
                 workers: int | None = None, steps: int = DEFAULT_STEPS, seed: int = 0, build: bool = True) -> dict:
    from ..mujoco_demo import plant_robot

    t0 = time.perf_counter()
    plant = plant_robot(robot)
    if build:
        subprocess.run(["make", "--no-print-directory", "-s", "build", f"ROBOT={plant}"], cwd=ROOT, check=True,
                       stdout=subprocess.DEVNULL)
    out = Path(out) if out is not None else ROOT / "results" / robot / "campaign"
    out.mkdir(parents=True, exist_ok=True)
    rng = ranges_for(plant, robot)
    fs = sampling.factors(rng)
    specs = sampling.runs(robot, plant, n_runs, steps, seed, rng, library_sha256(plant))
    res = engine.run_all(specs, out, scheduler=scheduler, workers=workers, desc=f"campaign {robot}")
    records = res["records"]
    outputs.write_records(out / "records.parquet", records, fs)
    maps = outputs.write_maps(out, records, fs, f"{plant} on MuJoCo, {steps} steps")
    summ = outputs.summarise(records, fs)
    summary = {
        "robot": robot, "plant_robot": plant, "runs": len(specs), "samples": len({s.sample for s in specs}),
        "steps": steps, "seed": seed, "sampling": "Latin hypercube (sim_harness/campaign/sampling.py)",
        "factors": [{"name": f.name, "unit": f.unit, "lo": f.lo, "hi": f.hi, "doc": f.doc} for f in fs],
        "scheduler": scheduler or "LocalCluster", "workers": res["workers"],
        "runs_executed": res["executed"], "runs_resumed": res["resumed"],
        "execution_wall_time_s": res["wall_time_s"],
        "runs_per_second": (res["executed"] / res["wall_time_s"]) if res["executed"] else None,
        "run_wall_time_s_mean": float(np.mean([r["wall_time_s"] for r in records])),
        "harness_errors": sum(r["failure"] == "harness_error" for r in records),
        **summ,
        "wall_time_s": time.perf_counter() - t0,
    }
    outputs.write_summary(out / "summary.json", summary)
    summary["written"] = [str(out / "records.parquet"), str(out / "summary.json"), *map(str, maps)]
    return summary


def report(summary: dict) -> str:
    rows = [f"campaign {summary['robot']} on {summary['plant_robot']}: {summary['runs']} runs "
            f"({summary['samples']} samples x naive/relaxed/hybrid, {summary['steps']} steps, seed {summary['seed']}), "
            f"{summary['runs_executed']} run, {summary['runs_resumed']} resumed"]
    for c, rate in summary["success_rate"].items():
        fails = ", ".join(f"{k} {v}" for k, v in summary["failures"][c].items()) or "none"
        shown = "-" if rate is None else f"{rate:.0%}"
        rows.append(f"  {c:8s} success {shown:>4s} of {summary['runs_per_controller'][c]:4d}   failures: {fails}")
    hv = summary["hybrid_vs_relaxed"]
    rows.append(f"  paired samples {hv['samples']}: only hybrid completed {hv['hybrid_only']}, "
                f"only relaxed {hv['relaxed_only']}")
    if summary["runs_per_second"]:
        rows.append(f"  {summary['runs_per_second']:.2f} runs/s on {summary['workers']} workers "
                    f"({summary['scheduler']})")
    return "\n".join(rows)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sim_harness.campaign", description=__doc__.splitlines()[0])
    ap.add_argument("robot")
    ap.add_argument("--runs", type=int, default=DEFAULT_RUNS)
    ap.add_argument("--scheduler", default=None, help="tcp://host:port of an existing Dask scheduler")
    ap.add_argument("--workers", type=int, default=None, help="LocalCluster workers (default: one per core)")
    ap.add_argument("--steps", type=int, default=DEFAULT_STEPS)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    if args.runs < 1:
        ap.error("--runs must be at least 1")
    if args.steps < 1:
        ap.error("--steps must be at least 1")
    summary = run_campaign(args.robot, args.runs, args.out, args.scheduler, args.workers, args.steps, args.seed)
    print(report(summary))
    out = Path(summary["written"][0]).parent
    shown = out.relative_to(ROOT) if out.is_relative_to(ROOT) else out
    print(f"wrote {shown}/: records.parquet, summary.json, {len(summary['written']) - 2} success maps, "
          f"runs/ (one shard per run, for resumption)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
