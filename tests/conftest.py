"""Shared fixtures: the robot model, its scenario and its built library.

The suite runs after ``make build`` (``make test`` does it first); a missing
build is an error here, never a skip.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Callable

import numpy as np
import pytest

from robot.robot_model import load_robot
from robot.spec import load_spec
from sim_harness.library import load_library
from sim_harness.reference import ReferenceController
from robot.scenario import load_scenario
from sim_harness.initial_state import nominal_initial_state

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests" / "c"))
from pyhelpers import file_lock  # noqa: E402
from feasctrl_tools.venv import override as _venv_override  # noqa: E402

# The make calls of the tests (make build, bench-prep, firmware-images, ...) use the venv running the suite:
# make reads VENV from the environment, so a worktree's suite run from the main checkout's venv does not
# create and install a second .venv (feasctrl_tools.venv). From the checkout's own .venv nothing is set.
if _venv_override(ROOT):
    os.environ.setdefault("VENV", _venv_override(ROOT))

# ---- running in parallel (pytest-xdist, `make test`: -n TEST_JOBS --dist loadgroup) ----------------------------------
# Every test module is one xdist group, so its module fixtures (a sanitizer build, the firmware images, the
# recorded runs) are made once, by one worker, and the fixed build directories a module's make calls write
# (build/<robot>-asan, -fuzz, -tests, -m7, -m4f, -prof, -torque-space, build/<robot>/firmware) are only ever
# written by one worker. Modules that share a session fixture share a group (the fixture is built once).
SHARED_GROUPS = {
    "test_per_leg": "asym_walker", "test_placement": "asym_walker",   # conftest.asym_walker
}
# The dearest groups first (seconds, a serial run of c9313d2, pytest --durations=0: setup + call), so that
# the two workers do not end on one long module: a scheduling hint only, no test depends on the order.
DEAREST_FIRST = ("test_sanitizers", "test_firmware", "test_fuzz", "asym_walker", "test_width_lp", "test_campaign",
                 "test_anytime_reset", "test_clf_soft", "test_walking", "test_demo", "test_biped3d", "test_mujoco_walk")
# The robots `make test` builds (TEST_ROBOTS): their cffi modules are compiled into build/<robot>/python/ on
# first load; each worker loads them once at its start under a lock, so two never compile the same module.
TEST_ROBOTS = ("biped2d", "biped3d", "jvrc1", "biped2d_flat")


def _group(item) -> str:
    name = item.module.__name__ if getattr(item, "module", None) else Path(str(item.fspath)).stem
    return SHARED_GROUPS.get(name, name)


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    if not hasattr(config, "workerinput"):
        return                          # not an xdist worker: a serial run keeps its order and needs no groups
    for item in items:
        if item.get_closest_marker("xdist_group") is None:
            item.add_marker(pytest.mark.xdist_group(_group(item)))
    rank = {g: i for i, g in enumerate(DEAREST_FIRST)}
    first = {}
    for i, item in enumerate(items):
        first.setdefault(_group(item), i)
    items.sort(key=lambda it: (rank.get(_group(it), len(rank)), first[_group(it)]))   # stable: order in a group kept


def pytest_sessionstart(session):
    if not os.environ.get("PYTEST_XDIST_WORKER"):
        return
    from sim_harness.library import LibraryNotBuilt
    for robot in TEST_ROBOTS:
        with file_lock(ROOT / "build" / f"{robot}.lock"):
            try:
                load_library(robot)
            except LibraryNotBuilt:
                pass                    # the tests that need it fail with the message


def robot_variant(tmp: Path, name: str, edit: Callable[[str], str], source: str = "biped2d") -> Path:
    """A copy of codegen/robots/<source> named ``name`` (its own name, so its library's soname differs), its
    robot.toml passed through ``edit``; returns the folder."""
    folder = tmp / name
    shutil.copytree(ROOT / "codegen" / "robots" / source, folder)
    toml = (folder / "robot.toml").read_text().replace(f'name = "{source}"', f'name = "{name}"')
    (folder / "robot.toml").write_text(edit(toml))
    return folder


def add_to_section(toml: str, section: str, lines: str) -> str:
    """robot.toml's text with ``lines`` added at the top of its one [section] (a variant's spec edit)."""
    head = f"\n[{section}]\n"
    assert toml.count(head) == 1, f"robot.toml has {toml.count(head)} [{section}] tables"
    return toml.replace(head, head + lines + "\n")


VARIANT_OPT = "-O1"


def build_variant(folder: Path, tmp: Path, generate: Callable | None = None, jobs: int | None = None):
    """Generate ``folder`` into tmp/generated and build its libraries into tmp/build (make libs); returns the
    loaded library. ``generate`` replaces codegen.pipeline.generate (e.g. one with a check patched out)."""
    if generate is None:
        from codegen.pipeline import generate
    name = folder.name
    jobs = jobs or os.cpu_count() or 1
    gen_root = tmp / "generated"
    generate(folder, gen_root)
    build = tmp / "build"
    # -O1: a variant's build is mostly the CasADi functions' compile, 2.5x faster than at the Makefile's -O3
    # (8 s against 20 s for biped2d_flat, measured 2026-12-21), and with -std=c99 (no contraction, no
    # reassociation) the same arithmetic; the robots' own builds, which the other tests use, stay at -O3.
    r = subprocess.run(["make", "--no-print-directory", f"-j{jobs}", "libs", f"ROBOT={name}", f"GEN={gen_root / name}",
                        f"ROBOT_DIR={folder}", f"BUILD={build}", f"OPT={VARIANT_OPT}"], cwd=ROOT, capture_output=True,
                       text=True)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    return load_library(name, build=build)


@pytest.fixture(scope="session")
def robot2d():
    return load_robot(load_spec("biped2d"))


@pytest.fixture(scope="session")
def lib2d():
    return load_library("biped2d")


@pytest.fixture(scope="session")
def scenario2d(robot2d):
    return load_scenario(robot2d)


@pytest.fixture(scope="session")
def x0_2d(robot2d, scenario2d):
    ref = ReferenceController(robot2d)
    return nominal_initial_state(robot2d, ref.desired, scenario2d.q_guess)


def contact_rows_error(s, count: int, expect_rows: int) -> float:
    """Worst relative mismatch between the tick's contact rows R_c mu <= b_c (feasctrl_last_qp) and
    C w(u) <= d with w from Pinocchio's ABA and RNEA, over `count` random states and 3 random mu each."""
    from robot.contact import contact_rows
    from sim_harness.library import CController
    from sim_harness.pin_numerics import PinNumerics

    robot, lib = s.robot, s.lib
    n = robot.n
    C, d = contact_rows(robot.spec.contact)
    pn = PinNumerics(robot)
    rng = np.random.default_rng(5)
    worst = 0.0
    for t, x in random_states(robot, s.x0, count, seed=41, dq=0.1, dqd=0.5):
        c = CController(lib, enable_reset=0)
        c.step(t, x)
        A, b, _ = c.last_qp()
        N = A[1:1 + n]
        u0 = robot.u_max - b[1:1 + n]          # the torque rows are u_max - u0 >= N mu
        Rc, bc = A[1 + 2 * n:], b[1 + 2 * n:]
        assert Rc.shape == (expect_rows, n)
        for _ in range(3):
            mu = rng.normal(0, 2.0, n)
            u = N @ mu + u0
            w = pn.contact_wrench(x[:n], x[n:], pn.forward_dynamics(x[:n], x[n:], u))
            lhs, rhs = Rc @ mu - bc, C @ w - d
            worst = max(worst, float(np.max(np.abs(lhs - rhs)) / (1 + np.max(np.abs(rhs)))))
    return worst


def random_states(robot, x0, count, seed, dq=0.25, dqd=1.5):
    """States around the nominal post-impact state, with times over the step."""
    rng = np.random.default_rng(seed)
    n = robot.n
    T = robot.spec.duration
    out = []
    for _ in range(count):
        t = float(rng.uniform(0.0, T))
        x = x0 + np.r_[rng.uniform(-dq, dq, n), rng.uniform(-dqd, dqd, n)]
        out.append((t, x))
    return out


@pytest.fixture(scope="session")
def asym_walker(tmp_path_factory):
    """The asymmetric biped3d of test_per_leg.py ("per_leg": the left leg's links heavier) with
    test_placement.py's [walking.placement], built once for both files (a biped3d build with two stance
    models is the suite's dearest variant). Returns (Setup, feasctrl_robot.h's text)."""
    from robot.scenario import load_scenario
    from sim_harness.experiments import Setup
    from sim_harness.initial_state import nominal_initial_state
    from sim_harness.reference import ReferenceController
    from test_per_leg import HEAVIER, variant
    from test_placement import with_placement

    tmp = tmp_path_factory.mktemp("asymwalk")
    folder = with_placement(variant(tmp, "asymwalk", "per_leg", HEAVIER))
    lib = build_variant(folder, tmp)
    robot = load_robot(load_spec(folder))
    sc = load_scenario(robot)
    x0 = nominal_initial_state(robot, ReferenceController(robot).desired, sc.q_guess) + np.r_[sc.dq, sc.dqd]
    header = (tmp / "generated" / "asymwalk" / "feasctrl_robot.h").read_text()
    return Setup(robot=robot, scenario=sc, lib=lib, x0=x0), header
