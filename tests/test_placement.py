"""Capture-point foot placement in feasctrl_begin_step ([walking.placement], robot/trajectory.py
placement_end_shift): the COM's deviation from the gait's start runs on a linear inverted pendulum over the
step, the COM ends on it and the swing foot lands gain x the capture point's deviation away from the gait's
footfall, clamped to [min_shift, max_shift].

* the spec section is validated with the file and field named;
* the C rule equals the numpy rule on random post-impact states, on both legs' models of an asymmetric
  ("per_leg") robot, clamped and unclamped;
* that robot walks 3 steps on the welded plant with placement, C against the Python reference across the leg
  swaps, and a reference without placement is measurably off (the shift matters).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from robot.errors import SpecError
from robot.robot_model import load_robot
from robot.spec import load_spec
from robot.trajectory import placement_constants, placement_end_shift, refit_alpha
from test_per_leg import HEAVIER, variant

PLACEMENT = """
[walking.placement]
pairs = [["com_x", "swing_foot_x"], ["com_y", "swing_foot_y"]]
height = 0.88
gain = 1.0
velocity_weight = 0.7
max_shift = [0.04, 0.02]
min_shift = [-0.04, -0.01]
"""


def with_placement(folder, text: str = PLACEMENT):
    p = folder / "robot.toml"
    p.write_text(p.read_text() + text)
    return folder


# -- the spec -------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("edit, field, says", [
    (("height = 0.88", "height = 0"), "[walking.placement].height", "must be > 0"),
    (("height = 0.88\n", ""), "[walking.placement].height", "is missing"),
    (("gain = 1.0", "gain = -0.5"), "[walking.placement].gain", "must be >= 0"),
    (("gain = 1.0", "gain = 3"), "[walking.placement].gain", "must be <= 2"),
    (("max_shift = [0.04, 0.02]", "max_shift = -0.01"), "[walking.placement].max_shift", "must be >= 0"),
    (("max_shift = [0.04, 0.02]", "max_shift = [0.04]"), "[walking.placement].max_shift", "must have 2 entries"),
    (("max_shift = [0.04, 0.02]", "max_shift = [0.04, -0.02]"), "[walking.placement].max_shift", "entries must be >= 0"),
    (("min_shift = [-0.04, -0.01]", "min_shift = 0.01"), "[walking.placement].min_shift", "must be <= 0"),
    (("min_shift = [-0.04, -0.01]", "min_shift = [-0.01, 0.01]"), "[walking.placement].min_shift",
     "entries must be <= 0"),
    (("min_shift = [-0.04, -0.01]", "min_shift = [-0.01]"), "[walking.placement].min_shift", "must have 2 entries"),
    (("velocity_weight = 0.7", "velocity_weight = 1.5"), "[walking.placement].velocity_weight", "must be <= 1"),
    (("velocity_weight = 0.7", "velocity_weight = -0.1"), "[walking.placement].velocity_weight", "must be >= 0"),
    (("gain = 1.0", "gains = 1.0"), "[walking.placement].gains", "did you mean 'gain'?"),
    (('["com_x", "swing_foot_x"]', '["com_x", "swing_foot_z"]'), "[walking.placement].pairs",
     "'swing_foot_z' must be the swing frame 'left_sole_link''s position on 'com_x''s axis 'x'"),
    (('["com_x", "swing_foot_x"]', '["com_z", "swing_foot_x"]'), "[walking.placement].pairs",
     "'com_z' must be a COM output on x or y"),
    (('["com_y", "swing_foot_y"]', '["com_y", "swing_foot_x"]'), "[walking.placement].pairs",
     "'swing_foot_x' is in more than one pair"),
    (('["com_x", "swing_foot_x"]', '["com_xx", "swing_foot_x"]'), "[walking.placement].pairs",
     "'com_xx' is not an output"),
    (('[["com_x", "swing_foot_x"], ["com_y", "swing_foot_y"]]', '"com_x"'), "[walking.placement].pairs",
     "must be a non-empty list of [COM output, swing foot output] name pairs"),
])
def test_the_placement_fields_are_validated_with_file_and_field_named(tmp_path, edit, field, says):
    d = with_placement(variant(tmp_path, "bad", None), PLACEMENT.replace(*edit))
    assert (d / "robot.toml").read_text().count(edit[1]) >= 1
    with pytest.raises(SpecError) as e:
        load_spec(d)
    msg = str(e.value)
    assert "robot.toml" in msg and field in msg and says in msg, msg


def test_the_placement_section_is_read(tmp_path):
    spec = load_spec(with_placement(variant(tmp_path, "good", None)))
    pl = spec.walking.placement
    assert pl.pairs == (("com_x", "swing_foot_x"), ("com_y", "swing_foot_y"))
    assert (pl.height, pl.gain, pl.max_shift, pl.min_shift) == (0.88, 1.0, (0.04, 0.02), (-0.04, -0.01))
    assert pl.velocity_weight == 0.7 and placement_constants(spec)["velocity_weight"] == 0.7
    # min_shift absent: -max_shift
    sym = load_spec(with_placement(variant(tmp_path, "sym", None), PLACEMENT.replace("min_shift = [-0.04, -0.01]\n", "")))
    assert sym.walking.placement.min_shift == (-0.04, -0.02)
    pc = placement_constants(spec)
    names = [o.name for o in spec.outputs]
    assert pc["pairs"] == [(names.index("com_x"), names.index("swing_foot_x")),
                           (names.index("com_y"), names.index("swing_foot_y"))]
    w = np.sqrt(9.81 / 0.88)
    assert np.isclose(pc["omega"], w) and np.isclose(pc["cosh"], np.cosh(w * spec.duration))
    # absent: no change of the step end (today's rule)
    plain = load_spec(variant(tmp_path, "plain", None))
    assert plain.walking.placement is None and placement_constants(plain) is None
    assert placement_end_shift(plain, np.zeros(plain.n_outputs * (plain.degree + 1)), np.zeros(10), np.zeros(10)) is None


# -- the C rule against numpy; the welded walk ---------------------------------------------------------------

@pytest.fixture(scope="module")
def placed(asym_walker):
    """The asymmetric biped3d of tests/test_per_leg.py ("per_leg": leg 1's model is the mirror image), with
    [walking.placement], built (conftest.asym_walker)."""
    return asym_walker


def test_the_header_carries_the_placement_constants(placed):
    s, header = placed
    pc = placement_constants(s.robot.spec)
    assert "#define FEASCTRL_HAS_PLACEMENT 1" in header
    assert f"#define FEASCTRL_PLACEMENT_PAIRS {{{pc['pairs'][0][0]}, {pc['pairs'][0][1]}, " in header
    assert f"#define FEASCTRL_PLACEMENT_OMEGA ((feasctrl_real){pc['omega']!r})" in header


def test_c_begin_step_places_the_foot_as_the_numpy_rule(placed):
    """Random post-impact states on both stance legs' models: the C alpha equals refit_alpha with
    placement_end_shift to 1e-9; some shifts are clamped, some not, and the rule moves alpha (it can fail)."""
    from sim_harness.pin_numerics import PinNumerics
    from sim_harness.walk_demo import Gait

    s, _ = placed
    spec, n = s.robot.spec, s.robot.n
    g = Gait(s)
    pins = [PinNumerics(s.robot.stance(0)), PinNumerics(s.robot.stance(1))]
    pc = placement_constants(spec)
    k = spec.degree + 1
    E = spec.duration ** np.arange(k)
    rng = np.random.default_rng(7)
    worst, clamped, free, moved = 0.0, 0, 0, 0.0
    for i in range(24):
        leg = i % 2
        x = g.x0 + np.r_[rng.uniform(-0.03, 0.03, n), rng.uniform(-0.4, 0.4, n)]
        c = g.controller(0)
        assert c.set_stance(leg ^ 1) == 0          # begin_step swaps it: this step is leg's
        assert c.begin_step(x) == 0
        a_c = c.alpha
        o = pins[leg].outputs(x[:n], x[n:])
        yd = o.J @ x[n:]
        shift = placement_end_shift(spec, g.alpha, o.y, yd)
        a_np = refit_alpha(g.alpha, o.y, yd, spec.duration, spec.degree, shift)
        worst = max(worst, float(np.max(np.abs(a_c - a_np) / np.maximum(1.0, np.abs(a_np)))))
        plain = refit_alpha(g.alpha, o.y, yd, spec.duration, spec.degree)
        moved = max(moved, float(np.max(np.abs(a_c - plain))))
        for (ic, jf), lo, hi in zip(pc["pairs"], pc["min_shift"], pc["max_shift"]):
            # the foot's end position moved by the clamped shift, read back from the C alpha
            d = float((a_c.reshape(-1, k)[jf] - plain.reshape(-1, k)[jf]) @ E)
            assert abs(d - shift[jf, 0]) < 1e-9 and lo - 1e-12 <= d <= hi + 1e-12
            clamped += min(abs(d - lo), abs(d - hi)) < 1e-12
            free += lo + 1e-4 < d < hi - 1e-4
    assert worst < 1e-9, worst
    assert clamped >= 3 and free >= 3, (clamped, free)
    assert moved > 1e-3


def test_c_and_reference_agree_across_the_leg_swaps_with_placement(placed):
    """Three steps (legs 0, 1, 0) on the welded plant with placement, the reference at every tick's (t, x):
    C's torque equals the reference's to 1e-6 of the bounds on every tick; a reference without placement is
    measurably off after the first leg swap, and the footfalls moved."""
    from sim_harness.reference import ReferenceController
    from sim_harness.walk_demo import Gait
    from sim_harness.walking import Walker

    s, _ = placed
    spec = s.robot.spec
    g = Gait(s)
    c = g.controller(0)
    ref = ReferenceController(s.robot, alpha0=g.alpha, enable_reset=False, u_max=g.u_max)
    unplaced = ReferenceController(s.robot, alpha0=g.alpha, enable_reset=False, u_max=g.u_max)
    unplaced.spec = replace(spec, walking=replace(spec.walking, placement=None))
    du: dict[int, list[float]] = {0: [], 1: []}
    dw: list[float] = []
    shifts: list[float] = []
    w = Walker(s.robot, s.scenario)
    k = spec.degree + 1
    E = spec.duration ** np.arange(k)
    pc = placement_constants(spec)

    swapped = [False]

    def check(t, x, u, info):
        if swapped[0]:
            # the step's first tick: the C's alpha is the new step's (on_begin_step runs before begin_step)
            swapped[0] = False
            d = (c.alpha - unplaced.alpha).reshape(-1, k)
            shifts.extend(abs(float(d[jf] @ E)) for _, jf in pc["pairs"])
        u_ref, _ = ref.step(t, x)
        du[w.leg].append(float(np.max(np.abs(u - u_ref))))
        if shifts and 0.1 < t < 0.12:
            u_un, _ = unplaced.step(t, x)
            dw.append(float(np.max(np.abs(u - u_un))))

    def swap(x):
        for r in (ref, unplaced):
            r.begin_step(x)
            r.forget_torque()
        swapped[0] = True

    walk = w.walk(c, s.x0, 3, on_tick=check, on_begin_step=swap)
    assert walk.completed == 3, walk.end_reason
    assert len(du[0]) > 300 and len(du[1]) > 100 and len(dw) >= 20
    tol = 1e-6 * float(np.min(g.u_max))
    assert max(du[0]) < tol and max(du[1]) < tol, (max(du[0]), max(du[1]))
    assert max(shifts) > 1e-4, shifts            # the footfall moved
    assert max(dw) > 1e3 * tol                    # the test can fail: the placement matters to the torques
    assert all(r.max_u_ratio <= 1 + 1e-9 for r in walk.steps)
