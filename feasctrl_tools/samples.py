"""The samples file: a recorded run's (t, x) per tick and the configuration it was recorded under.

firmware/replay.c reads it on the boards and the host (make firmware, make icount), bench/bench.c
in its tick mode (make bench). Two versions, little-endian:

    FCSAMP01  magic, nx, n (uint32), then n records (t, x) as doubles: a plain run with the
              robot's omega* and torque bounds (enable_reset = 0)
    FCSAMP02  magic, nx, n, nu (uint32), enable_reset (int32), omega* and u_max (nu) as doubles
              (NaN: the robot's), then the records
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np

MAGIC = b"FCSAMP02"
MAGIC_V1 = b"FCSAMP01"  # (t, x) only: enable_reset = 0, the robot's omega* and u_max


@dataclass(frozen=True)
class ReplayConfig:
    """What feasctrl_init is given for a replay (alpha0 is always the nominal alpha):
    enable_reset, and omega* and the torque bounds (None: the robot's)."""

    enable_reset: int = 0
    omega_star: float | None = None
    u_max: tuple[float, ...] | None = None

    @property
    def name(self) -> str:
        """The scenario's name in file names and reports: plain (CLF-QP) or hybrid (with resets)."""
        return "hybrid" if self.enable_reset else "plain"

    def bounds(self, lib) -> np.ndarray:
        """The torque bounds of the replay: these, or the library's (a sim_harness.library.Library)."""
        return lib.u_max() if self.u_max is None else np.array(self.u_max, float)


def write_samples(path: Path, t: np.ndarray, x: np.ndarray, nu: int | None = None,
                  cfg: ReplayConfig | None = None) -> None:
    """With cfg (and nu): FCSAMP02, the magic, nx, n, nu, enable_reset, omega* and u_max (NaN: the
    robot's), the records. Without: FCSAMP01, the magic, nx, n, the records (a plain run with the
    robot's omega* and bounds), the format bench/bench.c also reads."""
    t = np.asarray(t, float)
    x = np.asarray(x, float)
    assert x.ndim == 2 and len(t) == len(x)
    recs = np.column_stack([t, x]).astype("<f8").tobytes()
    if cfg is None:
        with open(path, "wb") as f:
            f.write(MAGIC_V1 + struct.pack("<II", x.shape[1], len(t)) + recs)
        return
    if nu is None:
        raise ValueError("write_samples: FCSAMP02 needs nu")
    assert cfg.u_max is None or len(cfg.u_max) == nu
    omega = float("nan") if cfg.omega_star is None else float(cfg.omega_star)
    um = [float("nan")] * nu if cfg.u_max is None else [float(v) for v in cfg.u_max]
    with open(path, "wb") as f:
        f.write(MAGIC + struct.pack("<IIIi", x.shape[1], len(t), nu, int(cfg.enable_reset)))
        f.write(struct.pack(f"<{1 + nu}d", omega, *um))
        f.write(recs)


def read_samples(path: Path) -> tuple[np.ndarray, np.ndarray, ReplayConfig]:
    data = Path(path).read_bytes()
    if data[:8] == MAGIC_V1:
        nx, n = struct.unpack("<II", data[8:16])
        off, cfg = 16, ReplayConfig()
    elif data[:8] == MAGIC:
        nx, n, nu, er = struct.unpack("<IIIi", data[8:24])
        vals = struct.unpack(f"<{1 + nu}d", data[24:32 + 8 * nu])
        um = vals[1:]
        if any(np.isnan(um)) and not all(np.isnan(um)):
            raise ValueError(f"{path}: u_max partly NaN")
        cfg = ReplayConfig(enable_reset=er, omega_star=None if np.isnan(vals[0]) else vals[0],
                           u_max=None if np.isnan(um).all() else tuple(um))
        off = 32 + 8 * nu
    else:
        raise ValueError(f"{path}: not a samples file")
    a = np.frombuffer(data[off:], dtype="<f8").reshape(n, 1 + nx)
    return a[:, 0].copy(), a[:, 1:].copy(), cfg
