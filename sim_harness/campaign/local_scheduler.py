"""A Dask scheduler and workers started on this machine, on loopback: the distributed path, exercised here.

``with loopback_cluster(workers=1) as address:`` starts ``dask scheduler``
on 127.0.0.1 (a free port, no dashboard) and ``dask worker`` processes
(one thread each) as separate programs, exactly as on a cluster, and stops
them on exit. The tests and ``make bench-campaign`` use it to send a
campaign through ``SCHEDULER=tcp://...``.
"""

from __future__ import annotations

import contextlib
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from .runner import ROOT


@contextlib.contextmanager
def loopback_cluster(workers: int = 1, timeout: float = 60.0):
    with tempfile.TemporaryDirectory(prefix="feasctrl-dask-") as tmp:
        sched_file = Path(tmp) / "scheduler.json"
        env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
        logs = [open(Path(tmp) / name, "w") for name in ("scheduler.log", "worker.log")]
        procs = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                                   "--port", "0", "--no-dashboard", "--scheduler-file", str(sched_file)],
                                  cwd=ROOT, env=env, stdout=logs[0], stderr=subprocess.STDOUT)]
        try:
            t0 = time.monotonic()
            while not sched_file.is_file():
                if procs[0].poll() is not None or time.monotonic() - t0 > timeout:
                    raise RuntimeError(f"dask scheduler did not start: {(Path(tmp) / 'scheduler.log').read_text()}")
                time.sleep(0.1)
            time.sleep(0.2)       # the file is written before it is complete on some versions
            address = json.loads(sched_file.read_text())["address"]
            procs.append(subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address,
                                           "--nworkers", str(workers), "--nthreads", "1", "--no-dashboard",
                                           "--local-directory", tmp],
                                          cwd=ROOT, env=env, stdout=logs[1], stderr=subprocess.STDOUT))
            from distributed import Client
            with Client(address, timeout="30s") as c:
                c.wait_for_workers(workers, timeout=timeout)
            yield address
        finally:
            for p in reversed(procs):
                p.terminate()
            for p in reversed(procs):
                try:
                    p.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    p.kill()
            for f in logs:
                f.close()


__all__ = ["loopback_cluster"]
