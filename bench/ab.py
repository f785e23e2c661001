"""Before and after a change of the C library: two bench drivers on the same recorded states.

    cp build/<r>/bench/bench /tmp/bench-old          # before the change
    ... change, then make build/<r>/bench/bench ROBOT=<r> ...
    python bench/ab.py <r> /tmp/bench-old [NEW] [--scenario hybrid|anytime|plain|both] [--rounds 8] [--reps 20]
                       [--instructions] [--work DIR]

Replays the states `make bench ROBOT=r` recorded (build/<r>/bench/work/samples_<scenario>.bin, with the
scenario's torque bounds from bench/results/<r>.json) through both drivers (NEW defaults to
build/<r>/bench/bench) and prints whether their torques, widths, statuses and resets are the same bit
for bit, then their tick times: rounds of ``reps`` repetitions, old and new alternating (the order
flipped every round), so that both see the same machine load; the median tick of each round and the
median over the rounds. ``--instructions``: also x86 instructions per tick under callgrind (the bench's
per-tick mechanism), which the load does not move. A full `make bench` run times one library at a
time, so its times compare only within a run; this is what a change's before/after in time is.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import cbench  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ("hybrid", "anytime", "plain")
COMPARED = ("u", "width", "status", "reset")


def scenario_args(robot: str, scenario: str, results: Path | None = None,
                  work: Path | None = None) -> tuple[Path, list[str]]:
    """(samples file, the driver's tick arguments) of a scenario as `make bench` recorded it (``results``
    and ``work``: another run's json and work directory, e.g. the fast mode's)."""
    results = results or ROOT / "bench" / "results" / f"{robot}.json"
    samples = (work or ROOT / "build" / robot / "bench" / "work") / f"samples_{scenario}.bin"
    if not results.is_file() or not samples.is_file():
        raise SystemExit(f"bench/ab.py: {samples if results.is_file() else results} is missing: "
                         f"run `make bench ROBOT={robot}` first")
    block = json.loads(results.read_text())["tick"][scenario]
    return samples, cbench.tick_args(block["enable_reset"], block["u_max"], block.get("reset_budget_arg"))


def same_outputs(a: cbench.DriverOut, b: cbench.DriverOut) -> list[str]:
    """The compared outputs in which the two replays differ (empty: bit for bit the same)."""
    return [k for k in COMPARED if not np.array_equal(a.items[k], b.items[k])]


def interleaved(old: Path, new: Path, samples: Path, args: list[str], rounds: int, reps: int,
                work: Path) -> dict:
    """Median tick (ns) of each round for old and new, the order alternating; and both replays' outputs."""
    med = {"old": [], "new": []}
    last = {}
    for k in range(rounds):
        order = (("old", old), ("new", new)) if k % 2 == 0 else (("new", new), ("old", old))
        for name, exe in order:
            out = cbench.run_driver(exe, "tick", samples, work / f"ab_{name}.bin", reps, args)
            med[name].append(float(np.median(out.ns)))
            last[name] = out
    return dict(median_ns=med, outputs=last)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("robot")
    p.add_argument("old", type=Path)
    p.add_argument("new", type=Path, nargs="?")
    p.add_argument("--scenario", choices=(*SCENARIOS, "both"), default="both")
    p.add_argument("--rounds", type=int, default=8)
    p.add_argument("--reps", type=int, default=20)
    p.add_argument("--instructions", action="store_true")
    p.add_argument("--work", type=Path, default=Path("/tmp/feasctrl-ab"))
    a = p.parse_args(argv)
    new = a.new or cbench.driver(a.robot, False)
    for exe in (a.old, new):
        if not Path(exe).is_file():
            raise SystemExit(f"bench/ab.py: no driver at {exe}")
    a.work.mkdir(parents=True, exist_ok=True)
    worse = 0
    # "both": every scenario the results have (older results have no anytime run)
    have = json.loads((ROOT / "bench" / "results" / f"{a.robot}.json").read_text())["tick"] \
        if (ROOT / "bench" / "results" / f"{a.robot}.json").is_file() else {}
    for scen in ([k for k in SCENARIOS if k in have] if a.scenario == "both" else (a.scenario,)):
        samples, args = scenario_args(a.robot, scen)
        try:
            r = interleaved(a.old, new, samples, args, a.rounds, a.reps, a.work)
        except RuntimeError as e:
            if scen == "anytime" and a.scenario == "both" and "RESET_BUDGET" not in str(e):
                # a driver from before bench.c took RESET_BUDGET cannot replay the anytime run
                print(f"{a.robot} {scen}: skipped: a driver refused its RESET_BUDGET argument (built before it existed?)")
                continue
            raise
        differ = same_outputs(r["outputs"]["old"], r["outputs"]["new"])
        mo, mn = (float(np.median(r["median_ns"][k])) for k in ("old", "new"))
        print(f"{a.robot} {scen}: {r['outputs']['new'].n} ticks; outputs "
              + ("bit for bit the same" if not differ else f"DIFFER in {', '.join(differ)}"))
        for k in ("old", "new"):
            print(f"  {k}: round medians " + " ".join(f"{v / 1e3:.2f}" for v in r["median_ns"][k]) + " us")
        print(f"  tick median over {a.rounds} rounds of {a.reps}: {mo / 1e3:.2f} -> {mn / 1e3:.2f} us "
              f"({(mn / mo - 1) * 100:+.1f} %)")
        if a.instructions:
            nu = len(json.loads((ROOT / "bench" / "results" / f"{a.robot}.json").read_text())["tick"][scen]["u_max"])
            budget = int(args[1 + nu]) if len(args) > 1 + nu else None
            ir = {k: np.median(cbench.callgrind_ticks(Path(exe), samples, a.work / f"cg_{k}_{scen}", int(args[0]),
                                                      [float(v) for v in args[1:1 + nu]], budget)["ir_per_tick"])
                  for k, exe in (("old", a.old), ("new", new))}
            print(f"  x86 instructions per tick, median: {ir['old']:.0f} -> {ir['new']:.0f} "
                  f"({(ir['new'] / ir['old'] - 1) * 100:+.1f} %)")
        worse += bool(differ)
    return 1 if worse else 0


if __name__ == "__main__":
    sys.exit(main())
