"""Robots that are not symmetric: what fails, and how the messages say so (issue 16).

* the relabel check tells a wrong matrix R from a robot that is not symmetric, and by how much
  (robot/relabel.py); the robots are small edits of biped2d's and biped2d_flat's folders with a
  known perturbation, and a published G1 when example-robot-data is installed;
* a moving joint whose subtree has zero inertia is refused naming the link; a zero-inertia link on a
  locked joint merges (robot/robot_model.py check_inertia);
* a periodic-orbit search that did not converge says so, and gives no stability verdict
  (sim_harness/walking.py, sim_harness/walk_demo.py).
"""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest

from robot.errors import SpecError, UrdfError
from robot.relabel import check_relabel, mirror_name
from robot.robot_model import load_robot
from robot.spec import ROBOTS_DIR, load_spec
from sim_harness.walking import _periodic_orbit

FLAT_R = ("relabel = [[0, 0, 0, 0, 0, 1],\n           [0, 0, 0, 0, 1, 0],\n           [0, 0, 0, 1, 0, 0],\n"
          "           [0, 0, 1, 0, 0, 0],\n           [0, 1, 0, 0, 0, 0],\n           [1, 0, 0, 0, 0, 0]]")


def robot_copy(tmp: Path, robot: str, urdf: tuple[str, str] | None = None, toml: tuple[str, str] | None = None) -> Path:
    """A copy of codegen/robots/<robot> with one text replacement in its URDF and/or robot.toml."""
    d = tmp / robot
    shutil.copytree(ROBOTS_DIR / robot, d)
    for name, edit in ((f"{robot}.urdf", urdf), ("robot.toml", toml)):
        if edit is not None:
            p = d / name
            text = p.read_text()
            assert text.count(edit[0]) >= 1, (name, edit[0])
            p.write_text(text.replace(edit[0], edit[1], 1))
    return d


def refusal(folder: Path, kind=SpecError) -> str:
    with pytest.raises(kind) as e:
        load_robot(load_spec(folder))
    return str(e.value)


# -- the relabel check: the robot at fault -----------------------------------------------------------

def test_a_leg_longer_by_1e_5_m_is_the_robots_fault_and_the_message_names_the_pair_and_the_size(tmp_path):
    knee = '<child link="left_tibia"/>\n    <origin xyz="0 0 -0.4"'
    msg = refusal(robot_copy(tmp_path, "biped2d_flat", urdf=(knee, knee.replace("-0.4", "-0.40001"))))
    assert "[walking].relabel" in msg and "R is a valid leg swap" in msg and "not symmetric" in msg
    assert "matrix is at fault" not in msg
    m = re.search(r"joint origin ([0-9.e+-]+) m at '(\w+)'/'(\w+)'", msg)
    assert m and m.group(2, 3) == ("right_knee", "left_knee"), msg
    assert float(m.group(1)) == pytest.approx(1e-5, rel=1e-6)
    # The other legs' pairs and the masses are reported as equal; the configuration error of the check too.
    assert re.search(r"'right_hip'/'left_hip' \[right_femur/left_femur\]: origin 0 m", msg)
    assert "of a mass 0 kg" in msg
    check = float(re.search(r"max mismatch ([0-9.e+-]+) m or kg m\^2", msg).group(1))
    assert 1e-5 <= check < 1e-4
    # What to do: the tolerance, or one stance model per leg.
    assert "symmetric to 1e-08" in msg and "one stance model per leg" in msg


def test_an_asymmetric_point_foot_robot_is_the_robots_fault_at_q_0(tmp_path):
    tib = '<child link="swing_tibia"/>\n    <origin xyz="0 0 -0.4"'
    msg = refusal(robot_copy(tmp_path, "biped2d", urdf=(tib, tib.replace("-0.4", "-0.40001"))))
    assert "R is a valid leg swap" in msg and "matrix is at fault" not in msg
    at0 = float(re.search(r"mismatch ([0-9.e+-]+) m or kg m\^2 already at q = 0", msg).group(1))
    assert at0 == pytest.approx(1e-5, rel=1e-3)


def test_a_mirrored_inertia_mismatch_is_reported_per_link_pair(tmp_path):
    inertia = '<inertia ixx="0.47" ixy="0" ixz="0" iyy="0.47" iyz="0" izz="0.047"/>'
    d = robot_copy(tmp_path, "biped2d_flat")
    p = d / "biped2d_flat.urdf"
    text = p.read_text()
    k = text.index('<link name="left_femur">')
    assert inertia in text[k:]
    p.write_text(text[:k] + text[k:].replace(inertia, inertia.replace('iyy="0.47"', 'iyy="0.4703"'), 1))
    msg = refusal(d)
    assert "R is a valid leg swap" in msg
    m = re.search(r"rotational inertia ([0-9.e+-]+) kg m\^2 at '(\w+)'/'(\w+)'", msg)
    assert m and m.group(2, 3) == ("right_hip", "left_hip") and float(m.group(1)) == pytest.approx(3e-4, rel=1e-6), msg


# -- the relabel check: the matrix at fault ----------------------------------------------------------

def test_a_row_that_breaks_the_involution_is_the_matrix_fault_naming_the_rows(tmp_path):
    msg = refusal(robot_copy(tmp_path, "biped2d", toml=("           [0, 0, -1, 0, 0],\n", "           [0, 0, 1, 0, 0],\n")))
    assert "the matrix is at fault" in msg and "R R is not the identity" in msg
    assert "2 ('stance_hip')" in msg and "3 ('swing_hip')" in msg
    assert "not symmetric" not in msg


def test_a_row_reading_the_wrong_joint_is_named(tmp_path):
    # right_ankle <-> left_knee and right_knee <-> left_ankle: still a permutation and an involution.
    bad = ("relabel = [[0, 0, 0, 0, 1, 0],\n           [0, 0, 0, 0, 0, 1],\n           [0, 0, 0, 1, 0, 0],\n"
           "           [0, 0, 1, 0, 0, 0],\n           [1, 0, 0, 0, 0, 0],\n           [0, 1, 0, 0, 0, 0]]")
    msg = refusal(robot_copy(tmp_path, "biped2d_flat", toml=(FLAT_R, bad)))
    assert "the matrix is at fault" in msg
    assert "row 0 ('right_ankle') reads joint 'left_knee', not its mirror 'left_ankle'" in msg


def test_a_wrong_sign_pair_passes_the_algebra_and_is_found_by_moving_the_joint(tmp_path):
    bad = FLAT_R.replace("[[0, 0, 0, 0, 0, 1]", "[[0, 0, 0, 0, 0, -1]").replace("[1, 0, 0, 0, 0, 0]]", "[-1, 0, 0, 0, 0, 0]]")
    msg = refusal(robot_copy(tmp_path, "biped2d_flat", toml=(FLAT_R, bad)))
    assert "the matrix is at fault" in msg and "R R is not" not in msg
    assert "moving 'left_ankle' alone" in msg and "0 ('right_ankle')" in msg


def test_symmetric_robots_still_pass():
    for robot in ("biped2d", "biped2d_flat", "biped3d"):
        r = load_robot(load_spec(robot))
        assert check_relabel(r.spec, r.model) <= 1e-8


def test_mirror_names():
    assert mirror_name("leg_left_1_joint") == "leg_right_1_joint"
    assert mirror_name("R_ANKLE_P") == "L_ANKLE_P"
    assert mirror_name("Right_knee") == "Left_knee"
    assert mirror_name("stance_hip") == "swing_hip"
    assert mirror_name("torso") is None and mirror_name("waist_yaw_joint") is None


def _erd_urdf(rel: str) -> Path | None:
    root = Path(pin.__file__).resolve()
    for parent in root.parents:
        p = parent / "cmeel.prefix" / "share" / "example-robot-data" / "robots" / rel
        if p.is_file():
            return p
    return None


def test_published_g1_is_reported_as_not_mirror_symmetric(tmp_path):
    """Unitree G1 (example-robot-data 6.0.0): its legs mirror exactly, its locked upper body does not."""
    urdf = _erd_urdf("g1_description/urdf/g1_29dof_rev_1_0.urdf")
    assert urdf is not None, "example-robot-data (a dev dependency, pyproject.toml) is not installed"
    from codegen.scaffold import scaffold
    from robot.robot_model import controller_model, load_pin_model

    folder = scaffold("g1", urdf, "right_ankle_roll_link", "left_ankle_roll_link", {}, out_root=tmp_path)
    spec = load_spec(folder)
    names = list(spec.joints)
    # The mirror map from the geometry: pair by name, sign from the axes (pitch +1, roll and yaw -1).
    U = controller_model(spec, load_pin_model(spec), rerooted=False)
    d = U.createData()
    pin.forwardKinematics(U, d, pin.neutral(U))
    S = np.diag([1.0, -1.0, 1.0])

    def axis(name):
        k = U.getJointId(name)
        jd = U.joints[k].createData()
        U.joints[k].calc(jd, np.zeros(1))
        return d.oMi[k].rotation @ np.asarray(jd.S).reshape(6)[3:]

    R = np.zeros((len(names), len(names)), int)
    for i, n in enumerate(names):
        j = names.index(mirror_name(n))
        R[i, j] = int(np.sign(axis(n) @ -(S @ axis(names[j]))))
    assert sorted(np.abs(R).sum(axis=0)) == [1] * len(names)
    # The scaffold writes this R, and one stance model per leg because the load refuses mirroring it:
    assert np.array_equal(np.array(spec.walking.relabel), R) and spec.walking.stance_models == "per_leg"
    toml = folder / "robot.toml"
    toml.write_text(toml.read_text().replace('stance_models = "per_leg"', 'stance_models = "mirror"'))
    msg = refusal(folder)
    assert "R is a valid leg swap (mirror), but the robot is not mirror-symmetric" in msg
    assert "of a joint origin 0 m" in msg
    # The merged upper body is off the mirror plane, and the locked waist links it is made of are named.
    m = re.search(r"the root body \[pelvis\]: origin 0 m, axis 0 rad, mass 0 kg, COM ([0-9.e+-]+) m", msg)
    assert m and 1e-5 < float(m.group(1)) < 1e-2, msg
    m = re.search(r"locked 'waist_pitch_joint' \[torso_link/torso_link\]: [^\n]* COM ([0-9.e+-]+) m", msg)
    assert m and float(m.group(1)) > 1e-5, msg


# -- zero-inertia links ------------------------------------------------------------------------------

FOOT_INERTIAL = '''    <inertial>
      <origin xyz="0.05 0 -0.025" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.00037" ixy="0" ixz="0" iyy="0.00177" iyz="0" izz="0.00193"/>
    </inertial>
'''


def test_a_moving_joint_with_a_zero_inertia_subtree_is_refused_naming_the_link(tmp_path):
    d = robot_copy(tmp_path, "biped2d_flat")
    p = d / "biped2d_flat.urdf"
    text = p.read_text()
    assert text.count(FOOT_INERTIAL) == 2
    p.write_text(text.replace(FOOT_INERTIAL, ""))      # both feet: no <inertial>, zero mass and inertia
    msg = refusal(d, UrdfError)
    # The stance foot is the root (its zero merges into nothing that moves); the swing foot rides the ankle.
    assert "link 'left_foot' <inertial>" in msg and "joint 'left_ankle'" in msg
    assert "singular" in msg and "[model.lock]" in msg


def test_zero_inertia_leaf_links_on_locked_joints_merge_and_D_stays_positive_definite(tmp_path):
    toe = ('  <joint name="SIDE_toe_joint" type="revolute">\n    <parent link="SIDE_foot"/>\n    <child link="SIDE_toe"/>\n'
           '    <origin xyz="0.15 0 -0.05"/>\n    <axis xyz="0 1 0"/>\n'
           '    <limit lower="-1" upper="1" effort="10" velocity="10"/>\n  </joint>\n  <link name="SIDE_toe"/>\n')
    toes = toe.replace("SIDE", "left") + toe.replace("SIDE", "right")
    d = robot_copy(tmp_path, "biped2d_flat", urdf=("</robot>", toes + "</robot>"),
                   toml=('root_frame = "right_sole"\n',
                         'root_frame = "right_sole"\n\n[model.lock]\nleft_toe_joint = 0.3\nright_toe_joint = 0.3\n'))
    r = load_robot(load_spec(d))
    assert r.n == 6 and r.model.existFrame("left_toe")
    rng = np.random.default_rng(0)
    for _ in range(5):
        D = pin.crba(r.model, r.model.createData(), rng.uniform(-1, 1, r.n))
        D = np.triu(D) + np.triu(D, 1).T
        assert np.linalg.eigvalsh(D)[0] > 1e-6
    # Unlocked, the toe joints are moving joints of zero-inertia leaf links: refused, naming the link.
    from robot.reroot import reroot
    from robot.robot_model import check_inertia, load_pin_model

    unlocked = reroot(load_pin_model(r.spec), "right_sole")
    assert unlocked.nv == 8
    with pytest.raises(UrdfError) as e:
        check_inertia(r.spec, unlocked)
    assert re.search(r"link '(left|right)_toe' <inertial>: joint '(left|right)_toe_joint' moves only this link", str(e.value))


# -- the periodic orbit ------------------------------------------------------------------------------

def _linear_walker(A: np.ndarray, b: np.ndarray):
    """A step map P(x) = A x + b with a fake walker: the fixed point and the eigenvalues are known."""
    n = len(b)
    tr = SimpleNamespace(x_end=np.zeros(n), t_end=0.4)
    walker = SimpleNamespace(n=n, frame="swing", pin=SimpleNamespace(frame_position=lambda q, f: np.array([0.3, 0, 0])))
    return walker, (lambda x: (A @ x + b, tr))


def test_an_orbit_search_that_did_not_converge_says_so_and_gives_no_verdict():
    from sim_harness.walk_demo import orbit_line, orbit_summary

    A, b = np.diag([0.9, -0.5, 0.2]), np.array([1.0, 2.0, 3.0])
    walker, P = _linear_walker(A, b)
    o = _periodic_orbit(walker, P, np.zeros(3), iterations=2, tol=1e-10, h=1e-6)
    assert not o.converged and o.iterations == 2 and o.residual > 1e-3
    assert o.stable is None
    s = orbit_summary(o)
    json.dumps(s)
    assert s["converged"] is False and s["stable"] is None
    line = orbit_line(s)
    assert "NOT CONVERGED" in line and "no stability verdict" in line
    assert "(stable)" not in line and "(unstable)" not in line

    o = _periodic_orbit(walker, P, np.zeros(3), iterations=400, tol=1e-10, h=1e-6)
    assert o.converged and o.residual < 1e-10
    assert np.allclose(o.x_star, np.linalg.solve(np.eye(3) - A, b), atol=1e-8)
    assert o.spectral_radius == pytest.approx(0.9, abs=1e-6) and o.stable is True
    assert "(stable)" in orbit_line(orbit_summary(o))


def test_the_real_gait_with_two_iterations_is_not_converged(lib2d):
    from sim_harness.experiments import setup
    from sim_harness.walk_demo import Gait
    from sim_harness.walking import Walker, periodic_orbit

    s = setup("biped2d")
    g = Gait(s)
    o = periodic_orbit(Walker(s.robot, s.scenario), lambda: g.controller(1), g.x0, iterations=2)
    assert not o.converged and o.residual > 1e-10 and o.stable is None
    assert "NOT CONVERGED" in o.verdict()
