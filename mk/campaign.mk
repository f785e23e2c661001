# Robustness campaigns on Dask (sim_harness/campaign/; docs/campaigns.md).
#
#   make campaign ROBOT=r [RUNS=N] [SCHEDULER=tcp://host:port] [WORKERS=K] [CAMPAIGN_STEPS=S] [SEED=s]
#        N runs (ceil(N/3) Latin-hypercube samples x naive/relaxed/hybrid) on the MuJoCo plant, on a
#        LocalCluster (one worker per core) or on the scheduler given; results/r/campaign/
#   make bench-campaign ROBOT=r [BENCH_RUNS=N]
#        runs/s with 1 and 2 LocalCluster workers and through a scheduler and a worker started here
#        (loopback): bench/results/r-campaign.json

RUNS ?= 200
SCHEDULER ?=
WORKERS ?=
CAMPAIGN_STEPS ?=
SEED ?=
BENCH_RUNS ?= 24

.PHONY: campaign bench-campaign

campaign:
	@$(SYSDEPS) build env
	$(MAKE) --no-print-directory $(VENV)/.installed
	$(PY) -m sim_harness.campaign $(ROBOT) --runs $(RUNS) $(if $(SCHEDULER),--scheduler $(SCHEDULER)) \
	  $(if $(WORKERS),--workers $(WORKERS)) $(if $(CAMPAIGN_STEPS),--steps $(CAMPAIGN_STEPS)) $(if $(SEED),--seed $(SEED))

bench-campaign:
	@$(SYSDEPS) build env
	$(MAKE) --no-print-directory $(VENV)/.installed
	$(PY) bench/campaign_scaling.py $(ROBOT) --runs $(BENCH_RUNS)
