"""What a campaign samples: the factors, a seeded Latin hypercube over them, and the runs.

A sample is one point of the unit hypercube [0, 1)^d mapped to the factors
below; each sample is run with the three controllers (naive, relaxed,
hybrid), with the same noise sequence (common random numbers: the
controllers are compared on identical perturbations). ``RUNS = N`` means N
runs: ceil(N / 3) samples, taken sample by sample, so N = 12 is 4 samples
x 3 controllers.

The Latin hypercube: for each factor, the n samples fall one in each of n
equal strata, in an order drawn by ``numpy.random.Generator(PCG64(seed))``
(a permutation per factor, then a uniform offset inside the stratum). The
same seed and N give the same samples on any machine; a larger N with the
same seed is a different hypercube (strata are per N), so resumption is
by run id (``run_id``), not by position.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass

import numpy as np

CONTROLLERS = ("naive", "relaxed", "hybrid")
CAMPAIGN_VERSION = 1     # bump when a run's meaning changes: old shards are then not reused


@dataclass(frozen=True)
class Factor:
    name: str
    unit: str
    lo: float
    hi: float
    doc: str

    def value(self, u: float) -> float:
        return self.lo + (self.hi - self.lo) * u


@dataclass(frozen=True)
class Ranges:
    """The robot-dependent ends of the factors (``ranges_for``)."""

    push_max: float        # N: 1.5 x the scenario's [walking.push] force
    omega_star: float      # the spec's omega*
    planar: bool           # a planar robot is pushed forward or backward only


def factors(r: Ranges) -> tuple[Factor, ...]:
    """The sampled factors, in the hypercube's column order."""
    return (
        Factor("push_N", "N", 0.0, r.push_max, "push magnitude on the scenario's push frame, for 0.1 s"),
        Factor("push_direction_deg", "deg", 0.0, 360.0,
               "push direction in the ground plane from +x (planar robots: below 180 forward, else backward)"),
        Factor("push_phase", "of T", 0.0, 1.0, "push start, as a fraction of the step time, in the push step"),
        Factor("torque_derating", "of u_max", 0.6, 1.0, "every joint's torque bound times this (motors and controller)"),
        Factor("omega_star", "of range", 0.5 * r.omega_star, 1.5 * r.omega_star,
               "the guard's threshold (the hybrid controller's; the others ignore it)"),
        Factor("noise_q_rad", "rad", 0.0, 1e-3, "encoder noise std on q (qdot: 10 x this in rad/s), white, per tick"),
        Factor("delay_ticks", "ticks", 0.0, 3.0, "measurement delay: floor of the value, 0-2 control ticks"),
        Factor("ground_m", "m", -0.02, 0.01, "ground height change under the ground step's landing foot"),
        Factor("x0_scale", "x", 0.0, 2.0, "the initial perturbation: this times the scenario's [initial] dq, dqd"),
    )


def latin_hypercube(n: int, d: int, seed: int) -> np.ndarray:
    """n points of [0, 1)^d, one in each of n strata per dimension."""
    rng = np.random.Generator(np.random.PCG64(seed))
    u = np.empty((n, d))
    for j in range(d):
        u[:, j] = (rng.permutation(n) + rng.random(n)) / n
    return u


@dataclass(frozen=True)
class RunSpec:
    """One run: a sample's factor values, the controller, and what identifies the campaign."""

    robot: str             # the robot asked for (biped2d)
    plant_robot: str       # the robot whose plant and library run (biped2d_flat)
    sample: int
    controller: str
    steps: int
    seed: int              # the campaign's seed (the noise seed is derived from it and the sample)
    values: dict           # factor name -> value
    library_sha256: str    # of build/<plant_robot>/lib/libfeasctrl.so: a rebuilt library is a new campaign

    @property
    def noise_seed(self) -> int:
        return int.from_bytes(hashlib.sha256(f"{self.seed}:{self.sample}".encode()).digest()[:8], "little")

    @property
    def run_id(self) -> str:
        key = {"v": CAMPAIGN_VERSION, **asdict(self)}
        key["values"] = {k: float(v) for k, v in sorted(self.values.items())}
        return hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:16]


def runs(robot: str, plant_robot: str, n_runs: int, steps: int, seed: int, ranges: Ranges,
         library_sha256: str) -> list[RunSpec]:
    """The campaign's first n_runs runs: ceil(n_runs / 3) samples, each with the three controllers."""
    if n_runs < 1:
        raise ValueError("a campaign needs at least 1 run (RUNS=N, N >= 1)")
    fs = factors(ranges)
    n_samples = math.ceil(n_runs / len(CONTROLLERS))
    u = latin_hypercube(n_samples, len(fs), seed)
    out: list[RunSpec] = []
    for i in range(n_samples):
        values = {f.name: float(f.value(u[i, j])) for j, f in enumerate(fs)}
        for c in CONTROLLERS:
            if len(out) < n_runs:
                out.append(RunSpec(robot, plant_robot, i, c, steps, seed, values, library_sha256))
    return out


__all__ = ["CONTROLLERS", "Factor", "Ranges", "RunSpec", "factors", "latin_hypercube", "runs"]
