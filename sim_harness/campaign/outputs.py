"""A campaign's files: ``records.parquet`` (a row per run), ``summary.json`` and the success maps.

Success is ``completed``: every asked step landed and no failure kind
(fell, tipped, slipped, diverged, controller_error, t_max, harness_error)
was met. The per-factor rates bin each factor's range into FACTOR_BINS
equal bins. The maps bin push magnitude x push phase (MAP_BINS x MAP_BINS):
the success rate per bin for each controller, and the paired difference
hybrid - relaxed (the same samples, the same noise), which is where the
feasibility controller helps (> 0) or hurts (< 0).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .sampling import CONTROLLERS, Factor

FACTOR_BINS = 4
MAP_BINS = 5

# The records' columns and types (factor columns are float64 and come between the inputs and the outcome).
INPUT_COLUMNS = (("run_id", "string"), ("robot", "string"), ("plant_robot", "string"), ("sample", "int64"),
                 ("controller", "string"), ("seed", "int64"), ("steps_asked", "int64"))
OUTCOME_COLUMNS = (("completed", "bool"), ("failure", "string"), ("failure_detail", "string"),
                   ("t_failure", "float64"), ("steps_completed", "int64"), ("min_width", "float64"),
                   ("resets", "int64"), ("max_torque_rate", "float64"), ("max_V", "float64"),
                   ("rms_tracking_error", "float64"), ("wall_time_s", "float64"), ("worker", "string"),
                   ("error", "string"))


def schema(fs: tuple[Factor, ...]):
    import pyarrow as pa
    cols = list(INPUT_COLUMNS) + [(f.name, "float64") for f in fs] + list(OUTCOME_COLUMNS)
    types = {"string": pa.string(), "int64": pa.int64(), "float64": pa.float64(), "bool": pa.bool_()}
    return pa.schema([(name, types[typ]) for name, typ in cols])


def write_records(path: Path, records: list[dict], fs: tuple[Factor, ...]) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq
    sch = schema(fs)
    table = pa.Table.from_pylist([{k: r.get(k) for k in sch.names} for r in records], schema=sch)
    tmp = path.with_suffix(".parquet.tmp")
    pq.write_table(table, tmp)
    tmp.replace(path)


def _rate(ok: np.ndarray) -> float | None:
    return float(np.mean(ok)) if len(ok) else None


def summarise(records: list[dict], fs: tuple[Factor, ...]) -> dict:
    by_c = {c: [r for r in records if r["controller"] == c] for c in CONTROLLERS}
    out: dict = {"success_rate": {}, "runs_per_controller": {}, "failures": {}, "steps_completed_mean": {}, "by_factor": {}}
    for c, rs in by_c.items():
        ok = np.array([bool(r["completed"]) for r in rs])
        out["runs_per_controller"][c] = len(rs)
        out["success_rate"][c] = _rate(ok)
        kinds: dict[str, int] = {}
        for r in rs:
            if r["failure"]:
                kinds[r["failure"]] = kinds.get(r["failure"], 0) + 1
        out["failures"][c] = dict(sorted(kinds.items()))
        out["steps_completed_mean"][c] = float(np.mean([r["steps_completed"] for r in rs])) if rs else None
    for f in fs:
        edges = np.linspace(f.lo, f.hi, FACTOR_BINS + 1)
        entry = {"unit": f.unit, "bins": [[float(a), float(b)] for a, b in zip(edges[:-1], edges[1:])]}
        for c, rs in by_c.items():
            vals = np.array([r[f.name] for r in rs], float)
            ok = np.array([bool(r["completed"]) for r in rs])
            idx = np.clip(np.digitize(vals, edges[1:-1]), 0, FACTOR_BINS - 1) if len(vals) else np.array([], int)
            entry[c] = {"success_rate": [_rate(ok[idx == k]) for k in range(FACTOR_BINS)],
                        "runs": [int(np.sum(idx == k)) for k in range(FACTOR_BINS)]}
        out["by_factor"][f.name] = entry
    # paired: the samples run with both relaxed and hybrid
    rel = {r["sample"]: bool(r["completed"]) for r in by_c["relaxed"]}
    hyb = {r["sample"]: bool(r["completed"]) for r in by_c["hybrid"]}
    both = sorted(set(rel) & set(hyb))
    out["hybrid_vs_relaxed"] = {"samples": len(both),
                                "hybrid_only": sum(hyb[k] and not rel[k] for k in both),
                                "relaxed_only": sum(rel[k] and not hyb[k] for k in both),
                                "both": sum(hyb[k] and rel[k] for k in both),
                                "neither": sum(not hyb[k] and not rel[k] for k in both)}
    return out


def _grid(records: list[dict], fx: Factor, fy: Factor) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    ex = np.linspace(fx.lo, fx.hi, MAP_BINS + 1)
    ey = np.linspace(fy.lo, fy.hi, MAP_BINS + 1)
    s = np.zeros((MAP_BINS, MAP_BINS))
    n = np.zeros((MAP_BINS, MAP_BINS), int)
    for r in records:
        i = int(np.clip(np.digitize(r[fx.name], ex[1:-1]), 0, MAP_BINS - 1))
        j = int(np.clip(np.digitize(r[fy.name], ey[1:-1]), 0, MAP_BINS - 1))
        s[j, i] += float(r["completed"])
        n[j, i] += 1
    with np.errstate(invalid="ignore", divide="ignore"):
        rate = np.where(n > 0, s / np.maximum(n, 1), np.nan)
    return rate, n, ex, ey


def write_maps(out: Path, records: list[dict], fs: tuple[Factor, ...], title: str) -> list[Path]:
    """success_map_<controller>.png for each controller, and success_map_hybrid_minus_relaxed.png."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    f_by = {f.name: f for f in fs}
    fx, fy = f_by["push_N"], f_by["push_phase"]
    written = []
    grids = {}
    for c in CONTROLLERS:
        rs = [r for r in records if r["controller"] == c]
        rate, n, ex, ey = _grid(rs, fx, fy)
        grids[c] = (rate, n)
        fig, ax = plt.subplots(figsize=(6, 5))
        im = ax.pcolormesh(ex, ey, rate, cmap="RdYlGn", vmin=0, vmax=1, shading="flat")
        _annotate(ax, ex, ey, rate, n, "{:.0%}")
        fig.colorbar(im, ax=ax, label="success rate (completed walks)")
        ax.set_xlabel(f"push magnitude ({fx.unit})")
        ax.set_ylabel(f"push start ({fy.unit} of the push step)")
        ax.set_title(f"{title}: {c} ({len(rs)} runs)", fontsize=10)
        p = out / f"success_map_{c}.png"
        fig.tight_layout()
        fig.savefig(p, dpi=110)
        plt.close(fig)
        written.append(p)
    (rh, nh), (rr, nr) = grids["hybrid"], grids["relaxed"]
    diff = rh - rr
    fig, ax = plt.subplots(figsize=(6, 5))
    im = ax.pcolormesh(ex, ey, diff, cmap="PuOr", vmin=-1, vmax=1, shading="flat")
    _annotate(ax, ex, ey, diff, np.minimum(nh, nr), "{:+.0%}")
    fig.colorbar(im, ax=ax, label="success rate, hybrid - relaxed")
    ax.set_xlabel(f"push magnitude ({fx.unit})")
    ax.set_ylabel(f"push start ({fy.unit} of the push step)")
    ax.set_title(f"{title}: where the reset helps (>0) or hurts (<0)", fontsize=10)
    p = out / "success_map_hybrid_minus_relaxed.png"
    fig.tight_layout()
    fig.savefig(p, dpi=110)
    plt.close(fig)
    written.append(p)
    return written


def _annotate(ax, ex, ey, z, n, fmt: str) -> None:
    for j in range(z.shape[0]):
        for i in range(z.shape[1]):
            if n[j, i]:
                ax.text(0.5 * (ex[i] + ex[i + 1]), 0.5 * (ey[j] + ey[j + 1]), f"{fmt.format(z[j, i])}\nn={n[j, i]}",
                        ha="center", va="center", fontsize=7)


def write_summary(path: Path, summary: dict) -> None:
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(summary, indent=2) + "\n")
    tmp.replace(path)


__all__ = ["schema", "summarise", "write_maps", "write_records", "write_summary"]
