"""A bad spec or URDF is refused naming the file and the field, and generated/ is left exactly as it was."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from codegen import pipeline

ROOT = Path(__file__).resolve().parent.parent
SRC = ROOT / "codegen" / "robots" / "biped2d"

# (id, file, text to replace, replacement, what the message must name)
BAD = [
    ("missing_field", "robot.toml", "epsilon = 0.1\n", "", ["robot.toml", "[clf].epsilon", "missing"]),
    ("wrong_type", "robot.toml", "omega_star = 0.6", 'omega_star = "twenty"', ["robot.toml", "[feasibility].omega_star", "number"]),
    ("out_of_range", "robot.toml", "epsilon = 0.1", "epsilon = -1.0", ["robot.toml", "[clf].epsilon"]),
    ("bad_reset_input", "robot.toml", "omega_star = 0.6", 'omega_star = 0.6\nreset_input = "mu"',
     ["robot.toml", "[feasibility].reset_input", "lqr, free"]),
    ("bad_reset_step_end_max", "robot.toml", "omega_star = 0.6", "omega_star = 0.6\nreset_step_end_max = -0.02",
     ["robot.toml", "[feasibility].reset_step_end_max", ">= 0"]),
    ("bad_reset_keep", "robot.toml", "omega_star = 0.6", 'omega_star = 0.6\nreset_keep = "footfall"',
     ["robot.toml", "[feasibility].reset_keep", "none, step_end"]),
    ("lqr_not_clf", "robot.toml", "lqr_r = 0.01", "lqr_r = 1.0", ["robot.toml", "[clf].lqr_r", "RES-CLF decrease"]),
    ("unknown_field", "robot.toml", "[torque]\n", "[torque]\nu_maxx = 3\n", ["robot.toml", "[torque].u_maxx", "unknown"]),
    ("unknown_joint", "robot.toml", '"swing_knee"]', '"swing_kne"]', ["robot.toml", "[robot].joints", "swing_kne"]),
    ("joint_order", "robot.toml", '["stance_ankle", "stance_knee"', '["stance_knee", "stance_ankle"', ["robot.toml", "[robot].joints", "order"]),
    ("unknown_frame", "robot.toml", 'frame = "torso"', 'frame = "head"', ["robot.toml", "[outputs][4].frame", "head"]),
    ("bad_kind", "robot.toml", 'kind = "com"\naxis = "x"', 'kind = "zmp"\naxis = "x"', ["robot.toml", "[outputs[0]].kind"]),
    ("non_square", "robot.toml", '[[outputs]]\nname = "torso_pitch"', '[[outputsx]]\nname = "torso_pitch"', ["robot.toml"]),
    ("singular_outputs", "robot.toml", 'name = "torso_pitch"\nkind = "frame_rpy"\nframe = "torso"\naxis = "pitch"',
     'name = "torso_pitch"\nkind = "com"\naxis = "x"', ["robot.toml", "[[outputs]]", "not independent"]),
    ("missing_nominal", "robot.toml", "[trajectory.nominal.torso_pitch]\nshape = \"constant\"\nvalue = 0.05\n", "",
     ["robot.toml", "[trajectory.nominal.torso_pitch]", "missing"]),
    ("bad_toml", "robot.toml", "[robot]", "[robot", ["robot.toml", "TOML"]),
    ("wrong_relabel", "robot.toml", "           [0, 0, -1, 0, 0],\n", "           [0, 0, 1, 0, 0],\n",
     ["robot.toml", "[walking].relabel", "swing_foot"]),
    ("relabel_not_square", "robot.toml", "           [0, -1, 0, 0, 0]]", "           [0, -1, 0, 0]]",
     ["robot.toml", "[walking].relabel", "5 x 5"]),
    ("bad_urdf_xml", "biped2d.urdf", "</robot>", "", ["biped2d.urdf", "Pinocchio refused"]),
    ("continuous_joint", "biped2d.urdf", '<joint name="swing_knee" type="revolute">', '<joint name="swing_knee" type="continuous">',
     ["biped2d.urdf", "joint 'swing_knee'", "continuous"]),
    ("zero_effort", "biped2d.urdf", 'effort="150" velocity="20"/>\n  </joint>\n\n  <link name="swing_tibia">',
     'effort="0" velocity="20"/>\n  </joint>\n\n  <link name="swing_tibia">', ["biped2d.urdf", "joint 'swing_knee' <limit effort>"]),
]


def snapshot(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def previous_output(tmp_path_factory):
    """An output root holding a complete earlier generation, as generated/ would."""
    out = tmp_path_factory.mktemp("gen")
    pipeline.generate("biped2d", out)
    return out


@pytest.mark.parametrize("case", BAD, ids=[c[0] for c in BAD])
def test_bad_input_is_refused_and_output_untouched(tmp_path, previous_output, case):
    _, fname, old, new, needles = case
    robot = tmp_path / "robots" / "biped2d"
    shutil.copytree(SRC, robot)
    text = (robot / fname).read_text()
    assert text.count(old) >= 1, f"the mutation does not apply: {old!r}"
    (robot / fname).write_text(text.replace(old, new, 1))
    before = snapshot(previous_output)
    r = subprocess.run([sys.executable, "-m", "codegen", "generate", str(robot), "--out", str(previous_output)],
                       cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 2, (r.stdout, r.stderr)
    msg = r.stderr.strip()
    assert msg.startswith("error: ") and len(msg.splitlines()) == 1, msg
    for needle in needles:
        assert needle in msg, (needle, msg)
    assert snapshot(previous_output) == before
    assert not list(previous_output.glob(".tmp-*")) and not list(previous_output.glob(".old-*"))


def test_a_failure_midway_leaves_no_half_written_output(tmp_path, monkeypatch):
    """Generation that dies after writing some files (here: in the OSQP step) changes nothing."""
    pipeline.generate("biped2d", tmp_path)
    before = snapshot(tmp_path)

    def boom(*args, **kwargs):
        raise KeyboardInterrupt("interrupted")

    monkeypatch.setattr(pipeline, "copy_osqp_sources", boom)
    with pytest.raises(KeyboardInterrupt):
        pipeline.generate("biped2d", tmp_path)
    assert snapshot(tmp_path) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["biped2d"]


# A misspelling names the stray key (or section) and the closest known one, not only what is missing.
MISSPELT = [
    ("required_key", "epsilon = 0.1", "epsilonn = 0.1", "[clf].epsilonn: unknown key; did you mean 'epsilon'?"),
    ("required_section", "[clf]", "[clff]", "[clff]: unknown section; did you mean [clf]?"),
    ("required_key_feasibility", "omega_star = 0.6", "omega_sta = 0.6",
     "[feasibility].omega_sta: unknown key; did you mean 'omega_star'?"),
    ("optional_key", "lqr_r = 0.01", "lqr_rr = 0.01", "[clf].lqr_rr: unknown key; did you mean 'lqr_r'?"),
    ("optional_section", "[torque]", "[torqe]", "[torqe]: unknown section; did you mean [torque]?"),
    ("nominal_output", "[trajectory.nominal.torso_pitch]", "[trajectory.nominal.torso_pich]",
     "[trajectory.nominal.torso_pich]: is not an output; did you mean [trajectory.nominal.torso_pitch]?"),
]


@pytest.mark.parametrize("case", MISSPELT, ids=[c[0] for c in MISSPELT])
def test_a_misspelling_names_the_stray_key_and_the_closest_known(tmp_path, case):
    from robot.errors import SpecError
    from robot.spec import load_spec

    _, old, new, message = case
    robot = tmp_path / "biped2d"
    shutil.copytree(SRC, robot)
    text = (robot / "robot.toml").read_text()
    assert text.count(old) == 1, f"the mutation does not apply: {old!r}"
    (robot / "robot.toml").write_text(text.replace(old, new))
    with pytest.raises(SpecError) as e:
        load_spec(robot)
    assert str(e.value).startswith(f"{robot / 'robot.toml'}: {message}"), str(e.value)


def test_a_missing_key_without_a_look_alike_still_says_missing(tmp_path):
    """Not every absence is a misspelling: a far-off stray key does not hide the missing one."""
    from robot.errors import SpecError
    from robot.spec import load_spec

    robot = tmp_path / "biped2d"
    shutil.copytree(SRC, robot)
    text = (robot / "robot.toml").read_text()
    (robot / "robot.toml").write_text(text.replace("epsilon = 0.1\n", "zzz = 1\n", 1))
    with pytest.raises(SpecError) as e:
        load_spec(robot)
    assert str(e.value) == f"{robot / 'robot.toml'}: [clf].epsilon: is missing"
