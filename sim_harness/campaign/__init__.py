"""Robustness campaigns: thousands of perturbed closed-loop runs on the MuJoCo plant, on Dask.

    make campaign ROBOT=r [RUNS=N] [SCHEDULER=tcp://host:port]
    python -m sim_harness.campaign ROBOT [--runs N] [--scheduler ADDR] [--workers K] [--steps S] [--seed SEED]

The modules, in the order a campaign uses them:

* ``sampling``: the factors and their ranges, the seeded Latin hypercube,
  and the runs (every sample crossed with the three controllers);
* ``runner``: one run on a worker (the MuJoCo loop with noise, delay, a
  push, a ground step and derated motors) and its record;
* ``engine``: the Dask client (a ``LocalCluster`` of processes, or an
  existing scheduler), resumption from the run shards, the progress bar;
* ``outputs``: ``records.parquet``, ``summary.json`` and the success maps.
"""
