"""Low-level tools shared by the harness, the benchmark, the firmware tooling and the generator.

    feasctrl_tools.capi       the public header feasctrl.h read through cffi: the cdef, the status
                              codes, the policies and the fields of the info structs
    feasctrl_tools.progress   the progress bars of the long jobs (tqdm)
    feasctrl_tools.samples    the recorded-run (samples) file that firmware/replay.c and bench/bench.c read
    feasctrl_tools.callgrind  instructions per feasctrl_step under callgrind (make icount, make bench)
    feasctrl_tools.targets    the Cortex-M targets, read from firmware/targets.mk (the make side's source)
    feasctrl_tools.venv       the venv a make call from Python passes on (not a second .venv in a worktree)

The house rule: this package imports nothing of the project (codegen, robot, sim_harness,
bench, firmware); everything else may import it.
"""
