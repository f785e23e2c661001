"""Running a campaign on Dask: the client, resumption from run shards, and the progress bar.

* No scheduler given: a ``distributed.LocalCluster`` of worker processes,
  one per core (``--workers`` overrides), one thread each (a run is
  single-threaded C and MuJoCo; processes keep the cffi libraries and
  MuJoCo apart).
* ``scheduler="tcp://host:port"``: the same tasks go to that cluster's
  workers, nothing else changes. Workers get the C library by being built
  where they run: each worker host needs this checkout at the same commit,
  its ``make build ROBOT=<plant robot>`` and its .venv, and the worker is
  started from it (``.venv/bin/dask worker tcp://host:port --nthreads 1``).
  Every task carries the client's library sha256 and a worker with another
  library refuses it with a message, so a campaign never mixes builds.
* Resumable: each finished run is written at once to
  ``<out>/runs/<run_id>.json`` (written to a temporary name, then renamed:
  an interrupted campaign leaves no half record). A run whose shard exists
  is not submitted again; the run id hashes the run's inputs, seeds and the
  library (sampling.RunSpec.run_id).
"""

from __future__ import annotations

import json
import logging
import os
import time
from pathlib import Path

from feasctrl_tools.progress import bar

from .runner import execute
from .sampling import RunSpec


def shard_path(out: Path, spec: RunSpec) -> Path:
    return out / "runs" / f"{spec.run_id}.json"


def read_shard(path: Path) -> dict:
    return json.loads(path.read_text())


def write_shard(path: Path, record: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(record, indent=1, sort_keys=True) + "\n")
    os.replace(tmp, path)


def client_for(scheduler: str | None, workers: int | None):
    """A Dask client on the given scheduler, or on a new LocalCluster of processes (closed with the client)."""
    from distributed import Client, LocalCluster

    if scheduler:
        return Client(scheduler, timeout="30s")
    n = workers or os.cpu_count() or 1
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                           silence_logs=logging.ERROR)
    client = Client(cluster)
    client._feasctrl_cluster = cluster      # closed in run_all
    return client


def run_all(specs: list[RunSpec], out: Path, scheduler: str | None = None, workers: int | None = None,
            desc: str = "campaign") -> dict:
    """Run the specs without a shard; returns {records (all specs, in order), executed, resumed, wall_time_s, workers}."""
    from distributed import as_completed

    todo = [s for s in specs if not shard_path(out, s).is_file()]
    t0 = time.perf_counter()
    n_workers = 0
    if todo:
        client = client_for(scheduler, workers)
        try:
            n_workers = len(client.scheduler_info(n_workers=-1)["workers"])
            futures = client.map(execute, todo, pure=False)
            by_key = {f.key: s for f, s in zip(futures, todo)}
            with bar(total=len(todo), desc=desc, unit="run") as pbar:
                for fut in as_completed(futures):
                    write_shard(shard_path(out, by_key[fut.key]), fut.result())
                    pbar.update(1)
        finally:
            client.close()
            cluster = getattr(client, "_feasctrl_cluster", None)
            if cluster is not None:
                cluster.close()
    wall = time.perf_counter() - t0
    records = [read_shard(shard_path(out, s)) for s in specs]
    return {"records": records, "executed": len(todo), "resumed": len(specs) - len(todo), "wall_time_s": wall,
            "workers": n_workers}


__all__ = ["client_for", "run_all", "shard_path"]
