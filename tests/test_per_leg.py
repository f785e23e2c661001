"""One stance model per leg ([walking].stance_models = "per_leg", issue 16): the robot's mirror image
(robot/mirror.py) serves the other stance leg, so a robot that is not mirror-symmetric walks.

* for a symmetric robot (biped3d) the mirrored model is the model: D(q), h, the outputs and the contact
  wrench map agree to 1e-12;
* the spec field is validated with the file and field named;
* an asymmetric biped3d (the left leg's thigh, shin and ankle links 3-6 % heavier, with more inertia and
  a shifted COM: a test-local URDF copy) is refused with "mirror" and walks with "per_leg": C against
  the Python reference across the leg swaps, on the welded plant whose odd steps use the mirrored model.
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from codegen.pipeline import derive_all
from robot.errors import SpecError
from robot.relabel import relabel_error
from robot.robot_model import load_robot
from robot.spec import ROBOTS_DIR, load_spec
from sim_harness.pin_numerics import PinNumerics


# The left leg's links made heavier (mass x (1 + k)), with more inertia and the COM moved: a few %.
HEAVIER = {"leg_left_3_link": 0.04, "leg_left_4_link": 0.06, "leg_left_5_link": 0.03, "leg_left_6_link": 0.05}


def variant(tmp: Path, name: str, stance_models: str | None, heavier: dict[str, float] | None = None) -> Path:
    """biped3d's folder as robot ``name``, with [walking].stance_models and the left leg's links edited."""
    d = tmp / name
    shutil.copytree(ROBOTS_DIR / "biped3d", d)
    (d / "biped3d.urdf").rename(d / f"{name}.urdf")
    toml = (d / "robot.toml").read_text()
    toml = toml.replace('name = "biped3d"', f'name = "{name}"', 1).replace('"biped3d.urdf"', f'"{name}.urdf"', 1)
    assert f'"{name}.urdf"' in toml
    if stance_models is not None:
        toml = toml.replace("[walking]\n", f'[walking]\nstance_models = "{stance_models}"\n', 1)
    (d / "robot.toml").write_text(toml)
    urdf = (d / f"{name}.urdf").read_text()
    for link, k in (heavier or {}).items():
        block = re.search(rf'<link name="{link}">.*?</link>', urdf, re.S).group(0)
        new = re.sub(r'<mass value="([0-9.e+-]+)"/>', lambda m: f'<mass value="{float(m.group(1)) * (1 + k)!r}"/>', block)
        new = re.sub(r'(i[xyz]{2})="([0-9.e+-]+)"', lambda m: f'{m.group(1)}="{float(m.group(2)) * (1 + 1.5 * k)!r}"', new)
        new = re.sub(r'<origin xyz="([0-9.e+-]+) ', lambda m: f'<origin xyz="{float(m.group(1)) + 0.1 * k!r} ', new, 1)
        assert new != block
        urdf = urdf.replace(block, new)
    (d / f"{name}.urdf").write_text(urdf)
    return d


def _model_values(robot, q, qd):
    pn = PinNumerics(robot)
    o = pn.outputs(q, qd)
    qdd = np.random.default_rng(1).normal(size=robot.n)
    w = pn.contact_wrench(q, qd, qdd) if robot.spec.contact is not None else np.zeros(6)
    return [pn.mass_matrix(q), pn.nonlinear_effects(q, qd), o.y, o.J, o.Jdqd, w]


# -- the mirrored model ------------------------------------------------------------------------------

def test_a_symmetric_robots_mirrored_model_is_the_model(tmp_path):
    robot = load_robot(load_spec(variant(tmp_path, "b3dpl", "per_leg")))
    assert robot.mirrored is not None and robot.asymmetry == ""
    m2 = robot.mirrored.model
    assert [m2.names[i] for i in range(1, m2.njoints)] == list(robot.spec.joints)
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(10):
        q, qd = rng.uniform(-0.6, 0.6, robot.n), rng.normal(0, 1, robot.n)
        for a, b in zip(_model_values(robot, q, qd), _model_values(robot.mirrored, q, qd)):
            worst = max(worst, float(np.max(np.abs(a - b)) / max(1.0, float(np.max(np.abs(a))))))
    assert worst < 1e-12
    # The generated functions too: model_1 is the mirrored model, and equals model for this robot.
    functions, *_ = derive_all(robot)
    f0, f1 = functions[0], functions[-1]
    assert f1.name().endswith("_model_1")
    for _ in range(3):
        q, qd = rng.uniform(-0.6, 0.6, robot.n), rng.normal(0, 1, robot.n)
        for a, b in zip(f0(q, qd), f1(q, qd)):
            a, b = np.array(a), np.array(b)
            assert np.max(np.abs(a - b)) <= 1e-12 * max(1.0, float(np.max(np.abs(a))))


def test_an_asymmetric_robot_is_refused_with_mirror_and_reported_with_per_leg(tmp_path):
    with pytest.raises(SpecError) as e:
        load_robot(load_spec(variant(tmp_path, "asymm", None, HEAVIER)))
    msg = str(e.value)
    assert "R is a valid leg swap (mirror), but the robot is not mirror-symmetric" in msg
    assert 'stance_models = "per_leg"' in msg
    robot = load_robot(load_spec(variant(tmp_path, "asymp", "per_leg", HEAVIER)))
    assert "not mirror-symmetric" in robot.asymmetry and "of a mass" in robot.asymmetry
    # The mirror image differs from the model (the other leg's masses) ...
    q = np.random.default_rng(2).uniform(-0.5, 0.5, robot.n)
    D1, D2 = (PinNumerics(r).mass_matrix(q) for r in (robot, robot.mirrored))
    assert np.max(np.abs(D1 - D2)) > 1e-3
    # ... and the leg swap onto it is exact: the mirrored model in R q is the robot in q seen from its
    # swing sole, mirrored; onto the model itself it is not.
    w = robot.spec.walking
    R = np.array(w.relabel)
    e2 = relabel_error(robot.model, w.swing_frame, R, True, True, q, robot.mirrored.model)
    assert e2 < 1e-12
    # and back: the model in R q is the mirrored robot in q seen from its swing sole
    assert relabel_error(robot.mirrored.model, w.swing_frame, R, True, True, q, robot.model) < 1e-12


@pytest.mark.parametrize("line, field, says", [
    ('stance_models = "per-leg"', "[walking].stance_models", "must be one of mirror, per_leg; got 'per-leg'"),
    ("stance_models = 2", "[walking].stance_models", "must be a string"),
    ("relabel_tolerance = 0", "[walking].relabel_tolerance", "must be > 0"),
    ("stance_model = \"per_leg\"", "[walking].stance_model", "did you mean 'stance_models'?"),
])
def test_the_spec_fields_are_validated_with_file_and_field_named(tmp_path, line, field, says):
    d = variant(tmp_path, "bad", None)
    p = d / "robot.toml"
    p.write_text(p.read_text().replace("[walking]\n", f"[walking]\n{line}\n", 1))
    with pytest.raises(SpecError) as e:
        load_spec(d)
    msg = str(e.value)
    assert "robot.toml" in msg and field in msg and says in msg, msg


def test_the_relabel_tolerance_is_the_specs(tmp_path):
    """A 1e-5 m asymmetry passes a 1e-4 tolerance with one model, and fails the default 1e-8."""
    knee = '<child link="leg_left_4_link"/>\n    <origin xyz="0 0 -0.38"'
    d = variant(tmp_path, "tol", None)
    u = d / "tol.urdf"
    assert knee in u.read_text()
    u.write_text(u.read_text().replace(knee, knee.replace("-0.38", "-0.38001")))
    with pytest.raises(SpecError, match="symmetric to 1e-08"):
        load_robot(load_spec(d))
    p = d / "robot.toml"
    p.write_text(p.read_text().replace("[walking]\n", "[walking]\nrelabel_tolerance = 1e-4\n", 1))
    load_robot(load_spec(d))


# -- walking an asymmetric robot: C against the reference across the leg swaps ---------------------------

@pytest.fixture(scope="module")
def asym(asym_walker):
    """The asymmetric robot, built (conftest.asym_walker: with [walking.placement] too, which moves the
    footfalls but not which leg's model serves a step)."""
    return asym_walker


def test_the_per_leg_header_names_the_second_model(asym):
    _, header = asym
    assert "#define FEASCTRL_STANCE_MODELS 2" in header
    assert "#define FEASCTRL_GEN_MODEL_1 feasctrl_asymwalk_model_1" in header


def test_c_and_reference_agree_across_the_leg_swaps_of_an_asymmetric_robot(asym):
    """Three steps (legs 0, 1, 0: both leg swaps) on the welded plant, the reference at every tick's (t, x):
    C's torque equals the reference's to 1e-6 of the bounds on every tick; and a reference on the wrong
    leg's model (one model for both, the asymmetric robot mirrored: the "mirror" design) is measurably off
    on leg 1's first ticks."""
    from sim_harness.reference import ReferenceController
    from sim_harness.walk_demo import Gait
    from sim_harness.walking import Walker

    s, _ = asym
    g = Gait(s)
    c = g.controller(0)
    ref = ReferenceController(s.robot, alpha0=g.alpha, enable_reset=False, u_max=g.u_max)
    wrong = ReferenceController(s.robot, alpha0=g.alpha, enable_reset=False, u_max=g.u_max)
    wrong.pins[1] = wrong.pins[0]            # the mirror design: leg 0's model for both legs
    du: dict[int, list[float]] = {0: [], 1: []}
    dw: list[float] = []
    w = Walker(s.robot, s.scenario)

    def check(t, x, u, info):
        u_ref, _ = ref.step(t, x)
        du[w.leg].append(float(np.max(np.abs(u - u_ref))))
        if w.leg == 1 and t < 0.02:
            u_wrong, _ = wrong.step(t, x)
            dw.append(float(np.max(np.abs(u - u_wrong))))

    def swap(x):
        for r in (ref, wrong):
            r.begin_step(x)
            r.forget_torque()

    walk = w.walk(c, s.x0, 3, on_tick=check, on_begin_step=swap)
    assert walk.completed == 3, walk.end_reason
    assert len(du[0]) > 300 and len(du[1]) > 100 and len(dw) >= 10
    tol = 1e-6 * float(np.min(g.u_max))
    assert max(du[0]) < tol and max(du[1]) < tol, (max(du[0]), max(du[1]))
    assert max(dw) > 1e3 * tol         # the test can fail: the mirrored model matters on leg 1's steps
    # The torques stay within the bounds on both legs' steps.
    assert all(r.max_u_ratio <= 1 + 1e-9 for r in walk.steps)


def test_a_wrong_sign_in_r_is_the_matrixs_fault_with_per_leg_too(tmp_path):
    """The mirror image takes R's signs for its axes, so a flipped sign would still give an exact leg swap
    onto it (a joint counted the other way on leg 1's steps); the pair-by-pair comparison refuses it."""
    d = variant(tmp_path, "sign", "per_leg", HEAVIER)
    p = d / "robot.toml"
    text = p.read_text()
    row = "relabel = [[0, 0, 0, 0, 0, 0, 0, 0, 0, -1],"
    assert row in text
    p.write_text(text.replace(row, row.replace("-1", "1")).replace("[-1, 0, 0, 0, 0, 0, 0, 0, 0, 0]]",
                                                                  "[1, 0, 0, 0, 0, 0, 0, 0, 0, 0]]"))
    with pytest.raises(SpecError) as e:
        load_robot(load_spec(d))
    assert "[walking].relabel" in str(e.value) and "the matrix is at fault" in str(e.value)
