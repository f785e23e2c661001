"""A robot's closed-loop scenario: ``codegen/robots/<robot>/scenario.toml``, read and validated.

Plant and controller rates, the initial state (nominal post-impact state by
inverse kinematics, plus a perturbation) and the touchdown event; for robots
that walk, the [walking] section: the number of steps, the gait (outputs
whose trajectory differs from the robot's nominal single step, in the spec's
[trajectory.nominal] format), its torque bounds, and the push and
ground-height experiments.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass

import numpy as np

from .errors import SpecError
from .robot_model import RobotModel
from .spec import NominalSpec, TomlReader, read_nominal
from .trajectory import nominal_coefficients

SCENARIO_NAME = "scenario.toml"


@dataclass(frozen=True)
class Scenario:
    plant_dt: float
    control_rate: float
    q_guess: np.ndarray
    dq: np.ndarray
    dqd: np.ndarray
    touchdown_frame: str
    touchdown_after: float
    u_max: np.ndarray | None  # the scenario's torque bounds (None: the robot's)
    walking: "WalkingScenario | None" = None

    @property
    def control_dt(self) -> float:
        return 1.0 / self.control_rate

    @property
    def substeps(self) -> int:
        return max(1, int(round(self.control_dt / self.plant_dt)))


@dataclass(frozen=True)
class WalkingScenario:
    steps: int
    gait: dict[str, NominalSpec]      # per output name, where the gait differs from the nominal step
    u_max: np.ndarray | None          # None: the robot's torque bounds
    push_frame: str
    push_force: np.ndarray            # N, world axes
    push_step: int                    # the push starts in this step ...
    push_phase: float                 # ... at this fraction of T
    push_duration: float              # s
    ground_step: int                  # the ground changes under this step's landing foot
    ground_height: float              # m (positive: a step up)

    def gait_alpha(self, robot: RobotModel) -> np.ndarray:
        spec = robot.spec
        return np.concatenate([nominal_coefficients(self.gait.get(o.name, n), spec.duration, spec.degree)
                               for o, n in zip(spec.outputs, spec.nominal)])


def _load_walking(path, robot: RobotModel, table: dict) -> WalkingScenario:
    n = robot.n
    wr = TomlReader(path, table, "walking")
    names = [o.name for o in robot.spec.outputs]
    gait = {}
    for name, t in wr.table_of("gait", {}).items():
        if name not in names:
            raise SpecError(path, f"[walking.gait.{name}]", f"no such output (outputs: {', '.join(names)})")
        gait[name] = read_nominal(path, name, t, robot.spec.degree, where=f"walking.gait.{name}")
    push = TomlReader(path, wr.table_of("push", {}), "walking.push")
    ground = TomlReader(path, wr.table_of("ground", {}), "walking.ground")
    w = WalkingScenario(
        steps=wr.integer("steps", 20, lo=1),
        gait=gait,
        u_max=np.array(wr.numbers("u_max", length=n, positive=True)) if "u_max" in wr.table else None,
        push_frame=push.string("frame", robot.model.frames[1].name if len(robot.model.frames) > 1 else "universe"),
        push_force=np.array(push.numbers("force", [0.0, 0.0, 0.0], length=3)),
        push_step=push.integer("step", 2, lo=0),
        push_phase=push.number("phase", 0.3, lo=0.0, hi=1.0),
        push_duration=push.number("duration", 0.1, lo=0.0),
        ground_step=ground.integer("step", 2, lo=0),
        ground_height=ground.number("height", 0.0),
    )
    wr.used.add("u_max")
    for r in (wr, push, ground):
        r.reject_unknown()
    if "frame" in push.table and not robot.model.existFrame(w.push_frame):
        push.fail("frame", f"unknown frame {w.push_frame!r}")
    return w


def load_scenario(robot: RobotModel) -> Scenario:
    path = robot.spec.folder / SCENARIO_NAME
    if not path.is_file():
        raise SpecError(path, "(file)", "no scenario file for this robot")
    data = tomllib.loads(path.read_text())
    n = robot.n
    plant = TomlReader(path, data.get("plant", {}), "plant")
    ctrl = TomlReader(path, data.get("controller", {}), "controller")
    init = TomlReader(path, data.get("initial", {}), "initial")
    td = TomlReader(path, data.get("touchdown", {}), "touchdown")
    sc = Scenario(
        plant_dt=plant.number("dt", 1e-4, lo=0.0, lo_open=True),
        control_rate=ctrl.number("rate", 1000.0, lo=0.0, lo_open=True),
        q_guess=np.array(init.numbers("q_guess", length=n)),
        dq=np.array(init.numbers("dq", [0.0] * n, length=n)),
        dqd=np.array(init.numbers("dqd", [0.0] * n, length=n)),
        touchdown_frame=td.string("frame"),
        touchdown_after=td.number("after", 0.5, lo=0.0, hi=1.0),
        u_max=np.array(ctrl.numbers("u_max", length=n, positive=True)) if "u_max" in ctrl.table else None,
        walking=_load_walking(path, robot, data["walking"]) if "walking" in data else None,
    )
    if "walking" in data and robot.spec.walking is None:
        raise SpecError(path, "[walking]", f"the robot's spec ({robot.spec.spec_path.name}) has no [walking] section")
    ctrl.used.add("u_max")
    for r in (plant, ctrl, init, td):
        r.reject_unknown()
    if not robot.model.existFrame(sc.touchdown_frame):
        td.fail("frame", f"unknown frame {sc.touchdown_frame!r}")
    return sc


def tight_walk_bounds(robot: RobotModel, u_max: np.ndarray) -> np.ndarray:
    """The walk's version of the single step's tight bounds: per joint the larger of it and its mirror.

    A bound belongs to a motor, and in a walk every motor is the stance leg's on one step and the swing
    leg's on the next (``[walking].relabel``). A single step may derate one role only (biped3d's Figs.
    2-3 swing ankle at 10 N m); carried into a walk as it stands, the physical motor would then be
    clipped at 10 N m when its leg stands. Symmetric bounds (biped2d, biped2d_flat) are unchanged."""
    u = np.asarray(u_max, float)
    if robot.spec.walking is None:
        return u.copy()
    return np.maximum(u, np.abs(np.array(robot.spec.walking.relabel, float)) @ u)
