"""The robot spec: ``codegen/robots/<robot>/robot.toml``, read and validated.

A robot is a folder holding a URDF and this spec; adding a robot is adding a
folder. The spec names the joint (state) order, the outputs y^a(q) of (34), the
RES-CLF parameters, the step duration and nominal trajectory y^d(t, alpha) of
(35), the torque bounds, the guard threshold omega* of (29)-(30) and the
solvers' iteration caps.

Every check here only looks at the file itself; checks against the URDF
(do the joints and frames exist?) happen in :mod:`robot.robot_model`, and
raise the same :class:`~robot.errors.SpecError` naming the field.
"""

from __future__ import annotations

import difflib
import math
import re
import tomllib
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from .errors import SpecError

# The robots' folders (URDF, robot.toml, scenario.toml): the generator's inputs, beside it.
ROBOTS_DIR = Path(__file__).resolve().parent.parent / "codegen" / "robots"
SPEC_NAME = "robot.toml"

OUTPUT_KINDS = ("com", "frame_position", "frame_rpy")
POSITION_AXES = ("x", "y", "z")
RPY_AXES = ("roll", "pitch", "yaw")
TRAJECTORY_SHAPES = ("constant", "linear", "parabola", "smooth", "pendulum", "poly")
RESET_INPUTS = ("lqr", "free")
RESET_KEEPS = ("none", "step_end")
WIDTH_MODES = ("paper", "normalized")
_IDENT = re.compile(r"^[a-z][a-z0-9_]*$")
# The sections of robot.toml.
STANCE_MODELS = ("mirror", "per_leg")   # [walking].stance_models
SECTIONS = ("robot", "outputs", "clf", "trajectory", "torque", "feasibility", "solver", "model", "contact", "walking")
# How close a stray key must be to a known one to be called its misspelling (difflib's ratio:
# 'epsilonn' ~ 'epsilon' 0.93, 'clff' ~ 'clf' 0.86; 'x_min' ~ 'x_max' only 0.6).
_CLOSE = 0.8


@dataclass(frozen=True)
class OutputSpec:
    """One controlled output y^a_i(q).

    kind = "com": the whole-body centre of mass, coordinate ``axis``.
    kind = "frame_position": the origin of ``frame``, coordinate ``axis``.
    kind = "frame_rpy": roll, pitch or yaw of ``frame`` (Pinocchio's
    ``matrixToRpy`` convention, R = Rz(yaw) Ry(pitch) Rx(roll)).
    """

    name: str
    kind: str
    axis: str
    frame: str | None = None


@dataclass(frozen=True)
class NominalSpec:
    """The nominal y^d_i(t) over one step [0, T] before it becomes alpha_i.

    shape = "constant": value.  "linear": start -> end at constant velocity.
    "parabola": start -> end plus a bump of height ``apex`` above the chord at
    t = T/2 (the swing foot's lift).  "smooth": start -> end with zero velocity
    at both ends.  "pendulum": the linear
    inverted pendulum's COM, yddot = g / height (y - zmp), from start to end
    (least squares fit with the end values and velocities exact; see
    robot/trajectory.py).  "poly": raw coefficients of t^0..t^deg.
    """

    shape: str
    value: float = 0.0
    start: float = 0.0
    end: float = 0.0
    apex: float = 0.0
    coeffs: tuple[float, ...] = ()
    zmp: float = 0.0
    height: float = 0.0


@dataclass(frozen=True)
class ModelSpec:
    """How the controller's model is made from a published URDF.

    root_frame: the stance sole; the model is re-rooted there (robot/reroot.py).
    None: the URDF is already rooted at the stance foot.
    lock: joints locked at the given positions (rad or m).
    lock_others: lock every joint not named in [robot].joints (at 0 unless in lock).
    """

    root_frame: str | None = None
    lock: tuple[tuple[str, float], ...] = ()
    lock_others: bool = False
    frames: tuple["FrameSpec", ...] = ()


@dataclass(frozen=True)
class FrameSpec:
    """A frame the spec adds to the URDF's model (e.g. a sole frame a URDF lacks):
    attached to frame ``parent`` at ``xyz`` (m), ``rpy`` (rad)."""

    name: str
    parent: str
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class ContactSpec:
    """The stance foot's contact: the ZMP and friction rows of the QP.

    The sole is the rectangle [x_min, x_max] x [y_min, y_max] (m) of the root
    frame's x-y plane; the ZMP is kept ``margin`` inside it; the normal force
    is at least ``fz_min`` (N); the tangential force lies in the pyramid
    |f_x|, |f_y| <= mu/sqrt(2) f_z inscribed in the friction cone of ``friction`` mu.
    ``planar``: the robot moves in the root frame's x-z plane (checked against
    the model by robot/robot_model.py): only the ZMP x rows and
    |f_x| <= mu f_z, with fz_min; y_min, y_max are the sole's width for a
    plant's collision box and enter no row (robot/contact.py).
    """

    x_min: float
    x_max: float
    y_min: float
    y_max: float
    margin: float
    friction: float
    fz_min: float
    planar: bool = False

    @property
    def rows(self) -> int:
        return 5 if self.planar else 9


@dataclass(frozen=True)
class PlacementSpec:
    """[walking.placement]: capture-point (LIPM) foot placement at each step's start (feasctrl_begin_step).

    ``pairs``: (COM output, swing-foot position output) on one axis, by name. At a step's start the COM's
    deviation from the gait's start gives the capture point's deviation xi0 on a linear inverted pendulum of
    ``height`` (omega = sqrt(9.81 / height)), exp(omega T) xi0 at T; the swing foot's end position becomes
    the gait's plus ``gain`` exp(omega T) xi0 (gain 1: deadbeat), clamped to +-``max_shift`` (one per pair),
    (and to >= ``min_shift``, -max_shift unless given), a constant ZMP offset takes the rest, and the COM
    output's end conditions follow that pendulum (robot/trajectory.py placement_end_shift says it in full;
    c_runtime/src/walking.c). ``velocity_weight`` (0..1) scales the COM's velocity deviation at the step's
    start: on a soft contact it is measured in the landing's transient."""

    pairs: tuple[tuple[str, str], ...]
    height: float
    gain: float
    max_shift: tuple[float, ...]
    min_shift: tuple[float, ...]
    velocity_weight: float = 1.0


@dataclass(frozen=True)
class WalkingSpec:
    """The leg swap at touchdown of ``swing_frame``: the post-impact state in
    the new stance leg's coordinates is (R q, R qdot), R = ``relabel`` (rows:
    the new coordinates). ``mirror``: the swap also mirrors the world in its
    x-z plane (a 3D robot whose model has one stance leg); robot/relabel.py
    checks R against the model's geometry. ``stance_models``: ``"mirror"``
    (one stance model serves both legs: the robot must be symmetric to
    ``relabel_tolerance``) or ``"per_leg"`` (a second model, the robot's
    mirror image, serves the other leg: robot/mirror.py)."""

    swing_frame: str
    relabel: tuple[tuple[float, ...], ...]
    mirror: bool = False
    stance_models: str = "mirror"
    relabel_tolerance: float = 1e-8
    placement: PlacementSpec | None = None


@dataclass(frozen=True)
class SolverSpec:
    """Iteration caps and tolerances of the solvers inside the tick.

    qp_*: the embedded OSQP that solves the QP (19) every tick.
    relax_weight: p in min mu'mu + p delta^2, the CLF-relaxed QP used when
    the width says (19) is infeasible (Galloway et al.).
    contact_relax_weight: p_c of the contact rows' relaxation zeta, used only
    when even the CLF-relaxed QP is infeasible (codegen/tick_qp.py).
    torque_rate_weight: lambda of the tick QP's torque-rate term, min mu'mu +
    lambda s(width) |(u - u_prev) / u_max|^2 with u = N mu + u0 and u_prev the
    last tick's torque (docs/feasibility.md: "No chatter"); 0 leaves the paper's min mu'mu.
    torque_rate_onset, torque_rate_full: s(width) rises linearly from 0 at
    the (normalised) width torque_rate_onset to 1 at torque_rate_full.
    clf_soft_gain: A > 0 makes the CLF row soft on every tick, min mu'mu + p delta^2 with p = A / |a|^2 (a
    the row's normal in mu): where no input row binds, mu meets A / (1 + A) of the row's demand, and the
    QP's conditioning no longer follows |a| (docs/figures.md: "Where the chaos starts"); 0 (default):
    the paper's hard row, relaxed (relax_weight) only where the width says (19) is empty.
    clf_feedback_gain: K > 0 replaces the cost mu'mu by |mu - K mu_nom|^2, mu_nom = -(1/eps) G' P_eps eta =
    -a / (2 eps), the RES-CLF's own linear feedback, which meets the CLF row (17) with margin: where no input
    row binds the QP returns K mu_nom (K >= 1) instead of the row's minimum-norm point, so a soft CLF row
    (clf_soft_gain) keeps tracking; 0 (default): the paper's min mu'mu.
    torque_rate_max: r of the tick QP's slew-rate rows |u_i - u_prev,i| <=
    r u_max,i (a motor driver's slew limit, docs/feasibility.md: "No chatter"), which
    tighten the torque box within a step; the CLF row gives way first, the
    rate rows only when the torque box and contact rows cannot be met within
    them (info.rate_relaxed); 0: no rate rows.
    qp_warm_active_set: start each tick's QP (and each SQP subproblem) with
    the exact active-set method from the previous active set, calling OSQP
    only when that fails; false: OSQP first, every time.
    lp_max_iter: simplex pivots of the width LP (11).
    sqp_*: the reset's SQP on the QCQP (24): iterations, OSQP iterations per
    subproblem, and the tolerance on the step and the constraint violation.
    """

    qp_max_iter: int = 200
    qp_eps_abs: float = 1e-7
    qp_eps_rel: float = 1e-7
    qp_rho: float = 0.1
    qp_check_termination: int = 5
    relax_weight: float = 1e4
    contact_relax_weight: float = 1e8
    clf_soft_gain: float = 0.0
    clf_feedback_gain: float = 0.0
    torque_rate_weight: float = 1e4
    torque_rate_onset: float = 0.8
    torque_rate_full: float = 0.5
    torque_rate_max: float = 0.1
    qp_warm_active_set: bool = True
    lp_max_iter: int = 100
    sqp_max_iter: int = 15
    reset_budget: int = 0  # SQP phases per tick (0: the whole reset on the guard tick)
    sqp_qp_max_iter: int = 100
    sqp_tol: float = 1e-9
    t_max: float | None = None  # None: 1.5 T


@dataclass(frozen=True)
class RobotSpec:
    """A validated robot spec (see the module docstring)."""

    name: str
    folder: Path
    spec_path: Path
    urdf_path: Path
    urdf_source: str             # as the spec names it: a path in the folder, or package://...
    description: str
    joints: tuple[str, ...]
    outputs: tuple[OutputSpec, ...]
    epsilon: float
    q_weights: tuple[float, ...]
    lqr_r: float
    duration: float
    degree: int
    nominal: tuple[NominalSpec, ...]
    u_max: tuple[float, ...] | None  # None: the URDF's effort limits
    omega_star: float
    width_mode: str
    reset_target: float          # omega_target of the QCQP (24): w >= omega_target
    v_floor: float               # V_f: the normalised width counts the CLF's decay of V above V_f
    reset_regularization: float  # rho of the QCQP's cost (codegen/qcqp.py)
    solver: SolverSpec = field(default_factory=SolverSpec)
    # the QCQP's input: "lqr" fixes mu = -K e (22), the paper's; "free" leaves mu a decision variable,
    # as the width LP (11) does (codegen/qcqp.py)
    reset_input: str = "lqr"
    # the reset's acceptance test on the step end: an alpha* that moves some y^d_i(T) (the footfall, the
    # COM at touchdown; m or rad) by more than this is refused (status 6, alpha kept); 0: no test (the paper)
    reset_step_end_max: float = 0.0
    # what the reset keeps of the step: "none" (the paper: alpha* free); "step_end": y^d, ydot^d, yddot^d at T
    # of every output (the footfall and the touchdown state), alpha* = alpha + Z delta (codegen/qcqp.py)
    reset_keep: str = "none"
    # the rate guard (c_runtime/src/rate_guard.c): in a step's first rate_guard_until seconds of step clock,
    # the width LP over the tick QP's stage-0 rows (the torque rows within the slew-rate rows, input rows'
    # scales times [solver].torque_rate_max) at or below rate_guard_omega resets alpha with the
    # rate-tightened input rows; 0: off (the emitted C as without it)
    rate_guard_until: float = 0.0
    rate_guard_omega: float = 0.0
    model: ModelSpec = field(default_factory=ModelSpec)
    contact: ContactSpec | None = None
    walking: WalkingSpec | None = None

    @property
    def nzmp(self) -> int:
        return self.contact.rows if self.contact is not None else 0

    @property
    def n_outputs(self) -> int:
        return len(self.outputs)

    @property
    def t_max(self) -> float:
        return self.solver.t_max if self.solver.t_max is not None else 1.5 * self.duration

    def canonical(self) -> dict[str, Any]:
        """The spec as plain data (paths relative to the robot folder), for hashing."""
        d = asdict(self)
        d["folder"] = self.folder.name
        d["spec_path"] = self.spec_path.name
        d["urdf_path"] = self.urdf_source
        return d


class TomlReader:
    """Typed access to a TOML table that names the field in every error."""

    def __init__(self, path: Path, table: dict[str, Any], where: str, known: tuple[str, ...] = ()):
        self.path, self.table, self.where = path, table, where
        self.used: set[str] = set()
        self.known = set(known)   # keys read later (not misspellings of one read now)

    def _field(self, key: str) -> str:
        return f"[{self.where}].{key}" if self.where else f"[{key}]"

    def fail(self, key: str, message: str):
        raise SpecError(self.path, self._field(key), message)

    def get(self, key: str, default: Any = ..., *, required: bool = False) -> Any:
        self.used.add(key)
        if key not in self.table:
            if required or default is ...:
                self.missing(key)
            return default
        return self.table[key]

    def missing(self, key: str):
        """A required key is absent: a stray key close to it is its misspelling, named first."""
        stray = [k for k in self.table if k not in self.used and k not in self.known]
        close = difflib.get_close_matches(key, stray, n=1, cutoff=_CLOSE)
        if close:
            what = "unknown section" if not self.where else "unknown key"
            self.fail(close[0], f"{what}; did you mean {self._name(key)}?")
        self.fail(key, "is missing")

    def _name(self, key: str) -> str:
        return f"[{key}]" if not self.where else repr(key)

    def string(self, key: str, default: Any = ..., choices: tuple[str, ...] | None = None) -> str:
        v = self.get(key, default)
        if not isinstance(v, str):
            self.fail(key, f"must be a string, got {v!r}")
        if choices is not None and v not in choices:
            self.fail(key, f"must be one of {', '.join(choices)}; got {v!r}")
        return v

    def number(self, key: str, default: Any = ..., *, lo: float | None = None, hi: float | None = None,
               lo_open: bool = False, hi_open: bool = False) -> float:
        v = self.get(key, default)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            self.fail(key, f"must be a number, got {v!r}")
        v = float(v)
        if not math.isfinite(v):
            self.fail(key, f"must be finite, got {v!r}")
        if lo is not None and (v < lo or (lo_open and v == lo)):
            self.fail(key, f"must be {'>' if lo_open else '>='} {lo:g}, got {v:g}")
        if hi is not None and (v > hi or (hi_open and v == hi)):
            self.fail(key, f"must be {'<' if hi_open else '<='} {hi:g}, got {v:g}")
        return v

    def integer(self, key: str, default: Any = ..., *, lo: int | None = None, hi: int | None = None) -> int:
        v = self.get(key, default)
        if isinstance(v, bool) or not isinstance(v, int):
            self.fail(key, f"must be an integer, got {v!r}")
        if lo is not None and v < lo:
            self.fail(key, f"must be >= {lo}, got {v}")
        if hi is not None and v > hi:
            self.fail(key, f"must be <= {hi}, got {v}")
        return v

    def numbers(self, key: str, default: Any = ..., *, length: int | None = None, positive: bool = False) -> tuple[float, ...]:
        v = self.get(key, default)
        if not isinstance(v, list) or not all(isinstance(e, (int, float)) and not isinstance(e, bool) for e in v):
            self.fail(key, f"must be a list of numbers, got {v!r}")
        if length is not None and len(v) != length:
            self.fail(key, f"must have {length} entries, got {len(v)}")
        out = tuple(float(e) for e in v)
        if not all(math.isfinite(e) for e in out):
            self.fail(key, "entries must be finite")
        if positive and not all(e > 0 for e in out):
            self.fail(key, f"entries must be > 0, got {list(out)}")
        return out

    def table_of(self, key: str, default: Any = ...) -> dict[str, Any]:
        v = self.get(key, default)
        if not isinstance(v, dict):
            self.fail(key, f"must be a table, got {v!r}")
        return v

    def reject_unknown(self) -> None:
        unknown = sorted(set(self.table) - self.used)
        if unknown:
            known = sorted(self.used | self.known)
            close = difflib.get_close_matches(unknown[0], known, n=1, cutoff=_CLOSE)
            hint = f"did you mean {self._name(close[0])}? " if close else ""
            what = "unknown section" if not self.where else "unknown key"
            raise SpecError(self.path, self._field(unknown[0]), f"{what}; {hint}(known: {', '.join(known)})")


def _boolean(r: TomlReader, key: str, default: bool) -> bool:
    v = r.get(key, default)
    if not isinstance(v, bool):
        r.fail(key, f"must be true or false, got {v!r}")
    return v


def _identifier(r: TomlReader, key: str) -> str:
    s = r.string(key)
    if not _IDENT.match(s):
        r.fail(key, f"must be a lowercase C identifier ([a-z][a-z0-9_]*), got {s!r}")
    return s


def _read_output(path: Path, i: int, table: Any) -> OutputSpec:
    if not isinstance(table, dict):
        raise SpecError(path, f"[[outputs]][{i}]", "must be a table")
    r = TomlReader(path, table, f"outputs[{i}]")
    name = _identifier(r, "name")
    kind = r.string("kind", choices=OUTPUT_KINDS)
    axes = RPY_AXES if kind == "frame_rpy" else POSITION_AXES
    axis = r.string("axis", choices=axes)
    frame = None
    if kind != "com":
        frame = r.string("frame")
    r.reject_unknown()
    return OutputSpec(name=name, kind=kind, axis=axis, frame=frame)


def read_nominal(path: Path, output: str, table: Any, degree: int, where: str | None = None) -> NominalSpec:
    where = where or f"trajectory.nominal.{output}"
    if not isinstance(table, dict):
        raise SpecError(path, f"[{where}]", "must be a table")
    r = TomlReader(path, table, where)
    shape = r.string("shape", choices=TRAJECTORY_SHAPES)
    if shape == "constant":
        ns = NominalSpec(shape, value=r.number("value"))
    elif shape == "linear":
        ns = NominalSpec(shape, start=r.number("start"), end=r.number("end"))
    elif shape == "parabola":
        ns = NominalSpec(shape, start=r.number("start"), end=r.number("end"), apex=r.number("apex"))
    elif shape == "smooth":
        ns = NominalSpec(shape, start=r.number("start"), end=r.number("end"))
    elif shape == "pendulum":
        ns = NominalSpec(shape, start=r.number("start"), end=r.number("end"), zmp=r.number("zmp"),
                         height=r.number("height", lo=0.0, lo_open=True))
        if degree < 4:
            r.fail("shape", "a 'pendulum' needs degree >= 4")
    else:
        ns = NominalSpec(shape, coeffs=r.numbers("coeffs", length=degree + 1))
    r.reject_unknown()
    return ns


def load_spec(robot_or_path: str | Path) -> RobotSpec:
    """Read and validate a robot spec.

    ``robot_or_path`` is a robot name (a folder under ``codegen/robots``), a
    robot folder, or the path of a ``robot.toml``.

    Raises
    ------
    SpecError
        Naming the file and the field for every problem found in the file.
    """
    p = Path(robot_or_path)
    if p.suffix == ".toml":
        spec_path = p
    elif p.is_dir():
        spec_path = p / SPEC_NAME
    elif len(p.parts) == 1:
        spec_path = ROBOTS_DIR / p / SPEC_NAME
    else:
        spec_path = p / SPEC_NAME
    spec_path = spec_path.resolve()
    if not spec_path.is_file():
        known = sorted(d.name for d in ROBOTS_DIR.iterdir() if (d / SPEC_NAME).is_file()) if ROBOTS_DIR.is_dir() else []
        raise SpecError(spec_path, "(file)", f"no such spec file (known robots: {', '.join(known) or 'none'})")
    try:
        data = tomllib.loads(spec_path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise SpecError(spec_path, "(syntax)", f"not valid TOML: {e}") from None
    folder = spec_path.parent
    top = TomlReader(spec_path, data, "", known=SECTIONS)

    robot = TomlReader(spec_path, top.table_of("robot"), "robot")
    name = _identifier(robot, "name")
    if name != folder.name:
        robot.fail("name", f"must equal the robot's folder name {folder.name!r}, got {name!r}")
    urdf_rel = robot.string("urdf")
    urdf_path = _resolve_urdf(robot, folder, urdf_rel)
    description = robot.string("description", "")
    joints_v = robot.get("joints")
    if not isinstance(joints_v, list) or not joints_v or not all(isinstance(j, str) for j in joints_v):
        robot.fail("joints", f"must be a non-empty list of joint names, got {joints_v!r}")
    if len(set(joints_v)) != len(joints_v):
        robot.fail("joints", "names must be unique")
    robot.reject_unknown()
    n = len(joints_v)

    outs_v = top.get("outputs")
    if not isinstance(outs_v, list) or not outs_v:
        raise SpecError(spec_path, "[[outputs]]", "must be a non-empty array of tables")
    outputs = tuple(_read_output(spec_path, i, t) for i, t in enumerate(outs_v))
    names = [o.name for o in outputs]
    dup = {x for x in names if names.count(x) > 1}
    if dup:
        raise SpecError(spec_path, "[[outputs]].name", f"duplicate output name(s): {', '.join(sorted(dup))}")
    m = len(outputs)
    if m != n:
        # Feedback linearisation (15) needs A_io = L_g L_f y square.
        raise SpecError(spec_path, "[[outputs]]", f"needs as many outputs as actuated joints ({n}) so that A_io is square; got {m}")

    clf = TomlReader(spec_path, top.table_of("clf"), "clf")
    epsilon = clf.number("epsilon", lo=0.0, hi=1.0, lo_open=True, hi_open=True)
    qw = clf.get("q_weights", 1.0)
    if isinstance(qw, (int, float)) and not isinstance(qw, bool):
        q_weights = tuple([clf.number("q_weights", lo=0.0, lo_open=True)] * (2 * m))
    else:
        q_weights = clf.numbers("q_weights", length=2 * m, positive=True)
    lqr_r = clf.number("lqr_r", 1.0, lo=0.0, lo_open=True)
    clf.reject_unknown()

    traj = TomlReader(spec_path, top.table_of("trajectory"), "trajectory")
    duration = traj.number("duration", lo=0.0, lo_open=True)
    degree = traj.integer("degree", 4, lo=2, hi=8)
    nominal_t = traj.table_of("nominal")
    traj.reject_unknown()
    for key in nominal_t:
        if key not in names:
            close = difflib.get_close_matches(key, names, n=1, cutoff=_CLOSE)
            hint = f"did you mean [trajectory.nominal.{close[0]}]? " if close else ""
            raise SpecError(spec_path, f"[trajectory.nominal.{key}]",
                            f"is not an output; {hint}(outputs: {', '.join(names)})")
    nominal = []
    for o in outputs:
        if o.name not in nominal_t:
            raise SpecError(spec_path, f"[trajectory.nominal.{o.name}]", "is missing: every output needs a nominal trajectory")
        nominal.append(read_nominal(spec_path, o.name, nominal_t[o.name], degree))

    torque = TomlReader(spec_path, top.table_of("torque", {}), "torque")
    um = torque.get("u_max", "urdf")
    u_max = None if um == "urdf" else torque.numbers("u_max", length=n, positive=True)
    torque.reject_unknown()

    feas = TomlReader(spec_path, top.table_of("feasibility"), "feasibility")
    omega_star = feas.number("omega_star")
    width_mode = feas.string("width", "paper", choices=WIDTH_MODES)
    reset_target = feas.number("reset_target", omega_star, lo=omega_star)
    reset_regularization = feas.number("reset_regularization", 1e-2, lo=0.0, lo_open=True)
    v_floor = feas.number("v_floor", 1e-6, lo=0.0, lo_open=True)
    reset_input = feas.string("reset_input", "lqr", choices=RESET_INPUTS)
    reset_step_end_max = feas.number("reset_step_end_max", 0.0, lo=0.0)
    reset_keep = feas.string("reset_keep", "none", choices=RESET_KEEPS)
    if reset_keep == "step_end" and degree < 4:
        raise SpecError(spec_path, "[feasibility].reset_keep",
                        "'step_end' needs [trajectory].degree >= 4 (2 free coefficients per output once "
                        "y^d, ydot^d, yddot^d at T are kept)")
    rate_guard_until = feas.number("rate_guard_until", 0.0, lo=0.0)
    # its threshold, in the rate-aware width's unit (a fraction of the per-tick rate range); default omega*
    rate_guard_omega = (feas.number("rate_guard_omega", lo=0.0, lo_open=True, hi=1.0)
                        if "rate_guard_omega" in feas.table else omega_star)
    if rate_guard_until > 0 and width_mode != "normalized":
        raise SpecError(spec_path, "[feasibility].rate_guard_until",
                        "the rate guard needs [feasibility].width = \"normalized\" (its width is the normalised "
                        "width's rows with the slew-rate rows' scales)")
    feas.reject_unknown()

    sol = TomlReader(spec_path, top.table_of("solver", {}), "solver")
    d = SolverSpec()
    solver = SolverSpec(
        qp_max_iter=sol.integer("qp_max_iter", d.qp_max_iter, lo=1, hi=100000),
        qp_eps_abs=sol.number("qp_eps_abs", d.qp_eps_abs, lo=0.0, lo_open=True),
        qp_eps_rel=sol.number("qp_eps_rel", d.qp_eps_rel, lo=0.0),
        qp_rho=sol.number("qp_rho", d.qp_rho, lo=0.0, lo_open=True),
        qp_check_termination=sol.integer("qp_check_termination", d.qp_check_termination, lo=1),
        relax_weight=sol.number("relax_weight", d.relax_weight, lo=0.0, lo_open=True),
        contact_relax_weight=sol.number("contact_relax_weight", d.contact_relax_weight, lo=0.0, lo_open=True),
        clf_soft_gain=sol.number("clf_soft_gain", d.clf_soft_gain, lo=0.0),
        clf_feedback_gain=sol.number("clf_feedback_gain", d.clf_feedback_gain, lo=0.0),
        torque_rate_weight=sol.number("torque_rate_weight", d.torque_rate_weight, lo=0.0),
        torque_rate_onset=sol.number("torque_rate_onset", d.torque_rate_onset),
        torque_rate_full=sol.number("torque_rate_full", d.torque_rate_full, hi=sol.number("torque_rate_onset", d.torque_rate_onset), hi_open=True),
        torque_rate_max=sol.number("torque_rate_max", d.torque_rate_max, lo=0.0),
        qp_warm_active_set=_boolean(sol, "qp_warm_active_set", d.qp_warm_active_set),
        lp_max_iter=sol.integer("lp_max_iter", d.lp_max_iter, lo=1, hi=100000),
        sqp_max_iter=sol.integer("sqp_max_iter", d.sqp_max_iter, lo=1, hi=1000),
        reset_budget=sol.integer("reset_budget", d.reset_budget, lo=0, hi=1000),
        sqp_qp_max_iter=sol.integer("sqp_qp_max_iter", d.sqp_qp_max_iter, lo=1, hi=100000),
        sqp_tol=sol.number("sqp_tol", d.sqp_tol, lo=0.0, lo_open=True),
        t_max=sol.number("t_max", lo=duration) if "t_max" in sol.table else None,
    )
    sol.used.add("t_max")
    sol.reject_unknown()
    if rate_guard_until > 0 and not solver.torque_rate_max > 0:
        raise SpecError(spec_path, "[feasibility].rate_guard_until",
                        "the rate guard needs the slew-rate rows: [solver].torque_rate_max > 0")
    if rate_guard_until > 0 and solver.reset_budget > 0:
        raise SpecError(spec_path, "[feasibility].rate_guard_until",
                        "the rate guard's reset is immediate: [solver].reset_budget must be 0")

    mod = TomlReader(spec_path, top.table_of("model", {}), "model")
    root_frame = mod.string("root_frame") if "root_frame" in mod.table else None
    mod.used.add("root_frame")
    lock_t = mod.table_of("lock", {})
    lock = []
    for joint, value in lock_t.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise SpecError(spec_path, f"[model.lock].{joint}", f"must be a finite position, got {value!r}")
        if joint in joints_v:
            raise SpecError(spec_path, f"[model.lock].{joint}", "is also in [robot].joints: a joint is kept or locked")
        lock.append((joint, float(value)))
    lock_others = mod.get("lock_others", False)
    if not isinstance(lock_others, bool):
        mod.fail("lock_others", f"must be true or false, got {lock_others!r}")
    frames = []
    for k, ft in enumerate(mod.get("frames", [])):
        if not isinstance(ft, dict):
            raise SpecError(spec_path, f"[[model.frames]][{k}]", "must be a table")
        fr = TomlReader(spec_path, ft, f"model.frames[{k}]")
        frames.append(FrameSpec(name=fr.string("name"), parent=fr.string("parent"),
                                xyz=fr.numbers("xyz", length=3), rpy=fr.numbers("rpy", [0.0, 0.0, 0.0], length=3)))
        fr.reject_unknown()
    mod.reject_unknown()
    model = ModelSpec(root_frame=root_frame, lock=tuple(sorted(lock)), lock_others=lock_others, frames=tuple(frames))

    contact = None
    if "contact" in top.table:
        con = TomlReader(spec_path, top.table_of("contact"), "contact",
                      known=("x_min", "x_max", "y_min", "y_max", "margin", "friction", "fz_min"))
        contact = ContactSpec(
            x_min=con.number("x_min"), x_max=con.number("x_max"), y_min=con.number("y_min"), y_max=con.number("y_max"),
            margin=con.number("margin", 0.0, lo=0.0), friction=con.number("friction", lo=0.0, lo_open=True),
            fz_min=con.number("fz_min", 0.0, lo=0.0), planar=_boolean(con, "planar", False))
        con.reject_unknown()
        if not (contact.x_min + 2 * contact.margin < contact.x_max and contact.y_min + 2 * contact.margin < contact.y_max):
            raise SpecError(spec_path, "[contact]", "the sole rectangle minus its margin is empty")
        if root_frame is None:
            raise SpecError(spec_path, "[contact]", "needs [model].root_frame: the contact is the root frame's sole")

    walking = None
    if "walking" in top.table:
        wr = TomlReader(spec_path, top.table_of("walking"), "walking")
        rel = wr.get("relabel", required=True)
        n = len(joints_v)
        if (not isinstance(rel, list) or len(rel) != n
                or any(not isinstance(r, list) or len(r) != n for r in rel)
                or any(isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v)
                       for r in rel for v in r)):
            wr.fail("relabel", f"must be a {n} x {n} matrix of finite numbers (a list of {n} rows)")
        walking = WalkingSpec(swing_frame=wr.string("swing_frame"),
                              relabel=tuple(tuple(float(v) for v in r) for r in rel),
                              mirror=_boolean(wr, "mirror", False),
                              stance_models=wr.string("stance_models", "mirror", choices=STANCE_MODELS),
                              relabel_tolerance=wr.number("relabel_tolerance", 1e-8, lo=0.0, lo_open=True, hi=1e-3),
                              placement=_read_placement(spec_path, wr, outputs))
        wr.reject_unknown()
        if degree < 4:
            raise SpecError(spec_path, "[walking]", "re-fitting each step's trajectory needs [trajectory].degree >= 4")

    top.used.update(SECTIONS)
    top.reject_unknown()

    return RobotSpec(
        name=name, folder=folder, spec_path=spec_path, urdf_path=urdf_path, urdf_source=urdf_rel,
        description=description,
        joints=tuple(joints_v), outputs=outputs, epsilon=epsilon, q_weights=q_weights, lqr_r=lqr_r,
        duration=duration, degree=degree, nominal=tuple(nominal), u_max=u_max,
        omega_star=omega_star, width_mode=width_mode, reset_target=reset_target, v_floor=v_floor,
        reset_input=reset_input, reset_step_end_max=reset_step_end_max,
        rate_guard_until=rate_guard_until, rate_guard_omega=rate_guard_omega,
        reset_keep=reset_keep, reset_regularization=reset_regularization, solver=solver, model=model, contact=contact, walking=walking,
    )


def _read_placement(spec_path: Path, wr: TomlReader, outputs: tuple[OutputSpec, ...]) -> PlacementSpec | None:
    """[walking.placement] (optional): see PlacementSpec."""
    if wr.get("placement", None) is None:
        return None
    pr = TomlReader(spec_path, wr.table_of("placement"), "walking.placement")
    swing = wr.table.get("swing_frame")
    by_name = {o.name: o for o in outputs}
    pairs_v = pr.get("pairs")
    if (not isinstance(pairs_v, list) or not pairs_v
            or any(not isinstance(p, list) or len(p) != 2 or not all(isinstance(e, str) for e in p) for p in pairs_v)):
        pr.fail("pairs", 'must be a non-empty list of [COM output, swing foot output] name pairs, '
                         f'e.g. [["com_x", "swing_foot_x"]]; got {pairs_v!r}')
    seen: set[str] = set()
    for c, f in pairs_v:
        for name in (c, f):
            if name not in by_name:
                pr.fail("pairs", f"{name!r} is not an output (outputs: {', '.join(by_name)})")
            if name in seen:
                pr.fail("pairs", f"{name!r} is in more than one pair")
            seen.add(name)
        oc, of = by_name[c], by_name[f]
        if oc.kind != "com" or oc.axis not in ("x", "y"):
            pr.fail("pairs", f"{c!r} must be a COM output on x or y (a pendulum's horizontal axis); "
                             f"it is kind {oc.kind!r}, axis {oc.axis!r}")
        if of.kind != "frame_position" or of.frame != swing or of.axis != oc.axis:
            pr.fail("pairs", f"{f!r} must be the swing frame {swing!r}'s position on {c!r}'s axis {oc.axis!r}; "
                             f"it is kind {of.kind!r}, frame {of.frame!r}, axis {of.axis!r}")
    # max_shift: one bound for every pair, or one per pair (e.g. a lateral one that keeps the soles apart)
    ms = pr.get("max_shift")
    if isinstance(ms, list):
        max_shift = pr.numbers("max_shift", length=len(pairs_v))
        if any(v < 0 for v in max_shift):
            pr.fail("max_shift", f"entries must be >= 0, got {list(max_shift)}")
    else:
        max_shift = (pr.number("max_shift", lo=0.0),) * len(pairs_v)
    # min_shift: the lower bound (<= 0), -max_shift unless given: e.g. a lateral step that may widen more
    # than it narrows (the swing sole must not reach the stance sole)
    mn = pr.get("min_shift", None)
    if mn is None:
        min_shift = tuple(-v for v in max_shift)
    elif isinstance(mn, list):
        min_shift = pr.numbers("min_shift", length=len(pairs_v))
    else:
        min_shift = (pr.number("min_shift", hi=0.0),) * len(pairs_v)
    if any(v > 0 for v in min_shift):
        pr.fail("min_shift", f"entries must be <= 0 (a lower bound of the foot's shift), got {list(min_shift)}")
    placement = PlacementSpec(pairs=tuple((c, f) for c, f in pairs_v),
                              height=pr.number("height", lo=0.0, lo_open=True),
                              gain=pr.number("gain", 1.0, lo=0.0, hi=2.0),
                              max_shift=max_shift, min_shift=min_shift,
                              velocity_weight=pr.number("velocity_weight", 1.0, lo=0.0, hi=1.0))
    pr.reject_unknown()
    return placement


def _resolve_urdf(robot: TomlReader, folder: Path, source: str) -> Path:
    """A path in the robot folder, or package://<pkg>/<path> of an installed package (robot/package_path.py)."""
    if source.startswith("package://"):
        from .package_path import resolve

        pkg, _, rel = source[len("package://"):].partition("/")
        path, message = resolve(pkg, rel)
        if path is None:
            robot.fail("urdf", message)
    else:
        path = (folder / source).resolve()
    if not path.is_file():
        robot.fail("urdf", f"no such file: {path}")
    return path
